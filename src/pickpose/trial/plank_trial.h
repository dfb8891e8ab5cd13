// pickpose/trial/plank_trial.h: the plank paper's top-down picking loop, closed in the physics
// simulator: image the pile, recognise the top plank, plan a suction grasp, execute it in
// Bullet, take the plank away, let the pile settle, image again (plank paper sections 4-5).
//
// Separation of knowledge: the controller (PlankController) sees only an Observation (colour,
// depth, intrinsics, base_from_hand, hand_from_camera) and the model; the scorer alone reads the
// cell's ground truth (PlankCell::Planks) to measure pose errors. RunPlankTrial's truth_filter
// reaches the scorer only, so scrambling it cannot change a controller decision (tested).
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/grasp/push.h"
#include "pickpose/grasp/suction.h"
#include "pickpose/sim/arm.h"
#include "pickpose/trial/plank_cell.h"
#include "pickpose/trial/push_physics.h"
#include "pickpose/trial/suction_physics.h"

namespace pickpose {

// A pose hypothesis of the recogniser, best first.
struct PoseCandidate {
  Pose camera_from_object = Pose::Identity();
  double score = 0;
};
// The recogniser the controller uses (LPPPF, PPF, CPPF, ... bound by the app).
using PlankRecognizer = std::function<std::vector<PoseCandidate>(const RgbdFrame& frame)>;

struct PlankControllerOptions {
  int max_candidates = 5;   // recognised poses tried in turn until one has a feasible grasp
  double retry_distance = 0.05;  // m: a grasp this close to one that failed on this pile is not tried again
  int recognition_rounds = 3;    // when nothing found is graspable, hide those boards and recognise again
  // The pick region in the base frame (x0, y0, z0, x1, y1, z1; m): poses whose centre lies
  // outside are not grasped (the cell's bin). Empty: anywhere.
  std::vector<double> workspace;
  double hide_margin = 0.01;     // m: around a hidden board's box
  int cloud_stride = 1;     // every n-th pixel of the depth image for grasp planning
  // When nothing is graspable, push the highest refused board (grasp/push.h) and look again, up
  // to this many times per pick (0: never).
  int pushes_per_pick = 2;
  SuctionGripper gripper;
  SuctionPlanOptions plan;
  IkOptions ik;
  LinkCheckOptions links;   // the arm's links along the approach against the measured scene
  PushOptions push;
  template <class V> void Visit(V& v) {
    v("max_candidates", max_candidates, "-", "recognised poses tried until one has a feasible grasp");
    v("retry_distance", retry_distance, "m", "grasps this close to one that failed on this pile are skipped");
    v("recognition_rounds", recognition_rounds, "-", "recognition rounds: when nothing found is graspable, its boards are hidden from the depth and the recogniser runs again");
    v("hide_margin", hide_margin, "m", "margin around a hidden board's box");
    v("workspace", workspace, "m", "pick region in the base frame: x0, y0, z0, x1, y1, z1 (empty: anywhere)");
    v("cloud_stride", cloud_stride, "px", "pixel stride of the cloud used for grasp planning");
    v("pushes_per_pick", pushes_per_pick, "-", "when nothing is graspable, pushes of the highest refused board per pick before it is given up (0: never)");
  }
  std::string Check() const;
};

struct PickDecision {
  int candidates = 0;          // poses the recogniser returned
  int chosen = -1;             // the one grasped (-1: none)
  PoseCandidate estimate;      // the chosen (else the best) pose, camera frame
  Pose base_from_object = Pose::Identity();  // Eq. 10
  SuctionGrasp grasp;
  bool reachable = false;
  std::vector<double> pregrasp_joints, grasp_joints;
  std::vector<std::vector<double>> approach_joints;  // pre-grasp to grasp (links.path_samples)
  std::string reason;          // why nothing is grasped (the first refusal)
  // Nothing grasped: the push the controller asks for instead (feasible = false: none), with
  // the arm's joints from above the start, down, along the sweep and back up.
  PushPlan push;
  std::vector<std::vector<double>> push_joints;
  // no_detection, outside, no_grasp, unreachable, arm_collision or tried (nothing grasped)
  std::string refusal;
  int rounds = 0;              // recognition rounds run
  double perception_s = 0, planning_s = 0;
};

class PlankController {
 public:
  PlankController(PlankRecognizer recognize, const Bounds& model_bounds, Arm arm, const PlankControllerOptions& options);
  // Recognises, then plans: the first candidate (best first) with a feasible suction grasp whose
  // pre-grasp and approach the arm reaches with its links clear of the measured scene and the
  // known obstacles (PlanClearApproach, options.links), and which is not within retry_distance of a grasp that
  // already failed on this pile (`failed`: tool origins in the base frame, the controller's own
  // memory). When no candidate qualifies (a board covered by another, blocked, tried before),
  // their boards are cut out of the depth image and the recogniser runs again, up to
  // recognition_rounds times: the board lying on a refused one is usually found next. When
  // still nothing qualifies, it plans a push (options.push) of the highest refused board inside
  // the pick region whose descent and sweep the arm reaches with its links clear. `rng` draws IK
  // restarts.
  // `pushed`: the pushes already made on this pile (the controller's memory too): a sweep within
  // retry_distance of one of them, the same way, is not made again.
  PickDecision Decide(const Observation& observation, Rng& rng, const std::vector<Vec3d>& failed = {},
                      const std::vector<PushPlan>& pushed = {}) const;

 private:
  // Sets d.push (and d.push_joints) for the highest of `refused` that a push fits.
  void PlanPushInstead(const Observation& obs, const std::vector<Vec3f>& points, std::vector<Pose> refused,
                       const std::vector<PushPlan>& pushed, Rng& rng, PickDecision& d) const;

  PlankRecognizer recognize_;
  Bounds bounds_;
  Arm arm_;
  PlankControllerOptions options_;
};

struct PickRecord {
  int pick = 0, pile = 0;
  std::string method;
  // Controller
  int candidates = 0;
  double score = 0;
  bool planned = false, reachable = false;
  Vec3d grasp_in_base = Vec3d::Zero();  // tool origin of the planned grasp (or the estimate; objects: or the
                                        // first candidate refused)
  std::string outcome;   // held; no_detection, outside, no_grasp, tried, unreachable (nothing tried); no_seal,
                         // leak, dropped, stuck
  std::string cause;     // detail
  int cups_sealed = 0;
  double perception_s = 0, planning_s = 0, motion_s = 0, cycle_s = 0;
  int pushes = 0;          // pushes executed before this pick's decision (motion_s includes them)
  std::string push_detail; // the last push: which refusal it answered, what the sweep did
  // Scorer
  int nearest_plank = -1;
  double te_mm = -1, re_deg = -1;  // estimate vs the nearest plank (symmetry-aware)
  bool recognised = false;         // within 3 mm and 2 degrees
  bool success = false;            // a plank held after the lift and the hold
  int held = 0;                    // bodies held (2: a double pick)
  // Object trials (object_trial.h); 0 / false / empty in plank trials.
  int obj_id = 0;                  // the object grasped for (the chosen candidate's)
  int photo_candidates = 0;        // printed photos among the candidates the controller judged this pick
  int photo_rejected = 0;          // ... of which it judged not real
  bool photo_chosen = false;       // the chosen candidate was a photo
  bool photo_grasped = false;      // a photo card was lifted
  double add_mm = -1;              // ADD(-S) error of the chosen estimate vs the nearest real instance
  std::string verify;              // re-detection after the place: "gone", "still_there" or "" (not run)
  std::vector<Vec3d> photos_rejected_in_base;  // where the photo candidates judged not real lay (base frame)
  int views_searched = 0;          // search views looked from (the preset view gave nothing to pick)
  int chosen_view = 0;             // 0: chosen from the preset view; k: from search view k
  double approach_tilt_deg = 0;    // objects: the grasp's approach from straight down (tilted approaches)
};

struct TrialSummary {
  std::string method;
  int picks = 0, successes = 0, recognised = 0, detections = 0, piles = 0;
  int pushes = 0;  // pushes executed (plank trials)
  // Picks whose grasp was executed (the controller committed to one: PickRecord::planned), and
  // successes among them: the plank paper's "grasp success rate" counts grasps made, where
  // grasp_success_rate above counts every pick, refusals included.
  int grasps = 0;
  double success_per_grasp = 0;
  double recognition_rate = 0, grasp_success_rate = 0, mean_cycle_s = 0, mean_perception_s = 0;
  int photo_detections = 0, photo_rejected = 0, photos_grasped = 0;  // object trials
  std::map<std::string, int> outcomes;
};

struct PlankTrialOptions {
  int picks = 10;
  int seed = 0;
  int first_pile = 0;              // pile indices start here (shards use disjoint ranges)
  std::string method = "lpppf";    // the recogniser's name, for the records
  int max_failures_per_pile = 3;   // consecutive failed picks before the pile is replaced
  PlankCellOptions cell;
  PlankControllerOptions controller;
  SuctionRunOptions run;
  PushRunOptions push_run;
  std::string Check() const;
};

// The scorer's view of the truth; identity unless a test scrambles it.
using TruthFilter = std::function<std::vector<PlankTruth>(std::vector<PlankTruth>)>;
// Called after each pick with what the controller saw and decided (pictures, logs).
using PickObserver = std::function<void(const Observation&, const PickDecision&, const PickRecord&)>;

// Runs options.picks picks in `cell` (built with options.cell and options.seed; the controller's
// pick region defaults to the cell's bin; an emptied pile,
// or one that failed max_failures_per_pile times in a row, is replaced by the next), calling
// on_record after each and progress(done, total).
TrialSummary RunPlankTrial(PlankCell& cell, const PlankTrialOptions& options, const PlankRecognizer& recognize,
                           const std::function<void(const PickRecord&)>& on_record = {},
                           const std::function<void(int, int)>& progress = {}, const TruthFilter& truth_filter = {},
                           const PickObserver& on_pick = {});

// Summary from records (trial merge; RunPlankTrial uses it too).
TrialSummary Summarize(const std::vector<PickRecord>& records, const std::string& method);

}  // namespace pickpose
