// Tests of the patch sampler (patch.h): orientation invariance, masking, and the oracle that a
// scene patch of a textured plane equals the scan patch of its textured mesh.
#include "pickpose/learn/patch.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"

namespace pickpose {
namespace {

// Wood-like grey texture on the plane: stripes across `angle` plus a slower second pattern.
float Texture(double x, double y, double angle) {
  const double a = std::cos(angle) * x + std::sin(angle) * y, b = -std::sin(angle) * x + std::cos(angle) * y;
  return static_cast<float>(0.5 + 0.3 * std::sin(b * 2 * M_PI / 0.012) + 0.15 * std::sin(a * 2 * M_PI / 0.05 + 0.3 * b * 100));
}

double PatchDistance(std::vector<float> a, const std::vector<float>& b) {
  double direct = 0, flipped = 0;
  for (std::size_t i = 0; i < a.size(); ++i) direct += std::abs(a[i] - b[i]);
  FlipPatch(a.data(), static_cast<int>(a.size()));
  for (std::size_t i = 0; i < a.size(); ++i) flipped += std::abs(a[i] - b[i]);
  return std::min(direct, flipped) / static_cast<double>(a.size());
}

TEST(Patch, OrientationFollowsTheTexture) {
  PatchOptions o;
  std::vector<float> p0, p1, unoriented;
  const SurfaceLookup plane0 = [](const Vec3f& q, float* g) { *g = Texture(q.x(), q.y(), 0.0); return true; };
  const SurfaceLookup plane1 = [](const Vec3f& q, float* g) { *g = Texture(q.x(), q.y(), 0.7); return true; };
  ASSERT_TRUE(SampleTangentPatch(plane0, Vec3f::Zero(), Vec3f::UnitZ(), Vec3f::UnitX(), o, &p0));
  ASSERT_TRUE(SampleTangentPatch(plane1, Vec3f::Zero(), Vec3f::UnitZ(), Vec3f::UnitX(), o, &p1));
  PatchOptions fixed = o;
  fixed.orient = false;
  ASSERT_TRUE(SampleTangentPatch(plane1, Vec3f::Zero(), Vec3f::UnitZ(), Vec3f::UnitX(), fixed, &unoriented));
  ASSERT_EQ(p0.size(), 22u * 22u);
  // The same texture turned by 0.7 rad gives the same oriented patch; unoriented it differs.
  EXPECT_LT(PatchDistance(p0, p1), 0.03);
  EXPECT_GT(PatchDistance(p0, unoriented), 0.1);
}

TEST(Patch, CellsOffTheSurfaceAreZeroAndTooFewAreInvalid) {
  PatchOptions o;
  o.orient = false;
  std::vector<float> p;
  const SurfaceLookup half = [](const Vec3f& q, float* g) {
    if (q.x() > 0.0f) return false;
    *g = Texture(q.x(), q.y(), 0.0);
    return true;
  };
  ASSERT_TRUE(SampleTangentPatch(half, Vec3f::Zero(), Vec3f::UnitZ(), Vec3f::UnitX(), o, &p));
  for (int j = 0; j < 22; ++j)
    for (int i = 12; i < 22; ++i) EXPECT_EQ(p[j * 22 + i], 0.0f) << i << "," << j;
  const SurfaceLookup sliver = [](const Vec3f& q, float* g) {
    if (q.x() < 0.015f) return false;
    *g = 0.5f;
    return true;
  };
  EXPECT_FALSE(SampleTangentPatch(sliver, Vec3f::Zero(), Vec3f::UnitZ(), Vec3f::UnitX(), o, &p));
  EXPECT_THROW(SampleTangentPatch(half, Vec3f(NAN, 0, 0), Vec3f::UnitZ(), Vec3f::UnitX(), o, &p), Error);
}

TEST(Patch, ScenePatchOfATexturedPlaneMatchesItsScan) {
  // Camera looking at a plane z = 0.8 m turned 25 degrees about y; the scene image and the
  // mesh texture are made from the same texture function in the plane's coordinates.
  Intrinsics K;
  K.width = 640; K.height = 480; K.fx = K.fy = 570; K.cx = 319.5; K.cy = 239.5;
  const double tilt = 25.0 * M_PI / 180.0;
  const Vec3d origin(0, 0, 0.8), ex(std::cos(tilt), 0, std::sin(tilt)), ey(0, 1, 0);
  const Vec3d n = -ex.cross(ey);  // towards the camera (-z)
  const double angle = 0.4;
  ImageF grey(K.width, K.height, 1), depth(K.width, K.height, 1);
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const Vec3d ray = K.Backproject(u, v, 1.0);
      const double s = n.dot(origin) / n.dot(ray);
      const Vec3d X = s * ray;
      depth.At(u, v) = static_cast<float>(X.z());
      grey.At(u, v) = Texture((X - origin).dot(ex), (X - origin).dot(ey), angle);
    }
  // The mesh: one quad 0.3 x 0.3 m of the plane, uvs over a 1500 x 1500 texture (0.2 mm/px).
  Mesh mesh;
  const int T = 1500;
  const double half = 0.15;
  for (int c = 0; c < 4; ++c) {
    const double a = (c == 1 || c == 2) ? half : -half, b = (c >= 2) ? half : -half;
    mesh.vertices.push_back((origin + a * ex + b * ey).cast<float>());
    mesh.uvs.emplace_back(static_cast<float>((a + half) / (2 * half)), static_cast<float>((b + half) / (2 * half)));
  }
  mesh.faces = {Vec3i(0, 2, 1), Vec3i(0, 3, 2)};  // normal -(ex x ey): towards the camera
  mesh.texture = ImageU8(T, T, 3);
  ImageF texture(T, T, 1);
  for (int y = 0; y < T; ++y)
    for (int x = 0; x < T; ++x)
      texture.At(x, y) = Texture((x + 0.5) / T * 2 * half - half, (y + 0.5) / T * 2 * half - half, angle);
  PatchOptions o;
  PatchFrame frame{&grey, &depth, &K};
  const Vec3f point = (origin + 0.02 * ex - 0.01 * ey).cast<float>();
  const Vec3f normal = n.cast<float>();
  std::vector<float> scene, scan, elsewhere;
  ASSERT_TRUE(SampleScenePatch(frame, point, normal, o, &scene));
  const SurfaceLookup lookup = TexturedMeshLookup(mesh, texture, normal, 0.001);
  ASSERT_TRUE(SampleTangentPatch(lookup, point, normal, Vec3f::UnitY(), o, &scan));
  ASSERT_TRUE(SampleTangentPatch(lookup, (origin - 0.05 * ex + 0.04 * ey).cast<float>(), normal, Vec3f::UnitY(), o, &elsewhere));
  const double same = PatchDistance(scene, scan), other = PatchDistance(scene, elsewhere);
  EXPECT_LT(same, 0.06);
  EXPECT_GT(other, 2 * same);
}

TEST(Patch, UnknownTexelsOfAnRgbaTextureAreNaNInGrey) {
  ImageU8 rgba(3, 1, 4, 200);
  rgba.At(1, 0, 3) = 0;
  const ImageF grey = GreyImage(rgba);
  EXPECT_NEAR(grey.At(0, 0), 200 / 255.0, 1e-6);
  EXPECT_TRUE(std::isnan(grey.At(1, 0)));
  EXPECT_NEAR(grey.At(2, 0), 200 / 255.0, 1e-6);
}

TEST(Patch, OptionsAreChecked) {
  PatchOptions o;
  EXPECT_EQ(o.Check(), "");
  o.mode = "fisheye";
  EXPECT_NE(o.Check().find("fisheye"), std::string::npos);
  o = PatchOptions{};
  o.spacing = -1;
  EXPECT_NE(o.Check(), "");
}

}  // namespace
}  // namespace pickpose
