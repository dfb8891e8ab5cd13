// pickpose/ppf/interpretation.h: one explanation per measured surface, across objects.
//
// When several objects are detected in one frame (a BOP dataset, a cell with several part
// types), a small object's model often fits part of a larger object's surface (a glue stick on
// the body of the watering can, an ape on a face of the driller) and verifies well on its own:
// the detector scores each object alone. But each measured pixel shows one surface. A detection
// is dropped when most of the pixels it explains (measured depth within a tolerance of its
// visible model points) are also explained by a larger accepted explanation of another object.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/model.h"

namespace pickpose {

struct ObjectDetections {
  int obj_id = 0;
  std::shared_ptr<const PpfModel> model;  // its sampled points are projected
  std::vector<Detection> detections;      // as PpfDetector::Detect returns them
};

struct InterpretationOptions {
  double max_shared = 0.5;        // drop a detection when more than this fraction of its pixels ...
  double min_score = 0.6;         // ... is explained by a larger detection of another object with this score
  double depth_tolerance = 0.05;  // fraction of the model diameter: a pixel is explained within it
  int cell = 4;                   // pixels: explanations are compared on cells of cell x cell pixels
  bool require_more_likely = true;  // the larger detection must also rank at least as high (confidence)

  template <class V> void Visit(V& v) {
    v("max_shared", max_shared, "1", "a detection whose explained pixels are more than this fraction explained by a larger detection of another object is dropped");
    v("min_score", min_score, "1", "only detections with at least this score explain pixels away");
    v("depth_tolerance", depth_tolerance, "1", "a pixel is explained when its depth is within this fraction of the model diameter of a visible model point");
    v("cell", cell, "px", "explanations are compared on square cells of this many pixels");
    v("require_more_likely", require_more_likely, "-", "a detection is only explained away by one of another object that ranks at least as high (Detection::confidence)");
  }
  std::string Check() const;
};

// Cells (index v / cell * ceil(width / cell) + u / cell) explained by `model` at
// `camera_from_object`: each camera-facing sampled point covers the cells whose centre pixel
// falls in its projected square of the sample spacing and whose measured depth lies within
// depth_tolerance * diameter of the point's tangent plane. Sorted, unique.
std::vector<int> ExplainedCells(const PpfModel& model, const Pose& camera_from_object, const RgbdFrame& frame,
                                double depth_tolerance, int cell);

// Drops, from every object's list, the detections whose explained cells are more than
// max_shared covered by one detection of another object that has more explained cells, a
// score of at least min_score and (require_more_likely) at least the same confidence. Order within each list is kept. Returns how many were dropped.
// Throws Error for an invalid frame or options, or an entry without a model.
int ResolveSharedSurfaces(std::vector<ObjectDetections>& objects, const RgbdFrame& frame,
                          const InterpretationOptions& options = {});

}  // namespace pickpose
