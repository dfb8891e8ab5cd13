#include "pickpose/trial/plank_trial.h"

#include <chrono>
#include <cmath>
#include <set>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/eval/pose_error.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/trial/capture.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;
using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

}  // namespace

std::string PlankControllerOptions::Check() const {
  if (max_candidates < 1 || max_candidates > 100) return "max_candidates must be in [1, 100]";
  if (!(retry_distance >= 0 && retry_distance < 1)) return "retry_distance must be in [0, 1) m";
  if (recognition_rounds < 1 || recognition_rounds > 20) return "recognition_rounds must be in [1, 20]";
  if (!(hide_margin >= 0 && hide_margin < 0.2)) return "hide_margin must be in [0, 0.2) m";
  if (!workspace.empty() && workspace.size() != 6) return "workspace must be empty or 6 numbers (x0, y0, z0, x1, y1, z1)";
  if (workspace.size() == 6 && !(workspace[0] < workspace[3] && workspace[1] < workspace[4] && workspace[2] < workspace[5]))
    return "workspace: need x0 < x1, y0 < y1, z0 < z1";
  if (cloud_stride < 1 || cloud_stride > 16) return "cloud_stride must be in [1, 16]";
  if (pushes_per_pick < 0 || pushes_per_pick > 10) return "pushes_per_pick must be in [0, 10]";
  if (const std::string e = push.Check(); !e.empty()) return "push: " + e;
  if (const std::string e = gripper.Check(); !e.empty()) return "gripper: " + e;
  if (const std::string e = plan.Check(); !e.empty()) return "plan: " + e;
  if (const std::string e = ik.Check(); !e.empty()) return "ik: " + e;
  if (const std::string e = links.Check(); !e.empty()) return "links: " + e;
  return "";
}

std::string PlankTrialOptions::Check() const {
  if (picks < 1 || picks > 1000000) return "picks must be in [1, 1000000]";
  if (first_pile < 0) return "first_pile must be >= 0";
  if (max_failures_per_pile < 1) return "max_failures_per_pile must be >= 1";
  if (const std::string e = cell.Check(); !e.empty()) return "cell: " + e;
  if (const std::string e = controller.Check(); !e.empty()) return "controller: " + e;
  if (const std::string e = run.Check(); !e.empty()) return "run: " + e;
  if (const std::string e = push_run.Check(); !e.empty()) return "push_run: " + e;
  return "";
}

PlankController::PlankController(PlankRecognizer recognize, const Bounds& model_bounds, Arm arm,
                                 const PlankControllerOptions& options)
    : recognize_(std::move(recognize)), bounds_(model_bounds), arm_(std::move(arm)), options_(options) {
  RequireValid(options, "plank controller");
  Require(recognize_ != nullptr, "PlankController: no recogniser");
  Require(bounds_.Valid(), "PlankController: invalid model bounds");
}

PickDecision PlankController::Decide(const Observation& obs, Rng& rng, const std::vector<Vec3d>& failed,
                                     const std::vector<PushPlan>& pushed) const {
  PickDecision d;
  RgbdFrame frame;
  frame.color = obs.color;
  frame.depth = obs.depth;
  frame.intrinsics = obs.intrinsics;
  const Intrinsics& k = obs.intrinsics;
  // Plank paper Eq. 10: base_from_object = base_from_hand * hand_from_camera * camera_from_object.
  const Pose base_from_camera = obs.base_from_hand * obs.hand_from_camera;
  frame.up = UpInCamera(base_from_camera.inverse());
  std::vector<Vec3f> points;  // the whole measured scene, for the clearance checks
  {
    const auto t = Clock::now();
    for (int v = 0; v < obs.depth.height; v += options_.cloud_stride)
      for (int u = 0; u < obs.depth.width; u += options_.cloud_stride) {
        const float z = obs.depth.At(u, v);
        if (!(z > 0) || !std::isfinite(z)) continue;
        const Vec3d p((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
        points.push_back((base_from_camera * p).cast<float>());
      }
    d.planning_s += Since(t);
  }
  const Pose tool_from_hand = options_.gripper.HandFromTool().inverse();
  const Vec3d lo = bounds_.min.cast<double>() - Vec3d::Constant(options_.hide_margin);
  const Vec3d hi = bounds_.max.cast<double>() + Vec3d::Constant(options_.hide_margin);
  std::vector<Pose> refused;  // candidates inside the pick region that got no grasp (base frame)
  for (int round = 0; round < options_.recognition_rounds; ++round) {
    const auto t0 = Clock::now();
    const std::vector<PoseCandidate> found = recognize_(frame);
    d.perception_s += Since(t0);
    d.rounds = round + 1;
    if (round == 0) {
      d.candidates = static_cast<int>(found.size());
      if (!found.empty()) {
        d.estimate = found[0];
        d.base_from_object = base_from_camera * found[0].camera_from_object;
      }
    }
    if (found.empty()) {
      if (d.refusal.empty()) {
        d.refusal = "no_detection";
        d.reason = "no plank recognised";
      }
      break;
    }
    const auto t1 = Clock::now();
    const int n = std::min<int>(options_.max_candidates, static_cast<int>(found.size()));
    for (int c = 0; c < n; ++c) {
      const Pose base_from_object = base_from_camera * found[c].camera_from_object;
      SuctionGrasp g;
      auto refuse = [&](const std::string& kind, const std::string& why) {
        if (d.refusal.empty()) {
          d.refusal = kind;
          d.reason = why;
          d.grasp = g;
        }
      };
      const Vec3d centre = base_from_object * (0.5 * (bounds_.min + bounds_.max)).cast<double>();
      const auto& w = options_.workspace;
      if (w.size() == 6 && !(centre.x() >= w[0] && centre.y() >= w[1] && centre.z() >= w[2] && centre.x() <= w[3] &&
                             centre.y() <= w[4] && centre.z() <= w[5])) {
        refuse("outside", "the pose lies outside the pick region");
        continue;
      }
      refused.push_back(base_from_object);  // inside the region: a board a push may move
      g = PlanSuctionGrasp(base_from_object, bounds_, points, options_.gripper, options_.plan);
      if (!g.feasible) {
        refuse("no_grasp", "no grasp: " + g.reason);
        continue;
      }
      bool tried = false;
      for (const Vec3d& f : failed) tried = tried || (f - g.base_from_tool.translation()).norm() < options_.retry_distance;
      if (tried) {
        refuse("tried", "this grasp already failed on this pile");
        continue;
      }
      // Reachability and clearance: the flange at the pre-grasp (IK seeded by the imaging pose,
      // then other branches of the arm), along the approach to the grasp, with the arm's links
      // clear of the measured scene.
      std::string refusal, why;
      const auto path = PlanClearApproach(arm_, g.base_from_pregrasp * tool_from_hand, g.base_from_tool * tool_from_hand,
                                          {&obs.joints}, points, options_.links, options_.ik, rng, &refusal, &why);
      if (!path) {
        refuse(refusal, refusal == "unreachable" ? "the arm cannot reach the grasp" : why);
        continue;
      }
      d.chosen = c;
      d.estimate = found[c];
      d.base_from_object = base_from_object;
      d.grasp = g;
      d.reachable = true;
      d.pregrasp_joints = path->front();
      d.grasp_joints = path->back();
      d.approach_joints = *path;
      d.refusal.clear();
      d.reason.clear();
      d.planning_s += Since(t1);
      return d;
    }
    // Nothing graspable: cut these boards out of the depth (pixels whose point lies in a
    // candidate's box) and look again.
    std::vector<Pose> object_from_camera(n);
    for (int c = 0; c < n; ++c) object_from_camera[c] = found[c].camera_from_object.inverse();
    for (int v = 0; v < frame.depth.height; ++v)
      for (int u = 0; u < frame.depth.width; ++u) {
        float& z = frame.depth.At(u, v);
        if (!(z > 0)) continue;
        const Vec3d p((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
        for (int c = 0; c < n; ++c) {
          const Vec3d q = object_from_camera[c] * p;
          if ((q.array() >= lo.array()).all() && (q.array() <= hi.array()).all()) {
            z = 0;
            break;
          }
        }
      }
    d.planning_s += Since(t1);
  }
  if (options_.push.enabled && options_.pushes_per_pick > 0 && options_.workspace.size() == 6 && !refused.empty()) {
    const auto t2 = Clock::now();
    PlanPushInstead(obs, points, refused, pushed, rng, d);
    d.planning_s += Since(t2);
  }
  return d;
}

void PlankController::PlanPushInstead(const Observation& obs, const std::vector<Vec3f>& points,
                                      std::vector<Pose> refused, const std::vector<PushPlan>& pushed, Rng& rng,
                                      PickDecision& d) const {
  // The highest board first (its highest corner).
  std::stable_sort(refused.begin(), refused.end(), [&](const Pose& a, const Pose& b) {
    return HighestCorner(a, bounds_) > HighestCorner(b, bounds_);
  });
  const Pose tool_from_hand = options_.gripper.HandFromTool().inverse();
  // The arm's joints for a push: down onto the start with the links clear, then along the sweep
  // (links clear) and back up, each configuration by IK from the one before; empty and *why
  // when the arm cannot.
  auto arm_path = [&](const PushPlan& plan, std::string* why) -> std::vector<std::vector<double>> {
    std::string refusal;
    const auto down = PlanClearApproach(arm_, plan.base_from_above * tool_from_hand, plan.base_from_start * tool_from_hand,
                                        {&obs.joints}, points, options_.links, options_.ik, rng, &refusal, why);
    if (!down) {
      if (refusal == "unreachable") *why = "the arm cannot reach the push";
      return {};
    }
    const int samples = std::max(2, options_.links.path_samples);
    const auto sweep = ApproachPath(arm_, plan.base_from_start * tool_from_hand, plan.base_from_end * tool_from_hand,
                                    down->back(), samples, rng, options_.ik);
    const Vec3d rise = plan.base_from_above.translation() - plan.base_from_start.translation();
    const Pose base_from_lifted = MakePose(plan.base_from_end.linear(), plan.base_from_end.translation() + rise);
    const auto up = sweep ? ApproachPath(arm_, plan.base_from_end * tool_from_hand, base_from_lifted * tool_from_hand,
                                         sweep->back(), samples, rng, options_.ik)
                          : std::nullopt;
    if (!sweep || !up) {
      *why = "the arm cannot follow the push's sweep";
      return {};
    }
    if (LinkCollision(arm_, *sweep, points, options_.links).first >= 0) {
      *why = "the arm's links meet the scene along the push";
      return {};
    }
    std::vector<std::vector<double>> joints = *down;
    joints.insert(joints.end(), sweep->begin() + 1, sweep->end());
    joints.insert(joints.end(), up->begin() + 1, up->end());
    return joints;
  };
  auto made_before = [&](const PushPlan& plan) {
    for (const PushPlan& p : pushed)
      if ((p.base_from_start.translation() - plan.base_from_start.translation()).norm() < options_.retry_distance &&
          p.direction.dot(plan.direction) > 0.5)
        return true;
    return false;
  };
  std::string first_reason;
  for (const Pose& base_from_object : refused) {
    std::string none;
    const std::vector<PushPlan> plans =
        PlanPushes(base_from_object, bounds_, points, options_.gripper, options_.workspace, options_.push, &none);
    if (plans.empty() && first_reason.empty()) first_reason = none;
    for (const PushPlan& plan : plans) {
      std::string why;
      if (made_before(plan)) {
        why = "this push was already made on this pile";
      } else if (auto joints = arm_path(plan, &why); !joints.empty()) {
        d.push = plan;
        d.push_joints = std::move(joints);
        return;
      }
      if (first_reason.empty()) first_reason = why;
    }
  }
  d.push.reason = first_reason.empty() ? "no push planned" : first_reason;
}

TrialSummary Summarize(const std::vector<PickRecord>& records, const std::string& method) {
  TrialSummary s;
  s.method = method;
  std::set<int> piles;
  double cycle = 0, perception = 0;
  for (const PickRecord& r : records) {
    ++s.picks;
    s.successes += r.success ? 1 : 0;
    s.recognised += r.recognised ? 1 : 0;
    s.detections += r.candidates > 0 ? 1 : 0;
    s.pushes += r.pushes;
    s.grasps += r.planned ? 1 : 0;
    piles.insert(r.pile);
    s.photo_detections += r.photo_candidates;
    s.photo_rejected += r.photo_rejected;
    s.photos_grasped += r.photo_grasped ? 1 : 0;
    cycle += r.cycle_s;
    perception += r.perception_s;
    ++s.outcomes[r.outcome];
  }
  s.piles = static_cast<int>(piles.size());
  if (s.picks > 0) {
    s.recognition_rate = static_cast<double>(s.recognised) / s.picks;
    s.grasp_success_rate = static_cast<double>(s.successes) / s.picks;
    if (s.grasps > 0) s.success_per_grasp = static_cast<double>(s.successes) / s.grasps;
    s.mean_cycle_s = cycle / s.picks;
    s.mean_perception_s = perception / s.picks;
  }
  return s;
}

TrialSummary RunPlankTrial(PlankCell& cell, const PlankTrialOptions& o, const PlankRecognizer& recognize,
                           const std::function<void(const PickRecord&)>& on_record,
                           const std::function<void(int, int)>& progress, const TruthFilter& truth_filter,
                           const PickObserver& on_pick) {
  RequireValid(o, "plank trial");
  const Bounds bounds = ComputeBounds(cell.model().vertices);
  // The pick region is the cell's bin unless the options give one (a cell engineer sets it).
  PlankControllerOptions controller_options = o.controller;
  if (controller_options.workspace.empty()) controller_options.workspace = cell.BinRegion();
  if (controller_options.links.obstacles.empty()) controller_options.links.obstacles = cell.ObstacleBoxes();
  if (controller_options.plan.obstacles.empty()) controller_options.plan.obstacles = cell.ObstacleBoxes();
  const PlankController controller(recognize, bounds, cell.arm(), controller_options);
  std::vector<PickRecord> records;
  int pile = o.first_pile;
  cell.NewPile(pile);
  int failures = 0;
  std::vector<Vec3d> failed;  // the controller's memory of grasps that failed on this pile
  std::vector<PushPlan> pushed;  // ... and of the pushes it made on it
  for (int pick = 0; pick < o.picks; ++pick) {
    if (cell.Planks().empty() || failures >= o.max_failures_per_pile) {
      cell.NewPile(++pile);
      failures = 0;
      failed.clear();
      pushed.clear();
    }
    PickRecord r;
    r.pick = pick;
    r.pile = pile;
    r.method = o.method;
    // Everything the controller draws comes from the pick's own stream (noise, IK restarts).
    Rng rng = Rng::ForItem(static_cast<std::uint64_t>(o.seed) ^ 0x7121A15ULL, static_cast<std::uint64_t>(pick + o.first_pile * 1000003LL));
    Observation obs = cell.Capture(rng);
    PickDecision d = controller.Decide(obs, rng, failed, pushed);
    // Nothing graspable: the controller's push, executed, the pile settled, a new look.
    double push_perception = 0, push_planning = 0;
    std::string push_hit;
    while (!d.reachable && d.push.feasible && r.pushes < controller_options.pushes_per_pick) {
      // The scorer: the arm's links along the push against the world's true bodies.
      push_hit = ArmLinkHits(cell.world(), cell.arm(), d.push_joints);
      if (!push_hit.empty()) break;
      const PushRun run = RunPush(cell.world(), o.controller.gripper, d.push, o.push_run);
      ++r.pushes;
      pushed.push_back(d.push);
      r.push_detail = d.refusal + " (" + d.reason + "); pushed: " + run.detail;
      r.motion_s += run.simulated_time;
      push_perception += d.perception_s;
      push_planning += d.planning_s;
      cell.Settle();
      obs = cell.Capture(rng);
      d = controller.Decide(obs, rng, failed, pushed);
    }
    r.candidates = d.candidates;
    r.score = d.estimate.score;
    r.perception_s = d.perception_s + push_perception;
    r.planning_s = d.planning_s + push_planning;
    r.planned = d.reachable;
    r.reachable = d.reachable;
    r.grasp_in_base = d.grasp.feasible ? d.grasp.base_from_tool.translation() : d.base_from_object.translation();
    // The scorer: the estimate against the nearest plank still in the bin.
    std::vector<PlankTruth> truth = cell.Planks();
    if (truth_filter) truth = truth_filter(std::move(truth));
    if (d.candidates > 0) {
      double best = 1e30;
      for (const PlankTruth& t : truth) {
        const PoseError e = SymmetricPoseError(d.base_from_object, t.base_from_plank, cell.symmetries());
        const double cost = e.translation / 0.003 + e.rotation / (2 * kPi / 180);
        if (cost < best) {
          best = cost;
          r.nearest_plank = t.body;
          r.te_mm = e.translation * 1000;
          r.re_deg = e.rotation * 180 / kPi;
        }
      }
      r.recognised = r.nearest_plank >= 0 && r.te_mm < 3.0 && r.re_deg < 2.0;
    }
    if (!push_hit.empty()) {
      r.outcome = "arm_collision";
      r.cause = "push: " + push_hit;
    } else if (!d.reachable) {
      r.outcome = d.refusal.empty() ? "no_grasp" : d.refusal;
      r.cause = d.reason;
      if (!d.push.feasible && !d.push.reason.empty()) r.cause += "; no push: " + d.push.reason;
    } else if (const std::string hit = ArmLinkHits(cell.world(), cell.arm(), d.approach_joints);
               !hit.empty()) {
      // The scorer: the arm's links along the approach against the world's true bodies (the
      // controller checked them against what it measured). A real arm would stop on contact.
      r.outcome = "arm_collision";
      r.cause = hit;
    } else {
      const SuctionRun run = RunSuctionGrasp(cell.world(), o.controller.gripper, d.grasp.base_from_pregrasp,
                                             d.grasp.base_from_tool, o.run);
      r.outcome = run.outcome;
      r.cause = run.detail;
      r.cups_sealed = run.cups_sealed_at_contact;
      r.motion_s += run.simulated_time;
      r.held = static_cast<int>(run.held.size());
      r.success = !run.held.empty();
      for (int body : run.held) cell.TakeAway(body);
    }
    r.cycle_s = r.perception_s + r.planning_s + r.motion_s;
    cell.Settle();
    failures = r.success ? 0 : failures + 1;
    if (r.success) failed.clear();
    else if (d.reachable) failed.push_back(d.grasp.base_from_tool.translation());
    records.push_back(r);
    if (on_record) on_record(r);
    if (on_pick) on_pick(obs, d, r);
    if (progress) progress(pick + 1, o.picks);
  }
  return Summarize(records, o.method);
}

}  // namespace pickpose
