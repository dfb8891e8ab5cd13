#include "pickpose/trial/jaw_physics.h"

#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/sim/clutter.h"  // MakeRevolution

namespace pickpose {
namespace {

struct Cell {
  PhysicsWorld world;
  int object = -1;
  Vec3d size = Vec3d(0.04, 0.05, 0.08);
};

// A 40 x 50 x 80 mm box of `mass` standing on a table, settled.
void MakeCell(Cell& c, double mass = 0.2, double yaw = 0.3) {
  PhysicsBody table;
  table.box_size = Vec3d(1, 1, 0.1);
  table.mass = 0;
  c.world.Add(table, MakePose(Mat3d::Identity(), Vec3d(0.5, 0, -0.05)));
  PhysicsBody box;
  box.box_size = c.size;
  box.mass = mass;
  c.object = c.world.Add(box, MakePose(AxisAngle(Vec3d::UnitZ(), yaw), Vec3d(0.5, 0.02, 0.5 * c.size.z() + 0.001)));
  c.world.Settle(2.0);
}

// Top-down grasp across the box's 40 mm side, pads 25 mm below its top, `dx` off along x.
void GraspAcross(const Cell& c, double dx, Pose* tool, Pose* pregrasp, double* opening) {
  const Pose p = c.world.PoseOf(c.object);
  Mat3d r;
  r.col(0) = p.linear().col(0);
  r.col(2) = Vec3d(0, 0, -1);
  r.col(1) = r.col(2).cross(r.col(0));
  const Vec3d at = p.translation() + Vec3d(dx, 0, 0.5 * c.size.z() - 0.025);
  *tool = MakePose(r, at);
  *pregrasp = MakePose(r, at + Vec3d(0, 0, 0.2));
  *opening = c.size.x() + 0.012;
}

TEST(JawPhysics, AGraspAcrossTheBoxLiftsAndHoldsItAtTheGripForce) {
  Cell c;
  MakeCell(c);
  const double z0 = c.world.PoseOf(c.object).translation().z();
  Pose tool, pre;
  double opening = 0;
  GraspAcross(c, 0, &tool, &pre, &opening);
  const JawGripper g;
  const JawRun r = RunJawGrasp(c.world, g, pre, tool, opening);
  ASSERT_EQ(r.outcome, "held") << r.detail;
  EXPECT_EQ(r.held, std::vector<int>{c.object});
  EXPECT_NEAR(c.world.PoseOf(c.object).translation().z() - z0, 0.10, 0.01);
  EXPECT_NEAR(r.closed_opening, 0.040, 0.002);
  EXPECT_NEAR(r.grip_force, g.grip_force, 0.3 * g.grip_force) << r.detail;
  EXPECT_FALSE(r.bottomed);
  EXPECT_EQ(c.world.Bodies().size(), 2u) << "the gripper is removed, the object stays";
}

TEST(JawPhysics, AGraspBesideTheObjectClosesOnNothing) {
  Cell c;
  MakeCell(c);
  Pose tool, pre;
  double opening = 0;
  GraspAcross(c, 0.08, &tool, &pre, &opening);
  const JawRun r = RunJawGrasp(c.world, JawGripper{}, pre, tool, opening);
  EXPECT_EQ(r.outcome, "missed") << r.detail;
  EXPECT_TRUE(r.held.empty());
}

// Friction holds, nothing else: 2 kg between pads of mu 0.05 pressing 20 N (2 N of friction
// against 19.6 N of weight) slips out, while mu 0.5 at 60 N (60 N of friction) holds it.
TEST(JawPhysics, OnlyFrictionHoldsTheObject) {
  for (const double mu : {0.05, 0.5}) {
    Cell c;
    MakeCell(c, 2.0);
    Pose tool, pre;
    double opening = 0;
    GraspAcross(c, 0, &tool, &pre, &opening);
    JawGripper g;
    g.friction = mu;
    g.grip_force = mu < 0.1 ? 20 : 60;
    const JawRun r = RunJawGrasp(c.world, g, pre, tool, opening);
    EXPECT_EQ(r.outcome, mu < 0.1 ? "slipped" : "held") << "mu " << mu << ": " << r.detail;
  }
}

// A can (66 mm across, 115 mm tall, 0.2 kg) as the cell adds the objects to pick: a triangle
// mesh (GImpact), standing on the table; grasped across from above, pads 25 mm below its top.
// The pads meet its side along a vertical line each: friction (2 x 0.5 x 60 N against 2 N of
// weight) holds it, whatever the yaw of the closing direction against the mesh's facets (with
// Bullet's default friction solver 7 of these 12 walked out along the pads: sim/world.cpp).
TEST(JawPhysics, AGraspAcrossAStandingCanMeshHoldsIt) {
  const double r = 0.033, h = 0.115;
  const Mesh can = MakeRevolution({{{0, -h / 2}, {r, -h / 2}}, {{r, -h / 2}, {r, h / 2}}, {{r, h / 2}, {0, h / 2}}}, 48);
  for (const double yaw : {0.0, 0.05, 0.11, 0.2, 0.29, 0.37, 0.5, 0.61, 0.7, 0.9, 1.1, 1.3}) {
    PhysicsWorld world;
    PhysicsBody table;
    table.box_size = Vec3d(1, 1, 0.1);
    table.mass = 0;
    world.Add(table, MakePose(Mat3d::Identity(), Vec3d(0.5, 0, -0.05)));
    const int id = world.AddMesh(can, 0.2, 0.6, MakePose(AxisAngle(Vec3d::UnitZ(), yaw), Vec3d(0.5, 0.02, 0.5 * h + 0.001)));
    world.Settle(2.0);
    const Pose p = world.PoseOf(id);
    const double z0 = p.translation().z();
    Mat3d rot;
    rot.col(0) = Vec3d(1, 0, 0);
    rot.col(2) = Vec3d(0, 0, -1);
    rot.col(1) = rot.col(2).cross(rot.col(0));
    const Vec3d at = p.translation() + Vec3d(0, 0, 0.5 * h - 0.025);
    const JawRun run = RunJawGrasp(world, JawGripper{}, MakePose(rot, at + Vec3d(0, 0, 0.2)), MakePose(rot, at), 2 * r + 0.012);
    EXPECT_EQ(run.outcome, "held") << "yaw " << yaw << ": " << run.detail;
    EXPECT_NEAR(world.PoseOf(id).translation().z() - z0, 0.10, 0.015) << "yaw " << yaw;
  }
}

TEST(JawPhysics, BadInputIsRefused) {
  Cell c;
  MakeCell(c);
  Pose tool, pre;
  double opening = 0;
  GraspAcross(c, 0, &tool, &pre, &opening);
  EXPECT_THROW(RunJawGrasp(c.world, JawGripper{}, pre, tool, 0.2), Error);  // wider than the stroke
  JawRunOptions o;
  o.close_speed = 0;
  EXPECT_THROW(RunJawGrasp(c.world, JawGripper{}, pre, tool, opening, o), Error);
  Pose nan = tool;
  nan.translation().z() = std::nan("");
  EXPECT_THROW(RunJawGrasp(c.world, JawGripper{}, pre, nan, opening), Error);
  EXPECT_THROW(c.world.SetContactFriction(c.object, 0), Error);
}

}  // namespace
}  // namespace pickpose
