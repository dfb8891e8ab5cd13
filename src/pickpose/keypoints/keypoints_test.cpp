#include "pickpose/keypoints/keypoints.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/test_support.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/io/test_support.h"

namespace pickpose {
namespace {

// Smallest distance between two of the given points.
double MinPairDistance(const std::vector<Vec3f>& points) {
  double best = std::numeric_limits<double>::max();
  for (std::size_t i = 0; i < points.size(); ++i)
    for (std::size_t j = i + 1; j < points.size(); ++j) best = std::min(best, double((points[i] - points[j]).norm()));
  return best;
}

TEST(Sha256, KnownDigests) {
  // FIPS 180-2 examples.
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(MeshSha256("abc"), Sha256Hex("abc"));
  EXPECT_EQ(Sha256Hex(std::string("a\0b", 3)).size(), 64u);
  EXPECT_NE(Sha256Hex(std::string("a\0b", 3)), Sha256Hex("a"));  // bytes after a NUL count
}

TEST(Sha256, UnreadableFileIsAnErrorNamingIt) {
  try {
    MeshFileSha256("/nonexistent/cat.ply");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/cat.ply"), std::string::npos) << e.what();
  }
}

TEST(FarthestPointSample, PointsOnALine) {
  // 0, 1, ..., 10 on x: the centroid is 5; the first pick is an end (0, the lowest index of the
  // tie), then the other end, then the middle.
  std::vector<Vec3f> points;
  for (int i = 0; i <= 10; ++i) points.emplace_back(static_cast<float>(i), 0.f, 0.f);
  EXPECT_EQ(FarthestPointSample(points, 3), (std::vector<int>{0, 10, 5}));
}

TEST(FarthestPointSample, EachPickIsTheFarthestFromThoseBefore) {
  Rng rng(7);
  std::vector<Vec3f> points;
  for (int i = 0; i < 500; ++i) points.emplace_back(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-0.2, 0.2));
  const std::vector<int> picks = FarthestPointSample(points, 8);
  ASSERT_EQ(picks.size(), 8u);
  // Oracle: brute force over all points at each step.
  Vec3d centroid = Vec3d::Zero();
  for (const Vec3f& p : points) centroid += p.cast<double>();
  centroid /= points.size();
  for (const Vec3f& p : points)
    EXPECT_LE((p.cast<double>() - centroid).norm(), (points[picks[0]].cast<double>() - centroid).norm() + 1e-6);
  for (std::size_t s = 1; s < picks.size(); ++s) {
    auto nearest = [&](const Vec3f& p) {
      float d = std::numeric_limits<float>::max();
      for (std::size_t t = 0; t < s; ++t) d = std::min(d, (p - points[picks[t]]).norm());
      return d;
    };
    const float chosen = nearest(points[picks[s]]);
    for (const Vec3f& p : points) EXPECT_LE(nearest(p), chosen + 1e-6f);
  }
}

TEST(FarthestPointSample, BadInput) {
  EXPECT_THROW(FarthestPointSample({Vec3f::Zero()}, 2), Error);
  EXPECT_THROW(FarthestPointSample({Vec3f::Zero(), Vec3f::Constant(NAN)}, 1), Error);
  EXPECT_TRUE(FarthestPointSample({}, 0).empty());
}

TEST(SelectKeypoints, BoxHasEightSpreadSurfacePointsAndTheCentreLast) {
  const Vec3f h(0.05f, 0.03f, 0.02f);
  const Mesh box = test_support::BoxMesh(h);
  const std::vector<Vec3f> keypoints = SelectKeypoints(box);
  ASSERT_EQ(keypoints.size(), 9u);
  EXPECT_LT(keypoints[8].norm(), 1e-6f);  // the box's centre
  for (int i = 0; i < 8; ++i) {
    // On the surface: on at least one face plane, inside the box.
    const Vec3f a = keypoints[i].cwiseAbs();
    EXPECT_TRUE((a.array() <= h.array() + 1e-6f).all()) << i;
    EXPECT_LT((h - a).minCoeff(), 1e-6f) << i;
  }
  EXPECT_EQ(SelectKeypoints(box), keypoints);  // deterministic
}

TEST(SelectKeypoints, LmoCatKeypointsAreFartherApartThanRandomOnes) {
  if (!test_support::HasLmoModel(6)) GTEST_SKIP() << test_support::LmoModelPath(6) << " absent";
  const Mesh cat = test_support::ReadLmoModel(6);
  const std::vector<Vec3f> keypoints = SelectKeypoints(cat);
  ASSERT_EQ(keypoints.size(), 9u);
  const Bounds b = ComputeBounds(cat.vertices);
  EXPECT_LT((keypoints[8] - 0.5f * (b.min + b.max)).norm(), 1e-7f);
  const std::vector<Vec3f> surface(keypoints.begin(), keypoints.begin() + 8);
  const double fps_spread = MinPairDistance(surface);
  // 20 random sets of 8 surface samples are all less spread out.
  Rng rng(3);
  const PointCloud samples = SampleSurface(cat, 20000, rng);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<Vec3f> random;
    for (int i = 0; i < 8; ++i) random.push_back(samples.points[rng.Below(static_cast<std::uint32_t>(samples.size()))]);
    EXPECT_LT(MinPairDistance(random), fps_spread) << trial;
  }
  EXPECT_GT(fps_spread, 0.04);  // metres, the cat is 0.155 m across
}

TEST(KeypointSet, RefusesAnotherMeshNamingBothHashes) {
  if (!test_support::HasLmoModel(6) || !test_support::HasLmoModel(8))
    GTEST_SKIP() << "LM-O models 6 and 8 absent (" << test_support::LmoModelPath(6) << ")";
  const std::string cat_sha = MeshFileSha256(test_support::LmoModelPath(6));
  const std::string driller_sha = MeshFileSha256(test_support::LmoModelPath(8));
  ASSERT_NE(cat_sha, driller_sha);
  const KeypointSet set = MakeKeypointSet(test_support::ReadLmoModel(6), cat_sha);
  EXPECT_EQ(set.points.size(), 9u);
  EXPECT_NO_THROW(RequireSameMesh(set, cat_sha, "obj_000006.ply"));
  try {
    RequireSameMesh(set, driller_sha, "obj_000008.ply");
    FAIL() << "a mismatched mesh was accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(cat_sha), std::string::npos) << what;
    EXPECT_NE(what.find(driller_sha), std::string::npos) << what;
    EXPECT_NE(what.find("obj_000008.ply"), std::string::npos) << what;
  }
}

TEST(KeypointSet, CheckNamesTheProblem) {
  KeypointSet set{std::vector<Vec3f>(9, Vec3f::Zero()), Sha256Hex("mesh")};
  EXPECT_EQ(set.Check(), "");
  set.mesh_sha256 = "ABC";
  EXPECT_NE(set.Check().find("64 lower-case hex"), std::string::npos);
  set.mesh_sha256 = Sha256Hex("mesh");
  set.points.resize(3);
  EXPECT_NE(set.Check().find("at least 4"), std::string::npos);
  set.points = std::vector<Vec3f>(9, Vec3f::Zero());
  set.points[2].x() = NAN;
  EXPECT_NE(set.Check().find("keypoint 2"), std::string::npos);
  EXPECT_THROW(RequireSameMesh(set, set.mesh_sha256, "m.ply"), Error);
}

TEST(KeypointOptions, Check) {
  KeypointOptions o;
  EXPECT_EQ(o.Check(), "");
  o.surface_keypoints = 2;
  EXPECT_NE(o.Check(), "");
  o = {};
  o.surface_samples = 4;
  EXPECT_NE(o.Check(), "");
  EXPECT_THROW(SelectKeypoints(test_support::BoxMesh(Vec3f::Constant(0.1f)), o), Error);
  EXPECT_THROW(SelectKeypoints(Mesh{}), Error);
}

}  // namespace
}  // namespace pickpose
