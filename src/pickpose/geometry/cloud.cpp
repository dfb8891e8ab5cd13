#include "pickpose/geometry/cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "pickpose/core/error.h"

namespace pickpose {

PointCloud CloudFromDepth(const ImageF& depth, const Intrinsics& intrinsics, const ImageU8* color) {
  const std::string why = intrinsics.Check();
  Require(why.empty(), "CloudFromDepth: camera: ", why);
  Require(depth.width == intrinsics.width && depth.height == intrinsics.height && depth.channels == 1,
          "CloudFromDepth: depth image is ", depth.width, "x", depth.height, "x", depth.channels,
          " but the camera is ", intrinsics.width, "x", intrinsics.height, "x1");
  Require(depth.data.size() == static_cast<std::size_t>(depth.width) * depth.height,
          "CloudFromDepth: depth image holds ", depth.data.size(), " values for ", depth.width, "x",
          depth.height);
  PointCloud cloud;
  cloud.width = depth.width;
  cloud.height = depth.height;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cloud.points.assign(depth.data.size(), Vec3f::Constant(nan));
  const bool with_color = color && color->width == depth.width && color->height == depth.height &&
                          color->channels == 3 && color->data.size() == depth.data.size() * 3;
  if (with_color) cloud.colors.assign(depth.data.size(), Rgb8::Zero());
  const float fx_inv = static_cast<float>(1.0 / intrinsics.fx), fy_inv = static_cast<float>(1.0 / intrinsics.fy);
  const float cx = static_cast<float>(intrinsics.cx), cy = static_cast<float>(intrinsics.cy);
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * depth.width + u;
      const float z = depth.data[i];
      if (with_color) {
        cloud.colors[i] = Rgb8(color->data[3 * i], color->data[3 * i + 1], color->data[3 * i + 2]);
      }
      if (!(z > 0) || !std::isfinite(z)) continue;  // 0 = no measurement
      cloud.points[i] = Vec3f((u - cx) * z * fx_inv, (v - cy) * z * fy_inv, z);
    }
  }
  return cloud;
}

PointCloud VoxelDownsample(const PointCloud& cloud, float voxel_size) {
  Require(std::isfinite(voxel_size) && voxel_size > 0, "VoxelDownsample: voxel size ", voxel_size,
          " m must be positive and finite");
  const bool normals = cloud.HasNormals(), colors = cloud.HasColors();
  struct Entry {
    std::int64_t x, y, z;
    int index;
  };
  std::vector<Entry> entries;
  entries.reserve(cloud.size());
  const double inv = 1.0 / voxel_size;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Vec3f& p = cloud.points[i];
    if (!p.allFinite()) continue;
    const double kx = std::floor(p.x() * inv), ky = std::floor(p.y() * inv), kz = std::floor(p.z() * inv);
    Require(std::abs(kx) < 1e15 && std::abs(ky) < 1e15 && std::abs(kz) < 1e15,
            "VoxelDownsample: point ", i, " lies too far from the origin for voxel size ", voxel_size);
    entries.push_back({static_cast<std::int64_t>(kx), static_cast<std::int64_t>(ky),
                       static_cast<std::int64_t>(kz), static_cast<int>(i)});
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    if (a.x != b.x) return a.x < b.x;
    if (a.y != b.y) return a.y < b.y;
    if (a.z != b.z) return a.z < b.z;
    return a.index < b.index;
  });
  PointCloud out;
  for (std::size_t begin = 0; begin < entries.size();) {
    std::size_t end = begin + 1;
    while (end < entries.size() && entries[end].x == entries[begin].x &&
           entries[end].y == entries[begin].y && entries[end].z == entries[begin].z) {
      ++end;
    }
    Vec3d p = Vec3d::Zero(), n = Vec3d::Zero(), c = Vec3d::Zero();
    int n_count = 0;
    for (std::size_t j = begin; j < end; ++j) {
      const int i = entries[j].index;
      p += cloud.points[i].cast<double>();
      if (normals && cloud.normals[i].allFinite()) {
        n += cloud.normals[i].cast<double>();
        ++n_count;
      }
      if (colors) c += cloud.colors[i].cast<double>();
    }
    const double count = static_cast<double>(end - begin);
    out.points.push_back((p / count).cast<float>());
    if (normals) {
      const double len = n.norm();
      out.normals.push_back(n_count > 0 && len > 1e-12 ? Vec3f((n / len).cast<float>())
                                                       : Vec3f::Constant(std::numeric_limits<float>::quiet_NaN()));
    }
    if (colors) {
      const Vec3d m = c / count;
      out.colors.push_back(Rgb8(static_cast<std::uint8_t>(std::lround(m.x())),
                                static_cast<std::uint8_t>(std::lround(m.y())),
                                static_cast<std::uint8_t>(std::lround(m.z()))));
    }
    begin = end;
  }
  out.width = static_cast<int>(out.points.size());
  out.height = 1;
  return out;
}

PointCloud Transformed(const PointCloud& cloud_in_a, const Pose& b_from_a) {
  PointCloud out = cloud_in_a;
  const Eigen::Matrix3f r = b_from_a.rotation().cast<float>();
  const Vec3f t = b_from_a.translation().cast<float>();
  for (auto& p : out.points) p = r * p + t;  // NaN stays NaN
  for (auto& n : out.normals) n = r * n;
  return out;
}

}  // namespace pickpose
