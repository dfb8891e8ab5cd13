# pickpose::io: file formats (PLY, PCD, OBJ, PNG, JPEG, BOP datasets, result CSV, config files).
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(tinyobjloader REQUIRED)
# liblzf ships neither pkg-config nor CMake files on Debian.
find_path(LZF_INCLUDE_DIR lzf.h PATH_SUFFIXES liblzf REQUIRED)
find_library(LZF_LIBRARY lzf REQUIRED)
if(NOT TARGET pickpose_lzf)
  add_library(pickpose_lzf INTERFACE)
  target_include_directories(pickpose_lzf INTERFACE ${LZF_INCLUDE_DIR})
  target_link_libraries(pickpose_lzf INTERFACE ${LZF_LIBRARY})
endif()

pickpose_library(io
  SOURCES file_util.cpp mesh_util.cpp ply_io.cpp pcd_io.cpp mesh_io.cpp image_io.cpp bop.cpp
    config.cpp output.cpp
  DEPS pickpose::core nlohmann_json::nlohmann_json
  PRIVATE_DEPS PNG::PNG JPEG::JPEG pickpose_lzf tinyobjloader::tinyobjloader yaml-cpp)

pickpose_test(io_mesh_io_test SOURCES mesh_io_test.cpp DEPS pickpose::io)
pickpose_test(io_image_io_test SOURCES image_io_test.cpp DEPS pickpose::io PNG::PNG)
pickpose_test(io_bop_test SOURCES bop_test.cpp DEPS pickpose::io)
pickpose_test(io_config_test SOURCES config_test.cpp DEPS pickpose::io)
pickpose_test(io_fuzz_test SOURCES fuzz_test.cpp DEPS pickpose::io)
