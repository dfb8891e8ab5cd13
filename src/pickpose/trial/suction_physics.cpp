#include "pickpose/trial/suction_physics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <cstdio>
#include <set>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

Pose Offset(const Vec3d& t) { return MakePose(Mat3d::Identity(), t); }

// A cup's collision shape: a 16-sided prism of the lip's radius, centred on its body origin,
// ending kLipInset short of the lip so that its collision margin (1 mm) does not press on the
// surface the lip rests on (the seal test works on the lip itself, by rays).
constexpr double kLipInset = 0.002;

// A body for the records: the grasp's own, another movable body, or a fixed one (bin, floor).
std::string BodyName(const PhysicsWorld& world, int body, int target) {
  if (body < 0 || !world.Contains(body)) return "nothing";
  if (body == target) return "the board under the grasp";
  return world.IsDynamic(body) ? "another movable body (" + std::to_string(body) + ")" : "a fixed body (" + std::to_string(body) + ")";
}
PhysicsBody CupShape(const SuctionGripper& g, double friction) {
  PhysicsBody b;
  const double r = g.CupRadius() - 0.001, h = g.cup_height;
  for (int k = 0; k < 16; ++k) {
    const double a = 2 * kPi * k / 16;
    for (double z : {-0.5 * h, 0.5 * h - kLipInset})
      b.hull.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), static_cast<float>(z));
  }
  b.friction = friction;
  return b;
}

}  // namespace

std::string SuctionRunOptions::Check() const {
  if (!(approach_speed > 0 && approach_speed <= 5)) return "approach_speed must be in (0, 5] m/s";
  if (!(dwell_time >= 0 && dwell_time <= 10)) return "dwell_time must be in [0, 10] s";
  if (!(lift_height >= 0 && lift_height <= 2)) return "lift_height must be in [0, 2] m";
  if (!(lift_speed > 0 && lift_speed <= 5)) return "lift_speed must be in (0, 5] m/s";
  if (!(hold_time >= 0 && hold_time <= 60)) return "hold_time must be in [0, 60] s";
  if (rim_samples < 8 || rim_samples > 720) return "rim_samples must be in [8, 720]";
  if (!(cup_friction >= 0 && cup_friction <= 5)) return "cup_friction must be in [0, 5]";
  if (!(min_lift_fraction > 0 && min_lift_fraction <= 1)) return "min_lift_fraction must be in (0, 1]";
  return "";
}

CupSeal MeasureCupSeal(const PhysicsWorld& world, const SuctionGripper& g, const Pose& world_from_lip, int body,
                       const std::vector<int>& exclude, int rim_samples, double reach_back, double reach_ahead) {
  CupSeal s;
  const Vec3d axis = world_from_lip.linear().col(2);
  const double r = g.CupRadius();
  struct Sample {
    double x, y, d;
    int body;
  };
  std::vector<Sample> hits;
  double first = 1e30;
  auto cast = [&](double x, double y) -> int {
    const Vec3d p = world_from_lip * Vec3d(x, y, 0);
    const RayHit h = world.CastRay(p - reach_back * axis, p + reach_ahead * axis, body, exclude);
    if (!h.Hit()) return -1;
    const double d = h.distance - reach_back;
    first = std::min(first, d);
    hits.push_back({x, y, d, h.body});
    return h.body;
  };
  const int centre_body = cast(0, 0);
  for (int k = 0; k < rim_samples; ++k) {
    const double a = 2 * kPi * k / rim_samples;
    cast(r * std::cos(a), r * std::sin(a));
  }
  if (hits.empty()) return s;
  s.touched = true;
  s.first_contact = first;
  // hits[0] is the centre's when its ray hit; the rim samples follow.
  const std::size_t rim_begin = centre_body >= 0 ? 1 : 0;
  int target = body >= 0 ? body : centre_body;
  if (target < 0) {  // nothing under the centre: the body most rim samples hit
    std::map<int, int> count;
    for (std::size_t i = rim_begin; i < hits.size(); ++i) ++count[hits[i].body];
    int best = 0;
    for (const auto& [id, n] : count)
      if (n > best) { best = n; target = id; }
  }
  s.body = target;
  // Least-squares plane d = a + b x + c y through the samples on the body (rim and centre).
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Vec3d atb = Vec3d::Zero();
  int n = 0;
  for (const auto& h : hits) {
    if (h.body != target) continue;
    const Vec3d row(1, h.x, h.y);
    ata += row * row.transpose();
    atb += row * h.d;
    ++n;
  }
  if (n < 4 || std::abs(ata.determinant()) < 1e-18) return s;
  const Vec3d abc = ata.ldlt().solve(atb);
  const double slope = std::hypot(abc[1], abc[2]);
  s.tilt_deg = std::atan(slope) * 180 / kPi;
  s.gap = abc[0];
  int good = 0;
  for (std::size_t i = rim_begin; i < hits.size(); ++i) {  // rim samples only
    const auto& h = hits[i];
    if (h.body == target && std::abs(h.d - (abc[0] + abc[1] * h.x + abc[2] * h.y)) <= g.seal_tolerance) ++good;
  }
  s.coverage = static_cast<double>(good) / rim_samples;
  // The bellows tilts up to the limit to meet the plane; its nearest rim point must touch.
  const double nearest = abc[0] - r * slope;
  s.sealed = s.coverage >= g.seal_fraction && s.tilt_deg <= g.max_seal_tilt_deg && nearest <= g.seal_tolerance;
  return s;
}

SuctionRun RunSuctionGrasp(PhysicsWorld& world, const SuctionGripper& g, const Pose& base_from_pregrasp,
                           const Pose& base_from_tool, const SuctionRunOptions& o) {
  RequireValid(g, "suction gripper");
  RequireValid(o, "suction run options");
  Require(base_from_pregrasp.matrix().allFinite() && base_from_tool.matrix().allFinite(),
          "RunSuctionGrasp: non-finite grasp pose");
  SuctionRun run;
  const std::vector<Vec3d> cups = g.CupCentres();
  const std::size_t n = cups.size();
  const double half_stroke = 0.5 * g.stroke, dt = world.TimeStep();

  // The gripper's bodies: the palm behind the cups, one kinematic body per cup.
  PhysicsBody palm_part;
  const Vec2d palm = g.PalmSize();
  palm_part.box_size = Vec3d(palm.x(), palm.y(), g.palm_thickness);
  const Pose tool_from_palm = Offset(Vec3d(0, 0, -(g.cup_height + 0.5 * g.palm_thickness)));
  const int palm_id = world.AddKinematic({palm_part}, base_from_pregrasp * tool_from_palm);
  std::vector<double> ext(n, half_stroke);  // lip position along the tool z: +stroke/2 = fully out
  auto tool_from_cup = [&](std::size_t i) { return Offset(Vec3d(cups[i].x(), cups[i].y(), ext[i] - 0.5 * g.cup_height)); };
  auto tool_from_lip = [&](std::size_t i) { return Offset(Vec3d(cups[i].x(), cups[i].y(), ext[i])); };
  std::vector<int> cup_ids(n), exclude{palm_id};
  for (std::size_t i = 0; i < n; ++i) {
    cup_ids[i] = world.AddKinematic({CupShape(g, o.cup_friction)}, base_from_pregrasp * tool_from_cup(i));
    exclude.push_back(cup_ids[i]);
  }
  auto place = [&](const Pose& tool) {
    world.SetKinematicPose(palm_id, tool * tool_from_palm);
    for (std::size_t i = 0; i < n; ++i) world.SetKinematicPose(cup_ids[i], tool * tool_from_cup(i));
  };
  auto remove_gripper = [&]() {
    for (int id : exclude) world.Remove(id);
  };

  // Approach: the palm moves along the approach; each bellows lip rests on the first surface
  // under it; a cup that bottoms out (or the palm touching) stops the arm.
  const Vec3d travel_vec = base_from_tool.translation() - base_from_pregrasp.translation();
  const double distance = travel_vec.norm();
  const Vec3d dir = distance > 0 ? Vec3d(travel_vec / distance) : Vec3d(base_from_tool.linear().col(2));
  Pose tool = base_from_pregrasp;
  tool.linear() = base_from_tool.linear();
  double s = 0;
  std::string stopped_by;  // what stopped the arm early, for the record
  // The body a middle cup meets at the planned grasp: the one the grasp is for (for the records).
  int seal_target = -1;
  {
    const std::size_t mid = n / 2;
    const CupSeal m = MeasureCupSeal(world, g, base_from_tool * Offset(Vec3d(cups[mid].x(), cups[mid].y(), 0)), -1, exclude,
                                     12, g.cup_height, half_stroke + 0.01);
    if (m.touched) seal_target = m.body;
  }
  while (true) {
    s = std::min(distance, s + o.approach_speed * dt);
    tool.translation() = base_from_pregrasp.translation() + s * dir;
    bool bottom = false;
    for (std::size_t i = 0; i < n; ++i) {
      const Pose lip0 = tool * Offset(Vec3d(cups[i].x(), cups[i].y(), 0));
      const CupSeal m = MeasureCupSeal(world, g, lip0, -1, exclude, 12, g.cup_height, half_stroke + 0.002);
      if (!m.touched) {
        ext[i] = half_stroke;
      } else {
        if (m.first_contact < -half_stroke && !bottom) {
          bottom = true;
          stopped_by = "cup " + std::to_string(i) + " bottomed out on " + BodyName(world, m.body, seal_target);
        }
        ext[i] = std::clamp(m.first_contact, -half_stroke, half_stroke);
      }
    }
    place(tool);
    world.Step();
    run.simulated_time += dt;
    bool palm_hit = false;
    for (const WorldContact& c : world.Contacts(palm_id))
      if (c.distance < -0.002 && std::find(exclude.begin(), exclude.end(), c.other) == exclude.end() && !palm_hit) {
        palm_hit = true;
        if (!bottom) stopped_by = "the palm touched " + BodyName(world, c.other, seal_target);
      }
    if (bottom || palm_hit) {
      run.bottomed = true;
      break;
    }
    if (s >= distance) break;
  }
  run.travel = s;

  // Seals at contact.
  std::vector<CupSeal> seal(n);
  std::vector<bool> sealed(n, false);
  for (std::size_t i = 0; i < n; ++i) {
    seal[i] = MeasureCupSeal(world, g, tool * tool_from_lip(i), -1, exclude, o.rim_samples, 0.01, g.seal_tolerance + 0.003);
    sealed[i] = seal[i].sealed;
    run.cups_sealed_at_contact += sealed[i] ? 1 : 0;
  }
  // One vacuum line: an open cup vents it, nothing pulls.
  const bool vented = g.shared_vacuum && run.cups_sealed_at_contact > 0 && run.cups_sealed_at_contact < static_cast<int>(n);
  // The open cups, for the record: rim coverage, tilt and where the surface is along the axis.
  const auto open_cups = [&]() {
    std::string text;
    char buf[160];
    for (std::size_t i = 0; i < n; ++i) {
      if (sealed[i]) continue;
      std::snprintf(buf, sizeof(buf), "%scup %zu: rim %.0f %%, tilt %.1f deg, gap %.1f mm", text.empty() ? "" : "; ", i,
                    100 * seal[i].coverage, seal[i].tilt_deg, 1000 * seal[i].gap);
      text += buf;
    }
    return text;
  };
  if (run.cups_sealed_at_contact == 0 || vented) {
    double best_cov = 0, best_tilt = 90;
    for (const auto& c : seal) { best_cov = std::max(best_cov, c.coverage); best_tilt = std::min(best_tilt, c.tilt_deg); }
    run.outcome = vented ? "leak" : "no_seal";
    run.detail = std::string(run.bottomed ? "stopped early (" + stopped_by + "); " : "") +
                 (vented ? std::to_string(n - run.cups_sealed_at_contact) + " of " + std::to_string(n) +
                               " cups open: the shared vacuum line vents (" + open_cups() + ")"
                         : "no cup sealed (best rim coverage " + std::to_string(best_cov) + ", smallest tilt " +
                               std::to_string(best_tilt) + " deg)");
    remove_gripper();
    return run;
  }
  std::map<int, double> start_z;
  // A sealed cup holds the surface under its lip with its bellows: three points of the surface
  // (on a circle of 0.8 lip radii, so that the cup resists a moment, as a real lip does) are
  // pulled by spring-dampers towards their places on the lip, each force capped at a third of
  // the cup's vacuum force. Stiffness: the vacuum force at 20 mm of stretch (soft bellows; stable
  // at the 1/240 s step), damping 0.7 of critical for a tenth of a kilogram per cup. The cup and
  // its body stop colliding (the seal holds the body, not the lip's shape).
  const double force = g.CupForce();
  const double stiffness = force / 0.020 / 3, damping = 2 * 0.7 * std::sqrt(stiffness * 0.1 / 3);
  std::vector<std::array<Vec3d, 3>> anchor(n);  // body frame
  std::vector<std::array<Vec3d, 3>> lip_points(n);  // tool frame
  for (std::size_t i = 0; i < n; ++i)
    if (sealed[i] && world.Contains(seal[i].body) && !world.IsDynamic(seal[i].body)) {
      run.outcome = "stuck";
      run.detail = "a cup sealed on a fixed surface (the bin or the floor): nothing to lift";
      remove_gripper();
      return run;
    }
  for (std::size_t i = 0; i < n; ++i) {
    if (!sealed[i] || !world.Contains(seal[i].body)) {
      sealed[i] = false;
      continue;
    }
    const Pose body_from_world = world.PoseOf(seal[i].body).inverse();
    for (int j = 0; j < 3; ++j) {
      const double a = 2 * kPi * j / 3, rr = 0.8 * g.CupRadius();
      lip_points[i][j] = tool_from_lip(i) * Vec3d(rr * std::cos(a), rr * std::sin(a), 0);
      const Pose lip = tool * tool_from_lip(i);
      anchor[i][j] = body_from_world * (tool * lip_points[i][j] + seal[i].gap * lip.linear().col(2));
    }
    world.SetCollision(cup_ids[i], seal[i].body, false);
    start_z[seal[i].body] = world.PoseOf(seal[i].body).translation().z();
  }

  // Dwell, lift straight up, hold; every sealed cup pulls its body; seals are re-checked.
  const int dwell_steps = static_cast<int>(std::round(o.dwell_time / dt));
  const int lift_steps = std::max(1, static_cast<int>(std::round(o.lift_height / o.lift_speed / dt)));
  const int hold_steps = static_cast<int>(std::round(o.hold_time / dt));
  const Vec3d top = tool.translation();
  std::string lost;  // how the first seal was lost, for the record
  for (int k = 0; k < dwell_steps + lift_steps + hold_steps; ++k) {
    const int lifted = std::clamp(k - dwell_steps + 1, 0, lift_steps);
    const bool lifting = k >= dwell_steps && k < dwell_steps + lift_steps;
    Pose now = tool;
    now.translation() = top + Vec3d(0, 0, o.lift_height * lifted / lift_steps);
    const Vec3d tool_velocity = lifting ? Vec3d(0, 0, o.lift_height / (lift_steps * dt)) : Vec3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      if (!sealed[i]) continue;
      const int body = seal[i].body;
      const Pose world_from_body = world.PoseOf(body);
      for (int j = 0; j < 3; ++j) {
        const Vec3d a = world_from_body * anchor[i][j];
        const Vec3d target = now * lip_points[i][j];
        Vec3d f = stiffness * (target - a) + damping * (tool_velocity - world.PointVelocity(body, a));
        if (f.norm() > force / 3) f *= force / 3 / f.norm();
        world.ApplyForce(body, f, a);
      }
    }
    place(now);
    world.Step();
    run.simulated_time += dt;
    for (std::size_t i = 0; i < n; ++i) {
      if (!sealed[i]) continue;
      const int body = seal[i].body;
      if (!world.Contains(body)) { sealed[i] = false; continue; }
      // The sealed lip stays on the surface as the bellows stretches under the load (the springs
      // above), out to the end of its stroke: the seal is re-tested with the lip where the
      // surface now is along the axis, within what is left of the stroke. It is lost when the
      // surface moves past that (the load exceeds what the bellows gives), tilts past the limit
      // or no longer meets the rim (slid over an edge).
      const double reach = std::max(0.0, half_stroke - ext[i]);
      CupSeal again = MeasureCupSeal(world, g, now * tool_from_lip(i), body, exclude, o.rim_samples, 0.01,
                                     reach + g.seal_tolerance + 0.003);
      if (!again.sealed && again.touched && again.gap > 0) {
        const double follow = std::min(again.gap, reach);
        again = MeasureCupSeal(world, g, now * tool_from_lip(i) * Offset(Vec3d(0, 0, follow)), body, exclude,
                               o.rim_samples, 0.01, g.seal_tolerance + 0.003);
        again.gap += follow;
      }
      if (!again.sealed) {
        sealed[i] = false;
        if (lost.empty()) {  // the first seal lost: where, and what else the body touched then
          char buf[200];
          std::snprintf(buf, sizeof(buf), "cup %zu lost its seal %.0f mm up (rim %.0f %%, tilt %.1f deg, gap %.1f mm)", i,
                        1000 * o.lift_height * lifted / lift_steps, 100 * again.coverage, again.tilt_deg,
                        1000 * again.gap);
          lost = buf;
          double load = 0;
          std::set<int> touching;
          for (const WorldContact& c : world.Contacts(body))
            if (world.Contains(c.other) && world.IsDynamic(c.other) &&
                std::find(exclude.begin(), exclude.end(), c.other) == exclude.end()) {
              touching.insert(c.other);
              load += c.impulse;
            }
          std::snprintf(buf, sizeof(buf), "; touching %zu other bodies (%.2f N s of contact impulse in the step)",
                        touching.size(), load);
          lost += buf;
        }
      }
    }
    if (g.shared_vacuum && std::find(sealed.begin(), sealed.end(), false) != sealed.end())
      std::fill(sealed.begin(), sealed.end(), false);  // the line vents: every cup lets go
  }
  std::set<int> held;
  for (std::size_t i = 0; i < n; ++i) {
    if (!sealed[i]) continue;
    ++run.cups_sealed_at_end;
    const int body = seal[i].body;
    if (world.Contains(body) && start_z.count(body) &&
        world.PoseOf(body).translation().z() - start_z[body] >= o.min_lift_fraction * o.lift_height)
      held.insert(body);
  }
  run.held.assign(held.begin(), held.end());
  if (!run.held.empty()) {
    run.outcome = "held";
    run.detail = std::to_string(run.cups_sealed_at_contact) + " cups sealed, " + std::to_string(run.cups_sealed_at_end) +
                 " still sealed after the hold";
  } else {
    run.outcome = "dropped";
    run.detail = std::to_string(run.cups_sealed_at_contact) + " cups sealed at contact, " +
                 std::to_string(run.cups_sealed_at_end) + " at the end: the body peeled off or slid away" +
                 (lost.empty() ? "" : " (" + lost + ")");
  }
  remove_gripper();
  return run;
}

}  // namespace pickpose
