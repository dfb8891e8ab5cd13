# calib: hand-eye calibration (docs/calibration.md): chessboard / ChArUco corners and pose (OpenCV
# findChessboardCornersSB, aruco, solvePnP), AX = XB through cv::calibrateHandEye, the capture files,
# and simulated captures rendered from the simulated arm (needs the sim generator: io + render).
# OpenCV appears only in target.cpp and handeye.cpp (aruco, for ChArUco targets, only in target.cpp).
find_package(OpenCV QUIET COMPONENTS core imgproc calib3d)
if(NOT OpenCV_FOUND OR NOT TARGET pickpose::io)
  message(STATUS "calib module not built: needs OpenCV calib3d (${OpenCV_FOUND}) and pickpose::io; run scripts/install-deps")
  return()
endif()

set(calib_sources target.cpp handeye.cpp refine.cpp capture_io.cpp calibrate.cpp)
set(calib_deps pickpose::core pickpose::io nlohmann_json::nlohmann_json)
if(TARGET pickpose::sim AND TARGET pickpose::render)
  list(APPEND calib_sources sim_captures.cpp)
  list(APPEND calib_deps pickpose::sim pickpose::render)
  set(PICKPOSE_CALIB_SIM ON)
endif()

pickpose_library(calib
  SOURCES ${calib_sources}
  DEPS ${calib_deps}
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_calib3d)
target_include_directories(pickpose_calib SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
# ChArUco targets when OpenCV contrib's aruco module is installed (libopencv-contrib-dev).
if(TARGET opencv_aruco)
  target_link_libraries(pickpose_calib PRIVATE opencv_aruco)
  target_compile_definitions(pickpose_calib PRIVATE PICKPOSE_CALIB_CHARUCO=1)
else()
  message(STATUS "calib: OpenCV's aruco module not found: ChArUco targets are not supported")
endif()
if(PICKPOSE_CALIB_SIM)
  target_compile_definitions(pickpose_calib PUBLIC PICKPOSE_CALIB_SIM=1)
endif()

pickpose_test(calib_test SOURCES calib_test.cpp DEPS pickpose::calib)
