// Tests of the RGB-D sensor models: quantisation steps (analytic and against a real Kinect
// scene), noise statistics, edge and grazing behaviour, registration, determinism, bad input.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "pickpose/core/error.h"
#include "pickpose/render/sensor.h"
#ifdef PICKPOSE_RENDER_TEST_HAS_IO
#include "pickpose/io/mesh_io.h"
#endif

namespace pickpose {
namespace {

// The real Kinect scene of the PCL test data (../shared/data/pcl), read once; null, with `why`
// set, when the io module is not built or the file is absent.
const PointCloud* RealKinectScene(std::string* why) {
  const std::string path = std::string(PICKPOSE_SHARED_DATA) + "/pcl/milk_cartoon_all_small_clorox.pcd";
#ifndef PICKPOSE_RENDER_TEST_HAS_IO
  *why = "the io module (ReadPcd) is not built, cannot read " + path;
  return nullptr;
#else
  static const PointCloud scene = std::ifstream(path).good() ? ReadPcd(path) : PointCloud{};
  if (scene.empty()) *why = "real scene absent: " + path;
  return scene.empty() ? nullptr : &scene;
#endif
}

// Everything off: the sensor returns its input.
DepthNoiseOptions Quiet() {
  DepthNoiseOptions o;
  o.quantization_coeff = 0;
  o.axial_sigma_coeff = 0;
  o.axial_sigma_offset = 0;
  o.lateral_sigma_px = 0;
  o.grazing_dropout_deg = 90;
  o.edge_dropout = 0;
  o.flying_pixel_prob = 0;
  o.hole_fraction = 0;
  o.shadow_baseline = 0;
  o.depth_unit = 0;
  o.min_range = 0;
  o.max_range = 100;
  return o;
}

Intrinsics Vga() { return Intrinsics{640, 480, 570.3422, 570.3422, 319.5, 239.5}; }

// Depth ramp: row v has z = z0 + (z1 - z0) v / (h - 1), constant along each row.
ImageF Ramp(const Intrinsics& k, double z0, double z1) {
  ImageF d(k.width, k.height, 1);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) d.At(u, v) = static_cast<float>(z0 + (z1 - z0) * v / (k.height - 1));
  return d;
}

// Adjacent differences of the sorted distinct positive values, keyed by their midpoint.
std::vector<std::pair<double, double>> Steps(const std::vector<float>& values) {
  std::set<float> distinct;
  for (float z : values)
    if (std::isfinite(z) && z > 0) distinct.insert(z);
  std::vector<std::pair<double, double>> steps;
  for (auto it = distinct.begin(), next = std::next(distinct.begin()); next != distinct.end(); ++it, ++next) {
    steps.emplace_back(0.5 * (*it + *next), *next - *it);
  }
  return steps;
}

[[maybe_unused]] double Median(std::vector<double> x) {
  if (x.empty()) return std::nan("");
  std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
  return x[x.size() / 2];
}

TEST(DepthNoiseTest, QuietOptionsReturnTheInput) {
  const Intrinsics k = Vga();
  ImageF d = Ramp(k, 0.8, 1.6);
  const ImageF ideal = d;
  Rng rng(1);
  ApplyDepthNoise(d, k, Quiet(), rng);
  EXPECT_EQ(d.data, ideal.data);
}

// PrimeSense disparity quantisation: steps of 2.85e-3 z^2 m, i.e. 5.9 mm at 1.44 m.
TEST(DepthNoiseTest, QuantisationStepAt144mIs5point9mm) {
  const Intrinsics k = Vga();
  ImageF d = Ramp(k, 1.40, 1.48);
  DepthNoiseOptions o = Quiet();
  o.quantization_coeff = 2.85e-3;
  Rng rng(2);
  ApplyDepthNoise(d, k, o, rng);
  bool found = false;
  for (const auto& [z, step] : Steps(d.data)) {
    EXPECT_NEAR(step, 2.85e-3 * z * z, 0.02 * step) << "at z = " << z;
    if (std::abs(z - 1.44) < 0.004) {
      EXPECT_NEAR(step, 5.9e-3, 0.1e-3);
      found = true;
    }
  }
  EXPECT_TRUE(found) << "no quantisation step near 1.44 m";
}

// The Xtion preset's steps at 1-1.5 m against the real Kinect scene of the PCL test data.
TEST(DepthNoiseTest, XtionStepsMatchTheRealKinectScene) {
  std::string why;
  const PointCloud* real_scene = RealKinectScene(&why);
  if (!real_scene) GTEST_SKIP() << why;
  const PointCloud& scene = *real_scene;
  std::vector<float> real_z;
  for (const Vec3f& p : scene.points)
    if (p.allFinite()) real_z.push_back(p.z());
  ASSERT_GT(real_z.size(), 100000u);
  const Intrinsics k = Vga();
  ImageF d = Ramp(k, 0.95, 1.55);
  DepthNoiseOptions o = CameraPreset("xtion").depth_noise;
  const double q = o.quantization_coeff;
  o.axial_sigma_coeff = 0;
  o.lateral_sigma_px = 0;
  o.edge_dropout = 0;
  o.hole_fraction = 0;
  o.shadow_baseline = 0;
  o.grazing_dropout_deg = 90;
  Rng rng(3);
  ApplyDepthNoise(d, k, o, rng);
  const auto real = Steps(real_z), simulated = Steps(d.data);
  for (double lo = 1.0; lo < 1.45; lo += 0.1) {
    std::vector<double> r, s;
    for (const auto& [z, step] : real)
      if (z >= lo && z < lo + 0.1) r.push_back(step / (z * z));
    for (const auto& [z, step] : simulated)
      if (z >= lo && z < lo + 0.1) s.push_back(step / (z * z));
    ASSERT_GE(r.size(), 5u) << "too few distinct real depths in [" << lo << ", " << lo + 0.1 << ") m";
    ASSERT_GE(s.size(), 5u);
    const double real_coeff = Median(r), sim_coeff = Median(s);
    std::cout << "z in [" << lo << ", " << lo + 0.1 << "): real step " << real_coeff << " z^2, simulated "
              << sim_coeff << " z^2 (model " << q << ")\n";
    EXPECT_NEAR(sim_coeff / real_coeff, 1.0, 0.2) << "at z in [" << lo << ", " << lo + 0.1 << ") m";
  }
}

// Residual standard deviation / z^2 of least-squares planes z = a + b u + c v fitted to 15 x 15
// pixel windows with at least 95 % valid pixels, as (mean z, value) pairs.
[[maybe_unused]] std::vector<std::pair<double, double>> WindowResiduals(const ImageF& d, int n = 15) {
  std::vector<std::pair<double, double>> out;
  for (int v0 = 0; v0 + n <= d.height; v0 += n) {
    for (int u0 = 0; u0 + n <= d.width; u0 += n) {
      Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
      Eigen::Vector3d b = Eigen::Vector3d::Zero();
      double zz = 0, sz = 0;
      int count = 0;
      for (int v = v0; v < v0 + n; ++v)
        for (int u = u0; u < u0 + n; ++u) {
          const double z = d.At(u, v);
          if (!(z > 0)) continue;
          const Eigen::Vector3d x(1.0, u - u0, v - v0);
          a += x * x.transpose();
          b += z * x;
          zz += z * z;
          sz += z;
          ++count;
        }
      if (count < 0.95 * n * n) continue;
      const Eigen::Vector3d p = a.ldlt().solve(b);
      const double sd = std::sqrt(std::max(0.0, (zz - p.dot(b)) / (count - 3)));
      const double mean = sz / count;
      out.emplace_back(mean, sd / (mean * mean));
    }
  }
  return out;
}

// The Xtion preset's noise against the real Kinect scene: median plane-fit residual / z^2 over
// 0.6-1.6 m (a table, boxes and a carton in the real scene; a tilted plane in simulation).
TEST(DepthNoiseTest, XtionNoiseMatchesTheRealKinectScene) {
  std::string why;
  const PointCloud* real_scene = RealKinectScene(&why);
  if (!real_scene) GTEST_SKIP() << why;
  const PointCloud& scene = *real_scene;
  ASSERT_EQ(scene.width, 640);
  ASSERT_EQ(scene.height, 480);
  ImageF real(640, 480, 1);
  for (std::size_t i = 0; i < scene.size(); ++i)
    real.data[i] = scene.points[i].allFinite() ? scene.points[i].z() : 0.0f;
  const CameraModel cam = CameraPreset("xtion");
  const Intrinsics& k = cam.color;
  ImageF sim(k.width, k.height, 1);
  const Vec3d n(0, std::sin(0.5), -std::cos(0.5));  // a table seen obliquely, 0.8 to 1.6 m
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const double z = n.dot(Vec3d(0, 0, 1.1)) / n.dot(Vec3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0));
      sim.At(u, v) = static_cast<float>(z);
    }
  Rng rng(11);
  ApplyDepthNoise(sim, k, cam.depth_noise, rng);
  const auto median_in_range = [](const std::vector<std::pair<double, double>>& r) {
    std::vector<double> x;
    for (const auto& [z, value] : r)
      if (z >= 0.6 && z < 1.6) x.push_back(value);
    EXPECT_GE(x.size(), 50u);
    return Median(x);
  };
  const auto real_windows = WindowResiduals(real), sim_windows = WindowResiduals(sim);
  for (double lo = 0.6; lo < 1.55; lo += 0.2) {
    std::vector<double> r, s;
    for (const auto& [z, value] : real_windows)
      if (z >= lo && z < lo + 0.2) r.push_back(value);
    for (const auto& [z, value] : sim_windows)
      if (z >= lo && z < lo + 0.2) s.push_back(value);
    std::cout << "z in [" << lo << ", " << lo + 0.2 << "): real " << Median(r) << " z^2 (" << r.size()
              << " windows), simulated " << Median(s) << " z^2 (" << s.size() << " windows)\n";
  }
  const double real_value = median_in_range(real_windows);
  const double sim_value = median_in_range(sim_windows);
  std::cout << "plane-fit residual / z^2: real " << real_value << ", simulated " << sim_value << "\n";
  EXPECT_NEAR(sim_value / real_value, 1.0, 0.2);
}

// Axial noise: the standard deviation of a flat, fronto-parallel plane is sigma = coeff z^2.
TEST(DepthNoiseTest, AxialNoiseStandardDeviationFollowsTheModel) {
  const Intrinsics k = Vga();
  for (double z : {1.0, 2.0}) {
    ImageF d(k.width, k.height, 1, static_cast<float>(z));
    DepthNoiseOptions o = Quiet();
    o.axial_sigma_coeff = 1.4e-3;
    o.lateral_sigma_px = 0.5;  // a flat fronto-parallel plane is unchanged by lateral jitter
    Rng rng(4);
    ApplyDepthNoise(d, k, o, rng);
    double sum = 0, sum2 = 0;
    for (float x : d.data) {
      sum += x - z;
      sum2 += (x - z) * (x - z);
    }
    const double n = static_cast<double>(d.data.size());
    const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    const double expected = 1.4e-3 * z * z;
    EXPECT_NEAR(sd, expected, 0.02 * expected) << "at z = " << z;
    EXPECT_NEAR(mean, 0.0, 5.0 * expected / std::sqrt(n));
  }
}

// Two planes with a step: edge pixels drop out, or become flying pixels between the surfaces.
TEST(DepthNoiseTest, EdgesDropOrFly) {
  const Intrinsics k = Vga();
  ImageF step(k.width, k.height, 1);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) step.At(u, v) = u < 320 ? 1.0f : 1.5f;
  DepthNoiseOptions o = Quiet();
  o.edge_dropout = 1.0;
  ImageF d = step;
  Rng rng(5);
  ApplyDepthNoise(d, k, o, rng);
  for (int v = 0; v < k.height; ++v) {
    EXPECT_EQ(d.At(319, v), 0.0f);
    EXPECT_EQ(d.At(320, v), 0.0f);
    EXPECT_EQ(d.At(318, v), 1.0f);
    EXPECT_EQ(d.At(321, v), 1.5f);
  }
  o.edge_dropout = 0.0;
  o.flying_pixel_prob = 1.0;
  d = step;
  ApplyDepthNoise(d, k, o, rng);
  int between = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u : {319, 320}) {
      EXPECT_GE(d.At(u, v), 1.0f);
      EXPECT_LE(d.At(u, v), 1.5f);
      between += d.At(u, v) > 1.01f && d.At(u, v) < 1.49f;
    }
  }
  EXPECT_GT(between, 800);  // nearly all 960 edge pixels lie between the surfaces
}

// A box face at 1.0 m in front of a wall at 1.5 m: with the projector 75 mm to the right, the
// wall is in shadow over fx b (1/1.0 - 1/1.5) = 14.3 px to the left of the box, nowhere else.
TEST(DepthNoiseTest, OcclusionShadowLeftOfForeground) {
  const Intrinsics k = Vga();
  ImageF scene(k.width, k.height, 1, 1.5f);
  for (int v = 200; v < 280; ++v)
    for (int u = 300; u < 400; ++u) scene.At(u, v) = 1.0f;
  DepthNoiseOptions o = Quiet();
  o.shadow_baseline = 0.075;
  const double width = k.fx * 0.075 * (1.0 / 1.0 - 1.0 / 1.5);
  ImageF d = scene;
  Rng rng(10);
  ApplyDepthNoise(d, k, o, rng);
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const bool box_row = v >= 200 && v < 280;
      // Wall pixel u is lit from u - fx b / 1.5; the box's left edge (u = 300, z = 1) from
      // 300 - fx b: the wall is shadowed when its projector column lies inside the box's.
      const double up = u - k.fx * 0.075 / 1.5;
      const bool expected_shadow = box_row && u < 300 && up > 300 - k.fx * 0.075 + 0.5;
      if (expected_shadow) {
        EXPECT_EQ(d.At(u, v), 0.0f) << u << "," << v;
      } else {
        EXPECT_EQ(d.At(u, v), scene.At(u, v)) << u << "," << v;
      }
    }
  }
  int shadow = 0;
  for (int u = 0; u < k.width; ++u) shadow += d.At(u, 240) == 0.0f;
  EXPECT_NEAR(shadow, width - 0.5, 1.0);  // 0.5 px tolerance of the scan
  // Mirrored baseline: the shadow moves to the right of the box.
  o.shadow_baseline = -0.075;
  d = scene;
  ApplyDepthNoise(d, k, o, rng);
  EXPECT_EQ(d.At(295, 240), 1.5f);
  EXPECT_EQ(d.At(405, 240), 0.0f);
}

// Far-side edge band: with probability 1, exactly the wall pixels within 1..far_edge_width_px
// (4-connected) of the box are lost; none on the box (the near side), none elsewhere.
TEST(DepthNoiseTest, FarEdgeBandOnlyOnTheFarSideOfJumps) {
  const Intrinsics k = Vga();
  ImageF scene(k.width, k.height, 1, 1.5f);
  for (int v = 200; v < 280; ++v)
    for (int u = 300; u < 400; ++u) scene.At(u, v) = 1.0f;
  DepthNoiseOptions o = Quiet();
  o.far_edge_dropout = 1.0;
  o.far_edge_width_px = 3.0;
  ImageF d = scene;
  Rng rng(12);
  ApplyDepthNoise(d, k, o, rng);
  int lost = 0;
  std::set<int> widths;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      // 4-connected distance from the wall pixel to the box (1 = touching).
      const int du = u < 300 ? 300 - u : (u >= 400 ? u - 399 : 0), dv = v < 200 ? 200 - v : (v >= 280 ? v - 279 : 0);
      const bool box = du == 0 && dv == 0;
      if (d.At(u, v) == 0.0f) {
        ++lost;
        EXPECT_FALSE(box) << "near side lost at " << u << "," << v;
        EXPECT_LE(du + dv, 3) << u << "," << v;
      } else {
        EXPECT_EQ(d.At(u, v), scene.At(u, v));
        if (!box && du + dv == 1) ADD_FAILURE() << "pixel touching the box kept at " << u << "," << v;
      }
    }
  }
  // The band's width varies along the edge between 1 and 3 px.
  for (int v = 210; v < 270; ++v) {
    int w = 0;
    while (w < 5 && d.At(299 - w, v) == 0.0f) ++w;
    widths.insert(w);
  }
  EXPECT_GT(widths.size(), 1u);
  EXPECT_GE(*widths.begin(), 1);
  EXPECT_LE(*widths.rbegin(), 3);
  EXPECT_GT(lost, 2 * (100 + 80));
  // Probability 0.5: about half of the band.
  o.far_edge_dropout = 0.5;
  ImageF h = scene;
  ApplyDepthNoise(h, k, o, rng);
  int half = 0;
  for (float z : h.data) half += z == 0.0f;
  EXPECT_NEAR(half, 0.5 * lost, 0.15 * lost);
}

SurfaceMaps Maps(int w, int h, float albedo, float specularity) {
  return SurfaceMaps{ImageF(w, h, 1, albedo), ImageF(w, h, 1, specularity)};
}

double LostFraction(const ImageF& d, int u0, int u1) {
  int lost = 0, n = 0;
  for (int v = 0; v < d.height; ++v)
    for (int u = u0; u < u1; ++u) ++n, lost += d.At(u, v) == 0.0f;
  return static_cast<double>(lost) / n;
}

// Dark-surface dropout: probability dark_dropout at albedo 0, falling linearly to 0 at
// dark_albedo; specular dropout proportional to the specularity; both in blobs, not single pixels.
TEST(DepthNoiseTest, DarkAndShinySurfacesLoseDepth) {
  const Intrinsics k = Vga();
  const ImageF plane(k.width, k.height, 1, 1.0f);
  DepthNoiseOptions o = Quiet();
  o.dark_dropout = 0.9;
  o.dark_albedo = 0.2;
  SurfaceMaps maps = Maps(k.width, k.height, 0.9f, 0.0f);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      if (u < 200) maps.albedo.At(u, v) = 0.0f;                  // black
      else if (u < 400) maps.albedo.At(u, v) = 0.1f;             // dark grey: half of dark_dropout
    }
  ImageF d = plane;
  Rng rng(13);
  ApplyDepthNoise(d, k, o, rng, &maps);
  EXPECT_NEAR(LostFraction(d, 0, 200), 0.9, 0.05);
  EXPECT_NEAR(LostFraction(d, 200, 400), 0.45, 0.06);
  EXPECT_EQ(LostFraction(d, 400, 640), 0.0);
  // Blobs: a lost pixel's right neighbour is lost far more often than the base rate.
  int pairs = 0, both = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 200; u < 399; ++u)
      if (d.At(u, v) == 0.0f) ++pairs, both += d.At(u + 1, v) == 0.0f;
  EXPECT_GT(static_cast<double>(both) / pairs, 0.6);
  // Specular dropout.
  DepthNoiseOptions s = Quiet();
  s.specular_dropout = 0.6;
  SurfaceMaps shiny = Maps(k.width, k.height, 0.9f, 0.0f);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < 320; ++u) shiny.specularity.At(u, v) = 1.0f;
  ImageF e = plane;
  ApplyDepthNoise(e, k, s, rng, &shiny);
  EXPECT_NEAR(LostFraction(e, 0, 320), 0.6, 0.06);
  EXPECT_EQ(LostFraction(e, 320, 640), 0.0);
}

// The new effects are off by default: the overload with surface maps gives the same depth and
// leaves the Rng in the same state as the old one, for every preset.
TEST(DepthNoiseTest, ClutterEffectsOffByDefaultAndRngUnchanged) {
  const DepthNoiseOptions defaults;
  EXPECT_EQ(defaults.far_edge_dropout, 0.0);
  EXPECT_EQ(defaults.dark_dropout, 0.0);
  EXPECT_EQ(defaults.specular_dropout, 0.0);
  for (const char* name : {"xtion", "kg3"}) {
    const CameraModel cam = CameraPreset(name);
    const Intrinsics& k = cam.separate_depth ? cam.depth : cam.color;
    EXPECT_EQ(cam.depth_noise.far_edge_dropout, 0.0) << name;
    EXPECT_EQ(cam.depth_noise.dark_dropout, 0.0) << name;
    EXPECT_EQ(cam.depth_noise.specular_dropout, 0.0) << name;
    ImageF scene = Ramp(k, 0.8, 1.6);
    for (int v = k.height / 3; v < k.height / 2; ++v)
      for (int u = k.width / 3; u < k.width / 2; ++u) scene.At(u, v) = 0.7f;
    ImageF a = scene, b = scene;
    Rng ra(5), rb(5);
    const SurfaceMaps maps = Maps(k.width, k.height, 0.0f, 1.0f);
    ApplyDepthNoise(a, k, cam.depth_noise, ra);
    ApplyDepthNoise(b, k, cam.depth_noise, rb, &maps);
    EXPECT_TRUE(a.data == b.data) << name;
    EXPECT_EQ(ra.Next(), rb.Next()) << name;
  }
}

TEST(DepthNoiseTest, MaterialDropoutNeedsMatchingMaps) {
  const Intrinsics k = Vga();
  ImageF d(k.width, k.height, 1, 1.0f);
  DepthNoiseOptions o = Quiet();
  o.dark_dropout = 0.5;
  Rng rng(1);
  EXPECT_THROW(ApplyDepthNoise(d, k, o, rng), Error);
  const SurfaceMaps small = Maps(320, 240, 0.0f, 0.0f);
  EXPECT_THROW(ApplyDepthNoise(d, k, o, rng, &small), Error);
  o.dark_dropout = 1.5;
  EXPECT_FALSE(o.Check().empty());
  o.dark_dropout = 0.5;
  o.far_edge_width_px = 0.5;
  EXPECT_FALSE(o.Check().empty());
}

// A plane seen at 85 degrees gives no depth; at 45 degrees it is kept.
TEST(DepthNoiseTest, GrazingSurfacesDropOut) {
  const Intrinsics k = Vga();
  for (double tilt_deg : {45.0, 85.0}) {
    // Plane through (0, 0, 1) with normal (0, sin t, -cos t): z(v) along each ray.
    const double t = tilt_deg * M_PI / 180.0;
    const Vec3d n(0, std::sin(t), -std::cos(t));
    ImageF d(k.width, k.height, 1);
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const Vec3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        const double z = n.dot(Vec3d(0, 0, 1)) / n.dot(ray);
        d.At(u, v) = (z > 0 && z < 20) ? static_cast<float>(z) : 0.0f;
      }
    DepthNoiseOptions o = Quiet();
    o.grazing_dropout_deg = 78;
    Rng rng(6);
    ApplyDepthNoise(d, k, o, rng);
    // Check a central patch, where the viewing angle is close to the tilt.
    int kept = 0, total = 0;
    for (int v = 230; v < 250; ++v)
      for (int u = 310; u < 330; ++u) {
        ++total;
        kept += d.At(u, v) > 0;
      }
    if (tilt_deg < 78) {
      EXPECT_EQ(kept, total);
    } else {
      EXPECT_EQ(kept, 0);
    }
  }
}

TEST(DepthNoiseTest, RangeLimitsAndHoles) {
  const Intrinsics k = Vga();
  ImageF d = Ramp(k, 0.2, 5.0);
  DepthNoiseOptions o = Quiet();
  o.min_range = 0.5;
  o.max_range = 3.5;
  Rng rng(7);
  ApplyDepthNoise(d, k, o, rng);
  const ImageF ideal = Ramp(k, 0.2, 5.0);
  for (std::size_t i = 0; i < d.data.size(); ++i) {
    const float z = ideal.data[i];
    if (z < 0.5f || z > 3.5f) {
      EXPECT_EQ(d.data[i], 0.0f);
    } else {
      EXPECT_EQ(d.data[i], z);
    }
  }
  // Holes: about hole_fraction seeds each clearing a few pixels.
  d = ImageF(k.width, k.height, 1, 1.0f);
  o = Quiet();
  o.hole_fraction = 0.002;
  o.hole_radius_px = 2.0;
  ApplyDepthNoise(d, k, o, rng);
  const auto zeros = std::count(d.data.begin(), d.data.end(), 0.0f);
  const double seeds = 0.002 * k.width * k.height;  // 614
  EXPECT_GT(zeros, seeds);
  EXPECT_LT(zeros, seeds * 14);  // at most a disc of radius 2.5 (~21 px) each, most smaller
}

// A scene with steps, a slope and background, through a full preset.
ImageF TestScene(const Intrinsics& k) {
  ImageF d(k.width, k.height, 1);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      float z = 1.2f + 0.0005f * v;
      if (u > 200 && u < 400 && v > 100 && v < 300) z = 0.9f;
      if (u < 40) z = 0.0f;
      d.At(u, v) = z;
    }
  return d;
}

TEST(DepthNoiseTest, DeterministicForTheSameSeed) {
  for (const std::string name : {"xtion", "kg3"}) {
    const CameraModel cam = CameraPreset(name);
    const Intrinsics k = cam.separate_depth ? cam.depth : cam.color;
    ImageF a = TestScene(k), b = TestScene(k), c = TestScene(k);
    Rng ra(42), rb(42), rc(43);
    ApplyDepthNoise(a, k, cam.depth_noise, ra);
    ApplyDepthNoise(b, k, cam.depth_noise, rb);
    ApplyDepthNoise(c, k, cam.depth_noise, rc);
    EXPECT_EQ(a.data, b.data) << name;
    EXPECT_NE(a.data, c.data) << name;
    ImageU8 ca(64, 48, 3, 128), cb(64, 48, 3, 128);
    ApplyColorNoise(ca, cam.color_noise, ra);
    ApplyColorNoise(cb, cam.color_noise, rb);
    EXPECT_EQ(ca.data, cb.data) << name;
  }
}

TEST(DepthNoiseTest, BadInputThrows) {
  const Intrinsics k = Vga();
  Rng rng(8);
  ImageF d = Ramp(k, 1, 2);
  d.At(5, 5) = std::nanf("");
  EXPECT_THROW(ApplyDepthNoise(d, k, DepthNoiseOptions{}, rng), Error);
  d = Ramp(k, 1, 2);
  d.At(7, 5) = -1.0f;
  EXPECT_THROW(ApplyDepthNoise(d, k, DepthNoiseOptions{}, rng), Error);
  ImageF small(320, 240, 1, 1.0f);
  EXPECT_THROW(ApplyDepthNoise(small, k, DepthNoiseOptions{}, rng), Error);
  DepthNoiseOptions o;
  o.edge_dropout = 1.5;
  EXPECT_NE(o.Check(), "");
  d = Ramp(k, 1, 2);
  EXPECT_THROW(ApplyDepthNoise(d, k, o, rng), Error);
  EXPECT_THROW(ApplyDepthNoise(d, Intrinsics{}, DepthNoiseOptions{}, rng), Error);
  ImageU8 empty;
  EXPECT_THROW(ApplyColorNoise(empty, ColorNoiseOptions{}, rng), Error);
  EXPECT_THROW(CameraPreset("kinect9"), Error);
}

TEST(ColorNoiseTest, StatisticsAndBlur) {
  ImageU8 img(200, 200, 3, 128);
  ColorNoiseOptions o;
  o.gaussian_sigma = 3.0;
  o.blur_sigma_px = 0.0;
  o.gain_jitter = 0.0;
  Rng rng(9);
  ApplyColorNoise(img, o, rng);
  double sum = 0, sum2 = 0;
  for (auto x : img.data) {
    sum += x - 128.0;
    sum2 += (x - 128.0) * (x - 128.0);
  }
  const double n = static_cast<double>(img.data.size());
  // Rounding to integers adds 1/12 of a level^2 of variance.
  EXPECT_NEAR(std::sqrt(sum2 / n), std::sqrt(9.0 + 1.0 / 12.0), 0.05);
  EXPECT_NEAR(sum / n, 0.0, 0.05);
  // Blur spreads an impulse and keeps its energy (away from the borders).
  ImageU8 dot(41, 41, 1, 0);
  dot.At(20, 20) = 250;
  o.gaussian_sigma = 0;
  o.blur_sigma_px = 1.0;
  ApplyColorNoise(dot, o, rng);
  int total = 0;
  for (auto x : dot.data) total += x;
  EXPECT_NEAR(total, 250, 10);
  EXPECT_LT(dot.At(20, 20), 60);
  EXPECT_GT(dot.At(21, 20), 10);
  EXPECT_EQ(dot.At(21, 20), dot.At(19, 20));
  EXPECT_EQ(dot.At(20, 21), dot.At(21, 20));
}

// The one-pass ring-buffer blur agrees with a plain two-pass reference (borders clamped).
TEST(ColorNoiseTest, BlurMatchesReference) {
  Rng rng(12);
  ImageU8 img(37, 23, 3);
  for (auto& x : img.data) x = static_cast<std::uint8_t>(rng.Below(256));
  for (double sigma : {0.6, 1.7}) {
    const int radius = static_cast<int>(std::ceil(3.0 * sigma));
    std::vector<double> k(2 * radius + 1);
    double sum = 0;
    for (int i = -radius; i <= radius; ++i) sum += k[i + radius] = std::exp(-0.5 * i * i / (sigma * sigma));
    for (double& x : k) x /= sum;
    std::vector<double> tmp(img.data.size()), ref(img.data.size());
    for (int v = 0; v < img.height; ++v)
      for (int u = 0; u < img.width; ++u)
        for (int c = 0; c < 3; ++c) {
          double s = 0;
          for (int i = -radius; i <= radius; ++i) s += k[i + radius] * img.At(std::clamp(u + i, 0, img.width - 1), v, c);
          tmp[img.Index(u, v, c)] = s;
        }
    for (int v = 0; v < img.height; ++v)
      for (int u = 0; u < img.width; ++u)
        for (int c = 0; c < 3; ++c) {
          double s = 0;
          for (int i = -radius; i <= radius; ++i) s += k[i + radius] * tmp[img.Index(u, std::clamp(v + i, 0, img.height - 1), c)];
          ref[img.Index(u, v, c)] = s;
        }
    ImageU8 out = img;
    ColorNoiseOptions o;
    o.gaussian_sigma = 0;
    o.gain_jitter = 0;
    o.blur_sigma_px = sigma;
    ApplyColorNoise(out, o, rng);
    for (std::size_t i = 0; i < ref.size(); ++i) ASSERT_NEAR(out.data[i], ref[i], 0.51) << "sigma " << sigma << " at " << i;
  }
}

// With identical cameras and no baseline, registration is the identity.
TEST(RegisterDepthTest, IdentityWhenCamerasCoincide) {
  const Intrinsics k = Vga();
  const ImageF d = TestScene(k);
  const ImageF r = RegisterDepth(d, k, k, Pose::Identity());
  EXPECT_EQ(r.data, d.data);
}

// The kg3 preset: a plane in front of the depth sensor lands in the colour image shifted by the
// baseline; a single depth pixel lands where its 3-D point projects.
TEST(RegisterDepthTest, KinovaBaselineShiftsThePlane) {
  const CameraModel cam = CameraPreset("kg3");
  ASSERT_TRUE(cam.separate_depth);
  const ImageF plane(cam.depth.width, cam.depth.height, 1, 1.0f);
  const ImageF r = RegisterDepth(plane, cam.depth, cam.color, cam.color_from_depth);
  ASSERT_EQ(r.width, cam.color.width);
  ASSERT_EQ(r.height, cam.color.height);
  int covered = 0;
  for (float z : r.data) {
    if (z == 0) continue;
    ++covered;
    EXPECT_NEAR(z, 1.0f, 1e-6f);
  }
  // The depth camera's wider field of view (71 deg vs 52 deg) covers the whole colour image even
  // after the 27.5 mm shift, and the footprint splats leave no gaps.
  EXPECT_EQ(covered, cam.color.width * cam.color.height);
  ImageF one(cam.depth.width, cam.depth.height, 1, 0.0f);
  one.At(100, 50) = 0.8f;
  const ImageF s = RegisterDepth(one, cam.depth, cam.color, cam.color_from_depth);
  const Vec2d uv = cam.color.Project(cam.color_from_depth * cam.depth.Backproject(100, 50, 0.8));
  EXPECT_NEAR(s.At(static_cast<int>(std::lround(uv.x())), static_cast<int>(std::lround(uv.y()))), 0.8f, 1e-6f);
  int lit = 0;
  for (float z : s.data) lit += z > 0;
  // One depth pixel covers (653.7 / 336)^2 = 3.8 colour pixels.
  EXPECT_GE(lit, 2);
  EXPECT_LE(lit, 6);
}

// Nearest surface wins where two depth pixels land on the same colour pixel.
TEST(RegisterDepthTest, ZBufferKeepsTheNearest) {
  const Intrinsics k{64, 48, 60.0, 60.0, 31.5, 23.5};
  ImageF d(64, 48, 1, 2.0f);
  for (int v = 0; v < 48; ++v)
    for (int u = 30; u < 34; ++u) d.At(u, v) = 0.5f;
  Pose color_from_depth = Pose::Identity();
  color_from_depth.translation() = Vec3d(0.05, 0, 0);  // near pixels shift by 6 px, far by 1.5 px
  const ImageF r = RegisterDepth(d, k, k, color_from_depth);
  for (int u = 36; u < 40; ++u) EXPECT_FLOAT_EQ(r.At(u, 20), 0.5f) << u;
}

// Visit lists every field once (the config files and `pickpose config --print` rely on it).
struct NameCollector {
  std::vector<std::string> names;
  template <class T>
  void operator()(const char* name, T&, const char* unit, const char* doc) {
    names.push_back(name);
    EXPECT_NE(std::string(unit), "");
    EXPECT_NE(std::string(doc), "");
  }
};

TEST(SensorOptionsTest, VisitListsEveryField) {
  DepthNoiseOptions d;
  NameCollector c;
  d.Visit(c);
  EXPECT_EQ(c.names.size(), 20u);  // one per double field of DepthNoiseOptions
  EXPECT_EQ(std::set<std::string>(c.names.begin(), c.names.end()).size(), c.names.size());
  EXPECT_EQ(sizeof(DepthNoiseOptions), c.names.size() * sizeof(double));
  ColorNoiseOptions col;
  NameCollector cc;
  col.Visit(cc);
  EXPECT_EQ(cc.names.size(), 3u);
  EXPECT_EQ(sizeof(ColorNoiseOptions), cc.names.size() * sizeof(double));
}

TEST(CameraPresetTest, PresetsAreValid) {
  for (const std::string name : {"xtion", "kg3"}) {
    const CameraModel cam = CameraPreset(name);
    EXPECT_EQ(cam.name, name);
    EXPECT_TRUE(cam.color.Valid()) << cam.color.Check();
    EXPECT_EQ(cam.depth_noise.Check(), "");
    EXPECT_EQ(cam.color_noise.Check(), "");
    if (cam.separate_depth) {
      EXPECT_TRUE(cam.depth.Valid()) << cam.depth.Check();
    }
  }
  const CameraModel xtion = CameraPreset("xtion");
  EXPECT_EQ(xtion.color.width, 640);
  EXPECT_NEAR(xtion.color.fx, 570.3, 0.1);
  EXPECT_EQ(xtion.color.cx, 319.5);
  EXPECT_NEAR(xtion.depth_noise.quantization_coeff * 1.44 * 1.44, 5.9e-3, 0.05e-3);
  const CameraModel kg3 = CameraPreset("kg3");
  EXPECT_EQ(kg3.depth.width, 480);
  EXPECT_EQ(kg3.depth.height, 270);
}

}  // namespace
}  // namespace pickpose
