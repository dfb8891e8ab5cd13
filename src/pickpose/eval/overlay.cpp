#include "pickpose/eval/overlay.h"

#include <algorithm>
#include <cmath>

namespace pickpose {
namespace {

void Put(ImageU8& image, int u, int v, const Rgb8& c) {
  if (!image.Contains(u, v)) return;
  for (int ch = 0; ch < 3 && ch < image.channels; ++ch) image.At(u, v, ch) = c[ch];
}

void Line(ImageU8& image, Vec2d a, Vec2d b, const Rgb8& c, int width) {
  const double length = (b - a).norm();
  if (!std::isfinite(length) || length > 1e5) return;  // a point near the camera plane: skip
  const int steps = std::max(1, static_cast<int>(std::ceil(length)));
  for (int s = 0; s <= steps; ++s) {
    const Vec2d p = a + (b - a) * (static_cast<double>(s) / steps);
    for (int dv = -(width / 2); dv <= width / 2; ++dv)
      for (int du = -(width / 2); du <= width / 2; ++du)
        Put(image, static_cast<int>(std::lround(p.x())) + du, static_cast<int>(std::lround(p.y())) + dv, c);
  }
}

bool Project(const Intrinsics& k, const Vec3d& p, Vec2d* uv) {
  if (!(p.z() > 1e-3)) return false;
  *uv = k.Project(p);
  return std::isfinite(uv->x()) && std::isfinite(uv->y());
}

}  // namespace

Rgb8 OverlayColor(int index) {
  static const Rgb8 palette[] = {Rgb8(0, 230, 118), Rgb8(255, 196, 0), Rgb8(255, 64, 129), Rgb8(41, 182, 246),
                                 Rgb8(179, 136, 255), Rgb8(255, 112, 67)};
  return palette[static_cast<std::size_t>(index) % (sizeof palette / sizeof palette[0])];
}

ImageU8 OverlayBase(const RgbdFrame& frame) {
  if (!frame.color.Empty()) return frame.color;
  const Intrinsics& k = frame.intrinsics;
  ImageU8 image(k.width, k.height, 3, 0);
  if (frame.depth.Empty()) return image;
  float near = 1e9f, far = 0;
  for (float z : frame.depth.data)
    if (z > 0 && std::isfinite(z)) near = std::min(near, z), far = std::max(far, z);
  const float span = std::max(far - near, 1e-3f);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const float z = frame.depth.At(u, v);
      if (!(z > 0) || !std::isfinite(z)) continue;
      const auto g = static_cast<std::uint8_t>(std::clamp(230.0f - 180.0f * (z - near) / span, 40.0f, 230.0f));
      for (int ch = 0; ch < 3; ++ch) image.At(u, v, ch) = g;
    }
  return image;
}

void DrawOverlay(ImageU8& image, const Intrinsics& k, const std::vector<OverlayItem>& items) {
  if (image.Empty()) return;
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(image.width) * image.height);
  for (std::size_t i = 0; i < items.size(); ++i) {
    const OverlayItem& item = items[i];
    // The silhouette: every projected sample marks a disc of the samples' spacing, then the
    // boundary of the union is drawn.
    std::fill(mask.begin(), mask.end(), 0);
    int u_min = image.width, u_max = -1, v_min = image.height, v_max = -1;
    if (item.model_points)
      for (const Vec3f& p : *item.model_points) {
        Vec2d uv;
        if (!Project(k, item.camera_from_object * p.cast<double>(), &uv)) continue;
        const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
        const double z = (item.camera_from_object * p.cast<double>()).z();
        const int r = std::clamp(static_cast<int>(std::lround(item.point_radius * k.fx / z)), 1, 24);
        for (int dv = -r; dv <= r; ++dv)
          for (int du = -r; du <= r; ++du) {
            if (du * du + dv * dv > r * r) continue;
            const int x = u + du, y = v + dv;
            if (x < 0 || y < 0 || x >= image.width || y >= image.height) continue;
            mask[static_cast<std::size_t>(y) * image.width + x] = 1;
            u_min = std::min(u_min, x), u_max = std::max(u_max, x), v_min = std::min(v_min, y), v_max = std::max(v_max, y);
          }
      }
    const Rgb8 color = OverlayColor(static_cast<int>(i));
    const auto inside = [&](int x, int y) {
      return x >= 0 && y >= 0 && x < image.width && y < image.height && mask[static_cast<std::size_t>(y) * image.width + x];
    };
    for (int y = v_min; y <= v_max; ++y)
      for (int x = u_min; x <= u_max; ++x)
        if (inside(x, y) && (!inside(x - 1, y) || !inside(x + 1, y) || !inside(x, y - 1) || !inside(x, y + 1))) {
          Put(image, x, y, color);
          Put(image, x + 1, y, color);
          Put(image, x, y + 1, color);
        }
    Vec2d o;
    if (Project(k, item.camera_from_object.translation(), &o)) {
      const Rgb8 axis_colors[3] = {Rgb8(244, 67, 54), Rgb8(76, 175, 80), Rgb8(33, 150, 243)};
      for (int a = 0; a < 3; ++a) {
        Vec2d e;
        const Vec3d end = item.camera_from_object * (Vec3d::Unit(a) * item.axis_length);
        if (Project(k, end, &e)) Line(image, o, e, axis_colors[a], 3);
      }
    }
    if (item.camera_from_tool) {
      Vec2d t, p;
      const bool tool = Project(k, item.camera_from_tool->translation(), &t);
      if (tool && item.camera_from_pregrasp && Project(k, item.camera_from_pregrasp->translation(), &p))
        Line(image, p, t, Rgb8(255, 255, 255), 2);
      if (tool)
        for (int r = 6; r <= 8; ++r)
          for (int s = 0; s < 64; ++s) {
            const double a = 2 * M_PI * s / 64;
            Put(image, static_cast<int>(std::lround(t.x() + r * std::cos(a))),
                static_cast<int>(std::lround(t.y() + r * std::sin(a))), Rgb8(255, 255, 255));
          }
    }
  }
}

}  // namespace pickpose
