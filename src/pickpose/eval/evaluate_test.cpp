// Evaluate() on a tiny BOP dataset written by hand into a temporary folder: ground truth as
// results scores 1.0, shifted or metre-scaled results score what they should, and bad files or
// arguments are errors.
#include "pickpose/eval/evaluate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unistd.h>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A box (sizes in mm) as an ASCII PLY: its 8 corners and 12 faces plus a grid of surface points
// (vertices used by the metrics).
void WriteBoxPly(const fs::path& path, double sx, double sy, double sz) {
  std::vector<Vec3d> v;
  for (int i = 0; i < 8; ++i)
    v.emplace_back((i & 1 ? 0.5 : -0.5) * sx, (i & 2 ? 0.5 : -0.5) * sy, (i & 4 ? 0.5 : -0.5) * sz);
  const int n = 6;
  for (int a = 0; a <= n; ++a)
    for (int b = 0; b <= n; ++b) {
      const double u = -0.5 + double(a) / n, w = -0.5 + double(b) / n;
      v.emplace_back(u * sx, w * sy, 0.5 * sz);
      v.emplace_back(u * sx, w * sy, -0.5 * sz);
      v.emplace_back(u * sx, 0.5 * sy, w * sz);
      v.emplace_back(u * sx, -0.5 * sy, w * sz);
      v.emplace_back(0.5 * sx, u * sy, w * sz);
      v.emplace_back(-0.5 * sx, u * sy, w * sz);
    }
  const int faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                            {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  std::ofstream out(path);
  out << "ply\nformat ascii 1.0\nelement vertex " << v.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face 12\n"
         "property list uchar int vertex_indices\nend_header\n";
  for (const auto& p : v) out << p.x() << " " << p.y() << " " << p.z() << "\n";
  for (const auto& f : faces) out << "3 " << f[0] << " " << f[1] << " " << f[2] << "\n";
}

json BoxInfo(double sx, double sy, double sz) {
  return {{"diameter", std::sqrt(sx * sx + sy * sy + sz * sz)},
          {"min_x", -sx / 2}, {"min_y", -sy / 2}, {"min_z", -sz / 2},
          {"size_x", sx}, {"size_y", sy}, {"size_z", sz}};
}

json GtEntry(int obj_id, const Pose& p) {
  const Mat3d& r = p.linear();
  return {{"obj_id", obj_id},
          {"cam_R_m2c", {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2)}},
          {"cam_t_m2c", {p.translation().x() * 1000, p.translation().y() * 1000, p.translation().z() * 1000}}};
}

// 2 scenes; obj 1 (box 80 x 50 x 30 mm, no symmetry) and obj 2 (box 100 x 60 x 40 mm, half-turn
// about z listed as a discrete symmetry). Scene 1 image 0: two obj-1 instances (a pile) and one
// obj 2; scene 1 image 3: one obj 1; scene 2 image 0: one obj 2.
class TinyDataset : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("pickpose_eval_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "models");
    WriteBoxPly(dir_ / "models" / "obj_000001.ply", 80, 50, 30);
    WriteBoxPly(dir_ / "models" / "obj_000002.ply", 100, 60, 40);
    json info;
    info["1"] = BoxInfo(80, 50, 30);
    info["2"] = BoxInfo(100, 60, 40);
    info["2"]["symmetries_discrete"] = {{-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}};
    std::ofstream(dir_ / "models" / "models_info.json") << info.dump(1);
    const json cam = {{"cx", 325.2611}, {"cy", 242.04899}, {"depth_scale", 1.0}, {"fx", 572.4114},
                      {"fy", 573.57043}, {"height", 480}, {"width", 640}};
    std::ofstream(dir_ / "camera.json") << cam.dump(1);
    const json cam_k = {572.4114, 0, 325.2611, 0, 573.57043, 242.04899, 0, 0, 1};

    auto pose = [](double ax, double ay, double az, double angle, double x, double y, double z) {
      return MakePose(AxisAngle(Vec3d(ax, ay, az), angle), Vec3d(x, y, z));
    };
    gt_ = {
        {1, 0, {{1, pose(1, 2, 3, 0.7, -0.10, 0.02, 0.80)}, {1, pose(-1, 0, 2, 2.0, 0.05, -0.03, 0.90)},
                {2, pose(0, 1, 1, 1.2, 0.10, 0.08, 1.00)}}},
        {1, 3, {{1, pose(3, -1, 1, 0.4, 0.00, 0.00, 0.70)}}},
        {2, 0, {{2, pose(1, 1, 0, 2.5, 0.02, -0.05, 0.95)}}},
    };
    for (int scene : {1, 2}) {
      const fs::path sd = dir_ / "test" / (scene == 1 ? "000001" : "000002");
      fs::create_directories(sd);
      json scene_gt = json::object(), scene_cam = json::object();
      for (const auto& img : gt_) {
        if (img.scene != scene) continue;
        json list = json::array();
        for (const auto& [obj, p] : img.instances) list.push_back(GtEntry(obj, p));
        scene_gt[std::to_string(img.im)] = list;
        scene_cam[std::to_string(img.im)] = {{"cam_K", cam_k}, {"depth_scale", 1.0}};
      }
      std::ofstream(sd / "scene_gt.json") << scene_gt.dump(1);
      std::ofstream(sd / "scene_camera.json") << scene_cam.dump(1);
    }
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Ground truth as estimates (score 1, time per image = 0.5 + scene + image / 10).
  std::vector<PoseEstimate> GroundTruthEstimates() const {
    std::vector<PoseEstimate> out;
    for (const auto& img : gt_)
      for (const auto& [obj, p] : img.instances) {
        PoseEstimate e;
        e.scene_id = img.scene;
        e.im_id = img.im;
        e.obj_id = obj;
        e.score = 1.0;
        e.camera_from_object = p;
        e.time = 0.5 + img.scene + img.im / 10.0;
        out.push_back(e);
      }
    return out;
  }

  struct GtImage {
    int scene, im;
    std::vector<std::pair<int, Pose>> instances;
  };
  fs::path dir_;
  std::vector<GtImage> gt_;
};

void ExpectAll(const ObjectScores& s, double add, double pick, double mssd, double mspd) {
  EXPECT_NEAR(s.add_recall, add, 1e-9);
  EXPECT_NEAR(s.pick_rate, pick, 1e-9);
  EXPECT_NEAR(s.mssd_recall, mssd, 1e-9);
  EXPECT_NEAR(s.mspd_recall, mspd, 1e-9);
}

TEST_F(TinyDataset, GroundTruthScoresOne) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  const EvalReport r = Evaluate(ds, GroundTruthEstimates(), {});
  ASSERT_EQ(r.per_object.size(), 2u);
  EXPECT_EQ(r.per_object.at(1).instances, 3);
  EXPECT_EQ(r.per_object.at(1).images, 2);
  EXPECT_EQ(r.per_object.at(2).instances, 2);
  EXPECT_EQ(r.overall.instances, 5);
  EXPECT_EQ(r.overall.images, 3);
  ExpectAll(r.overall, 1, 1, 1, 1);
  for (const auto& [id, s] : r.per_object) ExpectAll(s, 1, 1, 1, 1);
  ASSERT_EQ(r.instances.size(), 5u);
  for (const auto& ie : r.instances) {
    EXPECT_NEAR(ie.add, 0, 1e-9);
    EXPECT_NEAR(ie.mssd, 0, 1e-9);
    EXPECT_NEAR(ie.picking.translation, 0, 1e-9);
  }
  // Mean time per image, not per row: images take 1.5 s, 1.8 s, 2.5 s.
  EXPECT_NEAR(r.overall.mean_time, (1.5 + 1.8 + 2.5) / 3, 1e-9);
  EXPECT_NEAR(r.per_object.at(1).mean_time, (1.5 + 1.8) / 2, 1e-9);
  EXPECT_EQ(r.ignored_estimates, 0);
}

TEST_F(TinyDataset, FalsePositivesCountEveryUnmatchedEstimate) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  std::vector<PoseEstimate> est = GroundTruthEstimates();
  EXPECT_EQ(Evaluate(ds, est, {}).overall.false_positives, 0);
  // A second, wrong obj-2 pose in scene 2 (lower score), a duplicate of a true obj-1 pose in
  // scene 1 image 3 (one instance: the duplicate is false), and obj 2 where it is absent.
  PoseEstimate wrong = est.back();  // scene 2, obj 2
  wrong.score = 0.5;
  wrong.camera_from_object.translation() += Vec3d(0.2, 0, 0);
  PoseEstimate duplicate = est[3];  // scene 1 image 3, obj 1
  duplicate.score = 0.4;
  PoseEstimate absent = est[3];
  absent.obj_id = 2;
  est.push_back(wrong);
  est.push_back(duplicate);
  est.push_back(absent);
  const EvalReport r = Evaluate(ds, est, {});
  EXPECT_EQ(r.overall.estimates, 8);
  EXPECT_EQ(r.overall.false_positives, 3);
  EXPECT_EQ(r.per_object.at(1).false_positives, 1);
  EXPECT_EQ(r.per_object.at(2).false_positives, 2);
  ExpectAll(r.overall, 1, 1, 1, 1);  // recall counts only the n best per image
}

TEST_F(TinyDataset, GroundTruthThroughCsvScoresOne) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  const fs::path csv = dir_ / "gt.csv";
  WriteResultsCsv(csv.string(), GroundTruthEstimates());
  const EvalReport r = Evaluate(ds, ReadResultsCsv(csv.string()), {});
  ExpectAll(r.overall, 1, 1, 1, 1);
}

TEST_F(TinyDataset, FiveMillimetreShiftFailsPickingOnly) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  auto est = GroundTruthEstimates();
  for (auto& e : est) e.camera_from_object.translation() += Vec3d(0.003, 0.004, 0);  // 5 mm
  const EvalReport r = Evaluate(ds, est, {});
  EXPECT_NEAR(r.overall.pick_rate, 0, 1e-12);
  EXPECT_NEAR(r.overall.add_recall, 1, 1e-12);  // 5 mm < 0.1 d (d >= 99 mm)
  EXPECT_GT(r.overall.mssd_recall, 0.5);
  EXPECT_LT(r.overall.mssd_recall, 1.0);  // 5 mm fails the 0.05 d threshold (d ~ 99..124 mm)
  // Per-instance errors: a pure 5 mm shift moves every point by 5 mm.
  ASSERT_EQ(r.instances.size(), 5u);
  for (const auto& ie : r.instances) {
    EXPECT_NEAR(ie.add, 0.005, 1e-9);
    EXPECT_NEAR(ie.mssd, 0.005, 1e-9);
    EXPECT_LE(ie.adds, 0.005 + 1e-7);
    EXPECT_NEAR(ie.picking.translation, 0.005, 1e-9);
    EXPECT_GT(ie.mspd, 1.0);  // ~ 5 mm * 573 px / 0.8 m
    EXPECT_LT(ie.mspd, 6.0);
  }
}

TEST_F(TinyDataset, SymmetricEquivalentCountsForAddSAndPicking) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  auto est = GroundTruthEstimates();
  const Pose half_turn = MakePose(AxisAngle(Vec3d::UnitZ(), M_PI), Vec3d::Zero());
  for (auto& e : est)
    if (e.obj_id == 2) e.camera_from_object = e.camera_from_object * half_turn;
  const EvalReport r = Evaluate(ds, est, {2});
  ExpectAll(r.per_object.at(2), 1, 1, 1, 1);
  // Scored with ADD instead (adds_obj_ids names only object 1): the half turn is wrong.
  EvalOptions add_only;
  add_only.adds_obj_ids = {1};
  const EvalReport r2 = Evaluate(ds, est, {2}, add_only);
  EXPECT_NEAR(r2.per_object.at(2).add_recall, 0, 1e-12);
  EXPECT_NEAR(r2.per_object.at(2).pick_rate, 1, 1e-12);  // picking always uses the symmetries
}

// The image pick rate takes each image's best estimate over every object: correct when it is
// right for an instance of its own object. An estimate naming object 2 at object 1's pose is
// wrong even where object 1 lies.
TEST_F(TinyDataset, ImagePickRateTakesTheBestEstimateOfAnyObject) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  auto est = GroundTruthEstimates();
  EXPECT_NEAR(Evaluate(ds, est, {}).image_pick_rate, 1, 1e-12);
  // Scene 1 image 0: the best estimate names object 2 but sits on an object-1 instance.
  PoseEstimate misnamed = est[0];
  ASSERT_EQ(misnamed.obj_id, 1);
  misnamed.obj_id = 2;
  misnamed.score = 3;
  est.push_back(misnamed);
  EvalReport r = Evaluate(ds, est, {});
  EXPECT_NEAR(r.image_pick_rate, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(r.per_object.at(1).pick_rate, 1, 1e-12);  // object 1's own estimates are still right
  // Scored below the right ones it changes nothing.
  est.back().score = 0.5;
  EXPECT_NEAR(Evaluate(ds, est, {}).image_pick_rate, 1, 1e-12);
}

TEST_F(TinyDataset, PileImageCountsTheBestScoringEstimate) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  auto est = GroundTruthEstimates();
  // Scene 1 image 0 holds two instances of object 1: keep only the second instance's estimate
  // (still a correct pick), and add a wrong one that scores lower.
  std::vector<PoseEstimate> kept;
  int seen = 0;
  for (const auto& e : est) {
    if (e.scene_id == 1 && e.im_id == 0 && e.obj_id == 1 && seen++ == 0) continue;
    kept.push_back(e);
  }
  PoseEstimate wrong = kept[0];
  ASSERT_EQ(wrong.obj_id, 1);
  wrong.camera_from_object.translation() += Vec3d(0.05, 0, 0);
  wrong.score = 0.1;
  kept.push_back(wrong);
  EvalReport r = Evaluate(ds, kept, {1});
  EXPECT_NEAR(r.per_object.at(1).pick_rate, 1, 1e-12);
  EXPECT_NEAR(r.per_object.at(1).add_recall, 2.0 / 3.0, 1e-12);
  // The wrong estimate now scores highest: that image's pick fails; recall is unchanged (the
  // two estimates are matched to the two instances).
  kept.back().score = 5;
  r = Evaluate(ds, kept, {1});
  EXPECT_NEAR(r.per_object.at(1).pick_rate, 0.5, 1e-12);
  EXPECT_NEAR(r.per_object.at(1).add_recall, 2.0 / 3.0, 1e-12);
  // More estimates than instances: only the n best-scoring count (BOP), so a correct estimate
  // ranked below two wrong ones in the pile image does not count.
  auto crowded = GroundTruthEstimates();
  for (int k = 0; k < 2; ++k) {
    PoseEstimate w = crowded[0];
    w.camera_from_object.translation() += Vec3d(0.0, 0.05 * (k + 1), 0);
    w.score = 10;
    crowded.push_back(w);
  }
  r = Evaluate(ds, crowded, {1});
  EXPECT_NEAR(r.per_object.at(1).add_recall, 1.0 / 3.0, 1e-12);
}

TEST_F(TinyDataset, CsvInMetresScoresZero) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  // The same poses with t written in metres instead of millimetres.
  const fs::path csv = dir_ / "metres.csv";
  {
    std::ofstream out(csv);
    out << "scene_id,im_id,obj_id,score,R,t,time\n";
    out.precision(17);
    for (const auto& e : GroundTruthEstimates()) {
      const Mat3d& r = e.camera_from_object.linear();
      const Vec3d& t = e.camera_from_object.translation();
      out << e.scene_id << "," << e.im_id << "," << e.obj_id << "," << e.score << ",";
      for (int i = 0; i < 9; ++i) out << (i ? " " : "") << r(i / 3, i % 3);
      out << "," << t.x() << " " << t.y() << " " << t.z() << "," << e.time << "\n";
    }
  }
  const EvalReport r = Evaluate(ds, ReadResultsCsv(csv.string()), {});
  ExpectAll(r.overall, 0, 0, 0, 0);
  EXPECT_EQ(r.overall.instances, 5);
}

TEST_F(TinyDataset, MissingColumnsIsAnError) {
  const fs::path csv = dir_ / "bad.csv";
  std::ofstream(csv) << "scene_id,im_id,obj_id,score,R\n1,0,1,1.0,1 0 0 0 1 0 0 0 1\n";
  EXPECT_THROW(ReadResultsCsv(csv.string()), Error);
}

TEST_F(TinyDataset, BadArgumentsAreErrors) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  EXPECT_THROW(Evaluate(ds, GroundTruthEstimates(), {7}), Error);  // unknown object
  auto est = GroundTruthEstimates();
  est[0].camera_from_object.translation().x() = std::nan("");
  EXPECT_THROW(Evaluate(ds, est, {}), Error);
  EvalOptions bad;
  bad.add_threshold = -1;
  EXPECT_FALSE(bad.Check().empty());
  EXPECT_THROW(Evaluate(ds, GroundTruthEstimates(), {}, bad), Error);
}

TEST_F(TinyDataset, UnknownImagesAndUnselectedObjectsAreIgnored) {
  const BopDataset ds = BopDataset::Open(dir_.string());
  auto est = GroundTruthEstimates();
  PoseEstimate stray = est[0];
  stray.scene_id = 9;
  est.push_back(stray);
  const EvalReport r = Evaluate(ds, est, {1});
  EXPECT_EQ(r.ignored_estimates, 1 + 2);  // the stray row and the two object-2 rows
  ExpectAll(r.overall, 1, 1, 1, 1);
  // Times come from the image, whichever object its rows name: object 1 alone, without its
  // rows' times, still sees 1.5 s and 1.8 s through the object-2 row of scene 1 image 0.
  for (auto& e : est)
    if (e.obj_id == 1 && !(e.scene_id == 1 && e.im_id == 3)) e.time = -1;
  EXPECT_NEAR(Evaluate(ds, est, {1}).per_object.at(1).mean_time, (1.5 + 1.8) / 2, 1e-9);
  // No estimates at all: everything 0, time unknown.
  const EvalReport empty = Evaluate(ds, {}, {});
  ExpectAll(empty.overall, 0, 0, 0, 0);
  EXPECT_EQ(empty.overall.mean_time, -1);
}

TEST_F(TinyDataset, BarelyVisibleInstancesAreSkippedOnRequest) {
  // Scene 1 image 0: the second obj-1 instance is 5 % visible.
  json info = json::object();
  auto entry = [](double visib) {
    return json{{"bbox_obj", {0, 0, 10, 10}}, {"bbox_visib", {0, 0, 10, 10}}, {"px_count_all", 100},
                {"px_count_valid", 100}, {"px_count_visib", static_cast<int>(visib * 100)}, {"visib_fract", visib}};
  };
  info["0"] = {entry(0.9), entry(0.05), entry(0.8)};
  info["3"] = {entry(1.0)};
  std::ofstream(dir_ / "test" / "000001" / "scene_gt_info.json") << info.dump(1);
  const BopDataset ds = BopDataset::Open(dir_.string());
  auto est = GroundTruthEstimates();
  est.erase(est.begin() + 1);  // no estimate for the barely visible instance
  EvalReport r = Evaluate(ds, est, {1});
  EXPECT_EQ(r.per_object.at(1).instances, 3);
  EXPECT_NEAR(r.per_object.at(1).add_recall, 2.0 / 3.0, 1e-12);
  EvalOptions bop;
  bop.min_visib_fract = 0.1;
  r = Evaluate(ds, est, {1}, bop);
  EXPECT_EQ(r.per_object.at(1).instances, 2);
  EXPECT_NEAR(r.per_object.at(1).add_recall, 1.0, 1e-12);
  bop.min_visib_fract = 1.5;
  EXPECT_FALSE(bop.Check().empty());
}

TEST_F(TinyDataset, ContinuousSymmetryThroughModelsInfo) {
  // Object 2 declared rotationally symmetric about z instead: any turn about z is the same pose.
  json info = json::parse(std::ifstream(dir_ / "models" / "models_info.json"));
  info["2"].erase("symmetries_discrete");
  info["2"]["symmetries_continuous"] = {{{"axis", {0, 0, 1}}, {"offset", {0, 0, 0}}}};
  std::ofstream(dir_ / "models" / "models_info.json") << info.dump(1);
  const BopDataset ds = BopDataset::Open(dir_.string());
  ASSERT_EQ(ds.object(2).symmetries_continuous.size(), 1u);
  auto est = GroundTruthEstimates();
  const Pose turn = MakePose(AxisAngle(Vec3d::UnitZ(), 0.3), Vec3d::Zero());
  for (auto& e : est)
    if (e.obj_id == 2) e.camera_from_object = e.camera_from_object * turn;
  const EvalReport r = Evaluate(ds, est, {2});
  EXPECT_NEAR(r.per_object.at(2).pick_rate, 1, 1e-12);
  EXPECT_NEAR(r.per_object.at(2).mssd_recall, 1, 1e-12);
  EXPECT_NEAR(r.per_object.at(2).mspd_recall, 1, 1e-12);
  for (const auto& ie : r.instances) {
    // 315 steps of 0.02 rad: the nearest is within 0.01 rad, i.e. < 0.6 mm at the box corners.
    EXPECT_LT(ie.mssd, 0.0006);
    EXPECT_LT(ie.picking.rotation, 0.6 * M_PI / 180);
    EXPECT_GT(ie.add, 0.005);  // plain ADD sees the turn
  }
}

TEST(SymmetryTransforms, ContinuousAxisIsDiscretised) {
  BopObjectInfo info;
  info.obj_id = 5;
  info.symmetries_continuous.push_back({Vec3d::UnitZ(), Vec3d::Zero()});
  info.symmetries_discrete.push_back(MakePose(AxisAngle(Vec3d::UnitX(), M_PI), Vec3d::Zero()));
  const auto all = SymmetryTransforms(info, 0.01);
  EXPECT_EQ(all.size(), 315u * 2u);  // ceil(pi / 0.01) steps x {I, discrete}
  // Every transform keeps the z axis (up to sign) and the origin.
  for (const Pose& s : all) {
    EXPECT_NEAR(std::abs((s.linear() * Vec3d::UnitZ()).z()), 1.0, 1e-9);
    EXPECT_NEAR(s.translation().norm(), 0, 1e-12);
  }
  BopObjectInfo plain;
  EXPECT_EQ(SymmetryTransforms(plain).size(), 1u);
}

}  // namespace
}  // namespace pickpose
