pickpose_library(core
  SOURCES types.cpp transform.cpp file_bytes.cpp
  DEPS Eigen3::Eigen)
pickpose_test(core_test SOURCES core_test.cpp DEPS pickpose::core)
