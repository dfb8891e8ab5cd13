// pickpose/grasp/parallel_jaw.h: the PVNet paper's two-finger gripper (Robotiq 2F-85) and
// parallel-jaw grasp planning from an estimated pose, the model and the measured depth.
//
// PVNet picking paper (../shared/seeds/001_f404d570fec9f784.txt), section 3.4 and 4.1: a Kinova
// Gen3 with a Robotiq 2F-85 (85 mm stroke, grip force 20-235 N); the arm goes to a pre-grasp
// 20 cm above the object, approaches along the normal of the supporting surface and closes. The
// paper gives no finger geometry; ours (recorded in docs/trials.md) follows the 2F-85's data
// sheet: pads 22 mm wide (across the closing direction) and 30 mm tall, fingers 12 mm thick
// reaching 60 mm below the palm, a palm 90 x 60 mm.
//
// Tool frame ("tool"): origin midway between the two pad centres, z along the approach (down,
// into the support), x along the closing direction (finger 0 at -x, finger 1 at +x), y = z x x
// (along the pads' width). The flange is flange_offset behind the tool origin along -z:
// hand_from_tool = translation(0, 0, flange_offset). Base-frame poses follow plank paper Eq. 10.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct JawGripper {
  double stroke = 0.085;            // m: largest opening between the pads
  double pad_width = 0.022;         // m: pad extent along tool y
  double pad_height = 0.030;        // m: pad extent along tool z (centred on the tool origin)
  double finger_thickness = 0.012;  // m: finger extent along tool x, behind each pad
  double finger_length = 0.060;     // m: palm face to fingertip, along tool z
  double palm_x = 0.090, palm_y = 0.060, palm_z = 0.060;  // m: palm box above the fingers
  double flange_offset = 0.150;     // m: tool origin to the arm's flange (the 2F-85 with its coupling: about 163 mm to the fingertips)
  double grip_force = 60;           // N: closing force (2F-85: 20-235 N)
  double friction = 0.5;            // Coulomb coefficient of pad and object (the mu)
  double pad_torsion = 0.003;       // m: torque the elastic pads resist per newton of grip (a ~10 mm patch:
                                    // 2/3 mu r), about the closing axis and across it
  template <class V> void Visit(V& v) {
    v("stroke", stroke, "m", "largest opening between the pads");
    v("pad_width", pad_width, "m", "pad extent across the closing direction");
    v("pad_height", pad_height, "m", "pad extent along the approach");
    v("finger_thickness", finger_thickness, "m", "finger extent along the closing direction");
    v("finger_length", finger_length, "m", "palm face to fingertip");
    v("palm_x", palm_x, "m", "palm extent along the closing direction");
    v("palm_y", palm_y, "m", "palm extent along the pads' width");
    v("palm_z", palm_z, "m", "palm height");
    v("flange_offset", flange_offset, "m", "tool origin to the arm's flange");
    v("grip_force", grip_force, "N", "closing force (Robotiq 2F-85: 20-235 N)");
    v("friction", friction, "-", "friction coefficient between pads and object");
    v("pad_torsion", pad_torsion, "m", "torsional friction of the elastic pads: torque per newton of grip");
  }
  std::string Check() const;
  // hand_from_tool (tool origin flange_offset in front of the flange, same orientation).
  Pose HandFromTool() const;
  // The fingertips lie this far beyond the tool origin along z (half the pad below it).
  double TipDepth() const { return 0.5 * pad_height; }
};

struct JawPlanOptions {
  std::vector<double> support_normal = {0, 0, 1};  // base frame: the supporting surface's normal (approach = -normal)
  double yaw_step_deg = 5;          // closing directions tried about the approach, over 180 degrees
  double clearance = 0.006;         // m: each pad this far from the object before closing
  double grasp_depth = 0.025;       // m: the pad centres first tried this far below the object's top ...
  double level_step = 0.005;        // m: ... then lower in these steps ...
  double support_clearance = 0.004; // m: ... down to the fingertips this far above its lowest point
  double max_overhang = 0.003;      // m: the object may be at most this much wider above the pads than between them
  double max_contact_angle_deg = 12;  // deg: each contact patch's mean normal within this of the closing
                                      // axis (inside the friction cone, atan 0.5 = 26.6 deg), when normals are given
  double contact_patch = 0.003;     // m: model points this close to a pad's extreme form its contact patch
  double pad_edge_margin = 0.006;   // m: each patch's mean height this far inside the pad's upper and lower edges
  double min_contact_height = 0.006;  // m: the pads must overlap the object's side by at least this
  double exclude_margin = 0.008;    // m: measured points this close to the posed model are the object's
  int max_blocking_points = 4;      // measured points tolerated in the fingers' and palm's path (noise)
  double pregrasp_distance = 0.20;  // m: pre-grasp this far back along the approach (PVNet paper: 20 cm)
  double centre_weight = 2.0;       // ranking: offset of the grasp from the object's centre (per m) ...
  double width_weight = 0.5;        // ... plus this per m of closing width (narrow grasps are firmer)
  double depth_weight = 0.2;        // ... plus this per m below the first level tried
  template <class V> void Visit(V& v) {
    v("support_normal", support_normal, "1", "normal of the supporting surface in the base frame (approach along its negative)");
    v("yaw_step_deg", yaw_step_deg, "deg", "step of the closing directions tried about the approach");
    v("clearance", clearance, "m", "gap between each open pad and the object");
    v("grasp_depth", grasp_depth, "m", "pad centres first tried this far below the object's top");
    v("level_step", level_step, "m", "step of the lower pad levels tried");
    v("support_clearance", support_clearance, "m", "fingertips at least this far above the object's lowest point");
    v("max_overhang", max_overhang, "m", "largest width of the object above the pads beyond the width between them");
    v("max_contact_angle_deg", max_contact_angle_deg, "deg", "largest angle between a contact patch's normal and the closing axis");
    v("contact_patch", contact_patch, "m", "depth of the model's contact patch under each pad");
    v("pad_edge_margin", pad_edge_margin, "m", "contact patches at least this far inside the pads' upper and lower edges");
    v("min_contact_height", min_contact_height, "m", "least overlap of the pads with the object's side");
    v("exclude_margin", exclude_margin, "m", "measured points this close to the posed model belong to the object");
    v("max_blocking_points", max_blocking_points, "-", "measured points tolerated inside the gripper's path");
    v("pregrasp_distance", pregrasp_distance, "m", "pre-grasp distance back along the approach");
    v("centre_weight", centre_weight, "1/m", "ranking weight of the grasp's offset from the object centre");
    v("width_weight", width_weight, "1/m", "ranking weight of the closing width");
    v("depth_weight", depth_weight, "1/m", "ranking weight of the pad level below the first tried");
  }
  std::string Check() const;
  // support_normal as a unit vector (valid options: 3 finite numbers, not all zero).
  Vec3d SupportNormalUnit() const { return Vec3d(support_normal[0], support_normal[1], support_normal[2]).normalized(); }
};

struct JawGrasp {
  bool feasible = false;
  std::string reason;                          // why not, when infeasible
  Pose base_from_tool = Pose::Identity();      // pads at the grasp, open
  Pose base_from_pregrasp = Pose::Identity();  // pregrasp_distance back along the approach
  double opening = 0;                          // m: pad gap before closing (contact width + 2 clearance)
  double contact_width = 0;                    // m: the model's width between the pads
  std::array<Vec3d, 2> contacts_in_object{};   // the grasp points on the model (object frame, m)
  double yaw_deg = 0;                          // closing direction about the approach
  double centre_offset = 0;                    // m: grasp centre to the object's centre, across the approach
  int blocking_points = 0;                     // measured points in the chosen grasp's path
  int candidates = 0, blocked = 0, too_wide = 0, slanted = 0;  // grasps (direction, level) tried / refused for each
                                                              // reason (slanted: edge contact or outside the cone)
};

// Plans a top-down parallel-jaw grasp of the object posed at `base_from_object` (model points
// `model_points` in the object frame, e.g. a surface sample). Grasps tried: every yaw_step_deg
// of closing direction about the approach, and pad levels from grasp_depth below the object's top
// down in level_step steps (the fingertips stay support_clearance above its bottom). For each,
// the contact width is the model's extent along the closing direction within the pads' footprint
// and height; the opening (the model's extent over the whole finger path, from the fingertips
// up, + 2 clearance) must fit the stroke; the object may be no wider above the pads than between
// them (max_overhang: else squeezing drives it up and out); and the measured points that are not
// the object's (`points_in_base`: the depth cloud in the base frame; points within
// exclude_margin of the posed model are the object's) must leave the fingers' and palm's volumes
// free from the grasp up to the pre-grasp. The best feasible grasp minimises centre_weight x
// offset from the object's centre + width_weight x width + depth_weight x depth below the first
// level. Throws Error for invalid options or a non-finite pose; returns feasible = false with a
// reason when nothing fits.
//
// Each pad's contact patch (the model points within contact_patch of the pad's extreme) must lie
// on the pad's face (its mean height pad_edge_margin inside the pad's edges: an edge contact on
// a shoulder rocks and slips) and, with the model's normals (`model` with one outward normal per
// point), face the pad: its mean normal within max_contact_angle_deg of the closing axis, so that
// the squeeze lies inside the friction cones (antipodal grasp; a slanted face makes the object
// spin or slip out).
JawGrasp PlanJawGrasp(const Pose& base_from_object, const PointCloud& model, const std::vector<Vec3f>& points_in_base,
                      const JawGripper& gripper, const JawPlanOptions& options = {});
// Every feasible grasp, best first, at most `max_grasps` (the arm may reach a worse one when it
// cannot reach the best: trial/object_trial.cpp tries them in order). Empty when nothing fits;
// `refusal` (optional) then gets the infeasible grasp with its reason and counts, as PlanJawGrasp
// returns it.
std::vector<JawGrasp> PlanJawGrasps(const Pose& base_from_object, const PointCloud& model,
                                    const std::vector<Vec3f>& points_in_base, const JawGripper& gripper,
                                    const JawPlanOptions& options, int max_grasps, JawGrasp* refusal = nullptr);
// The same grasp with the tool turned 180 degrees about its approach (the fingers swapped): the
// object sees the same grasp, the arm's wrist another pose.
JawGrasp FlippedJawGrasp(const JawGrasp& grasp);
// The same without normals (no antipodal test).
JawGrasp PlanJawGrasp(const Pose& base_from_object, const std::vector<Vec3f>& model_points,
                      const std::vector<Vec3f>& points_in_base, const JawGripper& gripper,
                      const JawPlanOptions& options = {});

// The two finger boxes and the palm box in the tool frame at opening `opening` (centre poses and
// full sizes), for collision checks and for the physics (trial/jaw_physics.h).
struct JawBox {
  Pose tool_from_box = Pose::Identity();
  Vec3d size = Vec3d::Zero();
};
std::array<JawBox, 3> JawBoxes(const JawGripper& gripper, double opening);

}  // namespace pickpose
