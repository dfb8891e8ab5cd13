#include "pickpose/geometry/normals.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/core/test_support.h"
#ifdef PICKPOSE_TEST_WITH_IO
#include "pickpose/io/mesh_io.h"
#endif

#include <Eigen/Eigenvalues>

namespace pickpose {
namespace {

// Depth of a tilted plane n . X = d (camera frame) with a sphere (centre c, radius R) in front.
struct Scene {
  Vec3d plane_normal = Vec3d(0.2, -0.3, -1).normalized();  // facing the camera
  double plane_d = -1.0;                                  // n . X = d
  Vec3d centre = Vec3d(0.05, 0.02, 0.7);
  double radius = 0.08;
  // z of the first surface hit along pixel (u, v); which = 0 plane, 1 sphere.
  double Depth(const Intrinsics& k, int u, int v, int* which) const {
    const Vec3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
    double z = plane_d / plane_normal.dot(ray);
    *which = 0;
    const double a = ray.squaredNorm(), b = -2 * ray.dot(centre), c = centre.squaredNorm() - radius * radius;
    const double disc = b * b - 4 * a * c;
    if (disc >= 0) {
      const double t = (-b - std::sqrt(disc)) / (2 * a);
      if (t > 0 && t < z) z = t, *which = 1;
    }
    return z;
  }
};

// The Scene's depth image at k (width x height) with Gaussian noise of `sigma` metres and one
// pixel in `hole_one_in` (at random) a hole (0), from Rng(seed).
ImageF NoisyDepth(const Intrinsics& k, std::uint64_t seed, double sigma, std::uint32_t hole_one_in) {
  const Scene scene;
  Rng rng(seed);
  ImageF depth(k.width, k.height, 1, 0.0f);
  int which = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      depth.At(u, v) = static_cast<float>(scene.Depth(k, u, v, &which) + rng.Normal(0, sigma));
      if (rng.Below(hole_one_in) == 0) depth.At(u, v) = 0;  // holes
    }
  return depth;
}

double AngleDeg(const Vec3d& a, const Vec3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

TEST(EstimateNormalsOrganized, PlaneAndSphereFromSyntheticDepth) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const Scene scene;
  ImageF depth(640, 480, 1, 0.0f);
  std::vector<int> which(640 * 480);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) depth.At(u, v) = static_cast<float>(scene.Depth(k, u, v, &which[v * 640 + u]));
  PointCloud cloud = CloudFromDepth(depth, k);
  EstimateNormalsOrganized(cloud);
  ASSERT_TRUE(cloud.HasNormals());
  double worst_plane = 0, worst_sphere = 0, worst_plane_edge = 0;
  int plane_count = 0, sphere_count = 0, plane_edge = 0;
  for (int v = 3; v < 477; ++v) {
    for (int u = 3; u < 637; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * 640 + u;
      // Pixels whose window crosses the silhouette: the plane side must ignore the sphere.
      bool near_edge = false;
      for (int dv = -3; dv <= 3; ++dv)
        for (int du = -3; du <= 3; ++du) near_edge |= which[(v + dv) * 640 + u + du] != which[i];
      const Vec3f& n = cloud.normals[i];
      ASSERT_TRUE(n.allFinite()) << u << "," << v;
      EXPECT_NEAR(n.norm(), 1.0, 1e-5);
      EXPECT_LE(n.dot(cloud.points[i]), 0.0f);  // towards the camera
      if (which[i] == 0) {
        const double e = AngleDeg(n.cast<double>(), scene.plane_normal);
        if (near_edge) worst_plane_edge = std::max(worst_plane_edge, e), ++plane_edge;
        else worst_plane = std::max(worst_plane, e), ++plane_count;
      } else if (!near_edge) {
        const Vec3d truth = (cloud.points[i].cast<double>() - scene.centre).normalized();
        // Within 60 degrees of the line of sight (towards the limb a 5x5 window spans a long arc).
        if (-truth.dot(cloud.points[i].cast<double>().normalized()) < 0.5) continue;
        worst_sphere = std::max(worst_sphere, AngleDeg(n.cast<double>(), truth));
        ++sphere_count;
      }
    }
  }
  EXPECT_GT(plane_count, 200000);
  EXPECT_GT(sphere_count, 8000);
  EXPECT_GT(plane_edge, 500);
  EXPECT_LT(worst_plane, 0.05);
  EXPECT_LT(worst_sphere, 0.5);
  // Depth-jump rejection: background pixels beside the silhouette keep the plane's normal.
  EXPECT_LT(worst_plane_edge, 0.05);
}

TEST(EstimateNormalsOrganized, ParallelEqualsSerialAndInvalidPixels) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  ImageF depth = NoisyDepth(k, 5, 0.001, 20);
  // An isolated valid pixel has too few neighbours.
  for (int v = 100; v < 111; ++v)
    for (int u = 100; u < 111; ++u) depth.At(u, v) = 0;
  depth.At(105, 105) = 1.0f;
  PointCloud serial = CloudFromDepth(depth, k);
  PointCloud parallel = serial;
  OrganizedNormalOptions options;
  options.parallel = false;
  EstimateNormalsOrganized(serial, options);
  options.parallel = true;
  EstimateNormalsOrganized(parallel, options);
  ASSERT_EQ(serial.normals.size(), parallel.normals.size());
  EXPECT_EQ(std::memcmp(serial.normals.data(), parallel.normals.data(), serial.normals.size() * sizeof(Vec3f)), 0);
  EXPECT_FALSE(serial.normals[105 * 640 + 105].allFinite());
  EXPECT_FALSE(serial.normals[0].allFinite() && !serial.points[0].allFinite());
  for (std::size_t i = 0; i < serial.size(); ++i) {
    if (!serial.points[i].allFinite()) {
      EXPECT_FALSE(serial.normals[i].allFinite());
    }
  }
}

// Oracle for the organised path: every pixel's window (neighbours within the depth-jump
// tolerance) through Eigen's SelfAdjointEigenSolver in double. Checks which pixels get a normal
// and, where the smallest eigenvalue is well separated, its direction and orientation.
void ExpectMatchesWindowPca(const PointCloud& cloud, const OrganizedNormalOptions& options, const char* what) {
  const int w = cloud.width, h = cloud.height, r = options.window_radius;
  double worst = 0;
  int compared = 0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      const Vec3f& p0 = cloud.points[i];
      const Vec3f& n = cloud.normals[i];
      if (!p0.allFinite()) {
        EXPECT_FALSE(n.allFinite()) << what << " " << u << "," << v;
        continue;
      }
      const double tolerance = options.max_depth_jump * std::abs(p0.z());
      std::vector<Vec3d> kept;
      for (int vv = std::max(0, v - r); vv <= std::min(h - 1, v + r); ++vv)
        for (int uu = std::max(0, u - r); uu <= std::min(w - 1, u + r); ++uu) {
          const Vec3f& q = cloud.points[static_cast<std::size_t>(vv) * w + uu];
          if (q.allFinite() && std::abs(q.z() - p0.z()) <= static_cast<float>(tolerance)) kept.push_back(q.cast<double>());
        }
      if (static_cast<int>(kept.size()) < options.min_neighbors) {
        EXPECT_FALSE(n.allFinite()) << what << " " << u << "," << v;
        continue;
      }
      Vec3d mean = Vec3d::Zero();
      for (const Vec3d& q : kept) mean += q;
      mean /= static_cast<double>(kept.size());
      Mat3d c = Mat3d::Zero();
      for (const Vec3d& q : kept) c += (q - mean) * (q - mean).transpose();
      const Eigen::SelfAdjointEigenSolver<Mat3d> solver(c);
      // Normals are undefined where the two smallest eigenvalues nearly coincide (lines, points).
      if (!(solver.eigenvalues()[1] >= 1.5 * solver.eigenvalues()[0] && solver.eigenvalues()[1] > 0)) continue;
      ASSERT_TRUE(n.allFinite()) << what << " " << u << "," << v;
      EXPECT_NEAR(n.norm(), 1.0, 1e-5);
      EXPECT_LE(n.dot(p0), 0.0f) << what << " " << u << "," << v;  // towards the camera
      const Vec3d truth = solver.eigenvectors().col(0);
      const Vec3d nd = n.cast<double>();
      worst = std::max(worst, AngleDeg(nd, truth.dot(nd) > 0 ? truth : -truth));
      ++compared;
    }
  }
  std::cout << "[ INFO ] " << what << ": " << compared << " normals, worst " << worst << " deg from Eigen\n";
  EXPECT_GT(compared, 100000);
  EXPECT_LT(worst, 0.002) << what;  // float solve where well conditioned: 0.0004 deg on the Kinect frame
}

TEST(EstimateNormalsOrganized, MatchesEigenSolverOnNoisySyntheticFrame) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const ImageF depth = NoisyDepth(k, 11, 0.002, 10);
  PointCloud cloud = CloudFromDepth(depth, k);
  const OrganizedNormalOptions options;
  EstimateNormalsOrganized(cloud, options);
  ExpectMatchesWindowPca(cloud, options, "noisy synthetic frame");
}

#ifdef PICKPOSE_TEST_WITH_IO
TEST(EstimateNormalsOrganized, MatchesEigenSolverOnRealKinectFrame) {
  const std::string path = std::string(PICKPOSE_SHARED_DATA) + "/pcl/milk_cartoon_all_small_clorox.pcd";
  if (!std::ifstream(path)) GTEST_SKIP() << "PCL scene not found: " << path;
  PointCloud cloud = ReadPcd(path);
  ASSERT_TRUE(cloud.Organized());
  OrganizedNormalOptions options;
  EstimateNormalsOrganized(cloud, options);
  ExpectMatchesWindowPca(cloud, options, "real Kinect frame");
  options.window_radius = 4;  // another window size through the same code
  EstimateNormalsOrganized(cloud, options);
  ExpectMatchesWindowPca(cloud, options, "real Kinect frame, radius 4");
}
#endif

TEST(EstimateNormalsOrganized, RejectsBadInput) {
  PointCloud unorganised;
  unorganised.points = {Vec3f(0, 0, 1), Vec3f(1, 0, 1), Vec3f(0, 1, 1)};
  EXPECT_THROW(EstimateNormalsOrganized(unorganised), Error);
  PointCloud empty;
  EXPECT_THROW(EstimateNormalsOrganized(empty), Error);
  PointCloud ok = CloudFromDepth(ImageF(4, 3, 1, 1.0f), [] {
    Intrinsics k;
    k.width = 4, k.height = 3, k.fx = k.fy = 100, k.cx = 2, k.cy = 1;
    return k;
  }());
  OrganizedNormalOptions bad;
  bad.window_radius = 0;
  EXPECT_THROW(EstimateNormalsOrganized(ok, bad), Error);
  EXPECT_FALSE(bad.Check().empty());
  EXPECT_TRUE(OrganizedNormalOptions{}.Check().empty());
  EstimateNormalsOrganized(ok);  // a tiny fronto-parallel plane
  EXPECT_LT((ok.normals[5] - Vec3f(0, 0, -1)).norm(), 1e-5);
}

TEST(EstimateNormalsKnn, SphereOutwardsAndPlaneTowardsViewpoint) {
  Rng rng(9);
  PointCloud sphere;
  const Vec3f centre(0.1f, -0.2f, 0.5f);
  for (int i = 0; i < 3000; ++i) {
    Vec3f d(rng.Normal(), rng.Normal(), rng.Normal());
    sphere.points.push_back(centre + 0.05f * d.normalized());
  }
  sphere.points.push_back(Vec3f::Constant(std::numeric_limits<float>::quiet_NaN()));
  EstimateNormalsKnn(sphere, 16, Vec3f::Zero(), /*outwards=*/true);
  double worst = 0;
  for (std::size_t i = 0; i + 1 < sphere.size(); ++i) {
    const Vec3d truth = (sphere.points[i] - centre).cast<double>().normalized();
    worst = std::max(worst, AngleDeg(sphere.normals[i].cast<double>(), truth));
  }
  EXPECT_LT(worst, 8.0);  // PCA over 16 neighbours on a curved, random sampling
  EXPECT_FALSE(sphere.normals.back().allFinite());

  PointCloud plane;
  for (int i = 0; i < 1000; ++i) plane.points.push_back(Vec3f(rng.Uniform(-1, 1), rng.Uniform(-1, 1), 2.0f));
  const Vec3f viewpoint(0.3f, 0.1f, 5.0f);  // behind the plane as seen from the origin
  EstimateNormalsKnn(plane, 10, viewpoint);
  for (std::size_t i = 0; i < plane.size(); ++i) {
    EXPECT_LT((plane.normals[i] - Vec3f(0, 0, 1)).norm(), 1e-4);
  }
  EstimateNormalsKnn(plane, 10);  // viewpoint at the origin
  for (std::size_t i = 0; i < plane.size(); ++i) EXPECT_LT((plane.normals[i] - Vec3f(0, 0, -1)).norm(), 1e-4);
  EXPECT_THROW(EstimateNormalsKnn(plane, 2), Error);
  PointCloud empty;
  EstimateNormalsKnn(empty);
  EXPECT_TRUE(empty.normals.empty());
}

// Oracle for the eigen-solver (Rayleigh quotient iteration on adjugates): Eigen's
// SelfAdjointEigenSolver on the same neighbourhoods, from flat to nearly isotropic noise.
TEST(EstimateNormalsKnn, MatchesEigenSolverPca) {
  Rng rng(31);
  for (double noise : {0.0001, 0.002, 0.01}) {
    PointCloud cloud;
    for (int i = 0; i < 2000; ++i) {
      const double x = rng.Uniform(-0.05, 0.05), y = rng.Uniform(-0.05, 0.05);
      cloud.points.push_back(Vec3f(x, y, 0.8 + 0.3 * x + 2.0 * x * y + rng.Normal(0, noise)));
    }
    EstimateNormalsKnn(cloud, 12);
    const KdTree tree(cloud.points);
    std::vector<int> idx;
    std::vector<float> d2;
    double worst = 0;
    for (std::size_t i = 0; i < cloud.size(); i += 7) {
      tree.Knn(cloud.points[i], 12, idx, d2);
      Vec3d mean = Vec3d::Zero();
      for (int j : idx) mean += cloud.points[j].cast<double>();
      mean /= idx.size();
      Mat3d c = Mat3d::Zero();
      for (int j : idx) c += (cloud.points[j].cast<double>() - mean) * (cloud.points[j].cast<double>() - mean).transpose();
      const Eigen::SelfAdjointEigenSolver<Mat3d> solver(c);
      const Vec3d truth = solver.eigenvectors().col(0);
      // Skip neighbourhoods whose two smallest eigenvalues nearly coincide (normal undefined).
      if (solver.eigenvalues()[1] < 1.5 * solver.eigenvalues()[0]) continue;
      worst = std::max(worst, AngleDeg(cloud.normals[i].cast<double>(), truth.dot(cloud.normals[i].cast<double>()) > 0 ? truth : -truth));
    }
    EXPECT_LT(worst, 0.01) << "noise " << noise;
  }
}

}  // namespace
}  // namespace pickpose
