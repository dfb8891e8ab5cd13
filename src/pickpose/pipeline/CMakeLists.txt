# pipeline: the depth methods (PPF, CPPF and, with libtorch, LPPPF) over a BOP models folder, as
# `pickpose detect` (dataset mode, calibrate) and `pickpose serve` run them: one configuration
# reader, databases built or loaded from a cache, every object of a frame detected in parallel.
if(NOT TARGET pickpose::ppf OR NOT TARGET pickpose::io)
  return()
endif()
set(pipeline_deps pickpose::core pickpose::io pickpose::ppf nlohmann_json::nlohmann_json)
if(TARGET pickpose::lpppf)
  list(APPEND pipeline_deps pickpose::lpppf)
endif()
pickpose_library(pipeline SOURCES object_detectors.cpp dataset_detection.cpp DEPS ${pipeline_deps})
if(TARGET pickpose::lpppf)
  target_compile_definitions(pickpose_pipeline PUBLIC PICKPOSE_PIPELINE_LPPPF=1)
endif()
# The shipped weights (data/weights/) are found beside the sources, as the demo's data.
target_compile_definitions(pickpose_pipeline PRIVATE PICKPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pickpose_test(pipeline_test SOURCES object_detectors_test.cpp DEPS pickpose::pipeline pickpose_ppf_test_scene)
# The plank paper's Table 2 and Figure 16 on simulated piles (`pickpose bench planks`): piles from
# sim, the methods through this module, scores from eval.
if(TARGET pickpose::lpppf AND TARGET pickpose::sim AND TARGET pickpose::eval)
  pickpose_library(plank_benchmark SOURCES plank_benchmark.cpp DEPS pickpose::pipeline pickpose::sim pickpose::eval)
  pickpose_test(plank_benchmark_test SOURCES plank_benchmark_test.cpp DEPS pickpose::plank_benchmark)
endif()
# The real stacked-box captures of ../shared/data/palletizer (skipped when absent) with the
# shipped box configuration; eval draws the overlay.
if(TARGET pickpose::lpppf AND TARGET pickpose::eval)
  pickpose_test(pipeline_palletizer_test SOURCES palletizer_test.cpp DEPS pickpose::pipeline pickpose::eval)
endif()
