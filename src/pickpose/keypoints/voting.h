// pickpose/keypoints/voting.h: RANSAC voting for 2-D keypoints in a per-pixel vector field
// (PVNet, Peng et al. 2019; seed 001 Sec. 3.2, Eq. 1-3).
//
// Each foreground pixel p carries, for every keypoint k, a unit vector v(p | x_k) pointing at the
// keypoint's image position x_k (Eq. 1). For keypoint k:
//  1. N hypotheses h_{k,i}, each the intersection of the rays of two random foreground pixels
//     (pairs whose rays are nearly parallel, or that meet behind either pixel, are redrawn);
//  2. the weight w_{k,i} of a hypothesis is the number of pixels p whose vector agrees with the
//     direction to it: v(p | x_k) . (h - p) / |h - p| > inlier_cosine (0.99);
//  3. the keypoint is the weighted mean of the hypotheses (Eq. 2) and its uncertainty their
//     weighted covariance (Eq. 3), in pixels and square pixels, over the top_hypotheses with the
//     most inliers (PVNet's code keeps a top k too). Over all hypotheses (0, the paper's letter)
//     the heavy tail of nearly parallel ray pairs biases keypoints outside the mask: a keypoint
//     67 px beyond a 40 px disc with 0.05 rad vector noise came out 8.5 px off over all 512,
//     2.4 px off over the best 128 (voting_test, docs/keypoints.md).
// The pixels that count inliers may be an evenly spaced subset (max_inlier_pixels), which makes
// the cost independent of the mask's size. Hypothesis i of keypoint k draws its pixel pairs from
// its own random stream Rng::ForItem(seed, k * N + i), and the sums of Eq. 2-3 run in hypothesis
// order after all are counted, so the result is bit-identical for any number of threads.
// Pixel coordinates: pixel centres at integers (OpenCV). For a crop of an image, pass the crop's
// mask and field and add the crop's origin to the means (or shift the principal point).
#pragma once

#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pickpose/core/types.h"

namespace pickpose {

// K 2-D vectors per pixel of a width x height image, one flat array (the layout of a network's
// 2K output channels, pixel-major): data[((v * width + u) * keypoints + k) * 2 + c], c = 0: x
// (right), c = 1: y (down). Vectors need not be unit length (they are normalised when voting);
// a zero vector casts no vote.
struct VectorField {
  int width = 0;
  int height = 0;
  int keypoints = 0;
  std::vector<float> data;

  VectorField() = default;
  VectorField(int w, int h, int k)
      : width(w), height(h), keypoints(k), data(static_cast<std::size_t>(w) * h * k * 2, 0.0f) {}
  std::size_t Index(int u, int v, int k) const {
    return ((static_cast<std::size_t>(v) * width + u) * keypoints + k) * 2;
  }
  Vec2f At(int u, int v, int k) const { const std::size_t i = Index(u, v, k); return {data[i], data[i + 1]}; }
  void Set(int u, int v, int k, const Vec2f& d) { const std::size_t i = Index(u, v, k); data[i] = d.x(); data[i + 1] = d.y(); }
  // Empty when valid, else what is wrong (non-positive sizes, data of the wrong length).
  std::string Check() const;
};

// The exact field of Eq. 1 for keypoints at `keypoints_px` (pixels): at every foreground pixel
// (mask != 0) the unit vector towards each keypoint (zero at the keypoint's own pixel), zero
// outside the mask. The training target of the network; also the tests' oracle.
VectorField ExactVectorField(const ImageU8& mask, const std::vector<Vec2d>& keypoints_px);

struct VotingOptions {
  int hypotheses = 512;          // per keypoint (PVNet's estimate_voting_distribution: 512 and more)
  double inlier_cosine = 0.99;   // a pixel is an inlier of h when cos(v(p), h - p) exceeds this (PVNet: 0.99)
  int max_inlier_pixels = 1000;  // pixels counting inliers: an evenly spaced subset of at most this many (0: all)
  int top_hypotheses = 128;      // Eq. 2-3 over the best this many hypotheses by weight (as PVNet's code); 0: all (the paper)
  double min_ray_angle = 0.02;   // radians: pixel pairs whose rays are closer to parallel are redrawn
  int max_pair_tries = 16;       // pairs drawn per hypothesis before it is given up (no hypothesis)
  int seed = 0;                  // random streams of the hypotheses
  int threads = 1;               // worker threads (0: the hardware's); the result does not depend on it

  template <class V> void Visit(V& v) {
    v("hypotheses", hypotheses, "count", "RANSAC hypotheses per keypoint, each the intersection of two pixels' rays");
    v("inlier_cosine", inlier_cosine, "1", "a pixel votes for a hypothesis when the cosine between its vector and the direction to the hypothesis exceeds this");
    v("max_inlier_pixels", max_inlier_pixels, "count", "inliers are counted over an evenly spaced subset of at most this many foreground pixels (0: all)");
    v("top_hypotheses", top_hypotheses, "count", "mean and covariance (Eq. 2-3) over only the best this many hypotheses by weight (0: all, as the paper)");
    v("min_ray_angle", min_ray_angle, "rad", "pixel pairs whose rays are closer to parallel than this are redrawn");
    v("max_pair_tries", max_pair_tries, "count", "pixel pairs drawn for one hypothesis before it is given up");
    v("seed", seed, "-", "seed of the hypotheses' random streams");
    v("threads", threads, "count", "worker threads, 0: the hardware's (the result does not depend on it)");
  }
  std::string Check() const;
};

// One keypoint's vote distribution.
struct KeypointVote {
  Vec2d mean = Vec2d::Constant(std::numeric_limits<double>::quiet_NaN());  // pixels, Eq. 2
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();                      // square pixels, Eq. 3
  double weight = 0;   // sum of the used hypotheses' inlier counts
  int hypotheses = 0;  // hypotheses in the sums (0: no pair of rays met; mean is NaN)
  bool Valid() const { return hypotheses > 0 && weight > 0; }
};

// The vote of each of field.keypoints keypoints (index k of the field), from the pixels where
// mask (1 channel, the field's size) is non-zero. Throws Error for an empty mask (fewer than 2
// foreground pixels), sizes that differ, a non-finite vector at a foreground pixel, or invalid
// options. A keypoint whose rays never meet gets an invalid vote (KeypointVote::Valid() false).
std::vector<KeypointVote> VoteKeypoints(const ImageU8& mask, const VectorField& field, const VotingOptions& options = {});

}  // namespace pickpose
