#include "pickpose/trial/suction_physics.h"

#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Table {
  PhysicsWorld world;
  int plank = -1;
  Vec3d size = Vec3d(0.6, 0.1, 0.02);
};

// A 600 x 100 x 20 mm pine plank (0.6 kg at 500 kg/m^3) lying on a table, settled.
void MakeTable(Table& t, const Pose& base_from_plank, double density = 500) {
  PhysicsBody table;
  table.box_size = Vec3d(2, 2, 0.1);
  table.mass = 0;
  t.world.Add(table, MakePose(Mat3d::Identity(), Vec3d(0.6, 0, -0.05)));
  PhysicsBody plank;
  plank.box_size = t.size;
  plank.mass = density * t.size.prod();
  t.plank = t.world.Add(plank, base_from_plank);
  t.world.Settle(2.0);
}

// Tool straight down onto the plank's top face at (dx, dy) in the plank frame.
void GraspAt(const Table& t, double dx, double dy, Pose* tool, Pose* pregrasp) {
  const Pose p = t.world.PoseOf(t.plank);
  Mat3d r;
  r << p.linear().col(0), -p.linear().col(1), -p.linear().col(2);  // z down, x along the plank
  *tool = MakePose(r, p * Vec3d(dx, dy, 0.5 * t.size.z()));
  *pregrasp = MakePose(r, tool->translation() + Vec3d(0, 0, 0.2));
}

TEST(SuctionPhysics, AGraspOnTheCentreLiftsAndHoldsThePlank) {
  Table t;
  MakeTable(t, MakePose(AxisAngle(Vec3d::UnitZ(), 0.2), Vec3d(0.6, 0, 0.012)));
  const double z0 = t.world.PoseOf(t.plank).translation().z();
  Pose tool, pre;
  GraspAt(t, 0, 0, &tool, &pre);
  const SuctionRun r = RunSuctionGrasp(t.world, SuctionGripper(), pre, tool);
  EXPECT_EQ(r.outcome, "held") << r.detail;
  EXPECT_EQ(r.cups_sealed_at_contact, 6);
  EXPECT_EQ(r.cups_sealed_at_end, 6);
  EXPECT_EQ(r.held, std::vector<int>{t.plank});
  EXPECT_NEAR(t.world.PoseOf(t.plank).translation().z() - z0, 0.10, 0.01);
  EXPECT_FALSE(r.bottomed);
  // Approach 0.2 m at 0.2 m/s, dwell 0.1 s, lift 0.1 m at 0.2 m/s, hold 1 s.
  EXPECT_NEAR(r.simulated_time, 1.0 + 0.1 + 0.5 + 1.0, 0.02);
  // The gripper is gone from the world; the plank is still there (the caller takes it away).
  EXPECT_EQ(t.world.Bodies().size(), 2u);
}

TEST(SuctionPhysics, AGraspOffTheEdgeOrShiftedAlongThePlankFails) {
  {  // 5 cm along the plank: the outer cups hang over its end, the shared vacuum line vents.
    Table t;
    MakeTable(t, MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.012)));
    Pose tool, pre;
    GraspAt(t, 0.05, 0, &tool, &pre);
    const SuctionRun r = RunSuctionGrasp(t.world, SuctionGripper(), pre, tool);
    EXPECT_EQ(r.outcome, "leak") << r.detail;
    EXPECT_TRUE(r.held.empty());
    EXPECT_LT(t.world.PoseOf(t.plank).translation().z(), 0.02);
  }
  {  // 2 cm across: one row of rims crosses the edge.
    Table t;
    MakeTable(t, MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.012)));
    Pose tool, pre;
    GraspAt(t, 0, 0.02, &tool, &pre);
    const SuctionRun r = RunSuctionGrasp(t.world, SuctionGripper(), pre, tool);
    EXPECT_NE(r.outcome, "held") << r.detail;
    EXPECT_EQ(r.cups_sealed_at_contact, 3);
  }
  {  // With a valve per cup the three cups on the board hold it.
    Table t;
    MakeTable(t, MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.012)));
    Pose tool, pre;
    GraspAt(t, 0, 0.02, &tool, &pre);
    SuctionGripper valves;
    valves.shared_vacuum = false;
    const SuctionRun r = RunSuctionGrasp(t.world, valves, pre, tool);
    EXPECT_EQ(r.outcome, "held") << r.detail;
  }
}

TEST(SuctionPhysics, TheSealedLipFollowsTheSurfaceAsTheBellowsStretchesUntilTheLoadExceedsTheVacuum) {
  // A grasp at the centre of a plank of the given density, lying flat on the table.
  const auto grasp_board = [](double density) {
    Table t;
    MakeTable(t, MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.012)), density);
    Pose tool, pre;
    GraspAt(t, 0, 0, &tool, &pre);
    return RunSuctionGrasp(t.world, SuctionGripper(), pre, tool);
  };
  // A 3.6 kg board (0.6 kg per cup: 5.9 N, a seventh of a cup's 42 N of vacuum) stretches
  // each bellows about 3 mm: beyond the 1.5 mm seal tolerance, within the stroke. The lips stay
  // on the board and it is held (before the lip followed the surface, it was dropped).
  const SuctionRun light = grasp_board(3000);
  EXPECT_EQ(light.outcome, "held") << light.detail;
  EXPECT_EQ(light.cups_sealed_at_end, 6);
  // 36 kg (59 N per cup against 42 N of vacuum each): the bellows stretch past their stroke and
  // the board is dropped.
  const SuctionRun heavy = grasp_board(30000);
  EXPECT_EQ(heavy.outcome, "dropped") << heavy.detail;
  EXPECT_EQ(heavy.cups_sealed_at_contact, 6);
  EXPECT_NE(heavy.detail.find("lost its seal"), std::string::npos) << heavy.detail;
}

TEST(SuctionPhysics, TooHighMissesAndTooLowStopsOnTheBellows) {
  Table t;
  MakeTable(t, MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.012)));
  Pose tool, pre;
  GraspAt(t, 0, 0, &tool, &pre);
  Pose high = tool;
  high.translation().z() += 0.02;  // the estimate 2 cm above the face: the lips never reach it
  const SuctionRun miss = RunSuctionGrasp(t.world, SuctionGripper(), pre, high);
  EXPECT_EQ(miss.outcome, "no_seal") << miss.detail;
  Pose low = tool;
  low.translation().z() -= 0.03;  // 3 cm into the board: the bellows bottom out, the arm stops
  const SuctionRun pressed = RunSuctionGrasp(t.world, SuctionGripper(), pre, low);
  EXPECT_TRUE(pressed.bottomed);
  EXPECT_LT(pressed.travel, 0.2 + 0.03 - 0.02);
  EXPECT_EQ(pressed.outcome, "held") << pressed.detail;  // stopped on the board, the cups sealed
}

TEST(SuctionPhysics, SealNeedsTheRimOnAFlatEnoughSurface) {
  Table t;
  MakeTable(t, MakePose(Mat3d::Identity(), Vec3d(0.6, 0, 0.012)));
  const SuctionGripper g;
  const double top = t.world.PoseOf(t.plank).translation().z() + 0.01;
  Mat3d down;
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  const CupSeal on = MeasureCupSeal(t.world, g, MakePose(down, Vec3d(0.6, 0, top)), -1, {}, 36, 0.01, 0.005);
  EXPECT_TRUE(on.sealed);
  EXPECT_EQ(on.body, t.plank);
  EXPECT_NEAR(on.coverage, 1.0, 1e-9);
  EXPECT_NEAR(on.tilt_deg, 0.0, 0.5);
  EXPECT_NEAR(on.gap, 0.0, 1e-3);
  // Over the plank's edge (centre 5 mm inside): part of the rim meets the table 20 mm lower.
  const CupSeal edge = MeasureCupSeal(t.world, g, MakePose(down, Vec3d(0.6, 0.045, top)), -1, {}, 36, 0.01, 0.05);
  EXPECT_FALSE(edge.sealed);
  EXPECT_LT(edge.coverage, 0.95);
  // Tilted 15 degrees: over the limit. Tilted 5: within it (the bellows conforms).
  for (double deg : {5.0, 15.0}) {
    const Mat3d tilted = AxisAngle(Vec3d::UnitX(), deg * kPi / 180) * down;
    const CupSeal c = MeasureCupSeal(t.world, g, MakePose(tilted, Vec3d(0.6, 0, top)), -1, {}, 36, 0.01, 0.01);
    EXPECT_EQ(c.sealed, deg < 10) << deg;
    EXPECT_NEAR(c.tilt_deg, deg, 0.5);
  }
  // 3 mm above the surface: no seal.
  const CupSeal above = MeasureCupSeal(t.world, g, MakePose(down, Vec3d(0.6, 0, top + 0.003)), -1, {}, 36, 0.01, 0.01);
  EXPECT_FALSE(above.sealed);
  SuctionRunOptions bad;
  bad.rim_samples = 2;
  Pose tool, pre;
  GraspAt(t, 0, 0, &tool, &pre);
  EXPECT_THROW(RunSuctionGrasp(t.world, g, pre, tool, bad), Error);
}

}  // namespace
}  // namespace pickpose
