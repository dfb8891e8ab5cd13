// pickpose/geometry/normals.h: surface normals for organised frames and unorganised clouds.
#pragma once

#include "pickpose/core/types.h"

namespace pickpose {

struct OrganizedNormalOptions {
  int window_radius = 2;          // pixels: a (2r+1)^2 neighbourhood
  double max_depth_jump = 0.02;   // metres relative per metre of depth: neighbours with
                                  // |z - z0| > max_depth_jump * z0 are ignored (edges)
  int min_neighbors = 5;
  bool parallel = true;           // OpenMP over fixed row blocks; same result as serial
  template <class V> void Visit(V& v) {
    v("window_radius", window_radius, "pixels", "half size of the square neighbourhood");
    v("max_depth_jump", max_depth_jump, "m/m", "ignore neighbours whose depth differs by more than this times the depth");
    v("min_neighbors", min_neighbors, "count", "fewer valid neighbours give a NaN normal");
    v("parallel", parallel, "-", "use OpenMP threads (identical results to the serial path)");
  }
  std::string Check() const;
};

// Normals of an organised cloud by neighbourhood PCA over the pixel window (integral images of
// first and second moments, so the cost is independent of the window), oriented towards the
// camera origin. Invalid where the point is NaN or has too few neighbours (NaN normal).
// Throws Error for an unorganised cloud or invalid options.
void EstimateNormalsOrganized(PointCloud& cloud, const OrganizedNormalOptions& options = {});

// Normals of an unorganised cloud by PCA over the k nearest neighbours, oriented towards
// `viewpoint` (scene clouds) — or outwards when `outwards` is true (model clouds: away from the
// centroid, then made consistent by propagation over the kNN graph). NaN points get NaN normals;
// k < 3 or a non-finite viewpoint throws Error.
void EstimateNormalsKnn(PointCloud& cloud, int k = 16, const Vec3f& viewpoint = Vec3f::Zero(),
                        bool outwards = false);

}  // namespace pickpose
