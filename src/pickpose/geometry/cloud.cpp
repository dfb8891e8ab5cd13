#include "pickpose/geometry/cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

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

// Sums of one voxel for VoxelDownsampleWithNormals.
struct VoxelMoments {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
  Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
  Eigen::Vector3d color_sum = Eigen::Vector3d::Zero();
  int count = 0;
  int source = -1;
};

std::uint64_t PackVoxel(int x, int y, int z) {
  const auto u = [](int v) { return static_cast<std::uint64_t>(static_cast<std::uint32_t>(v + (1 << 20))) & 0x1FFFFF; };
  return (u(x) << 42) | (u(y) << 21) | u(z);
}

}  // namespace

PointCloud VoxelDownsampleWithNormals(const PointCloud& cloud, float voxel, const Vec3f& viewpoint, bool outwards,
                                      std::vector<int>* source) {
  Require(voxel > 0 && std::isfinite(voxel), "VoxelDownsampleWithNormals: voxel size must be positive, got ", voxel);
  const bool has_normals = cloud.HasNormals();
  const bool has_colors = cloud.HasColors();
  std::unordered_map<std::uint64_t, int> index;
  std::vector<VoxelMoments> voxels;
  std::vector<Eigen::Vector3i> coords;
  index.reserve(cloud.size() / 4 + 16);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  int finite = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Vec3f& p = cloud.points[i];
    if (!p.allFinite()) continue;
    if (has_normals && !cloud.normals[i].allFinite()) continue;
    const Eigen::Vector3i c((p / voxel).array().floor().cast<int>());
    Require((c.array().abs() < (1 << 20)).all(), "VoxelDownsampleWithNormals: point ", i,
            " is too far from the origin for the voxel size");
    const std::uint64_t key = PackVoxel(c.x(), c.y(), c.z());
    auto [it, inserted] = index.emplace(key, static_cast<int>(voxels.size()));
    if (inserted) {
      voxels.emplace_back();
      coords.push_back(c);
      voxels.back().source = static_cast<int>(i);
    }
    VoxelMoments& m = voxels[it->second];
    const Eigen::Vector3d pd = p.cast<double>();
    m.sum += pd;
    m.outer += pd * pd.transpose();
    if (has_normals) m.normal_sum += cloud.normals[i].cast<double>();
    if (has_colors) m.color_sum += cloud.colors[i].cast<double>();
    ++m.count;
    centroid += pd;
    ++finite;
  }
  if (finite > 0) centroid /= finite;
  // Deterministic output order: sort voxels by coordinates.
  std::vector<int> order(voxels.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const auto& ca = coords[a];
    const auto& cb = coords[b];
    if (ca.z() != cb.z()) return ca.z() < cb.z();
    if (ca.y() != cb.y()) return ca.y() < cb.y();
    return ca.x() < cb.x();
  });
  PointCloud out;
  out.points.reserve(voxels.size());
  out.normals.reserve(voxels.size());
  if (source) source->clear();
  for (int vi : order) {
    const VoxelMoments& m = voxels[vi];
    const Eigen::Vector3d mean = m.sum / m.count;
    Eigen::Vector3d normal;
    if (has_normals) {
      if (m.normal_sum.norm() < 1e-9) continue;
      normal = m.normal_sum.normalized();
    } else {
      // PCA over the 3x3x3 neighbourhood (full-resolution moments).
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
      int count = 0;
      const auto& c = coords[vi];
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            auto it = index.find(PackVoxel(c.x() + dx, c.y() + dy, c.z() + dz));
            if (it == index.end()) continue;
            const VoxelMoments& n = voxels[it->second];
            sum += n.sum;
            outer += n.outer;
            count += n.count;
          }
      if (count < 3) continue;
      const Eigen::Vector3d mu = sum / count;
      const Eigen::Matrix3d cov = outer / count - mu * mu.transpose();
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
      const Eigen::Vector3d c = m.color_sum / m.count;
      out.colors.push_back(c.array().round().min(255).max(0).cast<std::uint8_t>().matrix());
    }
    if (source) source->push_back(m.source);
  }
  out.width = static_cast<int>(out.points.size());
  out.height = 1;
  return out;
}


}  // namespace pickpose
