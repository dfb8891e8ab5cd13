#include "pickpose/geometry/normals.h"

#include <algorithm>
#include <cmath>
#include <queue>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/geometry/kdtree.h"

namespace pickpose {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Sums of a neighbourhood: count, first moments (x, y, z), second moments (xx xy xz yy yz zz).
struct Moments {
  double s[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  void Add(const Vec3f& p) {
    const double x = p.x(), y = p.y(), z = p.z();
    s[0] += 1, s[1] += x, s[2] += y, s[3] += z;
    s[4] += x * x, s[5] += x * y, s[6] += x * z, s[7] += y * y, s[8] += y * z, s[9] += z * z;
  }
};

// Largest column of the adjugate of the symmetric matrix (a b c / d e / f), normalised: for a
// symmetric matrix with eigenvalues l1 >= l2 >= l3 the adjugate has eigenvalues l2 l3, l1 l3,
// l1 l2, so for l3 near 0 it is nearly rank one along the l3 eigenvector.
inline bool AdjugateColumn(double a, double b, double c, double d, double e, double f, Vec3d& out) {
  const Vec3d c0(d * f - e * e, c * e - b * f, b * e - c * d);
  const Vec3d c1(c0.y(), a * f - c * c, b * c - a * e);
  const Vec3d c2(c0.z(), c1.z(), a * d - b * b);
  const double n0 = c0.squaredNorm(), n1 = c1.squaredNorm(), n2 = c2.squaredNorm();
  const Vec3d& best = n0 >= n1 && n0 >= n2 ? c0 : (n1 >= n2 ? c1 : c2);
  const double n = std::max(n0, std::max(n1, n2));
  if (!(n > 1e-60)) return false;
  out = best * (1.0 / std::sqrt(n));
  return true;
}

// Unit eigenvector of the smallest eigenvalue of the symmetric covariance (a b c / d e / f:
// row-major upper triangle). The smallest eigenvalue l3 is the smallest root of the
// characteristic polynomial p(l) = det(C - l I) = det - m l + tr l^2 - l^3 (m: the sum of the
// principal 2x2 minors); C is positive semi-definite, so Newton's method started below l3 climbs
// monotonically to l3 (p is positive, decreasing and convex left of l3, which lies below the
// inflection point tr / 3). The eigenvector is then the largest column of adj(C - l3 I), which
// has rank one along it. No trigonometry: a few dozen flops.
// Returns false for degenerate neighbourhoods (l2 = l3: a line or a point).
bool SmallestEigenvector(double a, double b, double c, double d, double e, double f, Vec3d& out) {
  const double trace = a + d + f;
  if (!(trace > 0)) return false;
  const double inv = 1.0 / trace;
  a *= inv, b *= inv, c *= inv, d *= inv, e *= inv, f *= inv;
  const double minors = (d * f - e * e) + (a * f - c * c) + (a * d - b * b);
  const double det = a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d);
  // Start at det / m, a lower bound (m >= l1 l2 and l3 = det / (l1 l2)) already near l3 on surfaces.
  double l = minors > 0 ? std::max(0.0, det / minors) : 0.0;
  // From det / m the error of l is about l3^2 / l2 and shrinks quadratically: two steps without a
  // data-dependent branch, then more only where l2 and l3 are close (slow convergence).
  double step = 0;
  for (int it = 0; it < 2; ++it) {
    const double p = det - l * (minors - l * (1.0 - l));
    const double slope = -minors + l * (2.0 - 3.0 * l);
    step = slope < 0 ? p / slope : 0.0;
    l -= step;
  }
  for (int it = 0; it < 30 && std::abs(step) > 1e-9; ++it) {  // l is relative to the trace
    const double p = det - l * (minors - l * (1.0 - l));
    const double slope = -minors + l * (2.0 - 3.0 * l);
    step = slope < 0 ? p / slope : 0.0;
    l -= step;
  }
  return AdjugateColumn(a - l, b, c, d - l, e, f - l, out);
}

// Normal of the points summed in m (PCA of their covariance), oriented so that n . p0 <= 0.
Vec3f NormalFromMoments(const Moments& m, const Vec3f& p0) {
  const double inv = 1.0 / m.s[0];
  const double mx = m.s[1] * inv, my = m.s[2] * inv, mz = m.s[3] * inv;
  Vec3d normal;
  if (!SmallestEigenvector(m.s[4] * inv - mx * mx, m.s[5] * inv - mx * my, m.s[6] * inv - mx * mz,
                           m.s[7] * inv - my * my, m.s[8] * inv - my * mz, m.s[9] * inv - mz * mz, normal)) {
    return Vec3f::Constant(kNaN);
  }
  Vec3f result = normal.cast<float>();
  if (result.dot(p0) > 0) result = -result;  // towards the camera origin
  return result;
}

// Rows [row_begin, row_end) of the organised normals. Column sums of the window's moments are
// rebuilt at row_begin, so a block's result does not depend on which blocks ran before it.
void NormalsForRows(const PointCloud& cloud, const std::vector<float>& zmin, const std::vector<float>& zmax,
                    const OrganizedNormalOptions& options, int row_begin, int row_end,
                    std::vector<Vec3f>& normals) {
  const int w = cloud.width, h = cloud.height, r = options.window_radius;
  const float jump = static_cast<float>(options.max_depth_jump);
  std::vector<Moments> columns(static_cast<std::size_t>(w));
  auto add_row = [&](int v, double sign) {
    if (v < 0 || v >= h) return;
    const Vec3f* row = &cloud.points[static_cast<std::size_t>(v) * w];
    for (int u = 0; u < w; ++u) {
      const Vec3f& p = row[u];
      if (!p.allFinite()) continue;
      const double x = p.x(), y = p.y(), z = p.z();
      double* s = columns[u].s;
      s[0] += sign, s[1] += sign * x, s[2] += sign * y, s[3] += sign * z;
      s[4] += sign * x * x, s[5] += sign * x * y, s[6] += sign * x * z;
      s[7] += sign * y * y, s[8] += sign * y * z, s[9] += sign * z * z;
    }
  };
  for (int v = row_begin - r; v < row_begin + r; ++v) add_row(v, 1.0);
  for (int v = row_begin; v < row_end; ++v) {
    add_row(v + r, 1.0);
    if (v > row_begin) add_row(v - r - 1, -1.0);
    Moments window;
    for (int u = 0; u < std::min(r, w); ++u)
      for (int k = 0; k < 10; ++k) window.s[k] += columns[u].s[k];
    for (int u = 0; u < w; ++u) {
      if (u + r < w)
        for (int k = 0; k < 10; ++k) window.s[k] += columns[u + r].s[k];
      if (u - r - 1 >= 0)
        for (int k = 0; k < 10; ++k) window.s[k] -= columns[u - r - 1].s[k];
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      const Vec3f& p0 = cloud.points[i];
      if (!p0.allFinite()) continue;
      const float z0 = p0.z(), tolerance = jump * std::abs(z0);
      if (zmax[i] - z0 <= tolerance && z0 - zmin[i] <= tolerance) {
        // No depth jump in the window: every valid neighbour counts, the running sums are exact.
        if (window.s[0] + 0.5 >= options.min_neighbors) normals[i] = NormalFromMoments(window, p0);
        continue;
      }
      // A depth edge: sum the neighbours within the tolerance explicitly.
      Moments kept;
      for (int dv = -r; dv <= r; ++dv) {
        const int vv = v + dv;
        if (vv < 0 || vv >= h) continue;
        for (int du = -r; du <= r; ++du) {
          const int uu = u + du;
          if (uu < 0 || uu >= w) continue;
          const Vec3f& q = cloud.points[static_cast<std::size_t>(vv) * w + uu];
          if (q.allFinite() && std::abs(q.z() - z0) <= tolerance) kept.Add(q);
        }
      }
      if (kept.s[0] + 0.5 >= options.min_neighbors) normals[i] = NormalFromMoments(kept, p0);
    }
  }
}

// Sliding minimum and maximum of z over the (2r+1)^2 window (separable; NaN points ignored).
void WindowMinMax(const PointCloud& cloud, int r, std::vector<float>& zmin, std::vector<float>& zmax) {
  const int w = cloud.width, h = cloud.height;
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<float> rmin(cloud.size()), rmax(cloud.size());
  for (int v = 0; v < h; ++v) {
    const std::size_t row = static_cast<std::size_t>(v) * w;
    for (int u = 0; u < w; ++u) {
      float lo = inf, hi = -inf;
      for (int uu = std::max(0, u - r); uu <= std::min(w - 1, u + r); ++uu) {
        const float z = cloud.points[row + uu].z();
        if (std::isfinite(z)) lo = std::min(lo, z), hi = std::max(hi, z);
      }
      rmin[row + u] = lo, rmax[row + u] = hi;
    }
  }
  zmin.assign(cloud.size(), inf);
  zmax.assign(cloud.size(), -inf);
  for (int v = 0; v < h; ++v) {
    const int v0 = std::max(0, v - r), v1 = std::min(h - 1, v + r);
    float* lo = &zmin[static_cast<std::size_t>(v) * w];
    float* hi = &zmax[static_cast<std::size_t>(v) * w];
    for (int vv = v0; vv <= v1; ++vv) {
      const float* a = &rmin[static_cast<std::size_t>(vv) * w];
      const float* b = &rmax[static_cast<std::size_t>(vv) * w];
      for (int u = 0; u < w; ++u) lo[u] = std::min(lo[u], a[u]), hi[u] = std::max(hi[u], b[u]);
    }
  }
}

}  // namespace

std::string OrganizedNormalOptions::Check() const {
  std::ostringstream why;
  if (window_radius < 1 || window_radius > 50) {
    why << "window_radius " << window_radius << " must be in 1..50 pixels";
  } else if (!(max_depth_jump > 0) || !std::isfinite(max_depth_jump)) {
    why << "max_depth_jump " << max_depth_jump << " must be positive";
  } else if (min_neighbors < 3) {
    why << "min_neighbors " << min_neighbors << " must be at least 3 (a plane needs 3 points)";
  }
  return why.str();
}

void EstimateNormalsOrganized(PointCloud& cloud, const OrganizedNormalOptions& options) {
  RequireValid(options, "EstimateNormalsOrganized");
  Require(cloud.Organized(), "EstimateNormalsOrganized: the cloud is not organised (", cloud.width, "x",
          cloud.height, " for ", cloud.size(), " points); use EstimateNormalsKnn");
  cloud.normals.assign(cloud.size(), Vec3f::Constant(kNaN));
  std::vector<float> zmin, zmax;
  WindowMinMax(cloud, options.window_radius, zmin, zmax);
  // Fixed blocks of rows (independent of the thread count), so serial and parallel runs give
  // identical results.
  constexpr int kBlock = 32;
  const int blocks = (cloud.height + kBlock - 1) / kBlock;
  auto run_block = [&](int b) {
    NormalsForRows(cloud, zmin, zmax, options, b * kBlock, std::min(cloud.height, (b + 1) * kBlock),
                   cloud.normals);
  };
  if (options.parallel) {
#pragma omp parallel for schedule(dynamic, 1)
    for (int b = 0; b < blocks; ++b) run_block(b);
  } else {
    for (int b = 0; b < blocks; ++b) run_block(b);
  }
}

void EstimateNormalsKnn(PointCloud& cloud, int k, const Vec3f& viewpoint, bool outwards) {
  Require(k >= 3, "EstimateNormalsKnn: k = ", k, " neighbours are too few (at least 3)");
  Require(viewpoint.allFinite(), "EstimateNormalsKnn: the viewpoint is not finite");
  const int n = static_cast<int>(cloud.size());
  cloud.normals.assign(cloud.size(), Vec3f::Constant(kNaN));
  if (n == 0) return;
  const KdTree tree(cloud.points);
  std::vector<std::vector<int>> graph(outwards ? n : 0);
  std::vector<int> indices;
  std::vector<float> d2;
  Vec3d centroid = Vec3d::Zero();
  int finite = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3f& p = cloud.points[i];
    if (!p.allFinite()) continue;
    centroid += p.cast<double>();
    ++finite;
    tree.Knn(p, k, indices, d2);
    if (outwards) graph[i] = indices;
    if (static_cast<int>(indices.size()) < 3) continue;
    Moments m;
    for (int j : indices) m.Add(cloud.points[j]);
    // Orient towards the viewpoint: n . (viewpoint - p) >= 0.
    Vec3f normal = NormalFromMoments(m, p - viewpoint);
    cloud.normals[i] = normal;
  }
  if (!outwards || finite == 0) return;
  centroid /= finite;
  // Outwards: Hoppe et al. 1992, Sec. 3.3 — propagate a consistent orientation along a maximum
  // spanning tree of the kNN graph weighted by |n_i . n_j|, seeded at the point farthest from
  // the centroid (whose normal must point away from the centroid), one tree per component.
  std::vector<char> done(n, 0);
  for (;;) {
    int seed = -1;
    double far = -1;
    for (int i = 0; i < n; ++i) {
      if (done[i] || !cloud.normals[i].allFinite()) continue;
      const double e = (cloud.points[i].cast<double>() - centroid).squaredNorm();
      if (e > far) far = e, seed = i;
    }
    if (seed < 0) break;
    if (cloud.normals[seed].cast<double>().dot(cloud.points[seed].cast<double>() - centroid) < 0) {
      cloud.normals[seed] = -cloud.normals[seed];
    }
    using Item = std::pair<float, std::pair<int, int>>;  // weight, (from, to)
    std::priority_queue<Item> queue;
    done[seed] = 1;
    auto push = [&](int from) {
      for (int to : graph[from]) {
        if (done[to] || !cloud.normals[to].allFinite()) continue;
        queue.push({std::abs(cloud.normals[from].dot(cloud.normals[to])), {from, to}});
      }
    };
    push(seed);
    while (!queue.empty()) {
      const auto [from, to] = queue.top().second;
      queue.pop();
      if (done[to]) continue;
      done[to] = 1;
      if (cloud.normals[from].dot(cloud.normals[to]) < 0) cloud.normals[to] = -cloud.normals[to];
      push(to);
    }
  }
}

}  // namespace pickpose
