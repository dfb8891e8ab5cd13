// Tests of the software depth renderer (zbuffer.h) against a brute-force oracle that tests every
// pixel of each triangle's bounding box: the per-row intervals give the same coverage and
// depths, and culling the back faces of a closed box changes nothing.
#include "pickpose/geometry/zbuffer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pickpose/core/random.h"
#include "pickpose/core/test_support.h"

namespace pickpose {
namespace {

// Every pixel of every face's bounding box, the same arithmetic per pixel.
DepthWindow BruteForce(const Mesh& mesh, const Pose& pose, const Intrinsics& K, int margin) {
  DepthWindow win;
  std::vector<Vec3d> cam;
  std::vector<Vec2d> px;
  double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
  for (const Vec3f& v : mesh.vertices) {
    cam.push_back(pose * v.cast<double>());
    px.push_back(K.Project(cam.back()));
    umin = std::min(umin, px.back().x()); umax = std::max(umax, px.back().x());
    vmin = std::min(vmin, px.back().y()); vmax = std::max(vmax, px.back().y());
  }
  const int u0 = std::max(0, static_cast<int>(std::floor(umin)) - margin);
  const int v0 = std::max(0, static_cast<int>(std::floor(vmin)) - margin);
  const int u1 = std::min(K.width - 1, static_cast<int>(std::ceil(umax)) + margin);
  const int v1 = std::min(K.height - 1, static_cast<int>(std::ceil(vmax)) + margin);
  if (u1 < u0 || v1 < v0) return win;
  win.u0 = u0; win.v0 = v0; win.w = u1 - u0 + 1; win.h = v1 - v0 + 1;
  win.z.assign(static_cast<std::size_t>(win.w) * win.h, 0.0f);
  for (const Vec3i& f : mesh.faces) {
    const Vec2d &a = px[f[0]], &b = px[f[1]], &c = px[f[2]];
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (std::abs(area) < 1e-12) continue;
    const double iza = 1.0 / cam[f[0]].z(), izb = 1.0 / cam[f[1]].z(), izc = 1.0 / cam[f[2]].z();
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        const Vec2d p(u, v);
        const double w0 = ((b - p).x() * (c - p).y() - (b - p).y() * (c - p).x()) / area;
        const double w1 = ((c - p).x() * (a - p).y() - (c - p).y() * (a - p).x()) / area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const auto z = static_cast<float>(1.0 / (w0 * iza + w1 * izb + w2 * izc));
        float& cell = win.z[static_cast<std::size_t>(v - v0) * win.w + (u - u0)];
        if (cell == 0.0f || z < cell) cell = z;
      }
  }
  return win;
}

// A closed box (a board), faces counter-clockwise seen from outside.
Mesh Box(float x, float y, float z) { return test_support::BoxMesh(Vec3f(0.5f * x, 0.5f * y, 0.5f * z)); }

Pose RandomPose(Rng& rng) {
  const Vec3d axis = Vec3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1)).normalized();
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(rng.Uniform(0, M_PI), axis).toRotationMatrix();
  p.translation() = Vec3d(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.2, 0.2), rng.Uniform(0.8, 1.3));
  return p;
}

void ExpectSame(const DepthWindow& a, const DepthWindow& b) {
  ASSERT_EQ(a.u0, b.u0);
  ASSERT_EQ(a.v0, b.v0);
  ASSERT_EQ(a.w, b.w);
  ASSERT_EQ(a.h, b.h);
  std::size_t differ = 0, covered = 0;
  for (std::size_t i = 0; i < a.z.size(); ++i) {
    differ += a.z[i] != b.z[i];
    covered += a.z[i] > 0;
  }
  EXPECT_EQ(differ, 0u) << "of " << a.z.size() << " pixels";
  EXPECT_GT(covered, 0u);
}

TEST(Zbuffer, RowIntervalsCoverWhatEveryPixelOfTheBoxCovers) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  Rng rng(5);
  // Random triangles (an open soup, some slivers) and boxes, at random poses.
  Mesh soup;
  for (int t = 0; t < 40; ++t) {
    const Vec3f c(static_cast<float>(rng.Uniform(-0.2, 0.2)), static_cast<float>(rng.Uniform(-0.2, 0.2)), 0);
    for (int i = 0; i < 3; ++i)
      soup.vertices.push_back(c + Vec3f(static_cast<float>(rng.Uniform(-0.08, 0.08)),
                                        static_cast<float>(rng.Uniform(-0.08, 0.08)),
                                        static_cast<float>(rng.Uniform(-0.05, 0.05))));
    soup.faces.emplace_back(3 * t, 3 * t + 1, 3 * t + 2);
  }
  for (int trial = 0; trial < 20; ++trial) {
    const Pose pose = RandomPose(rng);
    ExpectSame(RenderMeshDepthWindow(soup, pose, k, 3), BruteForce(soup, pose, k, 3));
    const Mesh board = Box(0.6f, 0.1f, 0.02f);
    ExpectSame(RenderMeshDepthWindow(board, pose, k, 3), BruteForce(board, pose, k, 3));
  }
}

TEST(Zbuffer, CullingTheBackFacesOfAClosedBoxChangesNoDepth) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  Rng rng(9);
  const Mesh board = Box(0.6f, 0.1f, 0.02f), cube = Box(0.1f, 0.1f, 0.1f);
  for (int trial = 0; trial < 20; ++trial) {
    const Pose pose = RandomPose(rng);
    ExpectSame(RenderMeshDepthWindow(board, pose, k, 2, true), RenderMeshDepthWindow(board, pose, k, 2, false));
    ExpectSame(RenderMeshDepthWindow(cube, pose, k, 0, true), RenderMeshDepthWindow(cube, pose, k, 0, false));
  }
  // Culling does drop faces: the box turned inside out (faces reversed) shows its far side.
  Mesh inverted = cube;
  for (Vec3i& f : inverted.faces) std::swap(f[1], f[2]);
  const Pose pose = RandomPose(rng);
  const DepthWindow far = RenderMeshDepthWindow(inverted, pose, k, 0, true);
  const DepthWindow near = RenderMeshDepthWindow(inverted, pose, k, 0, false);
  ASSERT_EQ(far.z.size(), near.z.size());
  int deeper = 0;
  for (std::size_t i = 0; i < far.z.size(); ++i) {
    EXPECT_GE(far.z[i], near.z[i]);
    deeper += far.z[i] > near.z[i] + 0.01f;
  }
  EXPECT_GT(deeper, 100);
}

}  // namespace
}  // namespace pickpose
