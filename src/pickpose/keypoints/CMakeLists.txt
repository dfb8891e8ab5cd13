# keypoints: PVNet's geometric stages (seed 001 Sec. 3.2): model keypoints with the mesh's sha256,
# RANSAC voting in a vector field (Eq. 2-3), uncertainty PnP (Eq. 4), mask check (Eq. 5), crop windows.
# OpenCV (solvePnP) and Ceres appear only in pnp.cpp, OpenSSL only in keypoints.cpp
# (scripts/install-deps installs all three).
find_package(OpenCV QUIET COMPONENTS core calib3d)
find_package(Ceres QUIET)
find_package(OpenSSL QUIET)
if(NOT OpenCV_FOUND OR NOT Ceres_FOUND OR NOT OpenSSL_FOUND)
  message(STATUS "keypoints module not built: needs OpenCV calib3d (${OpenCV_FOUND}), Ceres (${Ceres_FOUND}) "
                 "and OpenSSL libcrypto (${OPENSSL_FOUND}); run scripts/install-deps")
  return()
endif()

pickpose_library(keypoints
  SOURCES keypoints.cpp voting.cpp pnp.cpp mask_check.cpp keypoint_pose.cpp crop.cpp
  DEPS pickpose::core pickpose::geometry
  PRIVATE_DEPS opencv_core opencv_calib3d Ceres::ceres OpenSSL::Crypto)

pickpose_test(keypoints_keypoints_test SOURCES keypoints_test.cpp DEPS pickpose::keypoints pickpose::io)
pickpose_test(keypoints_voting_test SOURCES voting_test.cpp DEPS pickpose::keypoints)
pickpose_test(keypoints_pnp_test SOURCES pnp_test.cpp DEPS pickpose::keypoints)
pickpose_test(keypoints_mask_check_test SOURCES mask_check_test.cpp DEPS pickpose::keypoints pickpose::io)
pickpose_test(keypoints_pose_test SOURCES keypoint_pose_test.cpp DEPS pickpose::keypoints pickpose::io)
pickpose_test(keypoints_crop_test SOURCES crop_test.cpp DEPS pickpose::keypoints)

# keypoints_net: the keypoint network (libtorch, network.cpp only), its training samples from a
# BOP dataset and the two-pass detector. libtorch's flags stay inside this target: its headers
# have no torch types. Without libtorch (Debian's libtorch-dev) it is not built.
find_package(Torch QUIET)
if(NOT Torch_FOUND)
  message(STATUS "libtorch not found: the keypoint network (keypoints_net) is not built")
  return()
endif()
pickpose_library(keypoints_net
  SOURCES network.cpp training_data.cpp detector.cpp
  DEPS pickpose::keypoints pickpose::io
  PRIVATE_DEPS ${TORCH_LIBRARIES})
# The shipped weights (data/weights/) are found beside the sources, as the demo's data.
target_compile_definitions(pickpose_keypoints_net PRIVATE PICKPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pickpose_test(keypoints_network_test SOURCES network_test.cpp DEPS pickpose::keypoints_net pickpose::io)
