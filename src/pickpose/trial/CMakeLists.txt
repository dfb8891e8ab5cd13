# trial: closed-loop pick trials executed in the physics simulator (issue 14): the suction
# gripper and the 2F-85 as kinematic bodies in the Bullet world (suction_physics.h, jaw_physics.h), the simulated plank cell
# (plank_cell.h) and the detect / plan / grasp / re-image loop with a scorer that alone sees the
# ground truth (plank_trial.h).
if(NOT TARGET pickpose::sim OR NOT TARGET pickpose::grasp)
  return()
endif()
set(trial_sources suction_physics.cpp push_physics.cpp jaw_physics.cpp)
set(trial_deps pickpose::core pickpose::sim pickpose::grasp)
if(TARGET pickpose::render AND TARGET pickpose::eval AND PICKPOSE_SIM_GENERATOR)
  list(APPEND trial_sources capture.cpp plank_cell.cpp plank_trial.cpp records.cpp object_cell.cpp object_trial.cpp)
  list(APPEND trial_deps pickpose::render pickpose::eval pickpose::geometry pickpose::io nlohmann_json::nlohmann_json)
  if(TARGET pickpose::judge)
    list(APPEND trial_deps pickpose::judge)
  else()
    list(REMOVE_ITEM trial_sources object_cell.cpp object_trial.cpp)
  endif()
  set(PICKPOSE_TRIAL_CELLS ON)
endif()
pickpose_library(trial
  SOURCES ${trial_sources}
  DEPS ${trial_deps})
pickpose_test(trial_suction_physics_test SOURCES suction_physics_test.cpp DEPS pickpose::trial)
pickpose_test(trial_push_physics_test SOURCES push_physics_test.cpp DEPS pickpose::trial)
pickpose_test(trial_jaw_physics_test SOURCES jaw_physics_test.cpp DEPS pickpose::trial)
if(PICKPOSE_TRIAL_CELLS)
  pickpose_test(trial_plank_test SOURCES plank_trial_test.cpp DEPS pickpose::trial)
  if(TARGET pickpose::judge)
    pickpose_test(trial_object_test SOURCES object_trial_test.cpp DEPS pickpose::trial)
  endif()
endif()
