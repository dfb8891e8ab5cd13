// pickpose/sim/arm.h: robot arms with an eye-in-hand camera (forward and inverse kinematics).
//
// Arms are described by URDF strings generated from the vendors' published Denavit-Hartenberg
// tables (see arm.cpp for the tables and citations), parsed with urdfdom and turned into a KDL
// chain by a small builder of our own (no kdl_parser / ROS). FK: KDL::ChainFkSolverPos_recursive;
// IK: KDL::ChainIkSolverPos_LMA (Levenberg-Marquardt) with random restarts drawn from Rng.
// Frames: base = robot base (the simulator's world), hand = the arm's tool flange.
// The eye-in-hand camera is fixed on the hand: base_from_camera = base_from_hand * hand_from_camera
// (plank paper Eq. 10 with the camera in place of the object).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"

namespace pickpose {

// A URDF description plus the links that bound the kinematic chain.
struct ArmDescription {
  std::string name;       // "gen3", "ur5" or "ur10"
  std::string urdf;       // URDF XML
  std::string base_link;  // chain root
  std::string tip_link;   // tool flange (the "hand")
  // m: the radius of each link capsule (Arm::LinkCapsules), one per chain segment; empty: the
  // arm has no link envelope (no link collision checks).
  std::vector<double> link_radii;
};

// One link of the arm as a capsule: the segment a-b (base frame) swept by a sphere of `radius`.
struct LinkCapsule {
  Vec3d a = Vec3d::Zero(), b = Vec3d::Zero();
  double radius = 0;
};

// Kinova Gen3 7-DoF (Gen3 user guide, classical DH table), tip at the tool interface.
ArmDescription KinovaGen3Description();
// Universal Robots UR5 (UR's published DH parameters), tip at the tool flange.
ArmDescription Ur5Description();
// Universal Robots UR10 (same source), for the larger plank bins.
ArmDescription Ur10Description();
// "gen3", "ur5" or "ur10"; throws Error naming the arm otherwise.
ArmDescription ArmDescriptionByName(const std::string& name);

struct IkOptions {
  int restarts = 30;              // random restarts (uniform joints within limits) after the seed
  int max_iterations = 500;       // LMA iterations per attempt
  double position_tolerance = 1e-4;   // m: accepted position error
  double rotation_tolerance = 1e-3;   // rad: accepted rotation error
  template <class V> void Visit(V& v) {
    v("restarts", restarts, "-", "random restarts after the seed configuration");
    v("max_iterations", max_iterations, "-", "Levenberg-Marquardt iterations per attempt");
    v("position_tolerance", position_tolerance, "m", "accepted position error");
    v("rotation_tolerance", rotation_tolerance, "rad", "accepted rotation error");
  }
  std::string Check() const;
};

// A serial arm; copyable handle (shares the immutable KDL chain).
class Arm {
 public:
  // Parses the URDF (urdfdom) and builds the chain from base_link to tip_link. Throws Error for
  // malformed URDF, unknown links or unsupported joints (only revolute, continuous and fixed).
  static Arm FromDescription(const ArmDescription& description);

  const std::string& name() const;
  int dof() const;
  // Joint limits in radians (continuous joints: [-2 pi, 2 pi]).
  const std::vector<double>& lower() const;
  const std::vector<double>& upper() const;
  bool WithinLimits(const std::vector<double>& q) const;

  // base_from_hand for joint angles q (radians, dof() values). Throws Error for a wrong size.
  Pose Forward(const std::vector<double>& q) const;
  // Joint angles within the limits with Forward(q) = base_from_hand (within the tolerances),
  // starting from `seed` (if given and of the right size) and then from random restarts;
  // std::nullopt when no attempt converged (unreachable or unlucky).
  std::optional<std::vector<double>> Inverse(const Pose& base_from_hand, Rng& rng,
                                             const IkOptions& options = {},
                                             const std::vector<double>* seed = nullptr) const;
  // Uniform joint angles within limits (continuous joints in [-pi, pi]).
  std::vector<double> RandomJoints(Rng& rng) const;
  // The links at joint angles q as capsules in the base frame: capsule k joins the origin of
  // chain segment k (the base for k = 0) to that of segment k + 1 (the flange for the last),
  // radius link_radii[k]. A simple envelope along the vendors' DH frames, not the links' exact
  // shape (UR's shoulder and elbow offsets, which cancel in the DH table, are not modelled).
  // Empty when the description gives no radii. Throws Error for a wrong size of q.
  std::vector<LinkCapsule> LinkCapsules(const std::vector<double>& q) const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

// Link collision checks of a planned approach (the "simple link capsules").
struct LinkCheckOptions {
  bool enabled = true;     // false: reachability only (no link checks)
  int first_link = 2;      // capsules below this index (the base and its column) are not checked
  double margin = 0.01;    // m: clearance added to every capsule's radius
  int min_points = 3;      // measured points inside a capsule that make a collision
  int path_samples = 5;    // configurations from the pre-grasp to the grasp, both included
  int branches = 4;        // further IK solutions (random starts) tried when an approach collides
  // m: the cell's known static boxes in the base frame (bin walls and floor, a table), axis-aligned,
  // 6 numbers each: centre x, y, z, size x, y, z. Structured light rarely measures a bin's thin
  // rims and grazing walls, so the measured cloud alone misses them; a cell engineer configures
  // them once, as the pick region. The trials set their cell's.
  std::vector<double> obstacles;
  template <class V> void Visit(V& v) {
    v("enabled", enabled, "-", "check the arm's link capsules along the approach");
    v("first_link", first_link, "-", "capsules below this index (base, base column) are not checked");
    v("margin", margin, "m", "clearance added to each link capsule's radius");
    v("min_points", min_points, "-", "measured points inside a capsule that make a collision");
    v("path_samples", path_samples, "-", "arm configurations checked from the pre-grasp to the grasp (ends included)");
    v("branches", branches, "-", "further IK solutions (random starts) tried when an approach's links collide");
    v("obstacles", obstacles, "m", "known static boxes in the base frame, 6 numbers each: centre x, y, z, size x, y, z (axis-aligned)");
  }
  std::string Check() const;
};

// Joint angles along the straight flange path from base_from_pregrasp_hand (reached at q_pre)
// to base_from_grasp_hand: `samples` configurations, both ends included, each by IK from the one
// before (no random restarts). std::nullopt when a configuration is not reached from there, or
// only by turning a joint more than 0.5 rad in one step (another branch of the arm).
std::optional<std::vector<std::vector<double>>> ApproachPath(const Arm& arm, const Pose& base_from_pregrasp_hand,
                                                             const Pose& base_from_grasp_hand,
                                                             const std::vector<double>& q_pre, int samples, Rng& rng,
                                                             const IkOptions& ik = {});

// The first capsule (index >= first_link) that holds at least min_points of `points` (base
// frame; a measured cloud) within its radius + margin, or comes that near one of the options'
// obstacle boxes, at any configuration of `path`, as (configuration index, capsule index);
// (-1, -1) when the path is clear or the check disabled.
std::pair<int, int> LinkCollision(const Arm& arm, const std::vector<std::vector<double>>& path,
                                  const std::vector<Vec3f>& points, const LinkCheckOptions& options);

// An approach the arm reaches with its links clear of `points` (base frame, the measured scene):
// the pre-grasp by IK from each of `seeds` in turn (each falling back to the IK's random
// restarts; no seeds: random starts), then, when an approach was reached but collided,
// links.branches more random starts (other branches of the arm: elbow up or down, the wrist
// turned), each followed along the straight approach
// (ApproachPath) and kept when LinkCollision finds it clear. The path ends at the grasp. Else
// std::nullopt with *refusal "unreachable" (nothing reached) or "arm_collision" (every approach
// reached meets the scene) and *reason saying which link and where.
std::optional<std::vector<std::vector<double>>> PlanClearApproach(
    const Arm& arm, const Pose& base_from_pregrasp_hand, const Pose& base_from_grasp_hand,
    const std::vector<const std::vector<double>*>& seeds, const std::vector<Vec3f>& points, const LinkCheckOptions& links,
    const IkOptions& ik, Rng& rng, std::string* refusal = nullptr, std::string* reason = nullptr);

// A camera pose that looks from `eye` at `target` (both in the base frame): camera z towards the
// target, camera y (image down) as close as possible to `down_hint` projected on the image plane.
Pose LookAt(const Vec3d& eye, const Vec3d& target, const Vec3d& down_hint = Vec3d(1, 0, 0));

// Several viewpoints on a target (multi-view captures, plank paper section 5.1).
struct ViewpointOptions {
  int views = 3;                  // number of arm poses wanted
  double distance = 0.8;          // m: camera to target
  double distance_jitter = 0.05;  // m: uniform +- on the distance
  double max_tilt_deg = 25.0;     // deg: angle between the optical axis and straight down
  int max_attempts = 200;         // candidate viewpoints tried before giving up
  template <class V> void Visit(V& v) {
    v("views", views, "-", "arm poses per scene");
    v("distance", distance, "m", "camera to target distance");
    v("distance_jitter", distance_jitter, "m", "uniform +- jitter on the distance");
    v("max_tilt_deg", max_tilt_deg, "deg", "largest angle of the optical axis from straight down");
    v("max_attempts", max_attempts, "-", "candidate viewpoints tried before giving up");
  }
  std::string Check() const;
};

struct ArmView {
  std::vector<double> joints;  // radians
  Pose base_from_hand = Pose::Identity();
  Pose base_from_camera = Pose::Identity();  // = base_from_hand * hand_from_camera, exactly
};

// Views of `target_in_base`: the first looks straight down, the others are tilted by up to
// max_tilt_deg at random azimuths; each is reached by IK and kept only when reachable, and its
// base_from_camera is recomputed by FK so it is exact for the returned joints. Throws Error when
// fewer than options.views viewpoints are reachable within max_attempts.
std::vector<ArmView> LookAtViews(const Arm& arm, const Pose& hand_from_camera, const Vec3d& target_in_base,
                                 const ViewpointOptions& options, Rng& rng);

// Where the arm reaches a tool pointing down (a cell's effective working area: the PVNet paper's
// Fig. 8 area, a bin's floor): on a grid over `region`, the number of tool yaws (about the
// approach, over 180 degrees) at which IK reaches both the pre-grasp and the grasp from it. The
// approach is straight down, or tilted by tilt_deg towards the base's z axis in the vertical
// plane through it (the hand nearer the base).
struct ReachMapOptions {
  std::vector<double> region = {0.2, -0.25, 0.8, 0.25};  // m, base frame: x0, y0, x1, y1
  double step = 0.05;        // m: grid spacing
  double height = 0.02;      // m: the tool origin above the base's z = 0
  int yaws = 12;             // tool yaws tried per cell, over 180 degrees
  double pregrasp = 0.20;    // m: the pre-grasp back along the approach
  double tilt_deg = 0;       // deg: approach tilted towards the base (0: straight down)
  IkOptions ik = [] {
    IkOptions o;
    o.restarts = 10;
    return o;
  }();
  template <class V> void Visit(V& v) {
    v("region", region, "m", "x0, y0, x1, y1 in the base frame");
    v("step", step, "m", "grid spacing");
    v("height", height, "m", "tool origin above z = 0");
    v("yaws", yaws, "-", "tool yaws per cell over 180 degrees");
    v("pregrasp", pregrasp, "m", "pre-grasp distance back along the approach");
    v("tilt_deg", tilt_deg, "deg", "approach tilted towards the base");
  }
  std::string Check() const;
};
struct ReachMap {
  std::vector<double> xs, ys;  // cell centres
  std::vector<int> reached;    // yaws reached, index iy * xs.size() + ix
  int yaws = 0;
};
// Throws Error for invalid options (a grid of more than 10000 cells included).
ReachMap ComputeReachMap(const Arm& arm, const Pose& hand_from_tool, const ReachMapOptions& options, Rng& rng);

}  // namespace pickpose
