#include "pickpose/keypoints/mask_check.h"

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

Intrinsics SquarePixels() {
  Intrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = k.fy = 500;
  k.cx = 320;
  k.cy = 240;
  return k;
}

// Pixels of a mask that are set.
int Count(const ImageU8& mask) {
  int n = 0;
  for (std::uint8_t x : mask.data) n += x != 0;
  return n;
}

// The mask with every set pixel that has an unset 4-neighbour cleared (one pixel of erosion).
ImageU8 Erode(const ImageU8& mask) {
  ImageU8 out = mask;
  for (int v = 1; v + 1 < mask.height; ++v)
    for (int u = 1; u + 1 < mask.width; ++u)
      if (!mask.At(u - 1, v) || !mask.At(u + 1, v) || !mask.At(u, v - 1) || !mask.At(u, v + 1)) out.At(u, v) = 0;
  return out;
}

TEST(RenderSilhouette, BoxFacingTheCameraIsItsFrontRectangle) {
  // Half extents 50 x 30 x 20 mm at 1 m: the front face at z = 0.98 m spans +-25.51 px and
  // +-15.31 px about the principal point (320, 240): columns 295..345, rows 225..255.
  const Mesh box = test_support::BoxMesh(Vec3f(0.05f, 0.03f, 0.02f));
  const ImageU8 mask = RenderSilhouette(box, MakePose(Mat3d::Identity(), Vec3d(0, 0, 1)), SquarePixels());
  EXPECT_EQ(Count(mask), 51 * 31);
  EXPECT_TRUE(mask.At(295, 225) && mask.At(345, 255) && mask.At(320, 240));
  EXPECT_FALSE(mask.At(294, 240) || mask.At(346, 240) || mask.At(320, 224) || mask.At(320, 256));
}

TEST(RenderSilhouette, MeshBehindTheCameraOrOutsideTheImageIsEmpty) {
  const Mesh box = test_support::BoxMesh(Vec3f(0.05f, 0.03f, 0.02f));
  EXPECT_EQ(Count(RenderSilhouette(box, MakePose(Mat3d::Identity(), Vec3d(0, 0, -1)), SquarePixels())), 0);
  EXPECT_EQ(Count(RenderSilhouette(box, MakePose(Mat3d::Identity(), Vec3d(5, 0, 1)), SquarePixels())), 0);
}

class LmoCatMaskCheck : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!test_support::HasLmoModel(6)) GTEST_SKIP() << test_support::LmoModelPath(6) << " absent";
    cat_ = test_support::ReadLmoModel(6);
    const Bounds b = ComputeBounds(cat_.vertices);
    centre_ = (0.5f * (b.min + b.max)).cast<double>();
  }
  const Intrinsics k_ = test_support::LmoKinectIntrinsics();
  const Pose truth_ = MakePose(AxisAngle(Vec3d(1, 0.2, -0.3).normalized(), 2.0), Vec3d(0.04, -0.03, 0.8));
  Mesh cat_;
  Vec3d centre_;
};

TEST_F(LmoCatMaskCheck, AcceptsTheCorrectPose) {
  const ImageU8 segmented = RenderSilhouette(cat_, truth_, k_);
  ASSERT_GT(Count(segmented), 3000);  // the cat is about 100 px tall at 0.8 m
  const MaskCheckResult same = CheckMaskReprojection(segmented, cat_, truth_, k_);
  EXPECT_TRUE(same.accepted);
  EXPECT_DOUBLE_EQ(same.overlap, 1.0);
  EXPECT_DOUBLE_EQ(same.iou, 1.0);
  // A segmentation a pixel too small, or the pose a millimetre off, still passes.
  EXPECT_TRUE(CheckMaskReprojection(Erode(segmented), cat_, truth_, k_).accepted);
  const Pose shifted = MakePose(truth_.linear(), truth_.translation() + Vec3d(0.001, 0.001, 0));
  const MaskCheckResult near = CheckMaskReprojection(segmented, cat_, shifted, k_);
  EXPECT_TRUE(near.accepted) << near.overlap;
}

// A pose turned by `degrees` about `axis` (object frame) through the object's centre c:
// camera_from_object * (x -> R (x - c) + c).
Pose TurnedAboutCentre(const Pose& camera_from_object, const Vec3d& centre, const Vec3d& axis, double degrees) {
  const Mat3d R = AxisAngle(axis, degrees * M_PI / 180);
  return camera_from_object * MakePose(R, centre - R * centre);
}

// The case: a pose turned 20 degrees about a random axis through the centre is rejected
// at sigma = 0.85 (the first axis of seed 20).
TEST_F(LmoCatMaskCheck, RejectsAPoseTurnedTwentyDegrees) {
  const ImageU8 segmented = RenderSilhouette(cat_, truth_, k_);
  Rng rng(20);
  const Vec3d axis = test_support::RandomUnit(rng);
  const MaskCheckResult r = CheckMaskReprojection(segmented, cat_, TurnedAboutCentre(truth_, centre_, axis, 20), k_);
  std::printf("axis (%+.2f %+.2f %+.2f): overlap %.3f, iou %.3f\n", axis.x(), axis.y(), axis.z(), r.overlap, r.iou);
  EXPECT_FALSE(r.accepted);
  EXPECT_LE(r.overlap, 0.85);
}

// Eq. 5 cannot see every 20-degree error: a turn that keeps the silhouette (about an axis near
// the line of sight of a round cross-section) keeps the overlap. Over 100 random axes at this
// pose 76 are rejected (docs/keypoints.md: 66-76 at three poses, all 100 at 40 degrees here);
// the test holds the rate above 70 and the mean overlap below sigma, and the overlap falling
// as the angle grows.
TEST_F(LmoCatMaskCheck, MostTwentyDegreeTurnsAreRejected) {
  const ImageU8 segmented = RenderSilhouette(cat_, truth_, k_);
  Rng rng(20);
  int rejected = 0;
  double mean[3] = {0, 0, 0};
  const double degrees[3] = {10, 20, 40};
  for (int trial = 0; trial < 100; ++trial) {
    const Vec3d axis = test_support::RandomUnit(rng);
    for (int a = 0; a < 3; ++a) {
      const MaskCheckResult r = CheckMaskReprojection(segmented, cat_, TurnedAboutCentre(truth_, centre_, axis, degrees[a]), k_);
      mean[a] += r.overlap / 100;
      if (a == 1) rejected += !r.accepted;
    }
  }
  std::printf("20 degrees: %d of 100 random axes rejected; mean overlap %.3f (10 deg), %.3f (20), %.3f (40)\n", rejected,
              mean[0], mean[1], mean[2]);
  EXPECT_GE(rejected, 70);
  EXPECT_LT(mean[1], 0.85);
  EXPECT_GT(mean[0], mean[1]);
  EXPECT_GT(mean[1], mean[2]);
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

TEST(MaskCheck, BadInputIsAClearError) {
  const Mesh box = test_support::BoxMesh(Vec3f(0.05f, 0.03f, 0.02f));
  const Pose pose = MakePose(Mat3d::Identity(), Vec3d(0, 0, 1));
  const Intrinsics k = SquarePixels();
  const ImageU8 segmented = RenderSilhouette(box, pose, k);
  EXPECT_NE(ErrorOf([&] { CheckMaskReprojection(ImageU8(640, 480, 1, 0), box, pose, k); }).find("empty"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { CheckMaskReprojection(ImageU8(320, 240, 1, 255), box, pose, k); }).find("320 x 240"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { CompareMasks(segmented, ImageU8(640, 480, 3, 0)); }).find("1 channel"), std::string::npos);
  Intrinsics bad = k;
  bad.fy = -1;
  EXPECT_NE(ErrorOf([&] { RenderSilhouette(box, pose, bad); }).find("intrinsics"), std::string::npos);
  Mesh broken = box;
  broken.faces[3] = Vec3i(0, 1, 99);
  EXPECT_NE(ErrorOf([&] { RenderSilhouette(broken, pose, k); }).find("face 3"), std::string::npos);
  MaskCheckOptions options;
  options.min_overlap = 1.2;
  EXPECT_NE(ErrorOf([&] { CompareMasks(segmented, segmented, options); }).find("min_overlap"), std::string::npos);
}

TEST(MaskCheck, VerdictIsStrictlyAboveSigma) {
  ImageU8 segmented(10, 10, 1, 0), projected(10, 10, 1, 0);
  for (int u = 0; u < 10; ++u) segmented.At(u, 0) = 1;
  for (int u = 0; u < 8; ++u) projected.At(u, 0) = 1;  // 8 of 10 covered
  MaskCheckOptions options;
  options.min_overlap = 0.8;
  const MaskCheckResult r = CompareMasks(segmented, projected, options);
  EXPECT_DOUBLE_EQ(r.overlap, 0.8);
  EXPECT_FALSE(r.accepted);  // rejected when <= sigma (Eq. 5: accepted when > sigma)
  options.min_overlap = 0.79;
  EXPECT_TRUE(CompareMasks(segmented, projected, options).accepted);
  EXPECT_EQ(r.segmented, 10);
  EXPECT_EQ(r.projected, 8);
  EXPECT_EQ(r.intersection, 8);
}

}  // namespace
}  // namespace pickpose
