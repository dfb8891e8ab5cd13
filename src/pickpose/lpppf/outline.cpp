// pickpose/lpppf/outline.cpp: outline refinement against the measured depth (outline.h).
#include "pickpose/lpppf/outline.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"

namespace pickpose {
namespace {

// A z-buffer over a pixel window of the image.
struct Window {
  int u0 = 0, v0 = 0, w = 0, h = 0;
  std::vector<float> z;  // 0: not covered
  float At(int u, int v) const { return z[static_cast<std::size_t>(v - v0) * w + (u - u0)]; }
};

// Renders the mesh into a window around its projection, grown by `margin` pixels. Empty window
// when a vertex lies behind the camera or nothing projects into the image.
Window Render(const Mesh& mesh, const Pose& camera_from_object, const Intrinsics& K, int margin) {
  Window win;
  std::vector<Vec3d> cam(mesh.vertices.size());
  std::vector<Vec2d> px(mesh.vertices.size());
  double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
  for (std::size_t i = 0; i < cam.size(); ++i) {
    cam[i] = camera_from_object * mesh.vertices[i].cast<double>();
    if (!(cam[i].z() > 1e-3)) return win;
    px[i] = K.Project(cam[i]);
    umin = std::min(umin, px[i].x()); umax = std::max(umax, px[i].x());
    vmin = std::min(vmin, px[i].y()); vmax = std::max(vmax, px[i].y());
  }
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
    if (std::abs(area) < 1e-9) continue;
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

struct Agreement {
  double value = -1e9;
  int rendered = 0;
  double residual = 1e9;  // mean |measured - rendered| depth over the agreeing pixels, metres
};

Agreement Score(const Mesh& mesh, const Pose& pose, const ImageF& depth, const Intrinsics& K,
                const OutlineRefineOptions& o) {
  Agreement out;
  const Window win = Render(mesh, pose, K, o.band);
  if (win.z.empty()) return out;
  const float tol = static_cast<float>(o.depth_tolerance);
  int agree = 0, free_space = 0, continuing = 0, rendered = 0;
  double residual = 0;
  thread_local std::vector<std::uint8_t> visited;
  visited.assign(win.z.size(), 0);
  for (int y = 0; y < win.h; ++y)
    for (int x = 0; x < win.w; ++x) {
      const float zr = win.z[static_cast<std::size_t>(y) * win.w + x];
      if (zr <= 0) continue;
      ++rendered;
      const int u = win.u0 + x, v = win.v0 + y;
      const float zm = depth.At(u, v);
      if (zm > 0) {
        if (std::abs(zm - zr) < tol) {
          ++agree;
          residual += std::abs(zm - zr);
        } else if (zm > zr + tol) {
          ++free_space;  // the camera sees past the model
        }
      }
      // An outline pixel: do the measured pixels just outside continue its surface?
      const bool edge = x == 0 || y == 0 || x == win.w - 1 || y == win.h - 1 ||
                        win.z[static_cast<std::size_t>(y) * win.w + x - 1] <= 0 ||
                        win.z[static_cast<std::size_t>(y) * win.w + x + 1] <= 0 ||
                        win.z[static_cast<std::size_t>(y - 1) * win.w + x] <= 0 ||
                        win.z[static_cast<std::size_t>(y + 1) * win.w + x] <= 0;
      if (!edge) continue;
      for (int dy = -o.band; dy <= o.band; ++dy)
        for (int dx = -o.band; dx <= o.band; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= win.w || yy >= win.h) continue;
          const std::size_t idx = static_cast<std::size_t>(yy) * win.w + xx;
          if (win.z[idx] > 0 || visited[idx]) continue;
          visited[idx] = 1;
          const float zo = depth.At(win.u0 + xx, win.v0 + yy);
          if (zo > 0 && std::abs(zo - zr) < tol) ++continuing;
        }
    }
  if (rendered == 0) return out;
  out.rendered = rendered;
  out.value = static_cast<double>(agree - free_space - continuing) / rendered;
  out.residual = agree > 0 ? residual / agree : 1e9;
  return out;
}

Pose Shifted(const Pose& camera_from_object, double dx, double dy, double turn, double roll = 0) {
  Pose object_delta = Pose::Identity();
  object_delta.linear() = (Eigen::AngleAxisd(turn, Vec3d::UnitZ()) * Eigen::AngleAxisd(roll, Vec3d::UnitX())).toRotationMatrix();
  object_delta.translation() = Vec3d(dx, dy, 0);
  return camera_from_object * object_delta;
}

}  // namespace

std::string OutlineRefineOptions::Check() const {
  if (detections < 0) return "detections must be >= 0";
  if (!(search_x >= 0 && search_y >= 0 && search_x < 1 && search_y < 1)) return "search_x and search_y must be in [0, 1) m";
  if (!(coarse_step > 0 && fine_step > 0 && fine_step <= coarse_step)) return "steps must be positive, fine_step <= coarse_step";
  if ((search_x / coarse_step + 1) * (search_y / coarse_step + 1) > 1e5) return "the coarse grid is too large (search / coarse_step)";
  if (!(search_turn >= 0 && search_turn < 0.5)) return "search_turn must be in [0, 0.5) rad";
  if (!(turn_step > 0)) return "turn_step must be positive";
  if (!(depth_tolerance > 0 && depth_tolerance < 0.5)) return "depth_tolerance must be in (0, 0.5) m";
  if (band < 1 || band > 20) return "band must be in [1, 20] pixels";
  if (!(plateau >= 0 && plateau < 1)) return "plateau must be in [0, 1)";
  if (!(search_roll >= 0 && search_roll < 0.5 && roll_step > 0)) return "search_roll must be in [0, 0.5) rad and roll_step positive";
  return "";
}

OutlineFit RefineOutline(const Mesh& mesh, const Pose& camera_from_object, const ImageF& depth,
                         const Intrinsics& intrinsics, const OutlineRefineOptions& options) {
  RequireValid(options, "outline refinement options");
  Require(intrinsics.Valid(), "outline refinement: invalid intrinsics: ", intrinsics.Check());
  Require(depth.width == intrinsics.width && depth.height == intrinsics.height, "outline refinement: depth ",
          depth.width, " x ", depth.height, " does not match the intrinsics' ", intrinsics.width, " x ", intrinsics.height);
  OutlineFit fit;
  fit.camera_from_object = camera_from_object;
  const Agreement start = Score(mesh, camera_from_object, depth, intrinsics, options);
  if (start.rendered == 0) return fit;
  fit.initial = start.value;
  Agreement best = start;
  double bx = 0, by = 0, bt = 0;
  const int nx = static_cast<int>(std::floor(options.search_x / options.coarse_step + 1e-9));
  const int ny = static_cast<int>(std::floor(options.search_y / options.coarse_step + 1e-9));
  for (int i = -nx; i <= nx; ++i)
    for (int j = -ny; j <= ny; ++j) {
      const double dx = i * options.coarse_step, dy = j * options.coarse_step;
      const Agreement a = Score(mesh, Shifted(camera_from_object, dx, dy, 0), depth, intrinsics, options);
      if (a.value > best.value) { best = a; bx = dx; by = dy; }
    }
  const int nf = static_cast<int>(std::ceil(options.coarse_step / options.fine_step - 1e-9));
  const int nt = static_cast<int>(std::floor(options.search_turn / options.turn_step + 1e-9));
  // Fine: shifts around the coarse best, then turns there, then shifts once more.
  const auto shifts = [&](double turn) {
    const double cx = bx, cy = by;
    for (int i = -nf; i <= nf; ++i)
      for (int j = -nf; j <= nf; ++j) {
        const double dx = cx + i * options.fine_step, dy = cy + j * options.fine_step;
        const Agreement a = Score(mesh, Shifted(camera_from_object, dx, dy, turn), depth, intrinsics, options);
        if (a.value > best.value) { best = a; bx = dx; by = dy; bt = turn; }
      }
  };
  shifts(0.0);
  for (int t = -nt; t <= nt; ++t) {
    if (t == 0) continue;
    const double turn = t * options.turn_step;
    const Agreement a = Score(mesh, Shifted(camera_from_object, bx, by, turn), depth, intrinsics, options);
    if (a.value > best.value) { best = a; bt = turn; }
  }
  shifts(bt);
  // A board a few millimetres shorter or narrower than the model (size jitter) fits equally
  // well over a plateau of shifts: take the plateau's centre, not its first cell.
  {
    const double cx = bx, cy = by;
    double sx = 0, sy = 0;
    int count = 0;
    for (int i = -nf; i <= nf; ++i)
      for (int j = -nf; j <= nf; ++j) {
        const double dx = cx + i * options.fine_step, dy = cy + j * options.fine_step;
        const Agreement a = Score(mesh, Shifted(camera_from_object, dx, dy, bt), depth, intrinsics, options);
        if (a.value >= best.value - options.plateau) { sx += dx; sy += dy; ++count; }
      }
    if (count > 0) {
      bx = sx / count;
      by = sy / count;
      best = Score(mesh, Shifted(camera_from_object, bx, by, bt), depth, intrinsics, options);
    }
  }
  // Roll about the long axis: the agreement's tolerance cannot sense it; the depth residual of
  // the agreeing pixels can. Among rolls that agree about as well, the smallest residual.
  double br = 0;
  if (options.search_roll > 0) {
    const int nr = static_cast<int>(std::floor(options.search_roll / options.roll_step + 1e-9));
    Agreement best_roll = best;
    for (int r = -nr; r <= nr; ++r) {
      if (r == 0) continue;
      const double roll = r * options.roll_step;
      const Agreement a = Score(mesh, Shifted(camera_from_object, bx, by, bt, roll), depth, intrinsics, options);
      if (a.value >= best.value - options.plateau && a.residual < best_roll.residual) { best_roll = a; br = roll; }
    }
    best = best_roll;
  }
  fit.camera_from_object = Shifted(camera_from_object, bx, by, bt, br);
  fit.agreement = best.value;
  fit.rendered = best.rendered;
  return fit;
}

}  // namespace pickpose
