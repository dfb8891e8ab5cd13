# eval: pose errors, BOP scoring and ICP refinement of result files. Needs io (BOP reader) and
# geometry (kd-tree, ICP); until both modules provide them the folder is skipped, so that a
# partial tree still configures and links.
set(PICKPOSE_EVAL_DEPS_READY FALSE)
if(TARGET pickpose_io AND TARGET pickpose_geometry)
  get_target_property(_pickpose_io_sources pickpose_io SOURCES)
  get_target_property(_pickpose_geometry_sources pickpose_geometry SOURCES)
  if("${_pickpose_io_sources}" MATCHES "bop" AND "${_pickpose_geometry_sources}" MATCHES "icp")
    set(PICKPOSE_EVAL_DEPS_READY TRUE)
  endif()
endif()

if(PICKPOSE_EVAL_DEPS_READY)
  pickpose_library(eval
    SOURCES pose_error.cpp evaluate.cpp refine.cpp overlay.cpp
    DEPS pickpose::core pickpose::io pickpose::geometry)
  pickpose_test(eval_pose_error_test SOURCES pose_error_test.cpp DEPS pickpose::eval)
  pickpose_test(eval_evaluate_test SOURCES evaluate_test.cpp DEPS pickpose::eval)
  pickpose_test(eval_refine_test SOURCES refine_test.cpp DEPS pickpose::eval)
endif()
