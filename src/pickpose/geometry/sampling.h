// pickpose/geometry/sampling.h: points on mesh surfaces and model visibility.
#pragma once

#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"

namespace pickpose {

// `count` points sampled uniformly on the surface (area-weighted triangles, uniform barycentric),
// with the face normal (outwards: counter-clockwise faces) and the colour interpolated from vertex
// colours or looked up in the texture. Deterministic for a given rng state. Throws Error for a
// mesh without faces or with zero area.
PointCloud SampleSurface(const Mesh& mesh, int count, Rng& rng);
// Points at roughly `spacing` metres: sample densely, then keep a Poisson-disk-like subset.
PointCloud SampleSurfaceSpacing(const Mesh& mesh, double spacing, Rng& rng);

// Model diameter: the largest distance between two points (exact on the convex hull vertices
// for small sets, else a tight 2-approximation refined by sampling). Metres.
double Diameter(const std::vector<Vec3f>& points);

// Indices of model points visible from the camera at camera_from_model: normal facing the camera
// (back-face culling) and not hidden behind other model points in a point-splat z-buffer at
// `intrinsics` (tolerance metres). Points outside the image are not visible.
std::vector<int> VisibleModelPoints(const PointCloud& model, const Pose& camera_from_model,
                                    const Intrinsics& intrinsics, double depth_tolerance = 0.005);

}  // namespace pickpose
