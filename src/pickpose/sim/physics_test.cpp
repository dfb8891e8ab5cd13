#include "pickpose/sim/physics.h"

#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/sim/content.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(Oracle, BoxPenetrationKnownCases) {
  const Vec3d unit(1, 1, 1);
  const Pose a = Pose::Identity();
  EXPECT_NEAR(BoxPenetration(unit, a, unit, MakePose(Mat3d::Identity(), Vec3d(0.9, 0, 0))), 0.1, 1e-12);
  EXPECT_NEAR(BoxPenetration(unit, a, unit, MakePose(Mat3d::Identity(), Vec3d(1.1, 0, 0))), 0.0, 1e-12);
  // Rotated by 45 degrees about z, 1.2 apart: corner reaches 1.2 - sqrt(2)/2 = 0.4929 < 0.5.
  const Pose r = MakePose(AxisAngle(Vec3d::UnitZ(), kPi / 4), Vec3d(1.2, 0, 0));
  EXPECT_NEAR(BoxPenetration(unit, a, unit, r), 0.5 - (1.2 - std::sqrt(0.5)), 1e-9);
  // Separated along an edge-edge axis only.
  const Pose e = MakePose(AxisAngle(Vec3d(1, 1, 0).normalized(), 0.3), Vec3d(1.3, 1.3, 0));
  EXPECT_NEAR(BoxPenetration(unit, a, unit, e), 0.0, 1e-12);
}

TEST(Oracle, HullSatAgreesWithBoxSat) {
  Rng rng(3);
  const Vec3d s1(0.3, 0.1, 0.05), s2(0.2, 0.2, 0.04);
  auto corners = [](const Vec3d& s) {
    std::vector<Vec3f> c;
    for (int i = 0; i < 8; ++i)
      c.emplace_back((i & 1 ? 0.5f : -0.5f) * s.x(), (i & 2 ? 0.5f : -0.5f) * s.y(), (i & 4 ? 0.5f : -0.5f) * s.z());
    return c;
  };
  for (int k = 0; k < 20; ++k) {
    const Pose pa = MakePose(AxisAngle(Vec3d(rng.Normal(), rng.Normal(), rng.Normal()).normalized(), rng.Uniform(0, 3)),
                             Vec3d::Zero());
    const Pose pb = MakePose(AxisAngle(Vec3d(rng.Normal(), rng.Normal(), rng.Normal()).normalized(), rng.Uniform(0, 3)),
                             Vec3d(rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2), rng.Uniform(-0.05, 0.05)));
    const double exact = BoxPenetration(s1, pa, s2, pb);
    const double bound = HullPenetration(corners(s1), pa, corners(s2), pb);
    EXPECT_NEAR(bound, exact, 1e-6) << "k=" << k;
    // Near contact (what the pile tests see): move b towards/away from a until the exact depth
    // is about 1 mm (bisection on the offset), then the bound must be within 0.2 mm.
    const Vec3d dir = pb.translation().norm() > 1e-6 ? pb.translation().normalized() : Vec3d::UnitX();
    double lo = 0, hi = 1;  // offset along dir, metres
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      Pose moved = pb;
      moved.translation() = mid * dir;
      (BoxPenetration(s1, pa, s2, moved) > 1e-3 ? lo : hi) = mid;
    }
    Pose near = pb;
    near.translation() = hi * dir;
    const double e1 = BoxPenetration(s1, pa, s2, near);
    const double b1 = HullPenetration(corners(s1), pa, corners(s2), near);
    EXPECT_NEAR(b1, e1, 1e-6) << "near contact, k=" << k;
  }
}

std::vector<PhysicsBody> BinBodies(const BinOptions& bin, std::vector<StaticBox>* parts) {
  *parts = MakeBin(bin, Vec3d(0.5, 0, 0));
  std::vector<PhysicsBody> bodies;
  for (const auto& p : *parts) {
    PhysicsBody b;
    b.box_size = p.size;
    b.mass = 0;
    b.world_from_body = p.world_from_box;
    bodies.push_back(b);
  }
  return bodies;
}

TEST(Physics, TwentyPlanksSettleInABinWithoutInterpenetration) {
  BinOptions bin;
  std::vector<StaticBox> parts;
  std::vector<PhysicsBody> bodies = BinBodies(bin, &parts);
  const std::size_t first = bodies.size();
  Rng rng = Rng::ForItem(42, 0);
  PlankOptions po;
  for (int i = 0; i < 20; ++i) {
    PhysicsBody b;
    b.box_size = SamplePlankSize(po, rng);
    b.mass = 600 * b.box_size.prod();  // pine, 600 kg/m^3
    bodies.push_back(b);
  }
  PhysicsOptions o;
  o.yaw_range_deg = 20;
  DropRegion region{Vec3d(0.5, 0, 0.0), Vec2d(0.1, 0.1)};
  const SettleResult r = DropPile(bodies, region, o, rng);
  EXPECT_TRUE(r.at_rest) << "simulated " << r.simulated_time << " s";
  double worst = 0;
  for (std::size_t i = first; i < bodies.size(); ++i) {
    EXPECT_FALSE(r.lost[i]);
    EXPECT_LT(r.linear_velocity[i].norm(), o.linear_rest);
    EXPECT_LT(r.angular_velocity[i].norm(), o.angular_rest);
    // Inside the bin (walls at x 0.05..0.95, y -0.35..0.35; floor top z = 0).
    const Vec3d t = r.world_from_body[i].translation();
    EXPECT_GT(t.z(), 0.0);
    EXPECT_LT(std::abs(t.y()), bin.inner_width / 2);
    for (std::size_t j = 0; j < bodies.size(); ++j) {
      if (j == i || (j > i && j >= first)) continue;  // each pair once; planks vs all static parts
      const double d = BoxPenetration(bodies[i].box_size, r.world_from_body[i], bodies[j].box_size,
                                      r.world_from_body[j]);
      worst = std::max(worst, d);
      EXPECT_LT(d, 1e-3) << "bodies " << i << " and " << j;
    }
  }
  RecordProperty("worst_penetration_mm", std::to_string(worst * 1000));
  RecordProperty("simulated_s", std::to_string(r.simulated_time));
}

TEST(Physics, ConvexHullsSettleWithoutInterpenetration) {
  BinOptions bin;
  bin.inner_length = 0.4;
  bin.inner_width = 0.3;
  std::vector<StaticBox> parts;
  std::vector<PhysicsBody> bodies = BinBodies(bin, &parts);
  const std::size_t first = bodies.size();
  Rng rng(9);
  for (int i = 0; i < 8; ++i) {
    // Random points on an ellipsoid (a rock-like convex body).
    PhysicsBody b;
    const Vec3d radii(rng.Uniform(0.02, 0.05), rng.Uniform(0.02, 0.05), rng.Uniform(0.02, 0.04));
    for (int k = 0; k < 24; ++k) {
      Vec3d d(rng.Normal(), rng.Normal(), rng.Normal());
      b.hull.push_back(d.normalized().cwiseProduct(radii).cast<float>());
    }
    b.mass = 0.2;
    bodies.push_back(b);
  }
  PhysicsOptions o;
  o.random_orientation = true;
  o.max_hull_points = 0;  // keep every point so the oracle sees the same hull as Bullet
  DropRegion region{Vec3d(0.5, 0, 0), Vec2d(0.08, 0.06)};
  const SettleResult r = DropPile(bodies, region, o, rng);
  EXPECT_TRUE(r.at_rest) << r.simulated_time << " s";
  for (std::size_t i = first; i < bodies.size(); ++i) {
    EXPECT_FALSE(r.lost[i]);
    EXPECT_LT(r.linear_velocity[i].norm(), o.linear_rest) << i;
    EXPECT_LT(r.angular_velocity[i].norm(), o.angular_rest) << i;
    for (std::size_t j = first; j < i; ++j) {
      EXPECT_LT(HullPenetration(bodies[i].hull, r.world_from_body[i], bodies[j].hull, r.world_from_body[j]), 1e-3)
          << i << " " << j;
    }
    // Against the floor (a box): its corners as a hull.
    const auto& floor = parts[1];
    std::vector<Vec3f> fc;
    for (int c = 0; c < 8; ++c)
      fc.emplace_back((c & 1 ? 0.5f : -0.5f) * floor.size.x(), (c & 2 ? 0.5f : -0.5f) * floor.size.y(),
                      (c & 4 ? 0.5f : -0.5f) * floor.size.z());
    EXPECT_LT(HullPenetration(bodies[i].hull, r.world_from_body[i], fc, floor.world_from_box), 1e-3);
  }
}

TEST(Physics, SameSeedSameResult) {
  std::vector<StaticBox> parts;
  std::vector<PhysicsBody> bodies = BinBodies(BinOptions{}, &parts);
  for (int i = 0; i < 5; ++i) {
    PhysicsBody b;
    b.box_size = Vec3d(0.6, 0.1, 0.02);
    bodies.push_back(b);
  }
  PhysicsOptions o;
  DropRegion region{Vec3d(0.5, 0, 0), Vec2d(0.1, 0.1)};
  Rng a(5), b(5);
  const auto ra = DropPile(bodies, region, o, a), rb = DropPile(bodies, region, o, b);
  ASSERT_EQ(ra.steps, rb.steps);
  for (std::size_t i = 0; i < bodies.size(); ++i)
    EXPECT_EQ(ra.world_from_body[i].matrix(), rb.world_from_body[i].matrix());
}

TEST(Physics, TopSelection) {
  std::vector<Pose> poses = {MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.1)),
                             MakePose(Mat3d::Identity(), Vec3d(0.3, 0, 0.3)),
                             MakePose(Mat3d::Identity(), Vec3d(0, 0, 0.2))};
  EXPECT_EQ(HighestBody(poses, {0, 1, 2}), 1);
  EXPECT_EQ(HighestBody(poses, {0, 2}), 2);
  EXPECT_EQ(HighestBody(poses, {}), -1);
  const std::vector<Vec3f> pts = {Vec3f::Zero()};
  std::vector<const std::vector<Vec3f>*> p(3, &pts);
  // Camera 1 m above the origin looking down (camera z = -world z).
  const Pose world_from_camera = MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d(0, 0, 1));
  EXPECT_EQ(SmallestMeanDepth(poses, p, world_from_camera.inverse(), {0, 1, 2}), 1);
  // A camera at x = 1 looking along -x: body 1 (x = 0.3) is the nearest.
  Mat3d r;
  r.col(2) = -Vec3d::UnitX();
  r.col(1) = -Vec3d::UnitZ();
  r.col(0) = r.col(1).cross(r.col(2));
  const Pose side = MakePose(r, Vec3d(1, 0, 0.2));
  EXPECT_EQ(SmallestMeanDepth(poses, p, side.inverse(), {0, 2}), 0);
  EXPECT_EQ(SmallestMeanDepth(poses, p, side.inverse(), {0, 1, 2}), 1);
}

TEST(Physics, BadBodiesThrow) {
  PhysicsBody b;
  b.box_size = Vec3d(0.1, -0.1, 0.1);
  Rng rng(1);
  EXPECT_THROW(DropPile({b}, DropRegion{}, PhysicsOptions{}, rng), Error);
  PhysicsBody h;
  h.hull = {Vec3f::Zero(), Vec3f::UnitX()};
  EXPECT_THROW(DropPile({h}, DropRegion{}, PhysicsOptions{}, rng), Error);
  PhysicsOptions o;
  o.time_step = 0;
  EXPECT_THROW(DropPile({}, DropRegion{}, o, rng), Error);
}

}  // namespace
}  // namespace pickpose
