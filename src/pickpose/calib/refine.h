// pickpose/calib/refine.h: hand-eye refinement on the reprojection error of every corner.
//
// The closed-form methods (handeye.h) fit AX = XB to per-image target poses, and a planar
// target's tilt is weakly determined in one image (seen face on, a tilt of 0.07 degrees moves
// the corners by 0.02 px), which costs about a millimetre at 0.5 m. Since the target is fixed in
// the base, all images constrain one pair (hand_from_camera, base_from_target); this minimises
//   sum_i sum_k | K (base_from_hand_i * hand_from_camera)^-1 * base_from_target * p_k - u_ik |^2
// over both (12 parameters, or 9 with hand_from_camera's rotation kept; Levenberg-Marquardt, right-multiplied increments
// X <- X * [AxisAngle(w) | v], numeric Jacobian), starting from a closed-form solution. The
// recorded base_from_hand are taken as exact (encoder noise is far below the image noise).
#pragma once

#include <string>
#include <vector>

#include "pickpose/calib/target.h"
#include "pickpose/core/types.h"

namespace pickpose {

struct HandEyeRefineOptions {
  bool enabled = true;            // refine the closed-form solutions
  // Also refine hand_from_camera's rotation. Off by default: the roll about the optical axis
  // trades against the target's yaw when every view looks at the board from above, and encoder
  // noise then leaks into the rotation (0.1 mm of it: 0.13 degrees, against 0.03-0.09 for the
  // closed form); its translation is what the closed form gets worst.
  bool refine_rotation = false;
  int max_iterations = 50;        // Levenberg-Marquardt iterations
  double tolerance = 1e-12;       // 1: stop when the cost decreases by less than this fraction
  template <class V> void Visit(V& v) {
    v("enabled", enabled, "-", "refine the closed-form solution on the corners' reprojection error");
    v("refine_rotation", refine_rotation, "-", "also refine hand_from_camera's rotation (else only its translation)");
    v("max_iterations", max_iterations, "-", "Levenberg-Marquardt iterations");
    v("tolerance", tolerance, "1", "stop when the cost decreases by less than this fraction");
  }
  std::string Check() const;
};

struct HandEyeRefinement {
  Pose hand_from_camera = Pose::Identity();
  Pose base_from_target = Pose::Identity();
  double initial_rms_px = 0;  // px: RMS reprojection error at the start
  double final_rms_px = 0;    // px: after refinement
  int iterations = 0;
};

// observations[i] are capture i's detected corners (with their ids). Throws Error for
// mismatched counts, ids outside the target, or no corners.
HandEyeRefinement RefineHandEye(const std::vector<Pose>& base_from_hand, const std::vector<TargetObservation>& observations,
                                const CalibrationTarget& target, const Intrinsics& intrinsics,
                                const Pose& hand_from_camera, const Pose& base_from_target,
                                const HandEyeRefineOptions& options = {});

}  // namespace pickpose
