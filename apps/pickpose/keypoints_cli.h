// apps/pickpose/keypoints_cli.h: `detect --method keypoints` hands its flags to `keypoints
// detect` (cmd_keypoints.cpp), which owns the keypoint pipeline's command line.
#pragma once

#include <string>
#include <vector>

namespace pickpose::app {

struct KeypointsRequest {
  std::string dataset, split = "test", out, rgb, camera, model, overlay, weights, models;
  std::vector<int> obj_ids;
};

// Dataset mode (dataset set) or one frame (rgb, camera, model; without weights, the object id
// comes from a model named obj_%06d.ply). Depth is never read.
void RunKeypointsDetect(const KeypointsRequest& request);

}  // namespace pickpose::app
