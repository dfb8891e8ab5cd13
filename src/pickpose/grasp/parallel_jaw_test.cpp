#include "pickpose/grasp/parallel_jaw.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Points on the six faces of a box centred on its origin (object frame), `step` apart.
std::vector<Vec3f> BoxSurface(const Vec3d& size, double step = 0.002) {
  std::vector<Vec3f> pts;
  const Vec3d h = 0.5 * size;
  for (int axis = 0; axis < 3; ++axis) {
    const int i = (axis + 1) % 3, j = (axis + 2) % 3;
    for (double s : {-1.0, 1.0})
      for (double a = -h[i]; a <= h[i] + 1e-9; a += step)
        for (double b = -h[j]; b <= h[j] + 1e-9; b += step) {
          Vec3d p;
          p[axis] = s * h[axis];
          p[i] = a;
          p[j] = b;
          pts.push_back(p.cast<float>());
        }
  }
  return pts;
}

// What a camera above sees, roughly: the box's points above the table plus a table grid.
std::vector<Vec3f> Scene(const std::vector<std::pair<Pose, Vec3d>>& boxes, double half = 0.15) {
  std::vector<Vec3f> pts;
  for (double x = -half; x <= half; x += 0.004)
    for (double y = -half; y <= half; y += 0.004) pts.emplace_back(x, y, 0.0f);
  for (const auto& [pose, size] : boxes)
    for (const Vec3f& p : BoxSurface(size, 0.003)) {
      const Vec3d q = pose * p.cast<double>();
      if (q.z() > 0.001) pts.push_back(q.cast<float>());
    }
  return pts;
}

Pose Standing(const Vec3d& size, double x = 0, double y = 0, double yaw = 0) {
  return MakePose(AxisAngle(Vec3d::UnitZ(), yaw), Vec3d(x, y, 0.5 * size.z()));
}

TEST(JawGripper, DefaultsAreThe2F85AndBadValuesAreRefused) {
  const JawGripper g;
  EXPECT_EQ(g.Check(), "");
  EXPECT_DOUBLE_EQ(g.stroke, 0.085);
  EXPECT_GE(g.grip_force, 20);
  EXPECT_LE(g.grip_force, 235);
  JawGripper bad = g;
  bad.stroke = -1;
  EXPECT_NE(bad.Check(), "");
  bad = g;
  bad.flange_offset = 0.01;
  EXPECT_NE(bad.Check(), "");
  JawPlanOptions o;
  EXPECT_EQ(o.Check(), "");
  o.support_normal = {0, 0, 0};
  EXPECT_NE(o.Check(), "");
  o = JawPlanOptions{};
  o.yaw_step_deg = 0;
  EXPECT_NE(o.Check(), "");
  EXPECT_THROW(PlanJawGrasp(Pose::Identity(), BoxSurface({0.03, 0.05, 0.08}), {}, g, o), Error);
  Pose nan = Pose::Identity();
  nan.translation().x() = std::nan("");
  EXPECT_THROW(PlanJawGrasp(nan, BoxSurface({0.03, 0.05, 0.08}), {}, g), Error);
}

// A standing 30 x 50 x 80 mm box: closed across its 30 mm side, the pads 25 mm below its top,
// approach straight down, pre-grasp 20 cm above, contacts on the two 30 mm-apart faces.
TEST(PlanJawGrasp, StandingBoxIsGraspedAcrossItsNarrowSideFromAbove) {
  const Vec3d size(0.03, 0.05, 0.08);
  const double yaw = 0.4;
  const Pose pose = Standing(size, 0.02, -0.01, yaw);
  const JawGrasp g = PlanJawGrasp(pose, BoxSurface(size), Scene({{pose, size}}), JawGripper{});
  ASSERT_TRUE(g.feasible) << g.reason;
  EXPECT_NEAR(g.contact_width, 0.030, 0.002);
  EXPECT_NEAR(g.opening, 0.030 + 2 * JawPlanOptions{}.clearance, 0.003);
  const Vec3d closing = g.base_from_tool.linear().col(0);
  EXPECT_GT(std::abs(closing.dot(pose.linear().col(0))), std::cos(6 * kPi / 180)) << "closes across the 30 mm side";
  EXPECT_LT((g.base_from_tool.linear().col(2) - Vec3d(0, 0, -1)).norm(), 1e-9) << "approach along -z";
  EXPECT_NEAR(g.base_from_tool.translation().z(), 0.08 - 0.025, 1e-6);
  EXPECT_LT((g.base_from_tool.translation().head<2>() - pose.translation().head<2>()).norm(), 0.002);
  EXPECT_LT((g.base_from_pregrasp.translation() - g.base_from_tool.translation() - Vec3d(0, 0, 0.20)).norm(), 1e-9);
  EXPECT_NEAR(std::abs(g.contacts_in_object[0].x() - g.contacts_in_object[1].x()), 0.030, 0.002);
  EXPECT_EQ(g.blocking_points, 0);
  // hand_from_tool: the flange behind the tool along -z.
  const Pose base_from_hand = g.base_from_tool * JawGripper{}.HandFromTool().inverse();
  EXPECT_NEAR(base_from_hand.translation().z(), g.base_from_tool.translation().z() + JawGripper{}.flange_offset, 1e-9);
}

// Translating the whole scene translates the grasp by the same vector (nothing depends on
// where the cell is).
TEST(PlanJawGrasp, TranslationEquivariant) {
  const Vec3d size(0.04, 0.06, 0.07);
  const Pose pose = Standing(size, 0, 0, 1.1);
  const std::vector<Vec3f> model = BoxSurface(size), scene = Scene({{pose, size}});
  const JawGrasp a = PlanJawGrasp(pose, model, scene, JawGripper{});
  Pose shift = Pose::Identity();
  shift.translation() = Vec3d(0.7, -0.3, 0.25);
  std::vector<Vec3f> moved;
  for (const Vec3f& p : scene) moved.push_back((shift * p.cast<double>()).cast<float>());
  const JawGrasp b = PlanJawGrasp(shift * pose, model, moved, JawGripper{});
  ASSERT_TRUE(a.feasible && b.feasible);
  EXPECT_LT(((shift * a.base_from_tool).matrix() - b.base_from_tool.matrix()).norm(), 1e-6);
  EXPECT_DOUBLE_EQ(a.yaw_deg, b.yaw_deg);
}

// A neighbour 4 mm beside the narrow side blocks closing across it: the grasp turns to close
// across the 50 mm side, where the fingers have room.
TEST(PlanJawGrasp, NeighbourBesideTheNarrowSideTurnsTheGrasp) {
  const Vec3d size(0.03, 0.05, 0.08);
  const Pose pose = Standing(size);
  const Pose neighbour = Standing(size, 0.03 + 0.004, 0);
  const JawGrasp g = PlanJawGrasp(pose, BoxSurface(size), Scene({{pose, size}, {neighbour, size}}), JawGripper{});
  ASSERT_TRUE(g.feasible) << g.reason;
  EXPECT_NEAR(g.contact_width, 0.050, 0.002);
  EXPECT_GT(std::abs(g.base_from_tool.linear().col(0).y()), std::cos(6 * kPi / 180));
  EXPECT_GT(g.blocked, 0);
  // Boxed in on all four sides: nothing fits.
  const JawGrasp boxed = PlanJawGrasp(pose, BoxSurface(size),
                                      Scene({{pose, size}, {neighbour, size}, {Standing(size, -0.034, 0), size},
                                             {Standing(size, 0, 0.054), size}, {Standing(size, 0, -0.054), size}}),
                                      JawGripper{});
  EXPECT_FALSE(boxed.feasible);
  EXPECT_NE(boxed.reason.find("blocked"), std::string::npos) << boxed.reason;
}

TEST(PlanJawGrasp, TooWideAndTooFlatAreRefusedWithAReason) {
  const Vec3d wide(0.10, 0.12, 0.05);
  const JawGrasp w = PlanJawGrasp(Standing(wide), BoxSurface(wide), Scene({{Standing(wide), wide}}), JawGripper{});
  EXPECT_FALSE(w.feasible);
  EXPECT_NE(w.reason.find("wider than the 85 mm stroke"), std::string::npos) << w.reason;
  const Vec3d card(0.06, 0.09, 0.0005);
  const JawGrasp c = PlanJawGrasp(Standing(card), BoxSurface(card, 0.003), Scene({{Standing(card), card}}), JawGripper{});
  EXPECT_FALSE(c.feasible);
  EXPECT_NE(c.reason.find("too flat"), std::string::npos) << c.reason;
}

// The ranked list starts with PlanJawGrasp's grasp and gets no better down the list (a farther
// or wider grasp comes later); a flipped grasp is the same grasp for the object, its tool turned
// 180 degrees about the approach, and flipping twice gives the grasp back.
TEST(PlanJawGrasps, BestFirstAndFlippedIsTheSameGraspTurnedAboutTheApproach) {
  const Vec3d size(0.03, 0.05, 0.08);
  const Pose pose = Standing(size, 0.02, -0.01, 0.4);
  PointCloud model;
  model.points = BoxSurface(size);
  const std::vector<Vec3f> scene = Scene({{pose, size}});
  const JawGrasp best = PlanJawGrasp(pose, model, scene, JawGripper{});
  const std::vector<JawGrasp> list = PlanJawGrasps(pose, model, scene, JawGripper{}, JawPlanOptions{}, 10);
  ASSERT_EQ(list.size(), 10u);
  EXPECT_TRUE(list[0].base_from_tool.isApprox(best.base_from_tool)) << "the first is PlanJawGrasp's";
  const JawPlanOptions o;
  const auto cost = [&](const JawGrasp& g) {
    return o.centre_weight * g.centre_offset + o.width_weight * g.contact_width + o.depth_weight * (0.08 - 0.025 - g.base_from_tool.translation().z());
  };
  for (std::size_t i = 0; i < list.size(); ++i) {
    EXPECT_TRUE(list[i].feasible);
    if (i > 0) {
      EXPECT_GE(cost(list[i]) + 1e-9, cost(list[i - 1])) << i;
    }
  }
  const JawGrasp flipped = FlippedJawGrasp(best);
  EXPECT_LT((flipped.base_from_tool.translation() - best.base_from_tool.translation()).norm(), 1e-12);
  EXPECT_LT((flipped.base_from_tool.linear().col(0) + best.base_from_tool.linear().col(0)).norm(), 1e-9) << "closing reversed";
  EXPECT_LT((flipped.base_from_tool.linear().col(2) - best.base_from_tool.linear().col(2)).norm(), 1e-9) << "same approach";
  EXPECT_LT((flipped.base_from_pregrasp.translation() - best.base_from_pregrasp.translation()).norm(), 1e-12);
  EXPECT_EQ(flipped.contacts_in_object[0], best.contacts_in_object[1]);
  EXPECT_TRUE(FlippedJawGrasp(flipped).base_from_tool.isApprox(best.base_from_tool, 1e-12));
  // Nothing fits: an empty list, and the refusal says why.
  JawGrasp refusal;
  PointCloud wide;
  wide.points = BoxSurface({0.2, 0.2, 0.05});
  EXPECT_TRUE(PlanJawGrasps(Standing({0.2, 0.2, 0.05}), wide, {}, JawGripper{}, o, 5, &refusal).empty());
  EXPECT_FALSE(refusal.feasible);
  EXPECT_NE(refusal.reason.find("stroke"), std::string::npos) << refusal.reason;
  EXPECT_THROW(PlanJawGrasps(pose, model, scene, JawGripper{}, o, 0), Error);
}

TEST(JawBoxes, FingersFlankTheOpeningAndThePalmSitsAbove) {
  const JawGripper g;
  const auto boxes = JawBoxes(g, 0.04);
  EXPECT_NEAR(boxes[1].tool_from_box.translation().x() - 0.5 * boxes[1].size.x(), 0.02, 1e-12);
  EXPECT_NEAR(boxes[0].tool_from_box.translation().x() + 0.5 * boxes[0].size.x(), -0.02, 1e-12);
  EXPECT_NEAR(boxes[0].tool_from_box.translation().z() + 0.5 * boxes[0].size.z(), g.TipDepth(), 1e-12);
  EXPECT_LT(boxes[2].tool_from_box.translation().z(), boxes[0].tool_from_box.translation().z());
}

}  // namespace
}  // namespace pickpose
