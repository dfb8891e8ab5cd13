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

// An axis-aligned box with half extents h (metres), centred at the origin, with per-face
// vertices, flat outward normals, uvs 0..1 over each face, faces counter-clockwise from outside.
inline Mesh BoxMesh(const Vec3f& h) {
  Mesh m;
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      Vec3f n = Vec3f::Zero();
      n[axis] = static_cast<float>(sign);
      const int base = static_cast<int>(m.vertices.size());
      const float corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& c : corners) {
        Vec3f p;
        p[axis] = sign * h[axis];
        p[a] = c[0] * h[a];
        p[b] = c[1] * h[b];
        m.vertices.push_back(p);
        m.normals.push_back(n);
        m.uvs.emplace_back((c[0] + 1) / 2, (c[1] + 1) / 2);
      }
      if (sign > 0) {
        m.faces.emplace_back(base, base + 1, base + 2);
        m.faces.emplace_back(base, base + 2, base + 3);
      } else {
        m.faces.emplace_back(base, base + 2, base + 1);
        m.faces.emplace_back(base, base + 3, base + 2);
      }
    }
  }
  return m;
}

}  // namespace pickpose::test_support
