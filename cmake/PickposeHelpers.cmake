# pickpose_library(NAME SOURCES ... DEPS ...): one library target per module, alias pickpose::NAME,
# warnings on this target only.
function(pickpose_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(pickpose_${name} ${ARG_SOURCES})
  add_library(pickpose::${name} ALIAS pickpose_${name})
  target_include_directories(pickpose_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>)
  target_link_libraries(pickpose_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(pickpose_${name} PRIVATE -Wall -Wextra -Wno-unused-parameter)
endfunction()

# pickpose_test(NAME SOURCES ... DEPS ...): a GoogleTest executable registered with CTest.
# Tests get PICKPOSE_SHARED_DATA (the ../shared/data folder) as a compile definition.
function(pickpose_test name)
  if(NOT PICKPOSE_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    PICKPOSE_SHARED_DATA="${PICKPOSE_SHARED_DATA}"
    PICKPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    PICKPOSE_BINARY_DIR="${PROJECT_BINARY_DIR}")
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
endfunction()
