// pickpose/trial/object_cell.h: a simulated table of objects and printed photos that lasts
// across picks, for the PVNet paper's picking loop (section 3.4, Fig. 4).
//
// The paper's cell: a Kinova Gen3 with its wrist RGB-D camera (RealSense D410, preset "kg3")
// and a Robotiq 2F-85, objects on a table among printed photos of them. A table is built as
// `sim objects --photos` builds one: the target models (instances of each) and other models of
// the folder dropped in random orientations, photo cards (RenderObjectPhoto) lying printed side
// up, settled and kept in a PhysicsWorld so that an object can be lifted out and the rest
// settles. The arm images the table from a preset pose (reached by IK once) and can look from
// any other reachable pose (Look: the paper's 45-degree re-view and top view). Ground truth
// (Objects, Photos) is for the scorer only: a controller gets Observation.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"
#include "pickpose/io/bop.h"
#include "pickpose/sim/arm.h"
#include "pickpose/sim/physics.h"
#include "pickpose/sim/world.h"
#include "pickpose/trial/plank_cell.h"  // Observation

namespace pickpose {

struct ObjectCellOptions {
  std::string models_dir;         // BOP models folder (obj_%06d.ply in mm, models_info.json)
  std::vector<double> obj_ids;    // the objects to pick (ids; the option files hold numbers)
  int instances = 2;              // real instances of each target per table
  int others = 3;                 // other models of the folder per table (not to be picked)
  int photos = 2;                 // printed photos of the targets per table
  std::string camera = "kg3";     // sensor preset (the Gen3's RealSense D410)
  std::string arm = "gen3";       // gen3, ur5 or ur10
  bool noise = true;              // sensor noise
  double view_distance = 0.55;    // m: preset view, camera to the table's centre
  double view_tilt_deg = 25;      // preset view: optical axis from straight down, towards the arm
  double settle_time = 5.0;       // s: longest settling after a pick
  double object_friction = 0.6;   // Coulomb coefficient of the objects on the table
  double upright_fraction = 1.0;  // objects set down upright (yaw, small tilt) as a person would; the rest dropped at random
  double physics_mesh_cell = 0.006;  // m: the targets' physics meshes are simplified on this grid
  PhysicsOptions physics;
  template <class V> void Visit(V& v) {
    v("models_dir", models_dir, "-", "BOP models folder");
    v("obj_ids", obj_ids, "-", "object ids to pick");
    v("instances", instances, "-", "real instances of each target per table");
    v("others", others, "-", "other models of the folder per table (not targets)");
    v("photos", photos, "-", "printed photos of the targets per table");
    v("camera", camera, "-", "sensor preset: kg3 or xtion");
    v("arm", arm, "-", "arm: gen3, ur5 or ur10");
    v("noise", noise, "-", "apply sensor noise");
    v("view_distance", view_distance, "m", "preset view: camera to the table's centre");
    v("view_tilt_deg", view_tilt_deg, "deg", "preset view: optical axis from straight down");
    v("settle_time", settle_time, "s", "longest settling after a pick");
    v("object_friction", object_friction, "-", "friction coefficient of the objects");
    v("upright_fraction", upright_fraction, "1", "fraction of objects set down upright (the rest in random orientations)");
    v("physics_mesh_cell", physics_mesh_cell, "m", "grid of the vertex clustering that simplifies the targets' physics meshes");
  }
  std::string Check() const;
};

// An object or a photo card on the table (scorer only).
struct ObjectTruth {
  int body = -1;
  int obj_id = 0;        // the object, or the photographed object
  bool target = false;   // one of the objects to pick
  bool photo = false;
  Pose base_from_object = Pose::Identity();  // objects: the body; photos: the object as the print shows it
  Pose base_from_card = Pose::Identity();    // photos: the printed card (BOP's scene_photos.json pose)
};

class ObjectCell {
 public:
  // Throws Error for invalid options, unreadable models or an unreachable preset view.
  ObjectCell(const ObjectCellOptions& options, int seed);
  ~ObjectCell();
  ObjectCell(const ObjectCell&) = delete;
  ObjectCell& operator=(const ObjectCell&) = delete;

  // Builds table `index` (Rng::ForItem(seed, index)) and settles it.
  void NewTable(int index);
  int table() const;
  // Renders the preset view; `rng` draws the light and the sensor noise.
  Observation Capture(Rng& rng);
  // Moves the camera to `base_from_camera` (IK; std::nullopt when the arm cannot reach it) and
  // renders from there.
  std::optional<Observation> Look(const Pose& base_from_camera, Rng& rng);
  // Real objects on the table (inside its top's outline, above it) and the photo cards.
  std::vector<ObjectTruth> Objects() const;
  std::vector<ObjectTruth> Photos() const;
  void TakeAway(int body);
  SettleSummary Settle();

  PhysicsWorld& world();
  const Arm& arm() const;
  const BopModels& models() const;
  const Mesh& mesh(int obj_id) const;  // the model (metres) for the controller
  const ArmView& view() const;
  std::vector<double> TableRegion() const;  // the pick region in the base frame (x0, y0, z0, x1, y1, z1)
  // The table's boxes (top, legs, floor) as LinkCheckOptions::obstacles takes them.
  std::vector<double> ObstacleBoxes() const;
  Pose hand_from_camera() const;
  std::string renderer() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickpose
