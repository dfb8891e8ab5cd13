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

// Total area of the mesh's triangles, square metres (0 without faces).
double SurfaceArea(const Mesh& mesh);

// Model diameter: the largest distance between two finite points, metres (0 for fewer than 2).
// Exact (all pairs) up to 3000 points; above, the exact diameter of the extreme points along 512
// directions refined by farthest-point sweeps: a lower bound within 0.4 % (usually exact).
double Diameter(const std::vector<Vec3f>& points);

// Typical spacing of points sampled on a surface: sqrt(pi r^2 / 8) with r the median distance
// to the 8th nearest neighbour over `samples` evenly spaced points (brute force,
// O(samples * n)), i.e. the side of the square of surface per point. 0 for < 2 points. Metres.
double PointSpacing(const std::vector<Vec3f>& points, int samples = 64);

// Indices of model points visible from the camera at camera_from_model: normal facing the camera
// (back-face culling) and not hidden behind other model points in a point-splat z-buffer at
// `intrinsics` (tolerance metres). Points outside the image are not visible.
// Each point is a surfel (a disc of radius 2 x point_spacing in its tangent plane, at most 8
// pixels across), so that surfaces behind do not show through the gaps between random samples;
// points without normals are constant-depth squares and are not culled. The first overload
// estimates the spacing with PointSpacing (estimate it once and call the second in loops).
// Indices ascending. Throws Error for invalid intrinsics.
std::vector<int> VisibleModelPoints(const PointCloud& model, const Pose& camera_from_model,
                                    const Intrinsics& intrinsics, double depth_tolerance = 0.005);
std::vector<int> VisibleModelPoints(const PointCloud& model, const Pose& camera_from_model,
                                    const Intrinsics& intrinsics, double depth_tolerance,
                                    double point_spacing);

// Depth image (metres, 0 = no surface) of a dense surface sampling with normals seen at
// camera_from_model: a point-splat z-buffer. Pass 1 keeps the nearest front-facing sample depth
// over each sample's 3x3 pixels (occlusion); pass 2 gives each pixel the depth of the front-surface
// sample (within 2 mm of pass 1) projecting closest to the pixel centre, taken where the pixel's
// ray meets that sample's tangent plane: the surface's depth along the ray. Use samples several
// times denser than the pixels (test scenes, benchmarks; the renderer module draws meshes).
ImageF SplatDepth(const PointCloud& dense, const Pose& camera_from_model, const Intrinsics& intrinsics);

}  // namespace pickpose
