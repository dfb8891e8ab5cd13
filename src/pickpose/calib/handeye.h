// pickpose/calib/handeye.h: eye-in-hand calibration, hand_from_camera from robot and target poses.
//
// A camera fixed on the hand sees a target fixed in the base. For every capture i
//   base_from_target = base_from_hand_i * hand_from_camera * camera_from_target_i      (1)
// is the same transform; with A_ij = inverse(base_from_hand_i) * base_from_hand_j (hand motion)
// and B_ij = camera_from_target_i * inverse(camera_from_target_j) (camera motion), (1) gives the
// classical AX = XB with X = hand_from_camera (Tsai & Lenz 1989). It is solved by OpenCV's
// cv::calibrateHandEye (only in handeye.cpp) with one of five methods:
//   tsai       Tsai & Lenz 1989, rotation then translation, least squares
//   park       Park & Martin 1994, Lie-group rotation then translation
//   horaud     Horaud & Dornaika 1995, quaternion rotation
//   andreff    Andreff, Horaud & Espiau 1999, rotation and translation together (linear)
//   daniilidis Daniilidis 1999, dual quaternions, rotation and translation together
// The residuals are the spread of base_from_target (1) over the captures: with an exact X and
// exact poses every capture gives the same transform.
// Units: metres and radians in poses; residuals in millimetres and degrees (as printed).
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

enum class HandEyeMethod { kTsai, kPark, kHoraud, kAndreff, kDaniilidis };

// "tsai", "park", "horaud", "andreff", "daniilidis".
std::string HandEyeMethodName(HandEyeMethod method);
// Inverse of HandEyeMethodName; throws Error naming the text and the known methods.
HandEyeMethod ParseHandEyeMethod(const std::string& name);
// Every method, in the order above.
std::vector<HandEyeMethod> AllHandEyeMethods();

struct HandEyeOptions {
  int min_captures = 3;             // -: fewer usable captures is an Error (AX = XB needs 2 motions)
  double min_rotation_deg = 2.0;    // deg: hand motions rotating less than this carry no axis
  double min_axis_angle_deg = 5.0;  // deg: the rotation axes of the hand motions must span at
                                    // least this angle (else all turn about one axis: degenerate)
  template <class V> void Visit(V& v) {
    v("min_captures", min_captures, "-", "fewest usable captures");
    v("min_rotation_deg", min_rotation_deg, "deg", "hand motions rotating less carry no rotation axis");
    v("min_axis_angle_deg", min_axis_angle_deg, "deg", "smallest spread of the motions' rotation axes");
  }
  std::string Check() const;
};

// The spread of base_from_target = base_from_hand_i * hand_from_camera * camera_from_target_i.
struct HandEyeResiduals {
  Pose base_from_target = Pose::Identity();  // mean: chordal mean rotation, mean translation
  double translation_rms_mm = 0;             // mm: RMS of |t_i - t_mean|
  double rotation_rms_deg = 0;               // deg: RMS of angle(R_i, R_mean)
  std::vector<double> translation_mm;        // per capture, mm
  std::vector<double> rotation_deg;          // per capture, deg
};

struct HandEyeResult {
  HandEyeMethod method = HandEyeMethod::kTsai;
  Pose hand_from_camera = Pose::Identity();
  HandEyeResiduals residuals;
};

// Throws Error when the counts differ, fewer than options.min_captures are given, a pose is not
// finite or not a rotation, or the hand motions are degenerate: too small, or all about one axis
// (then the translation along it cannot be recovered).
void CheckHandEyeMotions(const std::vector<Pose>& base_from_hand, const std::vector<Pose>& camera_from_target,
                         const HandEyeOptions& options = {});

// hand_from_camera by `method` (cv::calibrateHandEye), then the residuals. Throws Error as
// CheckHandEyeMotions does.
HandEyeResult CalibrateHandEye(const std::vector<Pose>& base_from_hand, const std::vector<Pose>& camera_from_target,
                               HandEyeMethod method, const HandEyeOptions& options = {});

// The spread of (1) for a given hand_from_camera (counts must match; at least one capture).
HandEyeResiduals HandEyeSpread(const std::vector<Pose>& base_from_hand, const Pose& hand_from_camera,
                               const std::vector<Pose>& camera_from_target);

}  // namespace pickpose
