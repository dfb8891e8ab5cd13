find_package(benchmark REQUIRED)
# Benchmarks are separate executables (build/bin/bench_*); they measure, they do not assert.
file(GLOB PICKPOSE_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
