#include "pickpose/keypoints/pnp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/test_support.h"
#include "pickpose/core/transform.h"
#include "pickpose/keypoints/keypoints.h"

namespace pickpose {
namespace {

// Keypoints of a box the size of the LM-O cat (67 x 128 x 117 mm): 8 FPS points and the centre.
std::vector<Vec3f> CatSizedKeypoints() {
  return SelectKeypoints(test_support::BoxMesh(Vec3f(0.0335f, 0.0638f, 0.0587f)));
}

const Pose kTruth = MakePose(AxisAngle(Vec3d(0.3, -1, 0.4).normalized(), 0.9), Vec3d(0.03, -0.02, 0.75));

std::vector<KeypointVote> ExactVotes(const std::vector<Vec3f>& points, const Pose& camera_from_object,
                                     const Intrinsics& k) {
  std::vector<KeypointVote> votes(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    votes[i].mean = k.Project(camera_from_object * points[i].cast<double>());
    votes[i].covariance = Eigen::Matrix2d::Identity();
    votes[i].weight = 1;
    votes[i].hypotheses = 1;
  }
  return votes;
}

TEST(SolveUncertaintyPnp, RecoversThePoseFromExactKeypoints) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const std::vector<Vec3f> points = CatSizedKeypoints();
  for (const char* start : {"epnp", "sqpnp"}) {
    PnpOptions options;
    options.start = start;
    const PnpResult r = SolveUncertaintyPnp(points, ExactVotes(points, kTruth, k), k, options);
    EXPECT_LT(RotationAngle(r.camera_from_object.linear(), kTruth.linear()), 1e-6) << start;
    EXPECT_LT((r.camera_from_object.translation() - kTruth.translation()).norm(), 1e-7) << start;
    EXPECT_EQ(r.keypoints, 9);
    EXPECT_LT(r.final_cost, 1e-12);
  }
}

// Eq. 4's claim: with anisotropic keypoint noise of known covariance, the Mahalanobis PnP is more
// accurate than the Euclidean one. Each keypoint's noise has standard deviations of 0.3 px and
// 1.5-6 px along a random direction; 50 trials.
TEST(SolveUncertaintyPnp, BeatsPlainPnpUnderAnisotropicNoise) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const std::vector<Vec3f> points = CatSizedKeypoints();
  Rng rng(2024);
  const int trials = 50;
  double rotation[3] = {0, 0, 0}, translation[3] = {0, 0, 0};  // uncertainty, plain, the EPnP start alone
  for (int trial = 0; trial < trials; ++trial) {
    const Pose truth = MakePose(AxisAngle(test_support::RandomUnit(rng), rng.Uniform(0, M_PI)),
                                Vec3d(rng.Uniform(-0.1, 0.1), rng.Uniform(-0.08, 0.08), rng.Uniform(0.6, 1.0)));
    std::vector<KeypointVote> votes = ExactVotes(points, truth, k);
    for (KeypointVote& vote : votes) {
      const double angle = rng.Uniform(0, M_PI), major = rng.Uniform(1.5, 6.0), minor = 0.3;
      Eigen::Matrix2d R;
      R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
      const Eigen::Matrix2d L = R * Eigen::Vector2d(major, minor).asDiagonal();  // Sigma = L L^T
      vote.covariance = L * L.transpose();
      vote.mean += L * Vec2d(rng.Normal(), rng.Normal());
    }
    PnpOptions uncertainty, plain, epnp;
    plain.use_covariance = false;
    epnp.max_iterations = 0;
    const PnpOptions* all[3] = {&uncertainty, &plain, &epnp};
    for (int m = 0; m < 3; ++m) {
      const Pose estimate = SolveUncertaintyPnp(points, votes, k, *all[m]).camera_from_object;
      rotation[m] += RotationAngle(estimate.linear(), truth.linear()) / trials;
      translation[m] += (estimate.translation() - truth.translation()).norm() / trials;
    }
  }
  std::printf("mean rotation error (deg): uncertainty %.3f, plain %.3f, EPnP alone %.3f\n",
              rotation[0] * 180 / M_PI, rotation[1] * 180 / M_PI, rotation[2] * 180 / M_PI);
  std::printf("mean translation error (mm): uncertainty %.2f, plain %.2f, EPnP alone %.2f\n",
              translation[0] * 1000, translation[1] * 1000, translation[2] * 1000);
  EXPECT_LT(rotation[0], rotation[1]);
  EXPECT_LT(translation[0], translation[1]);
  EXPECT_LT(rotation[0], rotation[2]);
  EXPECT_LT(translation[0], translation[2]);
}

TEST(SolveUncertaintyPnp, InvalidVotesAreLeftOut) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const std::vector<Vec3f> points = CatSizedKeypoints();
  std::vector<KeypointVote> votes = ExactVotes(points, kTruth, k);
  votes[2] = KeypointVote{};  // no hypothesis: NaN mean
  votes[5] = KeypointVote{};
  const PnpResult r = SolveUncertaintyPnp(points, votes, k);
  EXPECT_EQ(r.keypoints, 7);
  EXPECT_LT(RotationAngle(r.camera_from_object.linear(), kTruth.linear()), 1e-6);
}

template <class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SolveUncertaintyPnp, BadInputIsAClearError) {
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const std::vector<Vec3f> points = CatSizedKeypoints();
  const std::vector<KeypointVote> votes = ExactVotes(points, kTruth, k);
  // Fewer than 4 keypoints.
  const std::vector<Vec3f> three(points.begin(), points.begin() + 3);
  const std::vector<KeypointVote> three_votes(votes.begin(), votes.begin() + 3);
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(three, three_votes, k); }).find("at least 4"), std::string::npos);
  std::vector<KeypointVote> mostly_invalid(votes.size());
  for (int i = 0; i < 3; ++i) mostly_invalid[i] = votes[i];
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(points, mostly_invalid, k); }).find("3 of 9"), std::string::npos);
  // Counts differ.
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(three, votes, k); }).find("3 object keypoints but 9 votes"), std::string::npos);
  // Wrong intrinsics.
  Intrinsics bad = k;
  bad.fx = 0;
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(points, votes, bad); }).find("intrinsics"), std::string::npos);
  bad = k;
  bad.cy = NAN;
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(points, votes, bad); }).find("intrinsics"), std::string::npos);
  // Non-finite and indefinite votes, non-finite points.
  std::vector<KeypointVote> nan_votes = votes;
  nan_votes[4].covariance(0, 1) = NAN;
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(points, nan_votes, k); }).find("keypoint 4"), std::string::npos);
  std::vector<KeypointVote> indefinite = votes;
  indefinite[1].covariance << 1, 0, 0, -4;
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(points, indefinite, k); }).find("positive semi-definite"), std::string::npos);
  std::vector<Vec3f> nan_points = points;
  nan_points[0].z() = NAN;
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(nan_points, votes, k); }).find("object keypoint 0"), std::string::npos);
  PnpOptions options;
  options.start = "p3p";
  EXPECT_NE(ErrorOf([&] { SolveUncertaintyPnp(points, votes, k, options); }).find("epnp or sqpnp"), std::string::npos);
}

}  // namespace
}  // namespace pickpose
