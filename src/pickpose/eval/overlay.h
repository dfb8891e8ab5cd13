// pickpose/eval/overlay.h: detections drawn on a frame (the server viewer's picture, `detect --overlay`).
#pragma once

#include <optional>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct OverlayItem {
  const std::vector<Vec3f>* model_points = nullptr;  // object frame, metres (e.g. a PPF model's samples)
  Pose camera_from_object = Pose::Identity();
  double point_radius = 0.003;                        // m: each point covers a disc this wide (about the spacing)
  double axis_length = 0.05;                          // m
  std::optional<Pose> camera_from_tool;               // a grasp: the tool frame (z = approach)
  std::optional<Pose> camera_from_pregrasp;
};

// The frame's colour image, or its depth shaded grey when it has none.
ImageU8 OverlayBase(const RgbdFrame& frame);
// Per item: the projected model's outline (the silhouette of its points, 2 px), its axes (x red,
// y green, z blue) and, with a grasp, the tool point with its approach from the pre-grasp.
// Item i gets OverlayColor(i) for its outline.
void DrawOverlay(ImageU8& image, const Intrinsics& intrinsics, const std::vector<OverlayItem>& items);
Rgb8 OverlayColor(int index);

}  // namespace pickpose
