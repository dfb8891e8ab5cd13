#include "pickpose/keypoints/voting.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/parallel.h"
#include "pickpose/core/random.h"

namespace pickpose {

std::string VectorField::Check() const {
  if (width <= 0 || height <= 0) return "vector field size " + std::to_string(width) + " x " + std::to_string(height) + " is not positive";
  if (keypoints <= 0) return "vector field has " + std::to_string(keypoints) + " keypoints (must be >= 1)";
  const std::size_t expected = static_cast<std::size_t>(width) * height * keypoints * 2;
  if (data.size() != expected)
    return "vector field data has " + std::to_string(data.size()) + " floats but " + std::to_string(width) + " x " +
           std::to_string(height) + " pixels x " + std::to_string(keypoints) + " keypoints x 2 = " + std::to_string(expected);
  return "";
}

VectorField ExactVectorField(const ImageU8& mask, const std::vector<Vec2d>& keypoints_px) {
  Require(!mask.Empty() && mask.channels == 1, "ExactVectorField: the mask must be a non-empty 1-channel image");
  Require(!keypoints_px.empty(), "ExactVectorField: no keypoints");
  for (std::size_t k = 0; k < keypoints_px.size(); ++k)
    Require(keypoints_px[k].allFinite(), "ExactVectorField: keypoint ", k, " is not finite");
  VectorField field(mask.width, mask.height, static_cast<int>(keypoints_px.size()));
  for (int v = 0; v < mask.height; ++v)
    for (int u = 0; u < mask.width; ++u) {
      if (!mask.At(u, v)) continue;
      for (int k = 0; k < field.keypoints; ++k) {
        const Vec2d d = keypoints_px[k] - Vec2d(u, v);  // Eq. 1: (x_k - p) / |x_k - p|
        const double n = d.norm();
        if (n > 0) field.Set(u, v, k, (d / n).cast<float>());
      }
    }
  return field;
}

std::string VotingOptions::Check() const {
  if (hypotheses < 1 || hypotheses > 1000000) return "hypotheses must be in [1, 1000000]";
  if (!(inlier_cosine > 0 && inlier_cosine < 1)) return "inlier_cosine must be in (0, 1) (PVNet: 0.99)";
  if (max_inlier_pixels < 0) return "max_inlier_pixels must be >= 0 (0: all pixels)";
  if (top_hypotheses < 0) return "top_hypotheses must be >= 0 (0: all hypotheses)";
  if (!(min_ray_angle >= 0 && min_ray_angle < 1.5)) return "min_ray_angle must be in [0, 1.5) radians";
  if (max_pair_tries < 1) return "max_pair_tries must be >= 1";
  if (threads < 0) return "threads must be >= 0 (0: the hardware's)";
  return "";
}

namespace {

// One keypoint's voting pixels, structure of arrays: positions and unit vectors.
struct VotingPixels {
  std::vector<float> x, y, dx, dy;
  void Add(float px, float py, float vx, float vy) { x.push_back(px); y.push_back(py); dx.push_back(vx); dy.push_back(vy); }
  std::size_t size() const { return x.size(); }
};

struct Hypothesis {
  double x = 0, y = 0;
  int inliers = -1;  // -1: no pair of rays met within the tries
};

// Step 1: the intersection of the rays of two random pixels, p + s v_p = q + t v_q with s, t > 0.
bool DrawHypothesis(const VotingPixels& all, double min_sine, int tries, Rng& rng, double* hx, double* hy) {
  const auto n = static_cast<std::uint32_t>(all.size());
  for (int attempt = 0; attempt < tries; ++attempt) {
    const std::uint32_t a = rng.Below(n);
    std::uint32_t b = rng.Below(n - 1);
    if (b >= a) ++b;
    const double px = all.x[a], py = all.y[a], vpx = all.dx[a], vpy = all.dy[a];
    const double qx = all.x[b], qy = all.y[b], vqx = all.dx[b], vqy = all.dy[b];
    const double cross = vpx * vqy - vpy * vqx;  // sine of the angle between the rays
    if (!(std::abs(cross) > min_sine)) continue;
    const double wx = qx - px, wy = qy - py;
    const double s = (wx * vqy - wy * vqx) / cross;
    const double t = (wx * vpy - wy * vpx) / cross;
    if (!(s > 0 && t > 0)) continue;  // the rays meet behind a pixel: both votes disagree with it
    *hx = px + s * vpx;
    *hy = py + s * vpy;
    return true;
  }
  return false;
}

// Step 2: pixels whose vector agrees with the direction to (hx, hy): v . e > c |e| with e = h - p,
// tested without a square root as v . e > 0 and (v . e)^2 > c^2 |e|^2 (v is unit). The hot loop of
// voting: on x86-64 GCC also compiles an AVX2 version, chosen at load time (no -march leaks out);
// the same IEEE operations in either, so the counts are the same.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
int CountInliers(const VotingPixels& pixels, float hx, float hy, float cosine_squared) {
  const std::size_t n = pixels.size();
  const float* x = pixels.x.data();
  const float* y = pixels.y.data();
  const float* dx = pixels.dx.data();
  const float* dy = pixels.dy.data();
  int count = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const float ex = hx - x[j], ey = hy - y[j];
    const float dot = dx[j] * ex + dy[j] * ey;
    count += (dot > 0.0f) & (dot * dot > cosine_squared * (ex * ex + ey * ey));
  }
  return count;
}

// Step 3: Eq. 2 (weighted mean) and Eq. 3 (weighted covariance) of the hypotheses with the given
// indices, in that order.
KeypointVote Summarise(const std::vector<Hypothesis>& hyps, const std::vector<int>& used) {
  KeypointVote vote;
  double total = 0;
  Vec2d sum = Vec2d::Zero();
  for (int i : used) {
    total += hyps[i].inliers;
    sum += hyps[i].inliers * Vec2d(hyps[i].x, hyps[i].y);
  }
  if (!(total > 0)) return vote;
  vote.mean = sum / total;  // Eq. 2
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int i : used) {
    const Vec2d e = Vec2d(hyps[i].x, hyps[i].y) - vote.mean;
    cov += hyps[i].inliers * (e * e.transpose());
  }
  vote.covariance = cov / total;  // Eq. 3
  vote.weight = total;
  vote.hypotheses = static_cast<int>(used.size());
  return vote;
}

}  // namespace

std::vector<KeypointVote> VoteKeypoints(const ImageU8& mask, const VectorField& field, const VotingOptions& options) {
  RequireValid(options, "VoteKeypoints options");
  RequireValid(field, "VoteKeypoints");
  Require(!mask.Empty() && mask.channels == 1, "VoteKeypoints: the mask must be a non-empty 1-channel image (is ",
          mask.width, " x ", mask.height, " x ", mask.channels, ")");
  Require(mask.width == field.width && mask.height == field.height, "VoteKeypoints: the mask is ", mask.width, " x ",
          mask.height, " pixels but the vector field ", field.width, " x ", field.height);
  const int K = field.keypoints;

  // Foreground pixels, each keypoint's own list (a zero vector casts no vote for that keypoint).
  std::vector<VotingPixels> all(K);
  int foreground = 0;
  for (int v = 0; v < field.height; ++v)
    for (int u = 0; u < field.width; ++u) {
      if (!mask.At(u, v)) continue;
      ++foreground;
      const float* d = &field.data[field.Index(u, v, 0)];
      for (int k = 0; k < K; ++k) {
        const float vx = d[2 * k], vy = d[2 * k + 1];
        Require(std::isfinite(vx) && std::isfinite(vy), "VoteKeypoints: the vector of keypoint ", k, " at pixel (", u,
                ", ", v, ") is not finite (", vx, ", ", vy, ")");
        const float n = std::sqrt(vx * vx + vy * vy);
        if (n > 1e-6f) all[k].Add(static_cast<float>(u), static_cast<float>(v), vx / n, vy / n);
      }
    }
  Require(foreground >= 2, "VoteKeypoints: the mask has ", foreground, " foreground pixels (at least 2 needed)");

  // The pixels that count inliers: every pixel, or an evenly spaced subset of each list.
  std::vector<VotingPixels> counting(K);
  for (int k = 0; k < K; ++k) {
    const std::size_t n = all[k].size();
    const std::size_t m = options.max_inlier_pixels > 0 ? std::min<std::size_t>(n, options.max_inlier_pixels) : n;
    if (m == n) {
      counting[k] = all[k];
      continue;
    }
    for (std::size_t j = 0; j < m; ++j) {
      const std::size_t i = j * n / m;
      counting[k].Add(all[k].x[i], all[k].y[i], all[k].dx[i], all[k].dy[i]);
    }
  }

  // Steps 1-2 for every (keypoint, hypothesis), each with its own random stream and result slot.
  const int N = options.hypotheses;
  const std::size_t items = static_cast<std::size_t>(K) * N;
  std::vector<Hypothesis> hyps(items);
  const double min_sine = std::sin(options.min_ray_angle);
  const auto cos2 = static_cast<float>(options.inlier_cosine * options.inlier_cosine);
  const int workers = WorkerCount(options.threads, items);
  RunWorkers(workers, [&](int t) {
    const std::size_t begin = items * t / workers, end = items * (t + 1) / workers;
    for (std::size_t item = begin; item < end; ++item) {
      const std::size_t k = item / N;
      if (all[k].size() < 2) continue;
      Rng rng = Rng::ForItem(static_cast<std::uint64_t>(options.seed), item);
      double hx, hy;
      if (!DrawHypothesis(all[k], min_sine, options.max_pair_tries, rng, &hx, &hy)) continue;
      hyps[item].x = hx;
      hyps[item].y = hy;
      hyps[item].inliers = CountInliers(counting[k], static_cast<float>(hx), static_cast<float>(hy), cos2);
    }
  });

  // Step 3, serially in hypothesis order.
  std::vector<KeypointVote> votes(K);
  for (int k = 0; k < K; ++k) {
    const std::vector<Hypothesis> mine(hyps.begin() + static_cast<std::ptrdiff_t>(k) * N,
                                       hyps.begin() + static_cast<std::ptrdiff_t>(k + 1) * N);
    std::vector<int> used;
    for (int i = 0; i < N; ++i)
      if (mine[i].inliers > 0) used.push_back(i);
    if (options.top_hypotheses > 0 && static_cast<int>(used.size()) > options.top_hypotheses) {
      std::stable_sort(used.begin(), used.end(), [&](int a, int b) { return mine[a].inliers > mine[b].inliers; });
      used.resize(options.top_hypotheses);
      std::sort(used.begin(), used.end());
    }
    votes[k] = Summarise(mine, used);
  }
  return votes;
}

}  // namespace pickpose
