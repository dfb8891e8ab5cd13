#include "pickpose/trial/capture.h"

#include <algorithm>

#include "pickpose/core/error.h"

namespace pickpose {

ArmView ReachView(const Arm& arm, const Pose& hand_from_camera, const Pose& base_from_camera, const std::string& cell,
                  const std::string& where) {
  Rng ik_rng(0x1C0FFEE);
  const auto q = arm.Inverse(base_from_camera * hand_from_camera.inverse(), ik_rng);
  Require(q.has_value(), cell, ": the ", arm.name(), " cannot reach ", where);
  ArmView view;
  view.joints = *q;
  view.base_from_hand = arm.Forward(*q);
  view.base_from_camera = view.base_from_hand * hand_from_camera;
  return view;
}

Observation RenderObservation(Renderer& renderer, const std::vector<RenderInstance>& instances, const CameraModel& cam,
                              const ArmView& view, const Pose& hand_from_camera, bool noise, Rng& rng) {
  const Pose camera_from_world = view.base_from_camera.inverse();
  Light light;
  light.direction_in_camera = Vec3d(rng.Uniform(-0.4, 0.4), rng.Uniform(-0.6, 0.2), 1.0).normalized();
  RenderOutput out = renderer.Render(instances, camera_from_world, cam.color, light);
  ImageF depth;
  if (cam.separate_depth) {
    const Pose depth_from_world = cam.color_from_depth.inverse() * camera_from_world;
    RenderOutput dr = renderer.Render(instances, depth_from_world, cam.depth, light);
    depth = std::move(dr.depth);
    if (noise) ApplyDepthNoise(depth, cam.depth, cam.depth_noise, rng);
    depth = RegisterDepth(depth, cam.depth, cam.color, cam.color_from_depth);
  } else {
    depth = std::move(out.depth);
    if (noise) ApplyDepthNoise(depth, cam.color, cam.depth_noise, rng);
  }
  if (noise) ApplyColorNoise(out.color, cam.color_noise, rng);
  Observation obs;
  obs.color = std::move(out.color);
  obs.depth = std::move(depth);
  obs.intrinsics = cam.color;
  obs.base_from_hand = view.base_from_hand;
  obs.hand_from_camera = hand_from_camera;
  obs.joints = view.joints;
  return obs;
}

std::string ArmLinkHits(const PhysicsWorld& world, const Arm& arm, const std::vector<std::vector<double>>& path,
                        int first_link) {
  for (std::size_t c = 0; c < path.size(); ++c) {
    const std::vector<LinkCapsule> capsules = arm.LinkCapsules(path[c]);
    for (std::size_t k = static_cast<std::size_t>(std::max(first_link, 0)); k < capsules.size(); ++k) {
      const std::vector<int> hit = world.CapsuleOverlaps(capsules[k].a, capsules[k].b, capsules[k].radius);
      if (!hit.empty())
        return "link " + std::to_string(k) + " meets body " + std::to_string(hit.front()) + " at configuration " +
               std::to_string(c) + " of " + std::to_string(path.size() - 1);
    }
  }
  return "";
}

}  // namespace pickpose
