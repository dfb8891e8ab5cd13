#include "pickpose/calib/calibrate.h"

#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"

namespace pickpose {

HandEyeCalibration CalibrateHandEyeFromImages(const std::vector<HandEyeCapture>& captures,
                                              const CalibrationTarget& target, const Intrinsics& intrinsics,
                                              const std::vector<HandEyeMethod>& methods,
                                              const CornerDetectionOptions& detection,
                                              const HandEyeOptions& handeye,
                                              const HandEyeRefineOptions& refine) {
  Require(!methods.empty(), "hand-eye calibration: no method given");
  RequireValid(target, "hand-eye calibration: target");
  RequireValid(intrinsics, "hand-eye calibration: intrinsics");
  RequireValid(handeye, "hand-eye options");
  RequireValid(refine, "hand-eye refinement options");
  HandEyeCalibration out;
  std::vector<Pose> base_from_hand, camera_from_target;
  std::vector<TargetObservation> observations;
  for (const HandEyeCapture& c : captures) {
    Require(c.image.width == intrinsics.width && c.image.height == intrinsics.height, c.name, ": image is ",
            c.image.width, " x ", c.image.height, " but the camera is ", intrinsics.width, " x ", intrinsics.height);
    CaptureReport r;
    r.name = c.name;
    const TargetObservation obs = DetectTarget(c.image, target, detection);
    if (obs.found) {
      const TargetPose pose = EstimateTargetPose(obs, target, intrinsics);
      r.found = true;
      r.reprojection_rms_px = pose.reprojection_rms_px;
      r.camera_from_target = pose.camera_from_target;
      r.corners = obs.corners;
      r.ids = obs.ids;
      observations.push_back(obs);
      base_from_hand.push_back(c.base_from_hand);
      camera_from_target.push_back(pose.camera_from_target);
    } else {
      out.skipped.push_back(c.name);
    }
    out.captures.push_back(r);
  }
  if (static_cast<int>(camera_from_target.size()) < handeye.min_captures) {
    std::ostringstream names;
    for (std::size_t i = 0; i < out.skipped.size(); ++i) names << (i ? ", " : "") << out.skipped[i];
    Fail("hand-eye calibration: the ", target.ToString(), " target was found in ", camera_from_target.size(), " of ",
         captures.size(), " images, at least ", handeye.min_captures, " needed",
         out.skipped.empty() ? std::string() : " (not found in: " + names.str() + ")");
  }
  for (HandEyeMethod m : methods) {
    MethodResult result;
    result.closed_form = CalibrateHandEye(base_from_hand, camera_from_target, m, handeye);
    result.hand_from_camera = result.closed_form.hand_from_camera;
    Pose base_from_target = result.closed_form.residuals.base_from_target;
    HandEyeRefineOptions once = refine;
    if (!refine.enabled) once.max_iterations = 1;  // only to measure the reprojection error
    const HandEyeRefinement refined = RefineHandEye(base_from_hand, observations, target, intrinsics,
                                                    result.hand_from_camera, base_from_target, once);
    if (refine.enabled) {
      result.refined = true;
      result.hand_from_camera = refined.hand_from_camera;
      result.reprojection_rms_px = refined.final_rms_px;
    } else {
      result.reprojection_rms_px = refined.initial_rms_px;
    }
    result.residuals = HandEyeSpread(base_from_hand, result.hand_from_camera, camera_from_target);
    out.results.push_back(result);
  }
  return out;
}

}  // namespace pickpose
