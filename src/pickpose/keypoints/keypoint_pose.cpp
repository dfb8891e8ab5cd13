#include "pickpose/keypoints/keypoint_pose.h"

#include "pickpose/core/error.h"

namespace pickpose {

KeypointPose EstimateKeypointPose(const ImageU8& mask, const VectorField& field, const KeypointSet& keypoints,
                                  const Intrinsics& intrinsics, const VotingOptions& voting, const PnpOptions& pnp) {
  const std::string camera = intrinsics.Check();
  Require(camera.empty(), "EstimateKeypointPose: invalid intrinsics: ", camera);
  Require(field.keypoints == static_cast<int>(keypoints.points.size()), "EstimateKeypointPose: the vector field has ",
          field.keypoints, " keypoint channels but the keypoint set has ", keypoints.points.size(), " keypoints");
  Require(field.width == intrinsics.width && field.height == intrinsics.height, "EstimateKeypointPose: the vector field is ",
          field.width, " x ", field.height, " pixels but the intrinsics ", intrinsics.width, " x ", intrinsics.height,
          " (for a crop, shift the principal point by the crop's origin)");
  KeypointPose out;
  out.votes = VoteKeypoints(mask, field, voting);
  out.pnp = SolveUncertaintyPnp(keypoints.points, out.votes, intrinsics, pnp);
  out.camera_from_object = out.pnp.camera_from_object;
  return out;
}

}  // namespace pickpose
