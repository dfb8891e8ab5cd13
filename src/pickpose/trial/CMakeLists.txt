# trial: closed-loop pick trials executed in the physics simulator (issue 14): the suction
# gripper as kinematic bodies in the Bullet world (suction_physics.h), the simulated plank cell
# and the detect / plan / grasp / re-image loop with a scorer that alone sees the ground truth.
if(NOT TARGET pickpose::sim OR NOT TARGET pickpose::grasp)
  return()
endif()
set(trial_sources suction_physics.cpp)
set(trial_deps pickpose::core pickpose::sim pickpose::grasp)
pickpose_library(trial
  SOURCES ${trial_sources}
  DEPS ${trial_deps})
pickpose_test(trial_suction_physics_test SOURCES suction_physics_test.cpp DEPS pickpose::trial)
