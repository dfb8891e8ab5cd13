#include "pickpose/trial/jaw_physics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"

namespace pickpose {
namespace {

Pose Offset(const Vec3d& t) {
  Pose p = Pose::Identity();
  p.translation() = t;
  return p;
}

}  // namespace

std::string JawRunOptions::Check() const {
  if (!(approach_speed > 0 && approach_speed <= 2)) return "approach_speed must be in (0, 2] m/s";
  if (!(close_speed > 0 && close_speed <= 1)) return "close_speed must be in (0, 1] m/s";
  if (!(max_close_time > 0 && max_close_time <= 30)) return "max_close_time must be in (0, 30] s";
  if (!(settle_time >= 0 && settle_time <= 5)) return "settle_time must be in [0, 5] s";
  if (!(initial_stiffness >= 1e3 && initial_stiffness <= 1e9)) return "initial_stiffness must be in [1e3, 1e9] N/m";
  if (!(lift_height > 0 && lift_height <= 1)) return "lift_height must be in (0, 1] m";
  if (!(lift_speed > 0 && lift_speed <= 2)) return "lift_speed must be in (0, 2] m/s";
  if (!(hold_time >= 0 && hold_time <= 30)) return "hold_time must be in [0, 30] s";
  if (!(min_lift_fraction > 0 && min_lift_fraction <= 1)) return "min_lift_fraction must be in (0, 1]";
  return "";
}

JawRun RunJawGrasp(PhysicsWorld& world, const JawGripper& g, const Pose& base_from_pregrasp, const Pose& base_from_tool,
                   double opening, const JawRunOptions& o) {
  RequireValid(g, "jaw gripper");
  RequireValid(o, "jaw run options");
  Require(base_from_pregrasp.matrix().allFinite() && base_from_tool.matrix().allFinite(), "RunJawGrasp: non-finite grasp pose");
  Require(std::isfinite(opening) && opening > 0 && opening <= g.stroke + 1e-9, "RunJawGrasp: opening ", opening,
          " m is outside (0, stroke]");
  JawRun run;
  const double dt = world.TimeStep();
  // The bodies: the palm (fixed size) and one finger box per side.
  const auto boxes = JawBoxes(g, g.stroke);
  const auto part = [](const Vec3d& size) {
    PhysicsBody b;
    b.box_size = size;
    return b;
  };
  const Pose tool_from_palm = boxes[2].tool_from_box;
  const double finger_z = boxes[0].tool_from_box.translation().z();
  std::array<double, 2> gap = {0.5 * opening, 0.5 * opening};  // each pad's distance from the tool's z axis
  const auto tool_from_finger = [&](int i) {
    return Offset(Vec3d((i == 0 ? -1 : 1) * (gap[i] + 0.5 * g.finger_thickness), 0, finger_z));
  };
  const int palm_id = world.AddKinematic({part(boxes[2].size)}, base_from_pregrasp * tool_from_palm);
  std::array<int, 2> finger_id{};
  for (int i = 0; i < 2; ++i) {
    finger_id[i] = world.AddKinematic({part(boxes[i].size)}, base_from_pregrasp * tool_from_finger(i));
    world.SetContactFriction(finger_id[i], g.friction, g.pad_torsion);
  }
  const std::vector<int> gripper_ids = {palm_id, finger_id[0], finger_id[1]};
  const auto is_gripper = [&](int id) { return std::find(gripper_ids.begin(), gripper_ids.end(), id) != gripper_ids.end(); };
  const auto place = [&](const Pose& tool) {
    world.SetKinematicPose(palm_id, tool * tool_from_palm);
    for (int i = 0; i < 2; ++i) world.SetKinematicPose(finger_id[i], tool * tool_from_finger(i));
  };
  const auto remove_gripper = [&]() {
    for (int id : gripper_ids) world.Remove(id);
  };
  // Approach: straight from the pre-grasp to the grasp; a finger or the palm pressing on a
  // fixed surface (table, bin) stops the arm there.
  const Vec3d travel_vec = base_from_tool.translation() - base_from_pregrasp.translation();
  const double distance = travel_vec.norm();
  const Vec3d dir = distance > 0 ? Vec3d(travel_vec / distance) : Vec3d(base_from_tool.linear().col(2));
  Pose tool = base_from_pregrasp;
  tool.linear() = base_from_tool.linear();
  double s = 0;
  while (s < distance) {
    s = std::min(distance, s + o.approach_speed * dt);
    tool.translation() = base_from_pregrasp.translation() + s * dir;
    place(tool);
    world.Step();
    run.simulated_time += dt;
    bool pressed = false;
    for (int id : gripper_ids)
      for (const WorldContact& c : world.Contacts(id))
        if (!is_gripper(c.other) && world.Contains(c.other) && !world.IsDynamic(c.other) && c.distance < -0.002) pressed = true;
    if (pressed) {
      run.bottomed = true;
      break;
    }
  }
  run.travel = s;

  // Close: each finger moves in at close_speed until it touches a dynamic body; then it is
  // force-controlled (below), pressing with about grip_force instead of a kinematic body's
  // unlimited push. The solver's normal impulses bound the pads' friction at mu times that
  // force, which alone holds the body.
  const double step = o.close_speed * dt;
  struct Touch {
    int body = -1;
    double force = 0;  // N, normal, from that body
  };
  // The body a pad touches (its deepest contact within `reach`: contacts persist a little apart
  // while the solver works) and the normal force of the pad's contacts with it.
  const auto touch = [&](int i, double reach) {
    Touch best;
    double deepest = reach;
    for (const WorldContact& c : world.Contacts(finger_id[i])) {
      if (is_gripper(c.other) || !world.Contains(c.other) || !world.IsDynamic(c.other) || c.distance > reach) continue;
      if (best.body < 0 || c.distance < deepest) deepest = c.distance, best.body = c.other;
    }
    for (const WorldContact& c : world.Contacts(finger_id[i]))
      if (c.other == best.body && c.distance <= reach) best.force += c.impulse / dt;
    return best;
  };
  std::array<Touch, 2> touching;
  // Per finger: the pad force, low-pass filtered (the solver's impulses move between a
  // manifold's points from step to step), the contact's stiffness (N/m) estimated from the
  // filtered force against the finger's motion, and contact kept through short losses. A
  // finger in contact moves by half the displacement that the stiffness says would reach the
  // grip force, at most a quarter of the free closing step; a free finger closes at close_speed.
  std::array<double, 2> stiffness{o.initial_stiffness, o.initial_stiffness}, last_gap = gap, force{0, 0}, last_force{0, 0};
  std::array<int, 2> lost{1000, 1000};  // steps since the pad last touched a body
  const auto control = [&](double reach) {
    for (int i = 0; i < 2; ++i) {
      touching[i] = touch(i, reach);
      lost[i] = touching[i].body >= 0 ? 0 : lost[i] + 1;
      force[i] = 0.7 * force[i] + 0.3 * touching[i].force;
      double move = step;
      if (lost[i] < 12) {
        const double dg = last_gap[i] - gap[i], df = force[i] - last_force[i];
        if (std::abs(dg) > 1e-6) stiffness[i] = std::clamp(0.8 * stiffness[i] + 0.2 * std::abs(df / dg), 1e4, 1e8);
        move = std::clamp(0.5 * (g.grip_force - force[i]) / stiffness[i], -0.25 * step, 0.25 * step);
      } else {
        force[i] = 0;
      }
      last_gap[i] = gap[i];
      last_force[i] = force[i];
      gap[i] = std::clamp(gap[i] - move, 0.0, 0.5 * g.stroke);
    }
  };
  // Both pads on one body: each touched it within the last few steps.
  int held_body = -1;
  const auto both_on = [&]() {
    if (touching[0].body >= 0 && touching[0].body == touching[1].body) held_body = touching[0].body;
    return held_body >= 0 && lost[0] < 12 && lost[1] < 12 &&
           (touching[0].body == held_body || touching[0].body < 0) && (touching[1].body == held_body || touching[1].body < 0);
  };
  const int settle_steps = std::max(1, static_cast<int>(std::round(o.settle_time / dt)));
  int gripped = 0;
  constexpr double kFirstTouch = 0.0005, kStillTouching = 0.002;  // m
  for (double t = 0; t < o.max_close_time && gripped < settle_steps; t += dt) {
    control(kFirstTouch);
    place(tool);
    world.Step();
    run.simulated_time += dt;
    gripped = both_on() && std::min(force[0], force[1]) >= 0.5 * g.grip_force ? gripped + 1 : 0;
    if (gap[0] + gap[1] <= 1e-4 && !both_on()) break;  // closed on nothing
  }
  run.closed_opening = gap[0] + gap[1];
  if (gripped < settle_steps) {
    run.outcome = run.closed_opening <= 1e-3 ? "missed" : "no_grip";
    char buf[200];
    std::snprintf(buf, sizeof buf, "%sfingers closed to %.1f mm without both pads on one body",
                  run.bottomed ? "stopped early on a fixed surface; " : "", 1000 * run.closed_opening);
    run.detail = buf;
    remove_gripper();
    return run;
  }
  const int body = held_body;
  const double z0 = world.PoseOf(body).translation().z();

  // Lift straight up, then hold, pressing all the while.
  const int lift_steps = std::max(1, static_cast<int>(std::round(o.lift_height / o.lift_speed / dt)));
  const int hold_steps = static_cast<int>(std::round(o.hold_time / dt));
  const Vec3d bottom = tool.translation();
  double force_sum = 0;
  int force_count = 0;
  for (int k = 0; k < lift_steps + hold_steps; ++k) {
    // A smooth lift (smoothstep: zero speed at both ends), as an arm's trajectory is: a jerk
    // to full speed would pull the body out of the pads' friction for no reason.
    const double f = std::min(1.0, static_cast<double>(k + 1) / lift_steps);
    tool.translation() = bottom + Vec3d(0, 0, o.lift_height * f * f * (3 - 2 * f));
    control(kStillTouching);
    place(tool);
    world.Step();
    run.simulated_time += dt;
    if (k >= lift_steps) {
      force_sum += 0.5 * (force[0] + force[1]);
      ++force_count;
    }
  }
  control(kStillTouching);
  if (both_on() && held_body == body && world.PoseOf(body).translation().z() - z0 >= o.min_lift_fraction * o.lift_height)
    run.held.push_back(body);

  char buf[200];
  if (!run.held.empty()) {
    run.outcome = "held";
    run.grip_force = force_count ? force_sum / force_count : 0;
    std::snprintf(buf, sizeof buf, "gripped at %.1f mm, %.0f N per pad over the hold", 1000 * run.closed_opening, run.grip_force);
  } else {
    run.outcome = "slipped";
    std::snprintf(buf, sizeof buf, "gripped at %.1f mm, lost during the lift or the hold", 1000 * run.closed_opening);
  }
  run.detail = buf;
  remove_gripper();
  return run;
}

}  // namespace pickpose
