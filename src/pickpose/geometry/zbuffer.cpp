#include "pickpose/geometry/zbuffer.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"

namespace pickpose {

ImageF RenderMeshDepth(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& K) {
  Require(K.Valid(), "render mesh depth: invalid intrinsics: ", K.Check());
  ImageF out(K.width, K.height, 1, 0.0f);
  const std::size_t nv = mesh.vertices.size();
  std::vector<Vec3d> cam(nv);
  std::vector<Vec2d> px(nv);
  for (std::size_t i = 0; i < nv; ++i) {
    cam[i] = camera_from_object * mesh.vertices[i].cast<double>();
    if (!(cam[i].z() > 1e-3)) return out;
    px[i] = K.Project(cam[i]);
  }
  for (const Vec3i& f : mesh.faces) {
    const Vec2d &a = px[f[0]], &b = px[f[1]], &c = px[f[2]];
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (std::abs(area) < 1e-12) continue;
    const double fu0 = std::min({a.x(), b.x(), c.x()}), fu1 = std::max({a.x(), b.x(), c.x()});
    const double fv0 = std::min({a.y(), b.y(), c.y()}), fv1 = std::max({a.y(), b.y(), c.y()});
    if (fu1 < 0 || fv1 < 0 || fu0 > K.width - 1 || fv0 > K.height - 1) continue;
    const int u0 = std::max(0, static_cast<int>(std::ceil(fu0)));
    const int u1 = std::min(K.width - 1, static_cast<int>(std::floor(fu1)));
    const int v0 = std::max(0, static_cast<int>(std::ceil(fv0)));
    const int v1 = std::min(K.height - 1, static_cast<int>(std::floor(fv1)));
    const double iza = 1.0 / cam[f[0]].z(), izb = 1.0 / cam[f[1]].z(), izc = 1.0 / cam[f[2]].z();
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        const Vec2d p(u, v);
        const double w0 = ((b - p).x() * (c - p).y() - (b - p).y() * (c - p).x()) / area;
        const double w1 = ((c - p).x() * (a - p).y() - (c - p).y() * (a - p).x()) / area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const auto z = static_cast<float>(1.0 / (w0 * iza + w1 * izb + w2 * izc));  // perspective-correct
        float& cell = out.At(u, v);
        if (cell == 0.0f || z < cell) cell = z;
      }
  }
  return out;
}

}  // namespace pickpose
