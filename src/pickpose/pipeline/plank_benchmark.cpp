#include "pickpose/pipeline/plank_benchmark.h"

#include <filesystem>
#include <fstream>
#include <set>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/eval/evaluate.h"
#include "pickpose/io/bop.h"
#include "pickpose/learn/autoencoder.h"
#include "pickpose/pipeline/dataset_detection.h"
#include "pickpose/sim/generator.h"

namespace pickpose {
namespace fs = std::filesystem;
namespace {

const std::set<std::string> kRows = {"ppf", "cppf", "lpi", "lpppf", "lpppf_geometry_only", "lpi_icp_only"};

// The detect method and the settings of a Table 2 row (the ablations change the defaults).
DetectorConfig RowConfig(const std::string& name, const PlankBenchmarkOptions& o, const std::string& weights) {
  const std::string method = name == "lpppf_geometry_only" ? "lpppf" : name == "lpi_icp_only" ? "lpi" : name;
  DetectorConfig c = LoadDetectorConfig(o.config, method, o.threads);
  if (method == "lpppf" || method == "lpi") c.weights = weights;
  if (name == "lpppf_geometry_only") {  // every model point a candidate: codes gate nothing
    c.lpppf_match.candidate_fraction = 1.0;
    c.lpppf_match.max_code_distance = 2.0;
  }
  if (name == "lpi_icp_only") c.outline.detections = 0;  // the paper's LPI: ICP only
  return c;
}

int CodeDimOf(const std::string& weights) { return PatchAutoencoder::Load(weights).options().code_dim; }

nlohmann::json PilesStamp(const PlankBenchmarkOptions& o) {
  return {{"scenes", o.scenes}, {"seed", o.seed}, {"planks", o.planks}, {"textures", o.textures_dir},
          {"model_texture", o.model_texture}, {"views", 1}};
}

// The piles: generated once per option set and reused (the stamp says what made them).
std::string Piles(const PlankBenchmarkOptions& o, const BenchmarkLog& log) {
  const std::string dir = (fs::path(o.work_dir) / ("piles_s" + std::to_string(o.seed) + "_n" + std::to_string(o.scenes))).string();
  const fs::path stamp = fs::path(dir) / "bench_planks_piles.json";
  std::error_code ec;
  if (fs::is_regular_file(stamp, ec)) {
    std::ifstream in(stamp);
    const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (!j.is_discarded() && j == PilesStamp(o)) return dir;
  }
  DatasetOptions d;
  d.out_dir = dir;
  d.scenes = o.scenes;
  d.seed = o.seed;
  d.views = 1;
  PlankSceneOptions p;
  p.planks = o.planks;
  p.textures_dir = o.textures_dir;
  p.model_texture = o.model_texture;
  RequireValid(d, "bench planks");
  RequireValid(p, "bench planks");
  GeneratePlankDataset(d, p, PhysicsOptions{}, [&](int done, int total) {
    if (log) log("piles: " + std::to_string(done) + " / " + std::to_string(total));
  });
  std::ofstream out(stamp);
  out << PilesStamp(o).dump(2) << "\n";
  Require(static_cast<bool>(out), stamp.string(), ": write failed");
  return dir;
}

PlankBenchmarkRow RunRow(const std::string& name, const DetectorConfig& c, const BopDataset& dataset,
                         const PlankBenchmarkOptions& o, const BenchmarkLog& log) {
  PlankBenchmarkRow row;
  row.name = name;
  row.method = c.method;
  if (c.method == "lpppf" || c.method == "lpi") {
    row.weights = c.weights.empty() ? DefaultPatchWeightsPath() : c.weights;
    row.code_dim = CodeDimOf(row.weights);
  }
  // One cache per row: the LPPPF databases of two encoders would replace each other's.
  const std::string cache = (fs::path(o.work_dir) / ("cache_" + name)).string();
  const ObjectDetectors set(dataset.models(), {}, c, cache);
  const DatasetDetection run = DetectDataset(set, dataset, {}, [&](int done, int total) {
    if (log) log(name + ": " + std::to_string(done) + " / " + std::to_string(total) + " images");
  });
  row.results = (fs::path(o.work_dir) / (name + ".csv")).string();
  WriteResultsCsv(row.results, run.estimates);
  const EvalReport scores = Evaluate(dataset, run.estimates, {}, EvalOptions{});
  row.images = run.images;
  row.recognition_rate = scores.overall.pick_rate;
  row.add_recall = scores.overall.add_recall;
  row.mean_time_s = run.MeanSeconds();
  row.stages = run.MeanStages();
  return row;
}

nlohmann::json RowJson(const PlankBenchmarkRow& r) {
  const PpfStats& s = r.stages.ppf;
  nlohmann::json j = {{"recognition_rate", r.recognition_rate}, {"mean_time_s", r.mean_time_s},
                      {"add_recall", r.add_recall}, {"images", r.images}, {"method", r.method},
                      {"results", r.results}};
  if (!r.weights.empty()) {
    j["weights"] = r.weights;
    j["code_dim"] = r.code_dim;
  }
  // Per image, summed over the objects of the image (one board model: one detector).
  j["stages_s"] = {{"preprocess", s.preprocess}, {"describe", s.describe}, {"voting", s.voting},
                   {"clustering", s.clustering}, {"verification", s.verification}, {"refinement", s.refinement},
                   {"outline", r.stages.outline}, {"detectors", r.stages.seconds}};
  return j;
}

}  // namespace

std::string PlankBenchmarkOptions::Check() const {
  if (scenes < 1 || scenes > 10000) return "scenes must be in [1, 10000] (got " + std::to_string(scenes) + ")";
  if (seed < 0) return "seed must be >= 0";
  if (planks < 1 || planks > 200) return "planks must be in [1, 200] (got " + std::to_string(planks) + ")";
  if (methods.empty() && code_dims.empty()) return "nothing to run: no methods and no code sizes";
  for (const std::string& m : methods)
    if (!kRows.count(m))
      return "unknown method '" + m + "' (ppf, cppf, lpi, lpppf, lpppf_geometry_only, lpi_icp_only)";
  for (int d : code_dims)
    if (d < 1 || d > 1024) return "code size must be in [1, 1024] (got " + std::to_string(d) + ")";
  if (work_dir.empty()) return "the work folder (--out) is empty";
  if (threads < 0) return "threads must be >= 0";
  return "";
}

std::string CodeDimWeightsPath(const std::string& weights_dir, int code_dim) {
  const fs::path dir = weights_dir.empty() ? fs::path(DefaultPatchWeightsPath()).parent_path() : fs::path(weights_dir);
  const fs::path file = dir / ("patch_autoencoder_code" + std::to_string(code_dim) + ".pae");
  std::error_code ec;
  if (fs::is_regular_file(file, ec)) return file.string();
  const std::string shipped = DefaultPatchWeightsPath();
  if (weights_dir.empty() && fs::is_regular_file(shipped, ec) && CodeDimOf(shipped) == code_dim) return shipped;
  Fail("code size ", code_dim, ": no encoder ", file.string(), " (make it with `pickpose train patches --code-dim ",
       code_dim, " --out ", file.string(), "`)");
}

PlankBenchmarkReport RunPlankBenchmark(const PlankBenchmarkOptions& options, const BenchmarkLog& log) {
  RequireValid(options, "bench planks");
  for (const std::string& m : options.methods)
    Require(HasDepthMethod(m == "lpppf_geometry_only" ? "lpppf" : m == "lpi_icp_only" ? "lpi" : m), "bench planks: method ",
            m, " needs libtorch (the learn module), which this build lacks");
  // Every file is found before the piles are made.
  std::vector<std::string> code_weights;
  for (int d : options.code_dims) code_weights.push_back(CodeDimWeightsPath(options.weights_dir, d));
  for (std::size_t i = 0; i < code_weights.size(); ++i)
    Require(CodeDimOf(code_weights[i]) == options.code_dims[i], code_weights[i], ": its code size is ",
            CodeDimOf(code_weights[i]), ", not ", options.code_dims[i]);
  std::vector<DetectorConfig> configs;
  for (const std::string& m : options.methods) configs.push_back(RowConfig(m, options, options.weights));

  fs::create_directories(options.work_dir);
  PlankBenchmarkReport report;
  report.options = options;
  report.dataset = Piles(options, log);
  const BopDataset dataset = BopDataset::Open(report.dataset);
  report.images = static_cast<int>(dataset.images().size());
  for (std::size_t i = 0; i < options.methods.size(); ++i)
    report.methods.push_back(RunRow(options.methods[i], configs[i], dataset, options, log));
  for (std::size_t i = 0; i < options.code_dims.size(); ++i) {
    const std::string name = "code_dim_" + std::to_string(options.code_dims[i]);
    // The lpppf row with the same encoder is the same run.
    const PlankBenchmarkRow* same = nullptr;
    for (const PlankBenchmarkRow& r : report.methods) {
      std::error_code ec;
      if (r.name == "lpppf" && fs::equivalent(r.weights, code_weights[i], ec)) same = &r;
    }
    PlankBenchmarkRow row = same ? *same : RunRow(name, RowConfig("lpppf", options, code_weights[i]), dataset, options, log);
    row.name = name;
    report.code_dims.push_back(row);
  }
  return report;
}

nlohmann::json PlankBenchmarkJson(const PlankBenchmarkReport& report) {
  const PlankBenchmarkOptions& o = report.options;
  nlohmann::json methods = nlohmann::json::object(), codes = nlohmann::json::object();
  for (const PlankBenchmarkRow& r : report.methods) methods[r.name] = RowJson(r);
  for (const PlankBenchmarkRow& r : report.code_dims) codes[std::to_string(r.code_dim)] = RowJson(r);
  return {{"scenes", o.scenes}, {"seed", o.seed}, {"planks", o.planks}, {"images", report.images},
          {"textures", o.textures_dir}, {"model_texture", o.model_texture}, {"threads", o.threads},
          {"dataset", report.dataset}, {"size_jitter_m", PlankOptions{}.size_jitter},
          {"criterion", "the image's best estimate within 3 mm and 2 degrees of a board (symmetry-aware)"},
          {"methods", methods}, {"code_dims", codes}};
}

}  // namespace pickpose
