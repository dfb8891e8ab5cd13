#include "pickpose/trial/plank_trial.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/trial/capture.h"
#include "pickpose/trial/records.h"

namespace pickpose {
namespace {

PlankTrialOptions SmallTrial(int picks, int planks) {
  PlankTrialOptions o;
  o.picks = picks;
  o.seed = 5;
  o.method = "oracle";
  o.cell.planks = planks;
  return o;
}

// A test oracle (never a controller's): the highest plank's true pose, offset along its length.
PlankRecognizer Oracle(PlankCell& cell, double offset_along = 0.0) {
  return [&cell, offset_along](const RgbdFrame&) {
    std::vector<PoseCandidate> out;
    const auto planks = cell.Planks();
    if (planks.empty()) return out;
    const auto top = std::max_element(planks.begin(), planks.end(), [](const PlankTruth& a, const PlankTruth& b) {
      return a.base_from_plank.translation().z() < b.base_from_plank.translation().z();
    });
    const Pose base_from_camera = cell.view().base_from_camera;
    Pose p = top->base_from_plank;
    p.translation() += offset_along * p.linear().col(0);
    out.push_back({base_from_camera.inverse() * p, 1.0});
    return out;
  };
}

constexpr double kPi = 3.14159265358979323846;

// The scorer's link check: an approach whose forearm crosses a wall of the world is named with
// the link and the wall; the same approach without the wall, or a path of no configurations, is clear.
TEST(PlankTrial, TheScorerFindsALinkThroughAWall) {
  const Arm arm = Arm::FromDescription(Ur10Description());
  Rng rng(4);
  const Pose grasp = MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d(0.8, 0.1, 0.3));
  Pose pre = grasp;
  pre.translation().z() += 0.2;
  const auto q = arm.Inverse(pre, rng);
  ASSERT_TRUE(q.has_value());
  const auto path = ApproachPath(arm, pre, grasp, *q, 5, rng);
  ASSERT_TRUE(path.has_value());
  PhysicsWorld clear;
  EXPECT_EQ(ArmLinkHits(clear, arm, *path), "");
  PhysicsWorld walled;
  const LinkCapsule forearm = arm.LinkCapsules(path->back())[3];
  PhysicsBody wall;
  wall.box_size = Vec3d(0.02, 0.02, 0.02);
  wall.mass = 0;
  const int id = walled.Add(wall, MakePose(Mat3d::Identity(), 0.5 * (forearm.a + forearm.b)));
  const std::string hit = ArmLinkHits(walled, arm, *path);
  EXPECT_NE(hit.find("link 3"), std::string::npos) << hit;
  EXPECT_NE(hit.find("body " + std::to_string(id)), std::string::npos) << hit;
  EXPECT_EQ(ArmLinkHits(walled, arm, {}), "");
}

TEST(PlankTrial, AnOracleRecogniserPicksPlankAfterPlankAndEmptiedPilesAreReplaced) {
  const PlankTrialOptions o = SmallTrial(5, 3);
  PlankCell cell(o.cell, o.seed);
  std::vector<PickRecord> records;
  const TrialSummary s = RunPlankTrial(cell, o, Oracle(cell), [&](const PickRecord& r) { records.push_back(r); });
  ASSERT_EQ(s.picks, 5);
  ASSERT_EQ(records.size(), 5u);
  EXPECT_GE(s.successes, 4) << SummaryToJson(s).dump();
  EXPECT_EQ(s.recognised, 5);  // the oracle is exact (up to the 3 mm / 2 degree test)
  EXPECT_GE(s.piles, 2);       // 3 planks per pile: the first is emptied within 5 picks
  for (const auto& r : records) {
    EXPECT_EQ(r.method, "oracle");
    EXPECT_NEAR(r.te_mm, 0.0, 1e-6);
    if (r.success) {
      EXPECT_EQ(r.outcome, "held");
      EXPECT_EQ(r.cups_sealed, 6);
      EXPECT_GT(r.motion_s, 1.5);
    }
  }
  int planned = 0;
  for (const auto& r : records) planned += r.planned ? 1 : 0;
  EXPECT_EQ(s.grasps, planned);
  ASSERT_GT(planned, 0);
  EXPECT_NEAR(s.success_per_grasp, static_cast<double>(s.successes) / planned, 1e-12);
  // Records round-trip through JSON.
  const PickRecord back = RecordFromJson(RecordToJson(records[0]), "test");
  EXPECT_EQ(RecordToJson(back).dump(), RecordToJson(records[0]).dump());
  EXPECT_THROW(RecordFromJson(nlohmann::json::object(), "test"), Error);
}

TEST(PlankTrial, APoseFiveCentimetresOffAlongThePlankFailsThePick) {
  // The planner grasps where the estimate says (no slide to where the measured board is): the
  // outer cups hang over the board's end and the shared vacuum line vents.
  PlankTrialOptions o = SmallTrial(2, 3);
  o.controller.plan.max_shift = 0;
  PlankCell cell(o.cell, o.seed);
  const TrialSummary s = RunPlankTrial(cell, o, Oracle(cell, 0.05));
  EXPECT_EQ(s.successes, 0) << SummaryToJson(s).dump();
  EXPECT_EQ(s.recognised, 0);
}

TEST(PlankTrial, ScramblingTheScorersTruthLeavesEveryControllerDecisionIdentical) {
  const PlankTrialOptions o = SmallTrial(3, 3);
  auto controller_view = [](const PickRecord& r) {
    nlohmann::json j = RecordToJson(r);
    for (const char* k : {"perception_s", "planning_s", "cycle_s", "nearest_plank", "te_mm", "re_deg", "recognised"}) j.erase(k);
    return j.dump();
  };
  std::vector<std::string> plain, scrambled;
  std::vector<double> te_plain, te_scrambled;
  {
    PlankCell cell(o.cell, o.seed);
    RunPlankTrial(cell, o, Oracle(cell), [&](const PickRecord& r) {
      plain.push_back(controller_view(r));
      te_plain.push_back(r.te_mm);
    });
  }
  {
    PlankCell cell(o.cell, o.seed);
    const TruthFilter scramble = [](std::vector<PlankTruth> t) {
      for (auto& p : t) p.base_from_plank.translation() += Vec3d(0.3, -0.2, 0.1);
      return t;
    };
    RunPlankTrial(cell, o, Oracle(cell), [&](const PickRecord& r) {
      scrambled.push_back(controller_view(r));
      te_scrambled.push_back(r.te_mm);
    }, {}, scramble);
  }
  EXPECT_EQ(plain, scrambled);
  ASSERT_EQ(te_plain.size(), te_scrambled.size());
  EXPECT_NE(te_plain, te_scrambled);  // the scorer did see the scrambled truth
}

TEST(PlankTrial, WhenNothingIsGraspableTheControllerPushesTheBoardAndLooksAgain) {
  // No face is ever flat enough: every grasp is refused, so every pick pushes the top board
  // (up to pushes_per_pick times), and the board moves.
  PlankTrialOptions o = SmallTrial(1, 3);
  o.controller.plan.max_face_tilt_deg = 0;
  PlankCell cell(o.cell, o.seed);
  std::vector<PickRecord> records;
  const TrialSummary s = RunPlankTrial(cell, o, Oracle(cell), [&](const PickRecord& r) { records.push_back(r); });
  ASSERT_EQ(records.size(), 1u);
  EXPECT_EQ(records[0].outcome, "no_grasp") << records[0].cause;
  EXPECT_EQ(records[0].pushes, 2) << records[0].cause;
  EXPECT_EQ(s.pushes, 2);
  EXPECT_EQ(s.grasps, 0);  // no grasp made: the per-grasp rate has no grasp to count
  EXPECT_EQ(s.success_per_grasp, 0.0);
  EXPECT_NE(records[0].push_detail.find("pushed"), std::string::npos) << records[0].push_detail;
  EXPECT_GT(records[0].motion_s, 2 * 0.4 / 0.2 - 0.1);  // two pushes' descent, sweep and lift
  // Without pushes the refusal stays a refusal, and the same pile stays as it was.
  o.controller.pushes_per_pick = 0;
  PlankCell still(o.cell, o.seed);
  records.clear();
  RunPlankTrial(still, o, Oracle(still), [&](const PickRecord& r) { records.push_back(r); });
  ASSERT_EQ(records.size(), 1u);
  EXPECT_EQ(records[0].pushes, 0);
  EXPECT_EQ(records[0].motion_s, 0.0);
  double moved = 0;
  for (const PlankTruth& a : cell.Planks())
    for (const PlankTruth& b : still.Planks())
      if (a.body == b.body) moved = std::max(moved, (a.base_from_plank.translation() - b.base_from_plank.translation()).norm());
  EXPECT_GT(moved, 0.02);  // the pushed board
}

TEST(PlankTrial, PosesOutsideThePickRegionAreNotGrasped) {
  const PlankTrialOptions o = SmallTrial(1, 3);
  PlankCell cell(o.cell, o.seed);
  // The oracle's pose moved 1 m sideways: outside the bin, never grasped (PPF found boards on
  // the floor beside the bin, and the cups sealed on it).
  const PlankRecognizer outside = [&cell](const RgbdFrame& f) {
    auto c = Oracle(cell)(f);
    for (auto& p : c) p.camera_from_object = cell.view().base_from_camera.inverse() *
                                             MakePose(Mat3d::Identity(), Vec3d(0, 1, 0)) *
                                             cell.view().base_from_camera * p.camera_from_object;
    return c;
  };
  std::vector<PickRecord> records;
  RunPlankTrial(cell, o, outside, [&](const PickRecord& r) { records.push_back(r); });
  ASSERT_EQ(records.size(), 1u);
  EXPECT_EQ(records[0].outcome, "outside") << records[0].cause;
}

TEST(PlankTrial, BadOptionsAreRefused) {
  PlankTrialOptions o = SmallTrial(0, 3);
  PlankCell cell(SmallTrial(1, 3).cell, 1);
  EXPECT_THROW(RunPlankTrial(cell, o, Oracle(cell)), Error);
  PlankCellOptions c;
  c.camera = "webcam";
  EXPECT_THROW(PlankCell(c, 1), Error);
  c = PlankCellOptions();
  c.textures_dir = "/nonexistent/folder";
  EXPECT_THROW(PlankCell(c, 1), Error);
}

}  // namespace
}  // namespace pickpose
