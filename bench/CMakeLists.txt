find_package(benchmark REQUIRED)
# Benchmarks are separate executables (build/bin/bench_*); they measure, they do not assert.
file(GLOB PICKPOSE_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)

# bench_render (render module): frames per second of the EGL renderer and sensor-model costs.
if(TARGET pickpose::render)
  add_executable(bench_render bench_render.cpp)
  target_link_libraries(bench_render PRIVATE pickpose::render benchmark::benchmark)
  target_compile_definitions(bench_render PRIVATE PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}")
  if(TARGET pickpose::io)
    target_link_libraries(bench_render PRIVATE pickpose::io)
    target_compile_definitions(bench_render PRIVATE PICKPOSE_BENCH_RENDER_HAS_IO=1)
  endif()
endif()

# bench_sim (sim module): pile settling time and dataset images per second.
if(TARGET pickpose::sim)
  add_executable(bench_sim bench_sim.cpp)
  target_link_libraries(bench_sim PRIVATE pickpose::sim benchmark::benchmark)
endif()
