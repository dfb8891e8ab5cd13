// pickpose/geometry/zbuffer.h: the depth of a mesh at a pose, rasterised on the CPU.
//
// A z-buffer over the mesh's triangles (perspective-correct depth, pixel centres at integer
// coordinates as in OpenCV), for checks that compare a model with a measured depth image at a
// candidate pose (judge: real object vs photo; lpppf: the outline refinement, which renders
// many nearby poses into a small window). The EGL renderer (render/) is the fast path for whole
// scenes; this one needs no GPU context.
#pragma once

#include <cstddef>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

// Depths of a pixel window [u0, u0 + w) x [v0, v0 + h) of the image; 0 = not covered.
struct DepthWindow {
  int u0 = 0, v0 = 0, w = 0, h = 0;
  std::vector<float> z;  // row-major, w * h
  bool Empty() const { return z.empty(); }
  float At(int u, int v) const { return z[static_cast<std::size_t>(v - v0) * w + (u - u0)]; }
};

// The mesh's depth in the window around its projection grown by `margin` pixels and clipped to
// the image; nearest surface wins. Empty when a vertex lies within 1 mm of the camera plane or
// behind it, or when nothing projects into the image. The intrinsics must be valid.
// `cull_back_faces`: skip the faces turned away from the camera (faces counter-clockwise seen
// from outside); the same depths for a closed mesh, in about half the time.
DepthWindow RenderMeshDepthWindow(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& intrinsics,
                                  int margin = 0, bool cull_back_faces = false);

// Depth (metres, z along the optical axis; 0 where the mesh does not cover) of `mesh` (metres)
// at `camera_from_object` over the whole image: RenderMeshDepthWindow pasted into an image of
// zeros. Throws Error for invalid intrinsics.
ImageF RenderMeshDepth(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& intrinsics);

}  // namespace pickpose
