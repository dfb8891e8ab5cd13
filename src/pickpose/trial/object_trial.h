// pickpose/trial/object_trial.h: the PVNet paper's picking loop (section 3.4, Fig. 4), closed in
// the physics simulator: from the preset pose, detect; for each candidate (best first) turn the
// camera to look at it about 45 degrees from above and judge real object or printed photo; plan a
// Robotiq 2F-85 grasp from above (grasp/parallel_jaw.h), refine it from a top view, execute it in
// Bullet (jaw_physics.h), place the object away, then re-detect from the preset pose to verify
// that it is gone.
//
// Separation of knowledge, as in plank_trial.h: the controller (ObjectController) sees only
// observations (colour, depth, intrinsics, base_from_hand, hand_from_camera), the models and the
// candidates it is handed; the scorer alone reads the cell's ground truth. Until the keypoint
// method holds for every object, and beside it, the runner also presents every printed photo on
// the table as a candidate (the rule: the photographed object at the card's pose, moved
// 0-10 cm along the viewing ray towards the camera, the paper's Fig. 6 b-d), so that the judgment
// is exercised; the candidates are shuffled by score, and the controller cannot tell them apart.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/grasp/parallel_jaw.h"
#include "pickpose/judge/judge.h"
#include "pickpose/sim/arm.h"
#include "pickpose/trial/jaw_physics.h"
#include "pickpose/trial/object_cell.h"
#include "pickpose/trial/plank_trial.h"  // PickRecord, TrialSummary, Summarize

namespace pickpose {

struct ObjectCandidate {
  int obj_id = 0;
  Pose camera_from_object = Pose::Identity();
  double score = 0;
};
// The recogniser (PPF, CPPF, keypoints, ... bound by the app) on one frame, best first; it also
// gets where the camera was (the arm's forward kinematics, which the controller knows).
using ObjectRecognizer = std::function<std::vector<ObjectCandidate>(const RgbdFrame& frame, const Pose& base_from_camera)>;
// Moves the camera to base_from_camera and captures (the cell's Look); std::nullopt: unreachable.
using LookFunction = std::function<std::optional<Observation>(const Pose& base_from_camera)>;

struct ObjectControllerOptions {
  int max_candidates = 8;            // candidates judged and planned, best first, until one is graspable
  std::string judgment = "agreement";  // agreement (ours, judge.h) or slices (the paper's Eq. 6-7)
  bool review = true;                // judge from a second view about 45 degrees above the candidate
  double review_elevation_deg = 45;  // deg above the table
  double review_distance = 0.40;     // m: camera to the candidate
  bool top_view = true;              // re-detect from straight above before closing (the paper's fine-tune)
  double top_view_distance = 0.35;   // m above the candidate
  double top_view_radius = 0.03;     // m: a re-detection of the object this close replaces the estimate
  std::vector<double> workspace;     // pick region (base frame: x0, y0, z0, x1, y1, z1); empty: anywhere
  int cloud_stride = 2;              // pixel stride of the cloud for grasp planning
  int grasp_alternatives = 8;        // feasible grasps tried, best first, until the arm reaches one
  std::vector<double> shorter_pregrasps = {0.15, 0.10};  // m: pre-grasp distances tried, in order, when the arm
                                                         // reaches no grasp with the plan's (20 cm)
  std::vector<double> tilted_approaches_deg = {20, 35};  // deg: when the arm reaches no grasp approaching along the
                                                         // support normal, approaches tilted by these angles towards
                                                         // the arm's base (beyond the paper: its failures lay at the
                                                         // edge of the Gen3's reach, "future work")
  int search_views = 4;              // views tried when the preset one gives nothing to pick (0-4: one on each of
                                     // the workspace's quadrants, the nearest to the arm first)
  double search_distance = 0.40;     // m: search-view camera to the quadrant's centre on the workspace's floor ...
  double search_elevation_deg = 60;  // ... seen from this far above the floor (90: straight down), from the arm's
                                     // side when the arm reaches that view, else from the far side or across
  JawGripper gripper;
  JawPlanOptions plan;
  AgreementJudgeOptions agreement;
  SliceJudgeOptions slices;
  IkOptions ik;
  LinkCheckOptions links;            // the arm's links along the approach against the measured scene
  template <class V> void Visit(V& v) {
    v("max_candidates", max_candidates, "-", "candidates judged and planned until one is graspable");
    v("judgment", judgment, "-", "agreement (rendered vs measured depth) or slices (the paper's Eq. 6-7)");
    v("review", review, "-", "judge from a view about 45 degrees above the candidate");
    v("review_elevation_deg", review_elevation_deg, "deg", "elevation of the re-view above the table");
    v("review_distance", review_distance, "m", "camera to candidate distance of the re-view");
    v("top_view", top_view, "-", "re-detect from straight above before closing");
    v("top_view_distance", top_view_distance, "m", "camera height above the candidate for the top view");
    v("top_view_radius", top_view_radius, "m", "a top-view detection this close to the estimate replaces it");
    v("workspace", workspace, "m", "pick region in the base frame: x0, y0, z0, x1, y1, z1 (empty: anywhere)");
    v("cloud_stride", cloud_stride, "px", "pixel stride of the cloud used for grasp planning");
    v("grasp_alternatives", grasp_alternatives, "-", "feasible grasps tried, best first, until the arm reaches one");
    v("shorter_pregrasps", shorter_pregrasps, "m", "shorter pre-grasp distances tried when the arm reaches none at the plan's");
    v("tilted_approaches_deg", tilted_approaches_deg, "deg", "approach tilts towards the arm's base tried when none is reached along the support normal");
    v("search_views", search_views, "-", "views tried when the preset view gives nothing to pick (0-4, over the workspace's quadrants)");
    v("search_distance", search_distance, "m", "search-view camera to the quadrant's centre");
    v("search_elevation_deg", search_elevation_deg, "deg", "search views: elevation above the floor (90: straight down)");
  }
  std::string Check() const;
};

struct CandidateVerdict {
  int index = -1;          // into the candidates handed to Decide
  std::string verdict;     // real, photo, no data
  bool reviewed = false;   // judged in the re-view (else in the preset view: re-view unreachable)
};

struct ObjectDecision {
  int candidates = 0;
  int chosen = -1;                           // index of the candidate grasped (-1: none), in the view's list
  int chosen_view = 0;                       // 0: the preset view's candidates; k: those of search view k
  int views_searched = 0;                    // search views looked from (the preset view gave nothing to pick)
  ObjectCandidate estimate;                  // the chosen pose (camera frame of the preset view)
  Pose base_from_object = Pose::Identity();  // Eq. 10
  JawGrasp grasp;
  bool reachable = false;
  std::vector<std::vector<double>> approach_joints;  // the arm from the pre-grasp to the grasp (links.path_samples)
  bool top_view_refined = false;             // the top view's detection replaced the estimate
  std::vector<CandidateVerdict> verdicts;    // every candidate of the preset view judged, in order
  Vec3d refused_at = Vec3d::Zero();          // base frame: the centre of the candidate whose refusal is reported (when none is chosen)
  std::string refusal;                       // no_detection, photo, outside, no_grasp, unreachable, arm_collision
  std::string reason;
  double perception_s = 0, planning_s = 0;
};

// A feasible parallel-jaw grasp of the object at `base_from_object` whose pre-grasp and grasp
// `arm` reaches (base_from_hand = base_from_tool * tool_from_hand), or false with the refusal
// (no_grasp, unreachable) and the reason in grasp->reason. Tries the options.grasp_alternatives
// best grasps (PlanJawGrasps on `model`, the surface sample with normals, and `points_in_base`,
// the measured cloud), each also turned 180 degrees, at the plan's pre-grasp distance and then
// the shorter ones, approaching along the support normal; then, when the arm reaches none, the 4
// best grasps of approaches tilted towards the arm's base by each of tilted_approaches_deg, in
// the vertical plane through the base's origin and `object_centre` (the object's centre in the
// base frame) and in planes turned 30 and 60 degrees either way from it. A grasp whose approach
// brings a link of the arm into `points_in_base` (options.links) is passed over; when that
// leaves none, the refusal is arm_collision. `approach`, when given, gets the arm's joints from
// the pre-grasp to the grasp.
bool PlanReachableJawGrasp(const Arm& arm, const Pose& base_from_object, const PointCloud& model, const Vec3d& object_centre,
                           const std::vector<Vec3f>& points_in_base, const ObjectControllerOptions& options, Rng& rng,
                           JawGrasp* grasp, std::string* refusal,
                           std::vector<std::vector<double>>* approach = nullptr);

class ObjectController {
 public:
  // `meshes`: the models of the objects to pick (metres), keyed by id.
  ObjectController(ObjectRecognizer recognize, std::map<int, Mesh> meshes, Arm arm, Pose hand_from_camera,
                   const ObjectControllerOptions& options);
  // Judges and plans the candidates (best first, already recognised on `observation`), looking
  // again through `look` for the re-view and the top view; when none gets a grasp, recognises
  // again from the search views (over the workspace's quadrants) and chooses among what they
  // show. `rng` draws IK restarts.
  ObjectDecision Decide(const Observation& observation, const std::vector<ObjectCandidate>& candidates,
                        const LookFunction& look, Rng& rng) const;

 private:
  JudgeVerdict Judge(const Observation& view, const Pose& base_from_object, const Mesh& mesh) const;
  // PlanReachableJawGrasp for the object `obj_id`.
  bool Plan(const Pose& base_from_object, int obj_id, const std::vector<Vec3f>& points_in_base, Rng& rng, JawGrasp* grasp,
            std::string* refusal, std::vector<std::vector<double>>* approach) const;
  // Judges and plans `candidates` (recognised on `view`) best first; fills d's choice, or its
  // first refusal; appends each judgment to `verdicts`.
  void ChooseAmong(const Observation& view, const std::vector<ObjectCandidate>& candidates, const LookFunction& look,
                   Rng& rng, ObjectDecision* d, std::vector<CandidateVerdict>* verdicts) const;
  // base_from_camera of each search view, each with its alternatives in order (the first the arm reaches is used).
  std::vector<std::vector<Pose>> SearchViews() const;

  ObjectRecognizer recognize_;
  std::map<int, Mesh> meshes_;
  std::map<int, PointCloud> points_;  // surface samples with normals, for grasp planning
  std::map<int, Vec3d> centres_;      // bounding-box centres (object frame)
  Arm arm_;
  Pose hand_from_camera_;
  ObjectControllerOptions options_;
};

struct ObjectTrialOptions {
  int picks = 10;
  int seed = 0;
  int first_table = 0;             // table indices start here (shards use disjoint ranges)
  std::string method = "ppf";      // the recogniser's name, for the records
  int max_failures_per_table = 3;  // consecutive failed picks before the table is replaced
  bool present_photos = true;      // add every photo on the table to the candidates (see above)
  double photo_offset = 0.10;      // m: largest shift of a photo candidate along the viewing ray
  double verify_radius = 0.02;     // m: a re-detection this close to the picked object means it is still there
  ObjectCellOptions cell;
  ObjectControllerOptions controller;
  JawRunOptions run;
  std::string Check() const;
};

// Runs options.picks picks on `cell` (built with options.cell and options.seed; a table without
// targets, or one that failed max_failures_per_table times in a row, is replaced by the next),
// calling on_record after each and progress(done, total). `truth_filter` reaches the scorer only.
// `on_pick` gets each pick's preset observation and decision with its record, and the table as it
// was at the capture (for pictures and exported frames: the controller never sees it).
using ObjectTruthFilter = std::function<std::vector<ObjectTruth>(std::vector<ObjectTruth>)>;
struct ObjectTableTruth {
  std::vector<ObjectTruth> objects, photos;  // cell.Objects() and cell.Photos() at the capture
};
using ObjectPickCallback =
    std::function<void(const Observation&, const ObjectDecision&, const PickRecord&, const ObjectTableTruth&)>;
TrialSummary RunObjectTrial(ObjectCell& cell, const ObjectTrialOptions& options, const ObjectRecognizer& recognize,
                            const std::function<void(const PickRecord&)>& on_record = {},
                            const std::function<void(int, int)>& progress = {},
                            const ObjectTruthFilter& truth_filter = {}, const ObjectPickCallback& on_pick = {});

}  // namespace pickpose
