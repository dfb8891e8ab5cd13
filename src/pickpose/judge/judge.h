// pickpose/judge/judge.h: is a detected object real, or a printed photo of it?
//
// An RGB detector (PVNet, keypoints/) finds an object in a photo of it as readily as the object
// itself. Given a candidate pose camera_from_object and the depth image, two judgments:
//
// 1. JudgeBySlices: the PVNet picking paper's (seed 001, Sec. 3.3, Eq. 6-7, Table 1). The model's
//    3D bounding box is a pass-through filter on the back-projected depth; no point inside:
//    reject; else the points are sliced by depth into n slices, the counts p_i are fitted by a
//    least-squares quadratic P(i) = a0 + a1 i + a2 i^2 (Eq. 6-7), and the candidate is a photo
//    when the fit is "negative". Interpretations (the paper leaves them open; docs/judge.md
//    gives the development-set accuracy of each alternative):
//    - "We reject the detection if the result of the fitted quadratic function is negative":
//      rule = "lowest" (default): the fitted P(i) is negative at some slice i = 1..n (a peak at
//      middle depths with empty slices either side pulls the parabola's ends below zero: "the
//      points of a photo mainly focus on the middle depth"); rule = "curvature": a2 < 0 (the
//      curve opens downwards), which calls nearly every simulated real object a photo.
//    - What range the n slices split is not said: the cropped points' own depth range
//      (range = "points", default: "slice the overlapped point cloud according to the depth"),
//      or the box's (range = "box", the "intersection space"). The slice index i runs 1..n
//      (Eq. 6's independent variable).
//    - The box is grown by margin = 1 cm (the paper gives none): the support under a real
//      object then falls into the farthest slices ("a real object ... at the farthest and
//      nearest ends"), and a pose a few millimetres off keeps its points.
//    - Depth is z along the optical axis (the depth image's z), and the box is the model's
//      axis-aligned bounds in the model frame, posed by camera_from_object.
// 2. JudgeByDepthAgreement (ours): renders the model's depth at the pose (CPU z-buffer) and
//    compares it per pixel with the measured depth, with a tolerance from the sensor's axial
//    noise (sigma = offset + coeff z^2, Nguyen et al. 2012 / render/sensor.h) plus a pose slack.
//    A real object's surface is where the rendering says (agree), or hidden behind something
//    nearer (in front). A photo is a plane: where the model is curved the camera sees past the
//    model's surface (behind: free space where the object should be) or sees the card in front
//    of the model's surface (a candidate behind the card), over most of the silhouette. And a
//    flat face of the model can coincide with the card (a box's top face on a card lying under
//    it): then the shape decides: where the rendered surface over the measured pixels has relief
//    (RMS distance to its best plane) and the measured points are flat, it is a photo. Real:
//    enough agreeing pixels, few "behind" ones (free-space violations), and not flat where the
//    model has relief.
//
// Inputs: depth in metres (z along the optical axis, 0 = no measurement, never NaN), of the
// intrinsics' size; poses in metres; meshes and bounds in metres, model frame. Invalid inputs
// (size mismatch, NaN or negative depth, non-finite pose, empty mesh or bounds, invalid options)
// throw pickpose::Error naming the input. Both functions are deterministic and thread-safe.
//
// Example (a pick trial, before grasping a detection):
//   const AgreementJudgment j = JudgeByDepthAgreement(frame.depth, frame.intrinsics, camera_from_object, model);
//   if (j.verdict != JudgeVerdict::kReal) { /* a photo, or no depth there: look again */ }
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

enum class JudgeVerdict {
  kReal,    // accept: the depth shows the object at the pose
  kPhoto,   // reject: the depth shows something flat (a photo) or inconsistent with the object
  kNoData,  // reject: no depth where the object should be (the paper's empty crop)
};
const char* ToString(JudgeVerdict verdict);  // "real", "photo", "no data"

struct SliceJudgeOptions {
  int slices = 10;             // n of Eq. 6 (the paper's best: 10, Table 1)
  double margin = 0.01;        // m: the bounding box grown by this on every side before filtering
  int min_points = 1;          // fewer points inside the box: no data (paper: none)
  double min_curvature = 0.0;  // rule "curvature": real when a2 / (points / n) is at least this
  std::string range = "points";  // depth range sliced: "points" (the crop's) or "box" (the box's)
  std::string rule = "lowest";   // "curvature": photo when a2 / mean < min_curvature; "lowest":
                                 // photo when min_i P(i) / mean < min_lowest (i = 1..n)
  double min_lowest = 0.0;       // rule "lowest": threshold on the lowest fitted count / mean count
  template <class V> void Visit(V& v) {
    v("slices", slices, "-", "number of depth slices n (Eq. 6)");
    v("margin", margin, "m", "bounding box grown by this on every side (pass-through filter)");
    v("min_points", min_points, "-", "fewer points in the box: no data");
    v("min_curvature", min_curvature, "1", "rule curvature: real when a2 / (points / n) is at least this");
    v("range", range, "-", "depth range split into slices: points (the crop's) or box (the bounding box's)");
    v("rule", rule, "-", "curvature (photo when a2 < 0) or lowest (photo when the fit is negative at a slice)");
    v("min_lowest", min_lowest, "1", "rule lowest: real when min_i P(i) / (points / n) is at least this");
  }
  std::string Check() const;
};

struct SliceJudgment {
  JudgeVerdict verdict = JudgeVerdict::kNoData;
  int points = 0;               // depth points inside the (grown) box
  double z_near = 0, z_far = 0; // m: the depth range sliced (the crop's or the box's, options.range)
  std::vector<int> counts;      // p_i, i = 1..n (counts[i - 1]), nearest slice first
  Vec3d coefficients = Vec3d::Zero();  // a0, a1, a2 of Eq. 7 (P(i) = a0 + a1 i + a2 i^2)
  double curvature = 0;         // a2 / (points / n): a2 relative to the mean count per slice
  double lowest = 0;            // min over i = 1..n of P(i) / (points / n)
  std::string reason;           // one sentence: why this verdict
};

// The paper's judgment (Sec. 3.3, Eq. 6-7) of the candidate `camera_from_object` of a model with
// axis-aligned bounds `model_bounds` (model frame, metres).
SliceJudgment JudgeBySlices(const ImageF& depth, const Intrinsics& intrinsics, const Pose& camera_from_object,
                            const Bounds& model_bounds, const SliceJudgeOptions& options = {});

// The same with the bounds of `mesh`'s vertices (metres, model frame; Error for an empty mesh).
SliceJudgment JudgeBySlices(const ImageF& depth, const Intrinsics& intrinsics, const Pose& camera_from_object,
                            const Mesh& mesh, const SliceJudgeOptions& options = {});

// Least-squares quadratic through (i, p_i), i = 1..n (Eq. 6): returns (a0, a1, a2) of Eq. 7.
// Needs n >= 3 (Error otherwise).
Vec3d FitSliceQuadratic(const std::vector<int>& counts);

struct AgreementJudgeOptions {
  // Tolerance per pixel: k_sigma * (sigma_offset + sigma_coeff * z^2) + pose_slack.
  // Defaults: the Kinova Gen3's RealSense D410 (render/sensor.h "kg3": sigma = 4.3e-3 z^2).
  double sigma_coeff = 4.3e-3;   // 1/m: axial noise sigma = offset + coeff * z^2
  double sigma_offset = 0.0;     // m: constant part of sigma
  double k_sigma = 3.0;          // -: tolerance in sigmas
  double pose_slack = 0.01;      // m: added to the tolerance for the candidate pose's own error
  int min_pixels = 30;           // fewer judged pixels with a measurement: no data
  // m: the outline's band of this width (at the object's distance, in pixels rim * fx / z) is not
  // judged: a pose error moves the outline, and there the camera sees past any model. The whole
  // silhouette is judged when its interior has fewer than min_pixels measured pixels.
  double rim = 0.005;
  double min_agree = 0.75;       // real needs agree / measured >= this
  double max_behind = 0.2;       // real needs behind / measured <= this (free-space violations)
  // Shape: photo when rendered relief >= min_relief and measured relief < flat_ratio * rendered
  // relief (relief: RMS distance to the least-squares plane of the best 80 % of the points).
  double min_relief = 0.002;     // m: rendered relief below this: the shape test says nothing
  double flat_ratio = 0.5;       // -: measured relief below this fraction of the rendered: flat
  template <class V> void Visit(V& v) {
    v("sigma_coeff", sigma_coeff, "1/m", "axial depth noise sigma = offset + coeff * z^2");
    v("sigma_offset", sigma_offset, "m", "constant part of the depth noise sigma");
    v("k_sigma", k_sigma, "-", "per-pixel tolerance in sigmas");
    v("pose_slack", pose_slack, "m", "added to the per-pixel tolerance for the pose's own error");
    v("min_pixels", min_pixels, "-", "fewer judged pixels with a measurement: no data");
    v("rim", rim, "m", "band inside the outline that is not judged (pose error moves the outline)");
    v("min_agree", min_agree, "1", "real needs this fraction of measured pixels agreeing");
    v("max_behind", max_behind, "1", "real needs at most this fraction seen behind the model surface");
    v("min_relief", min_relief, "m", "shape test only where the rendered surface has at least this relief");
    v("flat_ratio", flat_ratio, "1", "photo when the measured relief is below this fraction of the rendered");
  }
  std::string Check() const;
};

struct AgreementJudgment {
  JudgeVerdict verdict = JudgeVerdict::kNoData;
  int rendered = 0;   // pixels covered by the model at the pose
  int rim_px = 0;     // width of the outline band not judged, pixels
  int judged = 0;     // covered pixels inside that band
  int missing = 0;    // ... with no measurement
  int agree = 0;      // ... measured within the tolerance of the rendered depth
  int in_front = 0;   // ... measured nearer (occluder, or the card in front of the model)
  int behind = 0;     // ... measured farther: free space where the model's surface should be
  double agree_fraction = 0;   // agree / (judged - missing)
  double behind_fraction = 0;  // behind / (judged - missing)
  double rendered_relief = 0;  // m: relief of the rendered surface over the measured pixels
  double measured_relief = 0;  // m: relief of the measured points there
  std::string reason;
};

// Our judgment: the model's rendered depth at `camera_from_object` against the measured depth.
// `mesh`: triangles in metres, model frame (vertices behind the camera are clipped away whole:
// a candidate that reaches behind the camera gives no data).
AgreementJudgment JudgeByDepthAgreement(const ImageF& depth, const Intrinsics& intrinsics,
                                        const Pose& camera_from_object, const Mesh& mesh,
                                        const AgreementJudgeOptions& options = {});

// The rendered model depth the agreement judgment compares with: RenderMeshDepth in
// pickpose/geometry/zbuffer.h.

}  // namespace pickpose
