// pickpose/keypoints/pnp.h: uncertainty-driven PnP (PVNet, Peng et al. 2019; seed 001 Sec. 3.2,
// Eq. 4).
//
// The pose T = camera_from_object minimising the Mahalanobis reprojection error of the keypoints
//   sum_k (pi(T p_k) - h_k)^T Sigma_k^-1 (pi(T p_k) - h_k)                         (Eq. 4)
// with h_k, Sigma_k the vote mean and covariance of keypoint k (voting.h, Eq. 2-3) and pi the
// pinhole projection of `intrinsics`. Start: OpenCV's solvePnP on the means, EPnP (Lepetit 2009)
// or SQPnP (Terzakis 2020; SOLVEPNP_ITERATIVE is not offered: its DLT start for non-planar points
// returned the mirrored pose behind the camera in 2 of 10 noisy trials of a 9-keypoint object); then Levenberg-Marquardt (Ceres, as the PVNet code) on the whitened residuals
// L^T (pi(T p_k) - h_k), L L^T = (Sigma_k + min_variance I)^-1, over an angle-axis rotation and a
// translation. With use_covariance false every Sigma_k is the identity: the plain PnP of the
// Euclidean reprojection error, the baseline that Eq. 4 improves on.
// Units: object points in metres (object frame), pixels, square pixels.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/keypoints/voting.h"

namespace pickpose {

struct PnpOptions {
  std::string start = "epnp";   // initial pose: "epnp" (SOLVEPNP_EPNP) or "sqpnp" (SOLVEPNP_SQPNP)
  bool use_covariance = true;   // Eq. 4 (Mahalanobis); false: Euclidean reprojection error (plain PnP)
  double min_variance = 0.01;   // square pixels added to each covariance's diagonal (exact votes have Sigma = 0)
  int max_iterations = 50;      // Levenberg-Marquardt iterations at most (0: the start pose only)

  template <class V> void Visit(V& v) {
    v("start", start, "-", "initial pose from OpenCV solvePnP: epnp or sqpnp");
    v("use_covariance", use_covariance, "-", "minimise the Mahalanobis reprojection error with the vote covariances (Eq. 4); false: the Euclidean error");
    v("min_variance", min_variance, "px^2", "added to the diagonal of every keypoint covariance before it is inverted");
    v("max_iterations", max_iterations, "count", "Levenberg-Marquardt iterations at most (0: keep the start pose)");
  }
  std::string Check() const;
};

struct PnpResult {
  Pose camera_from_object = Pose::Identity();  // metres
  double start_cost = 0;  // Eq. 4 at the start pose (half the sum of squared whitened residuals, as Ceres)
  double final_cost = 0;  // Eq. 4 at the result
  int iterations = 0;     // Levenberg-Marquardt iterations run
  int keypoints = 0;      // keypoints used (those with a valid vote)
};

// Pose from the 3-D keypoints `object_points` (metres, object frame) and their votes (same
// order and count). Votes that are not Valid() are left out. Throws Error when the counts differ,
// fewer than 4 keypoints have a valid vote, a point, mean or covariance is not finite, a
// covariance is not positive semi-definite, the intrinsics are invalid, or solvePnP finds no pose.
PnpResult SolveUncertaintyPnp(const std::vector<Vec3f>& object_points, const std::vector<KeypointVote>& votes,
                              const Intrinsics& intrinsics, const PnpOptions& options = {});

}  // namespace pickpose
