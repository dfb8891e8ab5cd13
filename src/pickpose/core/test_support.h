// pickpose/core/test_support.h: fixtures shared by the tests and benchmarks of every module.
// Not part of the library API: include it only from *_test.cpp, bench/ and test scene helpers.
#pragma once

#include "pickpose/core/types.h"

namespace pickpose::test_support {

// The Kinect of the LM-O test images (BOP lmo camera.json; also ../shared/data/lmo/camera.json).
inline Intrinsics LmoKinectIntrinsics() {
  Intrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = 572.4114;
  k.fy = 573.57043;
  k.cx = 325.2611;
  k.cy = 242.04899;
  return k;
}

}  // namespace pickpose::test_support
