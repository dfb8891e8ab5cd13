// pickpose/pipeline/object_detectors.h: the depth methods over a BOP models folder, as the CLI's
// dataset mode and the server run them.
//
//   DetectorConfig c = LoadDetectorConfig(config_file, "ppf");       // defaults + config sections
//   ObjectDetectors set(ReadBopModels(dir), {1, 5}, c, cache_dir);    // databases built or cached
//   std::vector<ObjectDetections> found = set.Detect(frame);          // every object, best first
//
// Methods: "ppf" (Drost et al. 2010), "cppf" (colour PPF) and, in builds with libtorch, "lpppf"
// (the plank paper's patch codes gating the PPF voting, then the outline refinement) and "lpi"
// (Table 2's baseline: patch-code correspondences, RANSAC, ICP, the outline; lpppf/lpi.h). The
// detectors are built once and only read afterwards: Detect may run from several threads.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "pickpose/io/bop.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/interpretation.h"
#include "pickpose/ppf/model.h"
#if defined(PICKPOSE_PIPELINE_LPPPF)
#include "pickpose/lpppf/appearance.h"
#include "pickpose/lpppf/lpi.h"
#include "pickpose/lpppf/lpppf.h"
#include "pickpose/lpppf/outline.h"
#include "pickpose/lpppf/plank_detector.h"
#endif

namespace pickpose {

// One depth method's settings; config sections: ppf_model, ppf, interpretation (and for lpppf
// lpppf_match, lpppf_outline; for lpi lpi, lpppf_outline).
struct DetectorConfig {
  std::string method = "ppf";  // ppf, cppf, lpppf or lpi
  PpfModelOptions model;
  PpfOptions detect;
  InterpretationOptions interpretation;
#if defined(PICKPOSE_PIPELINE_LPPPF)
  LpppfMatchOptions lpppf_match;
  OutlineRefineOptions outline;  // its `detections` best detections get the outline refinement
  LpiOptions lpi;
  AppearanceOptions appearance;  // off by default (lpppf/appearance.h)
#endif
  std::string weights;  // lpppf, lpi: the patch autoencoder ("" = the shipped one)
};

// Whether this build has the method (lpppf and lpi need libtorch).
bool HasDepthMethod(const std::string& method);
// The method's defaults (lpppf, lpi: the measured plank defaults, lpppf/plank_detector.h), then the
// sections of `config_path` when not empty. threads >= 0 replaces the default thread count
// before the config is applied (a config's ppf.threads wins over it; the CLI passes 0, every
// core). Throws Error for an unknown method, a malformed file or invalid options, naming the
// file and section.
DetectorConfig LoadDetectorConfig(const std::string& config_path, const std::string& method, int threads = -1);
#if defined(PICKPOSE_PIPELINE_LPPPF)
// The plank recogniser's configuration (lpppf/plank_detector.h) of an lpppf or lpi config.
PlankDetectorConfig PlankConfigOf(const DetectorConfig& config);
#endif

// The shipped patch autoencoder: data/weights/patch_autoencoder.pae beside the sources.
std::string DefaultPatchWeightsPath();

// A PPF / CPPF database from a mesh (surface-sampled) or a bare cloud (.pcd, or a PLY without
// faces), coordinates multiplied by `scale`. Refuses a model larger than 5 m (a file in mm read
// as metres).
PpfModel BuildPpfModel(const std::string& path, double scale, const PpfModelOptions& options);
// The database in `cache_file` when it was built with the same options, else built and saved
// there (a stale, foreign or corrupt cache file is rebuilt).
std::shared_ptr<PpfModel> CachedPpfModel(const std::string& source, double scale, const PpfModelOptions& options,
                                         const std::string& cache_file);

// Where one object's detection spent its time (PpfDetector's stages; for lpppf / lpi also the
// outline refinement), as `detect`'s one-frame JSON and `bench planks` report them.
struct ObjectDetectStats {
  PpfStats ppf;
  double outline = 0;  // s: lpppf / lpi outline refinement (0 for ppf / cppf)
  double seconds = 0;  // s: this object's whole detection, wall
};

// Every selected object's detector; built once, then shared read-only.
class ObjectDetectors {
 public:
  // obj_ids empty: every object of models_info.json. Databases of ppf / cppf are cached in
  // cache_dir (created) as obj_%06d_<method>.ppf; lpppf encodes the textured meshes at start.
  // The objects of a frame run in parallel, one per worker (config.detect.threads workers, 0 =
  // all cores), each detector serial; results do not depend on the worker count.
  ObjectDetectors(const BopModels& models, const std::vector<int>& obj_ids, const DetectorConfig& config,
                  const std::string& cache_dir);
  ~ObjectDetectors();
  ObjectDetectors(const ObjectDetectors&) = delete;
  ObjectDetectors& operator=(const ObjectDetectors&) = delete;

  // Detections of each object whose max_estimates entry is not 0 (-1 or an empty vector: no
  // limit; entries follow ids()), best first, in ids() order. Throws Error for an invalid frame.
  // `stats`, when given, gets each object's stages in ids() order (zeros for objects skipped).
  std::vector<ObjectDetections> Detect(const RgbdFrame& frame, const std::vector<int>& max_estimates = {},
                                       std::vector<ObjectDetectStats>* stats = nullptr) const;
  // The cross-object interpretation of Detect's result (ppf/interpretation.h: a detection fitted
  // onto a larger surface of another object is dropped); returns how many were dropped.
  int Interpret(std::vector<ObjectDetections>& found, const RgbdFrame& frame) const;

  const std::vector<int>& ids() const { return ids_; }
  const std::string& method() const { return config_.method; }
  const DetectorConfig& config() const { return config_; }
  const std::string& cache_dir() const { return cache_; }
  std::shared_ptr<const PpfModel> model(int obj_id) const;  // throws for ids not loaded

 private:
  struct Impl;
  std::vector<int> ids_;
  std::string cache_;
  DetectorConfig config_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickpose
