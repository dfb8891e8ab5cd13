#include "pickpose/ppf/feature.h"

#include <algorithm>
#include <cmath>

namespace pickpose {

namespace {
constexpr float kPi = 3.14159265358979323846f;
}

float FastAtan2(float y, float x) {
  // Octant reduction to atan(t), t = min / max in [0, 1], then an odd minimax polynomial of
  // degree 11 (max error about 1e-5 rad; relative error 2.3e-5 near 0).
  const float ax = std::abs(x), ay = std::abs(y);
  const float hi = std::max(ax, ay), lo = std::min(ax, ay);
  if (!(hi > 0)) return x < 0 ? kPi : 0.0f;
  const float t = lo / hi, s = t * t;
  float r = t * (0.99997726f + s * (-0.33262347f + s * (0.19354346f + s * (-0.11643287f + s * (0.05265332f + s * -0.01172120f)))));
  if (ay > ax) r = 0.5f * kPi - r;
  if (x < 0) r = kPi - r;
  return y < 0 ? -r : r;
}

float VectorAngle(const Vec3f& a, const Vec3f& b) { return FastAtan2(a.cross(b).norm(), a.dot(b)); }

PpfFeature ComputePpf(const Vec3f& p1, const Vec3f& n1, const Vec3f& p2, const Vec3f& n2) {
  // Drost 2010, Eq. 1; plank paper Eq. 5 (with atan2 instead of arccos for accuracy).
  const Vec3f d = p2 - p1;
  PpfFeature f;
  f.distance = d.norm();
  f.angle_n1_d = VectorAngle(n1, d);
  f.angle_n2_d = VectorAngle(n2, d);
  f.angle_n1_n2 = VectorAngle(n1, n2);
  return f;
}

void PpfQuantizer::Coordinates(const PpfFeature& f, float out[4]) const {
  const float angle_scale = static_cast<float>(angle_bins) / kPi;
  const float max_d = static_cast<float>(distance_bins) - 1e-3f;
  const float max_a = static_cast<float>(angle_bins) - 1e-3f;
  out[0] = std::clamp(f.distance / distance_step, 0.0f, max_d);
  out[1] = std::clamp(f.angle_n1_d * angle_scale, 0.0f, max_a);
  out[2] = std::clamp(f.angle_n2_d * angle_scale, 0.0f, max_a);
  out[3] = std::clamp(f.angle_n1_n2 * angle_scale, 0.0f, max_a);
}

void PpfQuantizer::Bins(const PpfFeature& f, int out[4]) const {
  float c[4];
  Coordinates(f, c);
  for (int i = 0; i < 4; ++i) out[i] = static_cast<int>(c[i]);
}

std::uint32_t PpfQuantizer::KeyOfBins(const int b[4]) const {
  const auto a = static_cast<std::uint32_t>(angle_bins);
  return ((static_cast<std::uint32_t>(b[0]) * a + static_cast<std::uint32_t>(b[1])) * a +
          static_cast<std::uint32_t>(b[2])) * a + static_cast<std::uint32_t>(b[3]);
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

float PlanarAngle(const Vec3f& p_in_g) { return FastAtan2(-p_in_g.z(), p_in_g.y()); }

float WrapAngle(float angle) {
  const float two_pi = 2.0f * kPi;
  angle = std::fmod(angle, two_pi);
  if (angle <= -kPi) angle += two_pi;
  if (angle > kPi) angle -= two_pi;
  return angle;
}

int AlphaBin(float alpha, int bins) {
  const int b = static_cast<int>(std::floor((alpha + kPi) * static_cast<float>(bins) / (2.0f * kPi)));
  return std::clamp(b, 0, bins - 1);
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
