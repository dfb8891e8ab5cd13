// pickpose/learn/patch.cpp: tangent-plane and pixel patches (patch.h).
#include "pickpose/learn/patch.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"

namespace pickpose {
namespace {

constexpr float kOff = -1.0f;  // marker of a cell off the surface before normalisation

// Any unit vector perpendicular to n, near `hint` where possible.
Vec3f TangentAxis(const Vec3f& n, const Vec3f& hint) {
  Vec3f u = hint - hint.dot(n) * n;
  if (u.squaredNorm() < 1e-8f) {
    const Vec3f other = std::abs(n.x()) < 0.9f ? Vec3f::UnitX() : Vec3f::UnitY();
    u = other - other.dot(n) * n;
  }
  return u.normalized();
}

// Grey values of the grid (kOff off the surface); the number of on-surface cells.
int SampleGrid(const SurfaceLookup& lookup, const Vec3f& p, const Vec3f& u, const Vec3f& v, int size, float spacing,
               std::vector<float>& cells) {
  cells.assign(static_cast<std::size_t>(size) * size, kOff);
  const float c = 0.5f * static_cast<float>(size - 1);
  int on = 0;
  for (int j = 0; j < size; ++j) {
    for (int i = 0; i < size; ++i) {
      const Vec3f q = p + spacing * ((static_cast<float>(i) - c) * u + (static_cast<float>(j) - c) * v);
      float g = 0;
      if (lookup(q, &g) && std::isfinite(g)) {
        cells[static_cast<std::size_t>(j) * size + i] = g;
        ++on;
      }
    }
  }
  return on;
}

// Angle (in the grid's axes) of the dominant texture direction: the structure tensor's weak
// axis (the wood grain runs across the strongest gradients), Gaussian-weighted to the centre.
float DominantDirection(const std::vector<float>& cells, int size) {
  double jxx = 0, jyy = 0, jxy = 0;
  const double c = 0.5 * (size - 1), sigma2 = std::pow(0.35 * size, 2);
  for (int j = 1; j + 1 < size; ++j) {
    for (int i = 1; i + 1 < size; ++i) {
      const auto at = [&](int x, int y) { return cells[static_cast<std::size_t>(y) * size + x]; };
      const float l = at(i - 1, j), r = at(i + 1, j), t = at(i, j - 1), b = at(i, j + 1);
      if (l == kOff || r == kOff || t == kOff || b == kOff) continue;
      const double gx = 0.5 * (r - l), gy = 0.5 * (b - t);
      const double w = std::exp(-((i - c) * (i - c) + (j - c) * (j - c)) / (2 * sigma2));
      jxx += w * gx * gx;
      jyy += w * gy * gy;
      jxy += w * gx * gy;
    }
  }
  const double gradient_angle = 0.5 * std::atan2(2 * jxy, jxx - jyy);
  return static_cast<float>(gradient_angle + 0.5 * M_PI);
}

// Contrast normalisation of the on-surface cells; off cells become 0.
void Normalise(std::vector<float>& cells, float contrast) {
  double sum = 0, sum2 = 0;
  int n = 0;
  for (float g : cells) {
    if (g == kOff) continue;
    sum += g;
    sum2 += static_cast<double>(g) * g;
    ++n;
  }
  const double mean = n > 0 ? sum / n : 0;
  const double sd = n > 1 ? std::sqrt(std::max(0.0, sum2 / n - mean * mean)) : 0;
  const double scale = contrast / std::max(sd, 0.02);
  for (float& g : cells) {
    if (g == kOff) { g = 0.0f; continue; }
    g = static_cast<float>(std::clamp(0.5 + scale * (g - mean), 0.0, 1.0));
  }
}

float Bilinear(const ImageF& image, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  const int x1 = std::min(x0 + 1, image.width - 1), y1 = std::min(y0 + 1, image.height - 1);
  const int xa = std::max(x0, 0), ya = std::max(y0, 0);
  const double a = image.At(xa, ya), b = image.At(x1, ya), c = image.At(xa, y1), d = image.At(x1, y1);
  return static_cast<float>((1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c + fx * d));
}

}  // namespace

std::string PatchOptions::Check() const {
  if (size < 8 || size > 128) return "size must be in [8, 128] cells";
  if (mode != "tangent" && mode != "pixel") return "mode must be tangent or pixel, not '" + mode + "'";
  if (!(spacing > 0 && spacing < 0.1)) return "spacing must be in (0, 0.1) m";
  if (!(depth_tolerance > 0 && depth_tolerance < 1)) return "depth_tolerance must be in (0, 1) m";
  if (!(min_on_fraction >= 0 && min_on_fraction <= 1)) return "min_on_fraction must be in [0, 1]";
  if (!(contrast > 0 && contrast <= 1)) return "contrast must be in (0, 1]";
  return "";
}

bool SampleTangentPatch(const SurfaceLookup& lookup, const Vec3f& point, const Vec3f& normal, const Vec3f& first_axis,
                        const PatchOptions& options, std::vector<float>* out) {
  Require(point.allFinite() && normal.allFinite() && normal.norm() > 0.5f,
          "patch sampling: the point or its normal is not finite / not unit length");
  const Vec3f n = normal.normalized();
  Vec3f u = TangentAxis(n, first_axis);
  Vec3f v = n.cross(u);
  const float spacing = static_cast<float>(options.spacing);
  const int size = options.size;
  const int min_on = static_cast<int>(std::ceil(options.min_on_fraction * size * size));
  int on = SampleGrid(lookup, point, u, v, size, spacing, *out);
  if (on < min_on) return false;
  if (options.orient) {
    const float angle = DominantDirection(*out, size);
    const Vec3f u2 = std::cos(angle) * u + std::sin(angle) * v;
    u = u2.normalized();
    v = n.cross(u);
    on = SampleGrid(lookup, point, u, v, size, spacing, *out);
    if (on < min_on) return false;
  }
  Normalise(*out, static_cast<float>(options.contrast));
  return true;
}

void FlipPatch(float* patch, int cells) { std::reverse(patch, patch + cells); }

ImageF GreyImage(const ImageU8& image) {
  Require(!image.Empty() && (image.channels == 1 || image.channels == 3 || image.channels == 4),
          "grey image: need a non-empty 1-, 3- or 4-channel image, got ", image.width, " x ", image.height, " x ",
          image.channels);
  ImageF grey(image.width, image.height, 1);
  for (int v = 0; v < image.height; ++v)
    for (int u = 0; u < image.width; ++u) {
      if (image.channels == 1) {
        grey.At(u, v) = image.At(u, v) / 255.0f;
      } else if (image.channels == 4 && image.At(u, v, 3) == 0) {
        grey.At(u, v) = std::numeric_limits<float>::quiet_NaN();  // unknown colour (a scan's unseen texel)
      } else {
        grey.At(u, v) = (0.299f * image.At(u, v, 0) + 0.587f * image.At(u, v, 1) + 0.114f * image.At(u, v, 2)) / 255.0f;
      }
    }
  return grey;
}

bool SampleScenePatch(const PatchFrame& frame, const Vec3f& point, const Vec3f& normal, const PatchOptions& options,
                      std::vector<float>* out) {
  Require(frame.grey && frame.depth && frame.intrinsics, "scene patch: the frame lacks grey, depth or intrinsics");
  const ImageF& grey = *frame.grey;
  const ImageF& depth = *frame.depth;
  const Intrinsics& K = *frame.intrinsics;
  Require(grey.width == K.width && grey.height == K.height && depth.width == K.width && depth.height == K.height,
          "scene patch: grey ", grey.width, " x ", grey.height, " and depth ", depth.width, " x ", depth.height,
          " images must match the intrinsics' ", K.width, " x ", K.height);
  const float tolerance = static_cast<float>(options.depth_tolerance);
  // A cell is on the surface when the depth measured at its pixel agrees with the cell's depth.
  const auto lookup = [&](const Vec3f& q, float* g) {
    if (!(q.z() > 0)) return false;
    const Vec2d px = K.Project(q.cast<double>());
    const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
    if (!depth.Contains(u, v) || px.x() < 0 || px.y() < 0 || px.x() > K.width - 1 || px.y() > K.height - 1) return false;
    const float z = depth.At(u, v);
    if (!(z > 0) || std::abs(z - q.z()) > tolerance) return false;
    *g = Bilinear(grey, px.x(), px.y());
    return true;
  };
  if (options.mode == "tangent") {
    // Seed axis: the camera's x axis (the orientation step turns it to the texture).
    return SampleTangentPatch(lookup, point, normal, Vec3f::UnitX(), options, out);
  }
  // Pixel mode: the raw crop around the projected point, masked by depth.
  if (!(point.z() > 0)) return false;
  const Vec2d c = K.Project(point.cast<double>());
  const int size = options.size;
  out->assign(static_cast<std::size_t>(size) * size, kOff);
  int on = 0;
  const double half = 0.5 * (size - 1);
  for (int j = 0; j < size; ++j)
    for (int i = 0; i < size; ++i) {
      const int u = static_cast<int>(std::lround(c.x() - half + i)), v = static_cast<int>(std::lround(c.y() - half + j));
      if (!depth.Contains(u, v)) continue;
      const float z = depth.At(u, v);
      if (!(z > 0) || std::abs(z - point.z()) > 4 * tolerance) continue;
      (*out)[static_cast<std::size_t>(j) * size + i] = grey.At(u, v);
      ++on;
    }
  if (on < static_cast<int>(std::ceil(options.min_on_fraction * size * size))) return false;
  Normalise(*out, static_cast<float>(options.contrast));
  return true;
}

SurfaceLookup TexturedMeshLookup(const Mesh& mesh, const ImageF& grey_texture, const Vec3f& normal, double tolerance) {
  Require(mesh.HasTexture() && !grey_texture.Empty(), "textured mesh patches: the mesh has no texture and uvs");
  struct Tri {
    Vec3f a, e1, e2, n;
    Vec2f ta, tb, tc;
  };
  std::vector<Tri> tris;
  const Vec3f n = normal.normalized();
  for (const Vec3i& f : mesh.faces) {
    const Vec3f& a = mesh.vertices[f[0]];
    const Vec3f e1 = mesh.vertices[f[1]] - a, e2 = mesh.vertices[f[2]] - a;
    const Vec3f fn = e1.cross(e2);
    if (fn.norm() < 1e-12f) continue;
    const Vec3f un = fn.normalized();
    if (un.dot(n) < std::cos(10.0f * static_cast<float>(M_PI) / 180.0f)) continue;
    tris.push_back({a, e1, e2, un, mesh.uvs[f[0]], mesh.uvs[f[1]], mesh.uvs[f[2]]});
  }
  const float tol = static_cast<float>(tolerance);
  return [tris, tol, &grey_texture](const Vec3f& q, float* g) {
    for (const Tri& t : tris) {
      const Vec3f d = q - t.a;
      if (std::abs(d.dot(t.n)) > tol) continue;
      // Barycentric coordinates of q's projection on the triangle's plane.
      const float d00 = t.e1.dot(t.e1), d01 = t.e1.dot(t.e2), d11 = t.e2.dot(t.e2);
      const float d20 = d.dot(t.e1), d21 = d.dot(t.e2);
      const float den = d00 * d11 - d01 * d01;
      const float b1 = (d11 * d20 - d01 * d21) / den, b2 = (d00 * d21 - d01 * d20) / den;
      if (b1 < -1e-4f || b2 < -1e-4f || b1 + b2 > 1 + 1e-4f) continue;
      const Vec2f uv = (1 - b1 - b2) * t.ta + b1 * t.tb + b2 * t.tc;
      // In memory uvs follow the image (v = 0 is the texture's first row; io/ply_io.cpp flips
      // the file's v); pixel centres at (i + 0.5) / size.
      const double x = uv.x() * grey_texture.width - 0.5, y = uv.y() * grey_texture.height - 0.5;
      *g = Bilinear(grey_texture, std::clamp(x, 0.0, grey_texture.width - 1.0), std::clamp(y, 0.0, grey_texture.height - 1.0));
      return std::isfinite(*g);  // next to a texel of unknown colour: off the surface
    }
    return false;
  };
}

}  // namespace pickpose
