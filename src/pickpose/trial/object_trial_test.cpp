#include "pickpose/trial/object_trial.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/io/test_util.h"
#include "pickpose/sim/clutter.h"  // MakeRevolution
#include "pickpose/sim/packaging.h"
#include "pickpose/trial/records.h"

namespace pickpose {
namespace {

const std::string kLmoModels = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";

ObjectTrialOptions SmallTrial(int picks) {
  ObjectTrialOptions o;
  o.picks = picks;
  o.seed = 7;
  o.method = "oracle";
  o.cell.models_dir = kLmoModels;
  o.cell.obj_ids = {9};  // the duck (docs/trials.md: why not the cat)
  o.cell.instances = 2;
  o.cell.others = 2;
  o.cell.photos = 2;
  return o;
}

// A test oracle (never a controller's): every real target's true pose, seen from the camera.
ObjectRecognizer Oracle(ObjectCell& cell) {
  return [&cell](const RgbdFrame&, const Pose& base_from_camera) {
    std::vector<ObjectCandidate> out;
    for (const ObjectTruth& t : cell.Objects())
      if (t.target) out.push_back({t.obj_id, base_from_camera.inverse() * t.base_from_object, 0.9});
    return out;
  };
}

bool HaveLmo() { return std::filesystem::exists(kLmoModels + "/models_info.json"); }

// The PVNet loop with an exact recogniser and two printed photos of the duck presented as
// candidates on every pick: every photo the controller reaches is judged and rejected (from the
// re-view), the ducks are grasped by the 2F-85 in Bullet, lifted, held and verified gone.
TEST(ObjectTrial, AnOracleRecogniserPicksTheDucksAndEveryPhotoIsRejected) {
  if (!HaveLmo()) GTEST_SKIP() << "LM-O models not found in " << kLmoModels;
  const ObjectTrialOptions o = SmallTrial(3);
  ObjectCell cell(o.cell, o.seed);
  std::vector<PickRecord> records;
  const TrialSummary s = RunObjectTrial(cell, o, Oracle(cell), [&](const PickRecord& r) { records.push_back(r); });
  ASSERT_EQ(s.picks, 3);
  EXPECT_GE(s.successes, 2) << SummaryToJson(s).dump();  // 2 of 3 (the third duck lies too wide for the stroke)
  EXPECT_GE(s.photo_detections, 2);
  EXPECT_EQ(s.photo_rejected, s.photo_detections) << SummaryToJson(s).dump();
  EXPECT_EQ(s.photos_grasped, 0);
  const std::vector<double> table = cell.TableRegion();
  for (const PickRecord& r : records) {
    EXPECT_FALSE(r.photo_chosen) << RecordToJson(r).dump();
    // Where each rejected photo lay (for the workspace map): on the table, lifted at most the
    // 10 cm the runner moves a photo candidate towards the camera.
    ASSERT_EQ(static_cast<int>(r.photos_rejected_in_base.size()), r.photo_rejected) << RecordToJson(r).dump();
    for (const Vec3d& q : r.photos_rejected_in_base) {
      EXPECT_GT(q.x(), table[0]);
      EXPECT_LT(q.x(), table[3]);
      EXPECT_GT(q.y(), table[1]);
      EXPECT_LT(q.y(), table[4]);
      EXPECT_LT(q.z(), 0.2);
    }
    if (r.success) {
      EXPECT_EQ(r.outcome, "held");
      EXPECT_EQ(r.obj_id, 9);
      EXPECT_TRUE(r.recognised);
      EXPECT_LT(r.add_mm, 1.0);
      EXPECT_EQ(r.verify, "gone");
      EXPECT_GT(r.motion_s, 1.5);
    }
  }
  const nlohmann::json j = SummaryToJson(s);
  for (const char* k : {"picks", "recognition_rate", "grasp_success_rate", "photo_detections", "photo_rejection_rate",
                        "photos_grasped", "mean_cycle_s"})
    EXPECT_TRUE(j.contains(k)) << k;
  for (const PickRecord& r : records)
    EXPECT_EQ(RecordToJson(RecordFromJson(RecordToJson(r), "test")).dump(), RecordToJson(r).dump());
}

TEST(ObjectTrial, ScramblingTheScorersTruthLeavesEveryControllerDecisionIdentical) {
  if (!HaveLmo()) GTEST_SKIP() << "LM-O models not found in " << kLmoModels;
  ObjectTrialOptions o = SmallTrial(2);
  o.controller.top_view = false;
  const auto controller_view = [](const PickRecord& r) {
    nlohmann::json j = RecordToJson(r);
    for (const char* k : {"perception_s", "planning_s", "cycle_s", "add_mm", "recognised"}) j.erase(k);
    return j.dump();
  };
  std::vector<std::string> plain, scrambled;
  std::vector<double> add_plain, add_scrambled;
  {
    ObjectCell cell(o.cell, o.seed);
    RunObjectTrial(cell, o, Oracle(cell), [&](const PickRecord& r) {
      plain.push_back(controller_view(r));
      add_plain.push_back(r.add_mm);
    });
  }
  {
    ObjectCell cell(o.cell, o.seed);
    const ObjectTruthFilter scramble = [](std::vector<ObjectTruth> t) {
      for (auto& p : t) p.base_from_object.translation() += Vec3d(0.2, -0.1, 0.05);
      return t;
    };
    RunObjectTrial(cell, o, Oracle(cell), [&](const PickRecord& r) {
      scrambled.push_back(controller_view(r));
      add_scrambled.push_back(r.add_mm);
    }, {}, scramble);
  }
  EXPECT_EQ(plain, scrambled);
  EXPECT_NE(add_plain, add_scrambled);  // the scorer did see the scrambled truth
}

// When the preset view gives nothing to pick, the controller looks again at each quadrant of the
// table, the one nearest the arm first, obliquely (60 degrees above the table: from straight above
// a box shows one face only), recognises there, and only then refuses.
TEST(ObjectController, NothingInThePresetViewSearchesTheTableQuadrantsObliquely) {
  testing::TempDir dir;
  WritePackagingModels(dir.File("models"));
  ObjectCellOptions co;
  co.models_dir = dir.File("models");
  co.obj_ids = {1};
  ObjectCell cell(co, 3);
  cell.NewTable(0);
  int recognised = 0;
  const ObjectRecognizer nothing = [&](const RgbdFrame&, const Pose&) {
    ++recognised;
    return std::vector<ObjectCandidate>{};
  };
  ObjectControllerOptions o;
  o.workspace = cell.TableRegion();
  const ObjectController controller(nothing, {{1, cell.mesh(1)}}, cell.arm(), cell.hand_from_camera(), o);
  std::vector<Pose> seen;
  Rng rng(5);
  const LookFunction look = [&](const Pose& base_from_camera) {
    std::optional<Observation> v = cell.Look(base_from_camera, rng);
    if (v) seen.push_back(base_from_camera);
    return v;
  };
  const ObjectDecision d = controller.Decide(cell.Capture(rng), {}, look, rng);
  EXPECT_EQ(d.refusal, "no_detection");
  EXPECT_LT(d.chosen, 0);
  ASSERT_EQ(seen.size(), 4u);
  EXPECT_EQ(d.views_searched, 4) << "the arm reaches a view of every quadrant";
  EXPECT_EQ(recognised, 4);
  const std::vector<double>& t = o.workspace;
  double last = 0;
  int left = 0, near = 0;
  for (const Pose& p : seen) {
    const Vec3d axis = p.linear().col(2);
    EXPECT_NEAR(std::asin(-axis.z()) * 180 / 3.14159265358979323846, o.search_elevation_deg, 0.01) << "obliquely down";
    // Where the optical axis meets the table: a quadrant's centre, search_distance away.
    const double s = (std::max(t[2], 0.0) - p.translation().z()) / axis.z();
    EXPECT_NEAR(s, o.search_distance, 1e-6);
    const Vec2d xy = (p.translation() + s * axis).head<2>();
    EXPECT_GE(xy.norm(), last - 1e-9) << "nearest the arm first";
    last = xy.norm();
    EXPECT_NEAR(std::abs(xy.y() - 0.5 * (t[1] + t[4])), 0.25 * (t[4] - t[1]), 1e-6);
    EXPECT_NEAR(std::abs(xy.x() - 0.5 * (t[0] + t[3])), 0.25 * (t[3] - t[0]), 1e-6);
    left += xy.y() > 0.5 * (t[1] + t[4]);
    near += xy.x() < 0.5 * (t[0] + t[3]);
  }
  EXPECT_EQ(left, 2);
  EXPECT_EQ(near, 2);
}

// A can standing 0.78 m from the Gen3's base, beyond where the arm reaches a grasp from straight
// above (the flange pointing down, the 2F-85's 15 cm and a 10-20 cm pre-grasp: about 0.7 m).
// Approaching along the table's normal only, every grasp is out of reach; with the approach
// tilted towards the base the arm reaches one, and in Bullet the fingers lift the can and hold it.
TEST(PlanReachableJawGrasp, BeyondTheArmsReachFromAboveATiltedApproachPicksTheCan) {
  const double r = 0.033, h = 0.115;
  const Mesh can = MakeRevolution({{{0, -h / 2}, {r, -h / 2}}, {{r, -h / 2}, {r, h / 2}}, {{r, h / 2}, {0, h / 2}}}, 48);
  PhysicsWorld world;
  PhysicsBody table;
  table.box_size = Vec3d(1.2, 1, 0.1);
  table.mass = 0;
  world.Add(table, MakePose(Mat3d::Identity(), Vec3d(0.5, 0, -0.05)));
  const int id = world.AddMesh(can, 0.2, 0.6, MakePose(Mat3d::Identity(), Vec3d(0.78, 0.05, 0.5 * h + 0.001)));
  world.Settle(2.0);
  const Pose base_from_object = world.PoseOf(id);
  Rng rng(11);
  const PointCloud model = SampleSurface(can, 4000, rng);
  std::vector<Vec3f> cloud;  // the table around the can as the camera measures it
  for (double x = 0.55; x <= 1.0; x += 0.005)
    for (double y = -0.2; y <= 0.3; y += 0.005)
      if (Vec2d(x - 0.78, y - 0.05).norm() > r) cloud.emplace_back(static_cast<float>(x), static_cast<float>(y), 0.f);
  const Arm arm = Arm::FromDescription(KinovaGen3Description());
  ObjectControllerOptions o;
  o.ik.restarts = 10;  // (the test's time: most of it goes to proving every grasp out of reach)
  o.tilted_approaches_deg = {};
  JawGrasp grasp;
  std::string refusal;
  EXPECT_FALSE(PlanReachableJawGrasp(arm, base_from_object, model, base_from_object.translation(), cloud, o, rng, &grasp, &refusal));
  EXPECT_EQ(refusal, "unreachable") << grasp.reason;
  o.tilted_approaches_deg = ObjectControllerOptions{}.tilted_approaches_deg;
  ASSERT_TRUE(PlanReachableJawGrasp(arm, base_from_object, model, base_from_object.translation(), cloud, o, rng, &grasp, &refusal))
      << refusal << ": " << grasp.reason;
  const Vec3d approach = grasp.base_from_tool.linear().col(2);
  const Vec3d outward = Vec3d(0.78, 0.05, 0).normalized();
  EXPECT_GT(approach.dot(outward), std::sin(15 * 3.14159265358979323846 / 180)) << "tilted away from the base";
  EXPECT_LT(approach.z(), -0.7) << "still from above";
  const JawRun run = RunJawGrasp(world, o.gripper, grasp.base_from_pregrasp, grasp.base_from_tool, grasp.opening);
  EXPECT_EQ(run.outcome, "held") << run.detail;
  EXPECT_THROW(PlanReachableJawGrasp(arm, base_from_object, model, Vec3d(NAN, 0, 0), cloud, o, rng, &grasp, &refusal), Error);
}

TEST(ObjectTrial, BadOptionsAreRefused) {
  ObjectTrialOptions o = SmallTrial(1);
  o.cell.obj_ids.clear();
  EXPECT_NE(o.Check(), "");
  o = SmallTrial(1);
  o.controller.judgment = "coin";
  EXPECT_NE(o.Check(), "");
  o = SmallTrial(1);
  o.cell.models_dir = "/nonexistent";
  EXPECT_THROW(ObjectCell(o.cell, 1), Error);
  o = SmallTrial(1);
  o.controller.search_views = 5;
  EXPECT_NE(o.Check(), "");
  o = SmallTrial(1);
  o.controller.grasp_alternatives = 0;
  EXPECT_NE(o.Check(), "");
  o = SmallTrial(1);
  o.controller.shorter_pregrasps = {0.1, -0.05};
  EXPECT_NE(o.Check(), "");
  o = SmallTrial(1);
  o.controller.tilted_approaches_deg = {20, 75};
  EXPECT_NE(o.Check(), "");
  o = SmallTrial(1);
  o.controller.search_elevation_deg = 10;
  EXPECT_NE(o.Check(), "");
}

}  // namespace
}  // namespace pickpose
