// `pickpose bench planks`: the plank paper's Table 2 and Figure 16 on simulated piles.
//   pickpose bench planks [--scenes 30] [--seed 11] [--textures DIR] [--report FILE]
//       [--methods ppf,cppf,lpi,lpppf] [--code-dims 16,32,64,128] [--out WORK_DIR]
// Only flags, options structs and library calls here (apps/pickpose/command.h); the benchmark
// itself is pipeline/plank_benchmark.h.
#if defined(PICKPOSE_HAS_PLANK_BENCHMARK)

#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/pipeline/plank_benchmark.h"

namespace pickpose::app {
namespace {

struct BenchPlanksArgs {
  PlankBenchmarkOptions options;
  std::string report;
  bool no_code_dims = false;
  bool quiet = false;
};

void PrintRow(const PlankBenchmarkRow& r, const char* label) {
  const PpfStats& s = r.stages.ppf;
  std::printf("| %-20s | %6.3f | %6.3f | %7.3f | %6.3f | %6.3f | %6.3f | %6.3f |\n", label, r.recognition_rate,
              r.add_recall, r.mean_time_s, s.preprocess, s.describe, s.voting, r.stages.outline);
}

void RunBenchPlanks(BenchPlanksArgs& a) {
  a.options.threads = RequestedThreads();
  if (a.no_code_dims) a.options.code_dims.clear();
  const BenchmarkLog log = [&a](const std::string& line) {
    if (!a.quiet) std::fprintf(stderr, "\r\033[K%s", line.c_str());
  };
  const PlankBenchmarkReport report = RunPlankBenchmark(a.options, log);
  if (!a.quiet) std::fprintf(stderr, "\r\033[K");
  std::printf("piles: %s (%d images, seed %d, %d boards each, size jitter +-3 mm; %s)\n", report.dataset.c_str(),
              report.images, a.options.seed, a.options.planks,
              a.options.textures_dir.empty() ? "procedural wood" : a.options.textures_dir.c_str());
  const char* header =
      "| %-20s | recog. | ADD(-S) | time s | prep. s | codes s | voting s | outline s |\n"
      "|---|---|---|---|---|---|---|---|\n";
  if (!report.methods.empty()) {
    std::printf("\nTable 2 (recognition: the plank chosen for grasping within 3 mm / 2 deg; time per recognition)\n");
    std::printf(header, "method");
    for (const PlankBenchmarkRow& r : report.methods) PrintRow(r, r.name.c_str());
  }
  if (!report.code_dims.empty()) {
    std::printf("\nFigure 16 (LPPPF against the code size)\n");
    std::printf(header, "code size");
    for (const PlankBenchmarkRow& r : report.code_dims) PrintRow(r, std::to_string(r.code_dim).c_str());
  }
  const std::string json = PlankBenchmarkJson(report).dump(2);
  if (!a.report.empty()) {
    std::ofstream out(a.report);
    out << json << "\n";
    Require(static_cast<bool>(out), a.report, ": write failed");
    std::printf("\nreport: %s\n", a.report.c_str());
  }
}

const RegisterCommand kBench{{
    "bench",
    "benchmarks that reproduce the papers' tables: `bench planks` (plank paper Table 2 and Figure 16)",
    [](CLI::App& sub) {
      sub.require_subcommand(1);
      CLI::App* p = sub.add_subcommand(
          "planks",
          "plank paper Table 2 (PPF, CPPF, LPI, LPPPF on the same simulated piles) and Figure 16 (LPPPF "
          "against the code size 16/32/64/128)");
      auto a = std::make_shared<BenchPlanksArgs>();
      a->options.work_dir = "pickpose-bench-planks";
      p->add_option("--scenes", a->options.scenes, "piles (one view each)")->capture_default_str();
      p->add_option("--seed", a->options.seed, "pile seed")->capture_default_str();
      p->add_option("--planks", a->options.planks, "boards per pile")->capture_default_str();
      p->add_option("--textures", a->options.textures_dir, "folder of board photos (default: procedural wood)");
      p->add_option("--model-texture", a->options.model_texture, "photo of the model's board (sim planks --model-texture)");
      p->add_option("--methods", a->options.methods,
                    "Table 2 rows: ppf, cppf, lpi, lpppf, lpppf_geometry_only, lpi_icp_only")
          ->delimiter(',')
          ->capture_default_str();
      p->add_option("--code-dims", a->options.code_dims, "Figure 16: LPPPF with encoders of these code sizes")
          ->delimiter(',')
          ->capture_default_str();
      p->add_flag("--no-code-dims", a->no_code_dims, "skip Figure 16");
      p->add_option("--weights", a->options.weights, "encoder of the lpppf / lpi rows (default: the shipped one)");
      p->add_option("--weights-dir", a->options.weights_dir,
                    "folder of patch_autoencoder_code<N>.pae for Figure 16 (default: data/weights)");
      p->add_option("--out", a->options.work_dir, "work folder: piles, result CSVs, caches (kept)")->capture_default_str();
      p->add_option("--config", a->options.config, "config file for every method (detect's sections)");
      p->add_option("--report", a->report, "JSON report: {\"methods\": {...}, \"code_dims\": {...}}");
      p->add_flag("--quiet", a->quiet, "no progress");
      p->footer(
          "Examples:\n"
          "  pickpose bench planks --scenes 30 --seed 31 --report table2.json\n"
          "  pickpose bench planks --scenes 20 --seed 41 --textures ../shared/data/wood --no-code-dims\n"
          "Plot Figure 16 with scripts/plot-codesize REPORT.json OUT.svg.");
      p->callback([a] { RunBenchPlanks(*a); });
    },
    75}};

}  // namespace
}  // namespace pickpose::app
#endif  // PICKPOSE_HAS_PLANK_BENCHMARK
