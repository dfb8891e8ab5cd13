// pickpose/lpppf/capture_scan.h: a model's texture taken from one real RGB-D capture (the
// "scan on intake" of a cell that has no board scanner).
//
// LPPPF's model codes come from the model's texture (plank paper Sec. 5.1: a scan of the board).
// Boxes on a pallet, or boards at a cell without a scanner, have a mesh but no texture. Here a
// person teaches one instance in one capture by clicking the four image corners of its top
// face; its pose follows from the depth (PoseFromTopFaceCorners), and the texture is painted
// from the capture's colour where the measured depth shows the model's surface
// (TextureFromCapture). The textured model is then an ordinary LPPPF model for
// `detect --method lpppf` on other captures.
#pragma once

#include <array>
#include <string>

#include "pickpose/core/types.h"

namespace pickpose {

struct CaptureTextureOptions {
  int texture_size = 1024;          // texels per side of the painted texture
  double depth_tolerance = 0.010;   // m: a texel is seen where the measured depth is this close to it
  double max_view_angle = 1.31;     // rad (75 degrees): faces seen more obliquely are not painted

  template <class V> void Visit(V& v) {
    v("texture_size", texture_size, "texels", "side of the painted texture (square)");
    v("depth_tolerance", depth_tolerance, "m", "a texel is seen where the measured depth is this close to its surface point");
    v("max_view_angle", max_view_angle, "rad", "faces seen more obliquely than this are not painted");
  }
  std::string Check() const;
};

struct CaptureTexture {
  Mesh mesh;               // the input mesh with its texture painted: RGBA, alpha 0 where not seen
  int texels_on_mesh = 0;  // texels inside some triangle of the uv layout
  int texels_seen = 0;     // of those, painted from the capture; the rest get the seen texels' mean colour
};

// Paints `mesh`'s texture (its uvs, in [0, 1]) from `frame`, in which the object stands at
// `camera_from_object`: each texel's surface point is projected into the colour image and
// takes its colour (bilinear) where the face looks at the camera within max_view_angle and the
// measured depth there lies within depth_tolerance of the point (so that neighbours, occluders
// and holes paint nothing). Texels not seen keep alpha 0 (unknown colour: their patches are off
// the surface, so the faces the capture missed carry no codes) and the seen texels' mean colour
// (for viewers that ignore alpha). Throws Error when the mesh has no uvs, the frame has no colour or
// depth, the options are invalid, or no texel is seen (a wrong pose or scale).
CaptureTexture TextureFromCapture(const Mesh& mesh, const Pose& camera_from_object, const RgbdFrame& frame,
                                  const CaptureTextureOptions& options = {});

struct TaughtPose {
  Pose camera_from_object = Pose::Identity();
  Vec2d measured_size = Vec2d::Zero();  // m: the top face's mean edge lengths from the corners (long, short)
  Vec2d model_size = Vec2d::Zero();     // m: the model's two longest bounding-box sides
  double plane_rms = 0;                 // m: depth points inside the face about their fitted plane
  int plane_points = 0;
};

// The pose of a box-like model lying on its largest face, from the image corners (pixels, in
// order around the face, either direction) of its top face in `frame`: the depth inside the
// corners gives the face's plane (least squares, twice trimmed at 3 sigma), the corners' rays
// meet it in 3-D, the longer pair of edges gives the model's longest bounding-box axis and the
// plane's normal (towards the camera) its shortest. The sign of the long axis is the corners'
// (a box is symmetric under that turn). Throws Error naming the problem when a corner lies
// outside the image, the face has under 50 depth points, the corners do not form a convex
// quadrilateral, or the measured sides differ from the model's by more than 30 %.
TaughtPose PoseFromTopFaceCorners(const Mesh& mesh, const RgbdFrame& frame, const std::array<Vec2d, 4>& corners);

}  // namespace pickpose
