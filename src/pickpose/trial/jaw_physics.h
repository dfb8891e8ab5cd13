// pickpose/trial/jaw_physics.h: a parallel-jaw grasp (grasp/parallel_jaw.h, the Robotiq 2F-85)
// executed in the physics world.
//
// The gripper is three kinematic bodies in the Bullet world: the palm and the two fingers. No
// joint or fixed constraint links it to the object: the fingers hold only through Bullet's
// contact friction, at the gripper's coefficient (JawGripper::friction, mu 0.5, set on the pads'
// contacts whatever the object's own coefficient). The arm moves the gripper from the pre-grasp
// along the approach to the planned grasp (stopping early where a finger or the palm presses on
// a fixed surface, as a force-limited approach does). The fingers then close symmetrically at
// close_speed, each until it touches a body; a touching finger is force-controlled: it moves by
// half the displacement that the contact's estimated stiffness says would bring the normal force
// on its pad (the solver's normal impulses over the step) to the grip force (2F-85: 20-235 N),
// at most close_speed, so that it presses with about the grip force
// rather than with a kinematic body's unlimited push, and the contact friction is bounded by mu
// times that force. Closed with both pads at half the grip force or more on one body for
// settle_time, the gripper lifts lift_height (10 cm) straight up and holds for hold_time (1 s);
// the body counts as held when both pads still touch it and it rose at least
// min_lift_fraction of the lift.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/grasp/parallel_jaw.h"
#include "pickpose/sim/world.h"

namespace pickpose {

struct JawRunOptions {
  double approach_speed = 0.20;  // m/s along the approach
  double close_speed = 0.05;     // m/s per finger (2F-85: 20-150 mm/s)
  double max_close_time = 2.0;   // s: closing gives up after this
  double settle_time = 0.15;     // s: both fingers at the grip force this long before the lift
  double initial_stiffness = 2e4;  // N/m: first guess of a contact's stiffness (the force controller learns it)
  double lift_height = 0.10;     // m, straight up in the world
  double lift_speed = 0.20;      // m/s
  double hold_time = 1.0;        // s held at the top
  double min_lift_fraction = 0.8;  // a held body rose at least this fraction of lift_height
  template <class V> void Visit(V& v) {
    v("approach_speed", approach_speed, "m/s", "speed along the approach");
    v("close_speed", close_speed, "m/s", "closing speed of each finger");
    v("max_close_time", max_close_time, "s", "longest closing");
    v("settle_time", settle_time, "s", "time gripped at the grip force before the lift");
    v("initial_stiffness", initial_stiffness, "N/m", "force control: first guess of the contact stiffness");
    v("lift_height", lift_height, "m", "lift straight up");
    v("lift_speed", lift_speed, "m/s", "lift speed");
    v("hold_time", hold_time, "s", "time the body must stay held at the top");
    v("min_lift_fraction", min_lift_fraction, "1", "fraction of the lift a held body must have risen");
  }
  std::string Check() const;
};

struct JawRun {
  std::string outcome;           // "held", "missed" (closed on nothing), "slipped" (lost during the lift
                                 // or hold), "no_grip" (the pads never both on one body)
  std::string detail;            // what happened, for the records
  bool bottomed = false;         // the approach stopped early on a fixed surface
  double travel = 0;             // m moved from the pre-grasp along the approach
  double closed_opening = 0;     // m: pad gap when the grip was established
  double grip_force = 0;         // N: mean force per pad over the hold (0 when nothing was held)
  std::vector<int> held;         // bodies held at the end
  double simulated_time = 0;     // s of robot motion simulated
};

// Runs the grasp with the pads `opening` apart at the start and leaves the world with the
// gripper removed and the held bodies where the gripper held them (the caller takes them away).
// Throws Error for invalid options or non-finite poses.
JawRun RunJawGrasp(PhysicsWorld& world, const JawGripper& gripper, const Pose& base_from_pregrasp,
                   const Pose& base_from_tool, double opening, const JawRunOptions& options = {});

}  // namespace pickpose
