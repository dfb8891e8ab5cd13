#include "pickpose/trial/object_trial.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/io/test_util.h"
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

// When the preset view gives nothing to pick, the controller looks again straight down over each
// quadrant of the table, the one nearest the arm first, recognises there, and only then refuses.
TEST(ObjectController, NothingInThePresetViewSearchesTheTableQuadrantsFromAbove) {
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
  std::vector<Pose> looked;
  Rng rng(5);
  const LookFunction look = [&](const Pose& base_from_camera) {
    looked.push_back(base_from_camera);
    return cell.Look(base_from_camera, rng);
  };
  const ObjectDecision d = controller.Decide(cell.Capture(rng), {}, look, rng);
  EXPECT_EQ(d.refusal, "no_detection");
  EXPECT_LT(d.chosen, 0);
  ASSERT_EQ(looked.size(), 4u);
  EXPECT_EQ(d.views_searched, 4) << "every quadrant's view is within the Gen3's reach";
  EXPECT_EQ(recognised, 4);
  const std::vector<double>& t = o.workspace;
  double last = 0;
  int left = 0, near = 0;
  for (const Pose& p : looked) {
    EXPECT_GT(p.linear().col(2).dot(Vec3d(0, 0, -1)), 0.999) << "straight down";
    EXPECT_NEAR(p.translation().z(), std::max(t[2], 0.0) + o.search_height, 1e-6);
    const Vec2d xy = p.translation().head<2>();
    EXPECT_GE(xy.norm(), last - 1e-9) << "nearest the arm first";
    last = xy.norm();
    left += xy.y() > 0.5 * (t[1] + t[4]);
    near += xy.x() < 0.5 * (t[0] + t[3]);
  }
  EXPECT_EQ(left, 2);
  EXPECT_EQ(near, 2);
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
}

}  // namespace
}  // namespace pickpose
