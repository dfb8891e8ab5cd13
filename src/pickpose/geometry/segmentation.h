// pickpose/geometry/segmentation.h: RANSAC plane fitting and Euclidean cluster extraction.
#pragma once

#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct PlaneRansacOptions {
  double distance_threshold = 0.01;  // metres
  int max_iterations = 1000;
  double probability = 0.999;        // stop early once this confident of the best model
  std::uint64_t seed = 1;
  template <class V> void Visit(V& v) {
    v("distance_threshold", distance_threshold, "m", "inlier distance to the plane");
    v("max_iterations", max_iterations, "count", "RANSAC iterations at most");
    v("probability", probability, "1", "stop when the best plane is found with this probability");
  }
  std::string Check() const;
};

struct PlaneFit {
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();  // n.x + d = 0, |n| = 1
  std::vector<int> inliers;                          // indices into the cloud
};
// Dominant plane by RANSAC, refined by least squares on its inliers. NaN points are ignored.
// Throws Error when fewer than 3 finite points exist.
PlaneFit FitPlaneRansac(const PointCloud& cloud, const PlaneRansacOptions& options = {});

struct EuclideanClusterOptions {
  double tolerance = 0.02;  // metres: points closer than this join a cluster (plank paper ref. [41])
  int min_size = 100;
  int max_size = 10000000;
  // Radians; > 0 and the cloud has normals: a point joins only when its normal differs from the
  // region's seed normal by less (near-planar region growing): a plank's top face becomes its
  // own cluster, apart from its sides and the boards it lies on. 0: distance only.
  double max_normal_angle = 0.0;
  // Metres; > 0 with max_normal_angle: neighbours also lie within this of the point's tangent
  // plane (a depth step such as a board's edge stops the region even where smoothed normals
  // turn gradually).
  double max_plane_distance = 0.0;
  template <class V> void Visit(V& v) {
    v("max_plane_distance", max_plane_distance, "m", "with max_normal_angle: neighbours lie within this of the tangent plane (0: no limit)");
    v("tolerance", tolerance, "m", "neighbour distance that links points into one cluster");
    v("max_normal_angle", max_normal_angle, "rad", "neighbours join only when their normals differ by less (0: no limit)");
    v("min_size", min_size, "points", "smaller clusters are dropped");
    v("max_size", max_size, "points", "larger clusters are dropped");
  }
  std::string Check() const;
};
// Clusters of the given points (all finite points when `indices` is empty), largest first;
// each cluster lists indices into `cloud`, sorted ascending.
std::vector<std::vector<int>> EuclideanClusters(const PointCloud& cloud,
                                                const std::vector<int>& indices,
                                                const EuclideanClusterOptions& options = {});

}  // namespace pickpose
