// pickpose/geometry/cloud.h: clouds from depth, voxel downsampling, transforms.
#pragma once

#include "pickpose/core/types.h"

namespace pickpose {

// Organised cloud (width x height of the depth image) in the camera frame; pixels without depth
// (0) become NaN points. Colours are copied when `color` is given and has the same size.
PointCloud CloudFromDepth(const ImageF& depth, const Intrinsics& intrinsics,
                          const ImageU8* color = nullptr);

// Voxel-grid downsampling: one point per occupied voxel (edge `voxel_size` metres), the mean of
// its points; normals averaged and renormalised, colours averaged. Output unorganised, voxels in
// a deterministic order (sorted by voxel key). NaN points are dropped.
PointCloud VoxelDownsample(const PointCloud& cloud, float voxel_size);

// The cloud with points (and normals) mapped by b_from_a.
PointCloud Transformed(const PointCloud& cloud_in_a, const Pose& b_from_a);

}  // namespace pickpose
