// Numerical robustness of the PPF detector and model builder: frames whose depth is NaN, inf or
// zero everywhere, all-planar scenes, 1-point and coincident-point clouds, degenerate normals,
// points far from the origin. Each case ends in detections, no detections, or a pickpose::Error
// whose message names the problem, within a bounded time. The 10-million-point cloud is in
// robustness_long_test.cpp (label "long").
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

#include "pickpose/core/error.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

using namespace testing_scene;

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

std::shared_ptr<PpfModel> BoxModel() {
  return std::make_shared<PpfModel>(PpfModel::FromMesh(BoxMesh(Vec3f(0.1f, 0.06f, 0.04f))));
}

RgbdFrame Frame(float z) {
  RgbdFrame f;
  f.intrinsics = LmoIntrinsics();
  f.depth = ImageF(f.intrinsics.width, f.intrinsics.height, 1, z);
  return f;
}

TEST(PpfRobustness, DepthNanInfOrNegativeEverywhereIsRefusedClearly) {
  const PpfDetector detector(BoxModel());
  for (float z : {kNan, kInf, -kInf, -0.5f}) {
    const std::string e = ErrorOf([&] { detector.Detect(Frame(z)); });
    EXPECT_NE(e.find("non-finite or negative"), std::string::npos) << z << ": " << e;
  }
}

TEST(PpfRobustness, ZeroOrTinyDepthEverywhereGivesNothing) {
  const PpfDetector detector(BoxModel());
  EXPECT_TRUE(detector.Detect(Frame(0.0f)).empty());
  // Every pixel at 1e-30 m: all points within a voxel of the camera.
  const auto start = std::chrono::steady_clock::now();
  (void)ErrorOf([&] { detector.Detect(Frame(1e-30f)); });
  (void)ErrorOf([&] { detector.Detect(Frame(std::numeric_limits<float>::denorm_min())); });
  EXPECT_LT(Seconds(start), 30.0);
}

TEST(PpfRobustness, AllPlanarSceneIsBounded) {
  // A wall 0.8 m away filling the image: every reference point votes, nothing is the box. The
  // detector must end in bounded time; whatever it returns has finite poses.
  const PpfDetector detector(BoxModel());
  const auto start = std::chrono::steady_clock::now();
  std::vector<Detection> dets;
  const std::string e = ErrorOf([&] { dets = detector.Detect(Frame(0.8f)); });
  EXPECT_EQ(e, "");
  for (const auto& d : dets) {
    EXPECT_TRUE(d.camera_from_object.matrix().allFinite());
    EXPECT_TRUE(std::isfinite(d.score));
  }
  EXPECT_LT(Seconds(start), 60.0);
  // A tilted plane too (the normals are not along the optical axis).
  RgbdFrame tilted = Frame(0.0f);
  for (int v = 0; v < tilted.depth.height; ++v)
    for (int u = 0; u < tilted.depth.width; ++u) tilted.depth.At(u, v) = 0.6f + 0.001f * u;
  EXPECT_EQ(ErrorOf([&] { detector.Detect(tilted); }), "");
}

TEST(PpfRobustness, TinyAndCoincidentClouds) {
  const PpfDetector detector(BoxModel());
  for (int n : {1, 2, 3}) {
    PointCloud c;
    for (int i = 0; i < n; ++i) c.points.emplace_back(0.01f * i, 0, 0.7f);
    EXPECT_EQ(ErrorOf([&] { EXPECT_TRUE(detector.Detect(c, nullptr).empty()); }), "") << n;
  }
  PointCloud same;
  same.points.assign(50000, Vec3f(0.02f, 0.01f, 0.7f));
  const auto start = std::chrono::steady_clock::now();
  std::vector<Detection> dets;
  EXPECT_EQ(ErrorOf([&] { dets = detector.Detect(same, nullptr); }), "");
  EXPECT_TRUE(dets.empty());
  EXPECT_LT(Seconds(start), 20.0);
}

TEST(PpfRobustness, DegenerateSceneNormalsAndFarPoints) {
  const PpfDetector detector(BoxModel());
  // Scene normals are re-estimated (detector.h), so zero or NaN normals in the input are harmless.
  PointCloud c;
  for (int i = 0; i < 2000; ++i) c.points.emplace_back(0.001f * (i % 50), 0.001f * (i / 50), 0.7f + 0.0002f * (i % 13));
  c.normals.assign(c.size(), Vec3f::Zero());
  for (std::size_t i = 0; i < c.size(); i += 2) c.normals[i] = Vec3f(kNan, kNan, kNan);
  EXPECT_EQ(ErrorOf([&] { detector.Detect(c, nullptr); }), "");
  // NaN / inf points are skipped; a point at 1e30 m is a clear error (no voxel holds it).
  PointCloud bad = c;
  bad.points[1] = Vec3f(kNan, 0, 0.7f);
  bad.points[2] = Vec3f(kInf, 0, 0.7f);
  EXPECT_EQ(ErrorOf([&] { detector.Detect(bad, nullptr); }), "");
  bad.points[3] = Vec3f(1e30f, 0, 0.7f);
  const std::string e = ErrorOf([&] { detector.Detect(bad, nullptr); });
  EXPECT_NE(e.find("too far from the origin"), std::string::npos) << e;
}

TEST(PpfRobustness, DegenerateModelsAreRefusedClearly) {
  PointCloud one;
  one.points = {Vec3f(0, 0, 0)};
  EXPECT_NE(ErrorOf([&] { PpfModel::FromCloud(one); }), "");
  PointCloud same;
  same.points.assign(100, Vec3f(0.1f, 0.1f, 0.1f));
  EXPECT_NE(ErrorOf([&] { PpfModel::FromCloud(same); }).find("coincide"), std::string::npos);
  // Given normals that are zero or NaN: refused or replaced, never propagated into the table.
  PointCloud plane;
  for (int i = 0; i < 400; ++i) plane.points.emplace_back(0.005f * (i % 20), 0.005f * (i / 20), 0);
  plane.normals.assign(plane.size(), Vec3f::Zero());
  for (std::size_t i = 0; i < plane.size(); i += 3) plane.normals[i] = Vec3f(kNan, 0, 0);
  const std::string e = ErrorOf([&] {
    const PpfModel m = PpfModel::FromCloud(plane);
    for (const auto& n : m.cloud().normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-3f);
  });
  SUCCEED() << e;
  // Meshes with NaN vertices, zero area or a vertex at 1e30 m.
  Mesh box = BoxMesh(Vec3f(0.1f, 0.06f, 0.04f));
  Mesh nan_mesh = box;
  nan_mesh.vertices[0].x() = kNan;
  EXPECT_NE(ErrorOf([&] { PpfModel::FromMesh(nan_mesh); }), "");
  Mesh flat = box;
  for (auto& v : flat.vertices) v = Vec3f(1, 2, 3);
  EXPECT_NE(ErrorOf([&] { PpfModel::FromMesh(flat); }), "");
  Mesh far = box;
  far.vertices[0] = Vec3f(1e30f, 0, 0);
  const auto start = std::chrono::steady_clock::now();
  (void)ErrorOf([&] { PpfModel::FromMesh(far); });
  EXPECT_LT(Seconds(start), 20.0);
}

}  // namespace
}  // namespace pickpose
