#include "pickpose/geometry/cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include <absl/container/flat_hash_map.h>

#include <Eigen/Eigenvalues>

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
  const int channels = color ? color->channels : 0;
  const bool with_color = color && color->width == depth.width && color->height == depth.height && channels >= 3 &&
                          color->data.size() == depth.data.size() * static_cast<std::size_t>(channels);
  if (with_color) cloud.colors.assign(depth.data.size(), Rgb8::Zero());
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * depth.width + u;
      const float z = depth.data[i];
      if (with_color) {
        const std::uint8_t* c = &color->data[static_cast<std::size_t>(channels) * i];
        cloud.colors[i] = Rgb8(c[0], c[1], c[2]);
      }
      if (!(z > 0) || !std::isfinite(z)) continue;  // 0 = no measurement
      cloud.points[i] = intrinsics.Backproject(u, v, z).cast<float>();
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

ImageF DepthFromCloud(const PointCloud& organised) {
  Require(organised.Organized(), "DepthFromCloud: the cloud is not organised (", organised.width, "x",
          organised.height, " for ", organised.size(), " points)");
  ImageF depth(organised.width, organised.height, 1, 0.0f);
  for (std::size_t i = 0; i < organised.size(); ++i) {
    const Vec3f& p = organised.points[i];
    if (p.allFinite() && p.z() > 0) depth.data[i] = p.z();
  }
  return depth;
}

Intrinsics IntrinsicsFromOrganizedCloud(const PointCloud& cloud, double max_rms) {
  Require(cloud.Organized() && cloud.width > 0 && cloud.height > 0,
          "IntrinsicsFromOrganizedCloud: the cloud is not organised (", cloud.width, "x", cloud.height, ")");
  // Two independent 1-D regressions: u against x / z, v against y / z (normal equations).
  double su = 0, sa = 0, saa = 0, sau = 0, sv = 0, sb = 0, sbb = 0, sbv = 0;
  std::size_t n = 0;
  for (int v = 0; v < cloud.height; ++v)
    for (int u = 0; u < cloud.width; ++u) {
      const Vec3f& p = cloud.points[static_cast<std::size_t>(v) * cloud.width + u];
      if (!p.allFinite() || !(p.z() > 0)) continue;
      const double a = p.x() / static_cast<double>(p.z()), b = p.y() / static_cast<double>(p.z());
      su += u, sa += a, saa += a * a, sau += a * u;
      sv += v, sb += b, sbb += b * b, sbv += b * v;
      ++n;
    }
  Require(n >= 100, "IntrinsicsFromOrganizedCloud: only ", n, " valid points (need 100)");
  const double dn = static_cast<double>(n);
  const double det_u = dn * saa - sa * sa, det_v = dn * sbb - sb * sb;
  Require(det_u > 0 && det_v > 0, "IntrinsicsFromOrganizedCloud: the points span no field of view");
  Intrinsics k;
  k.width = cloud.width;
  k.height = cloud.height;
  k.fx = (dn * sau - sa * su) / det_u;
  k.cx = (su - k.fx * sa) / dn;
  k.fy = (dn * sbv - sb * sv) / det_v;
  k.cy = (sv - k.fy * sb) / dn;
  double sq = 0;
  for (int v = 0; v < cloud.height; ++v)
    for (int u = 0; u < cloud.width; ++u) {
      const Vec3f& p = cloud.points[static_cast<std::size_t>(v) * cloud.width + u];
      if (!p.allFinite() || !(p.z() > 0)) continue;
      const Vec2d uv = k.Project(p.cast<double>());
      sq += (uv - Vec2d(u, v)).squaredNorm();
    }
  const double rms = std::sqrt(sq / dn);
  Require(rms <= max_rms && k.Valid(), "IntrinsicsFromOrganizedCloud: the points do not follow a pinhole projection (RMS ",
          rms, " px, fx ", k.fx, ", fy ", k.fy, ")");
  return k;
}

namespace {

// Sums of one voxel for VoxelDownsampleWithNormals (the second moments are symmetric: 6 values).
struct VoxelMoments {
  double sum[3] = {0, 0, 0};
  double outer[6] = {0, 0, 0, 0, 0, 0};  // xx xy xz yy yz zz
  int count = 0;
  int source = -1;  // first input point in the voxel
};

}  // namespace

PointCloud VoxelDownsampleWithNormals(const PointCloud& cloud, float voxel, const Vec3f& viewpoint, bool outwards,
                                      std::vector<int>* source) {
  Require(voxel > 0 && std::isfinite(voxel), "VoxelDownsampleWithNormals: voxel size must be positive, got ", voxel);
  const bool has_normals = cloud.HasNormals();
  const bool has_colors = cloud.HasColors();
  // 1. Per-voxel sums in input order. Open-addressing map (Abseil); consecutive points of an
  // organised row mostly share a voxel, so the last voxel is checked first.
  absl::flat_hash_map<std::uint64_t, int> index;
  std::vector<VoxelMoments> voxels;
  std::vector<std::uint64_t> keys;
  std::vector<Eigen::Vector3d> normal_sums, color_sums;  // only when the input has them
  index.reserve(cloud.size() / 4 + 16);
  voxels.reserve(cloud.size() / 4 + 16);
  keys.reserve(cloud.size() / 4 + 16);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  int finite = 0;
  std::uint64_t last_key = ~std::uint64_t{0};
  int last = -1;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Vec3f& p = cloud.points[i];
    if (!p.allFinite()) continue;
    if (has_normals && !cloud.normals[i].allFinite()) continue;
    // Checked before the conversion: a float beyond int's range converts to int with undefined
    // behaviour (a point at 1e30 m, say, from a corrupt file).
    const Eigen::Array3f q = (p / voxel).array().floor();
    Require((q.abs() < static_cast<float>(1 << 20)).all(), "VoxelDownsampleWithNormals: point ", i,
            " is too far from the origin for the voxel size");
    const Eigen::Vector3i c(q.cast<int>());
    const std::uint64_t key = VoxelKey(c);
    if (key != last_key) {
      auto [it, inserted] = index.try_emplace(key, static_cast<int>(voxels.size()));
      if (inserted) {
        voxels.emplace_back();
        keys.push_back(key);
        voxels.back().source = static_cast<int>(i);
        if (has_normals) normal_sums.emplace_back(Eigen::Vector3d::Zero());
        if (has_colors) color_sums.emplace_back(Eigen::Vector3d::Zero());
      }
      last_key = key;
      last = it->second;
    }
    VoxelMoments& m = voxels[last];
    const double x = p.x(), y = p.y(), z = p.z();
    m.sum[0] += x, m.sum[1] += y, m.sum[2] += z;
    m.outer[0] += x * x, m.outer[1] += x * y, m.outer[2] += x * z;
    m.outer[3] += y * y, m.outer[4] += y * z, m.outer[5] += z * z;
    if (has_normals) normal_sums[last] += cloud.normals[i].cast<double>();
    if (has_colors) color_sums[last] += cloud.colors[i].cast<double>();
    ++m.count;
    centroid += Eigen::Vector3d(x, y, z);
    ++finite;
  }
  if (finite > 0) centroid /= finite;
  // 2. Deterministic output order: voxels sorted by (z, y, x), their sums in that order.
  std::vector<int> order(voxels.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return keys[a] < keys[b]; });
  std::vector<VoxelMoments> sorted(voxels.size());
  std::vector<std::uint64_t> sorted_keys(voxels.size());
  for (std::size_t k = 0; k < order.size(); ++k) sorted[k] = voxels[order[k]], sorted_keys[k] = keys[order[k]];
  // Rows (z, y) of the sorted voxels: row key -> first voxel; a row's voxels are contiguous.
  const auto row_of = [](std::uint64_t key) { return key >> kVoxelKeyBits; };
  absl::flat_hash_map<std::uint64_t, std::pair<int, int>> rows;  // row key -> [first, end)
  rows.reserve(sorted.size() / 8 + 16);
  for (std::size_t k = 0; k < sorted.size(); ++k) {
    auto [it, inserted] = rows.try_emplace(row_of(sorted_keys[k]), static_cast<int>(k), static_cast<int>(k));
    it->second.second = static_cast<int>(k) + 1;
  }
  constexpr std::uint64_t kMask = (std::uint64_t{1} << kVoxelKeyBits) - 1;  // one coordinate
  const auto x_of = [](std::uint64_t key) { return static_cast<std::int64_t>(key & kMask); };

  PointCloud out;
  out.points.reserve(voxels.size());
  out.normals.reserve(voxels.size());
  if (source) source->clear();
  // 3. PCA over the 3x3x3 neighbourhood of each voxel: a sweep along each row keeps one cursor
  // in each of the 9 neighbouring rows (dz, dy), which only move forward. Sums are taken in
  // (dz, dy, dx) order.
  int cursor[9], row_end[9];
  for (std::size_t k = 0; k < sorted.size(); ++k) {
    const std::uint64_t key = sorted_keys[k];
    if (k == 0 || row_of(key) != row_of(sorted_keys[k - 1])) {
      const std::uint64_t row = row_of(key);  // (z << 21) | y, both biased
      for (int r = 0; r < 9; ++r) {
        const std::int64_t dz = r / 3 - 1, dy = r % 3 - 1;
        const std::uint64_t zb = (row >> kVoxelKeyBits) + dz, yb = (row & kMask) + dy;
        cursor[r] = row_end[r] = 0;
        if (zb > kMask || yb > kMask) continue;  // off the grid
        auto it = rows.find((zb << kVoxelKeyBits) | yb);
        if (it == rows.end()) continue;
        cursor[r] = it->second.first;
        row_end[r] = it->second.second;
      }
    }
    const int vi = order[k];
    const VoxelMoments& m = sorted[k];
    const Eigen::Vector3d mean = Eigen::Vector3d(m.sum[0], m.sum[1], m.sum[2]) / m.count;
    Eigen::Vector3d normal;
    if (has_normals) {
      if (normal_sums[vi].norm() < 1e-9) continue;
      normal = normal_sums[vi].normalized();
    } else {
      double sum[3] = {0, 0, 0}, outer[6] = {0, 0, 0, 0, 0, 0};
      int count = 0;
      const std::int64_t x = x_of(key);
      for (int r = 0; r < 9; ++r) {
        int& q = cursor[r];
        while (q < row_end[r] && x_of(sorted_keys[q]) < x - 1) ++q;
        for (int j = q; j < row_end[r] && x_of(sorted_keys[j]) <= x + 1; ++j) {
          const VoxelMoments& n = sorted[j];
          for (int t = 0; t < 3; ++t) sum[t] += n.sum[t];
          for (int t = 0; t < 6; ++t) outer[t] += n.outer[t];
          count += n.count;
        }
      }
      if (count < 3) continue;
      const Eigen::Vector3d mu = Eigen::Vector3d(sum[0], sum[1], sum[2]) / count;
      Eigen::Matrix3d second;
      second << outer[0], outer[1], outer[2], outer[1], outer[3], outer[4], outer[2], outer[4], outer[5];
      const Eigen::Matrix3d cov = second / count - mu * mu.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
      const Eigen::Vector3d ev = eig.eigenvalues();
      if (!(ev(1) > 1e-3 * ev(2)) || !(ev(2) > 0)) continue;  // line or point: no normal
      normal = eig.eigenvectors().col(0);
      const Eigen::Vector3d toward = outwards ? Eigen::Vector3d(mean - centroid)
                                              : Eigen::Vector3d(viewpoint.cast<double>() - mean);
      if (normal.dot(toward) < 0) normal = -normal;
    }
    out.points.push_back(mean.cast<float>());
    out.normals.push_back(normal.cast<float>());
    if (has_colors) {
      const Eigen::Vector3d c = color_sums[vi] / m.count;
      out.colors.push_back(c.array().round().min(255).max(0).cast<std::uint8_t>().matrix());
    }
    if (source) source->push_back(m.source);
  }
  out.width = static_cast<int>(out.points.size());
  out.height = 1;
  return out;
}

PixelRoi ParseRoi(const std::string& text) {
  PixelRoi roi;
  int* fields[4] = {&roi.u0, &roi.v0, &roi.u1, &roi.v1};
  std::size_t start = 0;
  for (int k = 0; k < 4; ++k) {
    const std::size_t comma = text.find(',', start);
    Require((k < 3) == (comma != std::string::npos), "ROI '", text, "': expected u0,v0,u1,v1 (four pixel numbers)");
    const std::string cell = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    char* end = nullptr;
    const long v = std::strtol(cell.c_str(), &end, 10);
    Require(!cell.empty() && end && *end == '\0' && v >= 0 && v <= 100000, "ROI '", text, "': '", cell,
            "' is not a pixel coordinate (a whole number >= 0)");
    *fields[k] = static_cast<int>(v);
    start = comma + 1;
  }
  Require(!roi.Empty(), "ROI '", text, "': u1 must be >= u0 and v1 >= v0");
  return roi;
}

void MaskDepthOutsideRoi(ImageF& depth, const PixelRoi& roi) {
  Require(!roi.Empty(), "ROI ", roi.u0, ",", roi.v0, ",", roi.u1, ",", roi.v1, " is empty");
  Require(roi.u0 < depth.width && roi.v0 < depth.height, "ROI ", roi.u0, ",", roi.v0, ",", roi.u1, ",", roi.v1,
          " lies outside the ", depth.width, "x", depth.height, " image");
  for (int v = 0; v < depth.height; ++v)
    for (int u = 0; u < depth.width; ++u)
      if (u < roi.u0 || u > roi.u1 || v < roi.v0 || v > roi.v1) depth.At(u, v) = 0.0f;
}

}  // namespace pickpose
