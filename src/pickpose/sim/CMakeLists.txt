# The simulator: scene content, Bullet piles, arm kinematics (urdfdom + KDL), BOP generation.
if(NOT PICKPOSE_BUILD_SIM)
  return()
endif()

pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet)  # the float build, never bullet-float64
find_package(orocos_kdl REQUIRED)
find_package(urdfdom REQUIRED)

set(sim_sources content.cpp physics.cpp world.cpp arm.cpp)
set(sim_deps pickpose::core)
# Dataset generation needs the io and render modules; built as soon as both exist.
if(TARGET pickpose::io AND TARGET pickpose::render AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/generator.cpp)
  list(APPEND sim_sources textures.cpp clutter.cpp generator.cpp packaging.cpp)
  list(APPEND sim_deps pickpose::io pickpose::render)
  set(PICKPOSE_SIM_GENERATOR ON)
  set(PICKPOSE_SIM_GENERATOR ON PARENT_SCOPE)  # modules above (trial) build their cells on it
endif()
if(TARGET pickpose::geometry)
  list(APPEND sim_deps pickpose::geometry)
endif()

pickpose_library(sim
  SOURCES ${sim_sources}
  DEPS ${sim_deps}
  PRIVATE_DEPS PkgConfig::BULLET ${orocos_kdl_LIBRARIES} ${urdfdom_LIBRARIES})
target_include_directories(pickpose_sim SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS} ${urdfdom_INCLUDE_DIRS})
if(PICKPOSE_SIM_GENERATOR)
  target_compile_definitions(pickpose_sim PUBLIC PICKPOSE_SIM_GENERATOR=1)
endif()

pickpose_test(sim_content_test SOURCES content_test.cpp DEPS pickpose::sim)
pickpose_test(sim_physics_test SOURCES physics_test.cpp DEPS pickpose::sim)
pickpose_test(sim_world_test SOURCES world_test.cpp DEPS pickpose::sim)
pickpose_test(sim_arm_test SOURCES arm_test.cpp DEPS pickpose::sim)
if(PICKPOSE_SIM_GENERATOR)
  pickpose_test(sim_textures_test SOURCES textures_test.cpp DEPS pickpose::sim)
  pickpose_test(sim_generator_test SOURCES generator_test.cpp DEPS pickpose::sim)
  pickpose_test(sim_clutter_test SOURCES clutter_test.cpp DEPS pickpose::sim)
  pickpose_test(sim_packaging_test SOURCES packaging_test.cpp DEPS pickpose::sim)
endif()
if(PICKPOSE_SIM_GENERATOR)
  # The picture of docs/simulator.md "Clutter mode" (simulated and real frames side by side).
  add_executable(clutter_figure clutter_figure.cpp)
  target_link_libraries(clutter_figure PRIVATE pickpose::io)
  set_target_properties(clutter_figure PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endif()
