// pickpose/ppf/feature.h: the 4-D point pair feature, its quantisation and the planar angle alpha.
//
// Drost et al. 2010 ("Model globally, match locally"); plank paper Eq. 4-5, 8-9.
//   F(m1, m2) = [|d|, angle(n1, d), angle(n2, d), angle(n1, n2)],  d = m2 - m1        (Eq. 4-5)
// Angles are computed as atan2(|a x b|, a . b), accurate near 0 and pi, in [0, pi].
// T_{m->g} (AlignToX) moves a reference point to the origin and turns its normal onto +x; the
// second point of the pair then lies at a planar angle alpha around x (PlanarAngle). A model pair
// (m_r, m_i) and a scene pair (s_r, s_i) with the same feature are related by
//   s_i = T_{s->g}^-1 R_x(alpha) T_{m->g} m_i,  alpha = alpha_m - alpha_s              (Eq. 8-9)
// Units: metres and radians.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include "pickpose/core/types.h"

namespace pickpose {

struct PpfFeature {
  float distance = 0;        // |d|, metres
  float angle_n1_d = 0;      // angle(n1, d), radians in [0, pi]
  float angle_n2_d = 0;      // angle(n2, d), radians in [0, pi]
  float angle_n1_n2 = 0;     // angle(n1, n2), radians in [0, pi]
};

// atan2(y, x) in [-pi, pi] to within 1e-5 rad (a polynomial: about 4x faster than std::atan2;
// feature angles are quantised in bins of degrees). Returns +pi, never -pi, for y = -0, x < 0.
float FastAtan2(float y, float x);

// Angle between two vectors, atan2(|a x b|, a . b), in [0, pi]; 0 when either is zero.
float VectorAngle(const Vec3f& a, const Vec3f& b);

// Drost 2010 / plank paper Eq. 5. Normals must be unit length. For coincident points the
// distance and both d-angles are 0.
PpfFeature ComputePpf(const Vec3f& p1, const Vec3f& n1, const Vec3f& p2, const Vec3f& n2);

// Quantisation of the feature: distance in steps of `distance_step` metres (tau_d * diameter),
// each angle in `angle_bins` bins over [0, pi].
struct PpfQuantizer {
  float distance_step = 0.005f;  // metres
  int angle_bins = 30;           // bins over [0, pi]
  int distance_bins = 21;        // bins over [0, distance_bins * distance_step); larger clamp

  // Continuous bin coordinates (value / step) of the four dimensions, each in [0, bins).
  void Coordinates(const PpfFeature& f, float out[4]) const;
  // Integer bins of the four dimensions.
  void Bins(const PpfFeature& f, int out[4]) const;
  // Dense key of four integer bins: ((d * A + a1) * A + a2) * A + a3.
  std::uint32_t KeyOfBins(const int bins[4]) const;
  std::uint32_t Key(const PpfFeature& f) const;
  std::uint32_t NumKeys() const;
  std::string Check() const;
};

// T_{m->g} of Eq. 8: the rigid transform that moves `point` to the origin and rotates `normal`
// (unit) onto +x. The rotation is the shortest arc, so it is defined for every normal.
Eigen::Isometry3f AlignToX(const Vec3f& point, const Vec3f& normal);

// Angle (radians, (-pi, pi]) of the rotation about +x that brings `p_in_g` (a second point
// already mapped by AlignToX) into the half plane {z = 0, y > 0}: FastAtan2(-z, y). With this
// convention alpha = alpha_m - alpha_s (Eq. 9) and R_x(alpha) maps the model pair onto the scene
// pair (Eq. 8).
float PlanarAngle(const Vec3f& p_in_g);

// Wraps an angle into (-pi, pi].
float WrapAngle(float angle);

// Bin of a wrapped angle alpha in (-pi, pi] among `bins` bins of width 2 pi / bins; bin centre.
int AlphaBin(float alpha, int bins);
float AlphaBinCentre(int bin, int bins);

// The pose of Eq. 8: camera_from_object = T_{s->g}^-1 R_x(alpha) T_{m->g}, where
// scene_g_from_camera = AlignToX(s_r, n_sr) and model_g_from_object = AlignToX(m_r, n_mr).
Pose PoseFromAlignment(const Eigen::Isometry3f& scene_g_from_camera,
                       const Eigen::Isometry3f& model_g_from_object, float alpha);

// ---- Inline definitions: these run for every scene pair of the voting loop. ----

namespace feature_detail {
constexpr float kPi = 3.14159265358979323846f;
}

inline float FastAtan2(float y, float x) {
  // Octant reduction to atan(t), t = min / max in [0, 1], then an odd minimax polynomial of
  // degree 11 (max error about 1e-5 rad; relative error 2.3e-5 near 0).
  const float ax = std::abs(x), ay = std::abs(y);
  const float hi = std::max(ax, ay), lo = std::min(ax, ay);
  if (!(hi > 0)) return x < 0 ? feature_detail::kPi : 0.0f;
  const float t = lo / hi, s = t * t;
  float r = t * (0.99997726f + s * (-0.33262347f + s * (0.19354346f + s * (-0.11643287f + s * (0.05265332f + s * -0.01172120f)))));
  if (ay > ax) r = 0.5f * feature_detail::kPi - r;
  if (x < 0) r = feature_detail::kPi - r;
  return y < 0 ? -r : r;
}

inline float VectorAngle(const Vec3f& a, const Vec3f& b) { return FastAtan2(a.cross(b).norm(), a.dot(b)); }

inline PpfFeature ComputePpf(const Vec3f& p1, const Vec3f& n1, const Vec3f& p2, const Vec3f& n2) {
  // Drost 2010, Eq. 1; plank paper Eq. 5 (with atan2 instead of arccos for accuracy).
  const Vec3f d = p2 - p1;
  PpfFeature f;
  f.distance = d.norm();
  f.angle_n1_d = VectorAngle(n1, d);
  f.angle_n2_d = VectorAngle(n2, d);
  f.angle_n1_n2 = VectorAngle(n1, n2);
  return f;
}

inline void PpfQuantizer::Coordinates(const PpfFeature& f, float out[4]) const {
  const float angle_scale = static_cast<float>(angle_bins) / feature_detail::kPi;
  const float max_d = static_cast<float>(distance_bins) - 1e-3f;
  const float max_a = static_cast<float>(angle_bins) - 1e-3f;
  out[0] = std::clamp(f.distance / distance_step, 0.0f, max_d);
  out[1] = std::clamp(f.angle_n1_d * angle_scale, 0.0f, max_a);
  out[2] = std::clamp(f.angle_n2_d * angle_scale, 0.0f, max_a);
  out[3] = std::clamp(f.angle_n1_n2 * angle_scale, 0.0f, max_a);
}

inline std::uint32_t PpfQuantizer::KeyOfBins(const int b[4]) const {
  const auto a = static_cast<std::uint32_t>(angle_bins);
  return ((static_cast<std::uint32_t>(b[0]) * a + static_cast<std::uint32_t>(b[1])) * a +
          static_cast<std::uint32_t>(b[2])) * a + static_cast<std::uint32_t>(b[3]);
}

inline float PlanarAngle(const Vec3f& p_in_g) { return FastAtan2(-p_in_g.z(), p_in_g.y()); }

inline int AlphaBin(float alpha, int bins) {
  const int b = static_cast<int>(std::floor((alpha + feature_detail::kPi) * static_cast<float>(bins) / (2.0f * feature_detail::kPi)));
  return std::clamp(b, 0, bins - 1);
}

}  // namespace pickpose
