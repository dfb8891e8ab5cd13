#include "pickpose/core/transform.h"

#include <Eigen/SVD>
#include <cmath>

#include "pickpose/core/error.h"

namespace pickpose {

Pose MakePose(const Mat3d& rotation, const Vec3d& translation) {
  Pose p = Pose::Identity();
  p.linear() = rotation;
  p.translation() = translation;
  return p;
}

Pose PoseFromRowMajor(const std::vector<double>& m, double translation_scale) {
  Require(m.size() == 16 || m.size() == 12, "a pose needs 12 or 16 numbers, got ", m.size());
  Mat3d r;
  r << m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10];
  return MakePose(Orthonormalize(r), Vec3d(m[3], m[7], m[11]) * translation_scale);
}

std::vector<double> RowMajor(const Pose& pose, double translation_scale) {
  const Mat3d& r = pose.linear();
  const Vec3d t = pose.translation() * translation_scale;
  return {r(0, 0), r(0, 1), r(0, 2), t.x(), r(1, 0), r(1, 1), r(1, 2), t.y(),
          r(2, 0), r(2, 1), r(2, 2), t.z(), 0, 0, 0, 1};
}

double RotationAngle(const Mat3d& a, const Mat3d& b) {
  const Mat3d r = a.transpose() * b;
  // sin(theta) = |vee(R - R^T)| / 2, cos(theta) = (trace - 1) / 2.
  const Vec3d w(r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1));
  return std::atan2(0.5 * w.norm(), 0.5 * (r.trace() - 1.0));
}

Mat3d Orthonormalize(const Mat3d& m) {
  Eigen::JacobiSVD<Mat3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3d d = Mat3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Vec3d UpInCamera(const Pose& camera_from_base) { return camera_from_base.linear().col(2); }

Mat3d AxisAngle(const Vec3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

Mat3d ChordalMean(const std::vector<Mat3d>& rotations, const std::vector<double>& weights) {
  Require(!rotations.empty() && rotations.size() == weights.size(),
          "ChordalMean needs one weight per rotation and at least one rotation");
  Mat3d sum = Mat3d::Zero();
  for (std::size_t i = 0; i < rotations.size(); ++i) sum += weights[i] * rotations[i];
  return Orthonormalize(sum);
}

}  // namespace pickpose
