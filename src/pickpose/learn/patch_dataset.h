// pickpose/learn/patch_dataset.h: training samples for the patch autoencoder (plank paper 5.1).
//
// Two sources, as the paper's data set:
//  - view pairs (its 25 %): the same surface point seen from two arm poses of one scene (a BOP
//    dataset whose scene_camera.json holds cam_R_w2c / cam_t_w2c, e.g. `pickpose sim planks
//    --views 3`); input = the patch in one view, expected = the patch in the other, for points
//    on an annotated instance (mask_visib) visible in both views (depth agrees);
//  - board scans (its 75 %, the scanning equipment): orthographic patches of textured meshes
//    (each board's texture); input = the scan patch blurred, with noise and a gain change
//    (what a camera adds), expected = the clean scan patch.
// A pair's two patches are oriented independently (patch.h); the expected one is flipped by 180
// degrees when that brings it closer to the input.
#pragma once

#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/io/bop.h"
#include "pickpose/learn/autoencoder.h"
#include "pickpose/learn/patch.h"

namespace pickpose {

struct ViewPairOptions {
  int pairs = 4000;                 // samples wanted (fewer when the dataset runs out of attempts)
  int seed = 1;
  double visibility_tolerance = 0.005;  // m: the point's depth in the second view must agree
  double max_view_angle_deg = 70;   // the surface's normal within this of each view's ray
  double min_view_change_deg = 0;   // the two views' rays to the point differ by at least this
};

struct ScanOptions {
  int samples = 12000;
  int seed = 2;
  double noise = 0.03;              // input: Gaussian noise (grey levels)
  double blur = 0.7;                // input: Gaussian blur sigma in cells
  double gain = 0.15;               // input: contrast gain change, uniform in 1 +- gain
};

// View pairs from every scene with at least two posed views. Throws Error when the dataset has
// no scene with two posed views.
PatchPairs ViewPairsFromBop(const BopDataset& dataset, const PatchOptions& patch, const ViewPairOptions& options);

// Scan pairs from textured meshes (metres, uvs, texture), points drawn by area.
PatchPairs ScanPairs(const std::vector<Mesh>& meshes, const PatchOptions& patch, const ScanOptions& options);

// `pick` flipped by 180 degrees when that is nearer (L1) to `reference`.
void AlignFlip(const std::vector<float>& reference, std::vector<float>& pick);

}  // namespace pickpose
