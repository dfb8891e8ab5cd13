// Tests of crop.h: the window's intrinsics are exact (a projected point lands on the same pixel
// of the crop), the sampler puts a frame's pixel where the mapping says, blobs.
#include "pickpose/keypoints/crop.h"

#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/test_support.h"

namespace pickpose {
namespace {

TEST(CropWindow, IntrinsicsCommuteWithProjection) {
  const Intrinsics full = test_support::LmoKinectIntrinsics();
  Rng rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    CropWindow w;
    w.x0 = rng.Uniform(-50, 600);
    w.y0 = rng.Uniform(-50, 400);
    w.scale = rng.Uniform(0.2, 3);
    w.width = w.height = 128;
    const Vec3d p(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3), rng.Uniform(0.4, 1.5));
    const Vec2d in_full = full.Project(p);
    const Vec2d in_crop = CropIntrinsics(full, w).Project(p);
    EXPECT_NEAR((ToWindow(w, in_full) - in_crop).norm(), 0, 1e-9);
    EXPECT_NEAR((FromWindow(w, in_crop) - in_full).norm(), 0, 1e-9);
    // The output grid (half resolution) as well.
    const CropWindow h = HalfWindow(w);
    EXPECT_NEAR((ToWindow(h, in_full) - CropIntrinsics(full, h).Project(p)).norm(), 0, 1e-9);
    // Output pixel j covers input pixels 2j and 2j + 1: its centre is input 2j + 0.5.
    EXPECT_NEAR((ToWindow(w, FromWindow(h, Vec2d(5, 7))) - Vec2d(10.5, 14.5)).norm(), 0, 1e-9);
  }
}

TEST(CropWindow, ProjectedPointLandsOnTheSamePixelOfTheCrop) {
  // A camera point seen at full-frame pixel (301, 207); a window at scale 2 whose origin is
  // (290.5, 199): the point is at crop pixel (21, 16) by CropIntrinsics, and the sampled crop
  // has the frame's bright pixel exactly there.
  const Intrinsics full = test_support::LmoKinectIntrinsics();
  const Vec3d p = full.Backproject(301, 207, 0.8);
  ImageU8 rgb(640, 480, 3, 0);
  for (int c = 0; c < 3; ++c) rgb.At(301, 207, c) = 255;
  CropWindow w;
  w.x0 = 290.5;
  w.y0 = 199;
  w.scale = 2;
  w.width = w.height = 32;
  const Vec2d q = CropIntrinsics(full, w).Project(p);
  EXPECT_NEAR(q.x(), 21, 1e-9);
  EXPECT_NEAR(q.y(), 16, 1e-9);
  const std::vector<float> crop = SampleWindow(rgb, w);
  int best = 0;
  for (int i = 1; i < 32 * 32; ++i)
    if (crop[i] > crop[best]) best = i;
  EXPECT_EQ(best % 32, 21);
  EXPECT_EQ(best / 32, 16);
  EXPECT_FLOAT_EQ(crop[best], 1.0f);
  EXPECT_FLOAT_EQ(crop[2 * 32 * 32 + best], 1.0f);  // blue plane
}

TEST(CropWindow, ScaledFrameWindowAveragesFootprints) {
  const CropWindow w = ScaledFrameWindow(640, 480, 0.25, 8);
  EXPECT_EQ(w.width, 160);
  EXPECT_EQ(w.height, 120);
  // Window pixel i is the mean of full pixels 4i .. 4i + 3 (centre 4i + 1.5).
  EXPECT_NEAR(FromWindow(w, Vec2d(10, 3)).x(), 41.5, 1e-12);
  ImageU8 rgb(640, 480, 3, 0);
  for (int v = 12; v < 16; ++v)
    for (int u = 40; u < 44; ++u)
      for (int c = 0; c < 3; ++c) rgb.At(u, v, c) = 255;
  const std::vector<float> s = SampleWindow(rgb, w);
  EXPECT_NEAR(s[3 * 160 + 10], 1.0f, 1e-6);
  EXPECT_NEAR(s[3 * 160 + 11], 0.0f, 1e-6);
  EXPECT_NEAR(s[4 * 160 + 10], 0.0f, 1e-6);
  // 150 / 4 = 37.5 -> 40 rows.
  EXPECT_EQ(ScaledFrameWindow(600, 150, 0.25, 8).height, 40);
}

TEST(CropWindow, SquareWindowCentresTheBox) {
  const CropWindow w = SquareWindowAround({100, 50, 41, 21}, 1.5, 128);
  EXPECT_EQ(w.width, 128);
  EXPECT_NEAR(w.scale, 128 / (1.5 * 41), 1e-12);
  const Vec2d centre = ToWindow(w, Vec2d(120, 60));
  EXPECT_NEAR(centre.x(), 63.5, 1e-9);
  EXPECT_NEAR(centre.y(), 63.5, 1e-9);
  EXPECT_THROW(SampleWindow(ImageU8(10, 10, 1), w), Error);
}

TEST(LargestBlob, FindsTheBiggestFourConnectedComponent) {
  ImageU8 m(20, 10, 1, 0);
  for (int v = 1; v < 4; ++v)
    for (int u = 1; u < 4; ++u) m.At(u, v) = 255;  // 9 px
  for (int v = 5; v < 9; ++v)
    for (int u = 10; u < 14; ++u) m.At(u, v) = 1;  // 16 px
  m.At(14, 9) = 1;                                  // diagonal neighbour only: another blob
  const Blob b = LargestBlob(m);
  EXPECT_EQ(b.pixels, 16);
  EXPECT_EQ(b.box, (std::array<int, 4>{10, 5, 4, 4}));
  const ImageU8 kept = KeepLargestBlob(m);
  EXPECT_EQ(kept.At(11, 6), 255);
  EXPECT_EQ(kept.At(2, 2), 0);
  EXPECT_EQ(kept.At(14, 9), 0);
  EXPECT_EQ(LargestBlob(ImageU8(5, 5, 1, 0)).pixels, 0);
}

}  // namespace
}  // namespace pickpose
