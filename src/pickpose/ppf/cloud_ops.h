// pickpose/ppf/cloud_ops.h: the point-cloud steps the PPF pipeline needs, kept small and local.
//
// Voxel subsampling with PCA normals from full-resolution voxel moments, a radius/nearest index
// (nanoflann 1.4), area-weighted surface sampling and an exact-on-a-subset diameter.
// All in metres.
#pragma once

#include <memory>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"

namespace pickpose::ppf {

// Voxel grid of edge `voxel` over the finite points: one point per occupied voxel (the mean),
// mean colour when the cloud has colours. Normals by PCA of the second moments of the 3x3x3
// voxel neighbourhood (radius about 1.5 voxels, full resolution); oriented towards `viewpoint`,
// or away from the centroid when `outwards`. Normals of the input are averaged instead when
// present. Points whose neighbourhood is degenerate (fewer than 3 points, or a line) are dropped.
// `source` (optional) receives, for each output point, the index of an input point in its voxel.
PointCloud VoxelSubsample(const PointCloud& cloud, float voxel, const Vec3f& viewpoint,
                          bool outwards, std::vector<int>* source = nullptr);

// A kd-tree over points (not owned: the vector must outlive the index).
class PointIndex {
 public:
  explicit PointIndex(const std::vector<Vec3f>& points);
  ~PointIndex();
  // Indices within `radius` metres (unsorted).
  void Radius(const Vec3f& query, float radius, std::vector<int>& out) const;
  // Nearest index and its squared distance, -1 when empty.
  int Nearest(const Vec3f& query, float* squared_distance) const;
  // k nearest (closest first).
  void Knn(const Vec3f& query, int k, std::vector<int>& out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// `count` points on the surface, area-weighted, with the face normal (counter-clockwise faces
// point outwards) and vertex colours interpolated when the mesh has them.
PointCloud SampleMeshSurface(const Mesh& mesh, int count, Rng& rng);
// Total face area in square metres.
double MeshArea(const Mesh& mesh);

// Largest distance between two points: exact for up to `exact_limit` points, else exact on an
// evenly strided subset refined by a farthest-point pass over all points.
double PointsDiameter(const std::vector<Vec3f>& points, std::size_t exact_limit = 3000);

// Smallest and largest eigenvalue ratios of the points' covariance: returns lambda_mid / lambda_max
// (0 for collinear or coincident points).
double PlanarityRatio(const std::vector<Vec3f>& points);

}  // namespace pickpose::ppf
