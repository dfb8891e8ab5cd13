#include "pickpose/grasp/suction.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/grasp/test_util.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

using grasp_test::PlankBounds;

// Measured points of a plank's top face (2 mm grid) at base_from_object, plus extra points.
std::vector<Vec3f> TopFacePoints(const Pose& base_from_object, double l = 0.6, double w = 0.1, double t = 0.02) {
  std::vector<Vec3f> pts;
  for (double y = -w / 2; y <= w / 2; y += 0.002)
    for (double x = -l / 2; x <= l / 2; x += 0.002)
      pts.push_back((base_from_object * Vec3d(x, y, t / 2)).cast<float>());
  return pts;
}

TEST(SuctionGripper, LayoutIsTwoRowsOfThreeAndTheForceIsPressureTimesArea) {
  const SuctionGripper g;
  EXPECT_EQ(g.Check(), "");
  const auto cups = g.CupCentres();
  ASSERT_EQ(cups.size(), 6u);
  EXPECT_NEAR(cups[0].x(), -0.25, 1e-12);
  EXPECT_NEAR(cups[0].y(), -0.0175, 1e-12);
  EXPECT_NEAR(cups[5].x(), 0.25, 1e-12);
  EXPECT_NEAR(cups[5].y(), 0.0175, 1e-12);
  EXPECT_NEAR(g.CupForce(), 60000 * kPi * 0.015 * 0.015, 1e-9);  // 42.4 N
  SuctionGripper bad = g;
  bad.row_spacing = 0.01;
  EXPECT_NE(bad.Check(), "");
}

TEST(PlanSuctionGrasp, FlatPlankIsGraspedAtItsCentreFromAbove) {
  const Pose base_from_object = MakePose(AxisAngle(Vec3d::UnitZ(), 0.3), Vec3d(0.6, 0.1, 0.05));
  const SuctionGripper g;
  const SuctionGrasp s = PlanSuctionGrasp(base_from_object, PlankBounds(), TopFacePoints(base_from_object), g);
  ASSERT_TRUE(s.feasible) << s.reason;
  EXPECT_NEAR(s.shift.norm(), 0.0, 1e-12);
  // Tool z points down into the plank; the lips lie on the top face; x along the plank.
  EXPECT_NEAR(s.base_from_tool.linear().col(2).dot(Vec3d(0, 0, -1)), 1.0, 1e-9);
  EXPECT_NEAR(s.base_from_tool.translation().z(), 0.06, 1e-9);
  EXPECT_NEAR(std::abs(s.base_from_tool.linear().col(0).dot(base_from_object.linear().col(0))), 1.0, 1e-9);
  // The pre-grasp is 20 cm above, along the approach.
  EXPECT_NEAR((s.base_from_pregrasp.translation() - s.base_from_tool.translation()).norm(), 0.2, 1e-9);
  EXPECT_NEAR(s.base_from_pregrasp.translation().z(), 0.26, 1e-9);
  EXPECT_GE(s.min_support, 0.99);
}

TEST(PlanSuctionGrasp, FrameAlgebraRoundTrips) {
  // base_from_object = base_from_hand * hand_from_camera * camera_from_object (plank paper Eq. 10):
  // planning in the base frame from a camera estimate, then going back, gives the same tool pose.
  const Pose base_from_hand = MakePose(AxisAngle(Vec3d(1, 2, 3).normalized(), 2.5), Vec3d(0.4, -0.1, 0.9));
  const Pose hand_from_camera = MakePose(AxisAngle(Vec3d::UnitZ(), 0.1), Vec3d(0, 0.055, 0.01));
  const Pose base_from_object = MakePose(AxisAngle(Vec3d(0.1, 0.2, 1).normalized(), 0.7), Vec3d(0.7, 0, 0.1));
  const Pose camera_from_object = (base_from_hand * hand_from_camera).inverse() * base_from_object;
  const Pose chained = base_from_hand * hand_from_camera * camera_from_object;
  EXPECT_TRUE(chained.isApprox(base_from_object, 1e-12));
  const SuctionGripper g;
  const SuctionGrasp s = PlanSuctionGrasp(chained, PlankBounds(), TopFacePoints(chained), g);
  ASSERT_TRUE(s.feasible) << s.reason;
  // The flange pose for the arm and back.
  const Pose base_from_flange = s.base_from_tool * g.HandFromTool().inverse();
  EXPECT_TRUE((base_from_flange * g.HandFromTool()).isApprox(s.base_from_tool, 1e-12));
  EXPECT_NEAR((base_from_flange.translation() - s.base_from_tool.translation()).norm(), g.flange_offset, 1e-12);
  // The tool in the object frame is on the top face whichever way the plank was estimated
  // (a box pose P and P * S, S a symmetry, give the same face).
  const Pose sym = base_from_object * MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d::Zero());
  const SuctionGrasp s2 = PlanSuctionGrasp(sym, PlankBounds(), TopFacePoints(chained), g);
  ASSERT_TRUE(s2.feasible) << s2.reason;
  EXPECT_NEAR((s2.base_from_tool.translation() - s.base_from_tool.translation()).norm(), 0.0, 1e-9);
}

TEST(PlanSuctionGrasp, SlidesAwayFromANeighbourLyingAcross) {
  const Pose base_from_object = MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.05));
  std::vector<Vec3f> pts = TopFacePoints(base_from_object);
  // Two boards stacked across the right end of the plank, 40 mm above its face, from x = +0.26
  // (object frame): the centred palm (x up to 0.265, 45 mm above the face) would hit them; 3 cm
  // to the left it is free.
  for (double y = -0.2; y <= 0.2; y += 0.002)
    for (double x = 0.26; x <= 0.36; x += 0.002) pts.push_back(Vec3f(0.6 + x, y, 0.10f));
  const SuctionGripper g;
  const SuctionGrasp s = PlanSuctionGrasp(base_from_object, PlankBounds(), pts, g);
  ASSERT_TRUE(s.feasible) << s.reason;
  EXPECT_LT(s.shift.x(), -0.005);  // slid to the free left end
  EXPECT_LE(s.blocking_cells, 2);
  // One board lying across the middle, 20 mm above the face, between the cups: it passes under
  // the palm. Two stacked (40 mm) would not, and there is no room to slide the palm past them.
  std::vector<Vec3f> one = TopFacePoints(base_from_object);
  for (double y = -0.2; y <= 0.2; y += 0.002)
    for (double x = -0.05; x <= 0.05; x += 0.002) one.push_back(Vec3f(0.6 + x, y, 0.08f));
  // The middle cups (x = 0) sit under it: so the grasp slides, but cannot leave the middle cups
  // clear within the face either: refused.
  EXPECT_FALSE(PlanSuctionGrasp(base_from_object, PlankBounds(), one, g).feasible);
  std::vector<Vec3f> between = TopFacePoints(base_from_object);
  for (double y = -0.2; y <= 0.2; y += 0.002)
    for (double x = 0.08; x <= 0.17; x += 0.002) between.push_back(Vec3f(0.6 + x, y, 0.08f));
  const SuctionGrasp under = PlanSuctionGrasp(base_from_object, PlankBounds(), between, g);
  EXPECT_TRUE(under.feasible) << under.reason;  // between the cups at x = 0 and 0.25, under the palm
  std::vector<Vec3f> mid = TopFacePoints(base_from_object);
  for (double y = -0.2; y <= 0.2; y += 0.002)
    for (double x = -0.05; x <= 0.05; x += 0.002) mid.push_back(Vec3f(0.6 + x, y, 0.10f));
  const SuctionGrasp blocked = PlanSuctionGrasp(base_from_object, PlankBounds(), mid, g);
  EXPECT_FALSE(blocked.feasible);
  EXPECT_NE(blocked.reason.find("above the face"), std::string::npos) << blocked.reason;
}

TEST(PlanSuctionGrasp, CupsOffTheMeasuredBoardAreRefused) {
  // The estimate is 50 mm off across the board: the measured face supports only one row of cups.
  const Pose truth = MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.05));
  const Pose estimate = MakePose(Mat3d::Identity(), Vec3d(0.6, 0.05, 0.05));
  SuctionPlanOptions o;
  const SuctionGrasp s = PlanSuctionGrasp(estimate, PlankBounds(), TopFacePoints(truth), SuctionGripper(), o);
  EXPECT_FALSE(s.feasible);
  EXPECT_NE(s.reason.find("measured surface"), std::string::npos) << s.reason;
  // Nothing measured at all: no support either.
  EXPECT_FALSE(PlanSuctionGrasp(truth, PlankBounds(), {}, SuctionGripper(), o).feasible);
}

TEST(PlanSuctionGrasp, AYawErrorIsTurnedBackOntoTheMeasuredBoard) {
  // The estimate is turned 2.5 degrees about the vertical: the outer cups (250 mm out) swing
  // 11 mm across; with rows 55 mm apart a rim lies 3 mm over the board's edge, where the floor
  // 2 cm below is measured. (The default rows, 35 mm apart, keep 6 mm inside: no turn needed.)
  SuctionGripper wide;
  wide.row_spacing = 0.055;
  const Pose truth = MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.05));
  const Pose estimate = MakePose(AxisAngle(Vec3d::UnitZ(), 2.5 * kPi / 180), Vec3d(0.6, 0, 0.05));
  std::vector<Vec3f> pts = TopFacePoints(truth);
  for (double y = -0.15; y <= 0.15; y += 0.002)
    for (double x = 0.2; x <= 1.0; x += 0.002)
      if (std::abs(y) > 0.05 || std::abs(x - 0.6) > 0.3) pts.emplace_back(x, y, 0.04);
  SuctionPlanOptions turning;
  turning.max_turn_deg = 3;
  turning.full_support = 0.95;
  const SuctionGrasp s = PlanSuctionGrasp(estimate, PlankBounds(), pts, wide, turning);
  ASSERT_TRUE(s.feasible) << s.reason;
  EXPECT_GE(s.min_support, 0.95);
  EXPECT_LE(s.turn_deg, -1.0);  // turned back towards the measured board
  // The tool's x follows the turn: nearer the true board's length than the estimate (2.5 degrees).
  const double along = std::abs(s.base_from_tool.linear().col(0).dot(truth.linear().col(0)));
  EXPECT_GT(along, std::cos(1.6 * kPi / 180));
  // Without turns (the default) only the estimate's own direction is tried: a weaker support
  // (a lip over the edge) is all it finds.
  const SuctionPlanOptions fixed;
  const SuctionGrasp f = PlanSuctionGrasp(estimate, PlankBounds(), pts, wide, fixed);
  EXPECT_TRUE(!f.feasible || f.min_support < 0.95) << f.min_support;
  EXPECT_EQ(f.turn_deg, 0.0);
  // The default layout takes the same estimate unturned, every lip on the measured board.
  const SuctionGrasp narrow = PlanSuctionGrasp(estimate, PlankBounds(), pts, SuctionGripper(), fixed);
  ASSERT_TRUE(narrow.feasible) << narrow.reason;
  EXPECT_GE(narrow.min_support, 0.99);
}

TEST(PlanSuctionGrasp, ALeaningBoardIsGraspedOnItsBroadFaceAlongItsNormal) {
  // Turned 50 degrees about its length: its 20 mm edge points most upwards (40 degrees from
  // vertical), where the cups do not fit; its broad face, 50 degrees from vertical, takes them.
  const SuctionGripper g;
  const Pose leaning = MakePose(AxisAngle(Vec3d::UnitX(), 50 * kPi / 180), Vec3d(0.6, 0, 0.1));
  const SuctionGrasp s = PlanSuctionGrasp(leaning, PlankBounds(), TopFacePoints(leaning), g);
  ASSERT_TRUE(s.feasible) << s.reason;
  EXPECT_NEAR(s.base_from_tool.linear().col(2).dot(-leaning.linear().col(2)), 1.0, 1e-9);  // along -normal
  EXPECT_NEAR((leaning.inverse() * s.base_from_tool.translation()).z(), 0.01, 1e-9);     // on the face
  // Beyond the tilt limit the broad face is not tried either.
  SuctionPlanOptions o;
  o.max_face_tilt_deg = 45;
  const SuctionGrasp refused = PlanSuctionGrasp(leaning, PlankBounds(), TopFacePoints(leaning), g, o);
  EXPECT_FALSE(refused.feasible);
  EXPECT_NE(refused.reason.find("fit"), std::string::npos) << refused.reason;  // the edge's reason
}

TEST(PlanSuctionGrasp, KnownObstacleBoxesBlockTheGripperWhereNothingWasMeasured) {
  // A board sloping 25 degrees down towards a bin wall (its low end 13 mm from the wall): the
  // approach along its face normal leans into the wall, which the depth did not see.
  const SuctionGripper g;
  const Pose board = MakePose(AxisAngle(Vec3d::UnitY(), 25 * kPi / 180), Vec3d(0.6, 0, 0.2));
  const std::vector<Vec3f> face = TopFacePoints(board);
  const SuctionGrasp blind = PlanSuctionGrasp(board, PlankBounds(), face, g);
  ASSERT_TRUE(blind.feasible) << blind.reason;
  SuctionPlanOptions o;
  o.obstacles = {0.895, 0, 0.25, 0.02, 1.0, 0.5};  // the wall: x 0.885 .. 0.905, 0.5 m high
  const SuctionGrasp walled = PlanSuctionGrasp(board, PlankBounds(), face, g, o);
  EXPECT_FALSE(walled.feasible);
  EXPECT_NE(walled.reason.find("known obstacle"), std::string::npos) << walled.reason;
  // The same wall behind the board's high end, which the approach leans away from: no matter.
  o.obstacles = {0.31, 0, 0.25, 0.02, 1.0, 0.5};
  const SuctionGrasp behind = PlanSuctionGrasp(board, PlankBounds(), face, g, o);
  ASSERT_TRUE(behind.feasible) << behind.reason;
  EXPECT_NEAR((behind.base_from_tool.translation() - blind.base_from_tool.translation()).norm(), 0.0, 1e-12);
  SuctionPlanOptions bad;
  bad.obstacles = {0, 0, 0, 1, 1};
  EXPECT_THROW(PlanSuctionGrasp(board, PlankBounds(), face, g, bad), Error);
  bad.obstacles = {0, 0, 0, 1, -1, 1};
  EXPECT_THROW(PlanSuctionGrasp(board, PlankBounds(), face, g, bad), Error);
}

TEST(PlanSuctionGrasp, RefusesSmallFacesSteepFacesAndBadInput) {
  const SuctionGripper g;
  const Pose p = MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.05));
  // A 200 mm board is too short for cups 500 mm apart.
  const SuctionGrasp small = PlanSuctionGrasp(p, PlankBounds(0.2, 0.1, 0.02), TopFacePoints(p, 0.2), g);
  EXPECT_FALSE(small.feasible);
  EXPECT_NE(small.reason.find("fit"), std::string::npos);
  // Standing on an edge corner, every face 45+ degrees from horizontal: over the 40 degree limit.
  SuctionPlanOptions o;
  o.max_face_tilt_deg = 40;
  const Pose steep = MakePose(AxisAngle(Vec3d::UnitX(), kPi / 4), Vec3d(0.6, 0, 0.05));
  const SuctionGrasp s = PlanSuctionGrasp(steep, PlankBounds(), TopFacePoints(steep), g, o);
  EXPECT_FALSE(s.feasible);
  EXPECT_NE(s.reason.find("tilted"), std::string::npos);
  Pose nan = p;
  nan.translation().x() = std::nan("");
  EXPECT_THROW(PlanSuctionGrasp(nan, PlankBounds(), {}, g), Error);
  EXPECT_THROW(PlanSuctionGrasp(p, Bounds(), {}, g), Error);
  SuctionPlanOptions bad;
  bad.cell = 0;
  EXPECT_THROW(PlanSuctionGrasp(p, PlankBounds(), {}, g, bad), Error);
}

}  // namespace
}  // namespace pickpose
