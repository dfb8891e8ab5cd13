pickpose_library(core
  SOURCES types.cpp transform.cpp file_bytes.cpp logistic.cpp
  DEPS Eigen3::Eigen)
pickpose_test(core_test SOURCES core_test.cpp DEPS pickpose::core)
pickpose_test(core_logistic_test SOURCES logistic_test.cpp DEPS pickpose::core)
