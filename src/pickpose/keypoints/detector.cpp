// pickpose/keypoints/detector.cpp: the two-pass keypoint pipeline (detector.h).
#include "pickpose/keypoints/detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/logistic.h"
#include "pickpose/core/options.h"

namespace pickpose {
namespace {
using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

ImageU8 Threshold(const ImageF& p, double t) {
  ImageU8 m(p.width, p.height, 1);
  for (std::size_t i = 0; i < p.data.size(); ++i) m.data[i] = p.data[i] > t ? 255 : 0;
  return m;
}
}  // namespace

ImageU8 RenderSilhouetteInWindow(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& window) {
  // A canvas from the window's pixel (0, 0) large enough that the principal point passes
  // Intrinsics::Check (within [-0.5, 1.5] of the canvas), then its top-left window-sized part.
  Intrinsics canvas = window;
  const auto side = [](double c, int n) {
    return std::max(n, static_cast<int>(std::ceil(std::max(-2 * c, c / 1.5))) + 2);
  };
  canvas.width = side(window.cx, window.width);
  canvas.height = side(window.cy, window.height);
  Require(static_cast<double>(canvas.width) * canvas.height < 2e8, "RenderSilhouetteInWindow: the window's principal point (",
          window.cx, ", ", window.cy, ") is too far outside it");
  const ImageU8 big = RenderSilhouette(mesh, camera_from_object, canvas);
  if (canvas.width == window.width && canvas.height == window.height) return big;
  ImageU8 out(window.width, window.height, 1);
  for (int v = 0; v < window.height; ++v)
    for (int u = 0; u < window.width; ++u) out.At(u, v) = big.At(u, v);
  return out;
}

std::vector<KeypointVote> VotesInFrame(std::vector<KeypointVote> votes, const CropWindow& grid) {
  for (KeypointVote& v : votes) {
    if (!v.Valid()) continue;
    v.mean = FromWindow(grid, v.mean);
    v.covariance /= grid.scale * grid.scale;
  }
  return votes;
}

std::string KeypointDetectorOptions::Check() const {
  if (!(coarse_scale > 0 && coarse_scale <= 1)) return "coarse_scale must be in (0, 1]";
  if (!(crop_pad >= 1 && crop_pad < 5)) return "crop_pad must be in [1, 5)";
  if (!(foreground_threshold > 0 && foreground_threshold < 1)) return "foreground_threshold must be in (0, 1)";
  if (refine_passes < 0 || refine_passes > 4) return "refine_passes must be in [0, 4]";
  if (!(refine_pad >= 1 && refine_pad < 5)) return "refine_pad must be in [1, 5)";
  if (min_coarse_pixels < 1 || min_crop_pixels < 2) return "min_coarse_pixels >= 1 and min_crop_pixels >= 2";
  for (const std::string& p : {voting.Check(), pnp.Check(), mask_check.Check()})
    if (!p.empty()) return p;
  return "";
}

double InlierFraction(const KeypointVote& vote, int foreground_pixels, const VotingOptions& voting) {
  if (!vote.Valid()) return 0;
  const int counting = voting.max_inlier_pixels > 0 ? std::min(foreground_pixels, voting.max_inlier_pixels) : foreground_pixels;
  return std::clamp(vote.weight / (static_cast<double>(vote.hypotheses) * std::max(counting, 1)), 0.0, 1.0);
}

std::array<double, kKeypointScoreFeatures> KeypointScoreFeatures(const KeypointDetection& d) {
  return {1.0, d.mask_check.overlap, d.mask_check.iou, d.inlier_fraction, d.coarse_max_probability};
}

const char* KeypointScoreFeatureName(int index) {
  static const char* const names[kKeypointScoreFeatures] = {"intercept", "overlap", "iou", "inlier_fraction",
                                                            "coarse_probability"};
  Require(index >= 0 && index < kKeypointScoreFeatures, "keypoint score feature index ", index, " out of range");
  return names[index];
}

KeypointDetection DetectWithKeypoints(const KeypointNetwork& net, const ImageU8& rgb, const Intrinsics& intrinsics,
                                      const Mesh& mesh, const KeypointDetectorOptions& options) {
  RequireValid(options, "keypoint detector options");
  Require(rgb.channels == 3 && rgb.width == intrinsics.width && rgb.height == intrinsics.height,
          "keypoint detection: an RGB image of the camera's size is needed (image ", rgb.width, " x ", rgb.height, " x ",
          rgb.channels, ", camera ", intrinsics.width, " x ", intrinsics.height, ")");
  KeypointDetection d;
  // 1. Coarse pass on the downscaled frame.
  auto t0 = Clock::now();
  d.coarse_window = ScaledFrameWindow(rgb.width, rgb.height, options.coarse_scale, 8);
  const KeypointNetOutput coarse =
      net.Predict(SampleWindow(rgb, d.coarse_window), d.coarse_window.width, d.coarse_window.height);
  const Blob blob = LargestBlob(Threshold(coarse.foreground, options.foreground_threshold));
  d.coarse_blob_pixels = blob.pixels;
  d.coarse_max_probability = coarse.foreground.data.empty() ? 0.0 : *std::max_element(coarse.foreground.data.begin(), coarse.foreground.data.end());
  d.coarse_seconds = Since(t0);
  if (blob.pixels < options.min_coarse_pixels) {
    d.reason = "no object in the coarse segmentation";
    return d;
  }
  // The blob's box in full-frame pixels (output pixel j spans 1 / s full pixels around FromWindow(j)).
  const CropWindow grid = HalfWindow(d.coarse_window);
  const Vec2d a = FromWindow(grid, Vec2d(blob.box[0] - 0.5, blob.box[1] - 0.5));
  const Vec2d b = FromWindow(grid, Vec2d(blob.box[0] + blob.box[2] - 0.5, blob.box[1] + blob.box[3] - 0.5));
  // 2. Crop pass.
  t0 = Clock::now();
  const int S = net.options().crop_size;
  d.crop_window = SquareWindowAround({a.x(), a.y(), b.x() - a.x(), b.y() - a.y()}, options.crop_pad, S);
  KeypointNetOutput crop = net.Predict(SampleWindow(rgb, d.crop_window), S, S);
  // 2b. Re-centred crops: around the crop's own mask (sharper than the coarse blob), framed as
  // the training crops are (refine_pad, the middle of their pad range).
  for (int pass = 0; pass < options.refine_passes; ++pass) {
    const Blob m = LargestBlob(Threshold(crop.foreground, options.foreground_threshold));
    if (m.pixels < options.min_crop_pixels) break;
    const CropWindow g = HalfWindow(d.crop_window);
    const Vec2d ma = FromWindow(g, Vec2d(m.box[0] - 0.5, m.box[1] - 0.5));
    const Vec2d mb = FromWindow(g, Vec2d(m.box[0] + m.box[2] - 0.5, m.box[1] + m.box[3] - 0.5));
    d.crop_window = SquareWindowAround({ma.x(), ma.y(), mb.x() - ma.x(), mb.y() - ma.y()}, options.refine_pad, S);
    crop = net.Predict(SampleWindow(rgb, d.crop_window), S, S);
  }
  d.crop_seconds = Since(t0);
  // 3-4. Voting, PnP and the mask check in the crop's output grid.
  t0 = Clock::now();
  d.crop_intrinsics = CropIntrinsics(intrinsics, HalfWindow(d.crop_window));
  d.crop_mask = KeepLargestBlob(Threshold(crop.foreground, options.foreground_threshold));
  const int fg = static_cast<int>(std::count_if(d.crop_mask.data.begin(), d.crop_mask.data.end(), [](std::uint8_t v) { return v != 0; }));
  if (fg < options.min_crop_pixels) {
    d.reason = "the crop's mask has " + std::to_string(fg) + " pixels";
    d.pose_seconds = Since(t0);
    return d;
  }
  // Votes in the crop's grid, then in full-frame pixels for the PnP: a crop's principal point
  // may lie far outside it, which Intrinsics::Check refuses for a camera (mean = FromWindow of
  // the crop mean, covariance / s^2: the same pose as PnP in the crop's intrinsics).
  try {
    d.votes = VoteKeypoints(d.crop_mask, crop.field, options.voting);
    const std::vector<KeypointVote> full = VotesInFrame(d.votes, HalfWindow(d.crop_window));
    d.camera_from_object = SolveUncertaintyPnp(net.keypoints().points, full, intrinsics, options.pnp).camera_from_object;
  } catch (const Error& e) {
    d.reason = std::string("no pose: ") + e.what();
    d.pose_seconds = Since(t0);
    return d;
  }
  double fraction = 0;
  for (const KeypointVote& v : d.votes) fraction += InlierFraction(v, fg, options.voting);
  d.inlier_fraction = d.votes.empty() ? 0 : fraction / static_cast<double>(d.votes.size());
  d.mask_check = CompareMasks(d.crop_mask, RenderSilhouetteInWindow(mesh, d.camera_from_object, d.crop_intrinsics), options.mask_check);
  d.raw_score = std::clamp(d.mask_check.overlap * d.inlier_fraction, 0.0, 1.0);
  const std::vector<double>& calibration = net.score_calibration();
  if (calibration.empty()) {
    d.score = d.raw_score;
  } else {
    const auto f = KeypointScoreFeatures(d);
    d.score = LogisticProbability(calibration, f.data());
  }
  d.found = true;
  d.pose_seconds = Since(t0);
  return d;
}

}  // namespace pickpose
