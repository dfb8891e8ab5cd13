// pickpose/trial/capture.h: what both cells share: one RGB-D observation of a simulated cell, as
// its camera sees it, and the scorer's check of the arm's links against the world's bodies.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/render/renderer.h"
#include "pickpose/render/sensor.h"
#include "pickpose/sim/arm.h"
#include "pickpose/sim/world.h"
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

// The scorer's link check of an approach about to be executed, whatever the controller checked:
// the first of the arm's capsules (from index first_link on: the base and its column stand on
// their mount; the radius without a planning margin) that penetrates a body of `world` (bin,
// table, objects) at a configuration of `path`, as "link K meets body B at configuration S of
// N"; "" when the links are clear or the path is empty.
std::string ArmLinkHits(const PhysicsWorld& world, const Arm& arm, const std::vector<std::vector<double>>& path,
                        int first_link = LinkCheckOptions{}.first_link);

}  // namespace pickpose
