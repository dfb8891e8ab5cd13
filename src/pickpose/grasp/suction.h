// pickpose/grasp/suction.h: the plank paper's six-cup suction gripper and suction grasp
// planning from an estimated pose, the model's box and the measured depth.
//
// Plank paper, section 5 and Figure 11: "the robot hand device is a suction gripper with six
// suction points"; the paper gives no layout. Ours (recorded in docs/trials.md): cups of 30 mm
// diameter in two rows of three, rows 35 mm apart (across a 100 mm board: 17.5 mm of board left
// beyond each rim, room for a recogniser's yaw error of 4 degrees at the outer cups) on a frame no
// wider than the rows (65 mm: a higher neighbour beside the board does not stop it), cups 250 mm
// apart along a row (a 600 mm board is held at its middle and 35 mm from its ends), all on one
// vacuum line: the vacuum holds only while every cup seals (an open cup vents the line), so a
// grasp 5 cm off along the board, or 18 mm off across it, fails. (Rows 55 mm apart until the
// twenty-first session: 0.596 of 1000 picks held against 0.654 over 901 at 35 mm, docs/trials.md.)
//
// Tool frame ("tool"): origin at the centre of the cups' lips at half compression, z along the
// approach (out of the gripper, into the object), x along the rows (the board's length). The
// arm's flange ("hand") sits behind the palm: hand_from_tool = translation(0, 0, flange_offset).
// Poses in the robot base frame follow plank paper Eq. 10:
//   base_from_object = base_from_hand * hand_from_camera * camera_from_object.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct SuctionGripper {
  double cup_diameter = 0.030;    // m, outer lip diameter
  int rows = 2;                   // rows of cups (across the board)
  int columns = 3;                // cups per row (along the board)
  double row_spacing = 0.035;     // m between the two rows' centres
  double column_spacing = 0.250;  // m between neighbouring cups of a row
  double cup_height = 0.045;      // m: bellows length, lip to palm, at half compression
  double stroke = 0.010;          // m: bellows travel (half of it either side of the tool frame)
  double palm_thickness = 0.020;  // m
  double palm_margin = 0.0;       // m: the palm reaches this far beyond the outer cups' rims (0: a frame
                                  // no wider than the rows, 85 mm, narrower than a 100 mm board)
  double flange_offset = 0.120;   // m: tool origin to the arm's flange, along -z of the tool
  double vacuum_pressure = 60000; // Pa: pressure difference of a sealed cup
  double seal_tolerance = 0.0015; // m: a rim seals where it is this close to the surface ...
  double seal_fraction = 0.95;    // ... over at least this fraction of its circumference ...
  double max_seal_tilt_deg = 10;  // deg: ... and the surface is tilted at most this from the cup
  // One vacuum line for every cup (the vacuum holds only while all seal); false: a valve per cup
  // (each sealed cup pulls on its own).
  bool shared_vacuum = true;
  template <class V> void Visit(V& v) {
    v("cup_diameter", cup_diameter, "m", "outer diameter of a cup's lip");
    v("rows", rows, "-", "rows of cups (across the board)");
    v("columns", columns, "-", "cups per row (along the board)");
    v("row_spacing", row_spacing, "m", "distance between the rows' centre lines");
    v("column_spacing", column_spacing, "m", "distance between neighbouring cups of a row");
    v("cup_height", cup_height, "m", "bellows length, lip to palm, at half compression");
    v("stroke", stroke, "m", "bellows travel");
    v("palm_thickness", palm_thickness, "m", "palm plate thickness");
    v("palm_margin", palm_margin, "m", "palm overhang beyond the outer cups' rims");
    v("flange_offset", flange_offset, "m", "tool origin to the arm's flange");
    v("vacuum_pressure", vacuum_pressure, "Pa", "pressure difference of a sealed cup");
    v("seal_tolerance", seal_tolerance, "m", "largest gap between a sealing rim and the surface");
    v("seal_fraction", seal_fraction, "1", "fraction of the rim that must be within the tolerance");
    v("max_seal_tilt_deg", max_seal_tilt_deg, "deg", "largest surface tilt under a sealing cup");
    v("shared_vacuum", shared_vacuum, "-", "one vacuum line: holds only while every cup seals (false: a valve per cup)");
  }
  std::string Check() const;

  double CupRadius() const { return 0.5 * cup_diameter; }
  // Force of one sealed cup: vacuum_pressure times the lip's area (N).
  double CupForce() const;
  // Cup centres at their lips in the tool frame (z = 0), row-major: row 0 at y = -row_spacing/2.
  std::vector<Vec3d> CupCentres() const;
  // Palm plate extent in the tool frame's x and y (m, full lengths).
  Vec2d PalmSize() const;
  // hand_from_tool (tool origin flange_offset in front of the flange, same orientation).
  Pose HandFromTool() const;
};

struct SuctionPlanOptions {
  double edge_margin = 0.004;       // m: every cup's rim this far inside the estimated top face
  double support_distance = 0.004;  // m: a measured point this close to the face plane supports a cup
  double min_cup_support = 0.8;     // of the measured cells under a cup's lip, the fraction on the face
  // A grasp with this support under every cup is searched for first, over every slide and turn
  // (0: off). Off by default, with max_turn_deg 0: on LPPPF's estimates (seed 505, 300 picks)
  // 0.95 and 3 degrees picked wrong turns from the depth's noise (leaks 13 -> 22, picks held
  // 0.500 -> 0.483; docs/trials.md).
  double full_support = 0;
  double clearance = 0.010;         // m: free space kept around the cups and under the palm
  double cell = 0.004;              // m: height-map cell in the face plane
  double max_shift = 0.12;          // m: the grasp may slide this far along the face's length ...
  double shift_step = 0.01;         // m: ... in these steps, and across by up to a quarter of the width
  double max_turn_deg = 0;          // deg: the face may be turned this far about its normal (a yaw error) ...
  double turn_step_deg = 1;         // deg: ... in these steps
  double pregrasp_distance = 0.20;  // m: pre-grasp this far back along the approach
  double max_face_tilt_deg = 60;    // deg: the top face's normal at most this far from the base's +z
  // m: the cell's known static boxes in the base frame (a bin's walls and floor), 6 numbers each:
  // centre x, y, z, size x, y, z, axis-aligned, as LinkCheckOptions::obstacles. The gripper's
  // footprint must clear them as it must clear what is measured: a board's end reaching out of the
  // camera's view along a wall puts the wall under the outer cups where no depth was measured.
  std::vector<double> obstacles;
  template <class V> void Visit(V& v) {
    v("edge_margin", edge_margin, "m", "every cup rim this far inside the estimated face");
    v("support_distance", support_distance, "m", "a measured point this close to the face plane supports a cup");
    v("min_cup_support", min_cup_support, "1", "of the measured cells under each cup (at least half must be measured), the fraction on the face plane");
    v("full_support", full_support, "1", "support under every cup that is searched for first, over every slide and turn, before min_cup_support is accepted");
    v("clearance", clearance, "m", "free space kept around the cups (and under the palm, which rides the cups' length above the face)");
    v("cell", cell, "m", "height-map cell size in the face plane");
    v("max_shift", max_shift, "m", "largest slide of the grasp along the face's length");
    v("shift_step", shift_step, "m", "slide step");
    v("max_turn_deg", max_turn_deg, "deg", "largest turn of the cups' layout about the face's normal (against a yaw error of the estimate)");
    v("turn_step_deg", turn_step_deg, "deg", "turn step");
    v("pregrasp_distance", pregrasp_distance, "m", "pre-grasp distance back along the approach");
    v("max_face_tilt_deg", max_face_tilt_deg, "deg", "largest tilt of the top face from horizontal");
    v("obstacles", obstacles, "m", "known static boxes in the base frame the gripper must clear, 6 numbers each: centre x, y, z, size x, y, z (axis-aligned)");
  }
  std::string Check() const;
};

struct SuctionGrasp {
  bool feasible = false;
  std::string reason;                      // why not, when infeasible
  Pose base_from_tool = Pose::Identity();  // cups' lips on the face, z into the object
  Pose base_from_pregrasp = Pose::Identity();
  Pose base_from_face = Pose::Identity();  // the estimated top face: z out of the object, x along its length
  double turn_deg = 0;                     // deg: the face turned about its normal (through its centre) ...
  Vec2d shift = Vec2d::Zero();             // m: ... and the grasp centre slid from its centre (turned face x, y)
  double min_support = 0;                  // smallest measured support over the cups (fraction)
  int blocking_cells = 0;                  // height-map cells above the clearance under the gripper
};

// Plans a suction grasp on a face of a box-shaped object (the model's bounds, object frame) at
// `base_from_object`, approached along the face's normal: the face whose outward normal points
// most upwards in the base frame, else (nothing fits there: a leaning board shows its edge
// most upwards) the next most upward one, down to max_face_tilt_deg from horizontal; cups in
// rows along the face's longer side; the grasp centre slid along the face (up to max_shift)
// and the face turned about its normal (up to max_turn_deg, a yaw error of the estimate) to the
// position where every cup lies on the turned face with `edge_margin`, the measured points (`points_in_base`, e.g.
// the depth image's cloud moved to the base frame) support every cup, nothing measured rises
// more than `clearance` above the face near a cup, and nothing under the palm reaches up to it
// (a neighbour lying across may pass under the palm between the cups); the options' known
// obstacle boxes count as measured there. Ties go to the smallest
// slide and turn. Throws Error for invalid
// options or a non-finite pose; returns feasible = false with the most upward face's reason
// when nothing fits.
SuctionGrasp PlanSuctionGrasp(const Pose& base_from_object, const Bounds& object_bounds,
                              const std::vector<Vec3f>& points_in_base, const SuctionGripper& gripper,
                              const SuctionPlanOptions& options = {});

}  // namespace pickpose
