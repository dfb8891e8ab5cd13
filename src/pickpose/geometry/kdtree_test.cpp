#include "pickpose/geometry/kdtree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pickpose/core/random.h"

namespace pickpose {
namespace {

std::vector<Vec3f> RandomCloud(Rng& rng, int n, bool with_nan) {
  std::vector<Vec3f> points(n);
  for (int i = 0; i < n; ++i) {
    points[i] = Vec3f(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    if (with_nan && rng.Below(10) == 0) points[i].y() = std::numeric_limits<float>::quiet_NaN();
    if (with_nan && rng.Below(50) == 0) points[i].z() = std::numeric_limits<float>::infinity();
  }
  return points;
}

// Brute-force oracle: finite points sorted by (squared distance, index).
std::vector<std::pair<float, int>> BruteForce(const std::vector<Vec3f>& points, const Vec3f& q) {
  std::vector<std::pair<float, int>> all;
  for (int i = 0; i < static_cast<int>(points.size()); ++i) {
    if (points[i].allFinite()) all.push_back({(points[i] - q).squaredNorm(), i});
  }
  std::sort(all.begin(), all.end());
  return all;
}

TEST(KdTree, KnnAndRadiusMatchBruteForce) {
  Rng rng(7);
  for (bool with_nan : {false, true}) {
    const std::vector<Vec3f> points = RandomCloud(rng, 2000, with_nan);
    const KdTree tree(points, 8);
    const auto finite = std::count_if(points.begin(), points.end(), [](const Vec3f& p) { return p.allFinite(); });
    EXPECT_EQ(tree.size(), static_cast<std::size_t>(finite));
    std::vector<int> idx;
    std::vector<float> d2;
    for (int q = 0; q < 100; ++q) {
      const Vec3f query(rng.Uniform(-1.2, 1.2), rng.Uniform(-1.2, 1.2), rng.Uniform(-1.2, 1.2));
      const auto oracle = BruteForce(points, query);
      for (int k : {1, 7, 32}) {
        tree.Knn(query, k, idx, d2);
        ASSERT_EQ(idx.size(), static_cast<std::size_t>(k));
        for (int j = 0; j < k; ++j) {
          EXPECT_NEAR(d2[j], oracle[j].first, 1e-6f);
          EXPECT_NEAR((points[idx[j]] - query).squaredNorm(), d2[j], 1e-6f);
          EXPECT_TRUE(points[idx[j]].allFinite());
        }
      }
      float nearest_d2 = 0;
      const int nearest = tree.Nearest(query, &nearest_d2);
      EXPECT_NEAR(nearest_d2, oracle[0].first, 1e-6f);
      EXPECT_NEAR((points[nearest] - query).squaredNorm(), oracle[0].first, 1e-6f);
      const float radius = 0.2f;
      tree.Radius(query, radius, idx, d2);
      std::vector<int> expected;
      for (const auto& [e, i] : oracle)
        if (e < radius * radius) expected.push_back(i);
      // Same set (allow points lying at the radius up to float rounding).
      std::vector<int> got = idx;
      std::sort(got.begin(), got.end());
      std::sort(expected.begin(), expected.end());
      EXPECT_EQ(got, expected);
      EXPECT_TRUE(std::is_sorted(d2.begin(), d2.end()));
      tree.RadiusUnsorted(query, radius, idx);
      std::sort(idx.begin(), idx.end());
      EXPECT_EQ(idx, expected);
    }
  }
}

TEST(KdTree, EmptySingleAndAllNan) {
  std::vector<int> idx;
  std::vector<float> d2;
  const std::vector<Vec3f> empty;
  const KdTree none(empty);
  EXPECT_EQ(none.size(), 0u);
  EXPECT_EQ(none.Nearest(Vec3f::Zero()), -1);
  none.Knn(Vec3f::Zero(), 5, idx, d2);
  EXPECT_TRUE(idx.empty());
  none.Radius(Vec3f::Zero(), 1.0f, idx, d2);
  EXPECT_TRUE(idx.empty());

  const std::vector<Vec3f> one = {Vec3f(1, 2, 3)};
  const KdTree single(one);
  float e = 0;
  EXPECT_EQ(single.Nearest(Vec3f(1, 2, 4), &e), 0);
  EXPECT_FLOAT_EQ(e, 1.0f);
  single.Knn(Vec3f::Zero(), 5, idx, d2);
  ASSERT_EQ(idx.size(), 1u);
  single.Radius(Vec3f(1, 2, 3.5f), 0.4f, idx, d2);
  EXPECT_TRUE(idx.empty());
  single.Radius(Vec3f(1, 2, 3.5f), 0.6f, idx, d2);
  EXPECT_EQ(idx.size(), 1u);

  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<Vec3f> nans = {Vec3f::Constant(nan), Vec3f(nan, 0, 0), Vec3f(0, 0, 1), Vec3f::Constant(nan)};
  const KdTree partial(nans);
  EXPECT_EQ(partial.size(), 1u);
  EXPECT_EQ(partial.Nearest(Vec3f::Zero()), 2);
  // A NaN query gives no result rather than garbage.
  EXPECT_EQ(partial.Nearest(Vec3f::Constant(nan)), -1);
  partial.Knn(Vec3f::Constant(nan), 3, idx, d2);
  EXPECT_TRUE(idx.empty());
  const std::vector<Vec3f> all_nan(10, Vec3f::Constant(nan));
  const KdTree nothing(all_nan);
  EXPECT_EQ(nothing.size(), 0u);
  EXPECT_EQ(nothing.Nearest(Vec3f::Zero()), -1);
}

TEST(KdTree, MovedTreeStillAnswers) {
  Rng rng(3);
  const std::vector<Vec3f> points = RandomCloud(rng, 500, false);
  KdTree a(points);
  KdTree b(std::move(a));
  const auto oracle = BruteForce(points, Vec3f::Zero());
  EXPECT_EQ(b.Nearest(Vec3f::Zero()), oracle[0].second);
}

}  // namespace
}  // namespace pickpose
