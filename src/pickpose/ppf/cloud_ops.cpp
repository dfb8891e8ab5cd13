#include "pickpose/ppf/cloud_ops.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <nanoflann.hpp>
#include <unordered_map>

#include "pickpose/core/error.h"

namespace pickpose::ppf {

namespace {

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

PointCloud VoxelSubsample(const PointCloud& cloud, float voxel, const Vec3f& viewpoint,
                          bool outwards, std::vector<int>* source) {
  Require(voxel > 0 && std::isfinite(voxel), "VoxelSubsample: voxel size must be positive, got ", voxel);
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
    Require((c.array().abs() < (1 << 20)).all(), "VoxelSubsample: point ", i,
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

// ---------------------------------------------------------------------------------------------
namespace {
struct CloudAdaptor {
  const std::vector<Vec3f>* points;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  float kdtree_get_pt(std::size_t i, std::size_t d) const { return (*points)[i][static_cast<int>(d)]; }
  template <class B> bool kdtree_get_bbox(B&) const { return false; }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor>,
                                                 CloudAdaptor, 3, std::uint32_t>;
}  // namespace

struct PointIndex::Impl {
  CloudAdaptor adaptor;
  Tree tree;
  Impl(const std::vector<Vec3f>& points)
      : adaptor{&points}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {
    if (!points.empty()) tree.buildIndex();
  }
};

PointIndex::PointIndex(const std::vector<Vec3f>& points) : impl_(std::make_unique<Impl>(points)) {}
PointIndex::~PointIndex() = default;

void PointIndex::Radius(const Vec3f& query, float radius, std::vector<int>& out) const {
  out.clear();
  if (impl_->adaptor.points->empty()) return;
  std::vector<std::pair<std::uint32_t, float>> matches;
  nanoflann::SearchParams params;
  params.sorted = false;
  impl_->tree.radiusSearch(query.data(), radius * radius, matches, params);
  out.reserve(matches.size());
  for (const auto& m : matches) out.push_back(static_cast<int>(m.first));
}

int PointIndex::Nearest(const Vec3f& query, float* squared_distance) const {
  if (impl_->adaptor.points->empty()) return -1;
  std::uint32_t index = 0;
  float d2 = 0;
  impl_->tree.knnSearch(query.data(), 1, &index, &d2);
  if (squared_distance) *squared_distance = d2;
  return static_cast<int>(index);
}

void PointIndex::Knn(const Vec3f& query, int k, std::vector<int>& out) const {
  out.clear();
  const std::size_t n = std::min<std::size_t>(static_cast<std::size_t>(std::max(k, 0)), impl_->adaptor.points->size());
  if (n == 0) return;
  std::vector<std::uint32_t> idx(n);
  std::vector<float> d2(n);
  const std::size_t found = impl_->tree.knnSearch(query.data(), n, idx.data(), d2.data());
  for (std::size_t i = 0; i < found; ++i) out.push_back(static_cast<int>(idx[i]));
}

// ---------------------------------------------------------------------------------------------
double MeshArea(const Mesh& mesh) {
  double area = 0;
  for (const auto& f : mesh.faces) {
    const Vec3f& a = mesh.vertices[f[0]];
    const Vec3f& b = mesh.vertices[f[1]];
    const Vec3f& c = mesh.vertices[f[2]];
    area += 0.5 * (b - a).cross(c - a).cast<double>().norm();
  }
  return area;
}

PointCloud SampleMeshSurface(const Mesh& mesh, int count, Rng& rng) {
  Require(!mesh.faces.empty(), "mesh has no faces: cannot sample its surface");
  const int nv = static_cast<int>(mesh.vertices.size());
  std::vector<double> cumulative;
  cumulative.reserve(mesh.faces.size());
  double total = 0;
  for (const auto& f : mesh.faces) {
    Require(f[0] >= 0 && f[1] >= 0 && f[2] >= 0 && f[0] < nv && f[1] < nv && f[2] < nv,
            "mesh face refers to vertex outside [0, ", nv, ")");
    const Vec3f& a = mesh.vertices[f[0]];
    const Vec3f& b = mesh.vertices[f[1]];
    const Vec3f& c = mesh.vertices[f[2]];
    Require(a.allFinite() && b.allFinite() && c.allFinite(), "mesh has non-finite vertices");
    total += 0.5 * (b - a).cross(c - a).cast<double>().norm();
    cumulative.push_back(total);
  }
  Require(total > 0, "mesh has zero surface area");
  const bool colors = mesh.HasColors();
  PointCloud out;
  out.points.reserve(count);
  out.normals.reserve(count);
  for (int s = 0; s < count; ++s) {
    const double r = rng.Uniform() * total;
    std::size_t fi = static_cast<std::size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), r) - cumulative.begin());
    fi = std::min(fi, mesh.faces.size() - 1);
    const auto& f = mesh.faces[fi];
    const Vec3f& a = mesh.vertices[f[0]];
    const Vec3f& b = mesh.vertices[f[1]];
    const Vec3f& c = mesh.vertices[f[2]];
    const Vec3f n = (b - a).cross(c - a);
    if (n.norm() <= 0) { --s; continue; }  // zero-area face drawn with zero probability mass
    double u = rng.Uniform(), v = rng.Uniform();
    if (u + v > 1) { u = 1 - u; v = 1 - v; }
    const float fu = static_cast<float>(u), fv = static_cast<float>(v);
    out.points.push_back(a + fu * (b - a) + fv * (c - a));
    out.normals.push_back(n.normalized());
    if (colors) {
      const Vec3f ca = mesh.colors[f[0]].cast<float>(), cb = mesh.colors[f[1]].cast<float>(),
                  cc = mesh.colors[f[2]].cast<float>();
      const Vec3f col = ca + fu * (cb - ca) + fv * (cc - ca);
      out.colors.push_back(col.array().round().min(255).max(0).cast<std::uint8_t>().matrix());
    }
  }
  out.width = count;
  out.height = 1;
  return out;
}

double PointsDiameter(const std::vector<Vec3f>& points, std::size_t exact_limit) {
  std::vector<Vec3f> finite;
  finite.reserve(points.size());
  for (const auto& p : points) if (p.allFinite()) finite.push_back(p);
  if (finite.size() < 2) return 0;
  const std::size_t stride = std::max<std::size_t>(1, (finite.size() + exact_limit - 1) / exact_limit);
  float best = 0;
  std::size_t bi = 0, bj = 0;
  for (std::size_t i = 0; i < finite.size(); i += stride)
    for (std::size_t j = i + stride; j < finite.size(); j += stride) {
      const float d = (finite[i] - finite[j]).squaredNorm();
      if (d > best) { best = d; bi = i; bj = j; }
    }
  if (stride > 1) {
    // Farthest-point refinement from both ends over all points.
    for (int pass = 0; pass < 3; ++pass) {
      for (std::size_t k = 0; k < finite.size(); ++k) {
        const float d1 = (finite[k] - finite[bi]).squaredNorm();
        if (d1 > best) { best = d1; bj = k; }
        const float d2 = (finite[k] - finite[bj]).squaredNorm();
        if (d2 > best) { best = d2; bi = k; }
      }
    }
  }
  return std::sqrt(static_cast<double>(best));
}

double PlanarityRatio(const std::vector<Vec3f>& points) {
  Eigen::Vector3d mu = Eigen::Vector3d::Zero();
  int n = 0;
  for (const auto& p : points) if (p.allFinite()) { mu += p.cast<double>(); ++n; }
  if (n < 3) return 0;
  mu /= n;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    if (!p.allFinite()) continue;
    const Eigen::Vector3d d = p.cast<double>() - mu;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov / n);
  const Eigen::Vector3d ev = eig.eigenvalues();
  if (!(ev(2) > 0)) return 0;
  return ev(1) / ev(2);
}

}  // namespace pickpose::ppf
