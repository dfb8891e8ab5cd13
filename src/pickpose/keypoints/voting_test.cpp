#include "pickpose/keypoints/voting.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"

namespace pickpose {
namespace {

// A filled disc of radius r centred at (cx, cy) in a w x h mask.
ImageU8 DiscMask(int w, int h, double cx, double cy, double r) {
  ImageU8 mask(w, h, 1, 0);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      if ((Vec2d(u, v) - Vec2d(cx, cy)).norm() <= r) mask.At(u, v) = 255;
  return mask;
}

// Rotates every vector of the field by a normal random angle of `sigma` radians.
VectorField Noisy(VectorField field, double sigma, std::uint64_t seed) {
  Rng rng(seed);
  for (std::size_t i = 0; i < field.data.size(); i += 2) {
    const double a = rng.Normal(0, sigma), c = std::cos(a), s = std::sin(a);
    const double x = field.data[i], y = field.data[i + 1];
    field.data[i] = static_cast<float>(c * x - s * y);
    field.data[i + 1] = static_cast<float>(s * x + c * y);
  }
  return field;
}

const std::vector<Vec2d> kKeypoints = {{40.3, 55.7}, {130.2, -20.5}, {50.0, 50.0}, {-10.25, 90.5}};

TEST(ExactVectorField, IsEquationOne) {
  const ImageU8 mask = DiscMask(20, 20, 10, 10, 5);
  const VectorField field = ExactVectorField(mask, {{3.0, 4.0}});
  EXPECT_EQ(field.Check(), "");
  const Vec2f d = field.At(10, 10, 0);
  EXPECT_NEAR(d.x(), -7 / std::sqrt(85.0), 1e-6);
  EXPECT_NEAR(d.y(), -6 / std::sqrt(85.0), 1e-6);
  EXPECT_EQ(field.At(0, 0, 0), Vec2f::Zero());  // outside the mask
}

TEST(VoteKeypoints, RecoversKeypointsExactlyFromAnExactField) {
  const ImageU8 mask = DiscMask(100, 100, 50, 50, 40);
  const VectorField field = ExactVectorField(mask, kKeypoints);
  for (int max_pixels : {0, 500}) {
    VotingOptions options;
    options.max_inlier_pixels = max_pixels;
    const std::vector<KeypointVote> votes = VoteKeypoints(mask, field, options);
    ASSERT_EQ(votes.size(), kKeypoints.size());
    for (std::size_t k = 0; k < votes.size(); ++k) {
      ASSERT_TRUE(votes[k].Valid()) << k;
      // Inside, at a pixel, and outside the mask: within float rounding of the field.
      EXPECT_LT((votes[k].mean - kKeypoints[k]).norm(), 1e-3) << "keypoint " << k << " pixels " << max_pixels;
      EXPECT_LT(votes[k].covariance.trace(), 1e-5) << k;
      EXPECT_EQ(votes[k].hypotheses, options.top_hypotheses) << k;
    }
  }
}

TEST(VoteKeypoints, CovarianceGrowsAsTheVotesDisagree) {
  const ImageU8 mask = DiscMask(100, 100, 50, 50, 40);
  const VectorField exact = ExactVectorField(mask, kKeypoints);
  std::vector<double> previous(kKeypoints.size(), -1.0);
  for (double sigma : {0.0, 0.01, 0.03, 0.1}) {
    const std::vector<KeypointVote> votes = VoteKeypoints(mask, Noisy(exact, sigma, 11), {});
    for (std::size_t k = 0; k < votes.size(); ++k) {
      ASSERT_TRUE(votes[k].Valid());
      const double trace = votes[k].covariance.trace();
      EXPECT_GT(trace, previous[k]) << "keypoint " << k << " noise " << sigma;
      previous[k] = trace;
      // The mean stays near the keypoint: within a few standard deviations of the votes.
      EXPECT_LT((votes[k].mean - kKeypoints[k]).norm(), 1e-3 + 3 * std::sqrt(trace)) << k << " " << sigma;
    }
  }
}

TEST(VoteKeypoints, ResultDoesNotDependOnTheThreadCount) {
  const ImageU8 mask = DiscMask(120, 90, 60, 45, 40);
  const VectorField field = Noisy(ExactVectorField(mask, kKeypoints), 0.05, 5);
  VotingOptions options;
  options.threads = 1;
  const std::vector<KeypointVote> serial = VoteKeypoints(mask, field, options);
  for (int threads : {2, 3, 7}) {
    options.threads = threads;
    const std::vector<KeypointVote> parallel = VoteKeypoints(mask, field, options);
    ASSERT_EQ(parallel.size(), serial.size());
    for (std::size_t k = 0; k < serial.size(); ++k) {
      EXPECT_EQ(std::memcmp(parallel[k].mean.data(), serial[k].mean.data(), sizeof(double) * 2), 0) << threads << " " << k;
      EXPECT_EQ(std::memcmp(parallel[k].covariance.data(), serial[k].covariance.data(), sizeof(double) * 4), 0);
      EXPECT_EQ(parallel[k].weight, serial[k].weight);
      EXPECT_EQ(parallel[k].hypotheses, serial[k].hypotheses);
    }
  }
  options.seed = 1;  // another seed: other hypotheses
  EXPECT_NE(VoteKeypoints(mask, field, options)[0].mean, serial[0].mean);
}

TEST(VoteKeypoints, TopHypothesesResistTheFarTail) {
  // Keypoint 1 lies 67 px beyond the disc: nearly parallel ray pairs give hypotheses far along
  // its direction, which pull the mean over all hypotheses (Eq. 2 over all) off the keypoint.
  const ImageU8 mask = DiscMask(100, 100, 50, 50, 40);
  double top_error = 0, all_error = 0;
  for (int seed = 0; seed < 5; ++seed) {
    const VectorField field = Noisy(ExactVectorField(mask, kKeypoints), 0.05, 9 + seed);
    VotingOptions top, all;
    top.seed = all.seed = seed;
    all.top_hypotheses = 0;
    const std::vector<KeypointVote> t = VoteKeypoints(mask, field, top), a = VoteKeypoints(mask, field, all);
    EXPECT_EQ(t[1].hypotheses, top.top_hypotheses);
    EXPECT_GT(a[1].hypotheses, top.top_hypotheses);
    EXPECT_LT(t[1].covariance.trace(), a[1].covariance.trace()) << seed;  // the agreeing core
    top_error += (t[1].mean - kKeypoints[1]).norm() / 5;
    all_error += (a[1].mean - kKeypoints[1]).norm() / 5;
  }
  std::printf("keypoint 67 px outside the mask, 0.05 rad noise: mean error %.2f px over the best 128, %.2f px over all\n",
              top_error, all_error);
  EXPECT_LT(top_error, 3.0);
  EXPECT_LT(top_error, 0.5 * all_error);
}

TEST(VoteKeypoints, ParallelRaysGiveAnInvalidVoteNotACrash) {
  ImageU8 mask(10, 10, 1, 255);
  VectorField field(10, 10, 2);
  for (int v = 0; v < 10; ++v)
    for (int u = 0; u < 10; ++u) {
      field.Set(u, v, 0, Vec2f(1, 0));  // every ray parallel: no intersection
      field.Set(u, v, 1, Vec2f(0, 0));  // no vote at all
    }
  const std::vector<KeypointVote> votes = VoteKeypoints(mask, field, {});
  ASSERT_EQ(votes.size(), 2u);
  EXPECT_FALSE(votes[0].Valid());
  EXPECT_FALSE(votes[1].Valid());
}

TEST(VoteKeypoints, NonUnitVectorsAreNormalised) {
  const ImageU8 mask = DiscMask(60, 60, 30, 30, 20);
  VectorField field = ExactVectorField(mask, {{25.5, 33.25}});
  for (float& x : field.data) x *= 3.5f;
  const std::vector<KeypointVote> votes = VoteKeypoints(mask, field, {});
  EXPECT_LT((votes[0].mean - Vec2d(25.5, 33.25)).norm(), 1e-3);
}

// Runs f and returns the Error's message ("" when nothing was thrown).
template <class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(VoteKeypoints, BadInputIsAClearError) {
  const ImageU8 mask = DiscMask(30, 30, 15, 15, 10);
  const VectorField field = ExactVectorField(mask, {{10.0, 10.0}, {20.0, 5.0}});
  EXPECT_NE(ErrorOf([&] { VoteKeypoints(ImageU8(30, 30, 1, 0), field); }).find("foreground"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { VoteKeypoints(ImageU8(), field); }).find("non-empty"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { VoteKeypoints(ImageU8(30, 30, 3, 255), field); }).find("1-channel"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { VoteKeypoints(DiscMask(31, 30, 15, 15, 10), field); }).find("31 x 30"), std::string::npos);
  VectorField short_field = field;
  short_field.data.pop_back();
  EXPECT_NE(ErrorOf([&] { VoteKeypoints(mask, short_field); }).find("floats"), std::string::npos);
  VectorField wrong_k = field;
  wrong_k.keypoints = 3;  // K does not match the data
  EXPECT_NE(ErrorOf([&] { VoteKeypoints(mask, wrong_k); }).find("3 keypoints"), std::string::npos);
  VectorField nan_field = field;
  nan_field.Set(15, 15, 1, Vec2f(NAN, 0));
  const std::string nan_error = ErrorOf([&] { VoteKeypoints(mask, nan_field); });
  EXPECT_NE(nan_error.find("keypoint 1 at pixel (15, 15) is not finite"), std::string::npos) << nan_error;
  VectorField inf_outside = field;
  inf_outside.Set(0, 0, 0, Vec2f(INFINITY, 0));  // outside the mask: never read
  EXPECT_EQ(ErrorOf([&] { VoteKeypoints(mask, inf_outside); }), "");
  VotingOptions options;
  options.inlier_cosine = 1.5;
  EXPECT_NE(ErrorOf([&] { VoteKeypoints(mask, field, options); }).find("inlier_cosine"), std::string::npos);
  ImageU8 one_pixel(30, 30, 1, 0);
  one_pixel.At(3, 3) = 1;
  EXPECT_NE(ErrorOf([&] { VoteKeypoints(one_pixel, field); }).find("1 foreground"), std::string::npos);
}

TEST(VotingOptions, Check) {
  VotingOptions o;
  EXPECT_EQ(o.Check(), "");
  o.hypotheses = 0;
  EXPECT_NE(o.Check(), "");
  o = {};
  o.threads = -1;
  EXPECT_NE(o.Check(), "");
  o = {};
  o.max_pair_tries = 0;
  EXPECT_NE(o.Check(), "");
}

}  // namespace
}  // namespace pickpose
