// The plank benchmark (Table 2, Figure 16) on one small pile: rows, scores and the report's
// JSON layout; bad options and missing encoders refused before any work.
#include "pickpose/pipeline/plank_benchmark.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "pickpose/core/error.h"
#include "pickpose/io/bop.h"

namespace pickpose {
namespace {
namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("pickpose_plank_bench_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  return dir;
}

TEST(PlankBenchmark, OptionsAreChecked) {
  PlankBenchmarkOptions o;
  o.work_dir = "x";
  EXPECT_EQ(o.Check(), "");
  o.methods = {"ppf", "ssd6d"};
  EXPECT_NE(o.Check().find("unknown method 'ssd6d'"), std::string::npos) << o.Check();
  o.methods = {};
  o.code_dims = {};
  EXPECT_NE(o.Check().find("nothing to run"), std::string::npos);
  o.code_dims = {0};
  EXPECT_NE(o.Check().find("code size"), std::string::npos);
  o = PlankBenchmarkOptions{};
  EXPECT_NE(o.Check().find("work folder"), std::string::npos);
}

TEST(PlankBenchmark, AMissingEncoderIsNamedWithTheCommandThatMakesIt) {
  const fs::path dir = TempDir("noweights");
  fs::create_directories(dir);
  try {
    CodeDimWeightsPath(dir.string(), 48);
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("patch_autoencoder_code48.pae"), std::string::npos) << what;
    EXPECT_NE(what.find("train patches --code-dim 48"), std::string::npos) << what;
  }
  // Refused before any pile is made.
  PlankBenchmarkOptions o;
  o.work_dir = (dir / "work").string();
  o.scenes = 1;
  o.methods = {"ppf"};
  o.code_dims = {48};
  o.weights_dir = dir.string();
  EXPECT_THROW(RunPlankBenchmark(o), Error);
  EXPECT_FALSE(fs::exists(o.work_dir));
  fs::remove_all(dir);
}

TEST(PlankBenchmark, OnePileGivesScoredRowsAndTheIssuesJson) {
  const fs::path dir = TempDir("one");
  PlankBenchmarkOptions o;
  o.work_dir = dir.string();
  o.scenes = 1;
  o.seed = 7;
  o.planks = 4;
  o.methods = {"ppf", "lpppf"};
  o.code_dims = {32};  // the shipped encoder's size: the lpppf row itself
  o.threads = 2;
  const PlankBenchmarkReport report = RunPlankBenchmark(o);
  ASSERT_EQ(report.methods.size(), 2u);
  ASSERT_EQ(report.code_dims.size(), 1u);
  EXPECT_EQ(report.images, 1);
  for (const PlankBenchmarkRow& r : report.methods) {
    EXPECT_EQ(r.images, 1) << r.name;
    EXPECT_GE(r.recognition_rate, 0.0);
    EXPECT_LE(r.recognition_rate, 1.0);
    EXPECT_GT(r.mean_time_s, 0.0) << r.name;
    EXPECT_GT(r.stages.ppf.voting, 0.0) << r.name;
    EXPECT_TRUE(fs::is_regular_file(r.results)) << r.results;
  }
  EXPECT_EQ(report.methods[0].code_dim, 0);
  EXPECT_EQ(report.methods[1].code_dim, 32);
  EXPECT_GT(report.methods[1].stages.ppf.describe, 0.0);  // the encoder's own time
  // The code-size row of the same encoder is the lpppf run, not a second one.
  EXPECT_EQ(report.code_dims[0].results, report.methods[1].results);
  EXPECT_EQ(report.code_dims[0].recognition_rate, report.methods[1].recognition_rate);
  // The result CSV scores as the report says (its rows are BOP CSV).
  EXPECT_EQ(ReadResultsCsv(report.methods[1].results).empty(), false);

  const nlohmann::json j = PlankBenchmarkJson(report);
  ASSERT_TRUE(j["methods"].contains("lpppf"));
  ASSERT_TRUE(j["methods"].contains("ppf"));
  EXPECT_TRUE(j["methods"]["lpppf"].contains("recognition_rate"));
  EXPECT_TRUE(j["methods"]["lpppf"].contains("mean_time_s"));
  EXPECT_TRUE(j["methods"]["lpppf"]["stages_s"].contains("voting"));
  EXPECT_TRUE(j["code_dims"].contains("32"));
  EXPECT_EQ(j["scenes"], 1);

  // A second run reuses the piles (same options) and gives the same rows.
  const auto stamp = fs::last_write_time(fs::path(report.dataset) / "bench_planks_piles.json");
  o.methods = {"ppf"};
  o.code_dims = {};
  const PlankBenchmarkReport again = RunPlankBenchmark(o);
  EXPECT_EQ(fs::last_write_time(fs::path(again.dataset) / "bench_planks_piles.json"), stamp);
  EXPECT_EQ(again.methods[0].recognition_rate, report.methods[0].recognition_rate);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace pickpose
