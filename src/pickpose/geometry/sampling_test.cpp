#include "pickpose/geometry/sampling.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/geometry/rounding.h"
#include "pickpose/core/random.h"
#include "pickpose/core/test_support.h"

namespace pickpose {
namespace {

// Axis-aligned box [0, sx] x [0, sy] x [0, sz], counter-clockwise faces seen from outside.
Mesh Box(float sx, float sy, float sz) {
  Mesh m;
  for (int i = 0; i < 8; ++i) m.vertices.push_back(Vec3f((i & 1) * sx, ((i >> 1) & 1) * sy, ((i >> 2) & 1) * sz));
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.faces.push_back(Vec3i(q[0], q[1], q[2]));
    m.faces.push_back(Vec3i(q[0], q[2], q[3]));
  }
  return m;
}

TEST(SurfaceArea, BoxAndEmptyMesh) {
  const Mesh box = test_support::BoxMesh(Vec3f(0.05f, 0.1f, 0.2f));  // half sizes
  EXPECT_NEAR(SurfaceArea(box), 8 * (0.05 * 0.1 + 0.05 * 0.2 + 0.1 * 0.2), 1e-6);
  EXPECT_EQ(SurfaceArea(Mesh{}), 0.0);
}

TEST(SampleSurface, PointsOnFacesOutwardNormalsAreaWeighted) {
  const Mesh box = Box(0.1f, 0.2f, 0.4f);
  Rng rng(1);
  const PointCloud s = SampleSurface(box, 40000, rng);
  ASSERT_EQ(s.size(), 40000u);
  ASSERT_TRUE(s.HasNormals());
  const Vec3f centre(0.05f, 0.1f, 0.2f);
  int on_xy = 0;  // faces z = 0 and z = 0.4: area 2 * 0.02 of the total 2 * (0.02 + 0.04 + 0.08) = 0.28
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vec3f& p = s.points[i];
    const Vec3f& n = s.normals[i];
    EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
    EXPECT_GT(n.dot(p - centre), 0.0f);  // outwards
    // On the face the normal names.
    const int axis = std::abs(n.x()) > 0.5f ? 0 : (std::abs(n.y()) > 0.5f ? 1 : 2);
    const float extent[3] = {0.1f, 0.2f, 0.4f};
    EXPECT_NEAR(p[axis], n[axis] > 0 ? extent[axis] : 0.0f, 1e-6f);
    on_xy += axis == 2;
  }
  EXPECT_NEAR(on_xy / 40000.0, 0.04 / 0.28, 0.01);
  // Deterministic for a given seed.
  Rng again(1);
  const PointCloud t = SampleSurface(box, 40000, again);
  EXPECT_EQ(t.points, s.points);
}

TEST(SampleSurface, ColoursFromVerticesAndTexture) {
  Mesh box = Box(1, 1, 1);
  box.colors.assign(8, Rgb8(10, 200, 30));
  Rng rng(2);
  PointCloud s = SampleSurface(box, 100, rng);
  ASSERT_TRUE(s.HasColors());
  for (const Rgb8& c : s.colors) EXPECT_EQ(c, Rgb8(10, 200, 30));
  // Texture: left half red, right half blue; uv.x = vertex x.
  box.colors.clear();
  box.texture = ImageU8(4, 2, 3, 0);
  for (int v = 0; v < 2; ++v)
    for (int u = 0; u < 4; ++u) box.texture.At(u, v, u < 2 ? 0 : 2) = 255;
  for (const Vec3f& p : box.vertices) box.uvs.push_back(Vec2f(p.x(), 0.5f));
  s = SampleSurface(box, 2000, rng);
  ASSERT_TRUE(s.HasColors());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (std::abs(s.points[i].x() - 0.5f) < 0.01f) continue;
    EXPECT_EQ(s.colors[i], s.points[i].x() < 0.5f ? Rgb8(255, 0, 0) : Rgb8(0, 0, 255));
  }
}

TEST(SampleSurface, BadMeshesThrow) {
  Rng rng(3);
  Mesh none;
  none.vertices = {Vec3f::Zero()};
  EXPECT_THROW(SampleSurface(none, 10, rng), Error);
  Mesh flat;
  flat.vertices = {Vec3f::Zero(), Vec3f::UnitX(), Vec3f::UnitX() * 2};
  flat.faces = {Vec3i(0, 1, 2)};
  EXPECT_THROW(SampleSurface(flat, 10, rng), Error);
  flat.faces = {Vec3i(0, 1, 7)};
  EXPECT_THROW(SampleSurface(flat, 10, rng), Error);
  EXPECT_THROW(SampleSurfaceSpacing(Box(1, 1, 1), 0.0, rng), Error);
  EXPECT_THROW(SampleSurfaceSpacing(Box(1, 1, 1), 1e-6, rng), Error);  // too many samples
}

TEST(SampleSurfaceSpacing, PointsKeepTheirDistanceAndCoverTheSurface) {
  const Mesh box = Box(0.1f, 0.1f, 0.1f);
  Rng rng(4);
  const double spacing = 0.005;
  const PointCloud s = SampleSurfaceSpacing(box, spacing, rng);
  const KdTree tree(s.points);
  std::vector<int> idx;
  std::vector<float> d2;
  for (const Vec3f& p : s.points) {
    tree.Knn(p, 2, idx, d2);
    EXPECT_GE(std::sqrt(d2[1]), spacing * 0.999);
  }
  // Coverage: every dense sample lies within 'spacing' of a kept point.
  Rng other(5);
  const PointCloud dense = SampleSurface(box, 5000, other);
  for (const Vec3f& p : dense.points) {
    float e = 0;
    tree.Nearest(p, &e);
    EXPECT_LT(std::sqrt(e), spacing * 1.3);  // dart throwing is not maximal
  }
  EXPECT_GT(s.size(), 0.06 / (spacing * spacing) * 0.5);
}

TEST(Diameter, MatchesBruteForce) {
  EXPECT_EQ(Diameter({}), 0);
  EXPECT_EQ(Diameter({Vec3f(1, 2, 3)}), 0);
  EXPECT_NEAR(Diameter({Vec3f(0, 0, 0), Vec3f(3, 4, 0), Vec3f::Constant(NAN)}), 5.0, 1e-9);
  Rng rng(6);
  for (int n : {500, 6000}) {
    std::vector<Vec3f> p;
    for (int i = 0; i < n; ++i) p.push_back(Vec3f(rng.Uniform(-0.3, 0.3), rng.Normal(0, 0.05), rng.Uniform(0, 0.1)));
    double brute = 0;
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) brute = std::max(brute, (p[i] - p[j]).cast<double>().norm());
    const double d = Diameter(p);
    EXPECT_LE(d, brute + 1e-6);
    EXPECT_GE(d, brute * 0.996) << n;
  }
}

TEST(VisibleModelPoints, BackFacesAndOccludedPointsAreHidden) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  // Two spheres, one behind the other along the optical axis.
  const Mesh sphere = test_support::SphereMesh(0.05f, 40, 80);
  Rng rng(7);
  PointCloud front = SampleSurface(sphere, 6000, rng);
  PointCloud model = front;
  for (std::size_t i = 0; i < front.size(); ++i) {
    model.points.push_back(front.points[i] + Vec3f(0.06f, 0, 0.2f));
    model.normals.push_back(front.normals[i]);
  }
  model.width = static_cast<int>(model.size());
  const Pose camera_from_model = MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.6));
  const std::vector<int> visible = VisibleModelPoints(model, camera_from_model, k);
  int front_facing = 0;
  for (int i = 0; i < 6000; ++i) {
    front_facing += model.normals[i].dot((camera_from_model * model.points[i].cast<double>()).cast<float>()) < 0;
  }
  int front_visible = 0, back_visible_hidden = 0, back_visible_free = 0, wrong_face = 0;
  for (int i : visible) {
    const Vec3f p = (camera_from_model * model.points[i].cast<double>()).cast<float>();
    wrong_face += model.normals[i].dot(p) >= 0;
    if (i < 6000) {
      ++front_visible;
    } else {
      // Behind the front sphere: hidden when its ray passes through the front sphere's disc.
      const Vec3f ray = p / p.z();
      const Vec3f centre(0, 0, 0.6f);
      const float dist = (ray * centre.dot(ray) / ray.squaredNorm() - centre).norm();
      // (near the limb, 0.045 to 0.05, the grazing front surface is sampled sparsely)
      if (dist < 0.045f) ++back_visible_hidden;
      else ++back_visible_free;
    }
  }
  EXPECT_EQ(wrong_face, 0);
  // Front-facing points of the near sphere are visible, except at grazing angles where several
  // points share a pixel and differ in depth by more than the tolerance.
  EXPECT_GT(front_visible, 0.7 * front_facing);
  EXPECT_LE(front_visible, front_facing);
  EXPECT_EQ(back_visible_hidden, 0) << front_visible << " of " << front_facing << ", back free " << back_visible_free;
  EXPECT_GT(back_visible_free, 100);  // the rim of the far sphere shows around the near one
  EXPECT_GT(back_visible_hidden + back_visible_free, 0);
  // Everything outside the image or behind the camera is invisible.
  EXPECT_TRUE(VisibleModelPoints(model, MakePose(Mat3d::Identity(), Vec3d(0, 0, -1)), k).empty());
  EXPECT_TRUE(VisibleModelPoints(model, MakePose(Mat3d::Identity(), Vec3d(5, 0, 0.5)), k).empty());
  EXPECT_TRUE(VisibleModelPoints(PointCloud{}, camera_from_model, k).empty());
  EXPECT_THROW(VisibleModelPoints(model, camera_from_model, Intrinsics{}), Error);
}

// The projections' inline rounding must round exactly as static_cast<int>(std::lround(x)).
TEST(RoundToInt, SameAsLround) {
  std::vector<double> values = {0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994, -0.49999999999999994,
                                639.5, 479.49999, 1e9, -1e9, 3e9, -3e9, 1e300, std::nan("")};
  Rng rng(4);
  for (int i = 0; i < 100000; ++i) values.push_back(rng.Uniform(-2000, 2000));
  for (int i = -4000; i <= 4000; ++i) values.push_back(i * 0.25);
  for (double x : values) {
    if (std::isfinite(x) && std::abs(x) < 1e9) {  // lround is unspecified beyond long; compare where defined
      EXPECT_EQ(RoundToInt(x), static_cast<int>(std::lround(x))) << x;
    }
    const float xf = static_cast<float>(x);
    if (std::isfinite(xf) && std::abs(xf) < 1e9f) {
      EXPECT_EQ(RoundToInt(xf), static_cast<int>(std::lround(xf))) << xf;
      EXPECT_EQ(RoundToInt(std::nextafter(xf, 0.0f)), static_cast<int>(std::lround(std::nextafter(xf, 0.0f)))) << xf;
    }
  }
  EXPECT_EQ(RoundToInt(0.49999997f), 0);  // x + 0.5f would round up to 1 in float
}

}  // namespace
}  // namespace pickpose
