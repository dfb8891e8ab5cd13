// pickpose/geometry/kdtree.h: a 3-D kd-tree over float points (nanoflann 1.4 underneath).
//
// The tree never owns the points: the vector must outlive the tree and stay unchanged.
// Non-finite points are skipped at build time (indices still refer to the original vector).
// An empty tree answers every query with no result, and so does every tree for a non-finite
// query point.
#pragma once

#include <memory>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

class KdTree {
 public:
  explicit KdTree(const std::vector<Vec3f>& points, int leaf_size = 10);
  ~KdTree();
  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;

  std::size_t size() const;  // number of indexed (finite) points
  // Index of the nearest point and its squared distance; -1 for an empty tree.
  int Nearest(const Vec3f& query, float* squared_distance = nullptr) const;
  // Up to k nearest, closest first.
  void Knn(const Vec3f& query, int k, std::vector<int>& indices, std::vector<float>& squared_distances) const;
  // All points within `radius` (metres; not squared), closest first.
  void Radius(const Vec3f& query, float radius, std::vector<int>& indices,
              std::vector<float>& squared_distances) const;
  // The same set of points in no particular order, without distances (region growing).
  void RadiusUnsorted(const Vec3f& query, float radius, std::vector<int>& indices) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickpose
