#include "pickpose/trial/push_physics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/grasp/test_util.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

const std::vector<double> kRegion{0.20, -0.35, 0.0, 1.10, 0.35, 0.5};

using grasp_test::PlankBounds;

// A floor (z = 0) and a 600 x 100 x 20 mm pine plank standing on its long edge, settled.
struct Floor {
  PhysicsWorld world;
  int plank = -1;
  Floor(const Vec2d& xy) {
    PhysicsBody floor;
    floor.box_size = Vec3d(2, 2, 0.1);
    floor.mass = 0;
    world.Add(floor, MakePose(Mat3d::Identity(), Vec3d(0.65, 0, -0.05)));
    PhysicsBody plank_body;
    plank_body.box_size = Vec3d(0.6, 0.1, 0.02);
    plank_body.mass = 500 * plank_body.box_size.prod();
    plank = world.Add(plank_body, MakePose(AxisAngle(Vec3d::UnitX(), kPi / 2), Vec3d(xy.x(), xy.y(), 0.0505)));
    world.Settle(2.0);
  }
};

TEST(PushPhysics, ABoardOnItsEdgeIsToppledFlat) {
  Floor f(Vec2d(0.65, 0.15));
  const Pose before = f.world.PoseOf(f.plank);
  ASSERT_GT(std::abs(before.linear().col(1).z()), 0.99);  // its width stands vertical
  const SuctionGripper g;
  const PushPlan plan = PlanPush(before, PlankBounds(), {}, g, kRegion);
  ASSERT_TRUE(plan.feasible) << plan.reason;
  const std::size_t bodies = f.world.Bodies().size();
  const PushRun run = RunPush(f.world, g, plan);
  EXPECT_FALSE(run.stopped) << run.detail;
  EXPECT_NEAR(run.swept, 0.13, 1e-6);  // standoff + distance
  // Descent 0.15 m, sweep 0.13 m, lift 0.15 m at 0.2 m/s.
  EXPECT_NEAR(run.simulated_time, 0.43 / 0.2, 0.02);
  EXPECT_EQ(f.world.Bodies().size(), bodies);  // the pusher is gone
  f.world.Settle(3.0);
  const Pose after = f.world.PoseOf(f.plank);
  EXPECT_GT(std::abs(after.linear().col(2).z()), 0.95) << "the board should lie on its face";
  EXPECT_LT(after.translation().z(), 0.02);
  EXPECT_LT(after.translation().y(), before.translation().y());  // moved towards the middle
}

TEST(PushPhysics, TheForceLimitStopsTheSweepOnContact) {
  Floor f(Vec2d(0.65, 0.15));
  const SuctionGripper g;
  const PushPlan plan = PlanPush(f.world.PoseOf(f.plank), PlankBounds(), {}, g, kRegion);
  ASSERT_TRUE(plan.feasible) << plan.reason;
  PushRunOptions o;
  o.max_force = 0.5;  // N: stops at the first touch
  const PushRun run = RunPush(f.world, g, plan, o);
  EXPECT_TRUE(run.stopped);
  EXPECT_NE(run.detail.find("force limit"), std::string::npos) << run.detail;
  EXPECT_GT(run.swept, 0.02);   // the standoff was crossed ...
  EXPECT_LT(run.swept, 0.06);   // ... and it stopped at the board
}

TEST(PushPhysics, RefusesAnInfeasiblePlanAndBadOptions) {
  Floor f(Vec2d(0.65, 0.15));
  PushPlan none;
  none.reason = "no room";
  EXPECT_THROW(RunPush(f.world, SuctionGripper{}, none), Error);
  const PushPlan plan = PlanPush(f.world.PoseOf(f.plank), PlankBounds(), {}, SuctionGripper{}, kRegion);
  PushRunOptions o;
  o.speed = 0;
  EXPECT_THROW(RunPush(f.world, SuctionGripper{}, plan, o), Error);
}

}  // namespace
}  // namespace pickpose
