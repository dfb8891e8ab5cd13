// pickpose/keypoints/keypoint_pose.h: the geometric half of PVNet (seed 001 Sec. 3.2) wired
// together: RANSAC voting (voting.h, Eq. 2-3), uncertainty PnP (pnp.h, Eq. 4) and the mask
// reprojection check (mask_check.h, Eq. 5), from a segmentation mask and a vector field.
// The network that predicts them is not part of this module yet (docs/keypoints.md).
#pragma once

#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/keypoints/keypoints.h"
#include "pickpose/keypoints/mask_check.h"
#include "pickpose/keypoints/pnp.h"
#include "pickpose/keypoints/voting.h"

namespace pickpose {

struct KeypointPose {
  Pose camera_from_object = Pose::Identity();  // metres
  std::vector<KeypointVote> votes;              // one per keypoint, pixels
  PnpResult pnp;
};

// Votes for the keypoints of `keypoints` in `field` over `mask` and solves Eq. 4. The field's
// keypoint channels must match the set's points (same count and order) and the mask and field
// the intrinsics' size. Throws Error otherwise, or when a stage does (voting.h, pnp.h).
KeypointPose EstimateKeypointPose(const ImageU8& mask, const VectorField& field, const KeypointSet& keypoints,
                                  const Intrinsics& intrinsics, const VotingOptions& voting = {},
                                  const PnpOptions& pnp = {});

}  // namespace pickpose
