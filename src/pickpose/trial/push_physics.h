// pickpose/trial/push_physics.h: a push (grasp/push.h) executed in the physics world.
//
// The pusher is one kinematic box in the Bullet world, the gripper seen from the side (its
// palm's footprint, the cups' length high: PusherSize). The arm lowers it from the plan's
// `above` pose onto the start, sweeps it to the end and lifts it back; the bodies it meets are
// pushed by Bullet's contacts alone. A force-limited arm stops where the contacts' normal force
// exceeds max_force (a collaborative arm's protective stop, about 150 N): the descent stops on
// anything it meets, the sweep stops against a jam (a board pressed against the wall).
#pragma once

#include <string>

#include "pickpose/grasp/push.h"
#include "pickpose/sim/world.h"

namespace pickpose {

struct PushRunOptions {
  double speed = 0.20;       // m/s along every segment
  double max_force = 150;    // N: contact force on the pusher that stops the arm
  double friction = 0.5;     // the pusher's surface
  template <class V> void Visit(V& v) {
    v("speed", speed, "m/s", "pusher speed along the descent, the sweep and the lift");
    v("max_force", max_force, "N", "contact force on the pusher that stops the arm (protective stop)");
    v("friction", friction, "-", "friction coefficient of the pusher");
  }
  std::string Check() const;
};

struct PushRun {
  double simulated_time = 0;  // s of motion simulated (descent, sweep, lift)
  double swept = 0;           // m of the sweep done (less than planned when the arm stopped)
  bool stopped = false;       // the force limit stopped the descent or the sweep
  std::string detail;         // what happened, for the records
};

// Runs `plan` (feasible) and leaves the world without the pusher; the caller lets the pile
// settle. Throws Error for an infeasible plan or invalid options.
PushRun RunPush(PhysicsWorld& world, const SuctionGripper& gripper, const PushPlan& plan, const PushRunOptions& options = {});

}  // namespace pickpose
