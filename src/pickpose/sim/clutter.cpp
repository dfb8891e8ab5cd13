#include "pickpose/sim/clutter.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/sim/arm.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

double Deg(double d) { return d * kPi / 180.0; }

// Hash-based 2-D value noise in [0, 1) (bilinear with smoothstep), for the patterns.
class Noise2 {
 public:
  explicit Noise2(std::uint64_t seed) : seed_(seed) {}
  double operator()(double x, double y) const {
    const double fx = std::floor(x), fy = std::floor(y);
    const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
    const double tx = Smooth(x - fx), ty = Smooth(y - fy);
    const double a = Hash(ix, iy), b = Hash(ix + 1, iy), c = Hash(ix, iy + 1), d = Hash(ix + 1, iy + 1);
    return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
  }
  double Fbm(double x, double y, int octaves) const {
    double sum = 0, amp = 1, norm = 0;
    for (int o = 0; o < octaves; ++o) {
      sum += amp * (*this)(x, y);
      norm += amp;
      amp *= 0.5;
      x *= 2.03;
      y *= 2.03;
    }
    return sum / norm;
  }

 private:
  static double Smooth(double t) { return t * t * (3 - 2 * t); }
  double Hash(std::int64_t x, std::int64_t y) const {
    std::uint64_t h = static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ULL ^
                      static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4FULL ^ seed_;
    h ^= h >> 33; h *= 0xFF51AFD7ED558CCDULL; h ^= h >> 33; h *= 0xC4CEB9FE1A85EC53ULL; h ^= h >> 33;
    return static_cast<double>(h >> 11) / 9007199254740992.0;
  }
  std::uint64_t seed_;
};

Vec3d RandomColor(Rng& rng, double min_value = 0.0) {
  // HSV with a random hue; saturation and value spread like everyday objects.
  const double hue = rng.Uniform(0, 6), sat = rng.Uniform(0.1, 0.9), val = rng.Uniform(std::max(0.05, min_value), 1.0);
  const double c = val * sat, x = c * (1 - std::abs(std::fmod(hue, 2.0) - 1)), m = val - c;
  Vec3d rgb;
  switch (static_cast<int>(hue)) {
    case 0: rgb = Vec3d(c, x, 0); break;
    case 1: rgb = Vec3d(x, c, 0); break;
    case 2: rgb = Vec3d(0, c, x); break;
    case 3: rgb = Vec3d(0, x, c); break;
    case 4: rgb = Vec3d(x, 0, c); break;
    default: rgb = Vec3d(c, 0, x); break;
  }
  return 255.0 * (rgb + Vec3d::Constant(m));
}

Rgb8 ToRgb8(const Vec3d& c) {
  Rgb8 out;
  for (int i = 0; i < 3; ++i) out[i] = static_cast<std::uint8_t>(std::clamp(std::lround(c[i]), 0L, 255L));
  return out;
}

void Put(ImageU8& im, int u, int v, const Vec3d& c) {
  for (int ch = 0; ch < 3; ++ch) im.At(u, v, ch) = static_cast<std::uint8_t>(std::clamp(std::lround(c[ch]), 0L, 255L));
}

// A mesh whose every vertex gets `color` (drops uvs), or keeps uvs and takes `texture`.
void Paint(Mesh& mesh, const Vec3d& color) {
  mesh.uvs.clear();
  mesh.texture = ImageU8();
  mesh.colors.assign(mesh.vertices.size(), ToRgb8(color));
}

void Scale(Mesh& mesh, const Vec3d& s) {
  for (auto& v : mesh.vertices) v = (v.cast<double>().cwiseProduct(s)).cast<float>();
  for (auto& n : mesh.normals) n = (n.cast<double>().cwiseQuotient(s)).normalized().cast<float>();
}

void Recentre(Mesh& mesh) {
  const Bounds b = ComputeBounds(mesh.vertices);
  const Vec3f c = 0.5f * (b.min + b.max);
  for (auto& v : mesh.vertices) v -= c;
}

std::vector<Vec2d> Arc(const Vec2d& centre, const Vec2d& radii, double a0, double a1, int steps) {
  std::vector<Vec2d> pts;
  for (int i = 0; i <= steps; ++i) {
    const double a = a0 + (a1 - a0) * i / steps;
    pts.emplace_back(centre.x() + radii.x() * std::cos(a), centre.y() + radii.y() * std::sin(a));
  }
  return pts;
}

Mesh Cylinder(double r, double h, int segments) {
  Mesh m = MakeRevolution({{{0, -h / 2}, {r, -h / 2}}, {{r, -h / 2}, {r, h / 2}}, {{r, h / 2}, {0, h / 2}}}, segments);
  return m;
}

bool ImageFile(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e == ".png" || e == ".jpg" || e == ".jpeg";
}

std::vector<fs::path> SortedFiles(const std::string& dir, const std::vector<std::string>& extensions, const char* what) {
  std::error_code ec;
  Require(fs::is_directory(dir, ec), what, " folder '", dir, "' does not exist");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (std::find(extensions.begin(), extensions.end(), ext) != extensions.end()) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

std::string ClutterOptions::Check() const {
  if (objects < 0 || objects > 100) return "clutter objects must be in [0, 100] (got " + std::to_string(objects) + ")";
  std::error_code ec;
  if (!distractors_dir.empty() && !fs::is_directory(distractors_dir, ec))
    return "distractor mesh folder '" + distractors_dir + "' does not exist";
  if (!backgrounds_dir.empty() && !fs::is_directory(backgrounds_dir, ec))
    return "background image folder '" + backgrounds_dir + "' does not exist";
  if (!(mesh_fraction >= 0 && mesh_fraction <= 1)) return "mesh_fraction must be in [0, 1]";
  if (!(min_size >= 0.005 && max_size >= min_size && max_size <= 1.0)) return "clutter sizes must satisfy 5 mm <= min_size <= max_size <= 1 m";
  if (!(drop_half_extent > 0.01 && drop_half_extent < 0.5)) return "drop_half_extent must be in (0.01, 0.5) m";
  if (!(min_distance >= 0.2 && max_distance >= min_distance && max_distance <= 3.0))
    return "camera distances must satisfy 0.2 <= min_distance <= max_distance <= 3 m";
  if (!(min_tilt_deg >= 5 && max_tilt_deg >= min_tilt_deg && max_tilt_deg <= 80))
    return "camera tilts must satisfy 5 <= min_tilt_deg <= max_tilt_deg <= 80 deg (straight down is degenerate for an upright image)";
  if (!(azimuth_range_deg >= 0 && azimuth_range_deg <= 90)) return "azimuth_range_deg must be in [0, 90]";
  if (!(roll_deg >= 0 && roll_deg <= 45)) return "roll_deg must be in [0, 45]";
  for (double p : {far_edge_dropout, dark_dropout, specular_dropout})
    if (!(p >= 0 && p <= 1)) return "far_edge_dropout, dark_dropout and specular_dropout must be probabilities in [0, 1]";
  if (!(far_edge_width_px >= 1 && far_edge_width_px <= 20)) return "far_edge_width_px must be in [1, 20]";
  if (!(dark_albedo > 0 && dark_albedo <= 1)) return "dark_albedo must be in (0, 1]";
  return "";
}

ImageU8 ProceduralPattern(Pattern pattern, int width, int height, Rng& rng) {
  Require(width > 0 && height > 0 && width <= 8192 && height <= 8192, "ProceduralPattern: size ", width, "x", height,
          " out of range");
  ImageU8 im(width, height, 3, 0);
  const Noise2 noise((static_cast<std::uint64_t>(rng.Next()) << 32) | rng.Next());
  const Vec3d a = RandomColor(rng), b = RandomColor(rng);
  switch (pattern) {
    case Pattern::kWood: {
      // Plank-like stripes of growth rings along u, distorted by noise, in a wood palette.
      const Vec3d light(rng.Uniform(170, 230), rng.Uniform(120, 170), rng.Uniform(70, 110));
      const Vec3d dark = light * rng.Uniform(0.55, 0.75);
      const double freq = rng.Uniform(20, 50) / height;
      const int boards = 1 + static_cast<int>(rng.Below(5));
      for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u) {
          const int board = v * boards / height;
          const double shade = 1 + 0.08 * (Noise2(board * 7919 + 1)(board, 0.5) - 0.5);
          const double t = 0.5 + 0.5 * std::sin(2 * kPi * (v * freq + 3 * noise.Fbm(u * 0.01, v * 0.05 + board * 17, 3)));
          const double g = noise(u * 0.3, v * 3.0 + board * 31) - 0.5;
          Vec3d c = (light + (dark - light) * (t * t)) * shade * (1 + 0.1 * g);
          if ((v * boards) % height < boards) c *= 0.6;  // seams between boards
          Put(im, u, v, c);
        }
      break;
    }
    case Pattern::kChecker: {
      const int cell = 4 + static_cast<int>(rng.Below(static_cast<std::uint32_t>(std::max(2, std::min(width, height) / 6))));
      for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u) Put(im, u, v, ((u / cell + v / cell) % 2) ? a : b);
      break;
    }
    case Pattern::kNoise: {
      const double scale = rng.Uniform(0.01, 0.08);
      for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u) {
          const double t = noise.Fbm(u * scale, v * scale, 4);
          Put(im, u, v, a + (b - a) * std::clamp(1.6 * (t - 0.5) + 0.5, 0.0, 1.0));
        }
      break;
    }
    case Pattern::kStripes: {
      const double period = rng.Uniform(6, std::max(8.0, width / 4.0));
      const double angle = rng.Uniform(0, kPi);
      const double cu = std::cos(angle), su = std::sin(angle), duty = rng.Uniform(0.3, 0.7);
      for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u) {
          const double t = (u * cu + v * su) / period;
          Put(im, u, v, (t - std::floor(t)) < duty ? a : b);
        }
      break;
    }
    case Pattern::kPrint: {
      // Packaging / poster: a background colour, filled rectangles, ellipses and text-like lines.
      for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u) Put(im, u, v, a);
      const int shapes = 3 + static_cast<int>(rng.Below(6));
      for (int s = 0; s < shapes; ++s) {
        const Vec3d c = RandomColor(rng);
        const int x0 = static_cast<int>(rng.Below(static_cast<std::uint32_t>(width)));
        const int y0 = static_cast<int>(rng.Below(static_cast<std::uint32_t>(height)));
        const int w = 1 + static_cast<int>(rng.Uniform(0.1, 0.6) * width), h = 1 + static_cast<int>(rng.Uniform(0.05, 0.5) * height);
        const bool ellipse = rng.Below(2) == 1;
        for (int v = y0; v < std::min(height, y0 + h); ++v)
          for (int u = x0; u < std::min(width, x0 + w); ++u) {
            const double ex = (u - x0 - w / 2.0) / (w / 2.0), ey = (v - y0 - h / 2.0) / (h / 2.0);
            if (!ellipse || ex * ex + ey * ey <= 1) Put(im, u, v, c);
          }
      }
      const int lines = 2 + static_cast<int>(rng.Below(6));
      const Vec3d ink = rng.Below(2) ? Vec3d(20, 20, 20) : Vec3d(245, 245, 245);
      const int lh = std::max(2, height / 40);
      for (int l = 0; l < lines; ++l) {
        const int y0 = static_cast<int>(rng.Below(static_cast<std::uint32_t>(std::max(1, height - lh))));
        const int x0 = static_cast<int>(rng.Below(static_cast<std::uint32_t>(std::max(1, width / 2))));
        const int len = 1 + static_cast<int>(rng.Uniform(0.2, 0.5) * width);
        for (int u = x0; u < std::min(width, x0 + len); ++u) {
          if ((u / std::max(2, lh)) % 4 == 3) continue;  // gaps between "words"
          for (int v = y0; v < y0 + lh; ++v) Put(im, u, v, ink);
        }
      }
      break;
    }
  }
  return im;
}

ImageU8 RandomSurface(const std::vector<ImageU8>& pictures, int width, int height, Rng& rng) {
  if (!pictures.empty() && rng.Below(2) == 0) {
    const ImageU8& src = pictures[rng.Below(static_cast<std::uint32_t>(pictures.size()))];
    // A crop with the target's aspect ratio, 30-100 % of the largest that fits, bilinear.
    const double aspect = static_cast<double>(width) / height;
    double cw = src.width, ch = src.width / aspect;
    if (ch > src.height) ch = src.height, cw = ch * aspect;
    const double f = rng.Uniform(0.3, 1.0);
    cw *= f;
    ch *= f;
    const double x0 = rng.Uniform(0, src.width - cw), y0 = rng.Uniform(0, src.height - ch);
    ImageU8 out(width, height, 3, 0);
    for (int v = 0; v < height; ++v)
      for (int u = 0; u < width; ++u) {
        const double sx = std::clamp(x0 + (u + 0.5) * cw / width - 0.5, 0.0, src.width - 1.0);
        const double sy = std::clamp(y0 + (v + 0.5) * ch / height - 0.5, 0.0, src.height - 1.0);
        const int ix = std::min(static_cast<int>(sx), src.width - 2 < 0 ? 0 : src.width - 2);
        const int iy = std::min(static_cast<int>(sy), src.height - 2 < 0 ? 0 : src.height - 2);
        const int ix1 = std::min(ix + 1, src.width - 1), iy1 = std::min(iy + 1, src.height - 1);
        const double tx = sx - ix, ty = sy - iy;
        for (int c = 0; c < 3; ++c) {
          const double p = src.At(ix, iy, c) * (1 - tx) + src.At(ix1, iy, c) * tx;
          const double q = src.At(ix, iy1, c) * (1 - tx) + src.At(ix1, iy1, c) * tx;
          out.At(u, v, c) = static_cast<std::uint8_t>(std::lround(p * (1 - ty) + q * ty));
        }
      }
    return out;
  }
  const Pattern kinds[5] = {Pattern::kWood, Pattern::kChecker, Pattern::kNoise, Pattern::kStripes, Pattern::kPrint};
  return ProceduralPattern(kinds[rng.Below(5)], width, height, rng);
}

Mesh MakeRevolution(const std::vector<std::vector<Vec2d>>& strips, int segments) {
  Require(segments >= 3, "MakeRevolution: at least 3 segments, got ", segments);
  double total = 0;
  for (const auto& s : strips) {
    Require(s.size() >= 2, "MakeRevolution: every strip needs >= 2 points");
    for (std::size_t i = 1; i < s.size(); ++i) total += (s[i] - s[i - 1]).norm();
  }
  Require(total > 0, "MakeRevolution: the profile has zero length");
  Mesh m;
  double run = 0;
  for (const auto& s : strips) {
    const int base = static_cast<int>(m.vertices.size());
    const int n = static_cast<int>(s.size());
    for (int k = 0; k < n; ++k) {
      // Smooth normal: mean of the adjacent segments' outward normals (dz, -dr).
      Vec2d nsum = Vec2d::Zero();
      if (k > 0) { const Vec2d t = s[k] - s[k - 1]; nsum += Vec2d(t.y(), -t.x()).normalized(); }
      if (k + 1 < n) { const Vec2d t = s[k + 1] - s[k]; nsum += Vec2d(t.y(), -t.x()).normalized(); }
      if (nsum.norm() < 1e-12) nsum = Vec2d(1, 0);
      nsum.normalize();
      if (k > 0) run += (s[k] - s[k - 1]).norm();
      for (int j = 0; j <= segments; ++j) {
        const double a = 2 * kPi * j / segments;
        const double c = std::cos(a), sn = std::sin(a);
        m.vertices.emplace_back(static_cast<float>(s[k].x() * c), static_cast<float>(s[k].x() * sn), static_cast<float>(s[k].y()));
        m.normals.emplace_back(static_cast<float>(nsum.x() * c), static_cast<float>(nsum.x() * sn), static_cast<float>(nsum.y()));
        m.uvs.emplace_back(static_cast<float>(static_cast<double>(j) / segments), static_cast<float>(run / total));
      }
    }
    for (int k = 0; k + 1 < n; ++k)
      for (int j = 0; j < segments; ++j) {
        const int a = base + k * (segments + 1) + j, b = a + 1, c = a + segments + 2, d = a + segments + 1;
        m.faces.emplace_back(a, b, c);
        m.faces.emplace_back(a, c, d);
      }
  }
  return m;
}

Mesh MakeUvBox(const Vec3d& size) {
  PlankAtlas atlas;
  atlas.width = atlas.height = 1;
  for (auto& r : atlas.rect) r = {0, 0, 1, 1};
  return MakeBoxMesh(size, atlas);
}

Mesh MakeTube(const std::vector<Vec3d>& path, double radius, int sides) {
  Require(path.size() >= 2 && radius > 0 && sides >= 3, "MakeTube: needs >= 2 points, a positive radius, >= 3 sides");
  Mesh m;
  double run = 0;
  Vec3d prev_side = Vec3d::Zero();
  for (std::size_t i = 0; i < path.size(); ++i) {
    const Vec3d t = (path[std::min(i + 1, path.size() - 1)] - path[i == 0 ? 0 : i - 1]).normalized();
    // A frame transported along the path (keeps the tube from twisting).
    Vec3d side = prev_side.norm() > 0 ? (prev_side - prev_side.dot(t) * t) : t.cross(std::abs(t.z()) < 0.9 ? Vec3d::UnitZ() : Vec3d::UnitX());
    side.normalize();
    prev_side = side;
    const Vec3d up = t.cross(side);
    if (i > 0) run += (path[i] - path[i - 1]).norm();
    for (int j = 0; j <= sides; ++j) {
      const double a = 2 * kPi * j / sides;
      const Vec3d n = std::cos(a) * side + std::sin(a) * up;
      m.vertices.push_back((path[i] + radius * n).cast<float>());
      m.normals.push_back(n.cast<float>());
      m.uvs.emplace_back(static_cast<float>(run / (2 * kPi * radius)), static_cast<float>(static_cast<double>(j) / sides));
    }
  }
  for (int i = 0; i + 1 < static_cast<int>(path.size()); ++i)
    for (int j = 0; j < sides; ++j) {
      const int a = i * (sides + 1) + j, b = a + 1, c = a + sides + 2, d = a + sides + 1;
      m.faces.emplace_back(a, c, b);
      m.faces.emplace_back(a, d, c);
    }
  return m;
}

void AppendMesh(Mesh& mesh, const Mesh& part, const Pose& to_mesh_from_part) {
  Require(mesh.vertices.empty() || mesh.uvs.empty() == part.uvs.empty(), "AppendMesh: both meshes need uvs or neither");
  Require(mesh.vertices.empty() || mesh.HasNormals() == part.HasNormals(), "AppendMesh: both meshes need normals or neither");
  const int base = static_cast<int>(mesh.vertices.size());
  const Mat3d r = to_mesh_from_part.linear();
  for (const auto& v : part.vertices) mesh.vertices.push_back((to_mesh_from_part * v.cast<double>()).cast<float>());
  for (const auto& n : part.normals) mesh.normals.push_back((r * n.cast<double>()).cast<float>());
  for (const auto& uv : part.uvs) mesh.uvs.push_back(uv);
  for (const auto& c : part.colors) mesh.colors.push_back(c);
  for (const auto& f : part.faces) mesh.faces.emplace_back(f + Vec3i::Constant(base));
}

ClutterObject MakeClutterObject(const ClutterOptions& o, const std::vector<ImageU8>& pictures, Rng& rng) {
  RequireValid(o, "ClutterOptions");
  static const char* kinds[] = {"box", "box", "cylinder", "ellipsoid", "torus", "cup", "bowl", "l-shape", "bottle"};
  ClutterObject obj;
  obj.kind = kinds[rng.Below(9)];
  // Largest extent: log-uniform in u^0.5 (median 13 cm for 3-25 cm): enough large objects to
  // hide the targets, some small ones in the gaps.
  const double s = o.min_size * std::pow(o.max_size / o.min_size, std::sqrt(rng.Uniform()));
  const int seg = 24;
  Mesh m;
  if (obj.kind == "box") {
    m = MakeUvBox(Vec3d(s, s * rng.Uniform(0.3, 1.0), s * rng.Uniform(0.15, 1.0)));
  } else if (obj.kind == "cylinder") {
    const bool tall = rng.Below(2) == 1;  // cans standing or lying, discs
    const double r = tall ? s * rng.Uniform(0.15, 0.35) : s / 2, h = tall ? s : s * rng.Uniform(0.1, 0.6);
    m = Cylinder(r, h, seg);
  } else if (obj.kind == "ellipsoid") {
    m = MakeRevolution({Arc(Vec2d(0, 0), Vec2d(1, 1), -kPi / 2, kPi / 2, 12)}, seg);
    Scale(m, Vec3d(s / 2, s / 2 * rng.Uniform(0.5, 1.0), s / 2 * rng.Uniform(0.4, 1.0)));
  } else if (obj.kind == "torus") {
    const double big = s / 2 * 0.7, tube = s / 2 * rng.Uniform(0.15, 0.3);
    m = MakeRevolution({Arc(Vec2d(big, 0), Vec2d(tube, tube), -kPi, kPi, 16)}, seg);
  } else if (obj.kind == "cup") {
    const double r = s * rng.Uniform(0.25, 0.4), h = s, t = std::max(0.002, 0.06 * r);
    m = MakeRevolution({{{0, 0}, {r * 0.85, 0}}, {{r * 0.85, 0}, {r, h}}, {{r, h}, {r - t, h}}, {{r - t, h}, {r * 0.85 - t, t}},
                        {{r * 0.85 - t, t}, {0, t}}}, seg);
  } else if (obj.kind == "bowl") {
    const double r = s / 2, h = s * rng.Uniform(0.2, 0.4), t = std::max(0.002, 0.05 * r);
    std::vector<Vec2d> outer = Arc(Vec2d(0, h), Vec2d(r, h), -kPi / 2, 0, 10);
    std::vector<Vec2d> inner = Arc(Vec2d(0, h), Vec2d(r - t, h - t), 0, -kPi / 2, 10);
    m = MakeRevolution({outer, {{r, h}, {r - t, h}}, inner}, seg);
  } else if (obj.kind == "l-shape") {
    const double t = s * rng.Uniform(0.15, 0.35), d = s * rng.Uniform(0.2, 0.6), h = s * rng.Uniform(0.4, 1.0);
    m = MakeUvBox(Vec3d(s, d, t));
    AppendMesh(m, MakeUvBox(Vec3d(t, d, h)), MakePose(Mat3d::Identity(), Vec3d(s / 2 - t / 2, 0, h / 2 - t / 2)));
  } else {  // bottle: body + neck
    const double r = s * rng.Uniform(0.12, 0.25), h = s * 0.7, rn = r * rng.Uniform(0.3, 0.5);
    m = Cylinder(r, h, seg);
    AppendMesh(m, Cylinder(rn, s - h, seg), MakePose(Mat3d::Identity(), Vec3d(0, 0, s / 2)));
  }
  Recentre(m);
  // Appearance: a printed pattern on a third, else one colour, a fifth of which are dark (black
  // plastic, rubber: the sensor's dark dropout); a quarter shiny (metal, glossy plastic).
  if (rng.Uniform() < 0.33) {
    m.texture = RandomSurface(pictures, 128, 128, rng);
  } else {
    Paint(m, rng.Uniform() < 0.2 ? Vec3d::Constant(rng.Uniform(8, 40)) : RandomColor(rng, 0.2));
  }
  obj.specularity = rng.Uniform() < 0.25 ? rng.Uniform(0.5, 1.0) : 0.0;
  obj.mesh = std::move(m);
  return obj;
}

ClutterObject MakeMeshClutterObject(const Mesh& source, Rng& rng) {
  ClutterObject obj;
  obj.kind = "mesh";
  obj.mesh = source;
  if (!source.HasColors() && !source.HasTexture()) Paint(obj.mesh, RandomColor(rng, 0.1));
  obj.specularity = rng.Uniform() < 0.25 ? rng.Uniform(0.5, 1.0) : 0.0;
  return obj;
}

std::vector<StaticMesh> MakeClutterSurroundings(const Vec2d& centre, double front_azimuth, const ClutterOptions& o,
                                                const std::vector<ImageU8>& pictures, Rng& rng) {
  RequireValid(o, "ClutterOptions");
  std::vector<StaticMesh> out;
  // Scene frame: x towards the back (away from the cameras), y to the side, z up, origin at the
  // targets' centre on the table top.
  const double back = front_azimuth + kPi;
  const Pose world_from_scene = MakePose(AxisAngle(Vec3d::UnitZ(), back), Vec3d(centre.x(), centre.y(), 0));
  const auto at = [&](const Vec3d& p, double yaw = 0) {
    return world_from_scene * MakePose(AxisAngle(Vec3d::UnitZ(), yaw), p);
  };
  const auto textured_box = [&](const Vec3d& size, const Pose& pose, bool collide, int px_per_m, double spec = 0) {
    StaticMesh sm;
    sm.mesh = MakeUvBox(size);
    const int w = std::clamp(static_cast<int>(std::max(size.x(), size.y()) * px_per_m), 16, 1024);
    const int h = std::clamp(static_cast<int>(std::max(std::min(size.x(), size.y()), size.z()) * px_per_m), 16, 1024);
    sm.mesh.texture = RandomSurface(pictures, w, h, rng);
    sm.world_from_mesh = pose;
    if (collide) sm.collision_box = size;
    sm.specularity = spec;
    out.push_back(std::move(sm));
  };
  const auto coloured_box = [&](const Vec3d& size, const Pose& pose, const Vec3d& color, bool collide, double spec = 0) {
    StaticMesh sm;
    sm.mesh = MakeColoredBox(size, ToRgb8(color));
    sm.world_from_mesh = pose;
    if (collide) sm.collision_box = size;
    sm.specularity = spec;
    out.push_back(std::move(sm));
  };

  // Table: from 0.7 m in front of the targets to the wall behind, 1.6-2.2 m wide; its top
  // textured (wood, checker, noise, stripes, print or a picture), tiled at about 1 px / 2 mm.
  const double wall_x = o.background ? rng.Uniform(0.32, 1.3) : 1.0;
  const double table_back = wall_x - 0.01;
  const double front = 0.75, width = rng.Uniform(1.6, 2.2);
  const Vec3d top_size(front + table_back, width, 0.04);
  {
    StaticMesh sm;
    sm.mesh = MakeUvBox(top_size);
    const int tile = 512;
    sm.mesh.texture = RandomSurface(pictures, tile, tile, rng);
    const double metres_per_tile = rng.Uniform(0.4, 1.2);
    for (auto& uv : sm.mesh.uvs) uv *= static_cast<float>(std::max(top_size.x(), top_size.y()) / metres_per_tile);
    sm.world_from_mesh = at(Vec3d((table_back - front) / 2, 0, -0.02));
    sm.collision_box = top_size;
    out.push_back(std::move(sm));
  }
  const Vec3d leg_colour = Vec3d::Constant(rng.Uniform(40, 160));
  for (int i = 0; i < 4; ++i) {
    const double sx = (i & 1) ? table_back - 0.05 : -front + 0.05, sy = (i & 2) ? width / 2 - 0.05 : -width / 2 + 0.05;
    coloured_box(Vec3d(0.05, 0.05, 0.71), at(Vec3d(sx, sy, -0.395)), leg_colour, false);
  }
  coloured_box(Vec3d(6, 6, 0.05), at(Vec3d(0, 0, -0.775)), Vec3d::Constant(rng.Uniform(70, 140)), true);  // floor
  if (!o.background) return out;

  // Wall behind (painted, some texture) with posters; sometimes a side wall.
  textured_box(Vec3d(0.05, 4.0, 2.4), at(Vec3d(wall_x + 0.025, 0, 0.45)), false, 150);
  const int posters = static_cast<int>(rng.Below(4));
  for (int p = 0; p < posters; ++p) {
    const Vec3d size(0.004, rng.Uniform(0.2, 0.8), rng.Uniform(0.2, 0.6));
    textured_box(size, at(Vec3d(wall_x - 0.003, rng.Uniform(-1.2, 1.2), rng.Uniform(0.15, 0.9))), false, 400);
  }
  if (rng.Uniform() < 0.4) {
    const double side = (rng.Below(2) ? 1 : -1) * rng.Uniform(0.9, 1.4);
    textured_box(Vec3d(3.0, 0.05, 2.4), at(Vec3d(0, side, 0.45)), false, 150);
  }
  // Shelf against the wall: two uprights, three boards, boxes and objects on the boards.
  const auto free_y = [&](double half) { return rng.Uniform(-width / 2 + half, width / 2 - half); };
  if (rng.Uniform() < 0.6 && wall_x > 0.65) {
    const double sw = rng.Uniform(0.5, 0.9), sd = 0.25, sh = rng.Uniform(0.6, 1.0);
    const double sy = free_y(sw / 2), sx = wall_x - sd / 2 - 0.01;
    const Vec3d wood = RandomColor(rng, 0.3);
    coloured_box(Vec3d(sd, 0.02, sh), at(Vec3d(sx, sy - sw / 2, sh / 2)), wood, false);
    coloured_box(Vec3d(sd, 0.02, sh), at(Vec3d(sx, sy + sw / 2, sh / 2)), wood, false);
    for (int b = 0; b < 3; ++b) {
      const double z = 0.01 + b * (sh - 0.02) / 2;
      coloured_box(Vec3d(sd, sw, 0.02), at(Vec3d(sx, sy, z)), wood, false);
      double y = sy - sw / 2 + 0.03;
      while (b < 2 && y < sy + sw / 2 - 0.08) {
        const Vec3d size(rng.Uniform(0.08, 0.2), rng.Uniform(0.05, 0.2), rng.Uniform(0.05, std::min(0.25, (sh - 0.04) / 2 - 0.02)));
        if (y + size.y() > sy + sw / 2 - 0.02) break;
        textured_box(size, at(Vec3d(sx + rng.Uniform(-0.03, 0.03), y + size.y() / 2, z + 0.01 + size.z() / 2), rng.Uniform(-0.2, 0.2)),
                     false, 500);
        y += size.y() + rng.Uniform(0.0, 0.06);
      }
    }
  }
  // Monitor-like slab on a stand, facing the targets: black, glossy screen.
  if (rng.Uniform() < 0.6 && wall_x > 0.5) {
    const double mw = rng.Uniform(0.45, 0.65), mh = mw * rng.Uniform(0.55, 0.65);
    const double mx = std::max(0.45, table_back - 0.15), my = free_y(mw / 2);
    const double yaw = rng.Uniform(-0.4, 0.4);
    coloured_box(Vec3d(0.2, 0.22, 0.015), at(Vec3d(mx, my, 0.0075), yaw), Vec3d::Constant(30), false);
    coloured_box(Vec3d(0.04, 0.06, 0.12), at(Vec3d(mx + 0.03, my, 0.075), yaw), Vec3d::Constant(30), false);
    coloured_box(Vec3d(0.03, mw, mh), at(Vec3d(mx, my, 0.11 + mh / 2), yaw), Vec3d::Constant(rng.Uniform(5, 25)), false, 0.9);
  }
  // Boxes on the table (beside or behind the targets) and on the floor.
  const int boxes = 2 + static_cast<int>(rng.Below(4));
  for (int b = 0; b < boxes; ++b) {
    const Vec3d size(rng.Uniform(0.1, 0.4), rng.Uniform(0.1, 0.4), rng.Uniform(0.06, 0.35));
    const double clear = 0.3 + 0.5 * size.head<2>().norm();
    double x = 0, y = 0;
    for (int tries = 0; tries < 20; ++tries) {
      // Beside and behind the targets, never between them and the cameras (front is -x).
      x = rng.Uniform(std::min(-0.1, table_back - size.x() / 2), std::max(-0.1, table_back - size.x() / 2));
      y = rng.Uniform(-width / 2 + size.y() / 2, width / 2 - size.y() / 2);
      if (std::hypot(x, y) > clear) break;
    }
    if (std::hypot(x, y) <= clear) continue;
    textured_box(size, at(Vec3d(x, y, size.z() / 2), rng.Uniform(-0.5, 0.5)), false, 400);
  }
  for (int b = 0; b < 3; ++b) {
    const Vec3d size(rng.Uniform(0.2, 0.5), rng.Uniform(0.2, 0.5), rng.Uniform(0.2, 0.5));
    const double side = (rng.Below(2) ? 1 : -1) * (width / 2 + size.y() / 2 + rng.Uniform(0.05, 0.3));
    textured_box(size, at(Vec3d(rng.Uniform(-0.5, 0.5), side, -0.75 + size.z() / 2), rng.Uniform(-0.5, 0.5)), false, 300);
  }
  // Cables: thin tubes lying on the table in smooth random curves, 0.3 m or more from the targets.
  const int cables = 1 + static_cast<int>(rng.Below(4));
  for (int c = 0; c < cables; ++c) {
    const double radius = rng.Uniform(0.002, 0.005);
    const double a0 = rng.Uniform(0, 2 * kPi), r0 = rng.Uniform(0.35, 0.7);
    Vec2d p(r0 * std::cos(a0), r0 * std::sin(a0));
    double heading = rng.Uniform(0, 2 * kPi);
    std::vector<Vec3d> path;
    for (int k = 0; k < 40; ++k) {
      path.emplace_back(p.x(), p.y(), radius);
      heading += rng.Uniform(-0.35, 0.35);
      Vec2d next = p + 0.03 * Vec2d(std::cos(heading), std::sin(heading));
      if (next.norm() < 0.3 + radius) {  // turn away from the targets
        heading += kPi / 2;
        next = p + 0.03 * Vec2d(std::cos(heading), std::sin(heading));
        if (next.norm() < 0.3 + radius) break;
      }
      if (next.x() < -front + 0.02 || next.x() > table_back - 0.02 || std::abs(next.y()) > width / 2 - 0.02) break;
      p = next;
    }
    if (path.size() < 2) continue;
    StaticMesh sm;
    sm.mesh = MakeTube(path, radius);
    Paint(sm.mesh, rng.Below(3) ? Vec3d::Constant(rng.Uniform(10, 40)) : RandomColor(rng, 0.5));
    sm.world_from_mesh = world_from_scene;
    sm.specularity = 0.3;
    out.push_back(std::move(sm));
  }
  return out;
}

std::vector<Pose> ClutterCameraPoses(const Vec3d& target, double front_azimuth, int views, const ClutterOptions& o,
                                     Rng& rng) {
  RequireValid(o, "ClutterOptions");
  Require(views >= 1, "ClutterCameraPoses: views must be >= 1");
  std::vector<Pose> poses;
  for (int v = 0; v < views; ++v) {
    const double tilt = Deg(rng.Uniform(o.min_tilt_deg, o.max_tilt_deg));
    const double azimuth = front_azimuth + Deg(rng.Uniform(-o.azimuth_range_deg, o.azimuth_range_deg));
    const double dist = rng.Uniform(o.min_distance, o.max_distance);
    const Vec3d dir(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth), std::cos(tilt));
    const Vec3d aim = target + Vec3d(rng.Uniform(-0.03, 0.03), rng.Uniform(-0.03, 0.03), rng.Uniform(0.0, 0.03));
    // Image down towards world down (upright image), then a roll about the optical axis.
    Pose base_from_camera = LookAt(aim + dist * dir, aim, -Vec3d::UnitZ());
    base_from_camera.linear() = base_from_camera.linear() * AxisAngle(Vec3d::UnitZ(), Deg(rng.Uniform(-o.roll_deg, o.roll_deg)));
    poses.push_back(base_from_camera);
  }
  return poses;
}

std::vector<Mesh> LoadDistractorMeshes(const std::string& dir) {
  std::vector<Mesh> meshes;
  for (const auto& path : SortedFiles(dir, {".ply", ".obj"}, "distractor mesh")) {
    Mesh m = ReadMesh(path.string(), 0.001);
    Require(!m.vertices.empty() && !m.faces.empty(), path.string(), ": the distractor mesh has no faces");
    const Bounds b = ComputeBounds(m.vertices);
    Require(b.Valid() && (b.max - b.min).maxCoeff() > 0.002, path.string(), ": the distractor mesh is smaller than 2 mm (millimetres expected)");
    Require((b.max - b.min).maxCoeff() < 2.0, path.string(), ": the distractor mesh is larger than 2 m (millimetres expected)");
    // Centre on the bounding box so that physics drops it like the procedural ones.
    Recentre(m);
    meshes.push_back(std::move(m));
  }
  Require(!meshes.empty(), dir, ": no .ply or .obj distractor meshes");
  return meshes;
}

std::vector<ImageU8> LoadBackgroundImages(const std::string& dir) {
  std::vector<ImageU8> images;
  for (const auto& path : SortedFiles(dir, {".png", ".jpg", ".jpeg"}, "background image")) {
    if (!ImageFile(path)) continue;
    ImageU8 im = ReadImageU8(path.string());
    if (im.width >= 32 && im.height >= 32) images.push_back(std::move(im));
  }
  Require(!images.empty(), dir, ": no usable background images (.png/.jpg of at least 32 x 32 px)");
  return images;
}

}  // namespace pickpose
