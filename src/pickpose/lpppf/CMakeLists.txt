# lpppf: the plank paper's local patch point pair feature (codes from learn/, voting from ppf/)
# and the LPI baseline. Needs the learn module (libtorch).
if(NOT TARGET pickpose::learn)
  return()
endif()
pickpose_library(lpppf
  SOURCES lpppf.cpp lpi.cpp outline.cpp plank_detector.cpp capture_scan.cpp appearance.cpp
  DEPS pickpose::core pickpose::ppf pickpose::learn pickpose::io)
pickpose_test(lpppf_test SOURCES lpppf_test.cpp DEPS pickpose::lpppf)
if(TARGET pickpose::sim)
  pickpose_test(lpppf_shipped_weights_test SOURCES shipped_weights_test.cpp DEPS pickpose::lpppf pickpose::sim)
endif()
# The pile test renders procedural boards (sim); the RANSAC and options tests need no simulator.
pickpose_test(lpppf_lpi_test SOURCES lpi_test.cpp DEPS pickpose::lpppf)
if(TARGET pickpose::sim AND TARGET lpppf_lpi_test)
  target_link_libraries(lpppf_lpi_test PRIVATE pickpose::sim)
  target_compile_definitions(lpppf_lpi_test PRIVATE PICKPOSE_LPI_TEST_SIM=1)
endif()
pickpose_test(lpppf_outline_test SOURCES outline_test.cpp DEPS pickpose::lpppf)
pickpose_test(lpppf_capture_scan_test SOURCES capture_scan_test.cpp DEPS pickpose::lpppf)
pickpose_test(lpppf_appearance_test SOURCES appearance_test.cpp DEPS pickpose::lpppf)
