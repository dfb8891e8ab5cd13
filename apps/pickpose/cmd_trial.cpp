// pickpose trial planks | merge: closed-loop pick trials in the physics simulator (trial/).
#if defined(PICKPOSE_HAS_TRIAL) && defined(PICKPOSE_HAS_PPF)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/io/config.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/output.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/trial/plank_trial.h"
#include "pickpose/grasp/parallel_jaw.h"
#include "pickpose/grasp/suction.h"
#include "pickpose/sim/arm.h"
#include "pickpose/trial/records.h"
#include "trial_cli.h"
#if defined(PICKPOSE_TRIAL_OBJECTS)  // trial_cli.h
#include "pickpose/io/bop.h"
#include "pickpose/sim/generator.h"  // ParseIdList
#endif

namespace pickpose::app {
namespace {

struct TrialArgs {
  PlankTrialOptions trial;
  std::string weights;   // lpppf: patch autoencoder
  std::string shard;     // "I/N"
  std::string records, report, map, config, pictures;
  bool quiet = false;
};

// "I/N" -> (I, N), 0 <= I < N.
std::pair<int, int> ParseShard(const std::string& text) {
  const auto slash = text.find('/');
  int i = -1, n = 0;
  try {
    Require(slash != std::string::npos, "");
    std::size_t a = 0, b = 0;
    i = std::stoi(text.substr(0, slash), &a);
    n = std::stoi(text.substr(slash + 1), &b);
    Require(a == slash && b == text.size() - slash - 1, "");
  } catch (...) {
    Fail("--shard '", text, "': expected I/N (e.g. 0/4)");
  }
  Require(n >= 1 && i >= 0 && i < n, "--shard '", text, "': need 0 <= I < N");
  return {i, n};
}

void PrintSummary(const TrialSummary& s) {
  std::printf("%-10s %6s %9s %12s %14s %10s\n", "method", "picks", "piles", "recognition", "grasp success", "cycle s");
  std::printf("%-10s %6d %9d %12.3f %14.3f %10.3f\n", s.method.c_str(), s.picks, s.piles, s.recognition_rate,
              s.grasp_success_rate, s.mean_cycle_s);
  std::printf("grasps made %d, held %d (%.3f of the grasps made)\n", s.grasps, s.successes, s.success_per_grasp);
  std::printf("outcomes:");
  for (const auto& [k, v] : s.outcomes) std::printf(" %s %d", k.c_str(), v);
  if (s.pushes > 0) std::printf("; pushes %d (the pile rearranged when nothing was graspable)", s.pushes);
  std::printf("\n");
}

// Staged and renamed (io/output.h): a report is there complete or not at all.
void WriteReport(const std::string& path, const nlohmann::json& j) {
  {
    std::ofstream out(StagingPath(path));
    Require(out.good(), path, ": cannot write the report");
    out << j.dump(2) << "\n";
    out.close();
    Require(out.good(), path, ": write failed (disk full?)");
  }
  CommitStaged(path);
}

// Per-pick records written to "<records>.partial" and renamed when the trial ends: a killed
// run's records are never taken for a finished shard by `trial merge`.
class RecordsFile {
 public:
  explicit RecordsFile(const std::string& path) : path_(path) {
    if (path_.empty()) return;
    out_.open(StagingPath(path_));
    Require(out_.good(), path_, ": cannot write the records");
  }
  void Write(const PickRecord& r) {
    if (!out_.is_open()) return;
    out_ << RecordToJson(r).dump() << "\n";
    out_.flush();
    Require(out_.good(), path_, ": write failed");
  }
  void Commit() {
    if (!out_.is_open()) return;
    out_.close();
    Require(out_.good(), path_, ": write failed (disk full?)");
    CommitStaged(path_);
  }

 private:
  std::string path_;
  std::ofstream out_;
};

// The progress bar of a trial: picks done and held so far.
std::function<void(int, int)> ProgressBar(bool quiet, const std::vector<PickRecord>& all) {
  return [quiet, &all](int done, int n) {
    if (quiet) return;
    const int width = 30, filled = n > 0 ? done * width / n : width;
    int ok = 0;
    for (const auto& r : all) ok += r.success ? 1 : 0;
    std::fprintf(stderr, "\r[%s%s] %d/%d picks, %d held", std::string(filled, '#').c_str(),
                 std::string(width - filled, '.').c_str(), done, n, ok);
    if (done == n) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  };
}

void RunPlanks(TrialArgs& a) {
  nlohmann::json config = nlohmann::json::object();
  if (!a.config.empty()) config = ReadConfigFile(a.config);
  ApplyPlankTrialConfig(config, a.config, a.trial);
  int shard = 0, shards = 1;
  if (!a.shard.empty()) std::tie(shard, shards) = ParseShard(a.shard);
  const int total = a.trial.picks;
  Require(total >= shards, "--picks ", total, " is smaller than the ", shards, " shards");
  // Shard I of N: its share of the picks on piles of its own (pile indices I * 1000000 + k).
  a.trial.picks = total / shards + (shard < total % shards ? 1 : 0);
  a.trial.first_pile = shard * 1000000;
  RequireValid(a.trial, "trial planks");
  // Before the cell is built and the first pile settles: an unwritable output fails at once.
  for (const std::string* out : {&a.records, &a.report, &a.map}) {
    if (!out->empty()) RequireWritableOutput(*out);
  }
  if (!a.pictures.empty()) RequireWritableOutput((std::filesystem::path(a.pictures) / "pick_000000.png").string());
  PlankCell cell(a.trial.cell, a.trial.seed);
  PlankRecognizer recognize;
  if (a.trial.method == "truth") {
    // Diagnostic only: the true poses of the planks in the bin, highest first, read from the
    // simulator, so that the grasping stages (planning, physics) are measured alone (an ideal
    // recogniser that finds every board). Never a controller's input. Like a recogniser it sees
    // no board the controller has cut out of the depth (its centre's pixel at 0), so its later
    // rounds offer the next boards down.
    recognize = [&cell](const RgbdFrame& frame) {
      std::vector<PlankTruth> planks = cell.Planks();
      std::stable_sort(planks.begin(), planks.end(), [](const PlankTruth& x, const PlankTruth& y) {
        return x.base_from_plank.translation().z() > y.base_from_plank.translation().z();
      });
      std::vector<PoseCandidate> out;
      for (const auto& p : planks) {
        const Pose camera_from_plank = cell.view().base_from_camera.inverse() * p.base_from_plank;
        const Vec3d c = camera_from_plank.translation();
        const Vec2d px = frame.intrinsics.Project(c);
        const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
        if (c.z() > 0 && u >= 0 && v >= 0 && u < frame.depth.width && v < frame.depth.height && !(frame.depth.At(u, v) > 0))
          continue;  // cut out
        out.push_back({camera_from_plank, 1.0});
      }
      return out;
    };
  } else {
    recognize = MakePlankRecognizer(a.trial.method, a.weights, cell.model(), config, a.config);
  }
  RecordsFile records(a.records);
  std::vector<PickRecord> all;
  const auto on_record = [&](const PickRecord& r) {
    all.push_back(r);
    records.Write(r);
  };
  const auto progress = ProgressBar(a.quiet, all);
  const Bounds bounds = ComputeBounds(cell.model().vertices);
  if (!a.pictures.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.pictures, ec);
    Require(!ec, a.pictures, ": cannot create the pictures folder (", ec.message(), ")");
  }
  const PickObserver on_pick = [&](const Observation& obs, const PickDecision& d, const PickRecord& r) {
    if (a.pictures.empty()) return;
    char name[32];
    std::snprintf(name, sizeof(name), "pick_%06d.png", r.pick);
    // Each picture staged and renamed: a full disk never leaves a truncated one.
    WriteFileStaged((std::filesystem::path(a.pictures) / name).string(),
                    EncodePng(PickPicture(obs, d, r, bounds, a.trial.controller.gripper)));
  };
  const TrialSummary s = RunPlankTrial(cell, a.trial, recognize, on_record, progress, {}, on_pick);
  records.Commit();
  PrintSummary(s);
  nlohmann::json j = SummaryToJson(s);
  j["seed"] = a.trial.seed;
  j["shard"] = a.shard.empty() ? "0/1" : a.shard;
  j["planks_per_pile"] = a.trial.cell.planks;
  j["textures"] = a.trial.cell.textures_dir;
  j["renderer"] = cell.renderer();
  if (!a.report.empty()) WriteReport(a.report, j);
  if (!a.map.empty()) WriteWorkspaceMap(a.map, all);
}

#if defined(PICKPOSE_TRIAL_OBJECTS)
struct ObjectTrialArgs {
  ObjectTrialOptions trial;
  std::string obj_ids = "6", models, shard, records, report, config, cache_dir, map, pictures, frames;
  bool quiet = false;
};

// `trial objects --frames DIR`: the preset view of every pick as a BOP dataset, so that a pick the
// recogniser failed can be run again with `pickpose detect --dataset DIR` and scored with `eval`:
// DIR/models (a copy of the cell's models), DIR/camera.json, and per shard I a scene
// DIR/test/00000I with rgb/ and depth/ (image id = the pick within the shard; depth in mm),
// scene_camera.json (the camera in the robot's base frame as BOP's world), scene_gt.json (every
// real object on the table at the capture, targets and others), scene_photos.json (the printed
// cards) and scene_photo_objects.json (the objects as the prints show them).
class BopFrameWriter {
 public:
  BopFrameWriter(const std::string& dir, const std::string& models_dir, int shard) : dir_(dir) {
    if (dir_.empty()) return;
    namespace fs = std::filesystem;
    scene_dir_ = (fs::path(dir_) / "test" / Id6(shard)).string();
    std::error_code ec;
    for (const char* sub : {"rgb", "depth"}) fs::create_directories(fs::path(scene_dir_) / sub, ec);
    Require(!ec, scene_dir_, ": cannot create the frames folder (", ec.message(), ")");
    const fs::path models = fs::path(dir_) / "models";
    if (!fs::exists(models / "models_info.json")) {
      fs::create_directories(models, ec);
      for (const auto& e : fs::directory_iterator(models_dir, ec))
        if (e.is_regular_file()) fs::copy_file(e.path(), models / e.path().filename(), fs::copy_options::skip_existing, ec);
      Require(!ec, models.string(), ": cannot copy the models (", ec.message(), ")");
    }
  }
  void Write(int pick, const Observation& obs, const ObjectTableTruth& table) {
    if (dir_.empty()) return;
    const Pose camera_from_base = (obs.base_from_hand * obs.hand_from_camera).inverse();
    if (images_.empty()) WriteCameraJson((std::filesystem::path(dir_) / "camera.json").string(), obs.intrinsics, 1.0);
    BopImage im;
    im.im_id = pick;
    im.intrinsics = obs.intrinsics;
    im.depth_scale = 1.0;
    im.camera_from_world = camera_from_base;
    for (const ObjectTruth& t : table.objects) im.gt.push_back({t.obj_id, camera_from_base * t.base_from_object});
    nlohmann::ordered_json photo_objects = nlohmann::ordered_json::array();
    for (const ObjectTruth& t : table.photos) {
      im.photos.push_back({t.obj_id, camera_from_base * t.base_from_card});
      const Pose p = camera_from_base * t.base_from_object;  // the object as the print shows it
      nlohmann::ordered_json e;
      e["cam_R_m2c"] = nlohmann::ordered_json::array();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) e["cam_R_m2c"].push_back(p.linear()(r, c));
      e["cam_t_m2c"] = {1000 * p.translation().x(), 1000 * p.translation().y(), 1000 * p.translation().z()};
      e["obj_id"] = t.obj_id;
      photo_objects.push_back(e);
    }
    if (!table.photos.empty()) photo_objects_[std::to_string(pick)] = photo_objects;
    const std::filesystem::path scene(scene_dir_);
    WriteFileStaged((scene / "rgb" / (Id6(pick) + ".png")).string(), EncodePng(obs.color));
    WriteFileStaged((scene / "depth" / (Id6(pick) + ".png")).string(), EncodePng(DepthToRaw(obs.depth, 1.0)));
    images_.push_back(std::move(im));
    if (images_.size() % 20 == 0) Commit();  // a stopped run keeps the frames written so far usable
  }
  void Commit() {
    if (dir_.empty() || images_.empty()) return;
    WriteSceneJson(scene_dir_, images_);
    // As `sim objects` writes it: the photographed objects as the prints show them, one entry per
    // entry of scene_photos.json (which holds the cards).
    if (!photo_objects_.empty())
      WriteFileStaged((std::filesystem::path(scene_dir_) / "scene_photo_objects.json").string(), photo_objects_.dump(1) + "\n");
  }

 private:
  static std::string Id6(int i) {
    char b[16];
    std::snprintf(b, sizeof b, "%06d", i);
    return b;
  }
  std::string dir_, scene_dir_;
  std::vector<BopImage> images_;
  nlohmann::ordered_json photo_objects_ = nlohmann::ordered_json::object();
};

// The LM-O models beside the checkout (../shared/data/lmo/models), from the working folder or the
// source tree.
std::string DefaultLmoModels() {
  for (const std::string& d : {std::string("../shared/data/lmo/models"), std::string(PICKPOSE_SOURCE_DIR) + "/../shared/data/lmo/models"})
    if (std::filesystem::exists(d + "/models_info.json")) return d;
  return "../shared/data/lmo/models";
}

void RunObjects(ObjectTrialArgs& a) {
  nlohmann::json config = nlohmann::json::object();
  if (!a.config.empty()) config = ReadConfigFile(a.config);
  ApplyObjectTrialConfig(config, a.config, a.trial);
  a.trial.cell.models_dir = a.models.empty() ? DefaultLmoModels() : a.models;
  a.trial.cell.obj_ids.clear();
  for (int id : ParseIdList(a.obj_ids)) a.trial.cell.obj_ids.push_back(id);
  int shard = 0, shards = 1;
  if (!a.shard.empty()) std::tie(shard, shards) = ParseShard(a.shard);
  const int total = a.trial.picks;
  Require(total >= shards, "--picks ", total, " is smaller than the ", shards, " shards");
  a.trial.picks = total / shards + (shard < total % shards ? 1 : 0);
  a.trial.first_table = shard * 1000000;
  RequireValid(a.trial, "trial objects");
  for (const std::string* out : {&a.records, &a.report, &a.map})
    if (!out->empty()) RequireWritableOutput(*out);
  if (!a.pictures.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.pictures, ec);
    Require(!ec, a.pictures, ": cannot create the pictures folder (", ec.message(), ")");
    RequireWritableOutput((std::filesystem::path(a.pictures) / "pick_000000.png").string());
  }
  ObjectCell cell(a.trial.cell, a.trial.seed);
  std::vector<int> ids;
  for (double id : a.trial.cell.obj_ids) ids.push_back(static_cast<int>(id));
  const ObjectRecognizer recognize = MakeObjectRecognizer(a.trial.method, cell, ids, a.config, a.cache_dir);
  RecordsFile records(a.records);
  std::vector<PickRecord> all;
  const auto on_record = [&](const PickRecord& r) {
    all.push_back(r);
    records.Write(r);
  };
  BopFrameWriter frames(a.frames, a.trial.cell.models_dir, shard);
  const ObjectPickCallback on_pick = [&](const Observation& obs, const ObjectDecision& d, const PickRecord& r,
                                         const ObjectTableTruth& table) {
    frames.Write(r.pick, obs, table);
    if (a.pictures.empty()) return;
    char name[32];
    std::snprintf(name, sizeof(name), "pick_%06d.png", r.pick);
    const Bounds bounds = d.chosen >= 0 ? ComputeBounds(cell.mesh(d.estimate.obj_id).vertices) : Bounds{};
    // Staged and renamed: a full disk never leaves a truncated picture.
    WriteFileStaged((std::filesystem::path(a.pictures) / name).string(),
                    EncodePng(ObjectPickPicture(obs, d, r, bounds, a.trial.controller.gripper)));
  };
  const TrialSummary s = RunObjectTrial(cell, a.trial, recognize, on_record, ProgressBar(a.quiet, all), {}, on_pick);
  records.Commit();
  frames.Commit();
  PrintSummary(s);
  std::printf("photos: %d judged, %d rejected, %d grasped\n", s.photo_detections, s.photo_rejected, s.photos_grasped);
  nlohmann::json j = SummaryToJson(s);
  j["seed"] = a.trial.seed;
  j["shard"] = a.shard.empty() ? "0/1" : a.shard;
  j["obj_ids"] = ids;
  j["photos_per_table"] = a.trial.cell.photos;
  j["models"] = a.trial.cell.models_dir;
  j["judgment"] = a.trial.controller.judgment;
  j["renderer"] = cell.renderer();
  if (!a.report.empty()) WriteReport(a.report, j);
  if (!a.map.empty()) WriteWorkspaceMap(a.map, all, WorkspaceView::kObjects);
}
#endif

// `trial reach`: where the arm reaches a grasp from above with the gripper (ComputeReachMap).
struct ReachArgs {
  ReachMapOptions map;
  std::string arm = "gen3", gripper = "jaw", png, report;
};

void RunReach(ReachArgs& a) {
  RequireValid(a.map, "trial reach");
  Require(a.gripper == "jaw" || a.gripper == "suction", "--gripper '", a.gripper, "': jaw (the 2F-85) or suction (the six-cup gripper)");
  for (const std::string* out : {&a.png, &a.report})
    if (!out->empty()) RequireWritableOutput(*out);
  const Arm arm = Arm::FromDescription(ArmDescriptionByName(a.arm));
  const Pose hand_from_tool = a.gripper == "jaw" ? JawGripper{}.HandFromTool() : SuctionGripper{}.HandFromTool();
  Rng rng(1);
  const ReachMap m = ComputeReachMap(arm, hand_from_tool, a.map, rng);
  const std::size_t nx = m.xs.size(), ny = m.ys.size();
  // The grid as text, base +y up and +x to the right: '#' every yaw reached, '.' none, else
  // tenths of the yaws.
  std::printf("%s with the %s, tool %.3f m above z = 0, pre-grasp %.2f m, approach %s; %d yaws per cell\n", a.arm.c_str(),
              a.gripper == "jaw" ? "2F-85" : "six-cup gripper", a.map.height, a.map.pregrasp,
              a.map.tilt_deg > 0 ? (std::to_string(static_cast<int>(std::lround(a.map.tilt_deg))) + " deg towards the base").c_str()
                                 : "straight down",
              m.yaws);
  int cells_all = 0, cells_none = 0;
  for (std::size_t iy = ny; iy-- > 0;) {
    std::printf("y %+6.3f  ", std::abs(m.ys[iy]) < 1e-12 ? 0.0 : m.ys[iy]);
    for (std::size_t ix = 0; ix < nx; ++ix) {
      const int r = m.reached[iy * nx + ix];
      cells_all += r == m.yaws;
      cells_none += r == 0;
      std::printf("%c", r == m.yaws ? '#' : r == 0 ? '.' : static_cast<char>('0' + std::clamp(r * 10 / m.yaws, 1, 9)));
    }
    std::printf("\n");
  }
  std::printf("x from %.3f to %.3f m in %.3f m steps; %d of %zu cells reached at every yaw, %d at none\n", m.xs.front(),
              m.xs.back(), a.map.step, cells_all, nx * ny, cells_none);
  if (!a.report.empty()) {
    nlohmann::json j;
    j["arm"] = a.arm;
    j["gripper"] = a.gripper;
    j["height"] = a.map.height;
    j["pregrasp"] = a.map.pregrasp;
    j["tilt_deg"] = a.map.tilt_deg;
    j["yaws"] = m.yaws;
    j["xs"] = m.xs;
    j["ys"] = m.ys;
    j["reached"] = m.reached;
    WriteReport(a.report, j);
  }
  if (!a.png.empty()) {
    // Seen from above, 500 px per metre, the base at the black square when inside; white: no
    // yaw reached, dark green: every yaw.
    const double ppm = 500, half = 0.5 * a.map.step;
    const double x0 = std::min(m.xs.front() - half, -0.05), x1 = m.xs.back() + half;
    const double y0 = m.ys.front() - half, y1 = m.ys.back() + half;
    const int w = std::max(1, static_cast<int>((x1 - x0) * ppm)), h = std::max(1, static_cast<int>((y1 - y0) * ppm));
    ImageU8 img(w, h, 3, 255);
    for (std::size_t iy = 0; iy < ny; ++iy)
      for (std::size_t ix = 0; ix < nx; ++ix) {
        const double f = static_cast<double>(m.reached[iy * nx + ix]) / m.yaws;
        const int u0 = static_cast<int>((m.xs[ix] - half - x0) * ppm), v0 = static_cast<int>((y1 - m.ys[iy] - half) * ppm);
        for (int v = std::max(0, v0 + 1); v < std::min(h, v0 + static_cast<int>(a.map.step * ppm)); ++v)
          for (int u = std::max(0, u0 + 1); u < std::min(w, u0 + static_cast<int>(a.map.step * ppm)); ++u) {
            img.At(u, v, 0) = static_cast<std::uint8_t>(255 * (1 - f));
            img.At(u, v, 1) = static_cast<std::uint8_t>(255 - 125 * f);
            img.At(u, v, 2) = static_cast<std::uint8_t>(255 * (1 - f));
          }
      }
    const int bu = static_cast<int>(-x0 * ppm), bv = static_cast<int>(y1 * ppm);
    for (int dv = -5; dv <= 5; ++dv)
      for (int du = -5; du <= 5; ++du)
        if (bu + du >= 0 && bu + du < w && bv + dv >= 0 && bv + dv < h)
          for (int c = 0; c < 3; ++c) img.At(bu + du, bv + dv, c) = 0;
    WriteFileStaged(a.png, EncodePng(img));
  }
}

const RegisterCommand kTrial{{"trial", "closed-loop pick trials in the physics simulator (planks, objects; merge shards)",
    [](CLI::App& sub) {
      sub.require_subcommand(1);
      {
        auto a = std::make_shared<TrialArgs>();
        CLI::App* p = sub.add_subcommand("planks", "plank paper loop: recognise the top plank, suction grasp, lift, re-image");
        p->add_option("--picks", a->trial.picks, "picks to attempt (emptied piles are replaced)")->capture_default_str();
        p->add_option("--seed", a->trial.seed, "random seed (piles, noise)")->capture_default_str();
        p->add_option("--method", a->trial.method, "recogniser: lpppf, lpi (patch-code correspondences + RANSAC, Table 2's baseline), ppf or cppf; truth = the simulator's poses of the planks, highest first (diagnostic: measures the grasping stages alone)")->capture_default_str();
        p->add_option("--weights", a->weights, "lpppf, lpi: patch autoencoder weights (default: data/weights/patch_autoencoder.pae)");
        p->add_option("--planks", a->trial.cell.planks, "planks per pile")->capture_default_str();
        p->add_option("--textures", a->trial.cell.textures_dir, "folder of board photos (default: procedural wood)");
        p->add_option("--model-texture", a->trial.cell.model_texture, "photo of the model's board");
        p->add_option("--camera", a->trial.cell.camera, "sensor preset: xtion or kg3")->capture_default_str();
        p->add_option("--arm", a->trial.cell.arm, "arm: ur10, ur5 or gen3")->capture_default_str();
        p->add_option("--shard", a->shard, "I/N: this process runs shard I of N (merge with `trial merge`)");
        p->add_option("--records", a->records, "per-pick records, JSON lines");
        p->add_option("--report", a->report, "summary as JSON");
        p->add_option("--map", a->map, "workspace map of the picks (PNG, seen from above)");
        p->add_option("--pictures", a->pictures, "folder for a picture of every pick (estimate and planned cups)");
        p->add_option("--config", a->config, "config file: trial_cell, trial_controller, suction_gripper, suction_plan, suction_run, arm_links, push, push_run, sim_physics, plank, wood, ppf_model, ppf, lpppf_match, lpppf_outline, lpi");
        p->add_flag("--quiet", a->quiet, "no progress bar");
        p->callback([a]() { RunPlanks(*a); });
      }
#if defined(PICKPOSE_TRIAL_OBJECTS)
      {
        auto a = std::make_shared<ObjectTrialArgs>();
        CLI::App* o = sub.add_subcommand(
            "objects", "PVNet paper loop: detect, re-view and judge real or photo, 2F-85 grasp from above, lift, verify");
        o->add_option("--obj-ids", a->obj_ids, "objects to pick (comma-separated ids)")->capture_default_str();
        o->add_option("--photos", a->trial.cell.photos, "printed photos of the objects per table")->capture_default_str();
        o->add_option("--picks", a->trial.picks, "picks to attempt (tables without objects left are replaced)")->capture_default_str();
        o->add_option("--seed", a->trial.seed, "random seed (tables, noise)")->capture_default_str();
        o->add_option("--models", a->models, "BOP models folder (default: ../shared/data/lmo/models)");
        o->add_option("--method", a->trial.method, "recogniser: ppf, cppf or keypoints (the PVNet-style network, colour only: shipped weights for the LM-O cat 6 and driller 8); truth = the simulator's poses (diagnostic: measures judging, grasping and physics alone)")->capture_default_str();
        o->add_option("--instances", a->trial.cell.instances, "real instances of each object per table")->capture_default_str();
        o->add_option("--others", a->trial.cell.others, "other models of the folder per table")->capture_default_str();
        o->add_option("--judgment", a->trial.controller.judgment, "agreement (rendered vs measured depth) or slices (the paper's Eq. 6-7)")->capture_default_str();
        o->add_option("--shard", a->shard, "I/N: this process runs shard I of N (merge with `trial merge`)");
        o->add_option("--records", a->records, "per-pick records, JSON lines");
        o->add_option("--report", a->report, "summary as JSON");
        o->add_option("--cache-dir", a->cache_dir, "PPF databases (default: a folder in the temporary directory)");
        o->add_option("--pictures", a->pictures, "folder for a picture of every pick (the preset view, the estimate and the fingers)");
        o->add_option("--map", a->map, "workspace map (PNG, seen from above; the PVNet paper's Fig. 8): held, failed, photos rejected");
        o->add_option("--frames", a->frames, "folder: the preset view of every pick as a BOP dataset with the table's truth (run `detect --dataset` on it)");
        o->add_option("--config", a->config, "config file: object_cell, object_controller, jaw_gripper, jaw_plan, jaw_run, judge_agreement, judge_slices, sim_physics, ppf_model, ppf");
        o->add_flag("--quiet", a->quiet, "no progress bar");
        o->callback([a]() { RunObjects(*a); });
      }
#endif
      {
        auto a = std::make_shared<ReachArgs>();
        CLI::App* r = sub.add_subcommand("reach", "where the arm reaches a grasp from above with the gripper (the cell's effective working area)");
        r->add_option("--arm", a->arm, "arm: gen3, ur5 or ur10")->capture_default_str();
        r->add_option("--gripper", a->gripper, "jaw (the 2F-85, 15 cm flange to tool) or suction (the six-cup gripper)")->capture_default_str();
        r->add_option("--region", a->map.region, "x0,y0,x1,y1 in the base frame (m)")->delimiter(',')->expected(4)->capture_default_str();
        r->add_option("--step", a->map.step, "grid spacing (m)")->capture_default_str();
        r->add_option("--height", a->map.height, "tool origin above the base's z = 0 (m)")->capture_default_str();
        r->add_option("--pregrasp", a->map.pregrasp, "pre-grasp distance back along the approach (m)")->capture_default_str();
        r->add_option("--tilt", a->map.tilt_deg, "approach tilted towards the base (deg; 0: straight down)")->capture_default_str();
        r->add_option("--yaws", a->map.yaws, "tool yaws tried per cell, over 180 degrees")->capture_default_str();
        r->add_option("--map", a->png, "the map as a PNG (seen from above; dark green: every yaw reached)");
        r->add_option("--report", a->report, "the map as JSON (xs, ys, reached per cell)");
        r->callback([a]() { RunReach(*a); });
      }
      {
        auto files = std::make_shared<std::vector<std::string>>();
        auto report = std::make_shared<std::string>();
        auto map = std::make_shared<std::string>();
        CLI::App* m = sub.add_subcommand("merge", "merge the records of shards into one summary");
        m->add_option("--records", *files, "records files of the shards (JSON lines)")->required();
        m->add_option("--report", *report, "merged summary as JSON");
        m->add_option("--map", *map, "workspace map of all the shards' picks (PNG; the table's view for object records)");
        m->callback([files, report, map]() {
          std::vector<PickRecord> all;
          std::string method;
          for (const auto& f : *files) {
            for (auto& r : ReadRecords(f)) {
              Require(method.empty() || r.method == method, f, ": method ", r.method, " differs from ", method);
              method = r.method;
              all.push_back(std::move(r));
            }
          }
          const TrialSummary s = Summarize(all, method);
          PrintSummary(s);
          if (!report->empty()) WriteReport(*report, SummaryToJson(s));
          // Object records name the object grasped for; plank records never do.
          const bool objects = std::any_of(all.begin(), all.end(), [](const PickRecord& r) { return r.obj_id > 0; });
          if (!map->empty()) WriteWorkspaceMap(*map, all, objects ? WorkspaceView::kObjects : WorkspaceView::kPlanks);
        });
      }
    },
    60}};

}  // namespace
}  // namespace pickpose::app
#endif  // PICKPOSE_HAS_TRIAL && PICKPOSE_HAS_PPF
