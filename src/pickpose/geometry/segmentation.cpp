#include "pickpose/geometry/segmentation.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/geometry/kdtree.h"

namespace pickpose {

std::string PlaneRansacOptions::Check() const {
  std::ostringstream why;
  if (!(distance_threshold > 0) || !std::isfinite(distance_threshold)) {
    why << "distance_threshold " << distance_threshold << " m must be positive";
  } else if (max_iterations < 1) {
    why << "max_iterations " << max_iterations << " must be at least 1";
  } else if (!(probability > 0 && probability < 1)) {
    why << "probability " << probability << " must lie in (0, 1)";
  }
  return why.str();
}

std::string EuclideanClusterOptions::Check() const {
  std::ostringstream why;
  if (!(tolerance > 0) || !std::isfinite(tolerance)) {
    why << "tolerance " << tolerance << " m must be positive";
  } else if (min_size < 1 || max_size < min_size) {
    why << "cluster sizes " << min_size << ".." << max_size << " must satisfy 1 <= min_size <= max_size";
  }
  return why.str();
}

namespace {

// Least-squares plane through the points: the centroid and the smallest principal direction.
bool FitPlaneLeastSquares(const std::vector<Vec3f>& points, const std::vector<int>& indices,
                          Eigen::Vector4d& plane) {
  if (indices.size() < 3) return false;
  Vec3d mean = Vec3d::Zero();
  for (int i : indices) mean += points[i].cast<double>();
  mean /= static_cast<double>(indices.size());
  Mat3d cov = Mat3d::Zero();
  for (int i : indices) {
    const Vec3d d = points[i].cast<double>() - mean;
    cov += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Mat3d> solver(cov);
  if (solver.info() != Eigen::Success) return false;
  const Vec3d n = solver.eigenvectors().col(0).normalized();
  if (!n.allFinite()) return false;
  plane << n, -n.dot(mean);
  return true;
}

void Inliers(const std::vector<Vec3f>& points, const std::vector<int>& finite, const Eigen::Vector4d& plane,
             double threshold, std::vector<int>& out) {
  out.clear();
  const Eigen::Vector3f n = plane.head<3>().cast<float>();
  const float d = static_cast<float>(plane[3]), t = static_cast<float>(threshold);
  for (int i : finite)
    if (std::abs(n.dot(points[i]) + d) <= t) out.push_back(i);
}

}  // namespace

PlaneFit FitPlaneRansac(const PointCloud& cloud, const PlaneRansacOptions& options) {
  RequireValid(options, "FitPlaneRansac");
  std::vector<int> finite;
  finite.reserve(cloud.size());
  for (int i = 0; i < static_cast<int>(cloud.size()); ++i)
    if (cloud.points[i].allFinite()) finite.push_back(i);
  Require(finite.size() >= 3, "FitPlaneRansac: the cloud has ", finite.size(),
          " finite points; a plane needs at least 3");
  const auto n = static_cast<std::uint32_t>(finite.size());
  const float t = static_cast<float>(options.distance_threshold);
  Rng rng(options.seed);
  PlaneFit best;
  std::size_t best_count = 0;
  double needed = options.max_iterations;
  for (int it = 0; it < options.max_iterations && it < needed; ++it) {
    // Fischler and Bolles 1981: a minimal sample of 3 distinct points.
    const std::uint32_t a = rng.Below(n);
    std::uint32_t b = rng.Below(n), c = rng.Below(n);
    if (a == b || a == c || b == c) continue;
    const Vec3d pa = cloud.points[finite[a]].cast<double>(), pb = cloud.points[finite[b]].cast<double>(),
                pc = cloud.points[finite[c]].cast<double>();
    Vec3d normal = (pb - pa).cross(pc - pa);
    const double len = normal.norm();
    if (!(len > 1e-12)) continue;  // collinear
    normal /= len;
    const Eigen::Vector3f nf = normal.cast<float>();
    const float df = static_cast<float>(-normal.dot(pa));
    std::size_t count = 0;
    for (int i : finite) count += std::abs(nf.dot(cloud.points[i]) + df) <= t;
    if (count > best_count) {
      best_count = count;
      best.plane << normal, -normal.dot(pa);
      // Iterations for `probability` of one all-inlier sample: log(1 - p) / log(1 - w^3).
      const double w = static_cast<double>(count) / n;
      const double miss = 1.0 - w * w * w;
      needed = miss <= 0 ? 0 : std::log(1.0 - options.probability) / std::log(miss);
    }
  }
  Require(best_count >= 3, "FitPlaneRansac: no plane found in ", finite.size(),
          " points (all samples collinear)");
  // Least-squares refit on the inliers, then the inliers of the refined plane (twice: the refit
  // can gain points the sample's plane missed).
  Inliers(cloud.points, finite, best.plane, options.distance_threshold, best.inliers);
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Vector4d refined;
    if (!FitPlaneLeastSquares(cloud.points, best.inliers, refined)) break;
    std::vector<int> inliers;
    Inliers(cloud.points, finite, refined, options.distance_threshold, inliers);
    if (inliers.size() < best.inliers.size()) break;
    best.plane = refined;
    best.inliers.swap(inliers);
  }
  return best;
}

std::vector<std::vector<int>> EuclideanClusters(const PointCloud& cloud, const std::vector<int>& indices,
                                                const EuclideanClusterOptions& options) {
  RequireValid(options, "EuclideanClusters");
  std::vector<int> selected;
  if (indices.empty()) {
    for (int i = 0; i < static_cast<int>(cloud.size()); ++i)
      if (cloud.points[i].allFinite()) selected.push_back(i);
  } else {
    for (int i : indices) {
      Require(i >= 0 && static_cast<std::size_t>(i) < cloud.size(), "EuclideanClusters: index ", i,
              " is outside the cloud of ", cloud.size(), " points");
      if (cloud.points[i].allFinite()) selected.push_back(i);
    }
    std::sort(selected.begin(), selected.end());
    selected.erase(std::unique(selected.begin(), selected.end()), selected.end());
  }
  std::vector<Vec3f> points(selected.size());
  for (std::size_t j = 0; j < selected.size(); ++j) points[j] = cloud.points[selected[j]];
  const KdTree tree(points);
  // Rusu 2009 (plank paper ref. [41]), as PCL's extractEuclideanClusters: region growing over
  // neighbours closer than `tolerance`.
  std::vector<char> done(points.size(), 0);
  std::vector<std::vector<int>> clusters;
  std::vector<int> queue, found;
  const float radius = static_cast<float>(options.tolerance);
  const bool smooth = options.max_normal_angle > 0 && cloud.HasNormals();
  const float min_cos = static_cast<float>(std::cos(options.max_normal_angle));
  for (std::size_t seed = 0; seed < points.size(); ++seed) {
    if (done[seed]) continue;
    queue.assign(1, static_cast<int>(seed));
    done[seed] = 1;
    for (std::size_t head = 0; head < queue.size(); ++head) {
      tree.RadiusUnsorted(points[queue[head]], radius, found);
      for (int j : found) {
        if (done[j]) continue;
        if (smooth) {
          // Near-planar regions: normals within the angle of the seed's (a slow turn over many
          // neighbours does not leak over a board's rounded edge onto the board below) and
          // neighbours near the current point's tangent plane (a depth step ends the region).
          const Vec3f& n = cloud.normals[selected[queue[head]]];
          if (cloud.normals[selected[seed]].dot(cloud.normals[selected[j]]) < min_cos) continue;
          if (options.max_plane_distance > 0 && std::abs(n.dot(points[j] - points[queue[head]])) > options.max_plane_distance)
            continue;
        }
        done[j] = 1;
        queue.push_back(j);
      }
    }
    const int size = static_cast<int>(queue.size());
    if (size < options.min_size || size > options.max_size) continue;
    std::vector<int> cluster(queue.size());
    for (std::size_t k = 0; k < queue.size(); ++k) cluster[k] = selected[queue[k]];
    std::sort(cluster.begin(), cluster.end());
    clusters.push_back(std::move(cluster));
  }
  std::stable_sort(clusters.begin(), clusters.end(),
                   [](const std::vector<int>& a, const std::vector<int>& b) { return a.size() > b.size(); });
  return clusters;
}

}  // namespace pickpose
