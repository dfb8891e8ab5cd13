// pickpose/grasp/push.h: a push that rearranges the pile when nothing in it can be grasped.
//
// In about one pick in six no board of a dropped pile offers a free, flat face to the six-cup
// gripper (standing on an edge, one end under another board, leaning on the wall: docs/trials.md),
// and the same image gives the same refusal again and again. A cell engineer's answer is to
// disturb the pile: the arm lowers the gripper, cups down, beside the highest recognised board,
// its lower edge just below the board's top, and sweeps it sideways across the board's length,
// towards the middle of the bin, so that a board on its edge falls flat and a crossing board
// slides off its neighbour. The plank paper has no such step (its loop only grasps); it is ours.
//
// Planned like the grasp, from the estimated pose, the model's box and the measured depth only.
// Tool frame as in suction.h (z into the scene: straight down here; x along the board); the
// pusher is the gripper seen from the side: its palm's footprint, the cups' length high.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/grasp/suction.h"

namespace pickpose {

struct PushOptions {
  bool enabled = true;             // false: never push (a refused pick stays refused)
  double depth_below_top = 0.015;  // m: the pusher's lower edge this far below the board's highest point
  double min_bite = 0.005;         // m: ... and at least this far (when the start's column forces it up)
  double standoff = 0.03;          // m: the pusher starts this far from the board's side ...
  double distance = 0.10;          // m: ... and sweeps this far past it
  double lift = 0.15;              // m: it comes down onto the start from this high above
  double clearance = 0.005;        // m: measured points under the start's footprint lie this far below the pusher
  double wall_margin = 0.02;       // m: the pusher's footprint stays this far inside the pick region
  double floor_margin = 0.015;     // m: the pusher's lower edge stays this far above the region's floor (z0)
  double max_slide = 0.15;         // m: the pusher may slide along the board's length to fit the region
  template <class V> void Visit(V& v) {
    v("enabled", enabled, "-", "push the highest refused board when nothing is graspable");
    v("depth_below_top", depth_below_top, "m", "the pusher's lower edge below the board's highest point");
    v("min_bite", min_bite, "m", "smallest depth below the board's top that still pushes it");
    v("standoff", standoff, "m", "start distance from the board's side");
    v("distance", distance, "m", "sweep past the board's side");
    v("lift", lift, "m", "height above the start from which the pusher comes down");
    v("clearance", clearance, "m", "measured points under the start's footprint stay this far below the pusher");
    v("wall_margin", wall_margin, "m", "the pusher's footprint stays this far inside the pick region");
    v("floor_margin", floor_margin, "m", "the pusher's lower edge stays this far above the pick region's floor");
    v("max_slide", max_slide, "m", "largest slide of the pusher along the board to fit the region");
  }
  std::string Check() const;
};

struct PushPlan {
  bool feasible = false;
  std::string reason;                        // why not, when infeasible
  Pose base_from_above = Pose::Identity();   // tool poses (z down, x along the board)
  Pose base_from_start = Pose::Identity();
  Pose base_from_end = Pose::Identity();
  Vec3d direction = Vec3d::Zero();           // unit, horizontal: the sweep
  double top_z = 0;                          // m: the board's highest point (estimated)
};

// The 8 corners of the model's box `object_bounds` at `base_from_object` (base frame).
std::array<Vec3d, 8> BoxCorners(const Pose& base_from_object, const Bounds& object_bounds);
// The highest of them (base z): how high a board reaches.
double HighestCorner(const Pose& base_from_object, const Bounds& object_bounds);

// The pusher's box in the tool frame: the palm's footprint (PalmSize), from the cups' lips
// (tool z = 0) up to the back of the palm; centre at z = -(cup_height + palm_thickness) / 2.
Vec3d PusherSize(const SuctionGripper& gripper);

// Plans a push of the board at `base_from_object` (the model's box `object_bounds`): the sweep
// runs horizontally across the board's length (for a board standing on its end: towards the
// region's centre), in the direction that points towards the region's centre first, the
// pusher's lower edge depth_below_top under the board's highest corner (raised, down to
// min_bite, above whatever is measured in the start's column); the pusher slides along the
// board (up to max_slide) or turns to the other side when its footprint at the start or the
// end would leave `region` (x0, y0, z0, x1, y1, z1 in the base frame; the cell's bin).
// Returns feasible = false with a reason when no sweep fits. Throws Error for invalid options,
// a non-finite pose or a region that is not 6 ordered numbers.
PushPlan PlanPush(const Pose& base_from_object, const Bounds& object_bounds, const std::vector<Vec3f>& points_in_base,
                  const SuctionGripper& gripper, const std::vector<double>& region, const PushOptions& options = {});
// Every sweep PlanPush would consider, one per direction (the preferred first; at most two):
// a controller that already pushed one way without effect takes the other. Empty, with *reason
// (if given) saying why, when none fits.
std::vector<PushPlan> PlanPushes(const Pose& base_from_object, const Bounds& object_bounds,
                                 const std::vector<Vec3f>& points_in_base, const SuctionGripper& gripper,
                                 const std::vector<double>& region, const PushOptions& options = {},
                                 std::string* reason = nullptr);

}  // namespace pickpose
