// pickpose/geometry/cloud.h: clouds from depth, voxel downsampling, transforms.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

// Organised cloud (width x height of the depth image) in the camera frame; pixels without depth
// (0) become NaN points. Each point is Intrinsics::Backproject in double, rounded to float once.
// Colours (the first 3 channels) are copied when `color` is given, has the same size and at least
// 3 channels.
PointCloud CloudFromDepth(const ImageF& depth, const Intrinsics& intrinsics,
                          const ImageU8* color = nullptr);

// The depth image (metres) of an organised cloud in its camera frame: each point's z, 0 where
// the point is not finite or not in front of the camera (CloudFromDepth's inverse). Throws
// Error for an unorganised cloud.
ImageF DepthFromCloud(const PointCloud& organised);

// A region of interest in pixels: columns u0..u1 and rows v0..v1, inclusive (the usual way a
// cell crops its bin). ParseRoi reads "u0,v0,u1,v1" (throws Error naming the text for anything
// else); MaskDepthOutsideRoi sets every depth pixel outside the region to 0 (no measurement) and
// throws Error when the region is empty or lies outside the image.
struct PixelRoi {
  int u0 = 0, v0 = 0, u1 = -1, v1 = -1;
  bool Empty() const { return u1 < u0 || v1 < v0; }
};
PixelRoi ParseRoi(const std::string& text);
void MaskDepthOutsideRoi(ImageF& depth, const PixelRoi& roi);

// Key of integer voxel coordinates for hash maps and sorting: each coordinate (|c| < 2^20) biased
// into kVoxelKeyBits bits, z most significant, so that keys sort in (z, y, x) order and
// key >> kVoxelKeyBits identifies the voxel's row (z, y).
constexpr int kVoxelKeyBits = 21;
inline std::uint64_t VoxelKey(const Eigen::Vector3i& c) {
  const auto biased = [](int v) {
    return static_cast<std::uint64_t>(static_cast<std::uint32_t>(v + (1 << 20))) & ((std::uint64_t{1} << kVoxelKeyBits) - 1);
  };
  return (biased(c.z()) << (2 * kVoxelKeyBits)) | (biased(c.y()) << kVoxelKeyBits) | biased(c.x());
}

// Voxel-grid downsampling: one point per occupied voxel (edge `voxel_size` metres), the mean of
// its points; normals averaged and renormalised, colours averaged. Output unorganised, voxels in
// a deterministic order (sorted by voxel key). NaN points are dropped.
PointCloud VoxelDownsample(const PointCloud& cloud, float voxel_size);

// Voxel grid of edge `voxel` over the finite points with a normal for each output point, for
// scenes subsampled before point pair features (ppf/): one point per occupied voxel (the mean),
// mean colour when the cloud has colours. Normals by PCA of the full-resolution second moments of
// the 3x3x3 voxel neighbourhood (radius about 1.5 voxels), oriented towards `viewpoint`, or away
// from the centroid when `outwards`; the input's normals are averaged instead when it has them.
// Points whose neighbourhood is degenerate (fewer than 3 points, or a line) are dropped. Output
// sorted by voxel (z, y, x). `source` (optional) receives, for each output point, the index of an
// input point in its voxel.
PointCloud VoxelDownsampleWithNormals(const PointCloud& cloud, float voxel, const Vec3f& viewpoint,
                                      bool outwards, std::vector<int>* source = nullptr);

// Pinhole intrinsics of an organised cloud in its camera frame (such as a PCL or OpenNI PCD saved
// without them): least squares of u = fx x / z + cx and v = fy y / z + cy over its valid pixels.
// Throws Error for unorganised clouds, fewer than 100 valid points, or when the points do not
// follow a pinhole projection (RMS reprojection error above `max_rms` pixels).
Intrinsics IntrinsicsFromOrganizedCloud(const PointCloud& cloud, double max_rms = 0.5);

// The cloud with points (and normals) mapped by b_from_a.
PointCloud Transformed(const PointCloud& cloud_in_a, const Pose& b_from_a);

}  // namespace pickpose
