// pickpose/geometry/zbuffer.h: the depth of a mesh at a pose, rasterised on the CPU.
//
// A z-buffer over the mesh's triangles (perspective-correct depth, pixel centres at integer
// coordinates as in OpenCV), for checks that compare a model with a measured depth image at a
// candidate pose (judge: real object vs photo; lpppf: the outline refinement's tests). The EGL
// renderer (render/) is the fast path for whole scenes; this one needs no GPU context.
#pragma once

#include "pickpose/core/types.h"

namespace pickpose {

// Depth (metres, z along the optical axis; 0 where the mesh does not cover) of `mesh` (metres)
// at `camera_from_object`; nearest surface wins. Empty (all 0) when a vertex is not in front of
// the camera. Throws Error for invalid intrinsics.
ImageF RenderMeshDepth(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& intrinsics);

}  // namespace pickpose
