// pickpose eval / pickpose refine: score a BOP result file, or refine its poses by ICP.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "command.h"

#if defined(PICKPOSE_HAS_EVAL)
#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/eval/evaluate.h"
#include "pickpose/eval/refine.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/config.h"

namespace pickpose::app {
namespace {

// Applies the section `name` of a config file when the file has it.
template <class Options>
void ApplySection(const nlohmann::json& config, const std::string& path, const char* name, Options& options) {
  if (config.is_object() && config.contains(name)) ApplyOptions(config.at(name), options, path + ": " + name);
}

std::string Fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, value);
  return buffer;
}

void PrintRow(const std::string& name, const ObjectScores& s) {
  char line[256];
  std::snprintf(line, sizeof line, "%-8s %9d %7d %9.4f %9.4f %9.4f %9.4f %10s %10d %6d\n", name.c_str(), s.instances,
                s.images, s.add_recall, s.pick_rate, s.mssd_recall, s.mspd_recall,
                s.mean_time < 0 ? "-" : Fixed(s.mean_time, 4).c_str(), s.estimates, s.false_positives);
  std::cout << line;
}

nlohmann::json ScoresJson(const ObjectScores& s) {
  return {{"add_recall", s.add_recall}, {"pick_rate", s.pick_rate},   {"mssd_recall", s.mssd_recall},
          {"mspd_recall", s.mspd_recall}, {"mean_time_s", s.mean_time}, {"instances", s.instances},
          {"images", s.images}, {"estimates", s.estimates}, {"false_positives", s.false_positives}};
}

struct EvalArgs {
  std::string dataset, results, split = "test", config, instances_out;
  std::vector<int> obj_ids;
};

void RunEval(const EvalArgs& args) {
  EvalOptions options;
  if (!args.config.empty()) ApplySection(ReadConfigFile(args.config), args.config, "eval", options);
  RequireValid(options, args.config.empty() ? "eval options" : args.config + ": eval");
  const BopDataset dataset = BopDataset::Open(args.dataset, args.split);
  const std::vector<PoseEstimate> estimates = ReadResultsCsv(args.results);
  const EvalReport report = Evaluate(dataset, estimates, args.obj_ids, options);

  std::cout << "dataset " << args.dataset << " (" << args.split << "), results " << args.results << ": "
            << estimates.size() << " rows";
  if (report.ignored_estimates > 0)
    std::cout << ", " << report.ignored_estimates << " ignored (image not in the dataset or object not selected)";
  std::cout << "\n";
  std::cout << "object   instances  images  ADD(-S)  3mm/2deg      MSSD      MSPD  time [s]  estimates  false\n";
  for (const auto& [id, s] : report.per_object) PrintRow(std::to_string(id), s);
  PrintRow("all", report.overall);
  std::cout << "image pick rate (each image's best estimate of any object, right object and pose): "
            << Fixed(report.image_pick_rate, 4) << "\n";
  if (!args.instances_out.empty()) {
    std::FILE* out = std::fopen(args.instances_out.c_str(), "w");
    Require(out != nullptr, args.instances_out, ": cannot open for writing");
    std::fprintf(out, "scene_id,im_id,obj_id,gt_index,score,add_mm,adds_mm,mssd_mm,mspd_px,te_mm,re_deg\n");
    for (const InstanceErrors& ie : report.instances)
      std::fprintf(out, "%d,%d,%d,%d,%.6g,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f\n", ie.scene_id, ie.im_id, ie.obj_id,
                   ie.gt_index, ie.score, ie.add * 1000, ie.adds * 1000, ie.mssd * 1000, ie.mspd,
                   ie.picking.translation * 1000, ie.picking.rotation * 180 / M_PI);
    const bool ok = std::fclose(out) == 0;
    Require(ok, args.instances_out, ": write failed");
  }
  nlohmann::json result = ScoresJson(report.overall);
  result["ignored_rows"] = report.ignored_estimates;
  result["image_pick_rate"] = report.image_pick_rate;
  nlohmann::json per_object = nlohmann::json::object();
  for (const auto& [id, s] : report.per_object) per_object[std::to_string(id)] = ScoresJson(s);
  result["per_object"] = per_object;
  std::cout << "RESULT " << result.dump() << std::endl;
}

struct RefineArgs {
  std::string dataset, results, out, split = "test", config;
};

void RunRefine(const RefineArgs& args) {
  IcpOptions icp;
  RefineOptions refine;
  OrganizedNormalOptions normals;
  if (!args.config.empty()) {
    const nlohmann::json config = ReadConfigFile(args.config);
    ApplySection(config, args.config, "icp", icp);
    ApplySection(config, args.config, "refine", refine);
    ApplySection(config, args.config, "organized_normals", normals);
  }
  // --threads 1 asks for the serial paths (the library's parallel paths give identical results).
  if (RequestedThreads() == 1) {
    icp.parallel = false;
    normals.parallel = false;
  }
  BopReadOptions read;  // refinement needs frames and cameras, never ground truth
  read.split = args.split;
  read.ground_truth = false;
  const BopDataset dataset = BopDataset::Open(args.dataset, read);
  const std::vector<PoseEstimate> estimates = ReadResultsCsv(args.results);
  const std::vector<PoseEstimate> refined = RefineEstimates(dataset, estimates, refine, icp, normals);
  WriteResultsCsv(args.out, refined);
  std::cout << "refined " << refined.size() << " poses -> " << args.out << "\n";
}

const RegisterCommand kEval{{
    "eval",
    "score a BOP result CSV: ADD(-S) recall, 3 mm / 2 deg picking rate, MSSD / MSPD recall, time",
    [](CLI::App& sub) {
      auto args = std::make_shared<EvalArgs>();
      sub.add_option("--dataset", args->dataset, "BOP dataset folder")->required();
      sub.add_option("--results", args->results, "result CSV (scene_id,im_id,obj_id,score,R,t,time; t in mm)")
          ->required();
      sub.add_option("--split", args->split, "split folder")->capture_default_str();
      sub.add_option("--obj-ids", args->obj_ids, "objects to score (default: all in models_info.json)")
          ->delimiter(',');
      sub.add_option("--config", args->config, "JSON/YAML config file (section \"eval\")");
      sub.add_option("--instances-out", args->instances_out,
                     "also write per-instance errors (matched estimates; mm, px, deg) to this CSV");
      sub.callback([args] { RunEval(*args); });
    },
    60}};

const RegisterCommand kRefine{{
    "refine",
    "refine every pose of a BOP result CSV by point-to-plane ICP against the frame's depth",
    [](CLI::App& sub) {
      auto args = std::make_shared<RefineArgs>();
      sub.add_option("--dataset", args->dataset, "BOP dataset folder")->required();
      sub.add_option("--results", args->results, "input result CSV")->required();
      sub.add_option("--out", args->out, "output result CSV")->required();
      sub.add_option("--split", args->split, "split folder")->capture_default_str();
      sub.add_option("--config", args->config, "JSON/YAML config file (sections \"icp\", \"refine\", \"organized_normals\")");
      sub.callback([args] { RunRefine(*args); });
    },
    61}};

}  // namespace
}  // namespace pickpose::app
#endif  // PICKPOSE_HAS_EVAL
