// `pickpose sim planks|objects`: simulated bin-picking scenes written as BOP datasets;
// `pickpose sim calib`: simulated hand-eye calibration captures (docs/calibration.md).
#if defined(PICKPOSE_HAS_SIM) && defined(PICKPOSE_SIM_GENERATOR)

#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/io/config.h"
#include "pickpose/sim/generator.h"
#include "pickpose/sim/packaging.h"
#if defined(PICKPOSE_HAS_CALIB) && defined(PICKPOSE_CALIB_SIM)
#include "pickpose/calib/sim_captures.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#define PICKPOSE_SIM_CALIB 1
#endif

namespace pickpose::app {
namespace {

struct SimArgs {
  DatasetOptions dataset;
  PlankSceneOptions planks;
  ObjectSceneOptions objects;
  PhysicsOptions physics;
  std::string config;
  bool quiet = false;
};

// Progress bar on stderr (the library only reports counts).
ProgressCallback Bar(bool quiet) {
  if (quiet) return {};
  return [](int done, int total) {
    const int width = 30;
    const int filled = total > 0 ? done * width / total : width;
    std::fprintf(stderr, "\r[%s%s] %d/%d images", std::string(filled, '#').c_str(),
                 std::string(width - filled, '.').c_str(), done, total);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  };
}

void AddCommon(CLI::App& sub, SimArgs& a) {
  sub.add_option("--out", a.dataset.out_dir, "output dataset folder")->required();
  sub.add_option("--scenes", a.dataset.scenes, "number of scenes")->required();
  sub.add_option("--seed", a.dataset.seed, "random seed (scene i uses Rng::ForItem(seed, i))")->capture_default_str();
  sub.add_option("--views", a.dataset.views, "camera poses per scene")->capture_default_str();
  sub.add_option("--camera", a.dataset.camera, "sensor preset: xtion or kg3")->capture_default_str();
  sub.add_option("--distance", a.dataset.view_distance,
                 "camera to pile distance in m (default 0: 0.95 planks, 0.7 objects)")->capture_default_str();
  sub.add_option("--max-tilt", a.dataset.max_tilt_deg, "largest tilt of the optical axis from straight down (deg)")
      ->capture_default_str();
  sub.add_option("--arm", a.dataset.arm, "arm: gen3, ur5 or ur10 (default: ur10 planks, gen3 objects)");
  sub.add_option("--container", a.dataset.container, "bin, table or pallet (default: bin planks, table objects)");
  sub.add_option("--distractors", a.dataset.distractors, "distractor boxes per scene (default: 0 planks, 2 objects)");
  sub.add_option("--split", a.dataset.split, "BOP split folder")->capture_default_str();
  sub.add_flag("--no-noise", [&a](std::int64_t) { a.dataset.noise = false; }, "ideal renders (no sensor noise)");
  sub.add_option("--config", a.config, "config file with sections sim_physics, sim_planks, plank, wood / sim_objects, sim_clutter (flags given override it)");
  sub.add_flag("--quiet", a.quiet, "no progress bar");
}

void PrintStats(const GenerationStats& s, const DatasetOptions& d) {
  std::printf("wrote %d scenes, %d images to %s\n", s.scenes, s.images, d.out_dir.c_str());
  std::printf("physics %.2f s wall (%.1f s simulated, %d piles not at rest), render+write %.2f s (%.2f images/s), "
              "total %.2f s\nrenderer: %s\n",
              s.physics_seconds, s.simulated_seconds, s.piles_not_at_rest, s.render_seconds,
              s.render_seconds > 0 ? s.images / s.render_seconds : 0.0, s.total_seconds, s.renderer.c_str());
  if (s.clutter_objects > 0)
    std::printf("clutter: %d unknown objects dropped, %d fell off the table\n", s.clutter_objects, s.clutter_lost);
}

#ifdef PICKPOSE_SIM_CALIB
struct SimCalibArgs {
  SimCalibOptions options;
  std::string out;
  std::vector<double> mount;  // TX,TY,TZ (m), RX,RY,RZ (rotation vector, degrees)
  bool no_noise = false;
  std::string config;
};

void RunSimCalib(SimCalibArgs& a) {
  if (!a.mount.empty()) {
    Require(a.mount.size() == 6, "--hand-from-camera: expected 6 numbers TX,TY,TZ,RX,RY,RZ, got ", a.mount.size());
    const Vec3d w = Vec3d(a.mount[3], a.mount[4], a.mount[5]) * 3.14159265358979323846 / 180.0;
    const double angle = w.norm();
    a.options.hand_from_camera = MakePose(angle > 0 ? AxisAngle(w / angle, angle) : Mat3d::Identity(),
                                          Vec3d(a.mount[0], a.mount[1], a.mount[2]));
  }
  if (a.no_noise) {
    a.options.color_noise = false;
    a.options.pose_noise_mm = 0;
    a.options.pose_noise_deg = 0;
  }
  RequireValid(a.options, "sim calib");
  const SimCaptureSet set = SimulateHandEyeCaptures(a.options);
  WriteHandEyeCaptures(set, a.out, a.options);
  std::printf("wrote %zu captures of %s (arm %s, camera %s) to %s\nrenderer: %s\n", set.captures.size(),
              set.target.ToString().c_str(), a.options.arm.c_str(), a.options.camera.c_str(), a.out.c_str(),
              set.renderer.c_str());
}
#endif

// The config file first, then every flag given on the command line again: flags win.
void ApplyConfig(SimArgs& a, const char* scene_section, bool planks, CLI::App& sub) {
  if (a.config.empty()) return;
  const nlohmann::json cfg = ReadConfigFile(a.config);
  ApplyConfigSection(cfg, "sim_physics", a.physics, a.config);
  if (planks) {
    ApplyConfigSection(cfg, scene_section, a.planks, a.config);
    ApplyConfigSection(cfg, "plank", a.planks.plank, a.config);
    ApplyConfigSection(cfg, "wood", a.planks.wood, a.config);
  } else {
    ApplyConfigSection(cfg, scene_section, a.objects, a.config);
    ApplyConfigSection(cfg, "sim_clutter", a.objects.clutter, a.config);
  }
  for (CLI::Option* option : sub.get_options())
    if (option->count() > 0 && option->get_name() != "--config") option->run_callback();
}

const RegisterCommand kSim({
    "sim",
    "simulate bin-picking scenes (Bullet piles, arm viewpoints, EGL renders) into a BOP dataset",
    [](CLI::App& sim) {
      sim.require_subcommand(1);
      sim.footer(
          "Examples:\n"
          "  pickpose sim planks --scenes 10 --seed 1 --planks 20 --out planks_ds\n"
          "  pickpose sim planks --scenes 5 --textures ../shared/data/wood --camera xtion --views 3 --out ds\n"
          "  pickpose sim objects --models ../shared/data/lmo/models --obj-ids 1,5,6 --photos 2 --scenes 5 "
          "--camera kg3 --out objs\n"
          "  pickpose sim objects --models ../shared/data/lmo/models --clutter 12 --scenes 100 --views 1 --seed 100 "
          "--out lmo_clutter\n"
          "  pickpose sim calib --out calib_sim --captures 15 --seed 1\n"
          "  pickpose sim packaging --out packaging/models");
      {
        auto a = std::make_shared<SimArgs>();
        CLI::App* p = sim.add_subcommand("planks", "piles of wooden planks in a bin (LPPPF paper)");
        AddCommon(*p, *a);
        p->add_option("--planks", a->planks.planks, "planks per scene")->capture_default_str();
        p->add_option("--textures", a->planks.textures_dir, "folder of board photos (default: procedural wood)");
        p->add_option("--model-texture", a->planks.model_texture, "photo of the model's board, never used in the pile (default: the first --textures region, held out; else procedural)");
        p->add_flag("--library", a->planks.library, "plank library: every board is its own BOP object, its model the board's own scan (obj_id says which board)");
        p->callback([a, p]() {
          ApplyConfig(*a, "sim_planks", true, *p);
          const auto stats = GeneratePlankDataset(a->dataset, a->planks, a->physics, Bar(a->quiet));
          PrintStats(stats, a->dataset);
        });
      }
      {
        auto a = std::make_shared<SimArgs>();
        CLI::App* o = sim.add_subcommand("objects", "object models (e.g. LM-O) on a table, with printed photos");
        AddCommon(*o, *a);
        o->add_option("--models", a->objects.models_dir, "BOP models folder (obj_%06d.ply in mm)")->required();
        o->add_option("--obj-ids", a->objects.obj_ids, "comma-separated object ids (default: all)");
        o->add_option("--photos", a->objects.photos, "printed photos per scene")->capture_default_str();
        o->add_option("--instances", a->objects.instances, "instances of each object")->capture_default_str();
        o->add_option("--clutter", a->objects.clutter.objects,
                      "clutter mode: N unknown objects dropped among the targets, cluttered surroundings, camera "
                      "0.8-1.3 m away, structured-light dropouts (default 0: plain scenes)")
            ->capture_default_str();
        o->add_option("--distractors-dir", a->objects.clutter.distractors_dir,
                      "clutter mode: folder of extra unknown meshes (.ply/.obj in mm)");
        o->add_option("--backgrounds", a->objects.clutter.backgrounds_dir,
                      "clutter mode: folder of images for printed patterns (optional)");
        o->add_option("--min-distance", a->objects.clutter.min_distance, "clutter mode: nearest camera distance (m)")
            ->capture_default_str();
        o->add_option("--max-distance", a->objects.clutter.max_distance, "clutter mode: farthest camera distance (m)")
            ->capture_default_str();
        o->callback([a, o]() {
          ApplyConfig(*a, "sim_objects", false, *o);
          const auto stats = GenerateObjectDataset(a->dataset, a->objects, a->physics, Bar(a->quiet));
          PrintStats(stats, a->dataset);
        });
      }
      {
        auto out = std::make_shared<std::string>();
        auto seed = std::make_shared<int>(1);
        CLI::App* k = sim.add_subcommand(
            "packaging", "a BOP models folder of packaging items (printed carton, can, flat box) for object cells");
        k->add_option("--out", *out, "models folder to write (obj_%06d.ply in mm with textures, models_info.json)")->required();
        k->add_option("--seed", *seed, "seed of the prints (the shapes are fixed)")->capture_default_str();
        k->callback([out, seed] {
          WritePackagingModels(*out, static_cast<std::uint64_t>(*seed));
          for (const PackagingObject& o : MakePackagingObjects(static_cast<std::uint64_t>(*seed))) {
            const Vec3f size = 1000 * (o.info.bounds.max - o.info.bounds.min);
            std::printf("obj %d %-9s %5.1f x %5.1f x %5.1f mm, diameter %.1f mm\n", o.info.obj_id, o.name.c_str(), size.x(),
                        size.y(), size.z(), 1000 * o.info.diameter);
          }
          std::printf("wrote %s\n", out->c_str());
        });
      }
#ifdef PICKPOSE_SIM_CALIB
      {
        auto a = std::make_shared<SimCalibArgs>();
        CLI::App* c = sim.add_subcommand(
            "calib", "hand-eye calibration captures: a chessboard seen from the arm's eye-in-hand camera");
        SimCalibOptions& o = a->options;
        c->add_option("--out", a->out, "output folder (images/, poses.json, camera.json, ground_truth.json)")->required();
        c->add_option("--captures", o.captures, "number of images")->capture_default_str();
        c->add_option("--seed", o.seed, "random seed")->capture_default_str();
        c->add_option("--arm", o.arm, "gen3, ur5 or ur10")->check(CLI::IsMember({"gen3", "ur5", "ur10"}))->capture_default_str();
        c->add_option("--camera", o.camera, "sensor preset: xtion or kg3")->check(CLI::IsMember({"xtion", "kg3"}))->capture_default_str();
        c->add_option("--target", o.target, "chessboard:COLSxROWS:SQUARE_M")->capture_default_str();
        c->add_option("--pose-noise-mm", o.pose_noise_mm, "encoder noise: sigma per axis of the recorded hand translation (mm)")->capture_default_str();
        c->add_option("--pose-noise-deg", o.pose_noise_deg, "encoder noise: sigma per axis of the recorded hand rotation (deg)")->capture_default_str();
        c->add_option("--distance", o.distance, "camera to board distance (m)")->capture_default_str();
        c->add_option("--max-tilt-deg", o.max_tilt_deg, "largest tilt of the optical axis from straight down (deg)")->capture_default_str();
        c->add_option("--max-roll-deg", o.max_roll_deg, "largest rotation about the optical axis (deg)")->capture_default_str();
        c->add_option("--hand-from-camera", a->mount, "true mounting TX,TY,TZ,RX,RY,RZ (m; rotation vector in degrees; default 0,0.055,0,0,0,0)")->delimiter(',');
        c->add_flag("--no-noise", a->no_noise, "ideal images and exact recorded poses");
        c->add_option("--config", a->config, "config file with section sim_calib (flags given override it)");
        c->callback([a, c] {
          if (!a->config.empty()) {
            ApplyConfigSection(ReadConfigFile(a->config), "sim_calib", a->options, a->config);
            for (CLI::Option* option : c->get_options())
              if (option->count() > 0 && option->get_name() != "--config") option->run_callback();
          }
          RunSimCalib(*a);
        });
      }
#endif
    },
    60,
});

}  // namespace
}  // namespace pickpose::app

#endif
