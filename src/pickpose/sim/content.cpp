#include "pickpose/sim/content.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A face of a box: corner p00 and the directions/lengths of its texture axes u and v;
// u x v is the outward normal, so (p00, p10, p11), (p00, p11, p01) are counter-clockwise.
struct Face {
  Vec3d p00, u, v;  // u, v scaled to the face's edge lengths
};

std::array<Face, 6> BoxFaces(const Vec3d& s) {
  const double L = s.x(), W = s.y(), T = s.z();
  const Vec3d X = Vec3d::UnitX(), Y = Vec3d::UnitY(), Z = Vec3d::UnitZ();
  return {{
      {Vec3d(-L / 2, -W / 2, T / 2), L * X, W * Y},    // top +z
      {Vec3d(-L / 2, W / 2, -T / 2), L * X, -W * Y},   // bottom -z
      {Vec3d(-L / 2, W / 2, T / 2), L * X, -T * Z},    // side +y
      {Vec3d(-L / 2, -W / 2, -T / 2), L * X, T * Z},   // side -y
      {Vec3d(L / 2, -W / 2, -T / 2), W * Y, T * Z},    // end +x
      {Vec3d(-L / 2, -W / 2, T / 2), W * Y, -T * Z},   // end -x
  }};
}

// Hash-based value noise in 3D (trilinear with smoothstep), values in [0, 1).
class ValueNoise {
 public:
  explicit ValueNoise(std::uint32_t seed) : seed_(seed) {}
  double operator()(double x, double y, double z) const {
    const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
    const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy), iz = static_cast<std::int64_t>(fz);
    const double tx = Smooth(x - fx), ty = Smooth(y - fy), tz = Smooth(z - fz);
    double c[2][2][2];
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b)
        for (int d = 0; d < 2; ++d) c[a][b][d] = Hash(ix + a, iy + b, iz + d);
    auto lerp = [](double p, double q, double t) { return p + (q - p) * t; };
    const double x00 = lerp(c[0][0][0], c[1][0][0], tx), x10 = lerp(c[0][1][0], c[1][1][0], tx);
    const double x01 = lerp(c[0][0][1], c[1][0][1], tx), x11 = lerp(c[0][1][1], c[1][1][1], tx);
    return lerp(lerp(x00, x10, ty), lerp(x01, x11, ty), tz);
  }
  // Sum of octaves, normalised to [0, 1).
  double Fbm(double x, double y, double z, int octaves) const {
    double sum = 0, amp = 1, norm = 0;
    for (int o = 0; o < octaves; ++o) {
      sum += amp * (*this)(x, y, z);
      norm += amp;
      amp *= 0.5;
      x *= 2.03; y *= 2.03; z *= 2.03;
    }
    return sum / norm;
  }

 private:
  static double Smooth(double t) { return t * t * (3 - 2 * t); }
  double Hash(std::int64_t x, std::int64_t y, std::int64_t z) const {
    std::uint64_t h = static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ULL ^
                      static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4FULL ^
                      static_cast<std::uint64_t>(z) * 0x165667B19E3779F9ULL ^ seed_;
    h ^= h >> 33; h *= 0xFF51AFD7ED558CCDULL; h ^= h >> 33; h *= 0xC4CEB9FE1A85EC53ULL; h ^= h >> 33;
    return static_cast<double>(h >> 11) / 9007199254740992.0;
  }
  std::uint64_t seed_;
};

struct Palette {
  Vec3d early, late, knot;  // RGB 0..255
};

Palette PaletteByName(const std::string& name) {
  if (name == "red pine") return {Vec3d(214, 160, 112), Vec3d(158, 90, 54), Vec3d(92, 50, 28)};
  if (name == "camphor pine") return {Vec3d(236, 212, 168), Vec3d(196, 154, 98), Vec3d(118, 80, 44)};
  Fail("unknown wood palette '", name, "' (known: red pine, camphor pine)");
}

double SmoothStep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

void AddBox(Mesh& mesh, const Vec3d& size, const std::array<Vec2f, 24>* uvs) {
  const auto faces = BoxFaces(size);
  for (int f = 0; f < 6; ++f) {
    const Face& F = faces[f];
    const Vec3f n = F.u.cross(F.v).normalized().cast<float>();
    const int base = static_cast<int>(mesh.vertices.size());
    const Vec3d corners[4] = {F.p00, F.p00 + F.u, F.p00 + F.u + F.v, F.p00 + F.v};
    for (int c = 0; c < 4; ++c) {
      mesh.vertices.push_back(corners[c].cast<float>());
      mesh.normals.push_back(n);
      if (uvs) mesh.uvs.push_back((*uvs)[f * 4 + c]);
    }
    mesh.faces.emplace_back(base, base + 1, base + 2);
    mesh.faces.emplace_back(base, base + 2, base + 3);
  }
}

}  // namespace

std::string PlankOptions::Check() const {
  if (!(length > 0 && width > 0 && thickness > 0) || !std::isfinite(length + width + thickness))
    return "plank length, width and thickness must be positive";
  if (!(size_jitter >= 0) || size_jitter * 2 >= std::min({length, width, thickness}))
    return "size_jitter must be >= 0 and below half the smallest dimension";
  if (!(pixels_per_metre >= 50 && pixels_per_metre <= 20000)) return "pixels_per_metre must be in [50, 20000]";
  return "";
}

Vec3d SamplePlankSize(const PlankOptions& o, Rng& rng) {
  RequireValid(o, "PlankOptions");
  const double j = o.size_jitter;
  const double l = o.length + rng.Uniform(-j, j);
  const double w = o.width + rng.Uniform(-j, j);
  const double t = o.thickness + rng.Uniform(-j, j);
  return {l, w, t};
}

PlankAtlas MakePlankAtlas(const Vec3d& size, double ppm) {
  Require(size.allFinite() && (size.array() > 0).all(), "MakePlankAtlas: box size must be positive");
  Require(ppm > 0 && size.maxCoeff() * ppm < 16384, "MakePlankAtlas: texture would be too large");
  auto px = [&](double m) { return std::max(2, static_cast<int>(std::ceil(m * ppm))); };
  const int L = px(size.x()), W = px(size.y()), T = px(size.z());
  const int gap = 2;  // pixels between faces so bilinear sampling does not bleed
  PlankAtlas a;
  int y = 0;
  a.rect[0] = {0, y, L, W}; y += W + gap;
  a.rect[1] = {0, y, L, W}; y += W + gap;
  a.rect[2] = {0, y, L, T}; y += T + gap;
  a.rect[3] = {0, y, L, T}; y += T + gap;
  a.rect[4] = {0, y, W, T};
  a.rect[5] = {W + gap, y, W, T};
  y += T;
  a.width = std::max(L, 2 * W + gap);
  a.height = y;
  return a;
}

Mesh MakeBoxMesh(const Vec3d& size, const PlankAtlas& atlas) {
  std::array<Vec2f, 24> uvs;
  for (int f = 0; f < 6; ++f) {
    const auto& r = atlas.rect[f];
    const float u0 = static_cast<float>(r[0]) / atlas.width, u1 = static_cast<float>(r[0] + r[2]) / atlas.width;
    const float v0 = static_cast<float>(r[1]) / atlas.height, v1 = static_cast<float>(r[1] + r[3]) / atlas.height;
    uvs[f * 4 + 0] = Vec2f(u0, v0);
    uvs[f * 4 + 1] = Vec2f(u1, v0);
    uvs[f * 4 + 2] = Vec2f(u1, v1);
    uvs[f * 4 + 3] = Vec2f(u0, v1);
  }
  Mesh mesh;
  AddBox(mesh, size, &uvs);
  return mesh;
}

Mesh MakeColoredBox(const Vec3d& size, const Rgb8& color) {
  Require(size.allFinite() && (size.array() > 0).all(), "MakeColoredBox: box size must be positive");
  Mesh mesh;
  AddBox(mesh, size, nullptr);
  mesh.colors.assign(mesh.vertices.size(), color);
  return mesh;
}

std::string WoodOptions::Check() const {
  if (palette != "red pine" && palette != "camphor pine") return "palette must be 'red pine' or 'camphor pine'";
  if (!(ring_spacing > 0.0003 && ring_spacing < 0.1)) return "ring_spacing must be in (0.3, 100) mm";
  if (!(pith_distance >= 0 && pith_distance < 2)) return "pith_distance must be in [0, 2) m";
  if (!(knots_per_metre >= 0 && knots_per_metre <= 50)) return "knots_per_metre must be in [0, 50]";
  if (!(knot_radius > 0 && knot_radius < 0.1)) return "knot_radius must be in (0, 0.1) m";
  if (!(grain_contrast >= 0 && grain_contrast <= 1)) return "grain_contrast must be in [0, 1]";
  return "";
}

ImageU8 ProceduralWoodTexture(const Vec3d& size, const PlankAtlas& atlas, const WoodOptions& o, Rng& rng) {
  RequireValid(o, "WoodOptions");
  const Palette pal = PaletteByName(o.palette);
  const ValueNoise noise(rng.Next());
  const ValueNoise grain(rng.Next());
  // The log: pith parallel to x (slightly inclined), at a random direction from the board centre.
  const double pith_angle = rng.Uniform(0, 2 * kPi);
  const double pith_r = o.pith_distance * rng.Uniform(0.5, 1.5) + 0.5 * size.y();
  const double yc0 = pith_r * std::cos(pith_angle), zc0 = pith_r * std::sin(pith_angle);
  const double slope_y = rng.Uniform(-0.03, 0.03), slope_z = rng.Uniform(-0.03, 0.03);
  const double spacing = o.ring_spacing * rng.Uniform(0.7, 1.3);
  // Knots: branches leaving the pith radially, crossing the board.
  struct Knot { double x, radius; Vec3d dir; };
  std::vector<Knot> knots;
  const double expected = o.knots_per_metre * size.x();
  int count = static_cast<int>(std::floor(expected));
  if (rng.Uniform() < expected - count) ++count;
  for (int k = 0; k < count; ++k) {
    // Aim the branch at a random point of the board's cross-section.
    const double ty = rng.Uniform(-0.5, 0.5) * size.y(), tz = rng.Uniform(-0.5, 0.5) * size.z();
    Vec3d dir(0, ty - yc0, tz - zc0);
    dir.normalize();
    knots.push_back({rng.Uniform(-0.45, 0.45) * size.x(), o.knot_radius * rng.Uniform(0.5, 1.5), dir});
  }
  // Per-board colour: brightness and a small shift between the palette's ends.
  const double brightness = 1 + 0.06 * rng.Normal();
  const double warmth = rng.Uniform(-0.15, 0.15);
  const Vec3d early = pal.early * brightness + warmth * (pal.late - pal.early);
  const Vec3d late = pal.late * brightness;

  ImageU8 tex(atlas.width, atlas.height, 3, 255);
  const auto faces = BoxFaces(size);
  for (int f = 0; f < 6; ++f) {
    const auto& r = atlas.rect[f];
    const Face& F = faces[f];
    // Fill one pixel beyond the rectangle (into the gap) so bilinear lookups stay on this face.
    for (int py = r[1] - 1; py <= r[1] + r[3]; ++py) {
      for (int px = r[0] - 1; px <= r[0] + r[2]; ++px) {
        if (!tex.Contains(px, py)) continue;
        const double s = std::clamp((px + 0.5 - r[0]) / r[2], 0.0, 1.0);
        const double t = std::clamp((py + 0.5 - r[1]) / r[3], 0.0, 1.0);
        const Vec3d p = F.p00 + s * F.u + t * F.v;
        const double yc = yc0 + slope_y * p.x(), zc = zc0 + slope_z * p.x();
        double radius = std::hypot(p.y() - yc, p.z() - zc);
        radius += 0.8 * spacing * (noise.Fbm(p.x() * 4, p.y() * 40, p.z() * 40, 3) - 0.5);
        double knot_mix = 0, knot_rings = 0;
        for (const Knot& k : knots) {
          // Distance from p to the branch axis through (k.x, yc, zc) along k.dir.
          const Vec3d o2(k.x, yc, zc);
          const Vec3d d = p - o2;
          const double along = d.dot(k.dir);
          if (along <= 0) continue;
          const double dist = (d - along * k.dir).norm();
          const double rk = k.radius;
          radius += 1.5 * rk * std::exp(-(dist * dist) / (4 * rk * rk));  // rings bend around knots
          const double inside = 1 - SmoothStep(0.85 * rk, rk, dist);
          if (inside > knot_mix) {
            knot_mix = inside;
            knot_rings = 0.5 + 0.5 * std::sin(dist / rk * 14);
          }
        }
        // Growth ring profile: light earlywood darkening into a narrow latewood band.
        const double phase = radius / spacing;
        const double f_ring = phase - std::floor(phase);
        const double latewood = SmoothStep(0.55, 0.9, f_ring) * (1 - SmoothStep(0.93, 1.0, f_ring));
        Vec3d c = early + (late - early) * (0.85 * latewood);
        // Fine grain streaks along the long axis (stretched noise).
        const double g = grain(p.x() * 6, p.y() * 900, p.z() * 900) - 0.5;
        c *= 1 + o.grain_contrast * g + 0.05 * (noise(p.x() * 1.5, p.y() * 8, p.z() * 8) - 0.5);
        if (knot_mix > 0) c = c * (1 - knot_mix) + pal.knot * (0.85 + 0.3 * knot_rings) * knot_mix;
        for (int ch = 0; ch < 3; ++ch)
          tex.At(px, py, ch) = static_cast<std::uint8_t>(std::clamp(std::lround(c[ch]), 0L, 255L));
      }
    }
  }
  return tex;
}

Plank MakeUntexturedPlank(const Vec3d& size, double pixels_per_metre) {
  Plank p;
  p.size = size;
  p.atlas = MakePlankAtlas(size, pixels_per_metre);
  p.mesh = MakeBoxMesh(size, p.atlas);
  return p;
}

Plank MakeProceduralPlank(const PlankOptions& plank, const WoodOptions& wood, Rng& rng) {
  Plank p = MakeUntexturedPlank(SamplePlankSize(plank, rng), plank.pixels_per_metre);
  p.mesh.texture = ProceduralWoodTexture(p.size, p.atlas, wood, rng);
  return p;
}

std::string BinOptions::Check() const {
  if (!(inner_length > 0 && inner_width > 0 && wall_height > 0 && wall_thickness > 0) ||
      !std::isfinite(inner_length + inner_width + wall_height + wall_thickness))
    return "bin sizes must be positive";
  return "";
}

std::vector<StaticBox> MakeBin(const BinOptions& o, const Vec3d& c) {
  RequireValid(o, "BinOptions");
  const double t = o.wall_thickness, L = o.inner_length, W = o.inner_width, H = o.wall_height;
  const Rgb8 bin(62, 92, 140);
  auto at = [&](const Vec3d& p) { return MakePose(Mat3d::Identity(), c + p); };
  std::vector<StaticBox> boxes;
  boxes.push_back({Vec3d(4, 4, 0.05), at(Vec3d(0, 0, -t - 0.025)), Rgb8(112, 110, 104)});  // ground
  boxes.push_back({Vec3d(L + 2 * t, W + 2 * t, t), at(Vec3d(0, 0, -t / 2)), bin});       // floor
  boxes.push_back({Vec3d(t, W + 2 * t, H), at(Vec3d(L / 2 + t / 2, 0, H / 2)), bin});
  boxes.push_back({Vec3d(t, W + 2 * t, H), at(Vec3d(-L / 2 - t / 2, 0, H / 2)), bin});
  boxes.push_back({Vec3d(L, t, H), at(Vec3d(0, W / 2 + t / 2, H / 2)), bin});
  boxes.push_back({Vec3d(L, t, H), at(Vec3d(0, -W / 2 - t / 2, H / 2)), bin});
  return boxes;
}

std::vector<double> AxisAlignedBoxes(const std::vector<StaticBox>& boxes) {
  std::vector<double> out;
  for (const StaticBox& b : boxes) {
    Require(b.world_from_box.linear().isIdentity(1e-12), "AxisAlignedBoxes: a box is turned");
    const Vec3d c = b.world_from_box.translation();
    out.insert(out.end(), {c.x(), c.y(), c.z(), b.size.x(), b.size.y(), b.size.z()});
  }
  return out;
}

std::vector<StaticBox> MakeTable(const Vec2d& size, const Vec3d& c) {
  Require(size.allFinite() && (size.array() > 0).all(), "MakeTable: size must be positive");
  auto at = [&](const Vec3d& p) { return MakePose(Mat3d::Identity(), c + p); };
  const Rgb8 top(196, 196, 190), leg(80, 80, 84);
  std::vector<StaticBox> boxes;
  boxes.push_back({Vec3d(size.x(), size.y(), 0.04), at(Vec3d(0, 0, -0.02)), top});
  for (int i = 0; i < 4; ++i) {
    const double sx = (i & 1) ? 1 : -1, sy = (i & 2) ? 1 : -1;
    boxes.push_back({Vec3d(0.05, 0.05, 0.7), at(Vec3d(sx * (size.x() / 2 - 0.05), sy * (size.y() / 2 - 0.05), -0.39)),
                     leg});
  }
  boxes.push_back({Vec3d(4, 4, 0.05), at(Vec3d(0, 0, -0.765)), Rgb8(112, 110, 104)});  // floor
  return boxes;
}

// EUR pallet (EN 13698-1): 1200 x 800 x 144 mm; 5 top deck boards along x (145/100 mm wide,
// 22 mm), 3 stringer boards, 9 blocks (78 mm), 3 bottom boards.
std::vector<StaticBox> MakePallet(const Vec3d& c) {
  auto at = [&](const Vec3d& p) { return MakePose(Mat3d::Identity(), c + p); };
  const Rgb8 wood(176, 142, 98), block(150, 118, 80);
  std::vector<StaticBox> boxes;
  const double deck_y[5] = {-0.3275, -0.16, 0, 0.16, 0.3275}, deck_w[5] = {0.145, 0.1, 0.145, 0.1, 0.145};
  for (int i = 0; i < 5; ++i) boxes.push_back({Vec3d(1.2, deck_w[i], 0.022), at(Vec3d(0, deck_y[i], -0.011)), wood});
  const double xs[3] = {-0.5275, 0, 0.5275}, ys[3] = {-0.3275, 0, 0.3275};
  for (double x : xs) boxes.push_back({Vec3d(0.145, 0.8, 0.022), at(Vec3d(x, 0, -0.033)), wood});
  for (double x : xs)
    for (double y : ys) boxes.push_back({Vec3d(0.145, 0.145, 0.078), at(Vec3d(x, y, -0.083)), block});
  for (double y : ys) boxes.push_back({Vec3d(1.2, 0.145, 0.022), at(Vec3d(0, y, -0.133)), wood});
  boxes.push_back({Vec3d(4, 4, 0.05), at(Vec3d(0, 0, -0.144 - 0.025)), Rgb8(112, 110, 104)});  // floor
  return boxes;
}

Mesh MakeDistractorBox(Rng& rng, Vec3d* size) {
  const Vec3d s(rng.Uniform(0.03, 0.08), rng.Uniform(0.03, 0.08), rng.Uniform(0.03, 0.08));
  if (size) *size = s;
  const Rgb8 color(static_cast<std::uint8_t>(rng.Below(256)), static_cast<std::uint8_t>(rng.Below(256)),
                   static_cast<std::uint8_t>(rng.Below(256)));
  return MakeColoredBox(s, color);
}

Mesh MakePhotoCard(const ImageU8& photo, double width_x, double height_y, double thickness) {
  Require(!photo.Empty() && photo.channels == 3, "MakePhotoCard: the photo must be a non-empty RGB image");
  Require(width_x > 0 && height_y > 0 && thickness > 0, "MakePhotoCard: card sizes must be positive");
  // Texture: the photo plus a white 4-pixel column on the right for the edges and the back.
  const int pad = 4;
  ImageU8 tex(photo.width + pad, photo.height, 3, 255);
  for (int v = 0; v < photo.height; ++v)
    for (int u = 0; u < photo.width; ++u)
      for (int ch = 0; ch < 3; ++ch) tex.At(u, v, ch) = photo.At(u, v, ch);
  std::array<Vec2f, 24> uvs;
  const Vec2f white((photo.width + pad / 2.0f) / tex.width, 0.5f);
  uvs.fill(white);
  const float umax = static_cast<float>(photo.width) / tex.width;
  // Top face (+z), corners p00, +x, +x+y, +y as in BoxFaces: image u along +x and image v (down)
  // along -y, so that a camera above the card (looking along -z, image x along +x) reads the
  // print as the photo was taken, not mirrored (v along +y would show its mirror image).
  uvs[0] = Vec2f(0, 1); uvs[1] = Vec2f(umax, 1); uvs[2] = Vec2f(umax, 0); uvs[3] = Vec2f(0, 0);
  Mesh mesh;
  AddBox(mesh, Vec3d(width_x, height_y, thickness), &uvs);
  mesh.texture = std::move(tex);
  return mesh;
}

std::vector<Pose> BoxSymmetries() {
  return {MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d::Zero()),
          MakePose(AxisAngle(Vec3d::UnitY(), kPi), Vec3d::Zero()),
          MakePose(AxisAngle(Vec3d::UnitZ(), kPi), Vec3d::Zero())};
}

std::vector<Pose> BoxSymmetriesOf(const Mesh& mesh, double tolerance) {
  std::vector<Pose> out;
  if (mesh.vertices.empty()) return out;
  const double tol2 = tolerance * tolerance;
  for (const Pose& s : BoxSymmetries()) {
    const Mat3d r = s.linear();
    bool maps = true;
    for (std::size_t i = 0; i < mesh.vertices.size() && maps; ++i) {
      const Vec3d q = r * mesh.vertices[i].cast<double>();
      maps = std::any_of(mesh.vertices.begin(), mesh.vertices.end(),
                         [&](const Vec3f& v) { return (v.cast<double>() - q).squaredNorm() <= tol2; });
    }
    if (maps) out.push_back(s);
  }
  return out;
}

}  // namespace pickpose
