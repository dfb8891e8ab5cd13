#include "pickpose/geometry/sampling.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "pickpose/core/error.h"
#include "pickpose/geometry/rounding.h"

namespace pickpose {

namespace {

Rgb8 TextureLookup(const ImageU8& texture, const Vec2f& uv) {
  // uv: u right, v down, in [0, 1] over the whole image; nearest texel.
  const int x = std::clamp(static_cast<int>(std::floor(uv.x() * texture.width)), 0, texture.width - 1);
  const int y = std::clamp(static_cast<int>(std::floor(uv.y() * texture.height)), 0, texture.height - 1);
  if (texture.channels >= 3) return Rgb8(texture.At(x, y, 0), texture.At(x, y, 1), texture.At(x, y, 2));
  const std::uint8_t g = texture.At(x, y, 0);
  return Rgb8(g, g, g);
}

std::uint8_t ToByte(double value) {
  return static_cast<std::uint8_t>(std::clamp(std::lround(value), 0L, 255L));
}

}  // namespace

PointCloud SampleSurface(const Mesh& mesh, int count, Rng& rng) {
  Require(count >= 0, "SampleSurface: point count ", count, " is negative");
  Require(!mesh.faces.empty(), "SampleSurface: the mesh has no faces");
  const int nv = static_cast<int>(mesh.vertices.size());
  std::vector<double> cumulative(mesh.faces.size());
  double total = 0;
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const Vec3i& face = mesh.faces[f];
    Require((face.array() >= 0).all() && (face.array() < nv).all(), "SampleSurface: face ", f,
            " refers to a vertex outside 0..", nv - 1);
    const Vec3d a = mesh.vertices[face[0]].cast<double>(), b = mesh.vertices[face[1]].cast<double>(),
                c = mesh.vertices[face[2]].cast<double>();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    Require(std::isfinite(area), "SampleSurface: face ", f, " has non-finite vertices");
    total += area;
    cumulative[f] = total;
  }
  Require(total > 0, "SampleSurface: the mesh has zero surface area");
  const bool colors = mesh.HasColors(), texture = mesh.HasTexture();
  PointCloud out;
  out.points.reserve(count);
  out.normals.reserve(count);
  if (colors || texture) out.colors.reserve(count);
  for (int i = 0; i < count; ++i) {
    // Area-weighted face choice, then a uniform point in the triangle (Osada et al. 2002, Eq. 1):
    // p = (1 - sqrt(r1)) a + sqrt(r1) (1 - r2) b + sqrt(r1) r2 c.
    const double pick = rng.Uniform() * total;
    std::size_t f = static_cast<std::size_t>(
        std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin());
    f = std::min(f, cumulative.size() - 1);
    while (f > 0 && cumulative[f] == cumulative[f - 1]) --f;  // never a zero-area face
    const double s = std::sqrt(rng.Uniform()), r2 = rng.Uniform();
    const double wa = 1 - s, wb = s * (1 - r2), wc = s * r2;
    const Vec3i& face = mesh.faces[f];
    const Vec3d a = mesh.vertices[face[0]].cast<double>(), b = mesh.vertices[face[1]].cast<double>(),
                c = mesh.vertices[face[2]].cast<double>();
    out.points.push_back((wa * a + wb * b + wc * c).cast<float>());
    out.normals.push_back((b - a).cross(c - a).normalized().cast<float>());  // counter-clockwise: outwards
    if (texture) {
      const Vec2f uv = (wa * mesh.uvs[face[0]].cast<double>() + wb * mesh.uvs[face[1]].cast<double>() +
                        wc * mesh.uvs[face[2]].cast<double>()).cast<float>();
      out.colors.push_back(TextureLookup(mesh.texture, uv));
    } else if (colors) {
      const Vec3d col = wa * mesh.colors[face[0]].cast<double>() + wb * mesh.colors[face[1]].cast<double>() +
                        wc * mesh.colors[face[2]].cast<double>();
      out.colors.push_back(Rgb8(ToByte(col.x()), ToByte(col.y()), ToByte(col.z())));
    }
  }
  out.width = count;
  out.height = 1;
  return out;
}

PointCloud SampleSurfaceSpacing(const Mesh& mesh, double spacing, Rng& rng) {
  Require(std::isfinite(spacing) && spacing > 0, "SampleSurfaceSpacing: spacing ", spacing,
          " m must be positive");
  Require(!mesh.faces.empty(), "SampleSurfaceSpacing: the mesh has no faces");
  double area = 0;
  for (const Vec3i& face : mesh.faces) {
    if ((face.array() < 0).any() || (face.array() >= static_cast<int>(mesh.vertices.size())).any()) continue;
    area += 0.5 * (mesh.vertices[face[1]] - mesh.vertices[face[0]])
                      .cast<double>()
                      .cross((mesh.vertices[face[2]] - mesh.vertices[face[0]]).cast<double>())
                      .norm();
  }
  // A Poisson-disk set of radius s covers about 0.7 s^2 per point; oversample 8x that count.
  const double dense = 8.0 * area / (0.7 * spacing * spacing);
  Require(std::isfinite(dense) && dense < 2e7, "SampleSurfaceSpacing: spacing ", spacing,
          " m is too small for a mesh of area ", area, " m^2 (", dense, " samples)");
  const PointCloud samples = SampleSurface(mesh, std::max(1, static_cast<int>(std::ceil(dense))), rng);
  // Dart throwing in sample order (already random): keep a sample when no kept one lies within
  // `spacing`, looked up in a hash grid of cell `spacing`.
  struct KeyHash {
    std::size_t operator()(const Vec3i& k) const {
      return (static_cast<std::size_t>(k.x()) * 73856093u) ^ (static_cast<std::size_t>(k.y()) * 19349663u) ^
             (static_cast<std::size_t>(k.z()) * 83492791u);
    }
  };
  std::unordered_map<Vec3i, std::vector<int>, KeyHash> grid;
  const double inv = 1.0 / spacing;
  const float s2 = static_cast<float>(spacing * spacing);
  std::vector<int> kept;
  for (int i = 0; i < static_cast<int>(samples.size()); ++i) {
    const Vec3f& p = samples.points[i];
    const Vec3i key((p.cast<double>() * inv).array().floor().cast<int>());
    bool free = true;
    for (int dz = -1; dz <= 1 && free; ++dz)
      for (int dy = -1; dy <= 1 && free; ++dy)
        for (int dx = -1; dx <= 1 && free; ++dx) {
          auto it = grid.find(key + Vec3i(dx, dy, dz));
          if (it == grid.end()) continue;
          for (int j : it->second) {
            if ((samples.points[j] - p).squaredNorm() < s2) {
              free = false;
              break;
            }
          }
        }
    if (!free) continue;
    grid[key].push_back(i);
    kept.push_back(i);
  }
  return samples.Select(kept);
}

double SurfaceArea(const Mesh& mesh) {
  double area = 0;
  for (const Vec3i& f : mesh.faces) {
    const Vec3d a = mesh.vertices[f[0]].cast<double>(), b = mesh.vertices[f[1]].cast<double>(),
                c = mesh.vertices[f[2]].cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

double Diameter(const std::vector<Vec3f>& points) {
  std::vector<Vec3d> p;
  p.reserve(points.size());
  for (const Vec3f& q : points)
    if (q.allFinite()) p.push_back(q.cast<double>());
  if (p.size() < 2) return 0;
  auto exact = [](const std::vector<Vec3d>& set) {
    double best = 0;
    for (std::size_t i = 0; i < set.size(); ++i)
      for (std::size_t j = i + 1; j < set.size(); ++j) best = std::max(best, (set[i] - set[j]).squaredNorm());
    return best;
  };
  if (p.size() <= 3000) return std::sqrt(exact(p));
  // Candidates: the extreme points along 512 directions of a Fibonacci sphere. The diametral
  // pair are extreme along their own direction, so the candidate set misses the diameter by at
  // most D (1 - cos(theta / 2)) with theta the direction spacing (~0.16 rad: < 0.4 %) ...
  const int directions = 512;
  std::vector<std::size_t> candidates;
  const double golden = 3.0 - std::sqrt(5.0);
  for (int d = 0; d < directions; ++d) {
    const double z = 1.0 - (d + 0.5) / directions;  // hemisphere: max and min give both sides
    const double r = std::sqrt(std::max(0.0, 1 - z * z)), phi = 3.141592653589793 * golden * d;
    const Vec3d dir(r * std::cos(phi), r * std::sin(phi), z);
    std::size_t lo = 0, hi = 0;
    double vlo = dir.dot(p[0]), vhi = vlo;
    for (std::size_t i = 1; i < p.size(); ++i) {
      const double v = dir.dot(p[i]);
      if (v < vlo) vlo = v, lo = i;
      if (v > vhi) vhi = v, hi = i;
    }
    candidates.push_back(lo);
    candidates.push_back(hi);
  }
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  std::vector<Vec3d> set;
  for (std::size_t i : candidates) set.push_back(p[i]);
  double best = exact(set);
  // ... then farthest-point sweeps from every candidate's best partner refine it (exact when the
  // sweep reaches the diametral pair).
  std::size_t a = candidates[0];
  for (int sweep = 0; sweep < 4; ++sweep) {
    std::size_t far = a;
    double d2 = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double e = (p[i] - p[a]).squaredNorm();
      if (e > d2) d2 = e, far = i;
    }
    best = std::max(best, d2);
    a = far;
  }
  return std::sqrt(best);
}

double PointSpacing(const std::vector<Vec3f>& points, int samples) {
  std::vector<int> finite;
  for (int i = 0; i < static_cast<int>(points.size()); ++i)
    if (points[i].allFinite()) finite.push_back(i);
  constexpr int kNeighbours = 8;
  if (finite.size() < 2) return 0;
  const int n = static_cast<int>(finite.size());
  const int k = std::min(kNeighbours, n - 1);
  const int m = std::max(1, std::min(samples, n));
  std::vector<float> radii;
  radii.reserve(m);
  for (int s = 0; s < m; ++s) {
    const int i = finite[static_cast<std::size_t>(static_cast<long long>(s) * n / m)];
    // The k smallest squared distances, kept sorted in a small array (k <= 8).
    float best[kNeighbours];
    std::fill(best, best + k, std::numeric_limits<float>::max());
    const Vec3f q = points[i];
    for (int j : finite) {
      const float d2 = (points[j] - q).squaredNorm();
      if (d2 >= best[k - 1] || j == i) continue;
      int slot = k - 1;
      while (slot > 0 && best[slot - 1] > d2) best[slot] = best[slot - 1], --slot;
      best[slot] = d2;
    }
    radii.push_back(best[k - 1]);
  }
  std::nth_element(radii.begin(), radii.begin() + radii.size() / 2, radii.end());
  // k points in a disc of radius r on the surface: each covers pi r^2 / k.
  return std::sqrt(3.141592653589793 * radii[radii.size() / 2] / k);
}

std::vector<int> VisibleModelPoints(const PointCloud& model, const Pose& camera_from_model,
                                    const Intrinsics& intrinsics, double depth_tolerance) {
  return VisibleModelPoints(model, camera_from_model, intrinsics, depth_tolerance,
                            PointSpacing(model.points));
}

std::vector<int> VisibleModelPoints(const PointCloud& model, const Pose& camera_from_model,
                                    const Intrinsics& intrinsics, double depth_tolerance,
                                    double point_spacing) {
  const std::string why = intrinsics.Check();
  Require(why.empty(), "VisibleModelPoints: camera: ", why);
  const bool normals = model.HasNormals();
  const Eigen::Matrix3f r = camera_from_model.rotation().cast<float>();
  const Vec3f t = camera_from_model.translation().cast<float>();
  const float fx = static_cast<float>(intrinsics.fx), fy = static_cast<float>(intrinsics.fy);
  const float cx = static_cast<float>(intrinsics.cx), cy = static_cast<float>(intrinsics.cy);
  struct Splat {
    int index, u, v;
    float z;
    Vec3f p;   // camera-frame point
    Vec3f n;   // camera-frame normal (zero when the model has none)
    float nd;  // n . p
  };
  std::vector<Splat> front;
  front.reserve(model.size());
  int umin = intrinsics.width, umax = -1, vmin = intrinsics.height, vmax = -1;
  for (int i = 0; i < static_cast<int>(model.size()); ++i) {
    const Vec3f p = r * model.points[i] + t;
    if (!p.allFinite() || !(p.z() > 0)) continue;
    Vec3f n = Vec3f::Zero();
    if (normals) {
      n = r * model.normals[i];
      if (!n.allFinite() || n.dot(p) >= 0) continue;  // back face: the normal points away from the camera
    }
    const int u = RoundToInt(fx * p.x() / p.z() + cx);
    const int v = RoundToInt(fy * p.y() / p.z() + cy);
    if (u < 0 || v < 0 || u >= intrinsics.width || v >= intrinsics.height) continue;
    front.push_back({i, u, v, p.z(), p, n, n.dot(p)});
    umin = std::min(umin, u), umax = std::max(umax, u), vmin = std::min(vmin, v), vmax = std::max(vmax, v);
  }
  std::vector<int> visible;
  if (front.empty()) return visible;
  // Point-splat z-buffer over the bounding box of the projections. Each point is a surfel: a disc
  // of radius 2 x spacing in its tangent plane (random samples leave gaps larger than the mean
  // spacing), drawn into every cell whose centre ray hits the disc, at z = (n . p) / (n . ray);
  // surfaces behind have no holes to show through and steep surfaces do not hide themselves.
  // Points without normals are squares of constant depth. The buffer's cells are square blocks of
  // pixels about the projected spacing of the nearest points: visibility is decided at the
  // sampling's resolution (no finer detail exists), at a cost independent of the camera's.
  const float rho = static_cast<float>(std::max(0.0, 2.0 * point_spacing));
  const float rho2 = rho * rho;
  const float focal = std::max(fx, fy);
  float zmin = std::numeric_limits<float>::max();
  for (const Splat& s : front) zmin = std::min(zmin, s.z);
  const int cell = std::clamp(static_cast<int>(0.5f * rho * focal / zmin), 1, 16);
  const int bw = (umax - umin) / cell + 1, bh = (vmax - vmin) / cell + 1;
  std::vector<float> zbuf(static_cast<std::size_t>(bw) * bh, std::numeric_limits<float>::max());
  const float offset = 0.5f * (cell - 1);  // cell centre relative to its first pixel
  // x / z and y / z of the ray through each column's and row's cell centres.
  std::vector<float> ray_x(bw), ray_y(bh);
  for (int u = 0; u < bw; ++u) ray_x[u] = (umin + u * cell + offset - cx) / fx;
  for (int v = 0; v < bh; ++v) ray_y[v] = (vmin + v * cell + offset - cy) / fy;
  constexpr float kNothing = std::numeric_limits<float>::max();  // min(z, kNothing) leaves z
  for (const Splat& s : front) {
    const int cu = (s.u - umin) / cell, cv = (s.v - vmin) / cell;
    const int radius = std::min(8, static_cast<int>(std::ceil(rho * focal / s.z / cell)));
    const int u0 = std::max(0, cu - radius), u1 = std::min(bw - 1, cu + radius);
    const int v0 = std::max(0, cv - radius), v1 = std::min(bh - 1, cv + radius);
    for (int v = v0; v <= v1; ++v) {
      float* row = zbuf.data() + static_cast<std::size_t>(v) * bw;
      if (!normals) {
        for (int u = u0; u <= u1; ++u) row[u] = std::min(row[u], s.z);
        continue;
      }
      const float ry = ray_y[v], ny_ry = s.n.y() * ry;
      const bool own_row = v == cv;
      // The disc's depth along the cell's ray where the ray hits the disc, the point's own depth
      // in its own cell, nothing elsewhere.
      for (int u = u0; u <= u1; ++u) {
        const float rx = ray_x[u];
        const float denominator = s.n.x() * rx + ny_ry + s.n.z();
        const float along_ray = s.nd / denominator;
        const Vec3f hit(rx * along_ray, ry * along_ray, along_ray);
        const bool on_disc = denominator < 0 && !((hit - s.p).squaredNorm() > rho2);
        const bool own = u == cu && own_row;
        const float z = on_disc ? along_ray : s.z;
        row[u] = std::min(row[u], own ? std::min(z, s.z) : (on_disc ? z : kNothing));
      }
    }
  }
  const float tolerance = static_cast<float>(depth_tolerance);
  visible.reserve(front.size());
  for (const Splat& s : front) {
    const std::size_t c = static_cast<std::size_t>((s.v - vmin) / cell) * bw + (s.u - umin) / cell;
    if (s.z <= zbuf[c] + tolerance) visible.push_back(s.index);
  }
  return visible;
}

ImageF SplatDepth(const PointCloud& dense, const Pose& camera_from_model, const Intrinsics& k) {
  const std::string why = k.Check();
  Require(why.empty(), "SplatDepth: camera: ", why);
  Require(dense.HasNormals(), "SplatDepth: the samples need normals");
  const std::size_t n = static_cast<std::size_t>(k.width) * k.height;
  std::vector<float> front(n, std::numeric_limits<float>::max()), best(n, std::numeric_limits<float>::max());
  ImageF depth(k.width, k.height, 1, 0.0f);
  std::vector<Vec3d> p(dense.size()), nrm(dense.size());
  std::vector<Vec2d> uv(dense.size());
  std::vector<char> facing(dense.size(), 0);
  for (std::size_t i = 0; i < dense.size(); ++i) {
    p[i] = camera_from_model * dense.points[i].cast<double>();
    nrm[i] = camera_from_model.linear() * dense.normals[i].cast<double>();
    if (p[i].z() <= 0 || nrm[i].dot(p[i]) >= 0) continue;
    facing[i] = 1;
    uv[i] = k.Project(p[i]);
    const int u = static_cast<int>(std::lround(uv[i].x())), v = static_cast<int>(std::lround(uv[i].y()));
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du)
        if (depth.Contains(u + du, v + dv)) {
          float& f = front[static_cast<std::size_t>(v + dv) * k.width + u + du];
          f = std::min(f, static_cast<float>(p[i].z()));
        }
  }
  for (std::size_t i = 0; i < dense.size(); ++i) {
    if (!facing[i]) continue;
    const int uc = static_cast<int>(std::lround(uv[i].x())), vc = static_cast<int>(std::lround(uv[i].y()));
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du) {
        const int u = uc + du, v = vc + dv;
        if (!depth.Contains(u, v)) continue;
        const std::size_t j = static_cast<std::size_t>(v) * k.width + u;
        if (p[i].z() > front[j] + 0.002) continue;  // hidden
        const float image_distance = static_cast<float>((uv[i] - Vec2d(u, v)).squaredNorm());
        if (image_distance >= best[j]) continue;
        const Vec3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        const double den = nrm[i].dot(ray);
        if (den >= -1e-3) continue;
        best[j] = image_distance;
        depth.At(u, v) = static_cast<float>(nrm[i].dot(p[i]) / den);
      }
  }
  return depth;
}

}  // namespace pickpose
