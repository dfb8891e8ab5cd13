# learn: patch sampling and the plank paper's convolutional autoencoder (libtorch, trained in C++).
# Without libtorch (Debian's libtorch-dev) the module and everything that needs it are skipped.
find_package(Torch QUIET)
if(NOT Torch_FOUND)
  message(STATUS "libtorch not found: the learn module (patch autoencoder, LPPPF) is not built")
  return()
endif()
pickpose_library(learn
  SOURCES patch.cpp autoencoder.cpp patch_dataset.cpp
  DEPS pickpose::core pickpose::io pickpose::geometry
  PRIVATE_DEPS ${TORCH_LIBRARIES})
# libtorch's flags (e.g. -D_GLIBCXX_USE_CXX11_ABI) stay inside this target: the public header
# has no torch types.
pickpose_test(learn_patch_test SOURCES patch_test.cpp DEPS pickpose::learn)
pickpose_test(learn_autoencoder_test SOURCES autoencoder_test.cpp DEPS pickpose::learn)
