// pickpose/lpppf/appearance.cpp: see appearance.h.
#include "pickpose/lpppf/appearance.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/learn/patch.h"

namespace pickpose {

std::string AppearanceOptions::Check() const {
  if (!(min_ncc >= -1 && min_ncc <= 1)) return "min_ncc must be in [-1, 1]";
  if (detections < 1) return "detections must be >= 1";
  if (!(sample_spacing > 0 && sample_spacing < 0.1)) return "sample_spacing must be in (0, 0.1) m";
  if (!(depth_tolerance > 0)) return "depth_tolerance must be positive";
  if (!(search_shift >= 0 && search_shift < 1)) return "search_shift must be in [0, 1) m";
  if (!(shift_step > 0)) return "shift_step must be positive";
  if (!(search_turn >= 0 && search_turn <= M_PI)) return "search_turn must be in [0, pi] rad";
  if (!(turn_step > 0)) return "turn_step must be positive";
  if (search_shift / shift_step > 50 || search_turn / turn_step > 50) return "search ranges over 50 steps either way";
  if (!(min_seen >= 0 && min_seen <= 1)) return "min_seen must be in [0, 1]";
  return "";
}

namespace {

// Bilinear value of a one-channel float image at (x, y) in pixels (centres at integers); NaN
// off the image or next to a NaN.
float Bilinear(const ImageF& image, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= image.width || y0 + 1 >= image.height) return std::nanf("");
  const float a = static_cast<float>(x - x0), b = static_cast<float>(y - y0);
  return (1 - a) * (1 - b) * image.At(x0, y0) + a * (1 - b) * image.At(x0 + 1, y0) + (1 - a) * b * image.At(x0, y0 + 1) +
         a * b * image.At(x0 + 1, y0 + 1);
}

}  // namespace

AppearanceModel MakeAppearanceModel(const Mesh& textured, double spacing) {
  Require(textured.HasTexture(), "appearance: the model has no texture");
  Require(std::isfinite(spacing) && spacing > 0, "appearance: sample spacing must be positive");
  const ImageF grey = GreyImage(textured.texture);
  AppearanceModel out;
  for (const Vec3i& f : textured.faces) {
    const Vec3f a = textured.vertices[f[0]], b = textured.vertices[f[1]], c = textured.vertices[f[2]];
    const Vec3f cross = (b - a).cross(c - a);
    if (cross.norm() < 1e-12f) continue;
    const Vec3f normal = cross.normalized();
    const Vec2f ta = textured.uvs[f[0]], tb = textured.uvs[f[1]], tc = textured.uvs[f[2]];
    // Rows about `spacing` apart parallel to the edge ab, towards c; points about `spacing`
    // apart along each row: a uniform density whatever the triangle's shape.
    const float base = (b - a).norm();
    const float height = cross.norm() / base;
    const int rows = std::max(1, static_cast<int>(std::ceil(height / spacing)));
    for (int j = 0; j < rows; ++j) {
      const float v = (j + 0.5f) / rows;  // barycentric weight of c
      const int count = std::max(1, static_cast<int>(std::ceil((1 - v) * base / spacing)));
      for (int i = 0; i < count; ++i) {
        const float u = (1 - v) * (i + 0.5f) / count;  // weight of b
        const Vec2f uv = ta + u * (tb - ta) + v * (tc - ta);
        const float g = Bilinear(grey, uv.x() * grey.width - 0.5, uv.y() * grey.height - 0.5);
        if (!std::isfinite(g)) continue;  // unknown colour (or the texture's border)
        out.points.push_back(a + u * (b - a) + v * (c - a));
        out.normals.push_back(normal);
        out.grey.push_back(g);
      }
    }
  }
  Require(!out.points.empty(), "appearance: no sample of the model has a known colour");
  return out;
}

double AppearanceNcc(const AppearanceModel& model, const Pose& camera_from_object, const ImageF& grey,
                     const ImageF& depth, const Intrinsics& k, double depth_tolerance, int* seen) {
  const Eigen::Matrix3f r = camera_from_object.linear().cast<float>();
  const Vec3f t = camera_from_object.translation().cast<float>();
  const float cos_max = std::cos(1.31f);  // 75 degrees
  const float tol = static_cast<float>(depth_tolerance);
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  int n = 0;
  for (std::size_t i = 0; i < model.points.size(); ++i) {
    const Vec3f p = r * model.points[i] + t;
    if (p.z() <= 0) continue;
    if ((r * model.normals[i]).dot(-p) < cos_max * p.norm()) continue;  // faces away or too oblique
    const double u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
    const int iu = static_cast<int>(std::lround(u)), iv = static_cast<int>(std::lround(v));
    if (!depth.Contains(iu, iv)) continue;
    const float z = depth.At(iu, iv);
    if (!(z > 0) || std::abs(z - p.z()) > tol) continue;  // not what the camera sees there
    const float b = Bilinear(grey, u, v);
    if (!std::isfinite(b)) continue;
    const double a = model.grey[i];
    sa += a, sb += b, saa += a * a, sbb += double(b) * b, sab += a * b;
    ++n;
  }
  if (seen) *seen = n;
  if (n < 50) return 0.0;
  const double va = n * saa - sa * sa, vb = n * sbb - sb * sb;
  if (!(va > 1e-12 && vb > 1e-12)) return 0.0;
  return (n * sab - sa * sb) / std::sqrt(va * vb);
}

AppearanceFit RefineAppearance(const AppearanceModel& model, const Pose& camera_from_object, const ImageF& grey,
                               const ImageF& depth, const Intrinsics& k, const AppearanceOptions& options) {
  const std::string why = options.Check();
  Require(why.empty(), "appearance options: ", why);
  Require(grey.width == k.width && grey.height == k.height && depth.width == k.width && depth.height == k.height,
          "appearance: the grey and depth images must be the camera's size");
  AppearanceFit fit;
  fit.camera_from_object = camera_from_object;
  int seen0 = 0;
  fit.initial = fit.ncc = AppearanceNcc(model, camera_from_object, grey, depth, k, options.depth_tolerance, &seen0);
  fit.seen = seen0;
  const int min_seen = std::max(50, static_cast<int>(std::ceil(options.min_seen * seen0)));
  const auto candidate = [&](double dx, double dy, double turn) {
    Pose p = camera_from_object;
    p.translate(Vec3d(dx, dy, 0));
    p.rotate(Eigen::AngleAxisd(turn, Vec3d::UnitZ()));
    return p;
  };
  double best_x = 0, best_y = 0, best_turn = 0;
  // Coarse grid over the whole range, then a grid a quarter as fine around the best.
  for (int stage = 0; stage < 2; ++stage) {
    const double shift_step = stage == 0 ? options.shift_step : options.shift_step / 4;
    const double turn_step = stage == 0 ? options.turn_step : options.turn_step / 4;
    const int ns = stage == 0 ? static_cast<int>(std::floor(options.search_shift / shift_step + 1e-9)) : 4;
    const int nt = stage == 0 ? static_cast<int>(std::floor(options.search_turn / turn_step + 1e-9)) : 4;
    const double cx = best_x, cy = best_y, ct = best_turn;
    for (int ix = -ns; ix <= ns; ++ix)
      for (int iy = -ns; iy <= ns; ++iy)
        for (int it = -nt; it <= nt; ++it) {
          if (stage == 1 && ix == 0 && iy == 0 && it == 0) continue;
          const double x = cx + ix * shift_step, y = cy + iy * shift_step, turn = ct + it * turn_step;
          if (std::abs(x) > options.search_shift + 1e-9 || std::abs(y) > options.search_shift + 1e-9 ||
              std::abs(turn) > options.search_turn + 1e-9)
            continue;
          const Pose p = candidate(x, y, turn);
          int seen = 0;
          const double ncc = AppearanceNcc(model, p, grey, depth, k, options.depth_tolerance, &seen);
          if (seen >= min_seen && ncc > fit.ncc) {
            fit.ncc = ncc;
            fit.seen = seen;
            fit.camera_from_object = p;
            best_x = x, best_y = y, best_turn = turn;
          }
        }
  }
  return fit;
}

}  // namespace pickpose
