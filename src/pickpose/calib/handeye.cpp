#include "pickpose/calib/handeye.h"

#include <algorithm>
#include <cmath>
#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;
double ToDeg(double rad) { return rad * 180.0 / kPi; }

bool IsRigid(const Pose& p) {
  const Mat3d R = p.linear();
  if (!R.allFinite() || !p.translation().allFinite()) return false;
  return (R.transpose() * R - Mat3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 && R.determinant() > 0;
}

cv::Mat ToCv(const Mat3d& m) {
  cv::Mat out(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.at<double>(i, j) = m(i, j);
  return out;
}
cv::Mat ToCv(const Vec3d& v) { return (cv::Mat_<double>(3, 1) << v.x(), v.y(), v.z()); }

cv::HandEyeCalibrationMethod CvMethod(HandEyeMethod m) {
  switch (m) {
    case HandEyeMethod::kTsai: return cv::CALIB_HAND_EYE_TSAI;
    case HandEyeMethod::kPark: return cv::CALIB_HAND_EYE_PARK;
    case HandEyeMethod::kHoraud: return cv::CALIB_HAND_EYE_HORAUD;
    case HandEyeMethod::kAndreff: return cv::CALIB_HAND_EYE_ANDREFF;
    case HandEyeMethod::kDaniilidis: return cv::CALIB_HAND_EYE_DANIILIDIS;
  }
  return cv::CALIB_HAND_EYE_TSAI;
}

// Unit rotation axis and angle of R (angle in [0, pi]).
double AxisOf(const Mat3d& R, Vec3d* axis) {
  const Eigen::AngleAxisd aa(R);
  *axis = aa.axis();
  return aa.angle();
}

}  // namespace

std::string HandEyeMethodName(HandEyeMethod method) {
  switch (method) {
    case HandEyeMethod::kTsai: return "tsai";
    case HandEyeMethod::kPark: return "park";
    case HandEyeMethod::kHoraud: return "horaud";
    case HandEyeMethod::kAndreff: return "andreff";
    case HandEyeMethod::kDaniilidis: return "daniilidis";
  }
  return "?";
}

HandEyeMethod ParseHandEyeMethod(const std::string& name) {
  for (HandEyeMethod m : AllHandEyeMethods())
    if (HandEyeMethodName(m) == name) return m;
  Fail("unknown hand-eye method '", name, "' (known: tsai, park, horaud, andreff, daniilidis)");
}

std::vector<HandEyeMethod> AllHandEyeMethods() {
  return {HandEyeMethod::kTsai, HandEyeMethod::kPark, HandEyeMethod::kHoraud, HandEyeMethod::kAndreff,
          HandEyeMethod::kDaniilidis};
}

std::string HandEyeOptions::Check() const {
  if (min_captures < 3) return "min_captures must be at least 3 (AX = XB needs two independent motions)";
  if (!(min_rotation_deg > 0 && min_rotation_deg < 90)) return "min_rotation_deg must be in (0, 90) degrees";
  if (!(min_axis_angle_deg > 0 && min_axis_angle_deg <= 90)) return "min_axis_angle_deg must be in (0, 90] degrees";
  return {};
}

void CheckHandEyeMotions(const std::vector<Pose>& base_from_hand, const std::vector<Pose>& camera_from_target,
                         const HandEyeOptions& options) {
  RequireValid(options, "hand-eye options");
  Require(base_from_hand.size() == camera_from_target.size(), "hand-eye calibration: ", base_from_hand.size(),
          " base_from_hand poses but ", camera_from_target.size(), " camera_from_target poses");
  Require(static_cast<int>(base_from_hand.size()) >= options.min_captures, "hand-eye calibration: ",
          base_from_hand.size(), " usable captures, at least ", options.min_captures, " needed");
  for (std::size_t i = 0; i < base_from_hand.size(); ++i) {
    Require(IsRigid(base_from_hand[i]), "hand-eye calibration: base_from_hand of capture ", i,
            " is not a finite rigid transform");
    Require(IsRigid(camera_from_target[i]), "hand-eye calibration: camera_from_target of capture ", i,
            " is not a finite rigid transform");
  }
  // Rotation axes of every hand motion A_ij that turns by more than min_rotation_deg; AX = XB is
  // solvable when two of them are not parallel (Tsai & Lenz 1989, Sec. III).
  const double min_angle = options.min_rotation_deg * kPi / 180.0;
  std::vector<Vec3d> axes;
  for (std::size_t i = 0; i < base_from_hand.size(); ++i)
    for (std::size_t j = i + 1; j < base_from_hand.size(); ++j) {
      Vec3d axis;
      const Mat3d A = base_from_hand[i].linear().transpose() * base_from_hand[j].linear();
      if (AxisOf(A, &axis) >= min_angle) axes.push_back(axis);
    }
  Require(!axes.empty(), "hand-eye calibration: degenerate motions: no two captures' hand orientations differ by ",
          options.min_rotation_deg, " degrees or more (turn the hand between captures)");
  // Widest angle between two axes (sign-agnostic), in linear time: the axis farthest from the
  // principal axis of their scatter, then the axis farthest from that one (exact for two axes).
  auto angle = [](const Vec3d& a, const Vec3d& b) { return std::acos(std::min(1.0, std::abs(a.dot(b)))); };
  Mat3d scatter = Mat3d::Zero();
  for (const Vec3d& a : axes) scatter += a * a.transpose();
  const Vec3d principal = Eigen::SelfAdjointEigenSolver<Mat3d>(scatter).eigenvectors().col(2);
  Vec3d farthest = axes.front();
  for (const Vec3d& a : axes)
    if (angle(a, principal) > angle(farthest, principal)) farthest = a;
  double widest = 0;
  for (const Vec3d& a : axes) widest = std::max(widest, angle(a, farthest));
  Require(ToDeg(widest) >= options.min_axis_angle_deg,
          "hand-eye calibration: degenerate motions: every hand rotation is about one axis (within ",
          ToDeg(widest), " degrees; ", options.min_axis_angle_deg,
          " needed): the camera's offset along that axis cannot be recovered; rotate about a second axis");
}

HandEyeResiduals HandEyeSpread(const std::vector<Pose>& base_from_hand, const Pose& hand_from_camera,
                               const std::vector<Pose>& camera_from_target) {
  Require(base_from_hand.size() == camera_from_target.size() && !base_from_hand.empty(),
          "HandEyeSpread: ", base_from_hand.size(), " base_from_hand and ", camera_from_target.size(),
          " camera_from_target poses (equal counts, at least one, needed)");
  const std::size_t n = base_from_hand.size();
  std::vector<Pose> base_from_target(n);
  std::vector<Mat3d> rotations(n);
  Vec3d mean_t = Vec3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    base_from_target[i] = base_from_hand[i] * hand_from_camera * camera_from_target[i];  // (1)
    rotations[i] = base_from_target[i].linear();
    mean_t += base_from_target[i].translation() / static_cast<double>(n);
  }
  HandEyeResiduals r;
  r.base_from_target = MakePose(ChordalMean(rotations, std::vector<double>(n, 1.0)), mean_t);
  double sum_t = 0, sum_r = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double t_mm = 1000.0 * (base_from_target[i].translation() - mean_t).norm();
    const double r_deg = ToDeg(RotationAngle(r.base_from_target.linear(), rotations[i]));
    r.translation_mm.push_back(t_mm);
    r.rotation_deg.push_back(r_deg);
    sum_t += t_mm * t_mm;
    sum_r += r_deg * r_deg;
  }
  r.translation_rms_mm = std::sqrt(sum_t / static_cast<double>(n));
  r.rotation_rms_deg = std::sqrt(sum_r / static_cast<double>(n));
  return r;
}

HandEyeResult CalibrateHandEye(const std::vector<Pose>& base_from_hand, const std::vector<Pose>& camera_from_target,
                               HandEyeMethod method, const HandEyeOptions& options) {
  CheckHandEyeMotions(base_from_hand, camera_from_target, options);
  // OpenCV's names: gripper2base = base_from_hand, target2cam = camera_from_target,
  // cam2gripper = hand_from_camera.
  std::vector<cv::Mat> R_gripper2base, t_gripper2base, R_target2cam, t_target2cam;
  for (std::size_t i = 0; i < base_from_hand.size(); ++i) {
    R_gripper2base.push_back(ToCv(Mat3d(base_from_hand[i].linear())));
    t_gripper2base.push_back(ToCv(Vec3d(base_from_hand[i].translation())));
    R_target2cam.push_back(ToCv(Mat3d(camera_from_target[i].linear())));
    t_target2cam.push_back(ToCv(Vec3d(camera_from_target[i].translation())));
  }
  cv::Mat R, t;
  try {
    cv::calibrateHandEye(R_gripper2base, t_gripper2base, R_target2cam, t_target2cam, R, t, CvMethod(method));
  } catch (const cv::Exception& e) {
    Fail("hand-eye calibration (", HandEyeMethodName(method), "): cv::calibrateHandEye failed: ", e.what());
  }
  Mat3d rotation;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rotation(i, j) = R.at<double>(i, j);
  const Vec3d translation(t.at<double>(0), t.at<double>(1), t.at<double>(2));
  Require(rotation.allFinite() && translation.allFinite(), "hand-eye calibration (", HandEyeMethodName(method),
          "): the solution is not finite (degenerate motions?)");
  HandEyeResult result;
  result.method = method;
  result.hand_from_camera = MakePose(Orthonormalize(rotation), translation);
  result.residuals = HandEyeSpread(base_from_hand, result.hand_from_camera, camera_from_target);
  return result;
}

}  // namespace pickpose
