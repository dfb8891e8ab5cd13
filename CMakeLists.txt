cmake_minimum_required(VERSION 3.22)
project(pickpose VERSION 0.1.0 LANGUAGES CXX C)

# A default build type only when the user gave none (never override the user's choice).
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(PICKPOSE_BUILD_TESTS "Build unit and end-to-end tests" ON)
option(PICKPOSE_BUILD_BENCHMARKS "Build benchmark executables" ON)
option(PICKPOSE_BUILD_PEER_BENCHMARKS "Build benchmarks against Open3D / OpenCV (heavy)" OFF)
option(PICKPOSE_BUILD_SIM "Build the simulator (Bullet, KDL, EGL)" ON)
option(PICKPOSE_BUILD_APPS "Build the pickpose CLI (needs every module)" ON)
# libFuzzer harnesses (fuzz/, clang only; docs/hardening.md). They instrument the modules they use.
option(PICKPOSE_BUILD_FUZZERS "Build the libFuzzer harnesses in fuzz/ (clang)" OFF)
# The modules built, lowest layer first. A subset serves the sanitizer job (scripts/test-sanitize)
# and the fuzz build, which leave out the libtorch / simulator modules.
set(PICKPOSE_ALL_MODULES io geometry eval ppf render sim learn lpppf keypoints judge calib grasp trial pipeline server)
# Empty means all, so that a build folder configured before a module was added still builds it.
set(PICKPOSE_MODULES "" CACHE STRING "Modules to build (empty: all; else a subset of: ${PICKPOSE_ALL_MODULES})")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(PickposeHelpers)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(absl REQUIRED)  # flat_hash_map for voxel grids and hash indexes
find_package(PkgConfig REQUIRED)

# Shared data (real captures) lives beside the repository: ../shared/data
# (-DPICKPOSE_SHARED_DATA=... points a build elsewhere, e.g. a worktree outside the checkout.)
get_filename_component(PICKPOSE_SHARED_DATA_DEFAULT "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" ABSOLUTE)
set(PICKPOSE_SHARED_DATA "${PICKPOSE_SHARED_DATA_DEFAULT}" CACHE PATH "Folder with the shared real data")

if(PICKPOSE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Layers, lowest first; each folder is one library target pickpose::<module>.
add_subdirectory(src/pickpose/core)
set(PICKPOSE_BUILT_MODULES ${PICKPOSE_MODULES})
if(NOT PICKPOSE_BUILT_MODULES)
  set(PICKPOSE_BUILT_MODULES ${PICKPOSE_ALL_MODULES})
endif()
foreach(module ${PICKPOSE_ALL_MODULES})
  if(module IN_LIST PICKPOSE_BUILT_MODULES AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/pickpose/${module}/CMakeLists.txt)
    add_subdirectory(src/pickpose/${module})
  endif()
endforeach()
if(PICKPOSE_BUILD_APPS)
  add_subdirectory(apps/pickpose)
endif()
if(PICKPOSE_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(PICKPOSE_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
