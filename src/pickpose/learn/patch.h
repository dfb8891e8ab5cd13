// pickpose/learn/patch.h: local image patches around surface points (plank paper Sec. 2, 5.1).
//
// The plank paper cuts 22 x 22 pixel patches around feature points and codes them with a
// convolutional autoencoder (autoencoder.h). A raw pixel crop changes with the distance, the
// tilt and the in-plane rotation of the surface, and the model's patches come from a board scan
// (an orthographic texture) while the scene's come from a perspective camera. pickpose therefore
// samples a patch on the surface's tangent plane, in metres ("tangent" mode): a size x size grid
// of `spacing` metres centred on the point, turned so that its first axis follows the dominant
// texture direction (the wood grain: the structure tensor's weak axis), with the contrast
// normalised over the cells that lie on the surface. Cells off the surface (a depth step, the
// end of a board, no measurement) are 0, so an edge looks the same in a scan and in a frame.
// A patch turned by 180 degrees (the grain direction's sign is unknown) is the same array
// reversed (FlipPatch); model points store the codes of both.
// "pixel" mode is the paper's raw crop (size x size pixels around the projected point, same
// contrast normalisation and depth masking), kept for comparison (docs/planks.md).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct PatchOptions {
  int size = 22;                   // cells per side (Table 1: 22 x 22)
  std::string mode = "tangent";    // "tangent" (metric, oriented) or "pixel" (raw crop)
  double spacing = 0.002;          // m: cell size on the tangent plane (44 mm footprint at 22)
  double depth_tolerance = 0.006;  // m: a cell whose surface is farther from the tangent plane is off
  bool orient = true;              // tangent: first axis along the dominant texture direction
  double min_on_fraction = 0.3;    // patches with fewer cells on the surface are invalid
  double contrast = 0.2;           // on-surface cells: 0.5 + contrast * (grey - mean) / std, in [0, 1]

  template <class V> void Visit(V& v) {
    v("size", size, "cells", "patch side (the autoencoder's input size)");
    v("mode", mode, "-", "tangent (metric grid on the tangent plane, oriented) or pixel (raw crop)");
    v("spacing", spacing, "m", "tangent mode: cell size on the surface");
    v("depth_tolerance", depth_tolerance, "m", "cells whose surface lies farther from the tangent plane are off (0)");
    v("orient", orient, "-", "tangent mode: turn the grid to the dominant texture direction");
    v("min_on_fraction", min_on_fraction, "1", "patches with fewer cells on the surface are invalid");
    v("contrast", contrast, "1", "contrast normalisation: 0.5 + contrast * (grey - mean) / std");
  }
  std::string Check() const;
  int cells() const { return size * size; }
};

// Grey level of the surface at a 3-D point (frame of the caller), or false when the point is
// off the surface (no measurement, a depth step, outside the texture).
using SurfaceLookup = std::function<bool(const Vec3f& point, float* grey)>;

// A tangent-plane patch at `point` with unit `normal`: size^2 values, row-major (row = second
// axis), written to `out` (resized). Returns false (and leaves `out` unspecified) when fewer
// than min_on_fraction of the cells are on the surface. `first_axis` seeds the grid's
// orientation (projected to the tangent plane; used as is when orient is false).
bool SampleTangentPatch(const SurfaceLookup& lookup, const Vec3f& point, const Vec3f& normal,
                        const Vec3f& first_axis, const PatchOptions& options, std::vector<float>* out);

// The patch turned by 180 degrees in its plane (the array reversed).
void FlipPatch(float* patch, int cells);

// Grey image in [0, 1] (Rec. 601 luma) of an RGB, RGBA or single-channel 8-bit image; NaN
// where an RGBA image's alpha is 0 (unknown colour).
ImageF GreyImage(const ImageU8& image);

// A scene frame for patch sampling: grey image and metric depth (0 or NaN = no measurement)
// of the same camera.
struct PatchFrame {
  const ImageF* grey = nullptr;
  const ImageF* depth = nullptr;
  const Intrinsics* intrinsics = nullptr;
};

// The patch of a scene point (camera frame, normal towards the camera) in `frame`, in the mode
// of `options`. False when the patch is invalid (off the image, too few cells on the surface).
bool SampleScenePatch(const PatchFrame& frame, const Vec3f& point, const Vec3f& normal, const PatchOptions& options,
                      std::vector<float>* out);

// Orthographic "scan" lookup of a textured mesh (metres, uvs and texture): a point is on the
// surface where it lies within `tolerance` of a triangle whose normal is within 10 degrees of
// `normal` (the faces coplanar with the patch's), and its grey level is the texture's there;
// texels of unknown colour (RGBA alpha 0, GreyImage's NaN) and their neighbours are off.
// Throws Error when the mesh has no texture.
SurfaceLookup TexturedMeshLookup(const Mesh& mesh, const ImageF& grey_texture, const Vec3f& normal, double tolerance);

}  // namespace pickpose
