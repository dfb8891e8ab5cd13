# server: `pickpose serve`, the perception server (HTTP/JSON, server-sent events, the live
# viewer, Prometheus metrics) over the pipeline's depth methods (issue 15; docs/server.md).
if(NOT TARGET pickpose::pipeline OR NOT TARGET pickpose::judge OR NOT TARGET pickpose::grasp)
  return()
endif()
pkg_check_modules(HTTPLIB IMPORTED_TARGET GLOBAL cpp-httplib)
if(NOT HTTPLIB_FOUND)
  message(STATUS "cpp-httplib not found (libcpp-httplib-dev): pickpose serve is not built")
  return()
endif()
pickpose_library(server
  SOURCES request.cpp service.cpp metrics.cpp page.cpp openapi.cpp server.cpp
  DEPS pickpose::core pickpose::io pickpose::geometry pickpose::eval pickpose::pipeline pickpose::judge pickpose::grasp
       nlohmann_json::nlohmann_json
  PRIVATE_DEPS PkgConfig::HTTPLIB)
target_compile_definitions(pickpose_server PRIVATE PICKPOSE_VERSION="${PROJECT_VERSION}"
  PICKPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The keypoint (RGB) method when the keypoint network is built (libtorch).
if(TARGET pickpose::keypoints_net)
  target_link_libraries(pickpose_server PRIVATE pickpose::keypoints_net pickpose::keypoints)
  target_compile_definitions(pickpose_server PRIVATE PICKPOSE_SERVER_KEYPOINTS=1)
endif()
pickpose_test(server_request_test SOURCES request_test.cpp DEPS pickpose::server)
pickpose_test(server_test SOURCES server_test.cpp DEPS pickpose::server pickpose_ppf_test_scene PkgConfig::HTTPLIB)
