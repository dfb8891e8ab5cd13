// End-to-end tests of the pickpose binary: exit codes, messages and outputs as a user sees them.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

namespace {

namespace fs = std::filesystem;

struct CliRun {
  int code = -1;
  std::string output;  // stdout and stderr
};

CliRun RunShell(const std::string& cmd) {
  CliRun r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return r;
  char buffer[4096];
  while (fgets(buffer, sizeof buffer, pipe)) r.output += buffer;
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

CliRun Pickpose(const std::string& args) {
  return RunShell(std::string(PICKPOSE_BINARY_DIR) + "/bin/pickpose " + args + " 2>&1");
}

// The JSON after the last "RESULT " of an `eval` run (its machine-readable summary); throws
// showing the output when there is none.
nlohmann::json EvalResult(const CliRun& run) {
  const auto at = run.output.rfind("RESULT ");
  if (at == std::string::npos) throw std::runtime_error("no RESULT line in the eval output:\n" + run.output);
  return nlohmann::json::parse(run.output.substr(at + 7));
}

// Per process (two runs of the suite on one machine must not remove each other's files), and
// removed when the test process ends; PICKPOSE_KEEP_TEST_FILES=1 keeps them for a look.
fs::path TempDir(const std::string& name) {
  struct Created {
    std::vector<fs::path> dirs;
    ~Created() {
      if (std::getenv("PICKPOSE_KEEP_TEST_FILES")) return;
      for (const fs::path& d : dirs) {
        std::error_code ec;
        fs::remove_all(d, ec);
      }
    }
  };
  static Created created;
  const fs::path dir = fs::temp_directory_path() / ("pickpose_cli_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  created.dirs.push_back(dir);
  return dir;
}

TEST(Cli, EverySubcommandHasHelp) {
  for (const char* sub : {"demo", "info", "config", "eval", "refine", "model", "detect", "calibrate", "sim", "trial", "serve", "judge", "train", "keypoints", "bench"}) {
    const CliRun r = Pickpose(std::string(sub) + " --help");
    EXPECT_EQ(r.code, 0) << sub << ": " << r.output;
    EXPECT_NE(r.output.find("Usage"), std::string::npos) << sub;
  }
}

TEST(Cli, DemoPicksSimulatedPlanksAndSegmentsTheEmbeddedKinectFrame) {
  const fs::path out = TempDir("demo");
  const CliRun r = Pickpose("--threads 2 demo --picks 2 --object-picks 2 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(out / "summary.json");
  ASSERT_TRUE(in) << "summary.json not written";
  const nlohmann::json summary = nlohmann::json::parse(in);
  // The plank loop: two picks, each with its picture.
  ASSERT_TRUE(summary["planks"].is_object()) << summary.dump();
  EXPECT_EQ(summary["planks"]["picks"], 2);
  EXPECT_GE(summary["planks"]["successes"].get<int>(), 0);
  EXPECT_FALSE(summary["planks"]["method"].get<std::string>().empty());
  for (const auto& p : summary["planks"]["pictures"]) EXPECT_TRUE(fs::exists(p["picture"].get<std::string>()));
  // The object loop: two picks on the packaging table, each with its picture; the models folder
  // it wrote reads as a BOP models folder.
  ASSERT_TRUE(summary["objects"].is_object()) << summary.dump();
  EXPECT_EQ(summary["objects"]["picks"], 2);
  EXPECT_EQ(summary["objects"]["method"], "ppf");
  EXPECT_EQ(summary["objects"]["photos_grasped"], 0);
  ASSERT_EQ(summary["objects"]["pictures"].size(), 2u);
  for (const auto& p : summary["objects"]["pictures"]) EXPECT_TRUE(fs::exists(p["picture"].get<std::string>()));
  EXPECT_TRUE(fs::exists(out / "objects" / "models" / "models_info.json"));
  // The real scene holds three objects on the table (milk carton, two detergent bottles).
  const nlohmann::json& report = summary["real_frame"];
  int large = 0;
  for (const auto& c : report["clusters"]) large += c["points"].get<int>() > 5000;
  EXPECT_EQ(large, 3) << report.dump();
  EXPECT_TRUE(fs::exists(out / "clusters.png"));
  EXPECT_TRUE(fs::exists(out / "demo.json"));
}

TEST(Cli, TrialPlanksWritesRecordsReportAndMapAndShardsMerge) {
  const fs::path dir = TempDir("trial");
  for (const char* shard : {"0/2", "1/2"}) {
    const std::string tag = shard[0] == '0' ? "a" : "b";
    const CliRun r = Pickpose("--threads 2 trial planks --picks 3 --planks 3 --seed 4 --method ppf --quiet --shard " +
                              std::string(shard) + " --records " + (dir / (tag + ".jsonl")).string() + " --report " +
                              (dir / (tag + ".json")).string() + " --map " + (dir / (tag + ".png")).string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("grasp success"), std::string::npos) << r.output;
  }
  std::ifstream in(dir / "a.json");
  const nlohmann::json a = nlohmann::json::parse(in);
  EXPECT_EQ(a["picks"], 2);  // 3 picks in 2 shards: 2 + 1
  for (const char* k : {"recognition_rate", "grasp_success_rate", "mean_cycle_s"}) {
    ASSERT_TRUE(a[k].is_number()) << k;
    EXPECT_GE(a[k].get<double>(), 0.0) << k;
  }
  for (const char* k : {"photo_detections", "photos_grasped"}) EXPECT_EQ(a[k], 0) << k;
  EXPECT_EQ(a["method"], "ppf");
  EXPECT_TRUE(fs::exists(dir / "a.png"));
  const CliRun m = Pickpose("trial merge --records " + (dir / "a.jsonl").string() + " --records " +
                            (dir / "b.jsonl").string() + " --report " + (dir / "all.json").string() + " --map " +
                            (dir / "all.png").string());
  ASSERT_EQ(m.code, 0) << m.output;
  EXPECT_TRUE(fs::exists(dir / "all.png"));
  std::ifstream all_in(dir / "all.json");
  EXPECT_EQ(nlohmann::json::parse(all_in)["picks"], 3);
  // Bad input: a clear message and a non-zero exit.
  CliRun bad = Pickpose("trial planks --picks 2 --shard 2/2");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("--shard"), std::string::npos) << bad.output;
  bad = Pickpose("trial planks --picks 1 --method lpx");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("lpx"), std::string::npos) << bad.output;
  bad = Pickpose("trial planks --picks 1 --textures /nonexistent/boards");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("/nonexistent/boards"), std::string::npos) << bad.output;
  { std::ofstream(dir / "broken.jsonl") << "{\"pick\": 1}\n"; }
  bad = Pickpose("trial merge --records " + (dir / "broken.jsonl").string());
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("broken.jsonl:1"), std::string::npos) << bad.output;
}

// `bench planks` (plank paper Table 2 / Figure 16): the issue's report JSON from one small pile,
// and unknown methods and missing encoders refused with the name of what is wrong.
TEST(Cli, BenchPlanksWritesTheTable2Report) {
  if (Pickpose("bench planks --help").code != 0) GTEST_SKIP() << "built without the plank benchmark (libtorch)";
  const fs::path dir = TempDir("bench_planks");
  const std::string report = (dir / "r.json").string();
  CliRun r = Pickpose("--threads 2 bench planks --scenes 1 --planks 3 --seed 5 --methods ppf,lpppf --code-dims 32 --quiet --out " +
                      (dir / "work").string() + " --report " + report);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("Table 2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("Figure 16"), std::string::npos) << r.output;
  std::ifstream in(report);
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* m : {"ppf", "lpppf"}) {
    ASSERT_TRUE(j["methods"].contains(m)) << j.dump();
    const double rate = j["methods"][m]["recognition_rate"];
    EXPECT_GE(rate, 0.0);
    EXPECT_LE(rate, 1.0);
    EXPECT_GT(j["methods"][m]["mean_time_s"].get<double>(), 0.0);
  }
  EXPECT_TRUE(j["code_dims"].contains("32")) << j.dump();

  r = Pickpose("bench planks --scenes 1 --methods ppf,ssd6d --out " + (dir / "work").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("ssd6d"), std::string::npos) << r.output;
  r = Pickpose("bench planks --scenes 1 --methods ppf --code-dims 48 --out " + (dir / "work").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("patch_autoencoder_code48.pae"), std::string::npos) << r.output;
  fs::remove_all(dir);
}

TEST(Cli, BadInputGivesAClearErrorAndNonZeroExit) {
  const fs::path dir = TempDir("bad");
  {
    std::ofstream(dir / "lying.ply") << "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
                                        "property float x\nproperty float y\nproperty float z\nend_header\n";
  }
  CliRun r = Pickpose("info " + (dir / "lying.ply").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("lying.ply"), std::string::npos) << r.output;

  r = Pickpose("info " + (dir / "missing.pcd").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("missing.pcd"), std::string::npos) << r.output;

  { std::ofstream(dir / "bad.csv") << "scene_id,im_id,obj_id,score\n1,2,3,0.5\n"; }
  r = Pickpose("eval --dataset " + dir.string() + " --results " + (dir / "bad.csv").string());
  EXPECT_NE(r.code, 0) << r.output;

  { std::ofstream(dir / "cfg.yaml") << "icp:\n  no_such_option: 3\n"; }
  r = Pickpose("config --check " + (dir / "cfg.yaml").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("no_such_option"), std::string::npos) << r.output;
}

TEST(Cli, MillimetreModelWithoutScaleIsRefused) {
  const std::string model = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models/obj_000001.ply";
  if (!fs::exists(model)) GTEST_SKIP() << "LM-O models not found in " << PICKPOSE_SHARED_DATA;
  const fs::path dir = TempDir("scale");
  const CliRun r = Pickpose("model build --method ppf --model " + model + " --out " + (dir / "m.ppf").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("--scale 0.001"), std::string::npos) << r.output;
}

TEST(Cli, ConfigPrintIsAValidConfig) {
  const fs::path dir = TempDir("config");
  const CliRun printed = Pickpose("config --print");
  ASSERT_EQ(printed.code, 0);
  { std::ofstream(dir / "all.yaml") << printed.output; }
  const CliRun checked = Pickpose("config --check " + (dir / "all.yaml").string());
  EXPECT_EQ(checked.code, 0) << checked.output;
}

// A cell's setup lives in a config file; a flag given on the command line overrides it.
TEST(Cli, SimFlagsOverrideTheConfigFile) {
  const fs::path dir = TempDir("sim_config");
  {
    std::ofstream cfg(dir / "cell.json");
    cfg << R"({"sim_planks": {"planks": 3}})";
  }
  auto instances = [](const fs::path& out) {
    std::ifstream in(out / "test" / "000000" / "scene_gt.json");
    if (!in) return -1;
    const nlohmann::json gt = nlohmann::json::parse(in);
    return static_cast<int>(gt.at("0").size());
  };
  const std::string common = "sim planks --scenes 1 --views 1 --quiet --config " + (dir / "cell.json").string();
  const CliRun from_file = Pickpose(common + " --out " + (dir / "a").string());
  ASSERT_EQ(from_file.code, 0) << from_file.output;
  EXPECT_EQ(instances(dir / "a"), 3) << "the config file sets 3 planks";
  const CliRun flag = Pickpose(common + " --planks 2 --out " + (dir / "b").string());
  ASSERT_EQ(flag.code, 0) << flag.output;
  EXPECT_EQ(instances(dir / "b"), 2) << "--planks 2 must win over the file's 3";
  fs::remove_all(dir);
}

// Dataset mode end to end: a simulated BOP dataset of three LM-O objects on a table, detection
// of every object (databases cached), BOP CSV, and the cross-object interpretation switch.
TEST(Cli, DetectDatasetWritesResultsAndResolvesSharedSurfaces) {
  const std::string models = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
  if (!fs::exists(models + "/obj_000001.ply")) GTEST_SKIP() << "LM-O models not found in " << models;
  const fs::path dir = TempDir("detect_dataset");
  const CliRun sim = Pickpose("sim objects --models " + models + " --obj-ids 1,8,9 --scenes 1 --views 1 --seed 2 --quiet --out " +
                              (dir / "ds").string());
  if (sim.code != 0 && sim.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << sim.output;
  ASSERT_EQ(sim.code, 0) << sim.output;
  auto summary = [](const CliRun& r) { return nlohmann::json::parse(r.output.substr(r.output.rfind("{\"cache\""))); };
  const std::string common = "detect --dataset " + (dir / "ds").string() + " --cache-dir " + (dir / "cache").string();
  const CliRun run = Pickpose(common + " --out " + (dir / "res.csv").string());
  ASSERT_EQ(run.code, 0) << run.output;
  const nlohmann::json j = summary(run);
  EXPECT_EQ(j.at("images"), 1);
  EXPECT_GE(j.at("dropped_shared").get<int>(), 0);
  EXPECT_TRUE(fs::exists(dir / "cache" / "obj_000008_ppf.ppf")) << "databases are cached";
  std::ifstream csv(dir / "res.csv");
  std::string header, row;
  std::getline(csv, header);
  EXPECT_EQ(header, "scene_id,im_id,obj_id,score,R,t,time");
  int rows = 0;
  while (std::getline(csv, row)) rows += !row.empty();
  EXPECT_EQ(rows, j.at("estimates").get<int>());
  const CliRun alone = Pickpose(common + " --each-alone --out " + (dir / "alone.csv").string());
  ASSERT_EQ(alone.code, 0) << alone.output;
  EXPECT_EQ(summary(alone).at("dropped_shared"), 0);
  EXPECT_EQ(summary(alone).at("estimates").get<int>(), j.at("estimates").get<int>() + j.at("dropped_shared").get<int>());
  // The objects run on 2 workers with --threads 2 and one after the other with --threads 1: the
  // same rows (all but the time column).
  const auto rows_without_time = [](const fs::path& file) {
    std::ifstream in(file);
    std::vector<std::string> out;
    for (std::string line; std::getline(in, line);) out.push_back(line.substr(0, line.rfind(',')));
    return out;
  };
  const CliRun serial = Pickpose("--threads 1 " + common + " --out " + (dir / "serial.csv").string());
  const CliRun parallel = Pickpose("--threads 2 " + common + " --out " + (dir / "parallel.csv").string());
  ASSERT_EQ(serial.code, 0) << serial.output;
  ASSERT_EQ(parallel.code, 0) << parallel.output;
  EXPECT_EQ(rows_without_time(dir / "serial.csv"), rows_without_time(dir / "parallel.csv"));
  EXPECT_EQ(rows_without_time(dir / "serial.csv").size(), static_cast<std::size_t>(j.at("estimates").get<int>()) + 1);
  // A cached database damaged on disk (one flipped byte: the checksum) or cut short is rebuilt,
  // and the results do not change.
  const fs::path cached = dir / "cache" / "obj_000008_ppf.ppf";
  std::string bytes;
  {
    std::ifstream in(cached, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  ASSERT_GT(bytes.size(), 1000u);
  bytes[bytes.size() / 2] ^= 0x01;
  std::ofstream(dir / "cache" / "obj_000009_ppf.ppf", std::ios::binary | std::ios::trunc) << "PICKPPF";
  std::ofstream(cached, std::ios::binary | std::ios::trunc) << bytes;
  const CliRun damaged = Pickpose("--threads 1 " + common + " --out " + (dir / "damaged.csv").string());
  ASSERT_EQ(damaged.code, 0) << damaged.output;
  EXPECT_EQ(rows_without_time(dir / "damaged.csv"), rows_without_time(dir / "serial.csv"));
  // The same damage in a database given with --model is refused, naming the file.
  std::ofstream(dir / "bad.ppf", std::ios::binary) << bytes;
  const CliRun refused = Pickpose("detect --depth " + (dir / "ds" / "test" / "000000" / "depth" / "000000.png").string() +
                                  " --camera " + (dir / "ds" / "camera.json").string() + " --model " + (dir / "bad.ppf").string());
  EXPECT_NE(refused.code, 0);
  EXPECT_NE(refused.output.find("checksum mismatch"), std::string::npos) << refused.output;
  fs::remove_all(dir);
}

// One-frame detection on a real organised Kinect PCD (intrinsics fitted to its pixel grid): the
// milk carton's model is built from milk.pcd, a subset of the scene, so the true pose is identity.
TEST(Cli, DetectOnAnOrganisedPcdFindsTheMilkCarton) {
  const std::string pcl = std::string(PICKPOSE_SHARED_DATA) + "/pcl/";
  if (!fs::exists(pcl + "milk.pcd") || !fs::exists(pcl + "milk_cartoon_all_small_clorox.pcd"))
    GTEST_SKIP() << "PCL data not found in " << pcl;
  const fs::path dir = TempDir("detect_cloud");
  const std::string db = (dir / "milk.ppf").string();
  const CliRun build = Pickpose("model build --model " + pcl + "milk.pcd --out " + db);
  ASSERT_EQ(build.code, 0) << build.output;
  const CliRun run = Pickpose("detect --cloud " + pcl + "milk_cartoon_all_small_clorox.pcd --model " + db);
  ASSERT_EQ(run.code, 0) << run.output;
  const nlohmann::json j = nlohmann::json::parse(run.output.substr(run.output.find('{')));
  ASSERT_FALSE(j.at("detections").empty());
  const std::vector<double> m = j["detections"][0].at("camera_from_object").get<std::vector<double>>();
  EXPECT_LT(std::sqrt(m[3] * m[3] + m[7] * m[7] + m[11] * m[11]), 0.005) << run.output;
  EXPECT_GT(m[0] + m[5] + m[10], 1 + 2 * std::cos(3 * M_PI / 180)) << "rotation above 3 degrees";
  // Threads: every core by default (0), the config file's count, and --threads over both.
  EXPECT_EQ(j.at("threads"), 0);
  {
    std::ofstream cfg(dir / "one.json");
    cfg << R"({"ppf": {"threads": 1}})";
  }
  const std::string cloud_args = "detect --cloud " + pcl + "milk_cartoon_all_small_clorox.pcd --model " + db;
  const CliRun one = Pickpose(cloud_args + " --config " + (dir / "one.json").string());
  ASSERT_EQ(one.code, 0) << one.output;
  EXPECT_EQ(nlohmann::json::parse(one.output.substr(one.output.find('{'))).at("threads"), 1) << one.output;
  const CliRun two = Pickpose("--threads 2 " + cloud_args + " --config " + (dir / "one.json").string());
  ASSERT_EQ(two.code, 0) << two.output;
  EXPECT_EQ(nlohmann::json::parse(two.output.substr(two.output.find('{'))).at("threads"), 2) << two.output;
  // An unorganised cloud is refused with the reason.
  const CliRun bad = Pickpose("detect --cloud " + pcl + "milk.pcd --model " + db);
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("not organised"), std::string::npos) << bad.output;
  fs::remove_all(dir);
}

// The real BOP-format sets of ../shared/data/real go through detect and eval end to end: YCB-V
// (depth unit 0.1 mm, per-image cam_K, test_targets_bop19.json, point-cloud models without
// faces) and the SyGRID pile (JPEG colour, no camera.json sizes needed). Recall is reported by
// the benchmark (docs/ppf.md), not asserted: these are two frames, never tuned to.
TEST(Cli, RealBopSetsDetectAndEvaluate) {
  const std::string real = std::string(PICKPOSE_SHARED_DATA) + "/real/";
  if (!fs::exists(real + "ycbv_2frames/models/models_info.json") || !fs::exists(real + "sygrid_pile0/models/models_info.json"))
    GTEST_SKIP() << "real BOP sets not found in " << real;
  const fs::path dir = TempDir("real_bop");
  const auto summary = [](const CliRun& r) { return nlohmann::json::parse(r.output.substr(r.output.rfind("{\"cache\""))); };
  const auto read_rows = [](const fs::path& file) {
    std::ifstream in(file);
    std::vector<std::vector<std::string>> rows;
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::vector<std::string> cells;
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
      if (!cells.empty()) rows.push_back(cells);
    }
    return rows;
  };
  // YCB-V: only the targets of each image are detected, at most inst_count (1) rows per object.
  const fs::path ycbv_csv = dir / "ycbv.csv";
  const CliRun ycbv = Pickpose("--threads 2 detect --dataset " + real + "ycbv_2frames --cache-dir " + (dir / "c1").string() +
                               " --out " + ycbv_csv.string());
  ASSERT_EQ(ycbv.code, 0) << ycbv.output;
  EXPECT_EQ(summary(ycbv).at("images"), 2);
  EXPECT_NE(summary(ycbv).at("targets").get<std::string>().find("test_targets_bop19.json"), std::string::npos);
  std::map<std::pair<std::string, std::string>, int> per_object;
  for (const auto& row : read_rows(ycbv_csv)) per_object[{row[1], row[2]}] += 1;
  const std::set<std::pair<std::string, std::string>> targets = {{"1", "8"}, {"1", "14"}, {"1", "21"}, {"2", "1"},
                                                                  {"2", "3"}, {"2", "9"},  {"2", "11"}};
  for (const auto& [key, count] : per_object) {
    EXPECT_TRUE(targets.count(key)) << "image " << key.first << " object " << key.second << " is not a target";
    EXPECT_LE(count, 1) << "image " << key.first << " object " << key.second;
  }
  const CliRun ycbv_eval = Pickpose("eval --dataset " + real + "ycbv_2frames --results " + ycbv_csv.string());
  ASSERT_EQ(ycbv_eval.code, 0) << ycbv_eval.output;
  const nlohmann::json ye = EvalResult(ycbv_eval);
  EXPECT_EQ(ye.at("instances"), 7);  // every target instance is scored
  EXPECT_EQ(ye.at("ignored_rows"), 0);

  // SyGRID: 5 parts, 15 instances, one JPEG frame.
  const fs::path pile_csv = dir / "pile.csv";
  const CliRun pile = Pickpose("--threads 2 detect --dataset " + real + "sygrid_pile0 --cache-dir " + (dir / "c2").string() +
                               " --out " + pile_csv.string());
  ASSERT_EQ(pile.code, 0) << pile.output;
  EXPECT_EQ(summary(pile).at("images"), 1);
  const CliRun pile_eval = Pickpose("eval --dataset " + real + "sygrid_pile0 --results " + pile_csv.string());
  ASSERT_EQ(pile_eval.code, 0) << pile_eval.output;
  EXPECT_EQ(EvalResult(pile_eval).at("instances"), 15);

  // One frame with a scene_camera.json camera: --image-id picks the image's cam_K and depth scale.
  const std::string scene = real + "ycbv_2frames/test/000000/";
  const std::string one = "detect --depth " + scene + "depth/000001.png --camera " + scene +
                          "scene_camera.json --model " + (dir / "c1" / "obj_000008_ppf.ppf").string();
  const CliRun no_id = Pickpose(one);
  EXPECT_NE(no_id.code, 0);
  EXPECT_NE(no_id.output.find("needs --image-id"), std::string::npos) << no_id.output;
  const CliRun with_id = Pickpose(one + " --image-id 1");
  ASSERT_EQ(with_id.code, 0) << with_id.output;
  // A region of interest: the pixels outside it are not searched; a bad one is refused.
  const CliRun roi = Pickpose(one + " --image-id 1 --roi 200,100,500,400");
  ASSERT_EQ(roi.code, 0) << roi.output;
  const CliRun bad_roi = Pickpose(one + " --image-id 1 --roi 500,100,200,400");
  EXPECT_NE(bad_roi.code, 0);
  EXPECT_NE(bad_roi.output.find("u1 must be >= u0"), std::string::npos) << bad_roi.output;
  EXPECT_TRUE(nlohmann::json::parse(with_id.output.substr(with_id.output.find('{'))).contains("detections"));
  fs::remove_all(dir);
}

// The calibrated score (ppf/calibration.h, the default) against the uncalibrated ranking on
// simulated clutter scenes that no calibration saw: at least the same recall, fewer wrong poses
// written, and every written score a probability.
TEST(Cli, CalibratedScoreOnClutterScenes) {
  const std::string models = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
  if (!fs::exists(models + "/obj_000001.ply")) GTEST_SKIP() << "LM-O models not found in " << models;
  const fs::path dir = TempDir("calibrated_clutter");
  const CliRun sim = Pickpose("sim objects --models " + models + " --obj-ids 1,5,8,9 --clutter 12 --scenes 2 --views 1 --seed 4242 --quiet --out " +
                              (dir / "ds").string());
  if (sim.code != 0 && sim.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << sim.output;
  ASSERT_EQ(sim.code, 0) << sim.output;
  {
    std::ofstream cfg(dir / "uncalibrated.json");
    cfg << R"({"ppf": {"calibration": [], "max_references": 0, "min_score": 0.6}, "interpretation": {"require_more_likely": false}})";
  }
  const auto run = [&](const std::string& name, const std::string& config) {
    const std::string csv = (dir / (name + ".csv")).string();
    const CliRun d = Pickpose("--threads 2 detect --dataset " + (dir / "ds").string() + " --cache-dir " + (dir / "cache").string() +
                              config + " --out " + csv);
    EXPECT_EQ(d.code, 0) << d.output;
    const CliRun e = Pickpose("eval --dataset " + (dir / "ds").string() + " --results " + csv);
    EXPECT_EQ(e.code, 0) << e.output;
    std::printf("%s: %s", name.c_str(), e.output.c_str());
    return EvalResult(e);
  };
  const nlohmann::json calibrated = run("calibrated", "");
  const nlohmann::json plain = run("uncalibrated", " --config " + (dir / "uncalibrated.json").string());
  EXPECT_GE(calibrated.at("add_recall").get<double>(), plain.at("add_recall").get<double>());
  EXPECT_LT(calibrated.at("false_positives").get<int>(), plain.at("false_positives").get<int>());
  std::ifstream in(dir / "calibrated.csv");
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    for (int k = 0; k < 4; ++k) std::getline(ss, cell, ',');
    const double score = std::stod(cell);
    EXPECT_GE(score, 0.5) << "the default writes only estimates at or above min_probability: " << line;
    EXPECT_LE(score, 1.0) << line;
  }
  fs::remove_all(dir);
}

// `calibrate ppf` from a samples CSV: a config file with 7 coefficients comes out, features left
// out get 0, and a malformed file or an unknown feature is refused with the reason.
TEST(Cli, CalibrateFitsFromSamples) {
  const fs::path dir = TempDir("calibrate_samples");
  {
    std::ofstream csv(dir / "s.csv");
    csv << "scene_id,im_id,obj_id,score,fitness,outline,seen,vote_share,vote_density,votes,probability,add_over_d,correct\n";
    for (int i = 0; i < 200; ++i) {
      const double share = (i % 20) / 19.0;
      const int correct = (i % 20) >= 12 || (i % 7 == 0 && share > 0.4);
      csv << i / 10 << ",0," << 1 + i % 3 << ",0.8,0.7,0.1,0.9," << share << ",0.3,100,0," << (correct ? 0.01 : 2.0) << ","
          << correct << "\n";
    }
  }
  const std::string out = (dir / "calib.json").string();
  const CliRun run = Pickpose("calibrate ppf --samples-in " + (dir / "s.csv").string() +
                              " --features score,vote_share --out " + out);
  ASSERT_EQ(run.code, 0) << run.output;
  std::ifstream in(out);
  const nlohmann::json j = nlohmann::json::parse(in);
  const std::vector<double> w = j.at("ppf").at("calibration").get<std::vector<double>>();
  ASSERT_EQ(w.size(), 7u);
  EXPECT_GT(w[5], 1.0) << "the vote share separates the labels";
  for (int k : {2, 3, 4, 6}) EXPECT_EQ(w[k], 0.0) << "feature " << k << " was left out";
  EXPECT_EQ(j.at("calibration_report").at("poses"), 200);
  // The written file is a config: detect and calibrate --test accept it.
  const CliRun check = Pickpose("config --check " + out);
  EXPECT_EQ(check.code, 0) << check.output;
  const CliRun bad_feature = Pickpose("calibrate ppf --samples-in " + (dir / "s.csv").string() + " --features colour --out " + out);
  EXPECT_NE(bad_feature.code, 0);
  EXPECT_NE(bad_feature.output.find("unknown feature 'colour'"), std::string::npos) << bad_feature.output;
  { std::ofstream(dir / "bad.csv") << "a,b\n1,2\n"; }
  const CliRun bad_file = Pickpose("calibrate ppf --samples-in " + (dir / "bad.csv").string() + " --out " + out);
  EXPECT_NE(bad_file.code, 0);
  EXPECT_NE(bad_file.output.find("not a samples CSV"), std::string::npos) << bad_file.output;
  fs::remove_all(dir);
}

}  // namespace

// LPPPF end to end on simulated piles (issue 12): `sim planks` then `detect --method lpppf`
// with the shipped weights, evaluated at the plank paper's 3 mm / 2 degrees; one frame with an
// overlay; a corrupt --weights file is refused by name.
TEST(Cli, LpppfFindsTheTopBoardOfSimulatedPiles) {
  const fs::path dir = TempDir("lpppf");
  const CliRun sim = Pickpose("sim planks --scenes 4 --views 1 --seed 77 --quiet --out " + (dir / "piles").string());
  if (sim.code != 0 && sim.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << sim.output;
  ASSERT_EQ(sim.code, 0) << sim.output;
  const CliRun det = Pickpose("--threads 2 detect --dataset " + (dir / "piles").string() + " --method lpppf --out " +
                              (dir / "res.csv").string());
  ASSERT_EQ(det.code, 0) << det.output;
  const CliRun ev = Pickpose("eval --dataset " + (dir / "piles").string() + " --results " + (dir / "res.csv").string());
  ASSERT_EQ(ev.code, 0) << ev.output;
  const nlohmann::json result = EvalResult(ev);
  // On 60 piles the rate is 0.63-0.70 (docs/planks.md); PPF's is 0. At least 2 of these 4.
  EXPECT_GE(result.at("pick_rate").get<double>(), 0.5) << ev.output;
  // The board's LPPPF database was cached (named by the board's content); a second run loads it
  // and writes the same rows.
  int databases = 0;
  for (const auto& e : fs::directory_iterator(dir / "res.csv.ppf_cache"))
    databases += e.path().extension() == ".lppf";
  EXPECT_EQ(databases, 1);
  const CliRun again = Pickpose("--threads 2 detect --dataset " + (dir / "piles").string() + " --method lpppf --out " +
                                (dir / "res2.csv").string() + " --cache-dir " + (dir / "res.csv.ppf_cache").string());
  ASSERT_EQ(again.code, 0) << again.output;
  const auto rows = [](const fs::path& csv) {
    std::ifstream in(csv);
    std::string line, out;
    while (std::getline(in, line)) out += line.substr(0, line.rfind(',')) + "\n";  // all but the time
    return out;
  };
  EXPECT_EQ(rows(dir / "res.csv"), rows(dir / "res2.csv"));
  const fs::path scene = dir / "piles" / "test" / "000000";
  const std::string frame = "detect --method lpppf --rgb " + (scene / "rgb" / "000000.png").string() + " --depth " +
                            (scene / "depth" / "000000.png").string() + " --camera " +
                            (scene / "scene_camera.json").string() + " --image-id 0 --model " +
                            (dir / "piles" / "models" / "obj_000001.ply").string() + " --scale 0.001";
  const CliRun one = Pickpose(frame + " --overlay " + (dir / "overlay.png").string());
  ASSERT_EQ(one.code, 0) << one.output;
  EXPECT_NE(one.output.find("\"method\": \"lpppf\""), std::string::npos) << one.output;
  // The board's symmetries come from the models_info.json beside it, as in dataset mode.
  EXPECT_NE(one.output.find("\"symmetries\": 3"), std::string::npos) << one.output;
  EXPECT_TRUE(fs::exists(dir / "overlay.png"));
  {
    std::ofstream bad(dir / "bad.pae", std::ios::binary);
    bad << "PICKPAE";
  }
  const CliRun refused = Pickpose(frame + " --weights " + (dir / "bad.pae").string());
  EXPECT_NE(refused.code, 0);
  EXPECT_NE(refused.output.find("bad.pae"), std::string::npos) << refused.output;
  fs::remove_all(dir);
}

// A plank library (`sim planks --library`): every board is its own BOP object whose model is the
// board's own scan; `detect` with the shipped library configuration writes rows that name
// boards, and `eval` reports the image pick rate (the right board, at the right pose).
TEST(Cli, PlankLibraryNamesEveryBoardAsItsOwnObject) {
  const fs::path dir = TempDir("library");
  const CliRun sim = Pickpose("sim planks --scenes 1 --planks 3 --views 1 --seed 5 --library --quiet --out " +
                              (dir / "piles").string());
  if (sim.code != 0 && sim.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << sim.output;
  ASSERT_EQ(sim.code, 0) << sim.output;
  std::ifstream info_file(dir / "piles" / "models" / "models_info.json");
  const nlohmann::json info = nlohmann::json::parse(info_file);
  EXPECT_EQ(info.size(), 3u);
  std::ifstream gt_file(dir / "piles" / "test" / "000000" / "scene_gt.json");
  const nlohmann::json gt = nlohmann::json::parse(gt_file);
  std::set<int> ids;
  for (const auto& g : gt.at("0")) ids.insert(g.at("obj_id").get<int>());
  EXPECT_EQ(ids, (std::set<int>{1, 2, 3}));
  for (int id = 1; id <= 3; ++id) EXPECT_TRUE(fs::exists(dir / "piles" / "models" / ("obj_00000" + std::to_string(id) + ".png")));
  const CliRun det = Pickpose("--threads 2 detect --dataset " + (dir / "piles").string() + " --method lpppf --config " +
                              std::string(PICKPOSE_SOURCE_DIR) + "/data/configs/plank_library.json --out " +
                              (dir / "res.csv").string());
  ASSERT_EQ(det.code, 0) << det.output;
  const CliRun ev = Pickpose("eval --dataset " + (dir / "piles").string() + " --results " + (dir / "res.csv").string());
  ASSERT_EQ(ev.code, 0) << ev.output;
  const nlohmann::json result = EvalResult(ev);
  EXPECT_TRUE(result.contains("image_pick_rate")) << ev.output;
  fs::remove_all(dir);
}

// `model scan` on a real capture of ../shared/data/palletizer: the small box taught from its
// top face's corners (a textured PLY and its RGBA texture written), then found in the other
// capture by `detect --method lpppf` with the shipped box configuration; clicked corners that
// are not the box's, or not four, are refused by name.
TEST(Cli, ModelScanTeachesABoxThatDetectFindsInTheOtherCapture) {
  const std::string pallet = std::string(PICKPOSE_SHARED_DATA) + "/palletizer";
  if (!fs::exists(pallet + "/small_box/raw_depth.png")) GTEST_SKIP() << pallet << " absent";
  const fs::path dir = TempDir("scan");
  const std::string a = pallet + "/medium_box/", b = pallet + "/small_box/";
  const std::string scan = "model scan --mesh " + b + "small_box_mesh.ply --scale 0.001 --rgb " + a +
                           "color_image.png --depth " + a + "raw_depth.png --camera " + a + "intrinsics.json --out " +
                           (dir / "small.ply").string();
  const CliRun taught = Pickpose(scan + " --corners 340,323,441,330,444,396,335,387");
  ASSERT_EQ(taught.code, 0) << taught.output;
  const nlohmann::json j = nlohmann::json::parse(taught.output);
  EXPECT_NEAR(j.at("face_measured_mm")[0].get<double>(), 265, 15) << taught.output;
  EXPECT_GT(j.at("texels_seen").get<int>(), 10000) << taught.output;
  ASSERT_TRUE(fs::exists(dir / "small.png"));
  const CliRun det = Pickpose("--threads 2 detect --method lpppf --config " + std::string(PICKPOSE_SOURCE_DIR) +
                              "/data/configs/boxes.json --roi 105,298,575,479 --model " + (dir / "small.ply").string() +
                              " --scale 0.001 --rgb " + b + "color_image.png --depth " + b + "raw_depth.png --camera " +
                              b + "intrinsics.json");
  ASSERT_EQ(det.code, 0) << det.output;
  const nlohmann::json found = nlohmann::json::parse(det.output);
  ASSERT_FALSE(found.at("detections").empty()) << det.output;
  // The best detection's print agrees with the taught one and it lies on the top layer (its
  // centre 1.55-1.65 m away: on a small box, or, with only this model, the taller medium box:
  // the pipeline test sorts the two with both models).
  EXPECT_GT(found.at("detections")[0].at("appearance_ncc").get<double>(), 0.3) << det.output;
  EXPECT_NEAR(found.at("detections")[0].at("camera_from_object")[11].get<double>(), 1.6, 0.06) << det.output;
  const CliRun floor = Pickpose(scan + " --corners 10,400,60,400,60,440,10,440");
  EXPECT_NE(floor.code, 0);
  EXPECT_NE(floor.output.find("largest face"), std::string::npos) << floor.output;
  const CliRun three = Pickpose(scan + " --corners 340,323,441,330,444,396");
  EXPECT_NE(three.code, 0);
  EXPECT_NE(three.output.find("8 expected"), std::string::npos) << three.output;
  fs::remove_all(dir);
}

// The LPI baseline (Table 2, lpppf/lpi.h) end to end: `detect --dataset --method lpi` on
// simulated piles (BOP CSV with per-image times), one frame, one pick trial; a bad lpi config
// section is refused by name.
TEST(Cli, LpiFindsTheTopBoardOfSimulatedPiles) {
  const fs::path dir = TempDir("lpi");
  const CliRun sim = Pickpose("sim planks --scenes 4 --views 1 --seed 77 --quiet --out " + (dir / "piles").string());
  if (sim.code != 0 && sim.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << sim.output;
  ASSERT_EQ(sim.code, 0) << sim.output;
  const CliRun det = Pickpose("--threads 2 detect --dataset " + (dir / "piles").string() + " --method lpi --out " +
                              (dir / "res.csv").string());
  ASSERT_EQ(det.code, 0) << det.output;
  {
    std::ifstream csv(dir / "res.csv");
    std::string header, row;
    std::getline(csv, header);
    EXPECT_EQ(header, "scene_id,im_id,obj_id,score,R,t,time");
    ASSERT_TRUE(static_cast<bool>(std::getline(csv, row))) << "no estimate";
    EXPECT_GT(std::stod(row.substr(row.rfind(',') + 1)), 0.0) << row;  // the image's wall time
  }
  const CliRun ev = Pickpose("eval --dataset " + (dir / "piles").string() + " --results " + (dir / "res.csv").string());
  ASSERT_EQ(ev.code, 0) << ev.output;
  const nlohmann::json result = EvalResult(ev);
  // docs/planks.md measures LPI on 60 piles; at least 1 of these 4.
  EXPECT_GE(result.at("pick_rate").get<double>(), 0.25) << ev.output;
  const fs::path scene = dir / "piles" / "test" / "000000";
  const std::string frame = "detect --method lpi --rgb " + (scene / "rgb" / "000000.png").string() + " --depth " +
                            (scene / "depth" / "000000.png").string() + " --camera " +
                            (scene / "scene_camera.json").string() + " --image-id 0 --model " +
                            (dir / "piles" / "models" / "obj_000001.ply").string() + " --scale 0.001";
  const CliRun one = Pickpose(frame);
  ASSERT_EQ(one.code, 0) << one.output;
  EXPECT_NE(one.output.find("\"method\": \"lpi\""), std::string::npos) << one.output;
  const std::string no_rgb = frame.substr(0, frame.find(" --rgb ")) + frame.substr(frame.find(" --depth "));
  const CliRun colourless = Pickpose(no_rgb);
  EXPECT_NE(colourless.code, 0);
  EXPECT_NE(colourless.output.find("--rgb"), std::string::npos) << colourless.output;
  { std::ofstream(dir / "bad.json") << "{\"lpi\": {\"neighbours\": 0}}\n"; }
  const CliRun refused = Pickpose(frame + " --config " + (dir / "bad.json").string());
  EXPECT_NE(refused.code, 0);
  EXPECT_NE(refused.output.find("lpi"), std::string::npos) << refused.output;
  EXPECT_NE(refused.output.find("neighbours"), std::string::npos) << refused.output;
  const CliRun trial = Pickpose("--threads 2 trial planks --picks 1 --planks 3 --seed 4 --method lpi --quiet --report " +
                                (dir / "trial.json").string());
  ASSERT_EQ(trial.code, 0) << trial.output;
  std::ifstream in(dir / "trial.json");
  EXPECT_EQ(nlohmann::json::parse(in)["method"], "lpi");
  fs::remove_all(dir);
}

// The last line of a command's output that is a JSON object (log lines may come before it).
nlohmann::json LastJsonLine(const std::string& output) {
  std::size_t end = output.size();
  while (end > 0) {
    const std::size_t start = output.rfind('\n', end - 1);
    const std::size_t b = start == std::string::npos ? 0 : start + 1;
    if (b < output.size() && output[b] == '{') return nlohmann::json::parse(output.substr(b, end - b));
    if (start == std::string::npos) break;
    end = start;
  }
  return nlohmann::json::parse(output);  // throws, showing what came
}

// `train keypoints` (progress, loss CSV, checkpoint, resume) and `keypoints detect` (dataset
// and one-frame modes) on one simulated scene with a tiny network; another mesh is refused.
TEST(Cli, KeypointsTrainResumeAndDetect) {
  const std::string models = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
  if (!fs::exists(models + "/obj_000006.ply")) GTEST_SKIP() << "LM-O models not found in " << models;
  if (Pickpose("keypoints --help").code != 0) GTEST_SKIP() << "built without the keypoint network (libtorch)";
  const fs::path dir = TempDir("keypoints");
  const std::string ds = (dir / "ds").string();
  const CliRun sim = Pickpose("sim objects --models " + models + " --obj-ids 6,8 --clutter 4 --scenes 1 --views 2 --seed 4343 --split train --quiet --out " + ds);
  if (sim.code != 0 && sim.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << sim.output;
  ASSERT_EQ(sim.code, 0) << sim.output;
  const std::string w = (dir / "cat.pkw").string();
  const std::string train = "--threads 1 train keypoints --dataset " + ds + " --obj-ids 6 --models " + models +
                            " --width 4 --blocks 1 --crop-size 32 --batch 4 --out " + w;
  const CliRun t = Pickpose(train + " --epochs 1");
  ASSERT_EQ(t.code, 0) << t.output;
  EXPECT_NE(t.output.find("epoch 1/1"), std::string::npos) << t.output;
  const CliRun r = Pickpose(train + " --epochs 2 --resume " + w + ".ckpt");
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json report = LastJsonLine(r.output);
  EXPECT_EQ(report.at("epochs").get<int>(), 2);
  std::ifstream loss(w + ".loss.csv");
  std::string line;
  int rows = 0;
  while (std::getline(loss, line)) ++rows;
  EXPECT_EQ(rows, 3) << "header + 2 epochs";
  const std::string csv = (dir / "kp.csv").string();
  const CliRun d = Pickpose("--threads 2 keypoints detect --dataset " + ds + " --split train --obj-ids 6 --weights " + w +
                            " --models " + models + " --out " + csv);
  ASSERT_EQ(d.code, 0) << d.output;
  EXPECT_EQ(LastJsonLine(d.output).at("images").get<int>(), 2) << d.output;
  std::ifstream in(csv);
  std::getline(in, line);
  EXPECT_EQ(line, "scene_id,im_id,obj_id,score,R,t,time");
  // One frame, with an overlay.
  const std::string rgb = ds + "/train/000000/rgb/000000.png", overlay = (dir / "overlay.png").string();
  const CliRun one = Pickpose("keypoints detect --rgb " + rgb + " --camera " + ds + "/camera.json --model " + models +
                              "/obj_000006.ply --weights " + w + " --overlay " + overlay);
  ASSERT_EQ(one.code, 0) << one.output;
  const nlohmann::json j = LastJsonLine(one.output);  // after any Ceres log line
  EXPECT_GE(j.at("score").get<double>(), 0.0);
  EXPECT_LE(j.at("score").get<double>(), 1.0);
  EXPECT_EQ(j.at("obj_id").get<int>(), 6);
  if (j.at("found").get<bool>()) {
    EXPECT_TRUE(j.contains("mask_check"));
  }
  EXPECT_TRUE(fs::exists(overlay));
  // The simulator's re-exported mesh, and the driller, are other meshes: refused, naming them.
  const CliRun other = Pickpose("keypoints detect --rgb " + rgb + " --camera " + ds + "/camera.json --model " + models +
                                "/obj_000008.ply --weights " + w);
  EXPECT_EQ(other.code, 1);
  EXPECT_NE(other.output.find("sha256"), std::string::npos) << other.output;
  EXPECT_NE(other.output.find("obj_000008.ply"), std::string::npos) << other.output;
  // `detect --method keypoints` is the same command.
  const CliRun routed = Pickpose("detect --method keypoints --rgb " + rgb + " --camera " + ds + "/camera.json --model " +
                                 models + "/obj_000006.ply --weights " + w);
  EXPECT_EQ(routed.code, 0) << routed.output;
  EXPECT_NE(routed.output.find("\"obj_id\":6"), std::string::npos) << routed.output;
  EXPECT_FALSE(j.at("score_calibrated").get<bool>());
  // Two objects on 2 threads (one per thread) write the rows of 1 thread (the time column aside).
  const auto rows_without_time = [](const std::string& path) {
    std::ifstream f(path);
    std::vector<std::string> out;
    for (std::string row; std::getline(f, row);) out.push_back(row.substr(0, row.rfind(',')));
    return out;
  };
  const std::string driller = std::string(PICKPOSE_SOURCE_DIR) + "/data/weights/keypoints_obj_000008.pkw";
  std::vector<std::vector<std::string>> by_threads;
  for (int threads : {1, 2}) {
    const std::string out = (dir / ("two_" + std::to_string(threads) + ".csv")).string();
    const CliRun two = Pickpose("--threads " + std::to_string(threads) + " keypoints detect --dataset " + ds +
                                " --split train --obj-ids 6,8 --weights " + w + "," + driller + " --models " + models +
                                " --out " + out);
    ASSERT_EQ(two.code, 0) << two.output;
    by_threads.push_back(rows_without_time(out));
  }
  EXPECT_EQ(by_threads[0], by_threads[1]);
  EXPECT_GT(by_threads[0].size(), 1u);
  // The score calibration: weights without one cannot be tested; a fit needs right and wrong
  // poses, which two frames and a 2-epoch network may not give (then a clear refusal).
  const std::string calibrated = (dir / "cat_cal.pkw").string();
  const CliRun untested = Pickpose("calibrate keypoints --dataset " + ds + " --split train --obj-ids 6 --weights " + w +
                                   " --models " + models + " --test");
  EXPECT_EQ(untested.code, 1);
  EXPECT_NE(untested.output.find("carry no score calibration"), std::string::npos) << untested.output;
  const CliRun cal = Pickpose("calibrate keypoints --dataset " + ds + " --split train --obj-ids 6 --weights " + w +
                              " --models " + models + " --out " + calibrated);
  if (cal.code == 0) {
    const CliRun calibrated_one = Pickpose("keypoints detect --rgb " + rgb + " --camera " + ds + "/camera.json --model " +
                                           models + "/obj_000006.ply --weights " + calibrated);
    ASSERT_EQ(calibrated_one.code, 0) << calibrated_one.output;
    EXPECT_TRUE(LastJsonLine(calibrated_one.output).at("score_calibrated").get<bool>());
  } else {
    EXPECT_EQ(cal.code, 1);
    EXPECT_TRUE(cal.output.find("poses are correct") != std::string::npos ||
                cal.output.find("no detections") != std::string::npos)
        << cal.output;
  }
  fs::remove_all(dir);
}

namespace {

TEST(Cli, JudgeTellsObjectsFromPhotosOnASimulatedScene) {
  const std::string models = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
  if (!fs::exists(models + "/obj_000006.ply")) GTEST_SKIP() << "LM-O models not found in " << models;
  const fs::path dir = TempDir("judge");
  const std::string ds = (dir / "ds").string();
  const CliRun sim = Pickpose("sim objects --models " + models + " --obj-ids 6 --photos 3 --scenes 1 --views 1 --seed 4444 "
                              "--camera kg3 --distance 0.6 --quiet --out " + ds);
  if (sim.code != 0 && sim.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << sim.output;
  ASSERT_EQ(sim.code, 0) << sim.output;
  ASSERT_TRUE(fs::exists(dir / "ds" / "test" / "000000" / "scene_photo_objects.json"));
  const std::string report = (dir / "judge.json").string();
  const CliRun run = Pickpose("judge --dataset " + ds + " --obj-ids 6 --method both --report " + report);
  ASSERT_EQ(run.code, 0) << run.output;
  EXPECT_NE(run.output.find("agreement"), std::string::npos) << run.output;
  std::ifstream in(report);
  const nlohmann::json j = nlohmann::json::parse(in);
  const nlohmann::json& a = j.at("agreement").at("result");
  EXPECT_EQ(a.at("objects").get<int>(), 1);
  EXPECT_GE(a.at("photos").get<int>(), 1);
  EXPECT_EQ(a.at("object_accuracy").get<double>(), 100.0) << run.output;
  EXPECT_EQ(a.at("photo_accuracy").get<double>(), 100.0) << run.output;
  EXPECT_EQ(j.at("slices").at("options").at("slices").get<int>(), 10);
  EXPECT_EQ(j.at("candidates").size(), static_cast<std::size_t>(a.at("objects").get<int>() + a.at("photos").get<int>()));

  const CliRun bad = Pickpose("judge --dataset " + ds + " --method votes");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("--method"), std::string::npos) << bad.output;
  const CliRun missing = Pickpose("judge --dataset " + (dir / "nothing").string());
  EXPECT_NE(missing.code, 0);
  EXPECT_NE(missing.output.find("nothing"), std::string::npos) << missing.output;
}


// Runs pickpose under a file size limit (bash's ulimit -f, KiB): writes past it fail with EFBIG
// as they would with ENOSPC on a full disk (SIGXFSZ ignored). Works as root, which CI is, unlike
// a read-only folder; no mount or tmpfs needed.
CliRun PickposeWithDiskLimit(int kib, const std::string& args) {
  return RunShell("bash -c \"trap '' XFSZ; ulimit -f " + std::to_string(kib) + "; exec " +
                  std::string(PICKPOSE_BINARY_DIR) + "/bin/pickpose " + args + "\" 2>&1");
}

// An output that cannot be written (its parent is a regular file: refused even for root) fails
// at once with a message naming the path, before any simulation or training, and leaves nothing.
TEST(Cli, UnwritableOutputsFailAtOnceAndLeaveNothing) {
  const fs::path dir = TempDir("unwritable");
  const fs::path blocker = dir / "a_file";
  std::ofstream(blocker) << "not a folder";
  struct Case { std::string args, out; };
  std::vector<Case> cases = {
      {"sim planks --scenes 1 --views 1 --quiet --out " + (blocker / "ds").string(), (blocker / "ds").string()},
      {"trial planks --picks 1 --planks 3 --method truth --quiet --report " + (blocker / "r.json").string(), (blocker / "r.json").string()},
      {"trial planks --picks 1 --planks 3 --method truth --quiet --records " + (blocker / "r.jsonl").string(), (blocker / "r.jsonl").string()}};
  if (Pickpose("train patches --help").code == 0)
    cases.push_back({"train patches --epochs 1 --out " + (blocker / "w.pae").string(), (blocker / "w.pae").string()});
  for (const Case& c : cases) {
    const auto start = std::chrono::steady_clock::now();
    const CliRun r = Pickpose(c.args);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_NE(r.code, 0) << c.args;
    EXPECT_NE(r.output.find("cannot"), std::string::npos) << c.args << ": " << r.output;
    EXPECT_NE(r.output.find(c.out), std::string::npos) << c.args << ": " << r.output;
    EXPECT_LT(seconds, 20) << c.args << ": fails before the work, not after";
  }
  EXPECT_TRUE(fs::is_regular_file(blocker));
  fs::remove_all(dir);
}

// A disk that fills during `sim`: a clear error, no dataset at --out (not even a partial one that
// BopDataset would open), the staging folder removed; a dataset written before survives a
// failed re-run to the same folder.
TEST(Cli, FullDiskDuringSimLeavesNoDatasetLookingComplete) {
  const fs::path dir = TempDir("full_sim");
  const std::string ds = (dir / "ds").string(), args = "sim planks --scenes 2 --views 1 --planks 3 --seed 5 --quiet --out " + ds;
  const CliRun full = PickposeWithDiskLimit(300, args);
  if (full.code != 0 && full.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << full.output;
  EXPECT_NE(full.code, 0) << full.output;
  EXPECT_NE(full.output.find("write"), std::string::npos) << full.output;
  EXPECT_FALSE(fs::exists(ds)) << "a failed run left " << ds;
  EXPECT_FALSE(fs::exists(ds + ".partial")) << "the staging folder was not removed";
  const CliRun good = Pickpose("sim planks --scenes 1 --views 1 --planks 3 --seed 5 --quiet --out " + ds);
  ASSERT_EQ(good.code, 0) << good.output;
  ASSERT_TRUE(fs::exists(fs::path(ds) / "test" / "000000" / "scene_gt.json"));
  const CliRun again = PickposeWithDiskLimit(300, args);
  EXPECT_NE(again.code, 0) << again.output;
  EXPECT_TRUE(fs::exists(fs::path(ds) / "test" / "000000" / "scene_gt.json")) << "the earlier dataset was damaged";
  EXPECT_FALSE(fs::exists(fs::path(ds) / "test" / "000001")) << "half of the failed run leaked into the dataset";
  // Another split into the same folder keeps the first.
  const CliRun train = Pickpose("sim planks --scenes 1 --views 1 --planks 3 --seed 6 --split train --quiet --out " + ds);
  ASSERT_EQ(train.code, 0) << train.output;
  EXPECT_TRUE(fs::exists(fs::path(ds) / "test" / "000000" / "scene_gt.json"));
  EXPECT_TRUE(fs::exists(fs::path(ds) / "train" / "000000" / "scene_gt.json"));
  // A folder that is not a dataset is never replaced.
  fs::create_directories(dir / "mine");
  std::ofstream(dir / "mine" / "notes.txt") << "keep me";
  const CliRun foreign = Pickpose("sim planks --scenes 1 --views 1 --planks 3 --quiet --out " + (dir / "mine").string());
  EXPECT_NE(foreign.code, 0);
  EXPECT_NE(foreign.output.find("not a dataset folder"), std::string::npos) << foreign.output;
  EXPECT_TRUE(fs::exists(dir / "mine" / "notes.txt"));
  fs::remove_all(dir);
}

// A disk that fills during `train` (each file limited to 300 KiB: the tiny network's checkpoint,
// about 560 KiB, is the first write past it): a clear error, and neither the weights, the
// checkpoint, the loss curve nor any staging file is left under the output's name.
TEST(Cli, FullDiskDuringTrainLeavesNoWeights) {
  if (Pickpose("train patches --help").code != 0) GTEST_SKIP() << "built without the learn module (libtorch)";
  const fs::path dir = TempDir("full_train");
  const std::string w = (dir / "w.pae").string();
  const std::string args = "--threads 1 train patches --epochs 2 --width 8 --code-dim 16 --view-pairs 0 --scans 16 "
                           "--boards 1 --batch 8 --quiet --out " + w;
  const CliRun full = PickposeWithDiskLimit(300, args);
  EXPECT_NE(full.code, 0) << full.output;
  EXPECT_NE(full.output.find("write error"), std::string::npos) << full.output;
  EXPECT_NE(full.output.find(w + ".ckpt"), std::string::npos) << "the message names the file: " << full.output;
  for (const auto& entry : fs::directory_iterator(dir)) ADD_FAILURE() << "left behind: " << entry.path();
  const CliRun good = Pickpose(args);  // the same command with room succeeds
  ASSERT_EQ(good.code, 0) << good.output;
  for (const std::string& f : {w, w + ".ckpt", w + ".loss.csv"}) EXPECT_TRUE(fs::exists(f)) << f;
  fs::remove_all(dir);
}

// A disk that fills during `sim calib`: a clear error, no capture folder (not even a partial
// one) under --out; an earlier capture set survives a failed re-run to the same folder.
TEST(Cli, FullDiskDuringSimCalibLeavesNoCaptures) {
  if (Pickpose("sim calib --help").code != 0) GTEST_SKIP() << "built without the calib module";
  const fs::path dir = TempDir("full_calib");
  const std::string set = (dir / "set").string(), args = "sim calib --captures 3 --seed 2 --out " + set;
  const CliRun full = PickposeWithDiskLimit(64, args);
  if (full.code != 0 && full.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << full.output;
  EXPECT_NE(full.code, 0) << full.output;
  EXPECT_NE(full.output.find("write"), std::string::npos) << full.output;
  EXPECT_FALSE(fs::exists(set)) << "a failed run left " << set;
  EXPECT_FALSE(fs::exists(set + ".partial")) << "the staging folder was not removed";
  const CliRun good = Pickpose(args);
  ASSERT_EQ(good.code, 0) << good.output;
  const CliRun again = PickposeWithDiskLimit(64, args);
  EXPECT_NE(again.code, 0) << again.output;
  for (const char* f : {"poses.json", "camera.json", "ground_truth.json", "images/000002.png"})
    EXPECT_TRUE(fs::exists(fs::path(set) / f)) << f << ": the earlier capture set was damaged";
  fs::remove_all(dir);
}

// `trial objects` (the PVNet paper's loop) with the simulator's poses: a report with the issue's
// fields, one record per pick with the photo fields, and bad options refused by name.
// Width and height of a PNG file from its IHDR chunk ((0, 0) when it is not a PNG).
std::pair<int, int> ReadPngSize(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char b[24] = {};
  if (!in.read(reinterpret_cast<char*>(b), 24) || b[1] != 'P' || b[2] != 'N' || b[3] != 'G') return {0, 0};
  const auto be32 = [&](int at) { return (b[at] << 24) | (b[at + 1] << 16) | (b[at + 2] << 8) | b[at + 3]; };
  return {be32(16), be32(20)};
}

TEST(Cli, SimPackagingWritesAModelsFolderAndRefusesAnUnwritableOne) {
  if (Pickpose("sim packaging --help").code != 0) GTEST_SKIP() << "built without the simulator's generator";
  const fs::path dir = TempDir("packaging");
  const CliRun r = Pickpose("sim packaging --out " + (dir / "models").string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("can"), std::string::npos) << r.output;
  for (const char* f : {"models_info.json", "obj_000001.ply", "obj_000001.png", "obj_000002.ply", "obj_000003.ply"})
    EXPECT_TRUE(fs::exists(dir / "models" / f)) << f;
  std::ofstream(dir / "file") << "x";
  const CliRun bad = Pickpose("sim packaging --out " + (dir / "file" / "models").string());
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("cannot create"), std::string::npos) << bad.output;
}

// `trial reach`: the Gen3 with the 2F-85 reaches 0.5 m out from straight above at every yaw and
// 0.8 m at none; the report holds the grid; a bad gripper or region is refused by name.
TEST(Cli, TrialReachMapsWhereTheArmReachesFromAbove) {
  if (Pickpose("trial reach --help").code != 0) GTEST_SKIP() << "built without trial";
  const fs::path dir = TempDir("reach");
  const std::string report = (dir / "reach.json").string(), png = (dir / "reach.png").string();
  const CliRun r = Pickpose("trial reach --region 0.5,0,0.8,0 --step 0.3 --yaws 4 --pregrasp 0.1 --report " + report + " --map " + png);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("#."), std::string::npos) << r.output;
  std::ifstream in(report);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("reached"), nlohmann::json::parse("[4, 0]")) << j.dump();
  EXPECT_EQ(j.at("xs").size(), 2u);
  EXPECT_GT(ReadPngSize(png).first, 0);
  const CliRun bad = Pickpose("trial reach --gripper magnet");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("magnet"), std::string::npos) << bad.output;
  const CliRun region = Pickpose("trial reach --region 0.8,0,0.5,0");
  EXPECT_NE(region.code, 0);
  EXPECT_NE(region.output.find("region"), std::string::npos) << region.output;
  fs::remove_all(dir);
}

// The keypoint network as the objects' recogniser: the shipped cat weights run in the loop (its
// records name the method; every candidate is judged), and an object without shipped weights is
// refused naming it.
TEST(Cli, TrialObjectsRunsTheKeypointRecogniser) {
  const std::string models = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
  if (!fs::exists(models + "/models_info.json")) GTEST_SKIP() << "LM-O models not found in " << models;
  if (Pickpose("trial objects --help").code != 0) GTEST_SKIP() << "built without trial objects (judge, pipeline)";
  if (Pickpose("train keypoints --help").code != 0) GTEST_SKIP() << "built without the keypoint network (libtorch)";
  const fs::path dir = TempDir("trial_keypoints");
  const std::string report = (dir / "r.json").string(), records = (dir / "r.jsonl").string();
  CliRun r = Pickpose("--threads 2 trial objects --models " + models + " --obj-ids 6 --picks 1 --seed 101 --photos 2 " +
                      "--method keypoints --quiet --report " + report + " --records " + records);
  if (r.code != 0 && r.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << r.output;
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(report);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("method"), "keypoints") << j.dump();
  EXPECT_EQ(j.at("picks").get<int>(), 1);
  std::ifstream rec(records);
  std::string line;
  ASSERT_TRUE(static_cast<bool>(std::getline(rec, line)));
  EXPECT_EQ(nlohmann::json::parse(line).at("method"), "keypoints") << line;
  r = Pickpose("trial objects --models " + models + " --obj-ids 1 --picks 1 --method keypoints --quiet");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("no shipped weights for obj 1"), std::string::npos) << r.output;
  fs::remove_all(dir);
}

TEST(Cli, TrialObjectsWritesTheReportAndRecords) {
  const std::string models = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
  if (!fs::exists(models + "/models_info.json")) GTEST_SKIP() << "LM-O models not found in " << models;
  if (Pickpose("trial objects --help").code != 0) GTEST_SKIP() << "built without trial objects (judge, pipeline)";
  const fs::path dir = TempDir("trial_objects");
  const std::string report = (dir / "r.json").string(), records = (dir / "r.jsonl").string();
  const std::string map = (dir / "map.png").string();
  const fs::path frames = dir / "frames";
  const CliRun r = Pickpose("trial objects --models " + models + " --obj-ids 9 --picks 2 --seed 7 --photos 2 --method truth --quiet --report " +
                            report + " --records " + records + " --map " + map + " --frames " + frames.string());
  if (r.code != 0 && r.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << r.output;
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(report);
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* k : {"picks", "recognition_rate", "grasp_success_rate", "photo_detections", "photo_rejection_rate",
                        "photos_grasped", "mean_cycle_s"})
    EXPECT_TRUE(j.contains(k)) << k << " missing from " << j.dump();
  EXPECT_EQ(j.at("picks").get<int>(), 2);
  EXPECT_GE(j.at("grasp_success_rate").get<double>(), 0.5) << j.dump();
  EXPECT_EQ(ReadPngSize(map), std::make_pair(450, 300)) << "the table's view, 500 px per metre";
  std::ifstream rec(records);
  std::string line;
  int n = 0;
  while (std::getline(rec, line)) {
    const nlohmann::json p = nlohmann::json::parse(line);
    EXPECT_TRUE(p.contains("photo_candidates") && p.contains("verify")) << line;
    ++n;
  }
  EXPECT_EQ(n, 2);
  // --frames: the preset view of each pick as a BOP dataset with the table's truth at the capture.
  EXPECT_TRUE(fs::exists(frames / "models" / "models_info.json"));
  EXPECT_TRUE(fs::exists(frames / "camera.json"));
  const fs::path scene = frames / "test" / "000000";
  for (const char* f : {"rgb/000000.png", "rgb/000001.png", "depth/000000.png", "depth/000001.png"})
    EXPECT_EQ(ReadPngSize((scene / f).string()), std::make_pair(640, 480)) << f;
  std::ifstream gt_in(scene / "scene_gt.json"), photos_in(scene / "scene_photos.json");
  const nlohmann::json gt = nlohmann::json::parse(gt_in), photos = nlohmann::json::parse(photos_in);
  int ducks = 0;
  for (const auto& inst : gt.at("0")) ducks += inst.at("obj_id").get<int>() == 9;
  EXPECT_EQ(ducks, 2) << gt.dump() << " (two real ducks on the first table)";
  EXPECT_EQ(photos.at("0").size(), 2u) << photos.dump();
  std::ifstream photo_objects_in(scene / "scene_photo_objects.json");
  const nlohmann::json photo_objects = nlohmann::json::parse(photo_objects_in);
  ASSERT_EQ(photo_objects.at("0").size(), 2u) << photo_objects.dump();
  for (int k = 0; k < 2; ++k) {  // the card lies flat on the table; the object it shows is another pose
    EXPECT_EQ(photo_objects.at("0")[k].at("obj_id"), photos.at("0")[k].at("obj_id"));
    EXPECT_NE(photo_objects.at("0")[k].at("cam_R_m2c"), photos.at("0")[k].at("cam_R_m2c"));
  }
  EXPECT_LE(gt.at("1").size(), gt.at("0").size()) << "a pick takes an object away";
  const CliRun bad = Pickpose("trial objects --models " + models + " --obj-ids 9 --picks 1 --method lpppf --quiet");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("lpppf"), std::string::npos) << bad.output;
  const CliRun unknown = Pickpose("trial objects --models " + models + " --obj-ids 77 --picks 1 --method truth --quiet");
  EXPECT_NE(unknown.code, 0);
  EXPECT_NE(unknown.output.find("77"), std::string::npos) << unknown.output;
  fs::remove_all(dir);
}

// A disk that fills during `trial`: a clear error; neither the report nor the records exist
// under their names (a killed or failed shard is never merged as if finished).
TEST(Cli, FullDiskDuringTrialLeavesNoReport) {
  const fs::path dir = TempDir("full_trial");
  const std::string report = (dir / "r.json").string(), records = (dir / "r.jsonl").string();
  const CliRun r = PickposeWithDiskLimit(64, "trial planks --picks 1 --planks 3 --seed 3 --method truth --quiet --report " +
                                                 report + " --records " + records + " --pictures " + (dir / "pics").string());
  if (r.code != 0 && r.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << r.output;
  EXPECT_NE(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("write"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(report));
  EXPECT_FALSE(fs::exists(records));
  if (fs::exists(dir / "pics")) {  // pictures written before the disk filled are whole, none staged
    for (const auto& entry : fs::directory_iterator(dir / "pics")) {
      EXPECT_EQ(entry.path().extension(), ".png") << "left behind: " << entry.path();
    }
  }
  fs::remove_all(dir);
}

}  // namespace
// `sim calib` then `calibrate handeye` (docs/calibration.md): the written mounting agrees with
// ground_truth.json (which the calibration never reads) within 1 mm and 0.1 degrees; `all` lists
// every method; bad input is an error with exit status 1.
TEST(Cli, SimCalibThenCalibrateHandEyeRecoversTheMounting) {
  if (Pickpose("sim calib --help").code != 0) GTEST_SKIP() << "built without the calib module";
  const fs::path dir = TempDir("handeye");
  const std::string set = (dir / "set").string();
  const CliRun sim = Pickpose("sim calib --captures 12 --seed 2 --hand-from-camera 0.01,0.06,0.03,4,-6,9 --out " + set);
  if (sim.code != 0 && sim.output.find("EGL") != std::string::npos) GTEST_SKIP() << "no OpenGL here: " << sim.output;
  ASSERT_EQ(sim.code, 0) << sim.output;
  const std::string args =
      "calibrate handeye --images " + set + "/images --poses " + set + "/poses.json --camera " + set + "/camera.json";
  const CliRun run = Pickpose(args + " --method all --out " + (dir / "he.json").string());
  ASSERT_EQ(run.code, 0) << run.output;
  for (const char* m : {"tsai", "park", "horaud", "andreff", "daniilidis"})
    EXPECT_NE(run.output.find(m), std::string::npos) << m << " missing from:\n" << run.output;
  std::ifstream report_in(dir / "he.json"), truth_in(fs::path(set) / "ground_truth.json");
  const nlohmann::json report = nlohmann::json::parse(report_in), truth = nlohmann::json::parse(truth_in);
  ASSERT_EQ(report.at("methods").size(), 5u);
  EXPECT_EQ(report.at("images").size(), 12u);
  for (const auto& m : report.at("methods")) {
    const auto& est = m.at("hand_from_camera");
    const auto& gt = truth.at("hand_from_camera");
    double dt = 0, trace = 0;
    for (int i = 0; i < 3; ++i) dt += std::pow(est.at("t")[i].get<double>() - gt.at("t")[i].get<double>(), 2);
    for (int i = 0; i < 3; ++i)  // trace(R_gt^T R_est)
      for (int k = 0; k < 3; ++k) trace += gt.at("R")[3 * k + i].get<double>() * est.at("R")[3 * k + i].get<double>();
    const double angle_deg = std::acos(std::clamp((trace - 1) / 2, -1.0, 1.0)) * 180 / M_PI;
    EXPECT_LT(std::sqrt(dt) * 1000, 1.0) << m.at("method");
    EXPECT_LT(angle_deg, 0.1) << m.at("method");
  }

  // Options from a config file (sections handeye, handeye_refine, calib_corners).
  { std::ofstream(dir / "cell.json") << R"({"handeye": {"min_captures": 20}})"; }
  CliRun cfg = Pickpose(args + " --config " + (dir / "cell.json").string());
  EXPECT_EQ(cfg.code, 1) << cfg.output;
  EXPECT_NE(cfg.output.find("found in 12 of 12 images, at least 20 needed"), std::string::npos) << cfg.output;

  // Bad input: a missing folder, a malformed poses file, one pose too few.
  CliRun bad = Pickpose("calibrate handeye --images " + (dir / "nope").string() + " --poses " + set +
                        "/poses.json --camera " + set + "/camera.json");
  EXPECT_EQ(bad.code, 1) << bad.output;
  EXPECT_NE(bad.output.find("pickpose: error:"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("nope"), std::string::npos) << bad.output;
  { std::ofstream(dir / "broken.json") << "{\"poses\": [{\"R\": [1, 0, 0], \"t\": [0, 0, 0]}"; }
  bad = Pickpose("calibrate handeye --images " + set + "/images --poses " + (dir / "broken.json").string() +
                 " --camera " + set + "/camera.json");
  EXPECT_EQ(bad.code, 1) << bad.output;
  EXPECT_NE(bad.output.find("broken.json"), std::string::npos) << bad.output;
  {
    std::ifstream in(fs::path(set) / "poses.json");
    nlohmann::json poses = nlohmann::json::parse(in);
    poses["poses"].erase(poses["poses"].size() - 1);
    std::ofstream(dir / "short.json") << poses.dump();
  }
  bad = Pickpose("calibrate handeye --images " + set + "/images --poses " + (dir / "short.json").string() +
                 " --camera " + set + "/camera.json");
  EXPECT_EQ(bad.code, 1) << bad.output;
  EXPECT_NE(bad.output.find("12 images but"), std::string::npos) << bad.output;
  fs::remove_all(dir);
}
