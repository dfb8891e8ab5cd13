# ppf: Drost PPF and colour PPF (CPPF) model databases, pair matchers and the voting detector.
pickpose_library(ppf
  SOURCES feature.cpp model.cpp matcher.cpp detector.cpp interpretation.cpp calibration.cpp
  DEPS pickpose::core pickpose::geometry)

pickpose_test(ppf_feature_test SOURCES feature_test.cpp DEPS pickpose::ppf)
pickpose_test(ppf_calibration_test SOURCES calibration_test.cpp DEPS pickpose::ppf pickpose::io)

# Synthetic scenes (point-splat renderer) shared by the tests and benchmarks; not installed.
if(NOT TARGET pickpose::eval OR NOT (PICKPOSE_BUILD_TESTS OR PICKPOSE_BUILD_BENCHMARKS))
  return()  # a fuzz build (fuzz/) needs the library only
endif()
add_library(pickpose_ppf_test_scene STATIC test_scene.cpp)
target_link_libraries(pickpose_ppf_test_scene PUBLIC pickpose::ppf pickpose::eval pickpose::io)
target_compile_options(pickpose_ppf_test_scene PRIVATE -Wall -Wextra -Wno-unused-parameter)
pickpose_test(ppf_model_test SOURCES model_test.cpp DEPS pickpose::ppf pickpose_ppf_test_scene)
pickpose_test(ppf_matcher_test SOURCES matcher_test.cpp DEPS pickpose::ppf pickpose_ppf_test_scene)
pickpose_test(ppf_interpretation_test SOURCES interpretation_test.cpp DEPS pickpose::ppf pickpose_ppf_test_scene)
pickpose_test(ppf_detector_test SOURCES detector_test.cpp DEPS pickpose::ppf pickpose_ppf_test_scene nlohmann_json::nlohmann_json)
if(TARGET pickpose::io)
  pickpose_test(ppf_milk_test SOURCES milk_test.cpp DEPS pickpose::ppf pickpose::io pickpose_ppf_test_scene)
endif()
pickpose_test(ppf_detector_long_test SOURCES detector_long_test.cpp
  DEPS pickpose::ppf pickpose_ppf_test_scene nlohmann_json::nlohmann_json LABELS long)
# NaN / inf / zero depth, planar scenes, tiny and coincident clouds (docs/hardening.md).
pickpose_test(ppf_robustness_test SOURCES robustness_test.cpp DEPS pickpose::ppf pickpose_ppf_test_scene)
pickpose_test(ppf_robustness_long_test SOURCES robustness_long_test.cpp DEPS pickpose::ppf pickpose_ppf_test_scene LABELS long)
