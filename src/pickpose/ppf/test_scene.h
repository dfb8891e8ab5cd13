// pickpose/ppf/test_scene.h: synthetic RGB-D scenes for the PPF tests and benchmarks.
//
// A small point-splat z-buffer renderer: each object is a dense area-weighted surface sampling
// (colours from vertex colours), splatted as discs of its sample spacing into a depth (and
// colour) image at the camera's intrinsics, with Kinect-like depth quantisation
// (step 2.85e-3 z^2 metres, Khoshelham & Elberink 2012). Not a library API: tests only.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"
#include "pickpose/eval/pose_error.h"

namespace pickpose::testing_scene {

// Axis-aligned box centred at the origin with outward (counter-clockwise) faces.
Mesh BoxMesh(const Vec3f& size);

struct SceneObject {
  PointCloud surface;                 // dense samples in the object frame (normals, colours)
  Pose camera_from_object = Pose::Identity();
  int id = 0;                         // written into the label image (> 0)
};

struct RenderedScene {
  RgbdFrame frame;
  Image<int> labels;                  // id of the object seen at each pixel, 0 for background
};

// LM-O's Kinect (640 x 480).
Intrinsics LmoIntrinsics();
// Dense surface samples at about `spacing` metres.
PointCloud DenseSurface(const Mesh& mesh, double spacing, Rng& rng);
// Renders the objects plus, when `background_z` > 0, a slanted plane at that depth.
RenderedScene Render(const std::vector<SceneObject>& objects, const Intrinsics& k, double background_z,
                     bool quantize, Rng& rng);
// Number of pixels with the given label.
int CountLabel(const Image<int>& labels, int id);

// ADD and ADD-S: pickpose::Add and pickpose::AddS (eval/pose_error.h).
// Uniformly random rotation (from a random unit quaternion).
Mat3d RandomRotation(Rng& rng);

}  // namespace pickpose::testing_scene
