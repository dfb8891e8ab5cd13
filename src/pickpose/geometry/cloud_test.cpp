#include "pickpose/geometry/cloud.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <tuple>

#include <Eigen/Eigenvalues>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/core/test_support.h"

namespace pickpose {
namespace {

TEST(CloudFromDepth, BackprojectsAndMarksMissingDepth) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  ImageF depth(640, 480, 1, 0.0f);
  depth.At(100, 50) = 0.8f;
  depth.At(325, 242) = 1.5f;
  ImageU8 color(640, 480, 3, 0);
  color.At(100, 50, 0) = 200, color.At(100, 50, 2) = 7;
  const PointCloud cloud = CloudFromDepth(depth, k, &color);
  ASSERT_TRUE(cloud.Organized());
  ASSERT_TRUE(cloud.HasColors());
  const Vec3f p = cloud.points[50 * 640 + 100];
  const Vec3d expected = k.Backproject(100, 50, 0.8);
  EXPECT_NEAR(p.x(), expected.x(), 1e-6);
  EXPECT_NEAR(p.y(), expected.y(), 1e-6);
  EXPECT_FLOAT_EQ(p.z(), 0.8f);
  // Round trip: the point projects back onto its pixel.
  const Vec2d uv = k.Project(p.cast<double>());
  EXPECT_NEAR(uv.x(), 100, 1e-4);
  EXPECT_NEAR(uv.y(), 50, 1e-4);
  EXPECT_EQ(cloud.colors[50 * 640 + 100], Rgb8(200, 0, 7));
  EXPECT_FALSE(cloud.points[0].allFinite());
  int finite = 0;
  for (const Vec3f& q : cloud.points) finite += q.allFinite();
  EXPECT_EQ(finite, 2);
}

TEST(CloudFromDepth, RejectsMismatchedInput) {
  Intrinsics k = test_support::LmoKinectIntrinsics();
  EXPECT_THROW(CloudFromDepth(ImageF(320, 240, 1, 1.0f), k), Error);
  k.fx = -1;
  EXPECT_THROW(CloudFromDepth(ImageF(640, 480, 1, 1.0f), k), Error);
  k = test_support::LmoKinectIntrinsics();
  ImageF depth(640, 480, 1, 1.0f);
  depth.At(3, 3) = std::numeric_limits<float>::quiet_NaN();
  const PointCloud cloud = CloudFromDepth(depth, k);
  EXPECT_FALSE(cloud.points[3 * 640 + 3].allFinite());
}

TEST(VoxelDownsample, CountsAndMeansMatchOracle) {
  Rng rng(11);
  PointCloud cloud;
  for (int i = 0; i < 5000; ++i) {
    cloud.points.push_back(Vec3f(rng.Uniform(-0.1, 0.1), rng.Uniform(-0.1, 0.1), rng.Uniform(0.5, 0.6)));
    cloud.normals.push_back(Vec3f(0, 0, -1));
    cloud.colors.push_back(Rgb8(10, 20, static_cast<std::uint8_t>(rng.Below(256))));
  }
  cloud.points.push_back(Vec3f::Constant(std::numeric_limits<float>::quiet_NaN()));
  cloud.normals.push_back(Vec3f(0, 0, -1));
  cloud.colors.push_back(Rgb8(0, 0, 0));
  const float voxel = 0.03f;
  std::map<std::tuple<long, long, long>, std::pair<Vec3d, int>> oracle;
  for (const Vec3f& p : cloud.points) {
    if (!p.allFinite()) continue;
    const double inv = 1.0 / voxel;
    auto it = oracle.try_emplace({std::lround(std::floor(p.x() * inv)), std::lround(std::floor(p.y() * inv)),
                                  std::lround(std::floor(p.z() * inv))},
                                 Vec3d::Zero(), 0).first;
    auto& e = it->second;
    e.first += p.cast<double>();
    e.second += 1;
  }
  const PointCloud down = VoxelDownsample(cloud, voxel);
  ASSERT_EQ(down.size(), oracle.size());
  ASSERT_TRUE(down.HasNormals());
  ASSERT_TRUE(down.HasColors());
  std::size_t i = 0;
  for (const auto& [key, sum] : oracle) {  // std::map is sorted by key, as the output is
    EXPECT_LT((down.points[i].cast<double>() - sum.first / sum.second).norm(), 1e-6);
    EXPECT_LT((down.normals[i] - Vec3f(0, 0, -1)).norm(), 1e-6);
    EXPECT_EQ(down.colors[i].x(), 10);
    ++i;
  }
  EXPECT_THROW(VoxelDownsample(cloud, 0.0f), Error);
  EXPECT_THROW(VoxelDownsample(cloud, std::numeric_limits<float>::quiet_NaN()), Error);
  EXPECT_TRUE(VoxelDownsample(PointCloud{}, 0.01f).empty());
}

TEST(VoxelDownsampleWithNormals, PlaneTowardsViewerSphereOutwards) {
  Rng rng(12);
  // A tilted plane 1 m in front of the camera: one point per voxel, normals along the plane's,
  // towards the camera (origin).
  const Vec3f n = Vec3f(0.2f, -0.3f, -1.0f).normalized();
  const Vec3f u = n.unitOrthogonal(), v = n.cross(u);
  PointCloud plane;
  for (int i = 0; i < 20000; ++i)
    plane.points.push_back(Vec3f(0, 0, 1) + static_cast<float>(rng.Uniform(-0.1, 0.1)) * u +
                           static_cast<float>(rng.Uniform(-0.1, 0.1)) * v);
  std::vector<int> source;
  const PointCloud down = VoxelDownsampleWithNormals(plane, 0.01f, Vec3f::Zero(), false, &source);
  ASSERT_GT(down.size(), 300u);
  ASSERT_EQ(source.size(), down.size());
  for (std::size_t i = 0; i < down.size(); ++i) {
    EXPECT_GT(down.normals[i].dot(n), 0.999f) << i;
    EXPECT_LT((plane.points[source[i]] - down.points[i]).norm(), 0.0174f) << "source in another voxel";
  }
  // A sphere: outwards means away from the centroid.
  PointCloud sphere;
  for (int i = 0; i < 20000; ++i) {
    const Vec3f d = Vec3f(rng.Normal(), rng.Normal(), rng.Normal()).normalized();
    sphere.points.push_back(Vec3f(0.3f, 0.1f, 0.8f) + 0.1f * d);
  }
  const PointCloud ball = VoxelDownsampleWithNormals(sphere, 0.01f, Vec3f::Zero(), true);
  ASSERT_GT(ball.size(), 300u);
  for (std::size_t i = 0; i < ball.size(); ++i)
    EXPECT_GT(ball.normals[i].dot((ball.points[i] - Vec3f(0.3f, 0.1f, 0.8f)).normalized()), 0.95f) << i;
  // A line has no normal: every point is dropped; a bad voxel size is an error.
  PointCloud line;
  for (int i = 0; i < 100; ++i) line.points.push_back(Vec3f(0.001f * i, 0, 1));
  EXPECT_TRUE(VoxelDownsampleWithNormals(line, 0.01f, Vec3f::Zero(), false).empty());
  EXPECT_THROW(VoxelDownsampleWithNormals(plane, 0.0f, Vec3f::Zero(), false), Error);
}

// Oracle: a brute-force voxel grid (std::map over voxel coordinates) with the 3x3x3 PCA taken
// directly from the points of the 27 neighbouring voxels. Points on both sides of the origin,
// a NaN, isolated voxels (fewer than 3 points around: dropped), colours and `source`.
TEST(VoxelDownsampleWithNormals, MatchesBruteForceOracle) {
  Rng rng(31);
  PointCloud cloud;
  for (int i = 0; i < 6000; ++i) {
    const float x = static_cast<float>(rng.Uniform(-0.06, 0.06)), y = static_cast<float>(rng.Uniform(-0.05, 0.07));
    cloud.points.push_back(Vec3f(x, y, 0.8f + 0.3f * x * x - 0.2f * x * y + static_cast<float>(rng.Normal(0, 0.0005))));
    cloud.colors.push_back(Rgb8(static_cast<std::uint8_t>(i % 256), 40, static_cast<std::uint8_t>(255 - i % 200)));
  }
  for (int i = 0; i < 5; ++i) {  // isolated points far from the surface
    cloud.points.push_back(Vec3f(0.3f + 0.1f * i, -0.2f, 0.5f));
    cloud.colors.push_back(Rgb8(1, 2, 3));
  }
  cloud.points[17] = Vec3f::Constant(std::numeric_limits<float>::quiet_NaN());
  const float voxel = 0.004f;
  std::map<std::tuple<int, int, int>, std::vector<int>> grid;  // (z, y, x): the output order
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Vec3f& p = cloud.points[i];
    if (!p.allFinite()) continue;
    grid[{static_cast<int>(std::floor(p.z() / voxel)), static_cast<int>(std::floor(p.y() / voxel)),
          static_cast<int>(std::floor(p.x() / voxel))}].push_back(static_cast<int>(i));
  }
  std::vector<int> source;
  const PointCloud down = VoxelDownsampleWithNormals(cloud, voxel, Vec3f::Zero(), false, &source);
  std::size_t k = 0;
  for (const auto& [cell, members] : grid) {
    const auto [z, y, x] = cell;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero(), color = Eigen::Vector3d::Zero();
    for (int i : members) mean += cloud.points[i].cast<double>(), color += cloud.colors[i].cast<double>();
    mean /= static_cast<double>(members.size());
    color /= static_cast<double>(members.size());
    std::vector<Eigen::Vector3d> around;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = grid.find({z + dz, y + dy, x + dx});
          if (it != grid.end())
            for (int i : it->second) around.push_back(cloud.points[i].cast<double>());
        }
    if (around.size() < 3) continue;  // dropped by both
    Eigen::Vector3d mu = Eigen::Vector3d::Zero();
    for (const auto& p : around) mu += p;
    mu /= static_cast<double>(around.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& p : around) cov += (p - mu) * (p - mu).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    if (!(eig.eigenvalues()(1) > 1e-3 * eig.eigenvalues()(2))) continue;
    Eigen::Vector3d normal = eig.eigenvectors().col(0);
    if (normal.dot(-mean) < 0) normal = -normal;
    ASSERT_LT(k, down.size());
    EXPECT_LT((down.points[k].cast<double>() - mean).norm(), 1e-6) << k;
    EXPECT_GT(down.normals[k].cast<double>().dot(normal), 0.9999) << k;
    EXPECT_LE((down.colors[k].cast<double>() - color).cwiseAbs().maxCoeff(), 0.5 + 1e-9) << k;
    EXPECT_EQ(source[k], members.front()) << "source: the first input point of the voxel";
    ++k;
  }
  EXPECT_EQ(k, down.size());
  EXPECT_GT(k, 500u);
}

TEST(IntrinsicsFromOrganizedCloud, RecoversTheIntrinsicsOfCloudFromDepth) {
  Intrinsics k = test_support::LmoKinectIntrinsics();
  k.cx += 3.3;  // off-centre principal point
  ImageF depth(k.width, k.height, 1, 0.0f);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u)
      if ((u + v) % 7) depth.At(u, v) = 0.7f + 0.0004f * u + 0.0002f * v;  // tilted plane with holes
  const Intrinsics fit = IntrinsicsFromOrganizedCloud(CloudFromDepth(depth, k));
  EXPECT_EQ(fit.width, k.width);
  EXPECT_EQ(fit.height, k.height);
  EXPECT_NEAR(fit.fx, k.fx, 1e-3);
  EXPECT_NEAR(fit.fy, k.fy, 1e-3);
  EXPECT_NEAR(fit.cx, k.cx, 1e-3);
  EXPECT_NEAR(fit.cy, k.cy, 1e-3);
  // Not organised, empty, or shuffled pixels (not a projection): clear errors.
  PointCloud bad = CloudFromDepth(depth, k);
  EXPECT_THROW(IntrinsicsFromOrganizedCloud(bad.Finite()), Error);
  EXPECT_THROW(IntrinsicsFromOrganizedCloud(CloudFromDepth(ImageF(k.width, k.height, 1, 0.0f), k)), Error);
  Rng rng(2);
  for (std::size_t i = 0; i < bad.size(); ++i) std::swap(bad.points[i], bad.points[rng.Below(static_cast<std::uint32_t>(bad.size()))]);
  EXPECT_THROW(IntrinsicsFromOrganizedCloud(bad), Error);
}

TEST(DepthFromCloud, InvertsCloudFromDepth) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  ImageF depth(k.width, k.height, 1, 0.0f);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u)
      if ((u * 3 + v) % 5) depth.At(u, v) = 0.6f + 0.001f * (u % 17) + 0.0005f * v;  // holes stay 0
  const ImageF back = DepthFromCloud(CloudFromDepth(depth, k));
  ASSERT_EQ(back.width, depth.width);
  ASSERT_EQ(back.height, depth.height);
  EXPECT_EQ(back.data, depth.data);
  EXPECT_THROW(DepthFromCloud(CloudFromDepth(depth, k).Finite()), Error);  // unorganised
}

TEST(Transformed, MapsPointsAndNormals) {
  PointCloud cloud;
  cloud.points = {Vec3f(1, 0, 0), Vec3f::Constant(std::numeric_limits<float>::quiet_NaN())};
  cloud.normals = {Vec3f(0, 1, 0), Vec3f(0, 0, 1)};
  const Pose b_from_a = MakePose(AxisAngle(Vec3d::UnitZ(), M_PI / 2), Vec3d(0, 0, 2));
  const PointCloud out = Transformed(cloud, b_from_a);
  EXPECT_LT((out.points[0] - Vec3f(0, 1, 2)).norm(), 1e-6);
  EXPECT_LT((out.normals[0] - Vec3f(-1, 0, 0)).norm(), 1e-6);
  EXPECT_FALSE(out.points[1].allFinite());
}

TEST(PixelRoi, ParsesMasksAndRefusesBadRegions) {
  const PixelRoi roi = ParseRoi("2,1,4,3");
  EXPECT_EQ(roi.u0, 2);
  EXPECT_EQ(roi.v1, 3);
  ImageF depth(6, 5, 1, 1.0f);
  MaskDepthOutsideRoi(depth, roi);
  int kept = 0;
  for (int v = 0; v < 5; ++v)
    for (int u = 0; u < 6; ++u) {
      const bool inside = u >= 2 && u <= 4 && v >= 1 && v <= 3;
      EXPECT_EQ(depth.At(u, v), inside ? 1.0f : 0.0f) << u << "," << v;
      kept += depth.At(u, v) > 0;
    }
  EXPECT_EQ(kept, 9);
  for (const char* bad : {"1,2,3", "1,2,3,4,5", "a,0,1,1", "-1,0,4,4", "3,0,1,4", "1,,2,3"}) {
    try {
      ParseRoi(bad);
      ADD_FAILURE() << bad << " parsed";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("ROI"), std::string::npos) << e.what();
    }
  }
  try {
    MaskDepthOutsideRoi(depth, ParseRoi("10,10,20,20"));
    ADD_FAILURE() << "a region outside the image was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("outside the 6x5 image"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pickpose
