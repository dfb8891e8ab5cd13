// pickpose/lpppf/outline.h: outline refinement of a board's pose against the measured depth.
//
// Seen from above, a board is a plane whose pose ICP fixes except in the plane: the end faces
// are a few grazing pixels, so point-to-plane ICP lets the board slide along its length (the
// measured piles: 83 % of LPPPF's chosen boards within 20 mm and 3 degrees, 23 % within 3 mm
// and 2 degrees before this step; docs/planks.md). What does fix it is the outline: where the
// measured surface at the board's depth ends. This step renders the model's depth at poses
// shifted along the object's x and y axes and turned about its z axis, and keeps the pose whose
// rendering agrees best with the measured depth:
//   agreement = ((pixels of the rendering whose measured depth is within `depth_tolerance`)
//             - (pixels of the rendering where the measurement lies behind it: free space)
//             - (pixels in a band of `band` pixels outside the rendering where the measured
//                surface continues at the rendering's edge depth: the board goes on))
//             / (pixels of the rendering at the starting pose),
// a count, so that a pose slid out of the image or under a neighbour, with fewer pixels that
// agree, loses. The stages:
//   1. the face towards the camera fitted to the measured plane (`fit_face`: the voting leaves
//      the board a few millimetres off along its normal, and ICP slides it along its length);
//   2. shifts along x by up to +-`search_along` of the length at `along_step` (one end hidden or
//      out of the image can leave the voting's pose a third of the length off);
//   3. a grid of `coarse_step` over +-`search_x` / +-`search_y`, then `fine_step` around the best;
//   4. turns of +-`search_turn` about the centre and about two points `pivot_fraction` of the
//      half length towards the ends (a board turned about its one right end), then, when it
//      turned (`along_after_turn`), the long search of stage 2 again along the turned axis (a
//      board a few degrees off in the voting can leave stage 2 at the wrong place along its
//      length), then the fine shifts again;
//   5. the centre of the plateau of shifts that agree about as well (a board a little shorter
//      than the model), the roll about x whose agreeing pixels have the smallest depth
//      residual, and the face fit once more;
//   6. the along evidence of the result (OutlineFit::along_evidence): whether the outline fixes
//      the board along its length at all. PlankDetector holds back a board with too little of
//      it (min_along_evidence) and tries the next regions down first.
// Planks: x is the long axis, z the normal. Measured in docs/planks.md (seventeenth session:
// 72 % -> 93 % of the chosen boards within 3 mm / 2 degrees over 140 simulated piles).
// The renderings cull back faces (geometry/zbuffer.h): the mesh must be closed (a board) or a
// surface seen from its front.
#pragma once

#include <string>

#include "pickpose/core/types.h"

namespace pickpose {

struct OutlineRefineOptions {
  int detections = 1;              // the best detections refined (detect --method lpppf; 0: off)
  double search_along = 0.5;       // first, shifts along x by up to this fraction of the board's length, +- (0: none)
  double along_step = 0.01;        // m
  double search_x = 0.030;         // m: shifts along the object's x axis, +-
  double search_y = 0.020;         // m: shifts along its y axis, +-
  double coarse_step = 0.004;      // m
  double fine_step = 0.001;        // m
  double search_turn = 0.07;       // rad: turns about the object's z axis in the fine stage, +- (4 degrees)
  double turn_step = 0.0044;       // rad (0.25 degree)
  double pivot_fraction = 0.8;     // > 0: turns also about the points this fraction of the half length from the centre
  bool along_after_turn = true;    // after a turn, the long search along x again (along the turned axis)
  double depth_tolerance = 0.008;  // m: a measured pixel this close to the rendered depth agrees
  int band = 3;                    // pixels outside the rendering checked for a continuing surface
  double search_roll = 0.07;       // rad: rolls about the object's x axis (4 degrees), +-, by the depth residual
  double roll_step = 0.0087;       // rad (0.5 degree)
  double plateau = 0.01;           // shifts whose agreement is within this of the best form the plateau whose centre is kept
  bool count_pixels = true;        // agreement over the starting pose's rendered pixels (false: over each pose's own)
  bool fit_face = true;            // the face towards the camera fitted to the measured plane, first and last
  double face_margin = 0.005;      // m: measured points this close to the face's edges are left out of the fit
  double face_max_shift = 0.01;    // m: a larger correction along the normal is not applied
  double face_max_tilt = 0.07;     // rad: nor a larger tilt (4 degrees)
  double evidence_shift = 0.02;    // m: the along evidence (OutlineFit) from slides of this length (0: not measured)
  double min_along_evidence = 0.3; // PlankDetector: a board with less is held back for a better-determined one (0: off)
  int threads = 1;                 // worker threads scoring each stage's poses (the result does not depend on it;
                                   // detect and the pick trials set the detector's count)

  template <class V> void Visit(V& v) {
    v("detections", detections, "count", "detect: the best detections whose pose is refined (0: off)");
    v("search_along", search_along, "1", "first, shifts along the object's x axis by up to this fraction of its length, +- (0: none)");
    v("along_step", along_step, "m", "step of the long search along x");
    v("search_x", search_x, "m", "shifts along the object's x axis searched, +-");
    v("search_y", search_y, "m", "shifts along the object's y axis searched, +-");
    v("coarse_step", coarse_step, "m", "coarse grid step");
    v("fine_step", fine_step, "m", "fine grid step around the coarse best");
    v("search_turn", search_turn, "rad", "turns about the object's z axis searched in the fine stage, +-");
    v("turn_step", turn_step, "rad", "turn step");
    v("pivot_fraction", pivot_fraction, "1", "turns also about the two points on the x axis this fraction of the half length from the centre (0: the centre only)");
    v("along_after_turn", along_after_turn, "-", "when the turn stage turned the board, search along its turned length again (search_along)");
    v("depth_tolerance", depth_tolerance, "m", "measured depth this close to the rendered depth agrees");
    v("band", band, "pixels", "band outside the rendered outline where a continuing surface counts against the pose");
    v("search_roll", search_roll, "rad", "rolls about the object's x axis searched last, +-, chosen by the depth residual (0: none)");
    v("roll_step", roll_step, "rad", "roll step");
    v("plateau", plateau, "1", "fine shifts within this of the best agreement form a plateau; its centre is kept (size tolerance)");
    v("count_pixels", count_pixels, "-", "agreement counted against the starting pose's rendered pixels (false: each pose's own, a fraction)");
    v("fit_face", fit_face, "-", "fit the face towards the camera to the measured plane (depth and tilt), before and after the search");
    v("face_margin", face_margin, "m", "measured points this close to the face's edges are left out of the face fit");
    v("face_max_shift", face_max_shift, "m", "face fit: a larger correction along the normal is not applied");
    v("face_max_tilt", face_max_tilt, "rad", "face fit: a larger tilt correction is not applied");
    v("evidence_shift", evidence_shift, "m", "slide along the length whose agreement loss measures the along evidence (0: not measured)");
    v("min_along_evidence", min_along_evidence, "1", "detect: a best board with less along evidence is held back while the next regions down are tried (0: off)");
    v("threads", threads, "count", "worker threads scoring the candidate poses (0: every core; the result does not depend on it)");
  }
  std::string Check() const;
};

struct OutlineFit {
  Pose camera_from_object = Pose::Identity();
  double agreement = 0;   // (agree - free space - continuing) / rendered pixels, at the best pose
  double initial = 0;     // the same at the input pose
  int rendered = 0;       // pixels of the rendering at the best pose
  // How well the outline fixes the board along its length: the agreement lost by the worse of the
  // two slides of `evidence_shift` along x from the best pose, per the loss that one clear end
  // gives (shift / length: the slide uncovers as many pixels of free space beyond that end).
  // About 2 when both ends are seen, 1 when one is (the other hidden or out of the image), near 0
  // when the board could lie anywhere along a stretch (both ends hidden, or continued by a flush
  // neighbour). -1 when not measured (evidence_shift 0, or no rendering).
  double along_evidence = -1;
};


// The best pose near `camera_from_object` (see above). Throws Error for invalid options or a
// depth image that does not match the intrinsics; returns the input pose with rendered = 0 when
// the model does not project into the image.
OutlineFit RefineOutline(const Mesh& mesh, const Pose& camera_from_object, const ImageF& depth,
                         const Intrinsics& intrinsics, const OutlineRefineOptions& options = {});

}  // namespace pickpose
