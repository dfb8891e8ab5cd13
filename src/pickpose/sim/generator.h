// pickpose/sim/generator.h: BOP datasets of simulated bin-picking scenes.
//
// For each scene: static geometry (bin, table or pallet), bodies dropped with Bullet
// (physics.h), an arm (arm.h) moved to several viewpoints above the pile (multi-view captures,
// plank paper section 5.1) with the eye-in-hand camera, renders (render module: colour, depth,
// instance ids; RenderAlone for full masks), sensor noise (CameraPreset; depth rendered at the
// depth sensor and registered into the colour camera for "kg3"), and the BOP files:
//   DIR/camera.json, DIR/models/obj_%06d.ply (+ texture png) and models_info.json,
//   DIR/<split>/<scene:%06d>/{rgb,depth,mask,mask_visib}/..., scene_gt.json,
//   scene_camera.json (world = robot base), scene_gt_info.json, scene_photos.json.
// Scene i uses Rng::ForItem(seed, i) only: output files are byte-identical for the same options
// and build (no timestamps, fixed order, single-threaded physics).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "pickpose/sim/clutter.h"
#include "pickpose/sim/content.h"
#include "pickpose/sim/physics.h"

namespace pickpose {

struct DatasetOptions {
  std::string out_dir;              // dataset folder (created)
  std::string split = "test";       // BOP split folder
  int scenes = 1;                   // number of scenes
  int seed = 0;                     // scene i uses Rng::ForItem(seed, i)
  int views = 3;                    // camera poses per scene
  std::string camera = "xtion";     // sensor preset: xtion or kg3
  std::string arm = "";             // gen3, ur5, ur10; empty: ur10 for planks, gen3 for objects
  std::string container = "";       // bin, table or pallet; empty: bin for planks, table for objects
  double view_distance = 0.0;       // m: camera to pile; 0 = 0.95 for planks, 0.7 for objects
  double max_tilt_deg = 20.0;       // deg: largest tilt of the optical axis from straight down
  int distractors = -1;             // simple distractor boxes per scene; -1 = 0 planks, 2 objects
  bool noise = true;                // apply the sensor's depth and colour noise
  template <class V> void Visit(V& v) {
    v("out_dir", out_dir, "-", "dataset folder");
    v("split", split, "-", "BOP split folder name");
    v("scenes", scenes, "-", "number of scenes");
    v("seed", seed, "-", "random seed (scene i uses Rng::ForItem(seed, i))");
    v("views", views, "-", "camera poses per scene");
    v("camera", camera, "-", "sensor preset: xtion or kg3");
    v("arm", arm, "-", "arm: gen3, ur5, ur10 (empty: ur10 for planks, gen3 for objects)");
    v("container", container, "-", "bin, table or pallet (empty: bin for planks, table for objects)");
    v("view_distance", view_distance, "m", "camera to pile distance (0: 0.95 planks, 0.7 objects)");
    v("max_tilt_deg", max_tilt_deg, "deg", "largest tilt of the optical axis from straight down");
    v("distractors", distractors, "-", "distractor boxes per scene (-1: 0 planks, 2 objects)");
    v("noise", noise, "-", "apply sensor noise");
  }
  std::string Check() const;
};

struct PlankSceneOptions {
  int planks = 10;                  // planks per scene
  std::string textures_dir;         // photos of boards; empty = procedural wood
  // The model's board photo (plank paper: a board the pile never uses). Empty: with
  // textures_dir, the library's first region (then never used by the pile); else procedural.
  std::string model_texture;
  PlankOptions plank;
  WoodOptions wood;
  // The palette alternates per scene when true ("red pine", "camphor pine").
  bool mix_palettes = true;
  // A plank library (beyond the plank paper): every board of every pile is scanned on intake,
  // so each is its own BOP object (obj_id 1, 2, ... in order of creation) whose model is the
  // board itself (its size, its texture); the result's obj_id says which board was found.
  bool library = false;
  template <class V> void Visit(V& v) {
    v("planks", planks, "-", "planks per scene");
    v("textures_dir", textures_dir, "-", "folder of board photos (empty = procedural wood)");
    v("model_texture", model_texture, "-", "photo of the model's board (empty: the first photo region, held out from the pile; procedural without textures_dir)");
    v("mix_palettes", mix_palettes, "-", "alternate red pine / camphor pine per scene");
    v("library", library, "-", "every board is its own BOP object, its model the board's own scan (size and texture)");
  }
  std::string Check() const;
};

struct ObjectSceneOptions {
  std::string models_dir;           // BOP models folder (obj_%06d.ply in mm, models_info.json)
  std::string obj_ids;              // comma-separated ids; empty = every model in models_info.json
  int instances = 1;                // instances of each object per scene
  int photos = 0;                   // printed photos per scene (distractors, scene_photos.json)
  double photo_thickness = 0.0005;  // m: card thickness
  double standing_photo_fraction = 0.3;  // fraction of photos standing upright (on a stand)
  // Clutter mode (clutter.objects > 0): unknown objects dropped among the targets, cluttered
  // surroundings, a free camera 0.8-1.3 m away and the structured-light dropouts (clutter.h,
  // docs/simulator.md). Config section "sim_clutter". 0 objects: the plain scenes, unchanged.
  ClutterOptions clutter;
  template <class V> void Visit(V& v) {
    v("models_dir", models_dir, "-", "folder with obj_%06d.ply (mm) and models_info.json");
    v("obj_ids", obj_ids, "-", "comma-separated object ids (empty = all)");
    v("instances", instances, "-", "instances of each object per scene");
    v("photos", photos, "-", "printed photos per scene");
    v("photo_thickness", photo_thickness, "m", "photo card thickness");
    v("standing_photo_fraction", standing_photo_fraction, "1", "fraction of photos standing upright");
  }
  std::string Check() const;
};

struct GenerationStats {
  int scenes = 0, images = 0;
  double physics_seconds = 0;   // wall time in DropPile
  double render_seconds = 0;    // wall time rendering + noise
  double total_seconds = 0;
  double simulated_seconds = 0; // physics time simulated, all scenes
  int piles_not_at_rest = 0;    // piles that hit max_time
  int clutter_objects = 0;      // clutter mode: unknown objects dropped, all scenes
  int clutter_lost = 0;         // ... of which fell off the table (removed)
  std::string renderer;         // renderer description
};

// Called after each image with (images done, images in total). From the app, never printing here.
using ProgressCallback = std::function<void(int done, int total)>;

// The dataset is written into "<out_dir>.partial" and renamed to out_dir after its last scene
// (io/output.h): a failed run (full disk, read-only folder: an Error naming the file) leaves
// nothing at out_dir. An existing out_dir that is a dataset is replaced, keeping its other
// splits; any other existing folder is refused. An unwritable out_dir fails before rendering.
GenerationStats GeneratePlankDataset(const DatasetOptions& dataset, const PlankSceneOptions& planks,
                                     const PhysicsOptions& physics, const ProgressCallback& progress = {});
GenerationStats GenerateObjectDataset(const DatasetOptions& dataset, const ObjectSceneOptions& objects,
                                      const PhysicsOptions& physics, const ProgressCallback& progress = {});

// What the cameras look at: the mean of the settled objects' positions (world, z up), without
// those more than `fallen` metres below the highest (fell off the container onto the floor);
// `fallback` when there are none.
Vec3d PileTarget(const std::vector<Vec3d>& objects, const Vec3d& fallback, double fallen = 0.4);

class Renderer;
// A printed photo of a model (the renderer's mesh `mesh_handle`, of `diameter` m) as `sim objects
// --photos` makes them: rendered alone from a random view, cropped, on white paper, life-size.
// Gives the print's metres per pixel and card_from_object: the pose at which the photographed
// object appears to a camera looking straight at the card (MakePhotoCard's frame, `thickness`).
ImageU8 RenderObjectPhoto(Renderer& renderer, int mesh_handle, double diameter, double thickness, Rng& rng,
                          double* metres_per_px, Pose* card_from_object);

// Parses "1,5,6" (throws Error naming the text for anything else; empty gives empty).
std::vector<int> ParseIdList(const std::string& text);

}  // namespace pickpose
