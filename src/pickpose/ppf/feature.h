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

}  // namespace pickpose
