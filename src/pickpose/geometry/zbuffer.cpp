#include "pickpose/geometry/zbuffer.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"

namespace pickpose {

DepthWindow RenderMeshDepthWindow(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& K, int margin) {
  DepthWindow win;
  const std::size_t nv = mesh.vertices.size();
  std::vector<Vec3d> cam(nv);
  std::vector<Vec2d> px(nv);
  double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
  for (std::size_t i = 0; i < nv; ++i) {
    cam[i] = camera_from_object * mesh.vertices[i].cast<double>();
    if (!(cam[i].z() > 1e-3)) return win;
    px[i] = K.Project(cam[i]);
    umin = std::min(umin, px[i].x()); umax = std::max(umax, px[i].x());
    vmin = std::min(vmin, px[i].y()); vmax = std::max(vmax, px[i].y());
  }
  if (nv == 0) return win;
  const int u0 = std::max(0, static_cast<int>(std::floor(umin)) - margin);
  const int v0 = std::max(0, static_cast<int>(std::floor(vmin)) - margin);
  const int u1 = std::min(K.width - 1, static_cast<int>(std::ceil(umax)) + margin);
  const int v1 = std::min(K.height - 1, static_cast<int>(std::ceil(vmax)) + margin);
  if (u1 < u0 || v1 < v0) return win;
  win.u0 = u0; win.v0 = v0; win.w = u1 - u0 + 1; win.h = v1 - v0 + 1;
  win.z.assign(static_cast<std::size_t>(win.w) * win.h, 0.0f);
  for (const Vec3i& f : mesh.faces) {
    const Vec2d &a = px[f[0]], &b = px[f[1]], &c = px[f[2]];
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (std::abs(area) < 1e-12) continue;
    const int bu0 = std::max(u0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int bu1 = std::min(u1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int bv0 = std::max(v0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int bv1 = std::min(v1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
    const double iza = 1.0 / cam[f[0]].z(), izb = 1.0 / cam[f[1]].z(), izc = 1.0 / cam[f[2]].z();
    for (int v = bv0; v <= bv1; ++v)
      for (int u = bu0; u <= bu1; ++u) {
        const Vec2d p(u, v);
        const double w0 = ((b - p).x() * (c - p).y() - (b - p).y() * (c - p).x()) / area;
        const double w1 = ((c - p).x() * (a - p).y() - (c - p).y() * (a - p).x()) / area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const auto z = static_cast<float>(1.0 / (w0 * iza + w1 * izb + w2 * izc));  // perspective-correct
        float& cell = win.z[static_cast<std::size_t>(v - v0) * win.w + (u - u0)];
        if (cell == 0.0f || z < cell) cell = z;
      }
  }
  return win;
}

ImageF RenderMeshDepth(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& K) {
  Require(K.Valid(), "render mesh depth: invalid intrinsics: ", K.Check());
  ImageF out(K.width, K.height, 1, 0.0f);
  const DepthWindow win = RenderMeshDepthWindow(mesh, camera_from_object, K, 0);
  for (int v = 0; v < win.h; ++v)
    for (int u = 0; u < win.w; ++u) out.At(win.u0 + u, win.v0 + v) = win.z[static_cast<std::size_t>(v) * win.w + u];
  return out;
}

}  // namespace pickpose
