// pickpose/grasp/test_util.h: shared helpers of the grasp tests (and the trial tests that plan
// on boards). Not part of the library API: include it only from *_test.cpp.
#pragma once

#include "pickpose/core/types.h"

namespace pickpose::grasp_test {

// The box of a board l x w x t (m) centred on its frame's origin, x along its length: the
// plank model's bounds (600 x 100 x 20 mm by default).
inline Bounds PlankBounds(double l = 0.6, double w = 0.1, double t = 0.02) {
  Bounds b;
  b.Extend(Vec3f(static_cast<float>(-l / 2), static_cast<float>(-w / 2), static_cast<float>(-t / 2)));
  b.Extend(Vec3f(static_cast<float>(l / 2), static_cast<float>(w / 2), static_cast<float>(t / 2)));
  return b;
}

}  // namespace pickpose::grasp_test
