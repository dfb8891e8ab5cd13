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

# geometry: normals, kd-tree, ICP (docs/geometry.md)
if(TARGET pickpose::geometry AND TARGET pickpose::io)
  add_executable(bench_geometry bench_geometry.cpp)
  target_link_libraries(bench_geometry PRIVATE pickpose::geometry pickpose::io benchmark::benchmark)
  target_compile_definitions(bench_geometry PRIVATE PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}")
  # Peer: Open3D's point-to-plane ICP on the same clouds (heavy; only on request).
  if(PICKPOSE_BUILD_PEER_BENCHMARKS)
    find_package(Open3D QUIET)
    if(Open3D_FOUND)
      add_executable(bench_icp_open3d bench_icp_open3d.cpp)
      target_link_libraries(bench_icp_open3d PRIVATE pickpose::geometry pickpose::io benchmark::benchmark Open3D::Open3D)
      target_compile_definitions(bench_icp_open3d PRIVATE PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}")
    else()
      message(STATUS "Open3D not found: bench_icp_open3d is not built")
    endif()
  endif()
endif()

# bench_eval (eval module): cost of ADD, ADD-S (kd-tree per call / prebuilt), MSSD, MSPD.
if(TARGET pickpose::eval)
  add_executable(bench_eval bench_eval.cpp)
  target_link_libraries(bench_eval PRIVATE pickpose::eval benchmark::benchmark)
  target_compile_definitions(bench_eval PRIVATE PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}")
endif()

# bench_io (io module): PLY/PCD/PNG read and write throughput on the shared data.
if(TARGET pickpose::io)
  add_executable(bench_io bench_io.cpp)
  target_link_libraries(bench_io PRIVATE pickpose::io benchmark::benchmark)
  target_compile_definitions(bench_io PRIVATE PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}")
endif()

# ppf: training and detection time (bench_ppf); OpenCV's PPF3DDetector on the same scenes
# (bench_ppf_opencv, only with PICKPOSE_BUILD_PEER_BENCHMARKS). docs/ppf.md.
if(TARGET pickpose::ppf AND TARGET pickpose_ppf_test_scene)
  add_executable(bench_ppf bench_ppf.cpp)
  target_link_libraries(bench_ppf PRIVATE pickpose::ppf pickpose_ppf_test_scene nlohmann_json::nlohmann_json benchmark::benchmark)
  target_compile_definitions(bench_ppf PRIVATE PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}")
  if(TARGET pickpose::sim)  # whole simulated table frames (BM_PpfDetectTable)
    target_link_libraries(bench_ppf PRIVATE pickpose::sim pickpose::io)
    target_compile_definitions(bench_ppf PRIVATE PICKPOSE_BENCH_WITH_SIM=1)
  endif()
  if(PICKPOSE_BUILD_PEER_BENCHMARKS)
    find_package(OpenCV QUIET COMPONENTS core surface_matching)
    if(OpenCV_FOUND)
      add_executable(bench_ppf_opencv bench_ppf_opencv.cpp)
      target_link_libraries(bench_ppf_opencv PRIVATE pickpose::ppf pickpose_ppf_test_scene pickpose::io nlohmann_json::nlohmann_json ${OpenCV_LIBS})
      target_compile_definitions(bench_ppf_opencv PRIVATE PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}")
    else()
      message(STATUS "OpenCV surface_matching not found: bench_ppf_opencv is not built")
    endif()
  endif()
endif()

# keypoints: voting, uncertainty PnP and the mask check at a 100 x 100-pixel object (bench_keypoints,
# docs/keypoints.md).
if(TARGET pickpose::keypoints AND TARGET pickpose::io)
  add_executable(bench_keypoints bench_keypoints.cpp)
  target_link_libraries(bench_keypoints PRIVATE pickpose::keypoints pickpose::io benchmark::benchmark)
  target_compile_definitions(bench_keypoints PRIVATE PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}")
  target_compile_options(bench_keypoints PRIVATE -Wall -Wextra -Wno-unused-parameter)
endif()

# bench_learn (learn module): patch encoder codes per second by width (docs/planks.md).
if(TARGET pickpose::learn)
  add_executable(bench_learn bench_learn.cpp)
  target_link_libraries(bench_learn PRIVATE pickpose::learn benchmark::benchmark)
endif()

# bench_server_load (server module): a load client for `pickpose serve` (scripts/bench-server).
if(TARGET pickpose::server)
  find_package(CLI11 REQUIRED)
  add_executable(bench_server_load bench_server_load.cpp)
  target_link_libraries(bench_server_load PRIVATE pickpose::io PkgConfig::HTTPLIB CLI11::CLI11 nlohmann_json::nlohmann_json)
endif()
