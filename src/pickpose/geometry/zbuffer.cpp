#include "pickpose/geometry/zbuffer.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"

namespace pickpose {

DepthWindow RenderMeshDepthWindow(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& K, int margin,
                                  bool cull_back_faces) {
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
    // A closed mesh's faces turned away from the camera are hidden by its front faces.
    if (cull_back_faces && (cam[f[1]] - cam[f[0]]).cross(cam[f[2]] - cam[f[0]]).dot(cam[f[0]]) >= 0) continue;
    const Vec2d &a = px[f[0]], &b = px[f[1]], &c = px[f[2]];
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (std::abs(area) < 1e-12) continue;
    const int bu0 = std::max(u0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int bu1 = std::min(u1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int bv0 = std::max(v0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int bv1 = std::min(v1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
    const double iza = 1.0 / cam[f[0]].z(), izb = 1.0 / cam[f[1]].z(), izc = 1.0 / cam[f[2]].z();
    // Edge functions along a row are linear in u: each row's pixels inside the triangle lie in
    // an interval, found per edge and widened by a pixel; the exact test below decides at the
    // borders, so the coverage is the one of testing every pixel of the bounding box.
    const Vec2d* const corners[3][2] = {{&b, &c}, {&c, &a}, {&a, &b}};
    for (int v = bv0; v <= bv1; ++v) {
      double lo = bu0, hi = bu1;
      for (const auto& edge : corners) {
        const Vec2d &p0 = *edge[0], &p1 = *edge[1];
        // cross(p0 - p, p1 - p) at p = (u, v): k + slope * u, with the sign of `area` inside.
        const double slope = p0.y() - p1.y();
        const double k = p0.x() * (p1.y() - v) - (p0.y() - v) * p1.x();
        const double s = area > 0 ? 1.0 : -1.0;
        if (std::abs(slope) < 1e-12) continue;  // a (nearly) horizontal edge: the exact test decides
        const double root = -k / slope;
        if (s * slope > 0) lo = std::max(lo, std::floor(root) - 1);  // inside for u >= root
        else hi = std::min(hi, std::ceil(root) + 1);                 // inside for u <= root
      }
      if (lo > hi) continue;
      for (int u = static_cast<int>(lo); u <= static_cast<int>(hi); ++u) {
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
