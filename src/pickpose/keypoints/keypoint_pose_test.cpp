#include "pickpose/keypoints/keypoint_pose.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/test_support.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/test_support.h"

namespace pickpose {
namespace {

// The whole geometric chain on the LM-O cat: its keypoints projected at a known pose, the exact
// (then noisy) vector field of Eq. 1 over its silhouette, voting, uncertainty PnP, mask check.
class LmoCatPipeline : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!test_support::HasLmoModel(6)) GTEST_SKIP() << test_support::LmoModelPath(6) << " absent";
    cat_ = test_support::ReadLmoModel(6);
    set_ = MakeKeypointSet(cat_, MeshFileSha256(test_support::LmoModelPath(6)));
    mask_ = RenderSilhouette(cat_, truth_, k_);
    std::vector<Vec2d> projected;
    for (const Vec3f& p : set_.points) projected.push_back(k_.Project(truth_ * p.cast<double>()));
    field_ = ExactVectorField(mask_, projected);
  }
  const Intrinsics k_ = test_support::LmoKinectIntrinsics();
  const Pose truth_ = MakePose(AxisAngle(Vec3d(-0.4, 1, 0.25).normalized(), 1.2), Vec3d(-0.05, 0.02, 0.85));
  Mesh cat_;
  KeypointSet set_;
  ImageU8 mask_;
  VectorField field_;
};

TEST_F(LmoCatPipeline, ExactFieldGivesTheExactPose) {
  const KeypointPose r = EstimateKeypointPose(mask_, field_, set_, k_);
  EXPECT_LT(RotationAngle(r.camera_from_object.linear(), truth_.linear()), 1e-4);
  EXPECT_LT((r.camera_from_object.translation() - truth_.translation()).norm(), 1e-5);
  EXPECT_EQ(r.votes.size(), 9u);
  EXPECT_TRUE(CheckMaskReprojection(mask_, cat_, r.camera_from_object, k_).accepted);
}

TEST_F(LmoCatPipeline, NoisyFieldGivesAnAcceptedPoseNearTheTruth) {
  // Every vector turned by a normal random angle of 0.1 rad (5.7 degrees).
  Rng rng(4);
  VectorField noisy = field_;
  for (std::size_t i = 0; i < noisy.data.size(); i += 2) {
    const double a = rng.Normal(0, 0.1), c = std::cos(a), s = std::sin(a);
    const double x = noisy.data[i], y = noisy.data[i + 1];
    noisy.data[i] = static_cast<float>(c * x - s * y);
    noisy.data[i + 1] = static_cast<float>(s * x + c * y);
  }
  VotingOptions voting;
  voting.threads = 2;
  const KeypointPose r = EstimateKeypointPose(mask_, noisy, set_, k_, voting);
  const double rotation_deg = RotationAngle(r.camera_from_object.linear(), truth_.linear()) * 180 / M_PI;
  const double translation_mm = (r.camera_from_object.translation() - truth_.translation()).norm() * 1000;
  std::printf("noisy field: rotation error %.3f deg, translation error %.2f mm\n", rotation_deg, translation_mm);
  EXPECT_LT(rotation_deg, 2.0);
  EXPECT_LT(translation_mm, 10.0);
  EXPECT_TRUE(CheckMaskReprojection(mask_, cat_, r.camera_from_object, k_).accepted);
}

TEST_F(LmoCatPipeline, MismatchesAreClearErrors) {
  KeypointSet eight = set_;
  eight.points.pop_back();
  try {
    EstimateKeypointPose(mask_, field_, eight, k_);
    FAIL() << "K mismatch accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("9 keypoint channels but the keypoint set has 8"), std::string::npos) << e.what();
  }
  const Intrinsics half = k_.Scaled(0.5);
  EXPECT_THROW(EstimateKeypointPose(mask_, field_, set_, half), Error);
  Intrinsics bad = k_;
  bad.fx = NAN;
  EXPECT_THROW(EstimateKeypointPose(mask_, field_, set_, bad), Error);
  EXPECT_THROW(EstimateKeypointPose(ImageU8(k_.width, k_.height, 1, 0), field_, set_, k_), Error);
}

}  // namespace
}  // namespace pickpose
