// pickpose/judge/judge.cpp: real object vs printed photo (judge.h).
#include "pickpose/judge/judge.h"
#include "pickpose/geometry/zbuffer.h"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <utility>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"

namespace pickpose {
namespace {

// Depth of the intrinsics' size, every value finite and >= 0 (0 = no measurement).
void RequireDepth(const ImageF& depth, const Intrinsics& intrinsics, const char* who) {
  Require(intrinsics.Valid(), who, ": invalid intrinsics: ", intrinsics.Check());
  Require(depth.width == intrinsics.width && depth.height == intrinsics.height && depth.channels == 1 &&
              depth.data.size() == static_cast<std::size_t>(depth.width) * depth.height,
          who, ": depth image ", depth.width, " x ", depth.height, " x ", depth.channels,
          " does not match the intrinsics' ", intrinsics.width, " x ", intrinsics.height, " x 1");
  for (std::size_t i = 0; i < depth.data.size(); ++i) {
    const float z = depth.data[i];
    Require(std::isfinite(z) && z >= 0, who, ": depth at pixel (", i % depth.width, ", ", i / depth.width,
            ") is ", z, " (metres, 0 = no measurement; NaN and negative values are not depths)");
  }
}

// A rigid transform: finite, rotation orthonormal with det +1 (within 1e-6).
void RequirePose(const Pose& pose, const char* who) {
  Require(pose.matrix().allFinite(), who, ": camera_from_object is not finite");
  const Mat3d r = pose.linear();
  Require((r.transpose() * r - Mat3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 && r.determinant() > 0, who,
          ": camera_from_object's rotation is not a rotation (R^T R != I or det R <= 0)");
}

// Per-pixel window [u0, u1] x [v0, v1] covering the projection of `corners` (camera frame),
// clipped to the image; the whole image when a corner is not in front of the camera.
struct PixelWindow { int u0 = 0, v0 = 0, u1 = -1, v1 = -1; };
template <std::size_t N>
PixelWindow ProjectWindow(const std::array<Vec3d, N>& corners, const Intrinsics& K) {
  PixelWindow w;
  double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
  for (const Vec3d& c : corners) {
    if (!(c.z() > 1e-3)) return {0, 0, K.width - 1, K.height - 1};
    const Vec2d px = K.Project(c);
    umin = std::min(umin, px.x()); umax = std::max(umax, px.x());
    vmin = std::min(vmin, px.y()); vmax = std::max(vmax, px.y());
  }
  // Clamp before converting (a corner just in front of the camera projects far away).
  const auto clampd = [](double x, double lo, double hi) { return std::min(std::max(x, lo), hi); };
  w.u0 = static_cast<int>(std::floor(clampd(umin, -1, K.width)));
  w.u1 = static_cast<int>(std::ceil(clampd(umax, -1, K.width)));
  w.v0 = static_cast<int>(std::floor(clampd(vmin, -1, K.height)));
  w.v1 = static_cast<int>(std::ceil(clampd(vmax, -1, K.height)));
  w.u0 = std::max(w.u0, 0); w.v0 = std::max(w.v0, 0);
  w.u1 = std::min(w.u1, K.width - 1); w.v1 = std::min(w.v1, K.height - 1);
  return w;
}

// Relief of a surface patch: RMS distance to the least-squares plane (PCA) of the points, refitted
// once on the `keep` fraction nearest to the first plane (edges, flying pixels and occluders are
// outliers of a plane). 0 for fewer than 3 points.
double Relief(const std::vector<Vec3d>& points, double keep = 0.8) {
  if (points.size() < 3) return 0;
  const auto fit = [](const std::vector<Vec3d>& pts, Vec3d* normal, Vec3d* centre) {
    Vec3d c = Vec3d::Zero();
    for (const Vec3d& p : pts) c += p;
    c /= static_cast<double>(pts.size());
    Mat3d cov = Mat3d::Zero();
    for (const Vec3d& p : pts) cov += (p - c) * (p - c).transpose();
    const Eigen::SelfAdjointEigenSolver<Mat3d> eig(cov);
    *normal = eig.eigenvectors().col(0);
    *centre = c;
  };
  Vec3d n, c;
  fit(points, &n, &c);
  std::vector<std::pair<double, std::size_t>> dist(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) dist[i] = {std::abs(n.dot(points[i] - c)), i};
  const std::size_t k = std::max<std::size_t>(3, static_cast<std::size_t>(keep * points.size()));
  std::nth_element(dist.begin(), dist.begin() + static_cast<std::ptrdiff_t>(k - 1), dist.end());
  std::vector<Vec3d> inliers;
  inliers.reserve(k);
  for (std::size_t i = 0; i < k; ++i) inliers.push_back(points[dist[i].second]);
  fit(inliers, &n, &c);
  double sum = 0;
  for (const Vec3d& p : inliers) sum += std::pow(n.dot(p - c), 2);
  return std::sqrt(sum / static_cast<double>(inliers.size()));
}

std::string Fixed(double x, int digits = 3) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << x;
  return s.str();
}

}  // namespace

const char* ToString(JudgeVerdict verdict) {
  switch (verdict) {
    case JudgeVerdict::kReal: return "real";
    case JudgeVerdict::kPhoto: return "photo";
    case JudgeVerdict::kNoData: return "no data";
  }
  return "?";
}

std::string SliceJudgeOptions::Check() const {
  if (slices < 3 || slices > 1000) return "slices must be in [3, 1000] (a quadratic needs 3)";
  if (!(margin >= 0 && margin < 1)) return "margin must be in [0, 1) m";
  if (min_points < 1) return "min_points must be >= 1";
  if (!std::isfinite(min_curvature)) return "min_curvature must be finite";
  if (range != "points" && range != "box") return "range must be points or box, not '" + range + "'";
  if (rule != "curvature" && rule != "lowest") return "rule must be curvature or lowest, not '" + rule + "'";
  if (!std::isfinite(min_lowest)) return "min_lowest must be finite";
  return "";
}

std::string AgreementJudgeOptions::Check() const {
  if (!(sigma_coeff >= 0 && sigma_coeff < 1)) return "sigma_coeff must be in [0, 1) 1/m";
  if (!(sigma_offset >= 0 && sigma_offset < 0.1)) return "sigma_offset must be in [0, 0.1) m";
  if (!(k_sigma >= 0 && k_sigma <= 100)) return "k_sigma must be in [0, 100]";
  if (!(pose_slack >= 0 && pose_slack < 0.5)) return "pose_slack must be in [0, 0.5) m";
  if (!(sigma_coeff > 0 || sigma_offset > 0 || pose_slack > 0))
    return "the tolerance is zero: give sigma_coeff, sigma_offset or pose_slack";
  if (min_pixels < 1) return "min_pixels must be >= 1";
  if (!(min_agree >= 0 && min_agree <= 1)) return "min_agree must be in [0, 1]";
  if (!(max_behind >= 0 && max_behind <= 1)) return "max_behind must be in [0, 1]";
  if (!(min_relief > 0 && min_relief < 1)) return "min_relief must be in (0, 1) m";
  if (!(flat_ratio >= 0 && flat_ratio <= 1)) return "flat_ratio must be in [0, 1]";
  if (!(rim >= 0 && rim < 0.1)) return "rim must be in [0, 0.1) m";
  return "";
}

// Eq. 6: F = sum_i [p_i - (a0 + a1 i + a2 i^2)]^2 minimised over (a0, a1, a2), i = 1..n; Eq. 7
// is the fitted P. Solved by QR of the n x 3 Vandermonde matrix (well conditioned for n <= 1000
// after scaling i to i / n, undone on the coefficients).
Vec3d FitSliceQuadratic(const std::vector<int>& counts) {
  const int n = static_cast<int>(counts.size());
  Require(n >= 3, "FitSliceQuadratic: ", n, " slices (a quadratic needs at least 3)");
  Eigen::MatrixXd A(n, 3);
  Eigen::VectorXd b(n);
  for (int k = 0; k < n; ++k) {
    const double x = static_cast<double>(k + 1) / n;
    A(k, 0) = 1;
    A(k, 1) = x;
    A(k, 2) = x * x;
    b(k) = counts[k];
  }
  const Eigen::Vector3d c = A.colPivHouseholderQr().solve(b);
  return {c(0), c(1) / n, c(2) / (static_cast<double>(n) * n)};
}

SliceJudgment JudgeBySlices(const ImageF& depth, const Intrinsics& intrinsics, const Pose& camera_from_object,
                            const Bounds& model_bounds, const SliceJudgeOptions& options) {
  RequireValid(options, "slice judgment options");
  RequireDepth(depth, intrinsics, "slice judgment");
  RequirePose(camera_from_object, "slice judgment");
  Require(model_bounds.Valid() && model_bounds.min.allFinite() && model_bounds.max.allFinite(),
          "slice judgment: the model's bounds are empty or not finite");
  SliceJudgment out;
  out.counts.assign(static_cast<std::size_t>(options.slices), 0);
  // The pass-through filter: the model's box (grown by the margin) at the pose (Sec. 3.3).
  const Vec3d lo = model_bounds.min.cast<double>() - Vec3d::Constant(options.margin);
  const Vec3d hi = model_bounds.max.cast<double>() + Vec3d::Constant(options.margin);
  std::array<Vec3d, 8> corners;
  for (int c = 0; c < 8; ++c)
    corners[c] = camera_from_object * Vec3d(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z());
  double z_near = 1e18, z_far = -1e18;
  for (const Vec3d& c : corners) { z_near = std::min(z_near, c.z()); z_far = std::max(z_far, c.z()); }
  out.z_near = std::max(z_near, 0.0);
  out.z_far = z_far;
  if (!(z_far > 1e-3)) {
    out.reason = "the bounding box lies behind the camera";
    return out;
  }
  const PixelWindow w = ProjectWindow(corners, intrinsics);
  const Pose object_from_camera = camera_from_object.inverse();
  std::vector<double> kept_z;
  for (int v = w.v0; v <= w.v1; ++v)
    for (int u = w.u0; u <= w.u1; ++u) {
      const float z = depth.At(u, v);
      if (z <= 0) continue;
      const Vec3d p = object_from_camera * intrinsics.Backproject(u, v, z);
      if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) kept_z.push_back(z);
    }
  out.points = static_cast<int>(kept_z.size());
  if (out.points < options.min_points) {
    out.reason = "no data: " + std::to_string(out.points) + " depth points inside the bounding box (fewer than " +
                 std::to_string(options.min_points) + ")";
    return out;
  }
  // Slices of equal depth over [z_near, z_far] (the crop's or the box's), nearest first.
  if (options.range == "points") {
    out.z_near = *std::min_element(kept_z.begin(), kept_z.end());
    out.z_far = *std::max_element(kept_z.begin(), kept_z.end());
  }
  const double range = std::max(out.z_far - out.z_near, 1e-9);
  for (const double z : kept_z) {
    int i = static_cast<int>(std::floor((z - out.z_near) / range * options.slices));
    i = std::clamp(i, 0, options.slices - 1);
    ++out.counts[static_cast<std::size_t>(i)];
  }
  out.coefficients = FitSliceQuadratic(out.counts);  // Eq. 6-7
  const double mean = static_cast<double>(out.points) / options.slices;
  out.curvature = out.coefficients(2) / mean;
  out.lowest = 1e300;
  for (int i = 1; i <= options.slices; ++i)
    out.lowest = std::min(out.lowest, out.coefficients(0) + out.coefficients(1) * i + out.coefficients(2) * i * i);
  out.lowest /= mean;
  // "We reject the detection if the result of the fitted quadratic function is negative".
  // rule "curvature": a2 < 0 (counts peaking at middle depths, the photo plane) rejects;
  // rule "lowest": the fitted P(i) negative at some slice i in 1..n rejects (a peak in the
  // middle with empty slices either side pulls the ends of the parabola below zero).
  const bool by_curvature = options.rule == "curvature";
  const double value = by_curvature ? out.curvature : out.lowest;
  const double threshold = by_curvature ? options.min_curvature : options.min_lowest;
  const bool real = value >= threshold;
  out.verdict = real ? JudgeVerdict::kReal : JudgeVerdict::kPhoto;
  out.reason = std::string(real ? "real" : "photo") + ": " + std::to_string(out.points) + " points in the box, " +
               (by_curvature ? "fitted a2" : "lowest fitted P(i)") + " / mean count = " + Fixed(value, 4) +
               (real ? " >= " : " < ") + Fixed(threshold, 4) + "; counts near to far:";
  for (const int c : out.counts) out.reason += " " + std::to_string(c);
  return out;
}

SliceJudgment JudgeBySlices(const ImageF& depth, const Intrinsics& intrinsics, const Pose& camera_from_object,
                            const Mesh& mesh, const SliceJudgeOptions& options) {
  Require(!mesh.vertices.empty(), "slice judgment: the mesh has no vertices");
  return JudgeBySlices(depth, intrinsics, camera_from_object, ComputeBounds(mesh.vertices), options);
}

AgreementJudgment JudgeByDepthAgreement(const ImageF& depth, const Intrinsics& intrinsics,
                                        const Pose& camera_from_object, const Mesh& mesh,
                                        const AgreementJudgeOptions& options) {
  RequireValid(options, "depth agreement judgment options");
  RequireDepth(depth, intrinsics, "depth agreement judgment");
  RequirePose(camera_from_object, "depth agreement judgment");
  Require(!mesh.vertices.empty() && !mesh.faces.empty(), "depth agreement judgment: the mesh is empty (",
          mesh.vertices.size(), " vertices, ", mesh.faces.size(), " faces)");
  const int nv = static_cast<int>(mesh.vertices.size());
  for (const Vec3f& p : mesh.vertices) Require(p.allFinite(), "depth agreement judgment: a mesh vertex is not finite");
  for (const Vec3i& f : mesh.faces)
    Require((f.array() >= 0).all() && (f.array() < nv).all(), "depth agreement judgment: a mesh face indexes vertex ",
            f.minCoeff() < 0 ? f.minCoeff() : f.maxCoeff(), " of ", nv);
  AgreementJudgment out;
  const ImageF rendered = RenderMeshDepth(mesh, camera_from_object, intrinsics);
  // Chessboard distance (pixels) of each covered pixel to the nearest uncovered one (or the
  // image border): two passes.
  const int W = rendered.width, H = rendered.height;
  std::vector<int> dist(rendered.data.size(), 0);
  const auto at = [&](int u, int v) { return u < 0 || v < 0 || u >= W || v >= H ? 0 : dist[static_cast<std::size_t>(v) * W + u]; };
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      if (rendered.At(u, v) > 0)
        dist[static_cast<std::size_t>(v) * W + u] = 1 + std::min({at(u - 1, v), at(u - 1, v - 1), at(u, v - 1), at(u + 1, v - 1)});
  for (int v = H - 1; v >= 0; --v)
    for (int u = W - 1; u >= 0; --u) {
      int& d = dist[static_cast<std::size_t>(v) * W + u];
      if (d > 0) d = std::min(d, 1 + std::min({at(u + 1, v), at(u + 1, v + 1), at(u, v + 1), at(u - 1, v + 1)}));
    }
  for (const int d : dist) out.rendered += d > 0;
  // The rim: a pose error of `rim` metres moves the outline by this many pixels, where the camera
  // sees past the model or the model's neighbours whatever the object: it is not judged.
  const double zc = std::max(camera_from_object.translation().z(), 0.05);
  const int rim_px = static_cast<int>(std::ceil(options.rim * intrinsics.fx / zc - 1e-9));
  std::vector<Vec3d> rendered_points, measured_points;
  const auto classify = [&](int rim) {
    out.judged = out.missing = out.agree = out.in_front = out.behind = 0;
    rendered_points.clear();
    measured_points.clear();
    for (std::size_t i = 0; i < rendered.data.size(); ++i) {
      if (dist[i] <= rim) continue;
      ++out.judged;
      const double zr = rendered.data[i];
      const double zm = depth.data[i];
      if (zm <= 0) { ++out.missing; continue; }
      const double u = static_cast<double>(i % W), v = static_cast<double>(i / W);
      rendered_points.push_back(intrinsics.Backproject(u, v, zr));
      measured_points.push_back(intrinsics.Backproject(u, v, zm));
      // Axial noise grows with z^2 (Nguyen et al. 2012; render/sensor.h DepthNoiseOptions).
      const double tol = options.k_sigma * (options.sigma_offset + options.sigma_coeff * zr * zr) + options.pose_slack;
      const double d = zm - zr;
      if (std::abs(d) <= tol) ++out.agree;
      else if (d < 0) ++out.in_front;
      else ++out.behind;
    }
  };
  classify(rim_px);
  out.rim_px = rim_px;
  if (out.judged - out.missing < options.min_pixels && rim_px > 0) {  // a thin silhouette: judge it all
    classify(0);
    out.rim_px = 0;
  }
  const int measured = out.judged - out.missing;
  if (out.rendered == 0) {
    out.reason = "no data: the model does not project into the image in front of the camera";
    return out;
  }
  if (measured < options.min_pixels) {
    out.reason = "no data: " + std::to_string(measured) + " of the model's " + std::to_string(out.judged) +
                 " judged pixels have depth (fewer than " + std::to_string(options.min_pixels) + ")";
    return out;
  }
  out.agree_fraction = static_cast<double>(out.agree) / measured;
  out.behind_fraction = static_cast<double>(out.behind) / measured;
  out.rendered_relief = Relief(rendered_points);
  out.measured_relief = Relief(measured_points);
  const bool agrees = out.agree_fraction >= options.min_agree;
  const bool free_space = out.behind_fraction > options.max_behind;
  const bool flat = out.rendered_relief >= options.min_relief &&
                    out.measured_relief < options.flat_ratio * out.rendered_relief;
  out.verdict = agrees && !free_space && !flat ? JudgeVerdict::kReal : JudgeVerdict::kPhoto;
  std::string why;
  if (!agrees) why = "only " + Fixed(out.agree_fraction) + " of the measured pixels agree (< " + Fixed(options.min_agree) + ")";
  if (free_space) why += std::string(why.empty() ? "" : "; ") + Fixed(out.behind_fraction) +
                         " are seen behind the model's surface (> " + Fixed(options.max_behind) + ")";
  if (flat) why += std::string(why.empty() ? "" : "; ") + "the measured surface is flat (relief " +
                   Fixed(out.measured_relief * 1000, 1) + " mm) where the model's has " +
                   Fixed(out.rendered_relief * 1000, 1) + " mm";
  if (why.empty())
    why = Fixed(out.agree_fraction) + " of the measured pixels agree, " + Fixed(out.behind_fraction) +
          " behind, relief " + Fixed(out.measured_relief * 1000, 1) + " mm measured, " +
          Fixed(out.rendered_relief * 1000, 1) + " mm rendered";
  out.reason = std::string(ToString(out.verdict)) + ": " + why + " (" + std::to_string(measured) + " measured of " +
               std::to_string(out.judged) + " judged pixels; " + std::to_string(out.rendered) + " rendered, rim " +
               std::to_string(out.rim_px) + " px)";
  return out;
}

}  // namespace pickpose
