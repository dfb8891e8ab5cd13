#include "pickpose/trial/push_physics.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {

std::string PushRunOptions::Check() const {
  if (!(speed > 0 && speed <= 2)) return "speed must be in (0, 2] m/s";
  if (!(max_force > 0)) return "max_force must be > 0 N";
  if (!(friction >= 0 && friction <= 10)) return "friction must be in [0, 10]";
  return "";
}

PushRun RunPush(PhysicsWorld& world, const SuctionGripper& g, const PushPlan& plan, const PushRunOptions& o) {
  RequireValid(o, "push run options");
  RequireValid(g, "suction gripper");
  Require(plan.feasible, "RunPush: the push plan is not feasible (" + plan.reason + ")");
  Require(plan.base_from_above.matrix().allFinite() && plan.base_from_start.matrix().allFinite() &&
              plan.base_from_end.matrix().allFinite(),
          "RunPush: non-finite push poses");
  PushRun run;
  const double dt = world.TimeStep();
  PhysicsBody part;
  part.box_size = PusherSize(g);
  part.friction = o.friction;
  part.world_from_body = MakePose(Mat3d::Identity(), Vec3d(0, 0, -0.5 * part.box_size.z()));  // body_from_part
  const int pusher = world.AddKinematic({part}, plan.base_from_above);
  auto force = [&]() {
    double impulse = 0;
    for (const WorldContact& c : world.Contacts(pusher)) impulse += c.impulse;
    return impulse / dt;
  };
  Pose tool = plan.base_from_above;
  // Moves the tool in a straight line to `to`; false when the force limit stopped it.
  auto move = [&](const Vec3d& to, bool limited, double* done) {
    const Vec3d from = tool.translation();
    const double length = (to - from).norm();
    for (double s = 0; s < length;) {
      s = std::min(length, s + o.speed * dt);
      tool.translation() = length > 0 ? Vec3d(from + (to - from) * (s / length)) : from;
      world.SetKinematicPose(pusher, tool);
      world.Step();
      run.simulated_time += dt;
      if (done) *done = s;
      if (limited && force() > o.max_force) return false;
    }
    return true;
  };
  std::ostringstream detail;
  double descended = 0;
  const double descent = (plan.base_from_start.translation() - plan.base_from_above.translation()).norm();
  if (!move(plan.base_from_start.translation(), true, &descended)) {
    run.stopped = true;
    detail << "stopped on contact " << std::max(0.0, descent - descended) * 1000 << " mm above the start";
  } else if (!move(plan.base_from_end.translation(), true, &run.swept)) {
    run.stopped = true;
    detail << "stopped by the force limit after " << run.swept * 1000 << " mm of the sweep";
  } else {
    detail << "swept " << run.swept * 1000 << " mm";
  }
  const double lift = (plan.base_from_above.translation() - plan.base_from_start.translation()).norm();
  move(tool.translation() + Vec3d(0, 0, lift), false, nullptr);
  world.Remove(pusher);
  run.detail = detail.str();
  return run;
}

}  // namespace pickpose
