#include "pickpose/lpppf/plank_detector.h"

#include <chrono>
#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/parallel.h"
#include "pickpose/geometry/cloud.h"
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
  c.detect.segment_max_tilt = 1.13;         // 65 degrees from up, when the camera's pose is known: not bin walls
  c.detect.segment_max_extent = 1.15;       // a board's face spans one diameter; bin walls more
  c.detect.segment_margin = 0.025;          // with the board's sides
  c.detect.segment_plane_distance = 0.005;  // a board's 20 mm edge ends its face's region
  c.detect.segment_min_width = 0.5;         // not a bin's rim
  c.detect.segment_normal_angle = 0.35;     // 20 degrees: the top board's face, not the pile it lies on
  c.detect.segment_regions = 3;             // the next regions down when the top one gives nothing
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

namespace {

void RequireValidConfig(const PlankDetectorConfig& config) {
  RequireValid(config.model, "ppf_model options");
  RequireValid(config.detect, "ppf options");
  RequireValid(config.match, "lpppf_match options");
  RequireValid(config.outline, "lpppf_outline options");
  RequireValid(config.lpi, "lpi options");
  RequireValid(config.appearance, "lpppf_appearance options");
  Require(config.method == "lpppf" || config.method == "lpi", "PlankDetector: unknown method '", config.method,
          "' (lpppf or lpi)");
}

}  // namespace

PlankDetector::PlankDetector(const Mesh& board, std::shared_ptr<const PatchAutoencoder> encoder,
                             const PatchOptions& patch, const PlankDetectorConfig& config, std::vector<Pose> symmetries)
    : PlankDetector(board,
                    [&] {
                      Require(encoder != nullptr, "PlankDetector: no encoder");
                      RequireValidConfig(config);
                      return std::make_shared<LpppfModel>(LpppfModel::Build(board, config.model, *encoder, patch));
                    }(),
                    encoder, config, std::move(symmetries)) {}

PlankDetector::PlankDetector(const Mesh& board, std::shared_ptr<const LpppfModel> model,
                             std::shared_ptr<const PatchAutoencoder> encoder, const PlankDetectorConfig& config,
                             std::vector<Pose> symmetries)
    : board_(board), config_(config) {
  Require(encoder != nullptr && model != nullptr, "PlankDetector: no encoder or model");
  RequireValidConfig(config);
  if (config.method == "lpi")
    detector_ = MakeLpiDetector(model, encoder, config.lpi, config.detect, std::move(symmetries));
  else
    detector_ = std::make_unique<PpfDetector>(model->geometry(), std::make_unique<LpppfMatcher>(model, encoder, config.match),
                                              config.detect, std::move(symmetries));
  if (config.appearance.enabled) appearance_ = MakeAppearanceModel(board, config.appearance.sample_spacing);
}

std::vector<Detection> PlankDetector::Detect(const RgbdFrame& frame, PpfStats* stats, double* outline_seconds,
                                             const PointCloud* cloud, std::vector<double>* appearance) const {
  const std::string why = frame.Check();
  Require(why.empty(), "LPPPF detection: invalid frame: ", why);
  PointCloud own;
  if (cloud == nullptr) {
    own = CloudFromDepth(frame.depth, frame.intrinsics, frame.color.Empty() ? nullptr : &frame.color);
    cloud = &own;
  }
  const bool check = config_.appearance.enabled;
  Require(!check || !frame.color.Empty(), "LPPPF appearance check: the frame has no colour image");
  const ImageF grey = check ? GreyImage(frame.color) : ImageF();
  double seconds = 0;
  std::vector<double> ncc;
  // The first region whose best board the outline could not fix along its length (too little
  // along evidence, outline.h): kept aside, with its NCCs, while the next regions down are tried,
  // and returned only when none of them gives a board.
  std::vector<Detection> held_back;
  std::vector<double> held_back_ncc;
  // Each region's detections: the outline, then the appearance check; an empty result sends the
  // engine to the next region down.
  const auto region_step = [&](std::vector<Detection>& dets) {
    const auto t0 = std::chrono::steady_clock::now();
    OutlineRefineOptions outline = config_.outline;
    outline.threads = detector_->options().threads;  // the detector's thread policy
    std::vector<double> evidence(dets.size(), -1.0);  // each detection's along evidence (-1: not refined)
    for (int d = 0; d < std::min<int>(outline.detections, static_cast<int>(dets.size())); ++d) {
      const OutlineFit fit = RefineOutline(board_, dets[d].camera_from_object, frame.depth, frame.intrinsics, outline);
      dets[d].camera_from_object = fit.camera_from_object;
      evidence[d] = fit.along_evidence;
    }
    ncc.assign(dets.size(), 0.0);
    if (check) {
      // The print decides: refined in the plane, checked, ranked by NCC (appearance.h). The
      // detections are independent: one per worker, each to its own slot.
      const int n = std::min<int>(config_.appearance.detections, static_cast<int>(dets.size()));
      std::vector<AppearanceFit> fits(n);
      const int workers = WorkerCount(detector_->options().threads, static_cast<std::size_t>(n));
      RunWorkers(workers, [&](int t) {
        for (int d = t; d < n; d += workers)
          fits[d] = RefineAppearance(appearance_, dets[d].camera_from_object, grey, frame.depth, frame.intrinsics,
                                     config_.appearance);
      });
      std::vector<std::pair<double, int>> kept;  // NCC, index
      for (int d = 0; d < n; ++d)
        if (fits[d].ncc >= config_.appearance.min_ncc) kept.emplace_back(fits[d].ncc, d);
      std::stable_sort(kept.begin(), kept.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
      std::vector<Detection> ranked;
      std::vector<double> ranked_evidence;
      ncc.clear();
      for (const auto& [value, d] : kept) {
        Detection det = dets[d];
        det.camera_from_object = fits[d].camera_from_object;
        det.confidence = value;  // the ranking value (written as the result's score)
        ncc.push_back(value);
        ranked.push_back(std::move(det));
        ranked_evidence.push_back(evidence[d]);
      }
      dets = std::move(ranked);
      evidence = std::move(ranked_evidence);
    }
    // The best board cannot be placed along its length: the next region down first.
    const double min_evidence = config_.outline.min_along_evidence;
    if (min_evidence > 0 && !dets.empty() && evidence[0] >= 0 && evidence[0] < min_evidence) {
      if (held_back.empty()) {
        held_back = std::move(dets);
        held_back_ncc = ncc;
      }
      dets.clear();
      ncc.clear();
    }
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  PpfStats total;
  std::vector<Detection> dets =
      detector_->Detect(*cloud, &frame.intrinsics, &total, region_step, frame.up ? &*frame.up : nullptr);
  if (dets.empty() && !held_back.empty()) {
    dets = std::move(held_back);
    ncc = std::move(held_back_ncc);
  }
  if (stats) *stats = total;
  if (outline_seconds) *outline_seconds = seconds;
  if (appearance) *appearance = ncc;
  return dets;
}

}  // namespace pickpose
