// pickpose/calib/calibrate.h: the hand-eye pipeline on images, wiring target.h and handeye.h.
//
//   for every image: DetectTarget -> EstimateTargetPose (camera_from_target, reprojection RMS)
//   images without the target are skipped and reported; then CalibrateHandEye per method, and
//   (by default) RefineHandEye on every corner from that method's solution (refine.h).
#pragma once

#include <string>
#include <vector>

#include "pickpose/calib/handeye.h"
#include "pickpose/calib/refine.h"
#include "pickpose/calib/target.h"

namespace pickpose {

struct HandEyeCapture {
  std::string name;                        // for reports and errors (e.g. the file name)
  ImageU8 image;                           // RGB or grey
  Pose base_from_hand = Pose::Identity();  // recorded by the robot
};

struct CaptureReport {
  std::string name;
  bool found = false;                          // target detected
  double reprojection_rms_px = 0;              // when found
  Pose camera_from_target = Pose::Identity();  // when found
  std::vector<Vec2d> corners;                  // when found, px
  std::vector<int> ids;                        // their indices in CalibrationTarget::Corners()
};

struct MethodResult {
  HandEyeResult closed_form;                 // cv::calibrateHandEye and its residuals
  bool refined = false;                      // whether RefineHandEye ran
  Pose hand_from_camera = Pose::Identity();  // the answer: refined when refined, else closed form
  HandEyeResiduals residuals;                // spread of base_from_target for the answer
  double reprojection_rms_px = 0;            // px: every corner, answer's hand_from_camera and base_from_target
};

struct HandEyeCalibration {
  std::vector<CaptureReport> captures;  // every input capture, in input order
  std::vector<std::string> skipped;     // names of captures whose target was not found
  std::vector<MethodResult> results;    // one per requested method, in the requested order
};

// Throws Error when no method is asked, an image is malformed, or fewer than
// handeye.min_captures captures show the target (the message names the skipped images), or as
// CalibrateHandEye does.
HandEyeCalibration CalibrateHandEyeFromImages(const std::vector<HandEyeCapture>& captures,
                                              const CalibrationTarget& target, const Intrinsics& intrinsics,
                                              const std::vector<HandEyeMethod>& methods,
                                              const CornerDetectionOptions& detection = {},
                                              const HandEyeOptions& handeye = {},
                                              const HandEyeRefineOptions& refine = {});

}  // namespace pickpose
