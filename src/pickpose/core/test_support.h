// pickpose/core/test_support.h: fixtures shared by the tests and benchmarks of every module.
// Not part of the library API: include it only from *_test.cpp, bench/ and test scene helpers.
#pragma once

#include <cmath>

#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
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

// A uniformly distributed unit vector (rejection sampling in the unit ball, |v| > 0.1).
inline Vec3d RandomUnit(Rng& rng) {
  for (;;) {
    const Vec3d v(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    if (v.norm() > 0.1 && v.norm() <= 1.0) return v.normalized();
  }
}

// A random camera_from_object: any rotation (random axis, angle 0..pi), the object 0.6-1.2 m in
// front of the camera within +-0.2 m of the optical axis.
inline Pose RandomPose(Rng& rng) {
  return MakePose(AxisAngle(RandomUnit(rng), rng.Uniform(0, M_PI)),
                  Vec3d(rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2), rng.Uniform(0.6, 1.2)));
}

// A UV sphere of `radius` (metres) centred at the origin: `stacks` rings from pole (+z) to pole,
// `slices` vertices a ring, faces counter-clockwise from outside, no degenerate faces at the
// poles, no normals.
inline Mesh SphereMesh(float radius, int stacks, int slices) {
  Mesh m;
  for (int i = 0; i <= stacks; ++i) {
    const double theta = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double phi = 2 * M_PI * j / slices;
      m.vertices.emplace_back(radius * std::sin(theta) * std::cos(phi), radius * std::sin(theta) * std::sin(phi),
                              radius * std::cos(theta));
    }
  }
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      const int a = i * slices + j, b = i * slices + (j + 1) % slices;
      const int c = a + slices, d = b + slices;
      if (i > 0) m.faces.emplace_back(a, c, b);
      if (i + 1 < stacks) m.faces.emplace_back(b, c, d);
    }
  return m;
}

}  // namespace pickpose::test_support
