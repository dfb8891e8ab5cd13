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

// The organised path works on one row at a time, in chunks of kChunk pixels whose arrays have a
// fixed size (structure of arrays): the per-pixel loops have no data-dependent branches and the
// compiler vectorises them (invalid pixels are computed and masked, never branched around).
constexpr int kMoments = 10;
constexpr int kChunk = 64;
struct Chunk {
  double s[kMoments][kChunk];  // the window's moments (count, x y z, xx xy xz yy yz zz)
  float cov[6][kChunk];        // trace-normalised covariance a b c / d e / f
  float normal[3][kChunk];     // unit eigenvector of the smallest eigenvalue (unoriented)
  float minors[kChunk], det[kChunk], l[kChunk];  // characteristic polynomial, smallest root
  float quality[kChunk];       // |last Newton step|; infinity where the float solve is unreliable
  char fine[kChunk];           // a valid point with at least min_neighbors neighbours
  char edge[kChunk];           // a valid point whose window holds a depth jump
};

inline bool Finite(const Vec3f& p) {
  // p.allFinite() in one comparison: x * 0 is +-0 for finite x and NaN for NaN or infinite x
  // (no -ffast-math here), and the sum of zeros is exactly 0.
  return p.x() * 0.0f + p.y() * 0.0f + p.z() * 0.0f == 0.0f;
}

// The 10 moments of p (zero for an invalid point or when use is false).
inline void PointMoments(const Vec3f& p, bool use, double* m) {
  const bool ok = use && Finite(p);
  const double x = ok ? p.x() : 0.0f, y = ok ? p.y() : 0.0f, z = ok ? p.z() : 0.0f;
  m[0] = ok ? 1.0 : 0.0, m[1] = x, m[2] = y, m[3] = z;
  m[4] = x * x, m[5] = x * y, m[6] = x * z, m[7] = y * y, m[8] = y * z, m[9] = z * z;
}

// columns[u][k] += moment k of added[u] - moment k of removed[u] (either row may be absent).
template <bool kAdd, bool kRemove>
void UpdateColumns(const Vec3f* added, const Vec3f* removed, int w, double* columns) {
  for (int u = 0; u < w; ++u) {
    double in[kMoments] = {}, out[kMoments] = {};
    if (kAdd) PointMoments(added[u], true, in);
    if (kRemove) PointMoments(removed[u], true, out);
    double* c = columns + static_cast<std::size_t>(u) * kMoments;
    for (int k = 0; k < kMoments; ++k) c[k] += in[k] - out[k];
  }
}

// Trace-normalised covariance of the window moments, computed in double (the raw sums cancel)
// and stored as float: M = n S2 - S1 S1^T is n^2 times the covariance, so M / tr(M) takes one
// division.
void CovarianceChunk(Chunk& c, int count) {
  for (int j = 0; j < count; ++j) {
    const double n = c.s[0][j], x = c.s[1][j], y = c.s[2][j], z = c.s[3][j];
    const double a = n * c.s[4][j] - x * x, b = n * c.s[5][j] - x * y, cc = n * c.s[6][j] - x * z;
    const double d = n * c.s[7][j] - y * y, e = n * c.s[8][j] - y * z, f = n * c.s[9][j] - z * z;
    const double trace = a + d + f;
    const double inv = 1.0 / (trace > 0 ? trace : 1.0);
    c.cov[0][j] = static_cast<float>(a * inv), c.cov[1][j] = static_cast<float>(b * inv);
    c.cov[2][j] = static_cast<float>(cc * inv), c.cov[3][j] = static_cast<float>(d * inv);
    c.cov[4][j] = static_cast<float>(e * inv), c.cov[5][j] = static_cast<float>(f * inv);
  }
}

// SmallestEigenvector in float for a chunk, without branches: four Newton steps from det / m
// (enough for all but nearly degenerate neighbourhoods), then the largest column of adj(C - l I),
// normalised. quality gets |the last step| (relative to the trace), or infinity where the
// adjugate is small (the gap l2 - l3 below ~1e-2 of the trace, where float rounding of C would
// tilt the direction by more than ~1e-5 rad); the caller redoes pixels above kFloatTolerance in
// double, so the float path keeps only converged, well-conditioned solutions. Each step is its
// own pass over the chunk: the passes' iterations are independent, so they pipeline instead of
// waiting on the latency of one pixel's chain of divisions.
constexpr float kFloatTolerance = 1e-7f;
void SolveChunk(Chunk& ch, int count) {
  float* l = ch.l;
  for (int j = 0; j < count; ++j) {
    const float a = ch.cov[0][j], b = ch.cov[1][j], c = ch.cov[2][j];
    const float d = ch.cov[3][j], e = ch.cov[4][j], f = ch.cov[5][j];
    const float minors = (d * f - e * e) + (a * f - c * c) + (a * d - b * b);
    const float det = a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d);
    const float start = det / (minors > 0 ? minors : 1.0f);
    ch.minors[j] = minors, ch.det[j] = det;
    l[j] = minors > 0 && start > 0 ? start : 0.0f;
  }
  for (int it = 0; it < 4; ++it) {
    for (int j = 0; j < count; ++j) {
      const float p = ch.det[j] - l[j] * (ch.minors[j] - l[j] * (1.0f - l[j]));
      const float slope = -ch.minors[j] + l[j] * (2.0f - 3.0f * l[j]);
      const float step = slope < 0 ? p / (slope < 0 ? slope : -1.0f) : 0.0f;
      l[j] -= step;
      ch.quality[j] = std::abs(step);
    }
  }
  for (int j = 0; j < count; ++j) {
    const float a = ch.cov[0][j] - l[j], b = ch.cov[1][j], c = ch.cov[2][j];
    const float d = ch.cov[3][j] - l[j], e = ch.cov[4][j], f = ch.cov[5][j] - l[j];
    const float c0x = d * f - e * e, c0y = c * e - b * f, c0z = b * e - c * d;
    const float c1y = a * f - c * c, c1z = b * c - a * e, c2z = a * d - b * b;
    const float n0 = c0x * c0x + c0y * c0y + c0z * c0z;
    const float n1 = c0y * c0y + c1y * c1y + c1z * c1z;
    const float n2 = c0z * c0z + c1z * c1z + c2z * c2z;
    const bool first = n0 >= n1 && n0 >= n2, second = !first && n1 >= n2;
    const float vx = first ? c0x : (second ? c0y : c0z);
    const float vy = first ? c0y : (second ? c1y : c1z);
    const float vz = first ? c0z : (second ? c1z : c2z);
    const float nn = first ? n0 : (second ? n1 : n2);
    const bool conditioned = nn > 1e-4f;  // nn ~ (l1 - l3)^2 (l2 - l3)^2
    const float scale = 1.0f / std::sqrt(conditioned ? nn : 1.0f);
    ch.normal[0][j] = vx * scale, ch.normal[1][j] = vy * scale, ch.normal[2][j] = vz * scale;
    ch.quality[j] = conditioned ? ch.quality[j] : std::numeric_limits<float>::infinity();
  }
}

// Sliding minimum and maximum of z over the (2r+1)^2 window around each pixel of row v (NaN
// points ignored): over the window's rows first, then along the row. column_min / column_max
// have w + 2r entries (the padding holds +-infinity).
void WindowRangeRow(const PointCloud& cloud, int v, int r, std::vector<float>& column_min,
                    std::vector<float>& column_max, float* zmin, float* zmax) {
  const int w = cloud.width, h = cloud.height;
  const float inf = std::numeric_limits<float>::infinity();
  std::fill(column_min.begin(), column_min.end(), inf);
  std::fill(column_max.begin(), column_max.end(), -inf);
  float* cmin = column_min.data() + r;
  float* cmax = column_max.data() + r;
  for (int vv = std::max(0, v - r); vv <= std::min(h - 1, v + r); ++vv) {
    const Vec3f* row = &cloud.points[static_cast<std::size_t>(vv) * w];
    for (int u = 0; u < w; ++u) {
      const float z = row[u].z();
      const bool ok = z - z == 0.0f;
      cmin[u] = std::min(cmin[u], ok ? z : inf);
      cmax[u] = std::max(cmax[u], ok ? z : -inf);
    }
  }
  std::copy(cmin - r, cmin - r + w, zmin);
  std::copy(cmax - r, cmax - r + w, zmax);
  for (int du = -r + 1; du <= r; ++du)
    for (int u = 0; u < w; ++u) zmin[u] = std::min(zmin[u], cmin[u + du]), zmax[u] = std::max(zmax[u], cmax[u + du]);
}

// Rows [row_begin, row_end) of the organised normals. Column sums of the window's moments are
// rebuilt at row_begin, so a block's result does not depend on which blocks ran before it. Per
// row: the window moments by running sums (double), the depth range of each window, explicit
// sums with the depth-jump rejection where the range exceeds the tolerance (depth edges), then
// per chunk the covariance and its eigenvector (SolveChunk, float), and the double solver for
// the few pixels it leaves.
void NormalsForRows(const PointCloud& cloud, const OrganizedNormalOptions& options, int row_begin, int row_end,
                    std::vector<Vec3f>& normals) {
  const int w = cloud.width, h = cloud.height, r = options.window_radius;
  const float jump = static_cast<float>(options.max_depth_jump);
  const double min_neighbors = options.min_neighbors;
  // Column sums [u][k] for u in [-r - 1, w + r), zero outside the image: no bounds checks.
  std::vector<double> column_sums(static_cast<std::size_t>(w + 2 * r + 1) * kMoments, 0.0);
  double* columns = column_sums.data() + static_cast<std::size_t>(r + 1) * kMoments;
  std::vector<float> column_min(w + 2 * r), column_max(w + 2 * r), zmin(w), zmax(w);
  Chunk chunk;
  auto row_at = [&](int v) { return &cloud.points[static_cast<std::size_t>(v) * w]; };
  for (int v = std::max(0, row_begin - r); v < std::min(h, row_begin + r); ++v)
    UpdateColumns<true, false>(row_at(v), nullptr, w, columns);
  for (int v = row_begin; v < row_end; ++v) {
    const bool add = v + r < h, remove = v > row_begin && v - r - 1 >= 0;
    if (add && remove) UpdateColumns<true, true>(row_at(v + r), row_at(v - r - 1), w, columns);
    else if (add) UpdateColumns<true, false>(row_at(v + r), nullptr, w, columns);
    else if (remove) UpdateColumns<false, true>(nullptr, row_at(v - r - 1), w, columns);
    WindowRangeRow(cloud, v, r, column_min, column_max, zmin.data(), zmax.data());
    const Vec3f* centre_row = row_at(v);
    Vec3f* out = &normals[static_cast<std::size_t>(v) * w];
    double acc[kMoments] = {};  // the window's sums, running along the row
    for (int u = -r - 1; u < r; ++u)
      for (int k = 0; k < kMoments; ++k) acc[k] += columns[u * kMoments + k];
    for (int u0 = 0; u0 < w; u0 += kChunk) {
      const int count = std::min(kChunk, w - u0);
      for (int j = 0; j < count; ++j) {
        const double* in = columns + (u0 + j + r) * kMoments;
        const double* gone = columns + (u0 + j - r - 1) * kMoments;
        for (int k = 0; k < kMoments; ++k) acc[k] += in[k] - gone[k];
        for (int k = 0; k < kMoments; ++k) chunk.s[k][j] = acc[k];
      }
      // Which pixels are valid, and which windows hold a depth jump (edges, a few per cent).
      const float* lo = zmin.data() + u0;
      const float* hi = zmax.data() + u0;
      const Vec3f* p0 = centre_row + u0;
      int edges = 0;
      for (int j = 0; j < count; ++j) {
        const float z0 = p0[j].z(), tolerance = jump * std::abs(z0);
        const bool smooth = (hi[j] - z0 <= tolerance) & (z0 - lo[j] <= tolerance);
        const bool valid = Finite(p0[j]);
        const bool enough = chunk.s[0][j] + 0.5 >= min_neighbors;
        chunk.fine[j] = valid & smooth & enough;
        chunk.edge[j] = valid & !smooth;
        edges += valid & !smooth;
      }
      for (int j = 0; j < count && edges > 0; ++j) {
        if (!chunk.edge[j]) continue;
        --edges;
        // A depth edge: sum the neighbours within the tolerance explicitly, relative to p0 (the
        // covariance does not depend on the origin, and centred sums do not cancel): the 4x4
        // sums of (q - p0, 1)(q - p0, 1)^T, one vector operation per column, in float along a
        // row of the window and in double across rows.
        const int u = u0 + j;
        const float z0 = p0[j].z(), tolerance = jump * std::abs(z0);
        const float x0 = p0[j].x(), y0 = p0[j].y();
        Eigen::Matrix4d sums = Eigen::Matrix4d::Zero();
        for (int vv = std::max(0, v - r); vv <= std::min(h - 1, v + r); ++vv) {
          const Vec3f* row = row_at(vv);
          Eigen::Matrix4f row_sums = Eigen::Matrix4f::Zero();
          for (int uu = std::max(0, u - r); uu <= std::min(w - 1, u + r); ++uu) {
            const Vec3f& q = row[uu];
            const bool use = Finite(q) & (std::abs(q.z() - z0) <= tolerance);
            const Eigen::Vector4f d(use ? q.x() - x0 : 0.0f, use ? q.y() - y0 : 0.0f, use ? q.z() - z0 : 0.0f,
                                    use ? 1.0f : 0.0f);
            row_sums.noalias() += d * d.transpose();
          }
          sums += row_sums.cast<double>();
        }
        const double kept[kMoments] = {sums(3, 3), sums(0, 3), sums(1, 3), sums(2, 3), sums(0, 0),
                                       sums(0, 1), sums(0, 2), sums(1, 1), sums(1, 2), sums(2, 2)};
        for (int k = 0; k < kMoments; ++k) chunk.s[k][j] = kept[k];
        chunk.fine[j] = kept[0] + 0.5 >= options.min_neighbors;
      }
      CovarianceChunk(chunk, count);
      SolveChunk(chunk, count);
      for (int j = 0; j < count; ++j) {
        const int u = u0 + j;
        if (!chunk.fine[j]) {
          out[u] = Vec3f::Constant(kNaN);
          continue;
        }
        const Vec3f& p0 = centre_row[u];
        if (!(chunk.quality[j] <= kFloatTolerance)) {  // not converged, or ill-conditioned: in double
          Moments m;
          for (int k = 0; k < kMoments; ++k) m.s[k] = chunk.s[k][j];
          out[u] = NormalFromMoments(m, p0);
          continue;
        }
        Vec3f n(chunk.normal[0][j], chunk.normal[1][j], chunk.normal[2][j]);
        if (n.dot(p0) > 0) n = -n;  // towards the camera origin
        out[u] = n;
      }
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
  cloud.normals.resize(cloud.size());  // every pixel is written (NaN where invalid)
  // Fixed blocks of rows (independent of the thread count), so serial and parallel runs give
  // identical results.
  constexpr int kBlock = 32;
  const int blocks = (cloud.height + kBlock - 1) / kBlock;
  auto run_block = [&](int b) {
    NormalsForRows(cloud, options, b * kBlock, std::min(cloud.height, (b + 1) * kBlock), cloud.normals);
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
