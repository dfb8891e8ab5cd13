// pickpose/keypoints/detector.h: one object's pose in a colour frame with the keypoint network
// (network.h), PVNet's pipeline (seed 001 Sec. 3.2) in two passes for 2 CPU cores:
//  1. coarse: the network on the whole frame downscaled by coarse_scale (640 x 480 -> 160 x 120,
//     sides rounded up to a multiple of 8); its segmentation's largest blob is the object;
//  2. crop: a square window around the blob (crop_pad times its longer side) resampled to the
//     network's crop_size; the network again, for the mask and the vectors (Eq. 1); then
//     refine_passes times a window re-centred on that crop's mask (refine_pad times its side);
//  3. RANSAC voting (Eq. 2-3) in the crop's output grid, whose intrinsics are the camera's
//     shifted and scaled (crop.h: exact); the votes mapped back to the frame (mean by the window,
//     covariance / s^2) for the uncertainty PnP (Eq. 4) with the camera's intrinsics;
//  4. the mask check (Eq. 5) of the pose against the crop's mask, in the same grid.
// raw_score = the mask check's overlap |M_S n M_P| / |M_S| times the mean over keypoints of the
// fraction of counting pixels that are inliers of the chosen hypotheses, both in [0, 1].
// score = P(ADD(-S) < 0.1 d), a logistic model over KeypointScoreFeatures whose coefficients
// the weights file carries (KeypointNetwork::score_calibration, fitted by `pickpose calibrate
// keypoints` on simulated frames with ground truth); weights without one give score = raw_score,
// which ranks but is no probability (CONVENTIONS.md asks for one: docs/keypoints.md).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/keypoints/crop.h"
#include "pickpose/keypoints/mask_check.h"
#include "pickpose/keypoints/network.h"
#include "pickpose/keypoints/pnp.h"
#include "pickpose/keypoints/voting.h"

namespace pickpose {

struct KeypointDetectorOptions {
  double coarse_scale = 0.25;        // downscale of the coarse pass
  double crop_pad = 1.5;             // crop side / the coarse blob's longer side
  int refine_passes = 1;             // crops re-centred on the previous crop's mask (0: none)
  double refine_pad = 1.4;           // their side / the mask's longer side (training crops: 1.1-1.7)
  double foreground_threshold = 0.5; // P(object) above which an output pixel is the object
  int min_coarse_pixels = 3;         // smallest coarse blob (output pixels at 1/8 of the frame)
  int min_crop_pixels = 30;          // smallest crop mask (output pixels)
  VotingOptions voting;
  PnpOptions pnp;
  MaskCheckOptions mask_check;

  template <class V> void Visit(V& v) {
    v("coarse_scale", coarse_scale, "1", "downscale of the whole frame for the coarse segmentation");
    v("crop_pad", crop_pad, "1", "crop side over the coarse blob's longer side");
    v("refine_passes", refine_passes, "count", "crops re-centred on the previous crop's mask");
    v("refine_pad", refine_pad, "1", "re-centred crop side over the mask's longer side");
    v("foreground_threshold", foreground_threshold, "1", "an output pixel is the object when P(object) exceeds this");
    v("min_coarse_pixels", min_coarse_pixels, "pixels", "smallest coarse blob that is searched");
    v("min_crop_pixels", min_crop_pixels, "pixels", "smallest mask in the crop that is voted on");
  }
  std::string Check() const;
};

struct KeypointDetection {
  bool found = false;
  std::string reason;                           // why not found
  Pose camera_from_object = Pose::Identity();   // metres
  double score = 0;                             // [0, 1]: P(ADD(-S) < 0.1 d) when the weights are calibrated, else raw_score
  double raw_score = 0;                         // mask overlap x inlier_fraction, [0, 1]
  double inlier_fraction = 0;                   // mean over keypoints, [0, 1]
  MaskCheckResult mask_check;
  CropWindow coarse_window, crop_window;        // input windows of both passes
  Intrinsics crop_intrinsics;                   // of the crop's output grid
  ImageU8 crop_mask;                            // the crop's largest blob (output grid)
  std::vector<KeypointVote> votes;              // output-grid pixels
  int coarse_blob_pixels = 0;                   // the coarse blob's size (output pixels)
  double coarse_max_probability = 0;            // the coarse pass's highest P(object)
  double coarse_seconds = 0, crop_seconds = 0, pose_seconds = 0;
};

// Features of a found detection for the score calibration, in this order: 1 (intercept), the
// mask check's overlap and IoU, the inlier fraction, the coarse pass's highest P(object).
constexpr int kKeypointScoreFeatures = 5;
std::array<double, kKeypointScoreFeatures> KeypointScoreFeatures(const KeypointDetection& detection);
const char* KeypointScoreFeatureName(int index);

// The object of `network` in `rgb` (3 channels) seen by a camera with `intrinsics` (the image's
// size); `mesh` is the object's model (metres) for the mask check. Throws Error for bad input.
KeypointDetection DetectWithKeypoints(const KeypointNetwork& network, const ImageU8& rgb, const Intrinsics& intrinsics,
                                      const Mesh& mesh, const KeypointDetectorOptions& options = {});

// The solid silhouette (mask_check.h RenderSilhouette) in a window's intrinsics, whose principal
// point may lie far outside the window (a crop's): rendered on a canvas that starts at the
// window's pixel (0, 0) and reaches the principal point, then cut to the window.
ImageU8 RenderSilhouetteInWindow(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& window);

// Votes made in a window's grid as full-frame votes: mean = FromWindow(grid, mean), covariance
// / scale^2 (invalid votes unchanged).
std::vector<KeypointVote> VotesInFrame(std::vector<KeypointVote> votes, const CropWindow& grid);

// The fraction of inliers of a vote: weight / (hypotheses * counting pixels), in [0, 1].
double InlierFraction(const KeypointVote& vote, int foreground_pixels, const VotingOptions& voting);

}  // namespace pickpose
