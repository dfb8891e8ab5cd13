// pickpose/render/sensor.h: RGB-D sensor models applied to ideal renders.
#pragma once

#include <string>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"

namespace pickpose {

// Structured-light / stereo depth noise (Khoshelham & Elberink 2012 for the Kinect v1 /
// PrimeSense; Nguyen et al. 2012 for lateral and axial noise growing with distance and angle).
struct DepthNoiseOptions {
  double quantization_coeff = 2.85e-3;   // 1/m: depth step = coeff * z^2 (PrimeSense disparity quantisation)
  double axial_sigma_coeff = 1.4e-3;     // 1/m: sigma_z = offset + coeff * z^2 (before quantisation)
  double axial_sigma_offset = 0.0;       // m: constant part of sigma_z
  double lateral_sigma_px = 0.5;         // pixels: jitter of the sampled position
  double grazing_dropout_deg = 78.0;     // degrees: surfaces steeper than this give no depth
  double edge_dropout = 0.5;             // probability of losing a pixel at a depth discontinuity
  double flying_pixel_prob = 0.3;        // probability that an edge pixel takes an interpolated depth
  double edge_jump_rel = 0.04;           // 1: a neighbour differing by more than this * z is a discontinuity
  // m: x of the projector (structured light) or second camera (stereo) in the depth camera's
  // frame. Points it cannot see (occluded by nearer surfaces) get no depth: with a positive
  // baseline the shadow lies to the left of foreground objects. 0 = no occlusion shadows.
  double shadow_baseline = 0.0;
  double hole_fraction = 0.002;          // fraction of pixels seeding small random holes
  double hole_radius_px = 2.0;           // pixels: largest radius of a random hole
  double depth_unit = 0.0;               // m: output rounded to this (0.001 = whole mm as OpenNI); 0 = none
  double min_range = 0.4, max_range = 4.0;  // metres: outside, no depth
  // Structured-light effects of cluttered scenes (all off by default, so the presets' outputs are
  // unchanged; the simulator's clutter mode turns them on, docs/simulator.md).
  // Far-side edge band: the Kinect v1 / PrimeSense matches a correlation window of about 9 x 9 px
  // of the speckle pattern (Khoshelham & Elberink 2012, Sec. 2.1), so windows straddling a depth
  // jump fail; the far (background) surface loses a band 1 to far_edge_width_px wide whose width
  // varies along the edge (missing depth at object boundaries: Mallick, Das & Majumdar 2014,
  // "Characterizations of noise in Kinect depth images: a review", IEEE Sensors J.).
  double far_edge_dropout = 0.0;         // probability of losing a far-side band pixel (0 = off)
  double far_edge_width_px = 3.0;        // px: widest far-side band
  // Material dropout (Mallick et al. 2014: no depth on dark and on specular surfaces, where the
  // projected pattern is absorbed or reflected away from the camera). Probability per pixel
  //   p = dark_dropout * max(0, 1 - albedo / dark_albedo) + specular_dropout * specularity,
  // drawn per blob of about dropout_blob_px pixels (holes are blotches, not salt noise). Needs the
  // SurfaceMaps overload of ApplyDepthNoise.
  double dark_dropout = 0.0;             // probability at albedo 0 (0 = off)
  double dark_albedo = 0.15;             // albedo (0..1) above which dark dropout vanishes
  double specular_dropout = 0.0;         // probability at specularity 1 (0 = off)
  double dropout_blob_px = 3.0;          // px: size of the material dropout blobs
  template <class V> void Visit(V& v) {
    v("quantization_coeff", quantization_coeff, "1/m", "depth step = coeff * z^2");
    v("axial_sigma_coeff", axial_sigma_coeff, "1/m", "axial noise sigma = offset + coeff * z^2");
    v("axial_sigma_offset", axial_sigma_offset, "m", "constant part of the axial noise sigma");
    v("lateral_sigma_px", lateral_sigma_px, "px", "lateral jitter");
    v("grazing_dropout_deg", grazing_dropout_deg, "deg", "no depth on surfaces steeper than this");
    v("edge_dropout", edge_dropout, "1", "probability of dropping an edge pixel");
    v("flying_pixel_prob", flying_pixel_prob, "1", "probability of a flying pixel at an edge");
    v("edge_jump_rel", edge_jump_rel, "1", "relative depth jump that marks a discontinuity");
    v("shadow_baseline", shadow_baseline, "m", "x of the projector / second camera (0 = no occlusion shadows)");
    v("hole_fraction", hole_fraction, "1", "fraction of pixels seeding holes");
    v("hole_radius_px", hole_radius_px, "px", "largest radius of a random hole");
    v("depth_unit", depth_unit, "m", "output rounded to this unit (0 = none)");
    v("min_range", min_range, "m", "closer gives no depth");
    v("max_range", max_range, "m", "farther gives no depth");
    v("far_edge_dropout", far_edge_dropout, "1", "probability of losing far-side pixels at a depth jump (0 = off)");
    v("far_edge_width_px", far_edge_width_px, "px", "widest far-side band lost at a depth jump");
    v("dark_dropout", dark_dropout, "1", "probability of no depth on a black surface (0 = off)");
    v("dark_albedo", dark_albedo, "1", "albedo above which dark dropout vanishes");
    v("specular_dropout", specular_dropout, "1", "probability of no depth at specularity 1 (0 = off)");
    v("dropout_blob_px", dropout_blob_px, "px", "size of material dropout blobs");
  }
  std::string Check() const;
};

struct ColorNoiseOptions {
  double gaussian_sigma = 3.0;   // 8-bit levels
  double blur_sigma_px = 0.6;    // pixels (Gaussian blur, 0 = none)
  double gain_jitter = 0.08;     // relative exposure variation per frame
  template <class V> void Visit(V& v) {
    v("gaussian_sigma", gaussian_sigma, "levels", "per-pixel Gaussian noise");
    v("blur_sigma_px", blur_sigma_px, "px", "optical blur");
    v("gain_jitter", gain_jitter, "1", "per-frame exposure variation");
  }
  std::string Check() const;
};

// A camera preset: colour intrinsics, optional separate depth sensor (depth is then rendered at
// the depth sensor and registered into the colour camera, since BOP has one K per image).
struct CameraModel {
  std::string name;
  Intrinsics color;
  bool separate_depth = false;
  Intrinsics depth;                          // when separate_depth
  Pose color_from_depth = Pose::Identity();  // extrinsics of the depth sensor
  DepthNoiseOptions depth_noise;
  ColorNoiseOptions color_noise;
};
// "xtion" (Asus Xtion Pro Live, PrimeSense like the Kinect v1) or "kg3" (Kinova Gen3 vision
// module: OV5640 640x480 colour + RealSense D410 480x270 depth). Throws Error for unknown names.
CameraModel CameraPreset(const std::string& name);

// Applies the depth model to an ideal depth image (metres, 0 = none) in place. Order per pixel:
// lateral jitter (sample position), occlusion shadow of the projector / second camera, edge dropout / flying pixels at discontinuities, grazing-angle
// dropout (normal from the depth gradient), axial noise, disparity quantisation (1/z in steps of
// quantization_coeff, so depth steps = coeff * z^2), rounding to depth_unit, range limits; then
// random holes. Throws Error for a size mismatch with the intrinsics, NaN or negative depth.
// Deterministic for a given Rng state.
void ApplyDepthNoise(ImageF& depth, const Intrinsics& intrinsics, const DepthNoiseOptions& options, Rng& rng);

// What the projector's light meets at each pixel of the depth image (for material dropout).
struct SurfaceMaps {
  ImageF albedo;      // 0..1: reflectance (the simulator uses the unlit colour's luminance as a
                      // stand-in for the near-infrared albedo)
  ImageF specularity; // 0..1: 0 matte, 1 mirror-like
};
// As above, then (when enabled) the far-side edge band and the material dropout, then random
// holes. With far_edge_dropout, dark_dropout and specular_dropout all 0 the result and the Rng
// sequence equal the overload above. `surface` may be null unless dark_dropout or
// specular_dropout is positive (Error otherwise); its maps must have the depth image's size.
void ApplyDepthNoise(ImageF& depth, const Intrinsics& intrinsics, const DepthNoiseOptions& options, Rng& rng,
                     const SurfaceMaps* surface);
// Blur, one exposure gain per frame, per-pixel Gaussian noise; 1 to 4 channels.
void ApplyColorNoise(ImageU8& color, const ColorNoiseOptions& options, Rng& rng);
// Re-projects a depth image of the depth sensor into the colour camera (z-buffered splat): each
// depth pixel's square footprint is projected into the colour image; the result is the colour
// camera's z (metres, 0 = none) at the colour intrinsics' size.
ImageF RegisterDepth(const ImageF& depth, const Intrinsics& depth_intrinsics, const Intrinsics& color_intrinsics,
                     const Pose& color_from_depth);

}  // namespace pickpose
