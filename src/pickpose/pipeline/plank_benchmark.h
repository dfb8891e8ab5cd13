// pickpose/pipeline/plank_benchmark.h: the plank paper's Table 2 and Figure 16 on simulated piles
// (`pickpose bench planks`).
//
// One set of piles (sim/generator.h, `sim planks --views 1`: the simulator's default plank size
// jitter, +-3 mm per dimension) goes through every method (pipeline/dataset_detection.h) and
// eval (eval/evaluate.h). Table 2's row per method: the recognition rate of the plank chosen for
// grasping (the image's best estimate within 3 mm and 2 degrees of a board, symmetry-aware:
// eval's pick_rate) and the mean wall time per recognition (per image) with its stages.
// Figure 16: LPPPF with encoders of code size 16 / 32 / 64 / 128 (weights files
// patch_autoencoder_code<N>.pae, made by `pickpose train patches --code-dim N`).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pickpose/pipeline/object_detectors.h"

namespace pickpose {

struct PlankBenchmarkOptions {
  int scenes = 30;            // piles (one view each)
  int seed = 11;              // pile i uses Rng::ForItem(seed, i)
  int planks = 10;            // boards per pile
  std::string textures_dir;   // board photos (sim planks --textures); empty: procedural wood
  std::string model_texture;  // the model's board photo (sim planks --model-texture)
  // Table 2's rows: ppf, cppf, lpi, lpppf, and the ablations lpppf_geometry_only (the code gate
  // off: the same pipeline on geometry alone) and lpi_icp_only (LPI without the outline step,
  // the paper's LPI).
  std::vector<std::string> methods = {"ppf", "cppf", "lpi", "lpppf"};
  std::vector<int> code_dims = {16, 32, 64, 128};  // Figure 16 (empty: skipped)
  std::string weights;      // lpppf / lpi rows ("" = the shipped encoder)
  std::string weights_dir;  // patch_autoencoder_code<N>.pae ("" = data/weights beside the sources)
  std::string work_dir;     // piles, result CSVs and database caches are kept here (created)
  std::string config;       // config file applied to every method (detect's sections), or ""
  int threads = 0;          // detection threads (0 = all cores)
  std::string Check() const;
};

struct PlankBenchmarkRow {
  std::string name;     // "lpppf", "ppf", ... or "code_dim_16"
  std::string method;   // the detect method it runs
  std::string weights;  // encoder file (lpppf / lpi rows), else ""
  int code_dim = 0;     // the encoder's code size (lpppf / lpi rows), else 0
  int images = 0;
  double recognition_rate = 0;  // eval's pick_rate (3 mm / 2 deg)
  double add_recall = 0;        // ADD(-S) < 0.1 d over every board of every pile
  double mean_time_s = 0;       // per recognition (image): ObjectDetectors::Detect + interpretation
  ObjectDetectStats stages;     // mean per image; stages.ppf.describe is the encoder's time
  std::string results;          // the BOP result CSV kept in work_dir
};

struct PlankBenchmarkReport {
  PlankBenchmarkOptions options;
  std::string dataset;  // the piles' BOP folder
  int images = 0;
  std::vector<PlankBenchmarkRow> methods;    // Table 2, in options.methods order
  std::vector<PlankBenchmarkRow> code_dims;  // Figure 16, in options.code_dims order
};

// Where the encoder of code size `code_dim` is looked up: weights_dir (or data/weights)
// /patch_autoencoder_code<N>.pae, else the shipped encoder when its code size is N. Throws Error
// naming the file and the command that makes it when neither exists.
std::string CodeDimWeightsPath(const std::string& weights_dir, int code_dim);

// Called with a line of progress ("piles: 3 / 30", "lpppf: 12 / 30 images").
using BenchmarkLog = std::function<void(const std::string& line)>;

// Generates the piles (kept in work_dir, reused when the same options made them), runs the
// rows, scores them. Throws Error for invalid options or missing weights (before any work).
PlankBenchmarkReport RunPlankBenchmark(const PlankBenchmarkOptions& options, const BenchmarkLog& log = {});

// The report as the JSON: {"methods": {"lpppf": {"recognition_rate", "mean_time_s",
// "stages_s", ...}, ...}, "code_dims": {"16": {...}, ...}, "scenes", "seed", ...}.
nlohmann::json PlankBenchmarkJson(const PlankBenchmarkReport& report);

}  // namespace pickpose
