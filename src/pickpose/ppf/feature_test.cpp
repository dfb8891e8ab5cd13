#include "pickpose/ppf/feature.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

Vec3f RandomUnit(Rng& rng) {
  Vec3f v;
  do {
    v = Vec3f(rng.Normal(), rng.Normal(), rng.Normal());
  } while (v.norm() < 1e-3f);
  return v.normalized();
}

Pose RandomPose(Rng& rng) {
  const Vec3d axis = RandomUnit(rng).cast<double>();
  return MakePose(AxisAngle(axis, rng.Uniform(-M_PI, M_PI)), Vec3d(rng.Normal(), rng.Normal(), rng.Normal()));
}

TEST(PpfFeature, KnownValues) {
  // Two points 1 m apart along x; n1 along x, n2 along y.
  const PpfFeature f = ComputePpf(Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(1, 0, 0), Vec3f(0, 1, 0));
  EXPECT_FLOAT_EQ(f.distance, 1.0f);
  EXPECT_NEAR(f.angle_n1_d, 0.0f, 1e-7);
  EXPECT_NEAR(f.angle_n2_d, M_PI / 2, 1e-6);
  EXPECT_NEAR(f.angle_n1_n2, M_PI / 2, 1e-6);
  // Opposite normals: angle pi, not NaN.
  const PpfFeature g = ComputePpf(Vec3f(0, 0, 0), Vec3f(0, 0, 1), Vec3f(0, 0.1f, 0), Vec3f(0, 0, -1));
  EXPECT_NEAR(g.angle_n1_n2, M_PI, 1e-6);
  EXPECT_NEAR(VectorAngle(Vec3f(1, 0, 0), Vec3f(1, 1e-4f, 0)), 1e-4, 1e-8);  // accurate near 0
}

TEST(PpfFeature, FastAtan2MatchesStdAtan2) {
  Rng rng(3);
  float worst = 0;
  for (int i = 0; i < 200000; ++i) {
    const float y = static_cast<float>(rng.Normal()) * (i % 7 == 0 ? 1e-3f : 1.0f);
    const float x = static_cast<float>(rng.Normal());
    worst = std::max(worst, std::abs(FastAtan2(y, x) - std::atan2(y, x)));
  }
  EXPECT_LT(worst, 2e-5f);
  // Axes, the origin and the branch cut.
  EXPECT_FLOAT_EQ(FastAtan2(0, 1), 0.0f);
  EXPECT_FLOAT_EQ(FastAtan2(1, 0), static_cast<float>(M_PI / 2));
  EXPECT_FLOAT_EQ(FastAtan2(-1, 0), static_cast<float>(-M_PI / 2));
  EXPECT_FLOAT_EQ(FastAtan2(0, -1), static_cast<float>(M_PI));
  EXPECT_FLOAT_EQ(FastAtan2(-0.0f, -1), static_cast<float>(M_PI));  // (-pi, pi], never -pi
  EXPECT_FLOAT_EQ(FastAtan2(0, 0), 0.0f);
  EXPECT_NEAR(FastAtan2(1, 1), M_PI / 4, 2e-5);
}

TEST(PpfFeature, InvariantUnderRigidTransforms) {
  Rng rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3f p1(rng.Normal(), rng.Normal(), rng.Normal()), p2(rng.Normal(), rng.Normal(), rng.Normal());
    const Vec3f n1 = RandomUnit(rng), n2 = RandomUnit(rng);
    const Eigen::Isometry3f t = RandomPose(rng).cast<float>();
    const PpfFeature a = ComputePpf(p1, n1, p2, n2);
    const PpfFeature b = ComputePpf(t * p1, t.linear() * n1, t * p2, t.linear() * n2);
    EXPECT_NEAR(a.distance, b.distance, 1e-5);
    EXPECT_NEAR(a.angle_n1_d, b.angle_n1_d, 1e-4);
    EXPECT_NEAR(a.angle_n2_d, b.angle_n2_d, 1e-4);
    EXPECT_NEAR(a.angle_n1_n2, b.angle_n1_n2, 1e-4);
    // Swapping the points: F(m2, m1) = [d, pi - a2, pi - a1, a3].
    const PpfFeature s = ComputePpf(p2, n2, p1, n1);
    EXPECT_NEAR(s.angle_n1_d, M_PI - a.angle_n2_d, 1e-4);
    EXPECT_NEAR(s.angle_n2_d, M_PI - a.angle_n1_d, 1e-4);
    EXPECT_NEAR(s.angle_n1_n2, a.angle_n1_n2, 1e-5);
  }
}

TEST(PpfFeature, QuantisationAndKeys) {
  PpfQuantizer q;
  q.distance_step = 0.01f;
  q.angle_bins = 30;
  q.distance_bins = 21;
  ASSERT_EQ(q.Check(), "");
  PpfFeature f{0.055f, 0.0f, static_cast<float>(M_PI), static_cast<float>(M_PI / 2 + 1e-3)};
  int b[4];
  q.Bins(f, b);
  EXPECT_EQ(b[0], 5);
  EXPECT_EQ(b[1], 0);
  EXPECT_EQ(b[2], 29);  // pi maps into the last bin, not past it
  EXPECT_EQ(b[3], 15);
  EXPECT_LT(q.Key(f), q.NumKeys());
  f.distance = 5.0f;  // clamped
  q.Bins(f, b);
  EXPECT_EQ(b[0], 20);
  EXPECT_LT(q.Key(f), q.NumKeys());
  PpfQuantizer bad = q;
  bad.distance_step = 0;
  EXPECT_NE(bad.Check(), "");
}

TEST(PpfFeature, AlignToXMapsPointToOriginAndNormalToX) {
  Rng rng(3);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec3f p(rng.Normal(), rng.Normal(), rng.Normal());
    Vec3f n = RandomUnit(rng);
    if (trial == 0) n = -Vec3f::UnitX();  // the antipodal special case
    if (trial == 1) n = Vec3f::UnitX();
    const Eigen::Isometry3f t = AlignToX(p, n);
    EXPECT_LT((t * p).norm(), 1e-5);
    EXPECT_LT((t.linear() * n - Vec3f::UnitX()).norm(), 1e-5);
    EXPECT_NEAR(t.linear().determinant(), 1.0f, 1e-5);
  }
}

TEST(PpfFeature, AlphaWrapAndBins) {
  EXPECT_NEAR(WrapAngle(3 * M_PI / 2), -M_PI / 2, 1e-6);
  EXPECT_NEAR(WrapAngle(-3 * M_PI / 2), M_PI / 2, 1e-6);
  EXPECT_NEAR(WrapAngle(static_cast<float>(-M_PI)), static_cast<float>(M_PI), 1e-6);
  for (int b = 0; b < 30; ++b) EXPECT_EQ(AlphaBin(AlphaBinCentre(b, 30), 30), b);
  EXPECT_EQ(AlphaBin(static_cast<float>(M_PI), 30), 29);
  EXPECT_EQ(AlphaBin(static_cast<float>(-M_PI), 30), 0);
}

// Plank paper Eq. 8-9: with alpha = alpha_m - alpha_s, T_s^-1 R_x(alpha) T_m maps the model pair
// onto the scene pair, and recovers the true camera_from_object.
TEST(PpfFeature, AlphaGivesThePoseThatMapsModelPairOntoScenePair) {
  Rng rng(11);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3f m1(rng.Normal(), rng.Normal(), rng.Normal()), m2(rng.Normal(), rng.Normal(), rng.Normal());
    const Vec3f n1 = RandomUnit(rng);
    const Pose truth = RandomPose(rng);
    const Eigen::Isometry3f tf = truth.cast<float>();
    const Vec3f s1 = tf * m1, s2 = tf * m2, sn1 = tf.linear() * n1;
    const Eigen::Isometry3f tm = AlignToX(m1, n1), ts = AlignToX(s1, sn1);
    const float alpha = WrapAngle(PlanarAngle(tm * m2) - PlanarAngle(ts * s2));
    const Pose pose = PoseFromAlignment(ts, tm, alpha);
    EXPECT_LT((pose.cast<float>() * m2 - s2).norm(), 1e-4) << trial;
    EXPECT_LT((pose.cast<float>() * m1 - s1).norm(), 1e-4);
    EXPECT_LT(RotationAngle(pose.linear(), truth.linear()), 1e-3);
    EXPECT_LT((pose.translation() - truth.translation()).norm(), 1e-4);
  }
}

}  // namespace
}  // namespace pickpose
