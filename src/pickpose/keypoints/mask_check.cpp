#include "pickpose/keypoints/mask_check.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"

namespace pickpose {

std::string MaskCheckOptions::Check() const {
  if (!(min_overlap >= 0 && min_overlap < 1)) return "min_overlap must be in [0, 1) (the paper: 0.85)";
  return "";
}

ImageU8 RenderSilhouette(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& intrinsics) {
  const std::string camera = intrinsics.Check();
  Require(camera.empty(), "RenderSilhouette: invalid intrinsics: ", camera);
  const int nv = static_cast<int>(mesh.vertices.size());
  // Vertices in pixels; z <= 1 mm marks a vertex that cannot be projected.
  std::vector<Vec2d> px(nv);
  std::vector<char> front(nv);
  for (int i = 0; i < nv; ++i) {
    const Vec3d q = camera_from_object * mesh.vertices[i].cast<double>();
    front[i] = q.z() > 1e-3 && q.allFinite();
    if (front[i]) px[i] = intrinsics.Project(q);
  }
  ImageU8 mask(intrinsics.width, intrinsics.height, 1, 0);
  const double eps = 1e-9;  // edges are inclusive: triangles sharing an edge leave no crack
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const Vec3i& face = mesh.faces[f];
    Require((face.array() >= 0).all() && (face.array() < nv).all(), "RenderSilhouette: face ", f,
            " refers to a vertex outside 0..", nv - 1);
    if (!front[face[0]] || !front[face[1]] || !front[face[2]]) continue;
    Vec2d a = px[face[0]], b = px[face[1]], c = px[face[2]];
    double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (area == 0) continue;
    if (area < 0) std::swap(b, c), area = -area;  // both orientations: a silhouette has no back faces
    const int u0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int u1 = std::min(intrinsics.width - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int v0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int v1 = std::min(intrinsics.height - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
    const double tol = -eps * area;
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        // Edge functions (twice the signed areas of the sub-triangles), all >= 0 inside.
        const double w0 = (b.x() - a.x()) * (v - a.y()) - (b.y() - a.y()) * (u - a.x());
        const double w1 = (c.x() - b.x()) * (v - b.y()) - (c.y() - b.y()) * (u - b.x());
        const double w2 = (a.x() - c.x()) * (v - c.y()) - (a.y() - c.y()) * (u - c.x());
        if (w0 >= tol && w1 >= tol && w2 >= tol) mask.At(u, v) = 255;
      }
  }
  return mask;
}

MaskCheckResult CompareMasks(const ImageU8& segmented, const ImageU8& projected, const MaskCheckOptions& options) {
  RequireValid(options, "mask check options");
  Require(segmented.channels == 1 && projected.channels == 1, "mask check: masks must have 1 channel (segmented ",
          segmented.channels, ", projected ", projected.channels, ")");
  Require(segmented.width == projected.width && segmented.height == projected.height, "mask check: the segmented mask is ",
          segmented.width, " x ", segmented.height, " pixels but the projected mask ", projected.width, " x ", projected.height);
  MaskCheckResult r;
  for (std::size_t i = 0; i < segmented.data.size(); ++i) {
    const bool s = segmented.data[i] != 0, p = projected.data[i] != 0;
    r.segmented += s;
    r.projected += p;
    r.intersection += s && p;
  }
  Require(r.segmented > 0, "mask check: the segmented mask is empty (no pixel to compare)");
  r.overlap = static_cast<double>(r.intersection) / r.segmented;  // Eq. 5
  r.iou = static_cast<double>(r.intersection) / (r.segmented + r.projected - r.intersection);
  r.accepted = r.overlap > options.min_overlap;
  return r;
}

MaskCheckResult CheckMaskReprojection(const ImageU8& segmented, const Mesh& mesh, const Pose& camera_from_object,
                                      const Intrinsics& intrinsics, const MaskCheckOptions& options) {
  Require(segmented.width == intrinsics.width && segmented.height == intrinsics.height, "mask check: the segmented mask is ",
          segmented.width, " x ", segmented.height, " pixels but the intrinsics ", intrinsics.width, " x ", intrinsics.height);
  return CompareMasks(segmented, RenderSilhouette(mesh, camera_from_object, intrinsics), options);
}

}  // namespace pickpose
