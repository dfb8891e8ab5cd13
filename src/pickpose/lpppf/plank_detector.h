// pickpose/lpppf/plank_detector.h: the whole LPPPF plank recogniser behind one call, with the
// defaults measured in docs/planks.md, for `detect --method lpppf` and the pick trials.
//
// Plank paper sections 4.1-4.2: the top region of the pile (near-planar region growing, the
// board's sides kept), scene patches encoded once per frame, LPPPF matching (Eq. 6-7) through
// the PPF voting engine (Eq. 8-9), pose clustering, ICP, then the outline refinement
// (outline.h) of the best detections, which fixes the slide along the board that ICP leaves.
// With method "lpi" the matching and voting are replaced by Table 2's LPI baseline (lpi.h:
// patch-code correspondences and RANSAC); front end, verification, ICP and outline stay.
#pragma once

#include <memory>
#include <vector>

#include "pickpose/learn/autoencoder.h"
#include "pickpose/learn/patch.h"
#include "pickpose/lpppf/appearance.h"
#include "pickpose/lpppf/lpi.h"
#include "pickpose/lpppf/lpppf.h"
#include "pickpose/lpppf/outline.h"
#include "pickpose/ppf/detector.h"

namespace pickpose {

struct PlankDetectorConfig {
  std::string method = "lpppf"; // lpppf, or lpi: Table 2's baseline, codes + RANSAC instead of pair voting (lpi.h)
  PpfModelOptions model;        // config section ppf_model
  PpfOptions detect;            // ppf
  LpppfMatchOptions match;      // lpppf_match
  OutlineRefineOptions outline; // lpppf_outline
  LpiOptions lpi;               // lpi (method lpi only)
  AppearanceOptions appearance; // lpppf_appearance (off by default: appearance.h)
};

// The measured LPPPF defaults (docs/planks.md): the board sampled at 2.5 % of its diameter (a
// 600 mm board: 15 mm), scene voxel 2.5 %, every second reference point, the top near-planar
// region with its 25 mm surroundings (the next two regions down when it gives no board);
// threads = 1.
PlankDetectorConfig DefaultPlankDetectorConfig();

// The patch options recorded in the weights' metadata ("patch"), else the defaults. Throws
// Error naming the weights for malformed metadata.
PatchOptions PatchOptionsOf(const PatchAutoencoder& encoder, const std::string& weights_name);

class PlankDetector {
 public:
  // `board`: the textured model in metres (its scan); `symmetries`: its discrete symmetries
  // (object_from_object) for pose clustering, as dataset mode reads them from models_info.json.
  // Throws Error for invalid options, an unknown method or a board without texture.
  PlankDetector(const Mesh& board, std::shared_ptr<const PatchAutoencoder> encoder, const PatchOptions& patch,
                const PlankDetectorConfig& config, std::vector<Pose> symmetries = {});
  // The same with a database built or loaded before (a cache; LpppfModel::Load), and the
  // model's discrete symmetries (object_from_object) for pose clustering.
  PlankDetector(const Mesh& board, std::shared_ptr<const LpppfModel> model, std::shared_ptr<const PatchAutoencoder> encoder,
                const PlankDetectorConfig& config, std::vector<Pose> symmetries = {});
  // Detections best first. Region by region from the top (config.detect.segment_regions of
  // them, while a region gives nothing): the PPF engine's detections, the best
  // config.outline.detections outline-refined, then, with config.appearance.enabled, the best
  // config.appearance.detections refined by their appearance, those under min_ncc dropped and
  // the rest ranked by NCC, which becomes their `confidence` (the ranking value that results
  // and the choice between models use; the NCC also goes to `appearance` when given). A region
  // whose best board has less along evidence than config.outline.min_along_evidence (the
  // outline cannot place it along its length: both ends hidden or continued) counts as giving
  // nothing; the first such region's detections are returned when no region gives a board. `cloud`: the frame's back-projection
  // (CloudFromDepth with colour) when the caller has it.
  std::vector<Detection> Detect(const RgbdFrame& frame, PpfStats* stats = nullptr, double* outline_seconds = nullptr,
                                const PointCloud* cloud = nullptr, std::vector<double>* appearance = nullptr) const;
  const PpfModel& geometry() const { return detector_->model(); }
  const PlankDetectorConfig& config() const { return config_; }

 private:
  Mesh board_;
  PlankDetectorConfig config_;
  std::unique_ptr<PpfDetector> detector_;
  AppearanceModel appearance_;  // with config.appearance.enabled
};

}  // namespace pickpose
