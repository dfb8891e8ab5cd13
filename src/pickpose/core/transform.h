// pickpose/core/transform.h: small helpers on rigid transforms (Pose = Eigen::Isometry3d).
#pragma once

#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

// Pose from a rotation matrix and a translation (metres).
Pose MakePose(const Mat3d& rotation, const Vec3d& translation);
// Pose from a row-major 4x4 (as in JSON files); the rotation is re-orthonormalised.
Pose PoseFromRowMajor(const std::vector<double>& m16, double translation_scale = 1.0);
std::vector<double> RowMajor(const Pose& pose, double translation_scale = 1.0);

// Angle of the relative rotation R_a^T R_b, in radians, in [0, pi]. Uses atan2 of the
// axis-angle sine and cosine, accurate for tiny angles too.
double RotationAngle(const Mat3d& a, const Mat3d& b);
// Nearest rotation matrix (polar decomposition by SVD, det = +1).
Mat3d Orthonormalize(const Mat3d& m);
// Rotation about `axis` (unit) by `angle` radians.
Mat3d AxisAngle(const Vec3d& axis, double angle);
// Up (the base's z axis, against gravity) in the camera frame, for a camera posed in a z-up base
// (the robot base; a BOP image's cam_R_w2c, docs/io.md): RgbdFrame::up.
Vec3d UpInCamera(const Pose& camera_from_base);
// Weighted chordal L2 mean of rotations: argmin sum w_i ||R - R_i||_F^2 (Hartley et al. 2013),
// the projection of the weighted sum onto SO(3). Weights must be positive.
Mat3d ChordalMean(const std::vector<Mat3d>& rotations, const std::vector<double>& weights);

}  // namespace pickpose
