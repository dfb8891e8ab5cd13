// pickpose/keypoints/mask_check.h: the mask reprojection check of a pose (seed 001 Sec. 3.2,
// Eq. 5).
//
// A pose T = camera_from_object is accepted when the model projected with it covers enough of
// the segmented mask M_S:
//   |M_S intersect M_P| / |M_S| > sigma,   M_P = {pi(T p) | p in O}                  (Eq. 5)
// The paper projects a dense point sample O of the model; here M_P is the limit of that sample,
// the solid silhouette: every pixel whose centre lies inside a projected mesh triangle (no
// z-buffer is needed for a silhouette, and no gaps open between samples). Triangles with a vertex
// at or behind the camera plane (z <= 1 mm) are skipped (no clipping).
#pragma once

#include <string>

#include "pickpose/core/types.h"

namespace pickpose {

struct MaskCheckOptions {
  double min_overlap = 0.85;  // sigma of Eq. 5: accepted when |M_S n M_P| / |M_S| exceeds it (the paper: 0.85)

  template <class V> void Visit(V& v) {
    v("min_overlap", min_overlap, "1", "a pose is accepted when more than this fraction of the segmented mask is covered by the projected model (Eq. 5 sigma)");
  }
  std::string Check() const;
};

struct MaskCheckResult {
  double overlap = 0;    // |M_S n M_P| / |M_S| (Eq. 5)
  double iou = 0;        // |M_S n M_P| / |M_S u M_P| (reported, not used by the verdict)
  int segmented = 0;     // |M_S|, pixels
  int projected = 0;     // |M_P|, pixels
  int intersection = 0;  // |M_S n M_P|, pixels
  bool accepted = false; // overlap > min_overlap
};

// The solid silhouette M_P of `mesh` (metres) at camera_from_object: 255 where a pixel centre is
// inside a projected triangle, else 0; 1 channel, the intrinsics' size. Throws Error for invalid
// intrinsics or a face index outside the mesh's vertices.
ImageU8 RenderSilhouette(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& intrinsics);

// Eq. 5 between two masks of the same size (non-zero = set). Throws Error for sizes that differ,
// more than one channel, an empty segmented mask, or invalid options.
MaskCheckResult CompareMasks(const ImageU8& segmented, const ImageU8& projected, const MaskCheckOptions& options = {});

// Eq. 5 for a pose: CompareMasks(segmented, RenderSilhouette(mesh, camera_from_object, intrinsics)).
// The segmented mask must have the intrinsics' size.
MaskCheckResult CheckMaskReprojection(const ImageU8& segmented, const Mesh& mesh, const Pose& camera_from_object,
                                      const Intrinsics& intrinsics, const MaskCheckOptions& options = {});

}  // namespace pickpose
