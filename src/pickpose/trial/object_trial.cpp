#include "pickpose/trial/object_trial.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/eval/pose_error.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/trial/capture.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;
using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

RgbdFrame FrameOf(const Observation& o) {
  RgbdFrame f;
  f.color = o.color;
  f.depth = o.depth;
  f.intrinsics = o.intrinsics;
  return f;
}

Pose BaseFromCamera(const Observation& o) { return o.base_from_hand * o.hand_from_camera; }

// The measured depth as points in the base frame, every `stride`-th pixel.
std::vector<Vec3f> CloudInBase(const Observation& o, int stride) {
  const Pose base_from_camera = BaseFromCamera(o);
  const Intrinsics& k = o.intrinsics;
  std::vector<Vec3f> out;
  for (int v = 0; v < o.depth.height; v += stride)
    for (int u = 0; u < o.depth.width; u += stride) {
      const float z = o.depth.At(u, v);
      if (!(z > 0) || !std::isfinite(z)) continue;
      const Vec3d p((u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z);
      out.push_back((base_from_camera * p).cast<float>());
    }
  return out;
}

bool Inside(const std::vector<double>& region, const Vec3d& p) {
  if (region.size() != 6) return true;
  return p.x() >= region[0] && p.y() >= region[1] && p.z() >= region[2] && p.x() <= region[3] && p.y() <= region[4] &&
         p.z() <= region[5];
}

// How much a refusal says, for the one a decision reports: nothing < outside the pick region <
// judged a photo < a real object without a reachable grasp (no_grasp, unreachable) < a real
// object with a reachable grasp whose approach the arm's links cannot take (arm_collision).
int RefusalRank(const std::string& refusal) {
  return refusal.empty() ? 0 : refusal == "outside" ? 1 : refusal == "photo" ? 2 : refusal == "arm_collision" ? 4 : 3;
}

Vec3d BoundsCentre(const Mesh& mesh) {
  const Bounds b = ComputeBounds(mesh.vertices);
  return (0.5 * (b.min + b.max)).cast<double>();
}

}  // namespace

std::string ObjectControllerOptions::Check() const {
  if (max_candidates < 1 || max_candidates > 100) return "max_candidates must be in [1, 100]";
  if (judgment != "agreement" && judgment != "slices") return "judgment must be agreement or slices";
  if (!(review_elevation_deg >= 10 && review_elevation_deg <= 90)) return "review_elevation_deg must be in [10, 90]";
  if (!(review_distance > 0.15 && review_distance < 1.5)) return "review_distance must be in (0.15, 1.5) m";
  if (!(top_view_distance > 0.15 && top_view_distance < 1.5)) return "top_view_distance must be in (0.15, 1.5) m";
  if (!(top_view_radius > 0 && top_view_radius < 0.2)) return "top_view_radius must be in (0, 0.2) m";
  if (!workspace.empty() && workspace.size() != 6) return "workspace must be empty or 6 numbers";
  if (cloud_stride < 1 || cloud_stride > 16) return "cloud_stride must be in [1, 16]";
  if (grasp_alternatives < 1 || grasp_alternatives > 200) return "grasp_alternatives must be in [1, 200]";
  if (search_views < 0 || search_views > 4) return "search_views must be in [0, 4]";
  for (double dist : shorter_pregrasps)
    if (!(dist >= 0.02 && dist <= 1)) return "shorter_pregrasps must each be in [0.02, 1] m";
  for (double tilt : tilted_approaches_deg)
    if (!(tilt > 0 && tilt <= 60)) return "tilted_approaches_deg must each be in (0, 60]";
  if (!(search_distance > 0.15 && search_distance < 1.5)) return "search_distance must be in (0.15, 1.5) m";
  if (!(search_elevation_deg >= 20 && search_elevation_deg <= 90)) return "search_elevation_deg must be in [20, 90]";
  if (const std::string e = gripper.Check(); !e.empty()) return "gripper: " + e;
  if (const std::string e = plan.Check(); !e.empty()) return "plan: " + e;
  if (const std::string e = links.Check(); !e.empty()) return "links: " + e;
  if (const std::string e = agreement.Check(); !e.empty()) return "agreement: " + e;
  if (const std::string e = slices.Check(); !e.empty()) return "slices: " + e;
  if (const std::string e = ik.Check(); !e.empty()) return "ik: " + e;
  return "";
}

std::string ObjectTrialOptions::Check() const {
  if (picks < 1 || picks > 1000000) return "picks must be in [1, 1000000]";
  if (first_table < 0) return "first_table must be >= 0";
  if (max_failures_per_table < 1) return "max_failures_per_table must be >= 1";
  if (!(photo_offset >= 0 && photo_offset <= 0.5)) return "photo_offset must be in [0, 0.5] m";
  if (!(verify_radius > 0 && verify_radius < 0.5)) return "verify_radius must be in (0, 0.5) m";
  if (const std::string e = cell.Check(); !e.empty()) return "cell: " + e;
  if (const std::string e = controller.Check(); !e.empty()) return "controller: " + e;
  if (const std::string e = run.Check(); !e.empty()) return "run: " + e;
  return "";
}

ObjectController::ObjectController(ObjectRecognizer recognize, std::map<int, Mesh> meshes, Arm arm, Pose hand_from_camera,
                                   const ObjectControllerOptions& options)
    : recognize_(std::move(recognize)),
      meshes_(std::move(meshes)),
      arm_(std::move(arm)),
      hand_from_camera_(hand_from_camera),
      options_(options) {
  RequireValid(options_, "object controller");
  Require(static_cast<bool>(recognize_), "ObjectController: no recogniser");
  for (const auto& [id, mesh] : meshes_) {
    Rng rng(0x5A4D + static_cast<std::uint64_t>(id));
    points_[id] = SampleSurface(mesh, 4000, rng);
    centres_[id] = BoundsCentre(mesh);
  }
}

JudgeVerdict ObjectController::Judge(const Observation& view, const Pose& base_from_object, const Mesh& mesh) const {
  const Pose camera_from_object = BaseFromCamera(view).inverse() * base_from_object;
  if (options_.judgment == "slices")
    return JudgeBySlices(view.depth, view.intrinsics, camera_from_object, mesh, options_.slices).verdict;
  return JudgeByDepthAgreement(view.depth, view.intrinsics, camera_from_object, mesh, options_.agreement).verdict;
}

bool PlanReachableJawGrasp(const Arm& arm, const Pose& base_from_object, const PointCloud& model, const Vec3d& object_centre,
                           const std::vector<Vec3f>& points_in_base, const ObjectControllerOptions& o, Rng& rng,
                           JawGrasp* grasp, std::string* refusal, std::vector<std::vector<double>>* approach) {
  Require(base_from_object.matrix().allFinite() && object_centre.allFinite(), "PlanReachableJawGrasp: the pose is not finite");
  const Pose tool_from_hand = o.gripper.HandFromTool().inverse();
  std::vector<double> distances = {o.plan.pregrasp_distance};
  for (double dist : o.shorter_pregrasps)
    if (dist < o.plan.pregrasp_distance) distances.push_back(dist);
  // Approaches: along the support normal (the paper), then tilted towards the arm's base (the
  // hand stays nearer the base, where the arm reaches: past about 0.7 m the Gen3 reaches no grasp
  // from straight above the table). Each tilt leans in the vertical plane through the base and
  // the object, then in planes turned 30 and 60 degrees from it: the planner keeps only closing
  // directions square to the object's faces, and those lie across the plane of the lean.
  const Vec3d up0 = o.plan.SupportNormalUnit();
  Vec3d outward = object_centre;
  outward -= outward.dot(up0) * up0;
  std::vector<Vec3d> ups = {up0};
  if (outward.norm() > 1e-3) {
    outward.normalize();
    for (const double tilt : o.tilted_approaches_deg)
      for (const double turn : {0.0, 30.0, -30.0, 60.0, -60.0}) {
        const double t = tilt * kPi / 180, b = turn * kPi / 180;
        const Vec3d lean = std::cos(b) * outward + std::sin(b) * up0.cross(outward);
        ups.push_back(std::cos(t) * up0 - std::sin(t) * lean);  // approach = -up: down and away from the base
      }
  }
  bool planned = false;
  int collisions = 0;  // reached grasps whose approach meets the measured scene with a link
  std::string collision, why_kind;
  JawGrasp first_refusal;
  int tried = 0;
  for (std::size_t k = 0; k < ups.size(); ++k) {
    const Vec3d& up = ups[k];
    JawPlanOptions plan = o.plan;
    plan.support_normal = {up.x(), up.y(), up.z()};
    // The tilted approaches (a fallback) try their 4 best grasps with fewer IK restarts: proving a
    // pose out of reach is what costs (10 tilted planes x 4 grasps x 2 turns x 3 pre-grasps).
    IkOptions ik = o.ik;
    if (k > 0) ik.restarts = std::min(ik.restarts, 10);
    JawGrasp none;
    const std::vector<JawGrasp> grasps = PlanJawGrasps(base_from_object, model, points_in_base, o.gripper, plan,
                                                       k == 0 ? o.grasp_alternatives : std::min(o.grasp_alternatives, 4), &none);
    if (grasps.empty()) {
      if (k == 0) first_refusal = none;
      continue;
    }
    if (!planned) first_refusal = grasps.front();
    planned = true;
    tried = std::max(tried, static_cast<int>(grasps.size()));
    // The best grasp the arm reaches (pre-grasp, then the grasp from there), each grasp also with
    // the tool turned 180 degrees (the same fingers on the object, another wrist pose); then the
    // same with the shorter pre-grasps (near the edge of the arm's reach a flange pointing down
    // reaches 10 cm lower but not 20).
    for (const double dist : distances)
      for (const JawGrasp& g : grasps)
        for (JawGrasp option : {g, FlippedJawGrasp(g)}) {
          Pose back = Pose::Identity();
          back.translation() = Vec3d(0, 0, -dist);
          option.base_from_pregrasp = option.base_from_tool * back;
          std::string why;
          const auto path = PlanClearApproach(arm, option.base_from_pregrasp * tool_from_hand,
                                              option.base_from_tool * tool_from_hand, {}, points_in_base, o.links, ik, rng,
                                              &why_kind, &why);
          if (!path) {
            if (why_kind == "arm_collision" && collisions++ == 0) collision = why;
            continue;
          }
          *grasp = option;
          if (approach) *approach = *path;
          return true;
        }
  }
  *grasp = first_refusal;
  grasp->feasible = false;
  if (!planned) {
    *refusal = "no_grasp";
    return false;
  }
  if (collisions > 0) {
    *refusal = "arm_collision";
    grasp->reason = collision + (collisions > 1 ? "; " + std::to_string(collisions) + " reached grasps in all" : "");
    return false;
  }
  *refusal = "unreachable";
  std::string tilted;
  if (ups.size() > 1)
    for (double tilt : o.tilted_approaches_deg) tilted += (tilted.empty() ? "" : ", ") + std::to_string(static_cast<int>(std::lround(tilt)));
  grasp->reason = "the arm reaches none of the " + std::to_string(tried) +
                  " best grasps along their approach (each also turned 180 degrees, pre-grasps down to " +
                  std::to_string(static_cast<int>(std::lround(100 * distances.back()))) + " cm" +
                  (tilted.empty() ? "" : ", approaches also tilted " + tilted + " degrees towards the base") + ")";
  return false;
}

bool ObjectController::Plan(const Pose& base_from_object, int obj_id, const std::vector<Vec3f>& points_in_base, Rng& rng,
                            JawGrasp* grasp, std::string* refusal, std::vector<std::vector<double>>* approach) const {
  return PlanReachableJawGrasp(arm_, base_from_object, points_.at(obj_id), base_from_object * centres_.at(obj_id), points_in_base,
                               options_, rng, grasp, refusal, approach);
}

void ObjectController::ChooseAmong(const Observation& view, const std::vector<ObjectCandidate>& candidates,
                                   const LookFunction& look, Rng& rng, ObjectDecision* d, std::vector<CandidateVerdict>* verdicts) const {
  const ObjectControllerOptions& o = options_;
  const Pose base_from_camera = BaseFromCamera(view);
  const std::vector<Vec3f> cloud = CloudInBase(view, o.cloud_stride);
  const int n = std::min<int>(o.max_candidates, static_cast<int>(candidates.size()));
  for (int i = 0; i < n; ++i) {
    const ObjectCandidate& c = candidates[static_cast<std::size_t>(i)];
    const auto mesh = meshes_.find(c.obj_id);
    if (mesh == meshes_.end()) continue;  // not an object to pick
    const Pose base_from_object = base_from_camera * c.camera_from_object;  // plank paper Eq. 10
    const Vec3d centre = base_from_object * centres_.at(c.obj_id);
    // The refusal reported is the first of the most telling kind (RefusalRank); refused_at is
    // where that candidate lies.
    const auto refuse = [&](const std::string& refusal, const std::string& reason) {
      if (RefusalRank(refusal) > RefusalRank(d->refusal)) d->refusal = refusal, d->reason = reason, d->refused_at = centre;
    };
    if (!Inside(o.workspace, centre)) {
      refuse("outside", "the candidate lies outside the pick region");
      continue;
    }
    // Judge real or photo, from the re-view when the arm reaches it (paper: about 45 degrees).
    const auto tj = Clock::now();
    CandidateVerdict verdict;
    verdict.index = i;
    std::optional<Observation> review;
    if (o.review && look) {
      Vec3d toward_base(-centre.x(), -centre.y(), 0);
      toward_base = toward_base.norm() > 1e-6 ? Vec3d(toward_base.normalized()) : Vec3d(-1, 0, 0);
      const double el = o.review_elevation_deg * kPi / 180;
      const Vec3d eye = centre + o.review_distance * (std::cos(el) * toward_base + std::sin(el) * Vec3d::UnitZ());
      review = look(LookAt(eye, centre, Vec3d(1, 0, 0)));
    }
    verdict.reviewed = review.has_value();
    const JudgeVerdict v = Judge(review ? *review : view, base_from_object, mesh->second);
    verdict.verdict = ToString(v);
    verdicts->push_back(verdict);
    d->perception_s += Seconds(tj);
    if (v != JudgeVerdict::kReal) {
      refuse("photo", "judged " + verdict.verdict);
      continue;
    }
    const auto tp = Clock::now();
    JawGrasp grasp;
    std::string refusal;
    std::vector<std::vector<double>> approach;
    const bool ok = Plan(base_from_object, c.obj_id, cloud, rng, &grasp, &refusal, &approach);
    d->planning_s += Seconds(tp);
    if (!ok) {
      refuse(refusal, grasp.reason);
      continue;
    }
    d->chosen = i;
    d->estimate = c;
    d->base_from_object = base_from_object;
    d->grasp = grasp;
    d->approach_joints = approach;
    d->reachable = true;
    return;
  }
}

std::vector<std::vector<Pose>> ObjectController::SearchViews() const {
  const ObjectControllerOptions& o = options_;
  std::vector<std::vector<Pose>> views;
  if (o.workspace.size() != 6 || o.search_views == 0) return views;
  // One view on the centre of each of the workspace's four quadrants, the quadrant nearest the
  // arm's base first. Obliquely (60 degrees above the floor by default) rather than straight down: from above, a
  // box shows one face, a plane whose pose PPF cannot tell (it found a lying carton in no top
  // view); from the side it shows two or three. From the arm's side of the quadrant when the arm
  // reaches that view, else from the far side, else across (the Gen3 reaches a view of every
  // quadrant of the table at 60 degrees and 0.40 m, not at 45).
  const double z = std::max(o.workspace[2], 0.0);
  std::vector<Vec3d> centres;
  for (const double fx : {0.25, 0.75})
    for (const double fy : {0.25, 0.75})
      centres.emplace_back(o.workspace[0] + fx * (o.workspace[3] - o.workspace[0]), o.workspace[1] + fy * (o.workspace[4] - o.workspace[1]), z);
  std::stable_sort(centres.begin(), centres.end(), [](const Vec3d& a, const Vec3d& b) { return a.head<2>().norm() < b.head<2>().norm(); });
  const double el = o.search_elevation_deg * kPi / 180;
  for (const Vec3d& c : centres) {
    Vec3d toward_base(-c.x(), -c.y(), 0);
    toward_base = toward_base.norm() > 1e-6 ? Vec3d(toward_base.normalized()) : Vec3d(-1, 0, 0);
    const Vec3d across = Vec3d::UnitZ().cross(toward_base);
    std::vector<Pose> alternatives;
    for (const Vec3d& side : {toward_base, Vec3d(-toward_base), across, Vec3d(-across)}) {
      const Vec3d eye = c + o.search_distance * (std::cos(el) * side + std::sin(el) * Vec3d::UnitZ());
      alternatives.push_back(LookAt(eye, c, Vec3d(1, 0, 0)));
      if (o.search_elevation_deg >= 89.999) break;  // straight down: one view
    }
    views.push_back(std::move(alternatives));
  }
  if (static_cast<int>(views.size()) > o.search_views) views.resize(static_cast<std::size_t>(o.search_views));
  return views;
}

ObjectDecision ObjectController::Decide(const Observation& obs, const std::vector<ObjectCandidate>& candidates,
                                        const LookFunction& look, Rng& rng) const {
  const ObjectControllerOptions& o = options_;
  ObjectDecision d;
  d.candidates = static_cast<int>(candidates.size());
  ChooseAmong(obs, candidates, look, rng, &d, &d.verdicts);
  // Nothing to pick from the preset view (nothing recognised, only photos, no grasp): look from
  // the search views in turn, recognise there, and choose among what they show (the paper moves
  // the arm "until a better viewpoint" is reached).
  if (d.chosen < 0 && look) {
    const std::vector<std::vector<Pose>> views = SearchViews();
    for (std::size_t k = 0; k < views.size() && d.chosen < 0; ++k) {
      const auto ts = Clock::now();
      std::optional<Observation> view;
      for (std::size_t a = 0; a < views[k].size() && !view; ++a) view = look(views[k][a]);
      if (!view) continue;
      const std::vector<ObjectCandidate> found = recognize_(FrameOf(*view), BaseFromCamera(*view));
      d.perception_s += Seconds(ts);
      ++d.views_searched;
      std::vector<CandidateVerdict> verdicts;
      ObjectDecision e;
      ChooseAmong(*view, found, look, rng, &e, &verdicts);
      d.perception_s += e.perception_s;
      d.planning_s += e.planning_s;
      if (e.chosen < 0) {
        // The refusal reported is the most telling one of all the views (a real object found
        // from a search view but not graspable says more than the preset view's photos).
        if (RefusalRank(e.refusal) > RefusalRank(d.refusal))
          d.refusal = e.refusal, d.reason = e.reason + " (search view " + std::to_string(k + 1) + ")", d.refused_at = e.refused_at;
        continue;
      }
      d.chosen = e.chosen;
      d.chosen_view = static_cast<int>(k) + 1;
      d.estimate = e.estimate;
      d.estimate.camera_from_object = BaseFromCamera(obs).inverse() * e.base_from_object;  // in the preset view's frame
      d.base_from_object = e.base_from_object;
      d.grasp = e.grasp;
      d.reachable = true;
    }
  }
  if (d.chosen < 0) {
    if (d.refusal.empty()) d.refusal = "no_detection", d.reason = "nothing recognised";
    return d;
  }
  d.refusal.clear();
  d.reason.clear();
  // The paper's fine-tune: look straight down at the object, re-detect, and re-plan from there.
  if (o.top_view && look) {
    const auto tt = Clock::now();
    const Vec3d centre = d.base_from_object * centres_.at(d.estimate.obj_id);
    const std::optional<Observation> top = look(LookAt(centre + Vec3d(0, 0, o.top_view_distance), centre, Vec3d(1, 0, 0)));
    if (top) {
      const Pose base_from_top = BaseFromCamera(*top);
      double best = o.top_view_radius;
      std::optional<Pose> refined;
      for (const ObjectCandidate& c : recognize_(FrameOf(*top), base_from_top)) {
        if (c.obj_id != d.estimate.obj_id) continue;
        const Pose p = base_from_top * c.camera_from_object;
        const double dist = (p * centres_.at(c.obj_id) - centre).norm();
        if (dist < best) best = dist, refined = p;
      }
      d.perception_s += Seconds(tt);
      if (refined) {
        const auto tp = Clock::now();
        JawGrasp grasp;
        std::string refusal;
        std::vector<std::vector<double>> approach;
        if (Plan(*refined, d.estimate.obj_id, CloudInBase(*top, o.cloud_stride), rng, &grasp, &refusal, &approach)) {
          d.base_from_object = *refined;
          d.grasp = grasp;
          d.approach_joints = approach;
          d.top_view_refined = true;
        }
        d.planning_s += Seconds(tp);
      }
    }
  }
  return d;
}

TrialSummary RunObjectTrial(ObjectCell& cell, const ObjectTrialOptions& o, const ObjectRecognizer& recognize,
                            const std::function<void(const PickRecord&)>& on_record,
                            const std::function<void(int, int)>& progress, const ObjectTruthFilter& truth_filter,
                            const ObjectPickCallback& on_pick) {
  RequireValid(o, "object trial");
  std::map<int, Mesh> meshes;
  for (double id : o.cell.obj_ids) meshes[static_cast<int>(id)] = cell.mesh(static_cast<int>(id));
  ObjectControllerOptions controller_options = o.controller;
  if (controller_options.workspace.empty()) controller_options.workspace = cell.TableRegion();
  if (controller_options.links.obstacles.empty()) controller_options.links.obstacles = cell.ObstacleBoxes();
  const ObjectController controller(recognize, meshes, cell.arm(), cell.hand_from_camera(), controller_options);
  std::vector<PickRecord> records;
  int table = o.first_table;
  cell.NewTable(table);
  int failures = 0;
  const auto targets_left = [&]() {
    for (const ObjectTruth& t : cell.Objects())
      if (t.target) return true;
    return false;
  };
  for (int pick = 0; pick < o.picks; ++pick) {
    if (!targets_left() || failures >= o.max_failures_per_table) {
      cell.NewTable(++table);
      failures = 0;
    }
    PickRecord r;
    r.pick = pick;
    r.pile = table;
    r.method = o.method;
    Rng rng = Rng::ForItem(static_cast<std::uint64_t>(o.seed) ^ 0x0B1EC7ULL, static_cast<std::uint64_t>(pick + o.first_table * 1000003LL));
    const Observation obs = cell.Capture(rng);
    ObjectTableTruth at_capture;
    if (on_pick) at_capture = {cell.Objects(), cell.Photos()};
    const auto t0 = Clock::now();
    std::vector<ObjectCandidate> candidates = recognize(FrameOf(obs), BaseFromCamera(obs));
    const double recognise_s = Seconds(t0);
    // The runner's photo candidates (see the header); `photo[i]` is for the scorer only.
    std::vector<bool> photo(candidates.size(), false);
    if (o.present_photos) {
      const Pose camera_from_base = BaseFromCamera(obs).inverse();
      Rng photo_rng(static_cast<std::uint64_t>(o.seed) ^ 0xF070ULL, static_cast<std::uint64_t>(pick));
      for (const ObjectTruth& p : cell.Photos()) {
        ObjectCandidate c;
        c.obj_id = p.obj_id;
        c.camera_from_object = camera_from_base * p.base_from_object;
        const Vec3d t = c.camera_from_object.translation();
        c.camera_from_object.translation() = t - photo_rng.Uniform(0, o.photo_offset) * t.normalized();
        c.score = photo_rng.Uniform(0.5, 1.0);
        candidates.push_back(c);
        photo.push_back(true);
      }
      std::vector<std::size_t> order(candidates.size());
      for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return candidates[a].score > candidates[b].score; });
      std::vector<ObjectCandidate> sorted;
      std::vector<bool> sorted_photo;
      for (std::size_t i : order) sorted.push_back(candidates[i]), sorted_photo.push_back(photo[i]);
      candidates = std::move(sorted);
      photo = std::move(sorted_photo);
    }
    const LookFunction look = [&](const Pose& base_from_camera) { return cell.Look(base_from_camera, rng); };
    const ObjectDecision d = controller.Decide(obs, candidates, look, rng);
    r.candidates = d.candidates;
    r.views_searched = d.views_searched;
    r.chosen_view = d.chosen_view;
    r.perception_s = recognise_s + d.perception_s;
    r.planning_s = d.planning_s;
    r.planned = d.reachable;
    r.reachable = d.reachable;
    if (d.grasp.feasible) {
      const Vec3d n = o.controller.plan.SupportNormalUnit();
      const double c = std::clamp(-d.grasp.base_from_tool.linear().col(2).dot(n), -1.0, 1.0);
      r.approach_tilt_deg = std::acos(c) * 180 / kPi;
    }
    r.grasp_in_base = d.grasp.feasible ? d.grasp.base_from_tool.translation()
                      : d.chosen >= 0  ? d.base_from_object.translation()
                                       : d.refused_at;
    // Photo candidates the controller reached (judged) and rejected; those ranked after the
    // object it picked were not considered this pick (they come again at the next).
    for (const CandidateVerdict& v : d.verdicts)
      if (photo[static_cast<std::size_t>(v.index)]) {
        ++r.photo_candidates;
        if (v.verdict != "real") {
          ++r.photo_rejected;
          const ObjectCandidate& c = candidates[static_cast<std::size_t>(v.index)];
          r.photos_rejected_in_base.push_back(BaseFromCamera(obs) * c.camera_from_object * BoundsCentre(meshes.at(c.obj_id)));
        }
      }
    // The scorer: the chosen estimate against the nearest real instance of its object.
    std::vector<ObjectTruth> truth = cell.Objects();
    if (truth_filter) truth = truth_filter(std::move(truth));
    if (d.chosen >= 0) {
      r.obj_id = d.estimate.obj_id;
      r.score = d.estimate.score;
      r.photo_chosen = d.chosen_view == 0 && photo[static_cast<std::size_t>(d.chosen)];  // search views: the recogniser's own
      const BopObjectInfo& info = cell.models().object(r.obj_id);
      const bool symmetric = !info.symmetries_discrete.empty() || !info.symmetries_continuous.empty();
      const std::vector<Vec3f>& points = cell.mesh(r.obj_id).vertices;
      double best = std::numeric_limits<double>::infinity();
      for (const ObjectTruth& t : truth)
        if (t.obj_id == r.obj_id) {
          const double e = symmetric ? AddS(points, d.base_from_object, t.base_from_object)
                                     : Add(points, d.base_from_object, t.base_from_object);
          best = std::min(best, e);
        }
      if (std::isfinite(best)) {
        r.add_mm = 1000 * best;
        r.recognised = best < 0.1 * info.diameter;
      }
    }
    if (!d.reachable) {
      r.outcome = d.refusal.empty() ? "no_grasp" : d.refusal;
      r.cause = d.reason;
    } else if (const std::string hit = ArmLinkHits(cell.world(), cell.arm(), d.approach_joints);
               !hit.empty()) {
      // The scorer: the arm's links along the approach against the world's true bodies.
      r.outcome = "arm_collision";
      r.cause = hit;
    } else {
      const JawRun run = RunJawGrasp(cell.world(), o.controller.gripper, d.grasp.base_from_pregrasp, d.grasp.base_from_tool,
                                     d.grasp.opening, o.run);
      r.outcome = run.outcome;
      r.cause = run.detail;
      r.motion_s = run.simulated_time;
      r.held = static_cast<int>(run.held.size());
      for (int body : run.held) {
        for (const ObjectTruth& t : cell.Objects())
          if (t.body == body && t.target) r.success = true;
        for (const ObjectTruth& p : cell.Photos())
          if (p.body == body) r.photo_grasped = true;
      }
      if (!run.held.empty() && !r.success) r.outcome = r.photo_grasped ? "photo_grasped" : "wrong_object";
      for (int body : run.held) cell.TakeAway(body);  // placed away from the table
      cell.Settle();
      // Verify (the paper's re-detection): the object picked is no longer where it was.
      const Observation after = cell.Capture(rng);
      const Pose base_from_after = BaseFromCamera(after);
      const Vec3d centre = BoundsCentre(meshes.at(d.estimate.obj_id));
      const Vec3d was = d.base_from_object * centre;
      r.verify = "gone";
      for (const ObjectCandidate& c : recognize(FrameOf(after), base_from_after))
        if (c.obj_id == d.estimate.obj_id &&
            ((base_from_after * c.camera_from_object) * centre - was).norm() < o.verify_radius)
          r.verify = "still_there";
    }
    r.cycle_s = r.perception_s + r.planning_s + r.motion_s;
    failures = r.success ? 0 : failures + 1;
    records.push_back(r);
    if (on_record) on_record(r);
    if (on_pick) on_pick(obs, d, r, at_capture);
    if (progress) progress(pick + 1, o.picks);
  }
  return Summarize(records, o.method);
}

}  // namespace pickpose
