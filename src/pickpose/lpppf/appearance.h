// pickpose/lpppf/appearance.h: appearance check and in-plane refinement of a detection against
// the colour image, for models whose texture is the instances' own print.
//
// Depth cannot place a box inside a flush layer of boxes, nor tell a small box from the top of
// a larger one: seen from above, both are the same plane. The print can. When the model's
// texture is what every instance carries (one SKU of boxes, taught from a capture with
// capture_scan.h; a plank library where each board is its own model), the grey levels of the
// model's textured surface, projected with a pose, must correlate with the image there. The
// score is the normalised cross-correlation (NCC, so lighting's gain and offset do not matter)
// over the model samples that face the camera and whose measured depth shows them (within
// depth_tolerance). RefineAppearance searches shifts along the object's x and y axes and turns
// about its z axis (coarse grid, then a finer one around the best) for the highest NCC.
//
// The plank paper's default model is a board the pile never uses (its codes are a board's, not
// the instance's), so this check is off by default; `lpppf_appearance.enabled` turns it on.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct AppearanceOptions {
  bool enabled = false;            // on: detections are checked, refined and ranked by their appearance
  double min_ncc = 0.3;            // detections whose NCC stays lower are dropped
  int detections = 10;             // the best detections checked (the rest are dropped when enabled)
  double sample_spacing = 0.003;   // m: model samples on its textured faces
  double depth_tolerance = 0.010;  // m: a sample is seen where the measured depth is this close
  double search_shift = 0.030;     // m: shifts along the object's x and y, +-
  double shift_step = 0.006;       // m: coarse step (the fine stage takes a quarter around the best)
  double search_turn = 0.35;       // rad: turns about the object's z, +- (20 degrees)
  double turn_step = 0.07;         // rad: coarse step (4 degrees)
  double min_seen = 0.5;           // poses seeing fewer samples than this fraction of the input pose's are not considered

  template <class V> void Visit(V& v) {
    v("enabled", enabled, "-", "check, refine and rank detections by the model texture's agreement with the image (models textured with the instances' print)");
    v("min_ncc", min_ncc, "1", "detections whose normalised cross-correlation with the image stays lower are dropped");
    v("detections", detections, "count", "the best detections checked");
    v("sample_spacing", sample_spacing, "m", "spacing of the model samples on its textured faces");
    v("depth_tolerance", depth_tolerance, "m", "a sample is seen where the measured depth is this close to it");
    v("search_shift", search_shift, "m", "shifts along the object's x and y axes searched, +-");
    v("shift_step", shift_step, "m", "coarse shift step (the fine stage: a quarter of it)");
    v("search_turn", search_turn, "rad", "turns about the object's z axis searched, +-");
    v("turn_step", turn_step, "rad", "coarse turn step (the fine stage: a quarter of it)");
    v("min_seen", min_seen, "1", "poses that see fewer samples than this fraction of the input pose's are skipped");
  }
  std::string Check() const;
};

// Grey samples of a textured model's surface (object frame, metres): the texels of unknown
// colour (RGBA alpha 0) are left out.
struct AppearanceModel {
  std::vector<Vec3f> points;
  std::vector<Vec3f> normals;  // outward, unit
  std::vector<float> grey;     // [0, 1]
};
// Throws Error when the mesh has no texture, the spacing is not positive, or no sample has a
// known colour.
AppearanceModel MakeAppearanceModel(const Mesh& textured, double spacing);

struct AppearanceFit {
  Pose camera_from_object = Pose::Identity();
  double ncc = 0;      // at the returned pose (0 when fewer than 50 samples are seen)
  double initial = 0;  // at the input pose
  int seen = 0;        // samples seen at the returned pose
};

// NCC of the model at `camera_from_object` with `grey` (the frame's grey image, GreyImage), over
// the samples seen in `depth`; `seen` gets their number. 0 when fewer than 50 are seen.
double AppearanceNcc(const AppearanceModel& model, const Pose& camera_from_object, const ImageF& grey,
                     const ImageF& depth, const Intrinsics& intrinsics, double depth_tolerance, int* seen = nullptr);

// The highest-NCC pose among in-plane shifts and turns of `camera_from_object` (see above).
// Throws Error for invalid options or images that do not match the intrinsics.
AppearanceFit RefineAppearance(const AppearanceModel& model, const Pose& camera_from_object, const ImageF& grey,
                               const ImageF& depth, const Intrinsics& intrinsics, const AppearanceOptions& options);

}  // namespace pickpose
