find_package(nanoflann QUIET)
find_package(OpenMP)
set(PICKPOSE_GEOMETRY_PRIVATE_DEPS absl::flat_hash_map)
if(TARGET nanoflann::nanoflann)
  list(APPEND PICKPOSE_GEOMETRY_PRIVATE_DEPS nanoflann::nanoflann)
endif()
if(OpenMP_CXX_FOUND)
  list(APPEND PICKPOSE_GEOMETRY_PRIVATE_DEPS OpenMP::OpenMP_CXX)
endif()

pickpose_library(geometry
  SOURCES kdtree.cpp cloud.cpp sampling.cpp normals.cpp segmentation.cpp icp.cpp zbuffer.cpp
  DEPS pickpose::core
  PRIVATE_DEPS ${PICKPOSE_GEOMETRY_PRIVATE_DEPS})

# The organised normals' per-pixel loops are branch-free selects over float / double arrays; GCC
# and Clang vectorise them only when comparisons and sqrt may be assumed not to trap or set errno
# (neither changes any computed value; unlike -ffast-math, IEEE arithmetic is kept).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_source_files_properties(normals.cpp PROPERTIES COMPILE_OPTIONS "-fno-trapping-math;-fno-math-errno")
endif()

pickpose_test(geometry_kdtree_test SOURCES kdtree_test.cpp DEPS pickpose::geometry)
pickpose_test(geometry_cloud_test SOURCES cloud_test.cpp DEPS pickpose::geometry)
pickpose_test(geometry_normals_test SOURCES normals_test.cpp DEPS pickpose::geometry)
if(TARGET pickpose::io AND TARGET geometry_normals_test)
  target_link_libraries(geometry_normals_test PRIVATE pickpose::io)
  target_compile_definitions(geometry_normals_test PRIVATE PICKPOSE_TEST_WITH_IO=1)
endif()
pickpose_test(geometry_sampling_test SOURCES sampling_test.cpp DEPS pickpose::geometry)
pickpose_test(geometry_segmentation_test SOURCES segmentation_test.cpp DEPS pickpose::geometry)
if(TARGET pickpose::io AND TARGET geometry_segmentation_test)
  target_link_libraries(geometry_segmentation_test PRIVATE pickpose::io)
  target_compile_definitions(geometry_segmentation_test PRIVATE PICKPOSE_TEST_WITH_IO=1)
endif()
pickpose_test(geometry_zbuffer_test SOURCES zbuffer_test.cpp DEPS pickpose::geometry)
pickpose_test(geometry_icp_test SOURCES icp_test.cpp DEPS pickpose::geometry)
if(TARGET pickpose::io AND TARGET geometry_icp_test)
  target_link_libraries(geometry_icp_test PRIVATE pickpose::io)
  target_compile_definitions(geometry_icp_test PRIVATE PICKPOSE_TEST_WITH_IO=1)
endif()
# NaN / inf / zero depth, coincident points, 1-point clouds, far points (docs/hardening.md).
pickpose_test(geometry_robustness_test SOURCES robustness_test.cpp DEPS pickpose::geometry)
