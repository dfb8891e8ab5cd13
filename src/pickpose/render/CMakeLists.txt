# render: OpenGL 4.5 core through EGL (surfaceless Mesa or NVIDIA device platform) and RGB-D
# sensor models. GL/EGL headers and libraries stay private to this target (libepoxy loads the
# GL and EGL entry points).
pkg_check_modules(PICKPOSE_EPOXY REQUIRED IMPORTED_TARGET epoxy)
pkg_check_modules(PICKPOSE_EGL REQUIRED IMPORTED_TARGET egl)

pickpose_library(render
  SOURCES renderer_egl.cpp sensor.cpp
  DEPS pickpose::core
  PRIVATE_DEPS PkgConfig::PICKPOSE_EPOXY PkgConfig::PICKPOSE_EGL)

pickpose_test(render_renderer_test SOURCES renderer_egl_test.cpp DEPS pickpose::render)

# The real-scene quantisation check reads a PCD file through the io module when it exists.
set(PICKPOSE_RENDER_SENSOR_TEST_DEPS pickpose::render)
if(TARGET pickpose::io)
  list(APPEND PICKPOSE_RENDER_SENSOR_TEST_DEPS pickpose::io)
endif()
pickpose_test(render_sensor_test SOURCES sensor_test.cpp DEPS ${PICKPOSE_RENDER_SENSOR_TEST_DEPS})
if(TARGET pickpose::io AND TARGET render_sensor_test)
  target_compile_definitions(render_sensor_test PRIVATE PICKPOSE_RENDER_TEST_HAS_IO=1)
endif()
