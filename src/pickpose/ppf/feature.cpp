#include "pickpose/ppf/feature.h"

#include <algorithm>
#include <cmath>

namespace pickpose {

using feature_detail::kPi;

void PpfQuantizer::Bins(const PpfFeature& f, int out[4]) const {
  float c[4];
  Coordinates(f, c);
  for (int i = 0; i < 4; ++i) out[i] = static_cast<int>(c[i]);
}

std::uint32_t PpfQuantizer::Key(const PpfFeature& f) const {
  int b[4];
  Bins(f, b);
  return KeyOfBins(b);
}

std::uint32_t PpfQuantizer::NumKeys() const {
  const auto a = static_cast<std::uint32_t>(angle_bins);
  return static_cast<std::uint32_t>(distance_bins) * a * a * a;
}

std::string PpfQuantizer::Check() const {
  if (!(distance_step > 0) || !std::isfinite(distance_step))
    return "distance_step must be a positive number of metres";
  if (angle_bins < 2 || angle_bins > 256) return "angle_bins must be in [2, 256]";
  if (distance_bins < 1 || distance_bins > 4096) return "distance_bins must be in [1, 4096]";
  return "";
}

Eigen::Isometry3f AlignToX(const Vec3f& point, const Vec3f& normal) {
  // T_{m->g} of plank paper Eq. 8: rotation taking `normal` onto +x (shortest arc), applied after
  // moving `point` to the origin.
  // In double: the shortest arc is ill-conditioned in float for normals close to -x.
  const Eigen::Vector3d n = normal.cast<double>().normalized();
  Eigen::Matrix3d rd;
  if (n.x() < -1.0 + 1e-12) {
    rd = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()).toRotationMatrix();  // normal = -x
  } else {
    rd = Eigen::Quaterniond::FromTwoVectors(n, Eigen::Vector3d::UnitX()).toRotationMatrix();
  }
  const Eigen::Matrix3f r = rd.cast<float>();
  Eigen::Isometry3f t = Eigen::Isometry3f::Identity();
  t.linear() = r;
  t.translation() = -(r * point);
  return t;
}


float WrapAngle(float angle) {
  const float two_pi = 2.0f * kPi;
  angle = std::fmod(angle, two_pi);
  if (angle <= -kPi) angle += two_pi;
  if (angle > kPi) angle -= two_pi;
  return angle;
}


float AlphaBinCentre(int bin, int bins) {
  return -kPi + (static_cast<float>(bin) + 0.5f) * 2.0f * kPi / static_cast<float>(bins);
}

Pose PoseFromAlignment(const Eigen::Isometry3f& scene_g_from_camera,
                       const Eigen::Isometry3f& model_g_from_object, float alpha) {
  // Plank paper Eq. 8: camera_from_object = T_{s->g}^-1 R_x(alpha) T_{m->g}.
  Eigen::Isometry3f rx = Eigen::Isometry3f::Identity();
  rx.linear() = Eigen::AngleAxisf(alpha, Vec3f::UnitX()).toRotationMatrix();
  const Eigen::Isometry3f p = scene_g_from_camera.inverse() * rx * model_g_from_object;
  return p.cast<double>();
}

}  // namespace pickpose
