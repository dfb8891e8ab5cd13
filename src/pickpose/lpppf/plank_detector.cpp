#include "pickpose/lpppf/plank_detector.h"

#include <chrono>
#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/io/config.h"

namespace pickpose {

PlankDetectorConfig DefaultPlankDetectorConfig() {
  PlankDetectorConfig c;
  c.model.tau_d = 0.025;
  c.detect = LpppfDetectorOptions(c.detect);
  c.detect.scene_step = 0.025;
  c.detect.reference_stride = 2;
  c.detect.segment_tolerance = 0.018;       // just above the scene voxel (15 mm), below a board's 20 mm step
  c.detect.segment_min_points = 60;
  c.detect.segment_max_view_angle = 1.05;   // 60 degrees: faces towards the camera, not bin walls
  c.detect.segment_max_extent = 1.15;       // a board's face spans one diameter; bin walls more
  c.detect.segment_margin = 0.025;          // with the board's sides
  c.detect.segment_plane_distance = 0.005;  // a board's 20 mm edge ends its face's region
  c.detect.segment_min_width = 0.5;         // not a bin's rim
  c.detect.segment_normal_angle = 0.35;     // 20 degrees: the top board's face, not the pile it lies on
  return c;
}

PatchOptions PatchOptionsOf(const PatchAutoencoder& encoder, const std::string& weights_name) {
  PatchOptions patch;
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(encoder.metadata());
  } catch (const nlohmann::json::exception& e) {
    Fail(weights_name, ": metadata is not JSON (", e.what(), ")");
  }
  if (meta.is_object() && meta.contains("patch")) ApplyOptions(meta.at("patch"), patch, weights_name + ": metadata: patch");
  return patch;
}

PlankDetector::PlankDetector(const Mesh& board, std::shared_ptr<const PatchAutoencoder> encoder,
                             const PatchOptions& patch, const PlankDetectorConfig& config)
    : board_(board), config_(config) {
  Require(encoder != nullptr, "PlankDetector: no encoder");
  RequireValid(config.model, "ppf_model options");
  RequireValid(config.detect, "ppf options");
  RequireValid(config.match, "lpppf_match options");
  RequireValid(config.outline, "lpppf_outline options");
  RequireValid(config.lpi, "lpi options");
  Require(config.method == "lpppf" || config.method == "lpi", "PlankDetector: unknown method '", config.method,
          "' (lpppf or lpi)");
  auto model = std::make_shared<LpppfModel>(LpppfModel::Build(board, config.model, *encoder, patch));
  if (config.method == "lpi")
    detector_ = MakeLpiDetector(model, encoder, config.lpi, config.detect);
  else
    detector_ = std::make_unique<PpfDetector>(model->geometry(), std::make_unique<LpppfMatcher>(model, encoder, config.match),
                                              config.detect);
}

std::vector<Detection> PlankDetector::Detect(const RgbdFrame& frame, PpfStats* stats, double* outline_seconds) const {
  std::vector<Detection> dets = detector_->Detect(frame, stats);
  const auto t0 = std::chrono::steady_clock::now();
  OutlineRefineOptions outline = config_.outline;
  outline.threads = detector_->options().threads;  // the detector's thread policy
  for (int d = 0; d < std::min<int>(outline.detections, static_cast<int>(dets.size())); ++d)
    dets[d].camera_from_object =
        RefineOutline(board_, dets[d].camera_from_object, frame.depth, frame.intrinsics, outline).camera_from_object;
  if (outline_seconds) *outline_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return dets;
}

}  // namespace pickpose
