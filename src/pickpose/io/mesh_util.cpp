#include "pickpose/io/mesh_util.h"

#include <cmath>
#include <limits>

#include "pickpose/core/error.h"

namespace pickpose::io_detail {

void RequireScale(double scale, const std::string& path) {
  Require(std::isfinite(scale) && scale > 0, path, ": scale must be finite and positive, got ", scale);
}

void FinishMesh(Mesh& mesh, const std::string& path) {
  const auto n = static_cast<std::int64_t>(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!mesh.vertices[i].allFinite()) Fail(path, ": vertex ", i, " has a non-finite coordinate");
  }
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int idx = mesh.faces[f][k];
      if (idx < 0 || idx >= n) Fail(path, ": face ", f, " uses vertex ", idx, " but there are ", n, " vertices");
    }
  }
  if (mesh.normals.empty()) return;
  Require(mesh.normals.size() == mesh.vertices.size(), path, ": ", mesh.normals.size(),
          " normals for ", mesh.vertices.size(), " vertices");
  std::vector<std::size_t> bad;
  for (std::size_t i = 0; i < mesh.normals.size(); ++i) {
    Vec3f& nrm = mesh.normals[i];
    const float len = nrm.norm();
    if (std::isfinite(len) && len > 1e-12f) {
      nrm /= len;
    } else {
      bad.push_back(i);
    }
  }
  if (bad.empty()) return;
  // Area-weighted face normals (the cross product's length is twice the area).
  std::vector<Vec3f> sum(mesh.vertices.size(), Vec3f::Zero());
  for (const Vec3i& f : mesh.faces) {
    const Vec3f c = (mesh.vertices[f[1]] - mesh.vertices[f[0]]).cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
    for (int k = 0; k < 3; ++k) sum[f[k]] += c;
  }
  std::vector<char> valid(mesh.normals.size(), 1);
  for (std::size_t i : bad) valid[i] = 0;
  std::vector<std::size_t> isolated;
  for (std::size_t i : bad) {
    const float len = sum[i].norm();
    if (len > 0 && std::isfinite(len)) {
      mesh.normals[i] = sum[i] / len;
    } else {
      isolated.push_back(i);
    }
  }
  // Isolated vertices (often a seam duplicate of a neighbour): nearest vertex with a file normal,
  // by brute force; so many that this would take long means the file has no usable normals.
  if (!isolated.empty()) {
    const std::size_t good = mesh.normals.size() - bad.size();
    if (good == 0 || static_cast<double>(isolated.size()) * static_cast<double>(mesh.vertices.size()) > 2e8) {
      Fail(path, ": ", isolated.size(), " vertices that no face uses have zero or non-finite normals (",
           good, " valid normals in the file)");
    }
  }
  for (std::size_t i : isolated) {
    float best = std::numeric_limits<float>::infinity();
    std::size_t from = i;
    for (std::size_t j = 0; j < mesh.vertices.size(); ++j) {
      if (!valid[j]) continue;
      const float d = (mesh.vertices[j] - mesh.vertices[i]).squaredNorm();
      if (d < best) { best = d; from = j; }
    }
    if (from == i) Fail(path, ": vertex ", i, " has a zero or non-finite normal and no face or valid normal to estimate one from");
    mesh.normals[i] = mesh.normals[from];
  }
}

}  // namespace pickpose::io_detail
