// pickpose/trial/suction_physics.h: a suction grasp executed in the physics world.
//
// The gripper (grasp/suction.h) is a set of kinematic bodies in the Bullet world: a palm and one
// body per cup. Nothing fixes the object to it. The arm moves the palm from the pre-grasp along
// the approach to the planned grasp; every cup is a bellows that gives way (its lip rests on the
// first surface under its rim, within its stroke); when a cup bottoms out (the surface is nearer
// than the stroke allows) the arm stops there, as a force-limited approach does.
// A cup seals only when its rim lies within seal_tolerance (1.5 mm) of the surface over at least
// seal_fraction (95 %) of its circumference, the surface being tilted at most max_seal_tilt_deg
// (10 degrees) from the cup (rim samples ray-cast along the cup's axis; a least-squares plane
// through the hits gives the tilt, its residuals the gaps). A sealed cup holds the body it sits
// on through its bellows: spring-dampers from three surface points under the lip towards the
// lip, their force capped at vacuum_pressure times the lip's area (60 kPa: 42 N per 30 mm cup),
// so a cup resists a pull and a moment only up to what its vacuum gives. No joint or fixed
// constraint links gripper and body. The seal is checked again every step with the lip where the
// surface is along the cup's axis, as far as the bellows' remaining stroke lets it follow (a sealed
// lip stays on the surface while the bellows stretch under the load), so a board that peels off
// (tilts over 10 degrees, or pulls further than the stroke gives: a load past the vacuum) or
// slides away is dropped; the record says which cup let go first, how far up, and how. With
// shared_vacuum (one line for all cups) nothing pulls unless every cup seals, and the first cup
// that loses its seal vents them all.
// The body must come up lift_height (10 cm) and stay held for hold_time (1 s).
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/grasp/suction.h"
#include "pickpose/sim/world.h"

namespace pickpose {

struct SuctionRunOptions {
  double approach_speed = 0.20;  // m/s along the approach
  double dwell_time = 0.10;      // s: the vacuum builds before the lift
  double lift_height = 0.10;     // m, straight up in the world
  double lift_speed = 0.20;      // m/s
  double hold_time = 1.0;        // s held at the top
  int rim_samples = 36;          // rays around each cup's rim
  double cup_friction = 1.0;     // rubber lips
  double min_lift_fraction = 0.8; // a held body rose at least this fraction of lift_height
  template <class V> void Visit(V& v) {
    v("approach_speed", approach_speed, "m/s", "speed along the approach");
    v("dwell_time", dwell_time, "s", "time pressed on the surface before the lift");
    v("lift_height", lift_height, "m", "lift straight up");
    v("lift_speed", lift_speed, "m/s", "lift speed");
    v("hold_time", hold_time, "s", "time the body must stay held at the top");
    v("rim_samples", rim_samples, "-", "rays around each cup's rim for the seal test");
    v("cup_friction", cup_friction, "-", "friction coefficient of the cups' lips");
    v("min_lift_fraction", min_lift_fraction, "1", "fraction of the lift a held body must have risen");
  }
  std::string Check() const;
};

// The seal of one cup whose lip centre and axis are `world_from_lip` (z along the axis, into
// the surface) against `body` (-1: the body under the lip's centre), the gripper's own bodies
// excluded.
struct CupSeal {
  int body = -1;            // the body sealed on (or under the centre)
  bool sealed = false;
  double coverage = 0;      // fraction of rim samples within the tolerance of the fitted plane, on `body`
  double tilt_deg = 90;     // surface plane vs the lip
  double gap = 0;           // m: the surface at the lip's centre along the axis (positive: beyond the lip)
  double first_contact = 0; // m: the nearest rim or centre hit along the axis, from the lip
  bool touched = false;     // some ray hit (first_contact is valid)
};
CupSeal MeasureCupSeal(const PhysicsWorld& world, const SuctionGripper& gripper, const Pose& world_from_lip,
                       int body, const std::vector<int>& exclude, int rim_samples, double reach_back, double reach_ahead);

struct SuctionRun {
  std::string outcome;            // "held", "no_seal", "leak" (shared vacuum, a cup open), "dropped",
                                  // "stuck" (sealed on a static body)
  std::string detail;             // what happened, for the records
  int cups_sealed_at_contact = 0;
  int cups_sealed_at_end = 0;
  bool bottomed = false;          // the arm stopped before the planned grasp (a cup bottomed out)
  double travel = 0;              // m moved from the pre-grasp along the approach
  std::vector<int> held;          // bodies held at the end (lifted and sealed)
  double simulated_time = 0;      // s of robot motion simulated (approach, dwell, lift, hold)
};

// Runs the grasp and leaves the world with the gripper removed and the held bodies where the
// gripper holds them (the caller takes them away). Throws Error for invalid options.
SuctionRun RunSuctionGrasp(PhysicsWorld& world, const SuctionGripper& gripper, const Pose& base_from_pregrasp,
                           const Pose& base_from_tool, const SuctionRunOptions& options = {});

}  // namespace pickpose
