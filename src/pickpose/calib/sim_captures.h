// pickpose/calib/sim_captures.h: simulated hand-eye captures (`pickpose sim calib`).
//
// A chessboard or ChArUco board (a thin card textured with RenderTargetImage) lies on a grey floor in the arm's
// workspace; the simulated arm (sim/arm.h) looks at it from `captures` poses with its eye-in-hand
// camera, each image rendered (render/renderer.h, EGL) with the camera preset's colour noise
// (render/sensor.h). The recorded base_from_hand may carry encoder noise:
//   recorded = true * [AxisAngle(w) | e],  w ~ N(0, pose_noise_deg) and e ~ N(0, pose_noise_mm) per axis.
// Viewpoints: the first straight down, the others tilted by up to max_tilt_deg at random
// azimuths and rolled about the optical axis by up to max_roll_deg (both needed: hand-eye
// calibration wants rotations about several axes), each reached by the arm's IK.
#pragma once

#include <string>
#include <vector>

#include "pickpose/calib/target.h"
#include "pickpose/core/types.h"

namespace pickpose {

struct SimCalibOptions {
  int captures = 15;                 // images
  int seed = 1;                      // Rng seed (same seed, same images)
  std::string arm = "gen3";          // gen3, ur5 or ur10
  std::string camera = "xtion";      // sensor preset: xtion or kg3
  std::string target = "chessboard:9x6:0.025";  // ParseTarget spec
  double board_x = 0.5, board_y = 0.0;  // m: board centre on the floor (z = 0), base frame
  double distance = 0.5;             // m: camera to board centre
  double distance_jitter = 0.05;     // m: uniform +-
  double aim_jitter = 0.02;          // m: uniform +- of the point looked at, on the board
  double max_tilt_deg = 40.0;        // deg: optical axis from straight down
  double max_roll_deg = 60.0;        // deg: rotation about the optical axis
  double pose_noise_mm = 0.1;        // mm: sigma per axis of the recorded hand translation
  double pose_noise_deg = 0.01;      // deg: sigma per axis of the recorded hand rotation
  bool color_noise = true;           // apply the preset's colour noise
  // The true hand_from_camera (not in Visit): by default the simulator's rig (sim/generator.cpp
  // MakeRig): 55 mm off the tool axis.
  Pose hand_from_camera = DefaultHandFromCamera();
  template <class V> void Visit(V& v) {
    v("captures", captures, "-", "number of images");
    v("seed", seed, "-", "random seed");
    v("arm", arm, "-", "arm: gen3, ur5 or ur10");
    v("camera", camera, "-", "sensor preset: xtion or kg3");
    v("target", target, "-", "calibration target, chessboard:COLSxROWS:SQUARE_M");
    v("board_x", board_x, "m", "board centre x in the base frame");
    v("board_y", board_y, "m", "board centre y in the base frame");
    v("distance", distance, "m", "camera to board distance");
    v("distance_jitter", distance_jitter, "m", "uniform +- jitter on the distance");
    v("aim_jitter", aim_jitter, "m", "uniform +- jitter of the aimed point");
    v("max_tilt_deg", max_tilt_deg, "deg", "largest angle of the optical axis from straight down");
    v("max_roll_deg", max_roll_deg, "deg", "largest rotation about the optical axis");
    v("pose_noise_mm", pose_noise_mm, "mm", "sigma per axis of the recorded hand translation");
    v("pose_noise_deg", pose_noise_deg, "deg", "sigma per axis of the recorded hand rotation");
    v("color_noise", color_noise, "-", "apply the camera preset's colour noise");
  }
  std::string Check() const;
  static Pose DefaultHandFromCamera();
};

struct SimCapture {
  ImageU8 image;                                   // RGB
  Pose base_from_hand_recorded = Pose::Identity(); // what the robot reports (with encoder noise)
  Pose base_from_hand = Pose::Identity();          // true
  std::vector<double> joints;                      // radians
};

struct SimCaptureSet {
  CalibrationTarget target;
  Intrinsics intrinsics;
  Pose hand_from_camera = Pose::Identity();  // true
  Pose base_from_target = Pose::Identity();  // true
  std::vector<SimCapture> captures;
  std::string renderer;                      // renderer description
};

// Renders the captures. Throws Error for invalid options, unreachable viewpoints or no renderer.
SimCaptureSet SimulateHandEyeCaptures(const SimCalibOptions& options);

// Writes DIR/images/%06d.png, DIR/poses.json (recorded poses), DIR/camera.json (BOP) and
// DIR/ground_truth.json (capture_io.h). Creates DIR.
void WriteHandEyeCaptures(const SimCaptureSet& set, const std::string& dir, const SimCalibOptions& options);

}  // namespace pickpose
