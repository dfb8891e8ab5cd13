# grasp: grasp planning from an estimated pose, the model and the measured depth (issue 14):
# the plank paper's six-cup suction gripper (suction.h) and the PVNet paper's Robotiq 2F-85
# (parallel_jaw.h). Pure geometry: no simulator, so a cell
# links it without Bullet or EGL.
pickpose_library(grasp
  SOURCES suction.cpp push.cpp parallel_jaw.cpp
  DEPS pickpose::core pickpose::geometry)

pickpose_test(grasp_suction_test SOURCES suction_test.cpp DEPS pickpose::grasp)
pickpose_test(grasp_push_test SOURCES push_test.cpp DEPS pickpose::grasp)
pickpose_test(grasp_parallel_jaw_test SOURCES parallel_jaw_test.cpp DEPS pickpose::grasp)
