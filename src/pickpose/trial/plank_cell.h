// pickpose/trial/plank_cell.h: a simulated plank-picking cell that lasts across picks.
//
// The plank paper's cell (section 5, Figure 11): a UR10 with an eye-in-hand RGB-D camera
// (Xtion Pro Live) above a bin of disorderly stacked boards. A pile is built as `sim planks`
// builds one (content.h, textures.h: procedural wood or board photos; the model's texture is a
// board the pile never uses), dropped with DropPile and then kept in a PhysicsWorld, so that a
// plank can be lifted out and the rest settles. The arm images the pile from a preset pose
// straight above the bin (reached by IK once); Capture renders colour and depth with the
// sensor's noise. Ground truth (Planks) is for the scorer only: a controller gets Observation.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"
#include "pickpose/sim/arm.h"
#include "pickpose/sim/content.h"
#include "pickpose/sim/physics.h"
#include "pickpose/sim/world.h"

namespace pickpose {

struct PlankCellOptions {
  int planks = 12;               // planks per pile
  std::string textures_dir;      // board photos (empty: procedural wood)
  std::string model_texture;     // the model's board photo (empty: held-out region / procedural)
  std::string camera = "xtion";  // sensor preset
  std::string arm = "ur10";      // gen3, ur5, ur10
  bool noise = true;             // sensor noise
  double view_height = 1.05;     // m: camera above the bin's floor, looking straight down
  // m: the arm's base above the bin's floor (a pedestal): the bin's floor lies at z = -base_height
  // in the base frame. Level with the floor (0), a UR10's upper arm meets the bin's near wall when
  // it reaches deep into the middle of the bin (8 of 200 truth picks; docs/trials.md).
  double base_height = 0.4;
  double settle_time = 5.0;      // s: longest settling after a pick
  PlankOptions plank;
  WoodOptions wood;
  PhysicsOptions physics;
  template <class V> void Visit(V& v) {
    v("planks", planks, "-", "planks per pile");
    v("textures_dir", textures_dir, "-", "folder of board photos (empty: procedural wood)");
    v("model_texture", model_texture, "-", "photo of the model's board");
    v("camera", camera, "-", "sensor preset: xtion or kg3");
    v("arm", arm, "-", "arm: gen3, ur5 or ur10");
    v("noise", noise, "-", "apply sensor noise");
    v("view_height", view_height, "m", "camera height above the bin floor");
    v("base_height", base_height, "m", "the arm's base above the bin floor (a pedestal)");
    v("settle_time", settle_time, "s", "longest settling of the pile after a pick");
  }
  std::string Check() const;
};

// What the controller sees: images, intrinsics and the arm's pose (plank paper Eq. 10 inputs).
struct Observation {
  ImageU8 color;
  ImageF depth;  // metres, 0 = no measurement
  Intrinsics intrinsics;
  Pose base_from_hand = Pose::Identity();
  Pose hand_from_camera = Pose::Identity();  // the hand-eye calibration
  std::vector<double> joints;                // radians
};

// A plank of the pile (scorer only).
struct PlankTruth {
  int body = -1;
  Pose base_from_plank = Pose::Identity();
  Vec3d size = Vec3d::Zero();
};

class PlankCell {
 public:
  // Throws Error for invalid options, unreadable textures or an unreachable preset view.
  PlankCell(const PlankCellOptions& options, int seed);
  ~PlankCell();
  PlankCell(const PlankCell&) = delete;
  PlankCell& operator=(const PlankCell&) = delete;

  // Builds pile `index` (Rng::ForItem(seed, index)) and settles it.
  void NewPile(int index);
  int pile() const;
  // Renders the preset view; `rng` draws the light and the sensor noise.
  Observation Capture(Rng& rng);
  // Planks still in the bin (inside its walls, above its floor), ascending body ids.
  std::vector<PlankTruth> Planks() const;
  // Takes a held body out of the cell (placed elsewhere).
  void TakeAway(int body);
  // Lets the pile settle (after a pick or a failed attempt).
  SettleSummary Settle();

  PhysicsWorld& world();
  const Arm& arm() const;
  // The object model for the controller: the nominal plank, textured with the held-out board.
  const Mesh& model() const;
  const std::vector<Pose>& symmetries() const;
  const ArmView& view() const;  // the preset imaging pose
  // The bin's inside in the base frame (x0, y0, z0, x1, y1, z1; m): what a cell engineer
  // configures as the pick region.
  std::vector<double> BinRegion() const;
  // The cell's static boxes (ground, the bin's floor and walls) as LinkCheckOptions::obstacles
  // takes them: what a cell engineer configures once for the arm's link checks.
  std::vector<double> ObstacleBoxes() const;
  Pose hand_from_camera() const;
  std::string renderer() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pickpose
