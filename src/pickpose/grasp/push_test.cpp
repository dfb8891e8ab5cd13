#include "pickpose/grasp/push.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/grasp/test_util.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

using grasp_test::PlankBounds;

// A bin 0.9 x 0.7 m centred at (0.65, 0), its floor at z = 0.
const std::vector<double> kRegion{0.20, -0.35, 0.0, 1.10, 0.35, 0.5};

// A plank standing on its long edge: 0.1 m high, its length along base x, centred at `xy`.
Pose OnEdge(const Vec2d& xy) { return MakePose(AxisAngle(Vec3d::UnitX(), kPi / 2), Vec3d(xy.x(), xy.y(), 0.05)); }

TEST(PlanPush, SweepsABoardOnItsEdgeSidewaysTowardsTheMiddleJustBelowItsTop) {
  const Pose board = OnEdge(Vec2d(0.65, 0.15));  // in the bin's upper half
  const SuctionGripper g;
  const PushPlan p = PlanPush(board, PlankBounds(), {}, g, kRegion);
  ASSERT_TRUE(p.feasible) << p.reason;
  EXPECT_NEAR(p.top_z, 0.10, 1e-9);
  // Across the board (base y), towards the bin's centre line (y = 0): -y.
  EXPECT_NEAR(p.direction.y(), -1.0, 1e-9);
  EXPECT_NEAR(p.direction.z(), 0.0, 1e-12);
  // The pusher's lower edge 15 mm under the top; cups down; its length along the board.
  EXPECT_NEAR(p.base_from_start.translation().z(), 0.085, 1e-9);
  EXPECT_NEAR(p.base_from_start.linear().col(2).z(), -1.0, 1e-9);
  EXPECT_NEAR(std::abs(p.base_from_start.linear().col(0).x()), 1.0, 1e-9);
  // It starts beside the board on the far side (no overlap with the board's 10 mm half thickness)
  // and ends past the board's side.
  const double half_pusher = 0.5 * PusherSize(g).y();
  EXPECT_GT(p.base_from_start.translation().y() - half_pusher, 0.15 + 0.01 - 1e-9);
  EXPECT_LT(p.base_from_end.translation().y() - half_pusher, 0.15 + 0.01);
  EXPECT_NEAR(p.base_from_above.translation().z() - p.base_from_start.translation().z(), 0.15, 1e-9);
  // The mirror board in the lower half is pushed the other way (+y).
  const PushPlan q = PlanPush(OnEdge(Vec2d(0.65, -0.15)), PlankBounds(), {}, g, kRegion);
  ASSERT_TRUE(q.feasible) << q.reason;
  EXPECT_NEAR(q.direction.y(), 1.0, 1e-9);
}

TEST(PlanPush, TurnsToTheOtherSideWhenTheWallLeavesNoRoomAndRefusesWhenNeitherFits) {
  const SuctionGripper g;
  // Near the -y wall the start of a sweep towards the middle (+y) would leave the bin: the
  // pusher goes in from the middle's side and sweeps towards the wall.
  const Pose near_wall = OnEdge(Vec2d(0.65, -0.23));
  const PushPlan p = PlanPush(near_wall, PlankBounds(), {}, g, kRegion);
  ASSERT_TRUE(p.feasible) << p.reason;
  EXPECT_NEAR(p.direction.y(), -1.0, 1e-9);
  EXPECT_GT(p.base_from_start.translation().y(), -0.23);
  const std::vector<double> narrow{0.20, -0.09, 0.0, 1.10, 0.09, 0.5};
  const PushPlan n = PlanPush(OnEdge(Vec2d(0.65, 0.0)), PlankBounds(), {}, g, narrow);
  EXPECT_FALSE(n.feasible);
  EXPECT_NE(n.reason.find("does not fit"), std::string::npos) << n.reason;
}

TEST(PlanPush, RisesAboveWhatIsMeasuredUnderTheStartAndRefusesWhenThatReachesTheTop) {
  const SuctionGripper g;
  const Pose board = OnEdge(Vec2d(0.65, 0.15));
  // A flat neighbour under the start, its top at 8.8 cm: the pusher rides 5 mm above it.
  std::vector<Vec3f> pts;
  for (double x = 0.4; x <= 0.9; x += 0.01)
    for (double y = 0.17; y <= 0.30; y += 0.01) pts.emplace_back(x, y, 0.088);
  const PushPlan p = PlanPush(board, PlankBounds(), pts, g, kRegion);
  ASSERT_TRUE(p.feasible) << p.reason;
  EXPECT_NEAR(p.direction.y(), -1.0, 1e-9);
  EXPECT_NEAR(p.base_from_start.translation().z(), 0.093, 1e-6);
  // Something as high as the board on both sides: nothing to push against.
  for (double x = 0.4; x <= 0.9; x += 0.01)
    for (double y = -0.30; y <= 0.30; y += 0.01)
      if (std::abs(y - 0.15) > 0.012) pts.emplace_back(x, y, 0.10);
  const PushPlan q = PlanPush(board, PlankBounds(), pts, g, kRegion);
  EXPECT_FALSE(q.feasible);
  EXPECT_NE(q.reason.find("reaches up to its top"), std::string::npos) << q.reason;
}

TEST(PlanPush, PlanPushesOffersBothSidesPreferredFirst) {
  const SuctionGripper g;
  const std::vector<PushPlan> plans = PlanPushes(OnEdge(Vec2d(0.65, 0.05)), PlankBounds(), {}, g, kRegion);
  ASSERT_EQ(plans.size(), 2u);
  EXPECT_NEAR(plans[0].direction.y(), -1.0, 1e-9);
  EXPECT_NEAR(plans[1].direction.y(), 1.0, 1e-9);
  EXPECT_NEAR(plans[0].base_from_start.translation().z(), plans[1].base_from_start.translation().z(), 1e-12);
  EXPECT_EQ(PlanPush(OnEdge(Vec2d(0.65, 0.05)), PlankBounds(), {}, g, kRegion).direction, plans[0].direction);
  std::string reason;
  const std::vector<double> narrow{0.20, -0.09, 0.0, 1.10, 0.09, 0.5};
  EXPECT_TRUE(PlanPushes(OnEdge(Vec2d(0.65, 0.0)), PlankBounds(), {}, g, narrow, {}, &reason).empty());
  EXPECT_NE(reason.find("does not fit"), std::string::npos) << reason;
}

TEST(PlanPush, ABoardStandingOnItsEndIsPushedTowardsTheMiddle) {
  const Pose standing = MakePose(AxisAngle(Vec3d::UnitY(), kPi / 2), Vec3d(0.55, 0.05, 0.30));
  const PushPlan p = PlanPush(standing, PlankBounds(), {}, SuctionGripper{}, kRegion);
  ASSERT_TRUE(p.feasible) << p.reason;
  const Vec2d to_centre = (Vec2d(0.65, 0.0) - Vec2d(0.55, 0.05)).normalized();
  EXPECT_NEAR(p.direction.head<2>().dot(to_centre), 1.0, 1e-9);
  EXPECT_NEAR(p.top_z, 0.60, 1e-6);
}

TEST(PlanPush, RefusesBadInputByName) {
  const SuctionGripper g;
  PushOptions o;
  o.min_bite = 0.05;  // more than depth_below_top
  EXPECT_THROW(PlanPush(OnEdge(Vec2d(0.65, 0.1)), PlankBounds(), {}, g, kRegion, o), Error);
  EXPECT_THROW(PlanPush(OnEdge(Vec2d(0.65, 0.1)), PlankBounds(), {}, g, {0, 0, 0}), Error);
  Pose nan = OnEdge(Vec2d(0.65, 0.1));
  nan.translation().x() = std::nan("");
  EXPECT_THROW(PlanPush(nan, PlankBounds(), {}, g, kRegion), Error);
  // Non-finite measurements are skipped.
  const PushPlan p = PlanPush(OnEdge(Vec2d(0.65, 0.1)), PlankBounds(), {Vec3f(NAN, 0, 0)}, g, kRegion);
  EXPECT_TRUE(p.feasible) << p.reason;
}

}  // namespace
}  // namespace pickpose
