#include "pickpose/geometry/segmentation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <set>
#include <unordered_set>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#ifdef PICKPOSE_TEST_WITH_IO
#include "pickpose/io/mesh_io.h"
#endif

namespace pickpose {
namespace {

TEST(FitPlaneRansac, FindsKnownPlaneAmongOutliers) {
  Rng rng(21);
  const Vec3d n = Vec3d(0.1, -0.7, -0.4).normalized();
  const double d = 0.8;  // n . x + d = 0
  const Vec3d u = n.unitOrthogonal(), v = n.cross(u);
  PointCloud cloud;
  std::set<int> truth;
  for (int i = 0; i < 6000; ++i) {
    if (i % 3 == 0) {  // one third outliers in a box
      cloud.points.push_back(Vec3f(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(0, 2)));
    } else {
      const Vec3d p = -d * n + rng.Uniform(-1, 1) * u + rng.Uniform(-1, 1) * v + rng.Normal(0, 0.002) * n;
      cloud.points.push_back(p.cast<float>());
    }
    if (i % 97 == 0) cloud.points.back().x() = std::numeric_limits<float>::quiet_NaN();
  }
  for (int i = 0; i < 6000; ++i) {
    const Vec3d p = cloud.points[i].cast<double>();
    if (p.allFinite() && std::abs(n.dot(p) + d) <= 0.01) truth.insert(i);
  }
  PlaneRansacOptions options;
  const PlaneFit fit = FitPlaneRansac(cloud, options);
  const Vec3d found = fit.plane.head<3>();
  EXPECT_NEAR(found.norm(), 1.0, 1e-9);
  const double sign = found.dot(n) > 0 ? 1 : -1;
  EXPECT_LT((sign * found - n).norm(), 0.005);
  EXPECT_NEAR(sign * fit.plane[3], d, 0.002);
  // Inliers: the oracle's set up to points at the threshold.
  const std::set<int> got(fit.inliers.begin(), fit.inliers.end());
  int common = 0;
  for (int i : got) common += truth.count(i);
  EXPECT_GT(common, 0.99 * truth.size());
  EXPECT_LT(got.size(), 1.01 * truth.size());
  // Deterministic from the seed.
  EXPECT_EQ(FitPlaneRansac(cloud, options).inliers, fit.inliers);
}

TEST(FitPlaneRansac, BadInput) {
  PointCloud cloud;
  EXPECT_THROW(FitPlaneRansac(cloud), Error);
  cloud.points = {Vec3f(0, 0, 1), Vec3f::Constant(NAN), Vec3f(1, 0, 1)};
  EXPECT_THROW(FitPlaneRansac(cloud), Error);
  cloud.points = {Vec3f(0, 0, 1), Vec3f(1, 0, 1), Vec3f(2, 0, 1), Vec3f(3, 0, 1)};  // collinear
  EXPECT_THROW(FitPlaneRansac(cloud), Error);
  PlaneRansacOptions bad;
  bad.distance_threshold = -1;
  EXPECT_FALSE(bad.Check().empty());
  cloud.points.push_back(Vec3f(0, 1, 1));
  EXPECT_THROW(FitPlaneRansac(cloud, bad), Error);
}

TEST(EuclideanClusters, SeparatedBlobs) {
  Rng rng(22);
  PointCloud cloud;
  const Vec3f centres[4] = {Vec3f(0, 0, 1), Vec3f(0.2f, 0, 1), Vec3f(0, 0.3f, 1.2f), Vec3f(1, 1, 1)};
  const int sizes[4] = {800, 500, 1200, 50};
  std::vector<int> label;
  for (int b = 0; b < 4; ++b)
    for (int i = 0; i < sizes[b]; ++i) {
      cloud.points.push_back(centres[b] + Vec3f(rng.Uniform(-0.03, 0.03), rng.Uniform(-0.03, 0.03), rng.Uniform(-0.03, 0.03)));
      label.push_back(b);
    }
  cloud.points.push_back(Vec3f::Constant(NAN));
  label.push_back(-1);
  EuclideanClusterOptions options;
  options.tolerance = 0.02;
  options.min_size = 100;
  const auto clusters = EuclideanClusters(cloud, {}, options);
  ASSERT_EQ(clusters.size(), 3u);  // the 50-point blob is below min_size
  const int expected_order[3] = {2, 0, 1};
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(clusters[c].size(), static_cast<std::size_t>(sizes[expected_order[c]]));
    EXPECT_TRUE(std::is_sorted(clusters[c].begin(), clusters[c].end()));
    for (int i : clusters[c]) EXPECT_EQ(label[i], expected_order[c]);
  }
  // A subset of indices: only blob 1.
  std::vector<int> subset;
  for (int i = 800; i < 1300; ++i) subset.push_back(i);
  const auto one = EuclideanClusters(cloud, subset, options);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0], subset);
  options.max_size = 1000;
  EXPECT_EQ(EuclideanClusters(cloud, {}, options).size(), 2u);
  EXPECT_TRUE(EuclideanClusters(PointCloud{}, {}, options).empty());
  EXPECT_THROW(EuclideanClusters(cloud, {static_cast<int>(cloud.size())}, options), Error);
}

#ifdef PICKPOSE_TEST_WITH_IO
// The PCL Kinect scene: table plane removed by RANSAC, then the milk carton is its own cluster.
TEST(Segmentation, RealKinectSceneMilkCartonIsOneCluster) {
  const std::string dir = std::string(PICKPOSE_SHARED_DATA) + "/pcl/";
  if (!std::ifstream(dir + "milk_cartoon_all_small_clorox.pcd") || !std::ifstream(dir + "milk.pcd")) {
    GTEST_SKIP() << "PCL scene not found under " << dir;
  }
  const PointCloud scene = ReadPcd(dir + "milk_cartoon_all_small_clorox.pcd");
  const PointCloud milk = ReadPcd(dir + "milk.pcd");
  ASSERT_TRUE(scene.Organized());
  PlaneRansacOptions plane_options;
  plane_options.distance_threshold = 0.01;
  const PlaneFit table = FitPlaneRansac(scene, plane_options);
  EXPECT_GT(table.inliers.size(), 50000u);
  std::vector<char> on_plane(scene.size(), 0);
  for (int i : table.inliers) on_plane[i] = 1;
  std::vector<int> rest;
  for (int i = 0; i < static_cast<int>(scene.size()); ++i)
    if (!on_plane[i] && scene.points[i].allFinite()) rest.push_back(i);
  EuclideanClusterOptions cluster_options;
  cluster_options.tolerance = 0.02;
  cluster_options.min_size = 100;
  const auto clusters = EuclideanClusters(scene, rest, cluster_options);
  ASSERT_FALSE(clusters.empty());
  // Milk points are an exact subset of the scene: match them by their coordinates' bits.
  auto key = [](const Vec3f& p) {
    std::uint32_t b[3];
    std::memcpy(b, p.data(), sizeof(b));
    return (static_cast<std::uint64_t>(b[0]) * 0x9E3779B97F4A7C15ULL) ^ (static_cast<std::uint64_t>(b[1]) << 21) ^ b[2];
  };
  std::unordered_multiset<std::uint64_t> milk_keys;
  for (const Vec3f& p : milk.points) milk_keys.insert(key(p));
  std::vector<char> is_milk(scene.size(), 0);
  std::size_t matched = 0;
  for (std::size_t i = 0; i < scene.size(); ++i) {
    if (scene.points[i].allFinite() && milk_keys.count(key(scene.points[i]))) is_milk[i] = 1, ++matched;
  }
  ASSERT_GT(matched, milk.size() * 0.99) << "milk.pcd is not a subset of the scene";
  double best_iou = 0;
  for (const auto& cluster : clusters) {
    std::size_t common = 0;
    for (int i : cluster) common += is_milk[i];
    best_iou = std::max(best_iou, static_cast<double>(common) / (cluster.size() + matched - common));
  }
  std::cout << "[ INFO     ] milk carton IoU " << best_iou << " (" << clusters.size() << " clusters, "
            << table.inliers.size() << " table inliers)\n";
  EXPECT_GE(best_iou, 0.9) << clusters.size() << " clusters";
}
#endif

}  // namespace
}  // namespace pickpose

namespace pickpose {
namespace {

// Two touching faces of a step (a board lying on another): one distance cluster, but two smooth
// regions when neighbours must have similar normals.
TEST(EuclideanClusters, NormalAngleSplitsAFaceFromTheSideItTouches) {
  PointCloud cloud;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 10; ++j) {
      cloud.points.emplace_back(0.01f * i, 0.01f * j, 0.0f);  // top face, normal +z
      cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
    }
  for (int i = 0; i < 20; ++i)
    for (int k = 1; k <= 5; ++k) {
      cloud.points.emplace_back(0.01f * i, 0.095f, -0.01f * k);  // side face, normal +y
      cloud.normals.emplace_back(0.0f, 1.0f, 0.0f);
    }
  EuclideanClusterOptions o;
  o.tolerance = 0.012;
  o.min_size = 10;
  EXPECT_EQ(EuclideanClusters(cloud, {}, o).size(), 1u);
  o.max_normal_angle = 0.35;
  const auto regions = EuclideanClusters(cloud, {}, o);
  ASSERT_EQ(regions.size(), 2u);
  EXPECT_EQ(regions[0].size(), 200u);
  EXPECT_EQ(regions[1].size(), 100u);
}

}  // namespace
}  // namespace pickpose
