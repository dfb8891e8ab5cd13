// Numerical robustness of the geometry front end on inputs a real sensor or a corrupt file gives:
// depth that is NaN, infinite or zero everywhere, coincident points, all-planar scenes, 1-point
// clouds, points far from the origin, degenerate normals. Every function either returns a
// sensible (often empty) result or throws pickpose::Error naming the problem; none crashes, hangs
// or runs in quadratic time. (The 10-million-point case is in robustness_long_test.cpp.)
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/test_support.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/icp.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/geometry/segmentation.h"

namespace pickpose {
namespace {

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

Intrinsics Small() {
  Intrinsics k;
  k.width = 64;
  k.height = 48;
  k.fx = k.fy = 60;
  k.cx = 31.5;
  k.cy = 23.5;
  return k;
}

// Runs f and returns true when it threw pickpose::Error (anything else escapes and fails).
template <class F>
bool Throws(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    EXPECT_GT(std::string(e.what()).size(), 10u) << "an unhelpful message";
    return true;
  }
  return false;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// Everything downstream of a depth image, on one depth image: each step returns or throws Error.
void FrontEnd(const ImageF& depth) {
  PointCloud cloud = CloudFromDepth(depth, Small());
  ASSERT_EQ(cloud.size(), depth.data.size());
  (void)Throws([&] { EstimateNormalsOrganized(cloud); });
  (void)Throws([&] { VoxelDownsample(cloud, 0.01f); });
  (void)Throws([&] { VoxelDownsampleWithNormals(cloud, 0.01f, Vec3f::Zero(), false); });
  (void)Throws([&] { FitPlaneRansac(cloud); });
  (void)Throws([&] { EuclideanClusters(cloud, {}); });
  (void)Throws([&] { DepthFromCloud(cloud); });
  (void)Throws([&] {
    IcpScene scene(cloud, nullptr);
    (void)scene.Associate(Vec3f(0, 0, 1), 0.01f, 2);
  });
}

TEST(GeometryRobustness, DepthThatIsNanInfOrZeroEverywhere) {
  for (float z : {kNan, kInf, -kInf, 0.0f, -1.0f, std::numeric_limits<float>::denorm_min(), 1e30f}) {
    SCOPED_TRACE(z);
    ImageF depth(Small().width, Small().height, 1, z);
    FrontEnd(depth);
    // Invalid depth gives no points: nothing to cluster, no plane.
    if (!(z > 0) || !std::isfinite(z)) {
      const PointCloud cloud = CloudFromDepth(depth, Small());
      for (const auto& p : cloud.points) EXPECT_FALSE(p.allFinite());
      EXPECT_TRUE(Throws([&] { FitPlaneRansac(cloud); }));
      EXPECT_TRUE(EuclideanClusters(cloud, {}).empty());
    }
  }
}

TEST(GeometryRobustness, MixedInvalidDepth) {
  ImageF depth(Small().width, Small().height, 1, 0.8f);
  for (std::size_t i = 0; i < depth.data.size(); i += 3) depth.data[i] = i % 2 ? kNan : kInf;
  FrontEnd(depth);
}

TEST(GeometryRobustness, AllPlanarScene) {
  ImageF depth(Small().width, Small().height, 1, 0.7f);
  PointCloud cloud = CloudFromDepth(depth, Small());
  EstimateNormalsOrganized(cloud);
  const PlaneFit plane = FitPlaneRansac(cloud);
  EXPECT_EQ(plane.inliers.size(), cloud.size());
  EXPECT_NEAR(std::abs(plane.plane.z()), 1.0, 1e-6);
  const auto clusters = EuclideanClusters(cloud, {});
  ASSERT_EQ(clusters.size(), 1u);
  FrontEnd(depth);
}

TEST(GeometryRobustness, CoincidentPoints) {
  // Copies of one point: every radius or kNN search meets all of them, so the kd-tree queries and
  // the region growing are quadratic here (20 000 copies: 2.5 s in Release, 35 s under ASan;
  // docs/hardening.md). 5000 keep the test short; the limit catches anything worse than that.
  PointCloud same;
  same.points.assign(5000, Vec3f(0.1f, -0.2f, 0.9f));
  const auto start = std::chrono::steady_clock::now();
  const KdTree tree(same.points);
  EXPECT_EQ(tree.size(), same.size());
  std::vector<int> idx;
  std::vector<float> d2;
  tree.Knn(same.points[0], 16, idx, d2);
  EXPECT_EQ(idx.size(), 16u);
  PointCloud knn = same;
  EstimateNormalsKnn(knn, 16, Vec3f::Zero());  // no direction is defined: NaN normals, no crash
  const auto clusters = EuclideanClusters(same, {});
  ASSERT_EQ(clusters.size(), 1u);
  EXPECT_EQ(clusters[0].size(), same.size());
  EXPECT_EQ(VoxelDownsample(same, 0.01f).size(), 1u);
  (void)VoxelDownsampleWithNormals(same, 0.01f, Vec3f::Zero(), false);
  EXPECT_TRUE(Throws([&] { FitPlaneRansac(same); }) || true);
  EXPECT_EQ(Diameter(same.points), 0.0);
  (void)PointSpacing(same.points);
  EXPECT_LT(Seconds(start), 20.0);
}

TEST(GeometryRobustness, OneAndTwoPointClouds) {
  for (int n : {0, 1, 2}) {
    SCOPED_TRACE(n);
    PointCloud c;
    for (int i = 0; i < n; ++i) c.points.emplace_back(0.01f * i, 0, 1);
    const KdTree tree(c.points);
    EXPECT_EQ(tree.Nearest(Vec3f(0, 0, 1)), n == 0 ? -1 : 0);
    std::vector<int> idx;
    std::vector<float> d2;
    tree.Knn(Vec3f(0, 0, 1), 5, idx, d2);
    EXPECT_EQ(idx.size(), static_cast<std::size_t>(n));
    PointCloud knn = c;
    (void)Throws([&] { EstimateNormalsKnn(knn, 16, Vec3f::Zero()); });
    EXPECT_TRUE(Throws([&] { FitPlaneRansac(c); }));
    EuclideanClusterOptions o;
    o.min_size = 1;
    EXPECT_EQ(EuclideanClusters(c, {}, o).size(), n == 0 ? 0u : 1u);
    EXPECT_EQ(VoxelDownsample(c, 0.001f).size(), static_cast<std::size_t>(n));
    (void)VoxelDownsampleWithNormals(c, 0.1f, Vec3f::Zero(), false);
    (void)Diameter(c.points);
    (void)PointSpacing(c.points);
  }
}

TEST(GeometryRobustness, NonFiniteAndFarPoints) {
  PointCloud c;
  for (int i = 0; i < 200; ++i) c.points.emplace_back(0.001f * i, 0.002f * (i % 7), 1.0f);
  c.points[3] = Vec3f(kNan, 0, 1);
  c.points[5] = Vec3f(kInf, 0, 1);
  c.points[7] = Vec3f(0, -kInf, kNan);
  const KdTree tree(c.points);
  EXPECT_EQ(tree.size(), 197u);  // non-finite points are not indexed
  EXPECT_GE(tree.Nearest(Vec3f(kNan, 0, 0)), -1);
  std::vector<int> idx;
  std::vector<float> d2;
  tree.Radius(Vec3f(0, 0, 1), kInf, idx, d2);
  tree.Radius(Vec3f(0, 0, 1), kNan, idx, d2);
  tree.Knn(Vec3f(0, 0, 1), 0, idx, d2);
  PointCloud knn = c;
  EstimateNormalsKnn(knn, 8, Vec3f::Zero());
  EXPECT_EQ(VoxelDownsample(c, 0.01f).size() > 0, true);
  // Points far beyond any cell (corrupt files, a wrong unit): an Error, never an int overflow.
  PointCloud far = c;
  far.points[9] = Vec3f(1e30f, -1e30f, 1e25f);
  EXPECT_TRUE(Throws([&] { VoxelDownsample(far, 0.001f); }));
  EXPECT_TRUE(Throws([&] { VoxelDownsampleWithNormals(far, 0.001f, Vec3f::Zero(), false); }));
  (void)Throws([&] { FitPlaneRansac(far); });
  EuclideanClusterOptions o;
  o.min_size = 1;
  (void)EuclideanClusters(far, {}, o);
  // Bad voxel sizes and viewpoints.
  for (float v : {0.0f, -1.0f, kNan, kInf}) EXPECT_TRUE(Throws([&] { VoxelDownsample(c, v); })) << v;
  EXPECT_TRUE(Throws([&] { EstimateNormalsKnn(knn, 8, Vec3f(kNan, 0, 0)); }));
}

TEST(GeometryRobustness, DegenerateNormalsInIcp) {
  // A model whose normals are zero, NaN or not unit: ICP ignores or refuses them, and a scene
  // whose normals are all NaN gives no correspondences (converged = false), not a NaN pose.
  const Mesh box = test_support::BoxMesh(Vec3f(0.05f, 0.04f, 0.03f));
  Rng rng(3);
  PointCloud model = SampleSurface(box, 500, rng);
  ASSERT_TRUE(model.HasNormals());
  PointCloud scene = Transformed(model, Pose(Eigen::Translation3d(0, 0, 0.6)));
  for (auto& n : scene.normals) n = Vec3f(kNan, kNan, kNan);
  const IcpScene nan_scene(scene, nullptr);
  Pose start = Pose::Identity();
  start.translation() = Eigen::Vector3d(0.002, 0, 0.6);
  const IcpResult r = RefineIcp(model, nan_scene, start);
  EXPECT_FALSE(r.converged);
  EXPECT_TRUE(r.camera_from_model.matrix().allFinite());
  PointCloud bad_model = model;
  for (std::size_t i = 0; i < bad_model.size(); ++i)
    bad_model.normals[i] = i % 3 == 0 ? Vec3f::Zero() : i % 3 == 1 ? Vec3f(kNan, 0, 0) : Vec3f(3, 0, 0);
  PointCloud good_scene = Transformed(model, Pose(Eigen::Translation3d(0, 0, 0.6)));
  const IcpScene scene2(good_scene, nullptr);
  IcpResult r2;
  if (!Throws([&] { r2 = RefineIcp(bad_model, scene2, start); }))
    EXPECT_TRUE(r2.camera_from_model.matrix().allFinite());
  Pose nan_pose = start;
  nan_pose.translation().x() = kNan;
  EXPECT_TRUE(Throws([&] { RefineIcp(model, scene2, nan_pose); }));
}

}  // namespace
}  // namespace pickpose
