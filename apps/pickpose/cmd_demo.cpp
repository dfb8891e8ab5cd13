// `pickpose demo`: the main job on embedded defaults, nothing to download.
//
// 1. The plank paper's loop, closed in the physics simulator (trial/): a simulated pile of
//    boards picked plank by plank (LPPPF recognition, suction grasp planned on the measured
//    depth, executed in Bullet, the pile settles, re-image); a picture of each pick.
// 2. The PVNet paper's loop, closed in the simulator: a table of packaging items (sim/packaging.h:
//    a printed carton, a can, a flat box) among printed photos of them, picked one by one (PPF on
//    the depth, the photo judgment from a 45-degree re-view, a Robotiq 2F-85 grasp refined from a
//    top view, executed in Bullet, the re-detection that verifies); a picture of each pick.
// 3. The front end on a real Kinect frame (data/demo): support plane (RANSAC), Euclidean
//    clusters (ref. [41]), the top cluster (smallest mean depth, plank paper section 4.1).
// DIR/summary.json: {"planks": {"picks", "successes", "method", ...}, "objects": {...},
// "real_frame": {...}}.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/geometry/segmentation.h"
#include "pickpose/io/config.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#if defined(PICKPOSE_HAS_TRIAL) && defined(PICKPOSE_HAS_PPF)
#include "trial_cli.h"
#if defined(PICKPOSE_TRIAL_OBJECTS) && defined(PICKPOSE_SIM_GENERATOR)
#define PICKPOSE_DEMO_OBJECTS 1
#include "pickpose/sim/packaging.h"
#endif
#endif

namespace pickpose::app {
namespace {

namespace fs = std::filesystem;

std::string DefaultDemoScene() {
  return std::string(PICKPOSE_SOURCE_DIR) + "/data/demo/kinect_scene.pcd";
}

// Distinct colours for cluster labels (golden-ratio hue walk).
Rgb8 LabelColor(int label) {
  const double h = std::fmod(0.13 + label * 0.618033988749895, 1.0) * 6.0;
  const double x = 1.0 - std::abs(std::fmod(h, 2.0) - 1.0);
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(h)) {
    case 0: r = 1; g = x; break;
    case 1: r = x; g = 1; break;
    case 2: g = 1; b = x; break;
    case 3: g = x; b = 1; break;
    case 4: r = x; b = 1; break;
    default: r = 1; b = x; break;
  }
  return Rgb8(static_cast<std::uint8_t>(55 + 200 * r), static_cast<std::uint8_t>(55 + 200 * g),
              static_cast<std::uint8_t>(55 + 200 * b));
}

struct DemoArgs {
  std::string scene = DefaultDemoScene();
  std::string out = "out/demo";
  std::string config;
  int picks = 5;
  int object_picks = 4;
  int seed = 1;
  std::string method;  // default: lpppf when built, else ppf
};

// The real-frame front end; returns its report (also written to DIR/demo.json).
nlohmann::json RunFrontEnd(const DemoArgs& args) {
  PlaneRansacOptions plane_options;
  EuclideanClusterOptions cluster_options;
  cluster_options.tolerance = 0.02;
  cluster_options.min_size = 300;
  if (!args.config.empty()) {
    const nlohmann::json config = ReadConfigFile(args.config);
    ApplyConfigSection(config, "plane_ransac", plane_options, args.config);
    ApplyConfigSection(config, "euclidean_cluster", cluster_options, args.config);
  }
  RequireValid(plane_options, "plane options");
  RequireValid(cluster_options, "cluster options");

  const PointCloud scene = ReadPcd(args.scene);
  Require(!scene.empty(), args.scene, ": the cloud has no points");
  const PlaneFit table = FitPlaneRansac(scene, plane_options);

  // Everything off the table and on the camera's side of it.
  std::vector<char> on_plane(scene.size(), 0);
  for (int i : table.inliers) on_plane[i] = 1;
  Eigen::Vector4d plane = table.plane;
  if (plane[3] < 0) plane = -plane;  // camera origin on the positive side
  std::vector<int> above;
  for (std::size_t i = 0; i < scene.size(); ++i) {
    const Vec3f& p = scene.points[i];
    if (!p.allFinite() || on_plane[i]) continue;
    if (plane.head<3>().dot(p.cast<double>()) + plane[3] > plane_options.distance_threshold)
      above.push_back(static_cast<int>(i));
  }
  const auto clusters = EuclideanClusters(scene, above, cluster_options);

  nlohmann::json report;
  report["scene"] = args.scene;
  report["points"] = scene.size();
  report["plane"] = {{"normal", {plane[0], plane[1], plane[2]}}, {"d_m", plane[3]},
                     {"inliers", table.inliers.size()}};
  int top = -1;
  double top_depth = 1e30;
  nlohmann::json list = nlohmann::json::array();
  for (std::size_t c = 0; c < clusters.size(); ++c) {
    Vec3d mean = Vec3d::Zero();
    Bounds b;
    for (int i : clusters[c]) {
      mean += scene.points[i].cast<double>();
      b.Extend(scene.points[i]);
    }
    mean /= static_cast<double>(clusters[c].size());
    if (mean.z() < top_depth) {
      top_depth = mean.z();
      top = static_cast<int>(c);
    }
    const Vec3f size = b.max - b.min;
    list.push_back({{"id", c}, {"points", clusters[c].size()},
                    {"centroid_m", {mean.x(), mean.y(), mean.z()}},
                    {"size_m", {size.x(), size.y(), size.z()}}});
  }
  report["clusters"] = list;
  report["top_cluster"] = top;  // plank paper 4.1: the cluster with the smallest mean depth

  // Picture: the frame in grey, the table dark blue, each cluster in its own colour, the top
  // cluster brightest.
  fs::create_directories(args.out);
  const int w = scene.Organized() ? scene.width : 0, h = scene.Organized() ? scene.height : 0;
  if (w > 0) {
    ImageU8 picture(w, h, 3, 0);
    for (std::size_t i = 0; i < scene.size(); ++i) {
      const int u = static_cast<int>(i % w), v = static_cast<int>(i / w);
      if (!scene.points[i].allFinite()) continue;
      const Rgb8 c = scene.HasColors() ? scene.colors[i] : Rgb8(128, 128, 128);
      const auto grey = static_cast<std::uint8_t>((c[0] + c[1] + c[2]) / 6);
      for (int k = 0; k < 3; ++k) picture.At(u, v, k) = grey;
      if (on_plane[i]) picture.At(u, v, 2) = static_cast<std::uint8_t>(std::min(255, grey + 90));
    }
    for (std::size_t c = 0; c < clusters.size(); ++c) {
      const Rgb8 color = LabelColor(static_cast<int>(c));
      const double weight = static_cast<int>(c) == top ? 0.9 : 0.6;
      for (int i : clusters[c]) {
        const int u = i % w, v = i / w;
        const Rgb8 base = scene.HasColors() ? scene.colors[i] : Rgb8(128, 128, 128);
        for (int k = 0; k < 3; ++k)
          picture.At(u, v, k) = static_cast<std::uint8_t>(weight * color[k] + (1 - weight) * base[k]);
      }
    }
    const std::string png = (fs::path(args.out) / "clusters.png").string();
    WritePng(png, picture);
    report["picture"] = png;
  }
  const std::string json_path = (fs::path(args.out) / "demo.json").string();
  std::ofstream(json_path) << report.dump(2) << "\n";
  return report;
}

#if defined(PICKPOSE_HAS_TRIAL) && defined(PICKPOSE_HAS_PPF)
// The plank loop: `picks` picks on piles of 6 boards, a picture of each.
nlohmann::json RunPlankDemo(const DemoArgs& args) {
  PlankTrialOptions o;
  o.picks = args.picks;
  o.seed = args.seed;
#if defined(PICKPOSE_HAS_LPPPF)
  o.method = args.method.empty() ? "lpppf" : args.method;
#else
  o.method = args.method.empty() ? "ppf" : args.method;
#endif
  o.cell.planks = 6;
  nlohmann::json config = nlohmann::json::object();
  if (!args.config.empty()) config = ReadConfigFile(args.config);
  ApplyPlankTrialConfig(config, args.config, o);
  PlankCell cell(o.cell, o.seed);
  const PlankRecognizer recognize = MakePlankRecognizer(o.method, "", cell.model(), config, args.config);
  const Bounds bounds = ComputeBounds(cell.model().vertices);
  const fs::path dir = fs::path(args.out) / "planks";
  fs::create_directories(dir);
  nlohmann::json picks = nlohmann::json::array();
  const auto on_pick = [&](const Observation& obs, const PickDecision& d, const PickRecord& r) {
    char name[32];
    std::snprintf(name, sizeof(name), "pick_%02d.png", r.pick);
    WritePng((dir / name).string(), PickPicture(obs, d, r, bounds, o.controller.gripper));
    picks.push_back({{"pick", r.pick}, {"outcome", r.outcome}, {"te_mm", r.te_mm}, {"re_deg", r.re_deg},
                     {"picture", (dir / name).string()}});
    std::fprintf(stderr, "plank pick %d: %s (%s), pose error %.1f mm / %.2f deg, %.2f s perception\n", r.pick,
                 r.outcome.c_str(), r.cause.c_str(), r.te_mm, r.re_deg, r.perception_s);
  };
  const TrialSummary s = RunPlankTrial(cell, o, recognize, {}, {}, {}, on_pick);
  return {{"picks", s.picks}, {"successes", s.successes}, {"method", s.method},
          {"recognition_rate", s.recognition_rate}, {"grasp_success_rate", s.grasp_success_rate},
          {"mean_cycle_s", s.mean_cycle_s}, {"pictures", picks}};
}
#endif

#if defined(PICKPOSE_DEMO_OBJECTS)
// The object loop: `object_picks` picks on tables of the packaging set (one of each item, two
// printed photos), PPF on the depth; a picture of each.
nlohmann::json RunObjectDemo(const DemoArgs& args) {
  const fs::path dir = fs::path(args.out) / "objects";
  const std::string models = (dir / "models").string();
  WritePackagingModels(models);
  ObjectTrialOptions o;
  o.picks = args.object_picks;
  o.seed = args.seed;
  o.method = "ppf";
  o.cell.models_dir = models;
  o.cell.obj_ids.clear();
  for (const PackagingObject& p : MakePackagingObjects()) o.cell.obj_ids.push_back(p.info.obj_id);
  o.cell.instances = 1;
  o.cell.others = 0;
  o.cell.photos = 2;
  if (!args.config.empty()) ApplyObjectTrialConfig(ReadConfigFile(args.config), args.config, o);
  ObjectCell cell(o.cell, o.seed);
  std::vector<int> ids;
  for (double id : o.cell.obj_ids) ids.push_back(static_cast<int>(id));
  const ObjectRecognizer recognize = MakeObjectRecognizer(o.method, cell, ids, args.config, (dir / "cache").string());
  nlohmann::json picks = nlohmann::json::array();
  const auto on_pick = [&](const Observation& obs, const ObjectDecision& d, const PickRecord& r, const ObjectTableTruth&) {
    char name[32];
    std::snprintf(name, sizeof(name), "pick_%02d.png", r.pick);
    const Bounds bounds = d.chosen >= 0 ? ComputeBounds(cell.mesh(d.estimate.obj_id).vertices) : Bounds{};
    WritePng((dir / name).string(), ObjectPickPicture(obs, d, r, bounds, o.controller.gripper));
    picks.push_back({{"pick", r.pick}, {"obj_id", r.obj_id}, {"outcome", r.outcome}, {"add_mm", r.add_mm},
                     {"photo_candidates", r.photo_candidates}, {"photo_rejected", r.photo_rejected},
                     {"picture", (dir / name).string()}});
    std::fprintf(stderr, "object pick %d: obj %d %s (%s), %d of %d photo candidates rejected, %.2f s perception\n", r.pick,
                 r.obj_id, r.outcome.c_str(), r.cause.c_str(), r.photo_rejected, r.photo_candidates, r.perception_s);
  };
  const TrialSummary s = RunObjectTrial(cell, o, recognize, {}, {}, {}, on_pick);
  return {{"picks", s.picks}, {"successes", s.successes}, {"method", s.method}, {"models", models},
          {"recognition_rate", s.recognition_rate}, {"grasp_success_rate", s.grasp_success_rate},
          {"photo_detections", s.photo_detections}, {"photo_rejected", s.photo_rejected},
          {"photos_grasped", s.photos_grasped}, {"mean_cycle_s", s.mean_cycle_s}, {"pictures", picks}};
}
#endif

void RunDemo(const DemoArgs& args) {
  fs::create_directories(args.out);
  nlohmann::json summary;
#if defined(PICKPOSE_HAS_TRIAL) && defined(PICKPOSE_HAS_PPF)
  summary["planks"] = RunPlankDemo(args);
#else
  summary["planks"] = nullptr;
#endif
#if defined(PICKPOSE_DEMO_OBJECTS)
  summary["objects"] = args.object_picks > 0 ? RunObjectDemo(args) : nlohmann::json(nullptr);
#else
  summary["objects"] = nullptr;  // this build has no judge, pipeline or simulator generator
#endif
  summary["real_frame"] = RunFrontEnd(args);
  const std::string path = (fs::path(args.out) / "summary.json").string();
  std::ofstream out(path);
  out << summary.dump(2) << "\n";
  Require(out.good(), path, ": cannot write the summary");
  std::cout << summary.dump(2) << "\n";
}

const RegisterCommand kDemo{{
    "demo",
    "The whole loop on embedded defaults: a simulated plank pile picked plank by plank (pictures in "
    "out/demo/planks/), a table of packaging items among printed photos of them picked with a two-finger "
    "gripper (out/demo/objects/), then the front end on the embedded real Kinect frame (or --scene); writes "
    "out/demo/summary.json",
    [](CLI::App& sub) {
      auto args = std::make_shared<DemoArgs>();
      sub.add_option("--scene", args->scene, "organised PCD scene (default: embedded Kinect frame)");
      sub.add_option("--out", args->out, "output folder")->capture_default_str();
      sub.add_option("--config", args->config, "JSON/YAML config with sections plane_ransac, euclidean_cluster (front end), ppf_model, ppf, lpppf_match, lpppf_outline, lpi, trial_cell, trial_controller, suction_gripper, suction_plan, suction_run, arm_links, push, push_run, plank, wood (planks), object_cell, object_controller, jaw_gripper, jaw_plan, jaw_run, judge_agreement, judge_slices (objects), sim_physics");
      sub.add_option("--picks", args->picks, "plank picks")->capture_default_str();
      sub.add_option("--object-picks", args->object_picks, "object picks (packaging items among printed photos; 0: none)")
          ->capture_default_str();
      sub.add_option("--seed", args->seed, "seed of the simulated piles")->capture_default_str();
      sub.add_option("--method", args->method, "plank recogniser: lpppf (default when built) or lpi, ppf, cppf");
      sub.callback([args] { RunDemo(*args); });
    },
    0}};

}  // namespace
}  // namespace pickpose::app
