// pickpose/trial/capture.h: one RGB-D observation of a simulated cell, as its camera sees it.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/render/renderer.h"
#include "pickpose/render/sensor.h"
#include "pickpose/sim/arm.h"
#include "pickpose/trial/plank_cell.h"  // Observation

namespace pickpose {

// The arm pose that puts the camera at `base_from_camera` (IK from a fixed seed, so that a cell's
// preset view is the same in every run), with base_from_camera recomputed by FK. Throws Error
// "<cell>: the <arm> cannot reach <where>" when no IK solution is found.
ArmView ReachView(const Arm& arm, const Pose& hand_from_camera, const Pose& base_from_camera, const std::string& cell,
                  const std::string& where);

// Renders `instances` from `view` (base_from_camera; the arm's joints and base_from_hand go into
// the observation) with the camera model's intrinsics: colour, and depth from the depth camera
// registered to the colour one where the model has two; with `noise`, the model's depth and
// colour noise. `rng` draws the light and the noise.
Observation RenderObservation(Renderer& renderer, const std::vector<RenderInstance>& instances, const CameraModel& camera,
                              const ArmView& view, const Pose& hand_from_camera, bool noise, Rng& rng);

}  // namespace pickpose
