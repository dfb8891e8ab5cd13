// pickpose/render/sensor.cpp: RGB-D sensor models applied to ideal renders.
#include "pickpose/render/sensor.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"

namespace pickpose {

namespace {

bool Finite(double x) { return std::isfinite(x); }

bool Probability(double p) { return Finite(p) && p >= 0.0 && p <= 1.0; }

void RequireIdealDepth(const ImageF& depth, const Intrinsics& intrinsics, const char* function) {
  const std::string why = intrinsics.Check();
  Require(why.empty(), function, ": invalid intrinsics: ", why);
  Require(depth.width == intrinsics.width && depth.height == intrinsics.height && depth.channels == 1, function,
          ": depth image ", depth.width, "x", depth.height, "x", depth.channels, " does not match the intrinsics ",
          intrinsics.width, "x", intrinsics.height, " (one channel expected)");
  Require(depth.data.size() == static_cast<std::size_t>(depth.width) * depth.height, function,
          ": depth data size does not match its width and height");
  for (std::size_t i = 0; i < depth.data.size(); ++i) {
    const float z = depth.data[i];
    if (!std::isfinite(z) || z < 0.0f) {
      Fail(function, ": depth pixel (", i % depth.width, ", ", i / depth.width, ") is ", z,
           " (finite z >= 0 in metres expected, 0 = no measurement)");
    }
  }
}

// Disparity quantisation: structured-light and stereo sensors measure disparity d ~ 1/z in fixed
// sub-pixel steps, so inverse depth is quantised with a constant step q and the depth step is
// dz = q z^2 (Khoshelham & Elberink 2012, Eq. 8 for the Kinect v1: dz = z^2 / (f b) * dd).
double QuantizeDepth(double z, double q) {
  if (q <= 0.0 || z <= 0.0) return z;
  const double k = std::round(1.0 / (z * q));
  return k > 0.0 ? 1.0 / (k * q) : 0.0;
}

// Cosine between the surface normal (from the depth gradient) and the viewing ray at pixel (u, v),
// or -1 when the neighbourhood has too few valid samples. Central differences on neighbours that
// are not across a discontinuity (one-sided where only one side is usable).
double ViewCosine(const ImageF& depth, const Intrinsics& k, const std::vector<std::uint8_t>& edge, int u, int v,
                  double jump_rel) {
  const float z = depth.At(u, v);
  const auto usable = [&](int uu, int vv) {
    if (!depth.Contains(uu, vv)) return false;
    const float zz = depth.At(uu, vv);
    return zz > 0.0f && std::abs(zz - z) <= jump_rel * z;
  };
  const Vec3d p = k.Backproject(u, v, z);
  const auto point = [&](int uu, int vv) { return k.Backproject(uu, vv, depth.At(uu, vv)); };
  Vec3d du, dv;
  if (usable(u + 1, v) && usable(u - 1, v)) du = point(u + 1, v) - point(u - 1, v);
  else if (usable(u + 1, v)) du = point(u + 1, v) - p;
  else if (usable(u - 1, v)) du = p - point(u - 1, v);
  else return -1.0;
  if (usable(u, v + 1) && usable(u, v - 1)) dv = point(u, v + 1) - point(u, v - 1);
  else if (usable(u, v + 1)) dv = point(u, v + 1) - p;
  else if (usable(u, v - 1)) dv = p - point(u, v - 1);
  else return -1.0;
  const Vec3d n = du.cross(dv);
  const double nn = n.norm(), pn = p.norm();
  if (nn <= 0.0 || pn <= 0.0) return -1.0;
  return std::abs(n.dot(p)) / (nn * pn);
}

// Standard normal values from Rng, two per Box-Muller transform (cos and sin of the same pair of
// uniforms drawn with 24 bits each), about a quarter of the cost of Rng::Normal() for per-pixel
// noise. Deterministic.
class NormalStream {
 public:
  explicit NormalStream(Rng& rng) : rng_(rng) {}
  double Next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    // 24-bit uniforms in (0, 1) from one 32-bit draw each: plenty for sensor noise.
    const double u1 = ((rng_.Next() >> 8) + 0.5) * (1.0 / 16777216.0);
    const double u2 = ((rng_.Next() >> 8) + 0.5) * (1.0 / 16777216.0);
    const double r = std::sqrt(-2.0 * std::log(u1)), a = 6.283185307179586 * u2;
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }

 private:
  Rng& rng_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// 1-D Gaussian kernel of standard deviation sigma (pixels), radius ceil(3 sigma), sum 1.
std::vector<double> GaussianKernel(double sigma) {
  const int radius = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
  std::vector<double> kernel(2 * radius + 1);
  double sum = 0.0;
  for (int i = -radius; i <= radius; ++i) {
    kernel[i + radius] = std::exp(-0.5 * i * i / (sigma * sigma));
    sum += kernel[i + radius];
  }
  for (double& w : kernel) w /= sum;
  return kernel;
}

// Integer hash of a pixel-grid cell to [0, 1) (splitmix64 finaliser): per-cell random values
// without drawing from the Rng for every pixel.
double CellHash(std::int64_t x, std::int64_t y, std::uint64_t seed) {
  std::uint64_t h = static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ULL ^ static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4FULL ^ seed;
  h ^= h >> 30; h *= 0xBF58476D1CE4E5B9ULL; h ^= h >> 27; h *= 0x94D049BB133111EBULL; h ^= h >> 31;
  return static_cast<double>(h >> 11) / 9007199254740992.0;
}

// Smooth 2-D value noise in [0, 1) (bilinear with smoothstep between cell values).
double SmoothNoise(double x, double y, std::uint64_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
  const auto s = [](double t) { return t * t * (3 - 2 * t); };
  const double tx = s(x - fx), ty = s(y - fy);
  const double a = CellHash(ix, iy, seed), b = CellHash(ix + 1, iy, seed);
  const double c = CellHash(ix, iy + 1, seed), d = CellHash(ix + 1, iy + 1, seed);
  return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
}

// Far-side edge band (DepthNoiseOptions::far_edge_dropout): pixels of the ideal image up to
// far_edge_width_px (4-connected steps over the same surface) from a neighbour nearer by more
// than edge_jump_rel * z lose their depth with probability far_edge_dropout; the band's width
// varies smoothly along the edge between 1 and far_edge_width_px.
void FarEdgeBand(ImageF& depth, const ImageF& ideal, const DepthNoiseOptions& o, Rng& rng) {
  const int w = ideal.width, h = ideal.height;
  const int max_width = std::max(1, static_cast<int>(std::lround(o.far_edge_width_px)));
  const std::uint64_t seed = (static_cast<std::uint64_t>(rng.Next()) << 32) | rng.Next();
  std::vector<int> dist(ideal.data.size(), 0);  // 0 = not in any band
  std::vector<int> frontier, next;
  const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float z = ideal.At(u, v);
      if (z <= 0.0f) continue;
      for (int i = 0; i < 4; ++i) {
        const int uu = u + du[i], vv = v + dv[i];
        if (!ideal.Contains(uu, vv)) continue;
        const float zz = ideal.At(uu, vv);
        if (zz > 0.0f && z - zz > o.edge_jump_rel * z) {
          dist[ideal.Index(u, v)] = 1;
          frontier.push_back(static_cast<int>(ideal.Index(u, v)));
          break;
        }
      }
    }
  }
  for (int d = 2; d <= max_width && !frontier.empty(); ++d) {
    next.clear();
    for (int idx : frontier) {
      const int u = idx % w, v = idx / w;
      const float z = ideal.data[idx];
      for (int i = 0; i < 4; ++i) {
        const int uu = u + du[i], vv = v + dv[i];
        if (!ideal.Contains(uu, vv)) continue;
        const std::size_t j = ideal.Index(uu, vv);
        const float zz = ideal.data[j];
        if (dist[j] != 0 || zz <= 0.0f || std::abs(zz - z) > o.edge_jump_rel * z) continue;
        dist[j] = d;
        next.push_back(static_cast<int>(j));
      }
    }
    frontier.swap(next);
  }
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const int d = dist[ideal.Index(u, v)];
      if (d == 0) continue;
      const int band = 1 + std::min(max_width - 1, static_cast<int>(max_width * SmoothNoise(u / 6.0, v / 6.0, seed)));
      if (d <= band && rng.Uniform() < o.far_edge_dropout) depth.At(u, v) = 0.0f;
    }
  }
}

// Material dropout (DepthNoiseOptions::dark_dropout, specular_dropout): every blob (a cell of
// about dropout_blob_px pixels, its border jittered per pixel so blobs are ragged) draws one
// uniform value; a pixel loses its depth when that value is below its probability p, so each
// pixel is lost with probability p exactly while the holes come in blotches.
void MaterialDropout(ImageF& depth, const SurfaceMaps& surface, const DepthNoiseOptions& o, Rng& rng) {
  const std::uint64_t seed = (static_cast<std::uint64_t>(rng.Next()) << 32) | rng.Next();
  const double cell = std::max(1.0, o.dropout_blob_px);
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      float& z = depth.At(u, v);
      if (z <= 0.0f) continue;
      const double albedo = std::clamp(static_cast<double>(surface.albedo.At(u, v)), 0.0, 1.0);
      const double spec = std::clamp(static_cast<double>(surface.specularity.At(u, v)), 0.0, 1.0);
      const double p = o.dark_dropout * std::max(0.0, 1.0 - albedo / o.dark_albedo) + o.specular_dropout * spec;
      if (p <= 0.0) continue;
      const double ju = (CellHash(u, v, seed ^ 0x5555) - 0.5) * cell, jv = (CellHash(v, u, seed ^ 0xAAAA) - 0.5) * cell;
      const auto cu = static_cast<std::int64_t>(std::floor((u + ju) / cell));
      const auto cv = static_cast<std::int64_t>(std::floor((v + jv) / cell));
      if (CellHash(cu, cv, seed) < p) z = 0.0f;
    }
  }
}

}  // namespace

std::string DepthNoiseOptions::Check() const {
  if (!(Finite(quantization_coeff) && quantization_coeff >= 0)) return "quantization_coeff must be finite and >= 0 (1/m)";
  if (!(Finite(axial_sigma_coeff) && axial_sigma_coeff >= 0)) return "axial_sigma_coeff must be finite and >= 0 (1/m)";
  if (!(Finite(axial_sigma_offset) && axial_sigma_offset >= 0)) return "axial_sigma_offset must be finite and >= 0 (m)";
  if (!(Finite(lateral_sigma_px) && lateral_sigma_px >= 0 && lateral_sigma_px <= 10))
    return "lateral_sigma_px must be in [0, 10] pixels";
  if (!(Finite(grazing_dropout_deg) && grazing_dropout_deg > 0 && grazing_dropout_deg <= 90))
    return "grazing_dropout_deg must be in (0, 90] degrees";
  if (!Probability(edge_dropout)) return "edge_dropout must be a probability in [0, 1]";
  if (!Probability(flying_pixel_prob)) return "flying_pixel_prob must be a probability in [0, 1]";
  if (!(Finite(edge_jump_rel) && edge_jump_rel > 0)) return "edge_jump_rel must be positive";
  if (!(Finite(shadow_baseline) && std::abs(shadow_baseline) <= 1.0)) return "shadow_baseline must be finite, |b| <= 1 m";
  if (!(Finite(hole_fraction) && hole_fraction >= 0 && hole_fraction <= 0.1)) return "hole_fraction must be in [0, 0.1]";
  if (!(Finite(hole_radius_px) && hole_radius_px >= 0 && hole_radius_px <= 50)) return "hole_radius_px must be in [0, 50]";
  if (!(Finite(depth_unit) && depth_unit >= 0)) return "depth_unit must be finite and >= 0 (m)";
  if (!(Finite(min_range) && Finite(max_range) && min_range >= 0 && max_range > min_range))
    return "ranges must satisfy 0 <= min_range < max_range (metres)";
  if (!Probability(far_edge_dropout)) return "far_edge_dropout must be a probability in [0, 1]";
  if (!(Finite(far_edge_width_px) && far_edge_width_px >= 1 && far_edge_width_px <= 20))
    return "far_edge_width_px must be in [1, 20] pixels";
  if (!Probability(dark_dropout)) return "dark_dropout must be a probability in [0, 1]";
  if (!(Finite(dark_albedo) && dark_albedo > 0 && dark_albedo <= 1)) return "dark_albedo must be in (0, 1]";
  if (!Probability(specular_dropout)) return "specular_dropout must be a probability in [0, 1]";
  if (!(Finite(dropout_blob_px) && dropout_blob_px >= 1 && dropout_blob_px <= 50))
    return "dropout_blob_px must be in [1, 50] pixels";
  return {};
}

std::string ColorNoiseOptions::Check() const {
  if (!(Finite(gaussian_sigma) && gaussian_sigma >= 0 && gaussian_sigma <= 255)) return "gaussian_sigma must be in [0, 255] levels";
  if (!(Finite(blur_sigma_px) && blur_sigma_px >= 0 && blur_sigma_px <= 20)) return "blur_sigma_px must be in [0, 20] pixels";
  if (!(Finite(gain_jitter) && gain_jitter >= 0 && gain_jitter <= 1)) return "gain_jitter must be in [0, 1]";
  return {};
}

CameraModel CameraPreset(const std::string& name) {
  CameraModel camera;
  camera.name = name;
  if (name == "xtion") {
    // Asus Xtion Pro Live / PrimeSense Carmine, VGA. fx = fy = 570.3422 px is the PrimeSense
    // default focal length of the OpenNI driver (ROS openni_camera), principal point at the
    // centre in OpenCV's convention ((640 - 1) / 2, (480 - 1) / 2). Depth is registered to
    // colour by the device, so one camera.
    camera.color = Intrinsics{640, 480, 570.3422, 570.3422, 319.5, 239.5};
    camera.separate_depth = false;
    // Kinect v1 / PrimeSense noise: depth steps 2.85e-3 z^2 (1/8 px disparity, f b ~ 43.8 px m;
    // Khoshelham & Elberink 2012), matched to the real PCL Kinect scene (docs/rendering.md);
    // OpenNI reports whole millimetres.
    camera.depth_noise = DepthNoiseOptions{};
    // Axial sigma 2.3e-3 z^2: fitted so that the residual of local plane fits (15 x 15 px
    // windows) matches the real PCL Kinect scene, 2.5e-3 z^2 at 0.6-1.6 m (docs/rendering.md);
    // Khoshelham & Elberink's 1.4-1.6e-3 z^2 leaves the simulated residual 30 % below the real one.
    camera.depth_noise.axial_sigma_coeff = 2.3e-3;
    camera.depth_noise.depth_unit = 0.001;
    // Projector 75 mm beside the IR camera (Khoshelham & Elberink 2012); the side (+x) is an
    // assumption: it puts the shadows to the left of objects.
    camera.depth_noise.shadow_baseline = 0.075;
    camera.depth_noise.min_range = 0.5;
    camera.depth_noise.max_range = 3.5;
    camera.color_noise = ColorNoiseOptions{};
    return camera;
  }
  if (name == "kg3") {
    // Kinova Gen3 vision module. Colour: OV5640 at 640x480; depth: Intel RealSense D410 at
    // 480x270. The intrinsics below are PLAUSIBLE values (consistent with the module's fields of
    // view, colour ~52 deg x 41 deg, depth ~71 deg x 44 deg), not a calibration of a real unit:
    // read a real arm's values from its Vision API (GetIntrinsicParameters) and override.
    camera.color = Intrinsics{640, 480, 653.7, 651.0, 319.5, 239.9};
    camera.separate_depth = true;
    camera.depth = Intrinsics{480, 270, 336.0, 336.0, 240.0, 135.0};
    // The depth sensor sits beside the colour sensor: x_in_color = x_in_depth + t, t = (-27.5, 0, 0) mm
    // (plausible baseline, not a calibration).
    camera.color_from_depth = Pose::Identity();
    camera.color_from_depth.translation() = Vec3d(-0.0275, 0.0, 0.0);
    // RealSense D4xx active stereo (Grunnet-Jepsen et al., Intel "Tuning depth cameras for best
    // performance", RMS error = z^2 * subpixel / (f b)): f = 336 px, b = 0.055 m (D410),
    // subpixel RMS 0.08 px gives sigma = 4.3e-3 z^2; disparity in 1/32 px steps gives depth steps
    // z^2 / (32 f b) = 1.7e-3 z^2; depth unit 1 mm. Stereo has fewer flying pixels than
    // structured light but loses depth at edges (occlusion) and on grazing surfaces.
    camera.depth_noise = DepthNoiseOptions{};
    camera.depth_noise.quantization_coeff = 1.7e-3;
    camera.depth_noise.axial_sigma_coeff = 4.3e-3;
    camera.depth_noise.lateral_sigma_px = 0.4;
    camera.depth_noise.grazing_dropout_deg = 75.0;
    camera.depth_noise.edge_dropout = 0.6;
    camera.depth_noise.flying_pixel_prob = 0.1;
    camera.depth_noise.hole_fraction = 0.003;
    camera.depth_noise.depth_unit = 0.001;
    // Depth is referenced to the left imager; the right imager 55 mm to its right (+x) cannot
    // see the strip left of foreground objects (Intel D4xx: the left invalid band and shadows).
    camera.depth_noise.shadow_baseline = 0.055;
    camera.depth_noise.min_range = 0.18;
    camera.depth_noise.max_range = 3.0;
    camera.color_noise = ColorNoiseOptions{};
    camera.color_noise.gaussian_sigma = 4.0;
    camera.color_noise.blur_sigma_px = 0.8;
    return camera;
  }
  Fail("CameraPreset: unknown camera '", name, "' (known: xtion, kg3)");
}

void ApplyDepthNoise(ImageF& depth, const Intrinsics& intrinsics, const DepthNoiseOptions& options, Rng& rng) {
  ApplyDepthNoise(depth, intrinsics, options, rng, nullptr);
}

void ApplyDepthNoise(ImageF& depth, const Intrinsics& intrinsics, const DepthNoiseOptions& options, Rng& rng,
                     const SurfaceMaps* surface) {
  RequireIdealDepth(depth, intrinsics, "ApplyDepthNoise");
  RequireValid(options, "ApplyDepthNoise: DepthNoiseOptions");
  const bool material = options.dark_dropout > 0.0 || options.specular_dropout > 0.0;
  if (material) {
    Require(surface != nullptr, "ApplyDepthNoise: dark_dropout or specular_dropout is set but no SurfaceMaps were given");
    for (const ImageF* m : {&surface->albedo, &surface->specularity}) {
      Require(m->width == depth.width && m->height == depth.height && m->channels == 1 &&
                  m->data.size() == depth.data.size(),
              "ApplyDepthNoise: surface map ", m->width, "x", m->height, "x", m->channels,
              " does not match the depth image ", depth.width, "x", depth.height, " (one channel expected)");
    }
  }
  const ImageF ideal = depth;
  const int w = ideal.width, h = ideal.height;
  const double jump = options.edge_jump_rel;

  // Depth discontinuities: a pixel next (4-neighbourhood) to background or to a depth jump larger
  // than edge_jump_rel * z. `far_neighbor` keeps the other side's depth for flying pixels.
  std::vector<std::uint8_t> edge(ideal.data.size(), 0);
  std::vector<float> other_side(ideal.data.size(), 0.0f);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float z = ideal.At(u, v);
      if (z <= 0.0f) continue;
      const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
      float best = 0.0f;
      bool is_edge = false;
      for (int i = 0; i < 4; ++i) {
        const int uu = u + du[i], vv = v + dv[i];
        if (!ideal.Contains(uu, vv)) continue;
        const float zz = ideal.At(uu, vv);
        if (zz <= 0.0f) {
          is_edge = true;
        } else if (std::abs(zz - z) > jump * z) {
          is_edge = true;
          if (std::abs(zz - z) > std::abs(best - z) || best == 0.0f) best = zz;
        }
      }
      edge[ideal.Index(u, v)] = is_edge ? 1 : 0;
      other_side[ideal.Index(u, v)] = best;
    }
  }

  // Occlusion shadow (structured light: Khoshelham & Elberink 2012, Sec. 2; stereo alike). With
  // the projector at (b, 0, 0) in the rectified depth camera, a pixel (u, v) at depth z is lit
  // from projector column u_p = u - fx b / z. An occluder of the projector's ray to it lies on
  // the same row towards the projector with the same u_p and a smaller z, so (for b > 0) pixel u
  // is in shadow when some pixel to its right has u_p(j) < u_p(u) - 0.5 px: scan each row from
  // the projector's side keeping the smallest u_p seen (mirrored for b < 0).
  std::vector<std::uint8_t> shadow(ideal.data.size(), 0);
  if (options.shadow_baseline != 0.0) {
    const double fb = intrinsics.fx * options.shadow_baseline;
    const bool right = fb > 0;
    for (int v = 0; v < h; ++v) {
      double extreme = right ? 1e300 : -1e300;
      for (int i = 0; i < w; ++i) {
        const int u = right ? w - 1 - i : i;
        const float z = ideal.At(u, v);
        if (z <= 0.0f) continue;
        const double up = u - fb / z;
        if (right ? up > extreme + 0.5 : up < extreme - 0.5) shadow[ideal.Index(u, v)] = 1;
        extreme = right ? std::min(extreme, up) : std::max(extreme, up);
      }
    }
  }

  NormalStream normal(rng);
  // Nguyen et al. 2012: grazing surfaces return no depth. cos(angle) from the depth gradient.
  const double cos_limit = std::cos(options.grazing_dropout_deg * M_PI / 180.0);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      // Lateral jitter: each pixel samples the ideal image at a jittered position (nearest).
      int su = u, sv = v;
      if (options.lateral_sigma_px > 0.0) {
        su = static_cast<int>(std::lround(u + options.lateral_sigma_px * normal.Next()));
        sv = static_cast<int>(std::lround(v + options.lateral_sigma_px * normal.Next()));
        su = std::clamp(su, 0, w - 1);
        sv = std::clamp(sv, 0, h - 1);
      }
      double z = ideal.At(su, sv);
      float& out = depth.At(u, v);
      if (z <= 0.0) {
        out = 0.0f;
        continue;
      }
      const std::size_t s = ideal.Index(su, sv);
      if (shadow[s]) {
        out = 0.0f;
        continue;
      }
      if (edge[s]) {
        if (rng.Uniform() < options.edge_dropout) {
          out = 0.0f;
          continue;
        }
        // Flying pixel: a mix of the two surfaces of the discontinuity (not against background).
        if (other_side[s] > 0.0f && rng.Uniform() < options.flying_pixel_prob) {
          z += rng.Uniform() * (other_side[s] - z);
        }
      } else if (options.grazing_dropout_deg < 90.0) {
        const double c = ViewCosine(ideal, intrinsics, edge, su, sv, jump);
        if (c >= 0.0 && c < cos_limit) {
          out = 0.0f;
          continue;
        }
      }
      // Axial noise grows with z^2 (Khoshelham & Elberink 2012, Eq. 9), drawn before the
      // disparity quantisation, as in the sensor.
      const double sigma = options.axial_sigma_offset + options.axial_sigma_coeff * z * z;
      if (sigma > 0.0) z += sigma * normal.Next();
      z = QuantizeDepth(z, options.quantization_coeff);
      if (options.depth_unit > 0.0) z = std::round(z / options.depth_unit) * options.depth_unit;
      out = (z >= options.min_range && z <= options.max_range) ? static_cast<float>(z) : 0.0f;
    }
  }

  if (options.far_edge_dropout > 0.0) FarEdgeBand(depth, ideal, options, rng);
  if (material) MaterialDropout(depth, *surface, options, rng);

  // Random holes: seeds (hole_fraction of the pixels) each clear a disc of random radius.
  const auto seeds = static_cast<std::size_t>(std::llround(options.hole_fraction * w * h));
  for (std::size_t i = 0; i < seeds; ++i) {
    const int cu = static_cast<int>(rng.Below(static_cast<std::uint32_t>(w)));
    const int cv = static_cast<int>(rng.Below(static_cast<std::uint32_t>(h)));
    const double r = rng.Uniform(0.5, options.hole_radius_px + 0.5);
    const int ri = static_cast<int>(std::ceil(r));
    for (int dv = -ri; dv <= ri; ++dv) {
      for (int du = -ri; du <= ri; ++du) {
        if (du * du + dv * dv <= r * r && depth.Contains(cu + du, cv + dv)) depth.At(cu + du, cv + dv) = 0.0f;
      }
    }
  }
}

void ApplyColorNoise(ImageU8& color, const ColorNoiseOptions& options, Rng& rng) {
  RequireValid(options, "ApplyColorNoise: ColorNoiseOptions");
  Require(color.width > 0 && color.height > 0 && color.channels >= 1 && color.channels <= 4,
          "ApplyColorNoise: image ", color.width, "x", color.height, "x", color.channels,
          " (non-empty, 1 to 4 channels expected)");
  Require(color.data.size() == static_cast<std::size_t>(color.width) * color.height * color.channels,
          "ApplyColorNoise: image data size does not match its width, height and channels");
  const int w = color.width, h = color.height, c = color.channels;
  const int row = w * c;
  // Optical blur: separable Gaussian, borders clamped. Horizontally blurred rows live in a ring
  // of 2 r + 1 rows, so the image is blurred, exposed and noised in one pass without image-sized
  // buffers (row v is written only after the rows up to v + r have been read).
  std::vector<float> kernel{1.0f};
  if (options.blur_sigma_px > 0.0) {
    const std::vector<double> kd = GaussianKernel(options.blur_sigma_px);
    kernel.assign(kd.begin(), kd.end());
  }
  const int radius = static_cast<int>(kernel.size() / 2);
  const int slots = 2 * radius + 1;
  std::vector<float> ring(static_cast<std::size_t>(slots) * row);
  std::vector<float> line(static_cast<std::size_t>(w + 2 * radius) * c);
  const auto slot = [&](int y) { return ring.data() + static_cast<std::size_t>(((y % slots) + slots) % slots) * row; };
  const auto blur_row = [&](int y) {  // horizontal pass of source row clamp(y) into slot(y)
    const std::uint8_t* src = color.data.data() + static_cast<std::size_t>(std::clamp(y, 0, h - 1)) * row;
    for (int u = -radius; u < w + radius; ++u) {
      const int uc = std::clamp(u, 0, w - 1);
      for (int ch = 0; ch < c; ++ch) line[(u + radius) * c + ch] = src[uc * c + ch];
    }
    float* dst = slot(y);
    for (int i = 0; i < row; ++i) {
      float sum = 0.0f;
      for (int t = 0; t < slots; ++t) sum += kernel[t] * line[i + t * c];
      dst[i] = sum;
    }
  };
  // Exposure: one gain per frame; then per-pixel sensor noise.
  const double gain = std::max(0.0, 1.0 + (options.gain_jitter > 0.0 ? rng.Normal(0.0, options.gain_jitter) : 0.0));
  NormalStream normal(rng);
  const bool noisy = options.gaussian_sigma > 0.0;
  std::vector<float> blurred(row);
  for (int y = -radius; y < radius; ++y) blur_row(y);
  for (int v = 0; v < h; ++v) {
    blur_row(v + radius);
    std::fill(blurred.begin(), blurred.end(), 0.0f);
    for (int t = -radius; t <= radius; ++t) {  // vertical pass
      const float* src = slot(v + t);
      const float k = kernel[t + radius];
      for (int i = 0; i < row; ++i) blurred[i] += k * src[i];
    }
    std::uint8_t* out = color.data.data() + static_cast<std::size_t>(v) * row;
    for (int i = 0; i < row; ++i) {
      double x = blurred[i] * gain;
      if (noisy) x += options.gaussian_sigma * normal.Next();
      // Round half up and clamp to 0..255 (x + 0.5 floors correctly once clamped non-negative).
      out[i] = static_cast<std::uint8_t>(static_cast<int>(std::min(255.0, std::max(0.0, x + 0.5))));
    }
  }
}

ImageF RegisterDepth(const ImageF& depth, const Intrinsics& depth_intrinsics, const Intrinsics& color_intrinsics,
                     const Pose& color_from_depth) {
  RequireIdealDepth(depth, depth_intrinsics, "RegisterDepth");
  const std::string why = color_intrinsics.Check();
  Require(why.empty(), "RegisterDepth: invalid colour intrinsics: ", why);
  Require(color_from_depth.matrix().allFinite(), "RegisterDepth: color_from_depth is not finite");
  const Intrinsics& kd = depth_intrinsics;
  const Intrinsics& kc = color_intrinsics;
  ImageF out(kc.width, kc.height, 1, 0.0f);
  // Each depth pixel is a small square at its depth: its four corners (u +- 0.5, v +- 0.5) are
  // moved into the colour camera, and every colour pixel whose centre falls inside their
  // bounding box (half-open, so neighbouring squares neither overlap nor leave gaps) receives
  // the colour-frame z of the pixel centre, nearest first (z-buffer).
  for (int v = 0; v < kd.height; ++v) {
    for (int u = 0; u < kd.width; ++u) {
      const double z = depth.At(u, v);
      if (z <= 0.0) continue;
      const Vec3d q = color_from_depth * kd.Backproject(u, v, z);
      if (q.z() <= 0.0) continue;
      double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
      bool behind = false;
      for (int corner = 0; corner < 4; ++corner) {
        const double cu = u + ((corner & 1) ? 0.5 : -0.5), cv = v + ((corner & 2) ? 0.5 : -0.5);
        const Vec3d p = color_from_depth * kd.Backproject(cu, cv, z);
        if (p.z() <= 0.0) {
          behind = true;
          break;
        }
        const Vec2d uv = kc.Project(p);
        umin = std::min(umin, uv.x());
        umax = std::max(umax, uv.x());
        vmin = std::min(vmin, uv.y());
        vmax = std::max(vmax, uv.y());
      }
      // A footprint this large only comes from points grazing the colour camera's plane: skip
      // it rather than flood the image (and bound the work per pixel).
      if (behind || umax - umin > 64.0 || vmax - vmin > 64.0) continue;
      const int u0 = std::max(0, static_cast<int>(std::ceil(umin)));
      const int u1 = std::min(kc.width - 1, static_cast<int>(std::ceil(umax)) - 1);
      const int v0 = std::max(0, static_cast<int>(std::ceil(vmin)));
      const int v1 = std::min(kc.height - 1, static_cast<int>(std::ceil(vmax)) - 1);
      const auto zc = static_cast<float>(q.z());
      for (int y = v0; y <= v1; ++y) {
        for (int x = u0; x <= u1; ++x) {
          float& d = out.At(x, y);
          if (d == 0.0f || zc < d) d = zc;
        }
      }
    }
  }
  return out;
}

}  // namespace pickpose
