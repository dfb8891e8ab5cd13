// End-to-end tests of the PPF detector on rendered scenes (test_scene.h) and on the real PCL
// Kinect scene. Scenes use LM-O models (shared data; skipped when absent) and LM-O intrinsics.
#include "pickpose/ppf/detector.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <set>

#include "pickpose/core/error.h"
#include "pickpose/core/test_support.h"
#include "pickpose/core/transform.h"
#include "pickpose/ppf/detector_test_util.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

using namespace testing_scene;
using namespace ppf_test;

TEST(PpfDetector, BoxInEmptySceneIsFoundExactly) {
  const Mesh box = BoxMesh(Vec3f(0.12f, 0.08f, 0.05f));
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(box));
  Rng rng(1);
  SceneObject o;
  o.surface = DenseSurface(box, 0.0015, rng);
  o.camera_from_object = MakePose(AxisAngle(Vec3d(1, 2, 3), 0.7), Vec3d(0.03, -0.02, 0.8));
  o.id = 1;
  const RenderedScene s = Render({o}, LmoIntrinsics(), 0, true, rng);
  // A box has 4 rotational symmetries (180 degrees about each axis + identity).
  std::vector<Pose> sym;
  for (int a = 0; a < 3; ++a) sym.push_back(MakePose(AxisAngle(Vec3d::Unit(a), M_PI), Vec3d::Zero()));
  PpfDetector detector(model, PpfOptions{}, sym);
  PpfStats stats;
  const auto dets = detector.Detect(s.frame, &stats);
  ASSERT_FALSE(dets.empty());
  const double adds = AddS(model->cloud().points, dets[0].camera_from_object, o.camera_from_object);
  EXPECT_LT(adds, 0.05 * model->diameter()) << "score " << dets[0].score;
  EXPECT_GT(dets[0].score, 0.5);
  EXPECT_GT(stats.reference_points, 10);
}

TEST(PpfDetector, EmptyAndInvalidScenes) {
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(BoxMesh(Vec3f(0.1f, 0.1f, 0.05f))));
  PpfDetector detector(model);
  RgbdFrame empty;
  empty.intrinsics = LmoIntrinsics();
  empty.depth = ImageF(640, 480, 1, 0.0f);
  EXPECT_TRUE(detector.Detect(empty).empty());
  EXPECT_TRUE(detector.Detect(PointCloud{}, nullptr).empty());
  RgbdFrame nan_frame = empty;
  nan_frame.depth.At(3, 3) = std::nanf("");
  EXPECT_THROW(detector.Detect(nan_frame), Error);
  RgbdFrame bad_k = empty;
  bad_k.intrinsics.fx = -1;
  EXPECT_THROW(detector.Detect(bad_k), Error);
  PpfOptions bad;
  bad.reference_stride = 0;
  EXPECT_THROW(PpfDetector(model, bad), Error);
}

// A box model and a rendered view of the box, subsampled for voting.
struct BoxVoting {
  std::shared_ptr<PpfModel> model;
  PointCloud scene;
};
BoxVoting MakeBoxVoting() {
  const Mesh box = BoxMesh(Vec3f(0.12f, 0.08f, 0.05f));
  BoxVoting b;
  b.model = std::make_shared<PpfModel>(PpfModel::FromMesh(box));
  Rng rng(2);
  SceneObject o;
  o.surface = DenseSurface(box, 0.002, rng);
  o.camera_from_object = MakePose(AxisAngle(Vec3d(0, 1, 1), 0.4), Vec3d(0, 0, 0.7));
  o.id = 1;
  const RenderedScene s = Render({o}, LmoIntrinsics(), 0, true, rng);
  b.scene = SceneForVoting(s.frame, *b.model, 0.05);
  return b;
}

TEST(PpfDetector, ParallelVotingEqualsSerial) {
  const auto [model, scene] = MakeBoxVoting();
  auto matcher = MakePairMatcher(model);
  PpfOptions serial, parallel;
  serial.min_probability = parallel.min_probability = 0;  // every verified pose is compared
  parallel.threads = 2;
  const auto a = VoteHypotheses(scene, *model, *matcher, serial);
  const auto b = VoteHypotheses(scene, *model, *matcher, parallel);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_FALSE(a.empty());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].votes, b[i].votes);
    EXPECT_TRUE(a[i].camera_from_object.isApprox(b[i].camera_from_object));
  }
}

// Verification and ICP refinement run on the worker threads as well: the detections (poses,
// scores, order) are identical to the serial run's.
TEST(PpfDetector, ParallelDetectionEqualsSerial) {
  const Mesh box = BoxMesh(Vec3f(0.12f, 0.08f, 0.05f));
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(box));
  Rng rng(3);
  std::vector<SceneObject> objects;
  for (int k = 0; k < 3; ++k) {
    SceneObject o;
    o.surface = DenseSurface(box, 0.002, rng);
    o.camera_from_object = MakePose(AxisAngle(Vec3d(1, k, 2), 0.5 + k), Vec3d(-0.15 + 0.15 * k, 0.02 * k, 0.8));
    o.id = k + 1;
    objects.push_back(o);
  }
  const RenderedScene s = Render(objects, LmoIntrinsics(), 0, true, rng);
  PpfOptions serial, parallel;
  serial.min_probability = parallel.min_probability = 0;  // every verified pose is compared
  parallel.threads = 2;
  const auto a = PpfDetector(model, serial).Detect(s.frame);
  const auto b = PpfDetector(model, parallel).Detect(s.frame);
  ASSERT_GE(a.size(), 3u);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].score, b[i].score) << i;
    EXPECT_EQ(a[i].votes, b[i].votes) << i;
    EXPECT_TRUE(a[i].camera_from_object.isApprox(b[i].camera_from_object, 1e-12)) << i;
  }
}

// A matcher that fails on one scene reference point.
class FailingMatcher : public PairMatcher {
 public:
  FailingMatcher(std::unique_ptr<PairMatcher> inner, int bad_ref) : inner_(std::move(inner)), bad_ref_(bad_ref) {}
  std::size_t NumModelReferences() const override { return inner_->NumModelReferences(); }
  std::size_t NumGroups() const override { return inner_->NumGroups(); }
  void Match(const ScenePair& pair, std::vector<MatchSpan>& out) const override {
    Require(pair.ref != bad_ref_, "test matcher: reference ", pair.ref);
    inner_->Match(pair, out);
  }

 private:
  std::unique_ptr<PairMatcher> inner_;
  int bad_ref_;
};

// An error on a worker thread reaches the caller as the Error it is (it must not terminate the
// process), whichever worker meets it.
TEST(PpfDetector, ErrorsOnWorkerThreadsReachTheCaller) {
  const auto [model, scene] = MakeBoxVoting();
  PpfOptions options;
  options.threads = 2;
  for (const int bad : {0, options.reference_stride}) {  // on the first and on the second worker
    const FailingMatcher matcher(MakePairMatcher(model), bad);
    EXPECT_THROW(VoteHypotheses(scene, *model, matcher, options), Error) << bad;
  }
}

// Oracle for the voting engine: a plain re-implementation (brute-force neighbours, one int per
// accumulator cell, a std::set for the once-per-(feature, alpha_s) rule) of the votes and peaks.
std::vector<int> OracleVotes(const PointCloud& scene, const PpfModel& model, const PairMatcher& matcher,
                             const PpfOptions& options, int* most_votes) {
  std::vector<int> votes;
  *most_votes = 0;
  const float radius = static_cast<float>(model.options().max_pair_distance * model.diameter());
  const int bins = model.options().alpha_bins;
  std::vector<int> accumulator(model.cloud().size() * bins);
  // The common features: the largest slots while together at most common_features of the pairs.
  std::vector<std::size_t> sizes;
  for (std::size_t slot = 0; slot < model.num_slots(); ++slot)
    sizes.push_back(static_cast<std::size_t>(model.slot_end(slot) - model.slot_begin(slot)));
  std::sort(sizes.begin(), sizes.end(), std::greater<std::size_t>());
  std::size_t longest = sizes.front();
  double skipped = 0;
  for (std::size_t i = 0; i < sizes.size();) {
    std::size_t j = i;
    double entries = 0;
    for (; j < sizes.size() && sizes[j] == sizes[i]; ++j) entries += static_cast<double>(sizes[j]);
    if (sizes[i] == 0 || skipped + entries > options.common_features * static_cast<double>(model.num_entries())) break;
    skipped += entries;
    longest = j < sizes.size() ? sizes[j] : 0;
    i = j;
  }
  for (std::size_t r = 0; r < scene.size(); r += options.reference_stride) {
    const Eigen::Isometry3f g = AlignToX(scene.points[r], scene.normals[r]);
    std::fill(accumulator.begin(), accumulator.end(), 0);
    std::set<std::pair<std::uint32_t, int>> voted;
    for (std::size_t j = 0; j < scene.size(); ++j) {
      if (j == r || (scene.points[j] - scene.points[r]).norm() >= radius) continue;
      ScenePair pair;
      pair.feature = ComputePpf(scene.points[r], scene.normals[r], scene.points[j], scene.normals[j]);
      if (pair.feature.distance <= 0) continue;
      pair.ref = static_cast<int>(r);
      pair.other = static_cast<int>(j);
      pair.scene = &scene;
      const int bin_s = AlphaBin(PlanarAngle(g * scene.points[j]), bins);
      std::vector<MatchSpan> spans;
      matcher.Match(pair, spans);
      for (const MatchSpan& span : spans) {
        if (static_cast<std::size_t>(span.end - span.begin) > longest) continue;
        if (options.deduplicate_votes && !voted.insert({span.group, bin_s}).second) continue;
        for (const PpfModel::Entry* e = span.begin; e != span.end; ++e)
          ++accumulator[e->ref * bins + (e->alpha_bin - bin_s + bins) % bins];
      }
    }
    const int top = *std::max_element(accumulator.begin(), accumulator.end());
    *most_votes = std::max(*most_votes, top);
    if (top < options.min_votes) continue;
    const int limit = std::max(options.min_votes, static_cast<int>(std::ceil(options.peak_fraction * top)));
    std::vector<int> peaks;
    for (int v : accumulator)
      if (v >= limit) peaks.push_back(v);
    std::stable_sort(peaks.begin(), peaks.end(), std::greater<int>());
    peaks.resize(std::min<std::size_t>(peaks.size(), options.peaks_per_reference));
    votes.insert(votes.end(), peaks.begin(), peaks.end());
  }
  return votes;
}

// The detector counts votes in 8-bit cells that carry into 32-bit counts when they wrap, and
// matches the pairs in batches. A thin plate makes every pair nearly coplanar (large hash slots);
// its points repeated 300 times, without the once-per-feature rule, give one accumulator cell
// more than 65535 votes (many carries). The oracle matches one pair at a time.
TEST(PpfDetector, VotingMatchesAPlainOracle) {
  const Mesh plate = BoxMesh(Vec3f(0.25f, 0.25f, 0.004f));
  PpfModelOptions coarse;
  coarse.tau_d = 0.1;
  // Cases: the plate's pairs with the defaults; the same with a third of the pairs (the largest
  // slots) not voting as common features; the dense overflow case.
  for (const int test_case : {0, 1, 2}) {
    const bool dense = test_case == 2;
    auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(plate, dense ? coarse : PpfModelOptions{}));
    PointCloud scene;
    const Eigen::Isometry3f camera_from_plate = MakePose(AxisAngle(Vec3d(1, 2, 0.5), 0.6), Vec3d(0.02, 0, 0.9)).cast<float>();
    for (int copy = 0; copy < (dense ? 300 : 1); ++copy)
      for (std::size_t i = 0; i < model->cloud().size(); ++i) {
        scene.points.push_back(camera_from_plate * model->cloud().points[i]);
        scene.normals.push_back(camera_from_plate.linear() * model->cloud().normals[i]);
      }
    auto matcher = MakePairMatcher(model);
    PpfOptions options;
    options.reference_stride = dense ? static_cast<int>(scene.size()) : 37;  // dense: one reference point
    options.deduplicate_votes = !dense;
    if (test_case == 1) {
      options.common_features = 0.3;
      std::size_t largest = 0;
      for (std::size_t slot = 0; slot < model->num_slots(); ++slot)
        largest = std::max<std::size_t>(largest, model->slot_end(slot) - model->slot_begin(slot));
      ASSERT_LT(model->CommonSlotSize(0.3), largest) << "the common-feature cut must act";
    }
    const auto hypotheses = VoteHypotheses(scene, *model, *matcher, options);
    int most_votes = 0;
    const std::vector<int> oracle = OracleVotes(scene, *model, *matcher, options, &most_votes);
    if (dense) {
      EXPECT_GT(most_votes, 65535) << "a cell must overflow 16 bits";
    }
    ASSERT_EQ(hypotheses.size(), oracle.size()) << "case " << test_case;
    for (std::size_t i = 0; i < hypotheses.size(); ++i) EXPECT_EQ(hypotheses[i].votes, oracle[i]) << i;
  }
}

TEST(PpfDetector, ClusteringMergesSymmetricPoses) {
  std::vector<PoseHypothesis> hyps(2);
  hyps[0].camera_from_object = MakePose(Mat3d::Identity(), Vec3d(0, 0, 1));
  hyps[0].votes = 10;
  const Pose flip = MakePose(AxisAngle(Vec3d::UnitZ(), M_PI), Vec3d::Zero());
  hyps[1].camera_from_object = hyps[0].camera_from_object * flip;
  hyps[1].votes = 5;
  EXPECT_EQ(ClusterPoses(hyps, Vec3f::Zero(), 0.01, 0.2, {}).size(), 2u);
  const auto merged = ClusterPoses(hyps, Vec3f::Zero(), 0.01, 0.2, {flip});
  ASSERT_EQ(merged.size(), 1u);
  EXPECT_EQ(merged[0].votes, 15);
  EXPECT_LT(RotationAngle(merged[0].camera_from_object.linear(), Mat3d::Identity()), 1e-9);
}

// Rendered LM-O scenes with 30-70 % occlusion by other LM-O models; 8 per object here (75 % of
// both together, 5 of 8 each),
// 50 per object in the long test (ppf_detector_long_test).
TEST(PpfDetector, LmoOccludedFewScenes) {
  if (!LmoAvailable()) GTEST_SKIP() << "LM-O models not found in " << PICKPOSE_SHARED_DATA;
  int total = 0;
  for (int obj : {1, 9}) {
    const RecallResult r = RunOccludedScenes(obj, 8, 1000 + obj, RenderedSceneOptions());
    std::printf("object %d: %d / %d\n", obj, r.correct, r.scenes);
    EXPECT_GE(r.correct, 5) << "object " << obj << ": " << r.correct << " / " << r.scenes;
    total += r.correct;
  }
  EXPECT_GE(total, 12) << "ape and duck together: " << total << " / 16";
}

// Under heavy occlusion a wrong pose can tie the true one on the verification score: the long
// test's fifth can scene (60 % hidden) has a pose 96 mm away that explains its few unoccluded
// points as well (score 0.90 against 0.81 for the truth) but got 118 votes against the truth's
// 4061. Detections are ranked by score plus vote_weight times their share of the frame's most
// votes; this test fails with vote_weight 0.
TEST(PpfDetector, VotesBreakScoreTiesUnderOcclusion) {
  if (!LmoAvailable()) GTEST_SKIP() << "LM-O models not found in " << PICKPOSE_SHARED_DATA;
  const int id = 5;
  const auto& model = LmoModel(id);
  Rng rng(5000 + id);  // the long test's scenes
  OccludedScene s;
  for (int i = 0; i < 5; ++i) s = MakeOccludedScene(LoadLmo(id), model->diameter(), rng, 0.3, 0.7, id);
  PpfOptions options;
  options.calibration.clear();  // the uncalibrated ranking (score + vote term) is under test
  options.min_score = 0.6;
  const PpfDetector detector(model, options);
  const auto dets = detector.Detect(s.rendered.frame);
  ASSERT_FALSE(dets.empty());
  EXPECT_LT(Add(LoadLmo(id).vertices, dets[0].camera_from_object, s.truth), 0.1 * model->diameter())
      << "score " << dets[0].score << ", votes " << dets[0].votes;
  for (std::size_t k = 0; k < dets.size(); ++k) {
    EXPECT_GE(dets[k].confidence, dets[k].score);
    EXPECT_LE(dets[k].confidence, dets[k].score + options.vote_weight + 1e-12);
    EXPECT_GE(dets[k].score, options.min_score);
    if (k > 0) {
      EXPECT_LE(dets[k].confidence, dets[k - 1].confidence) << "detections are ordered by confidence";
    }
  }
}

TEST(PpfDetector, ParasaurolophusInClutter) {
  const std::string path = std::string(PICKPOSE_SHARED_DATA) + "/opencv/parasaurolophus_6700.ply";
  if (!std::filesystem::exists(path) || !LmoAvailable()) GTEST_SKIP() << "needs " << path << " and LM-O models";
  const Mesh para = ReadPly(path, 0.001);
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(para));
  Rng rng(77);
  PpfOptions options;
  options.min_score = 0.3;  // this test is about finding the best pose, not about acceptance
  int correct = 0;
  const int scenes = 3;
  for (int i = 0; i < scenes; ++i) {
    const OccludedScene s = MakeOccludedScene(para, model->diameter(), rng, 0.0, 0.5);
    const auto dets = PpfDetector(model, options).Detect(s.rendered.frame);
    if (!dets.empty() && Add(para.vertices, dets[0].camera_from_object, s.truth) < 0.1 * model->diameter()) ++correct;
  }
  EXPECT_GE(correct, scenes - 1);
}

TEST(PpfDetector, KCopiesGiveKDistinctCorrectPoses) {
  if (!LmoAvailable()) GTEST_SKIP() << "LM-O models not found";
  const Mesh duck = LoadLmo(9);
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(duck));
  Rng rng(9);
  std::vector<SceneObject> objects;
  const PointCloud surface = DenseSurface(duck, 0.0015, rng);
  const int k = 3;
  for (int i = 0; i < k; ++i) {
    SceneObject o;
    o.surface = surface;
    o.camera_from_object = MakePose(RandomRotation(rng), Vec3d(-0.15 + 0.15 * i, 0.02 * i, 0.8 + 0.05 * i));
    o.id = i + 1;
    objects.push_back(o);
  }
  const RenderedScene s = Render(objects, LmoIntrinsics(), 0, true, rng);
  // The uncalibrated ranking: the calibrated default ranks by the share of the frame's votes,
  // which favours the most-voted copy; it returns one copy here, and with min_probability 0
  // still misses copy 0 (docs/ppf.md, known weaknesses: piles of identical objects).
  const auto dets = PpfDetector(model, RenderedSceneOptions()).Detect(s.frame);
  std::vector<bool> found(k, false);
  for (const Detection& d : dets)
    for (int i = 0; i < k; ++i)
      if (Add(duck.vertices, d.camera_from_object, objects[i].camera_from_object) < 0.1 * model->diameter()) found[i] = true;
  for (int i = 0; i < k; ++i) EXPECT_TRUE(found[i]) << "copy " << i << " of " << dets.size() << " detections";
}

TEST(PpfDetector, SupportPlaneIsRemovedAndTheObjectOnItFound) {
  if (!LmoAvailable()) GTEST_SKIP() << "LM-O models not found";
  const Mesh duck = LoadLmo(9);
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(duck));
  Rng rng(21);
  SceneObject o;
  o.surface = DenseSurface(duck, 0.0015, rng);
  o.camera_from_object = MakePose(RandomRotation(rng), Vec3d(0.02, -0.01, 0.8));
  o.id = 1;
  // A slanted plane right behind the duck fills the rest of the frame: the support.
  const RenderedScene s = Render({o}, LmoIntrinsics(), 0.86, true, rng);
  PpfOptions with_plane;
  with_plane.remove_support_plane = false;
  PpfStats kept, removed;
  PpfDetector(model, with_plane).Detect(s.frame, &kept);
  const auto dets = PpfDetector(model).Detect(s.frame, &removed);
  EXPECT_LT(removed.scene_points, kept.scene_points / 3) << "the plane was not removed";
  ASSERT_FALSE(dets.empty());
  EXPECT_LT(Add(duck.vertices, dets[0].camera_from_object, o.camera_from_object), 0.1 * model->diameter());
}

// A flat plate's face fits any larger flat surface; only the outline tells a plate in front of a
// wall from a plate-shaped patch of the wall: around the patch the wall goes on at the same depth.
// Four boxes of one height on a table: their tops form a plane spanning several diameters. Only
// the table is a support (nothing lies behind it); the plane of the tops has the boxes' sides
// behind it and must stay, or the boxes lose their tops.
TEST(PpfDetector, APlaneThroughObjectTopsIsNoSupport) {
  const Mesh box = BoxMesh(Vec3f(0.06f, 0.05f, 0.04f));
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(box));
  Rng rng(17);
  // The renderer's table: z = 0.9 + 0.3 y (camera frame); its normal towards the camera.
  const Vec3d up = Vec3d(0, 0.3, -1).normalized();
  std::vector<SceneObject> boxes;
  const Vec2d at[4] = {{-0.16, -0.08}, {0.14, -0.06}, {-0.12, 0.1}, {0.15, 0.09}};
  for (int i = 0; i < 4; ++i) {
    const double y = at[i].y();
    const Vec3d on_table(at[i].x(), y, 0.9 + 0.3 * y);
    Mat3d r;  // box z along the table's normal, turned about it
    r.col(2) = -up;
    r.col(0) = Vec3d::UnitX().cross(up).normalized();
    r.col(1) = r.col(2).cross(r.col(0));
    SceneObject o;
    o.surface = DenseSurface(box, 0.0015, rng);
    o.camera_from_object = MakePose(r * AxisAngle(Vec3d::UnitZ(), 0.4 * i), on_table + 0.02 * up);
    o.id = 1 + i;
    boxes.push_back(o);
  }
  const RenderedScene s = Render(boxes, LmoIntrinsics(), 0.9, true, rng);
  std::vector<Pose> sym;
  for (int a = 0; a < 3; ++a) sym.push_back(MakePose(AxisAngle(Vec3d::Unit(a), M_PI), Vec3d::Zero()));
  PpfOptions table_only, defaults, any_plane;
  table_only.support_planes = 1;
  any_plane.plane_max_behind = 1e9;  // the test before: planes behind which lie objects are removed too
  PpfStats one, now, before;
  PpfDetector(model, table_only, sym).Detect(s.frame, &one);
  const auto dets = PpfDetector(model, defaults, sym).Detect(s.frame, &now);
  PpfDetector(model, any_plane, sym).Detect(s.frame, &before);
  EXPECT_EQ(now.scene_points, one.scene_points) << "only the table is removed";
  EXPECT_LT(before.scene_points, now.scene_points * 0.9) << "the scene has no plane through the tops to keep";
  ASSERT_FALSE(dets.empty());
  double best = 1e9;
  for (const auto& b : boxes) best = std::min(best, AddS(box.vertices, dets[0].camera_from_object, b.camera_from_object));
  EXPECT_LT(best, 0.1 * model->diameter());
}

TEST(PpfDetector, OutlineRejectsPatchesOfALargerSurface) {
  const Mesh plate = BoxMesh(Vec3f(0.12f, 0.08f, 0.02f));
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(plate));
  Rng rng(8);
  SceneObject wall, real;
  wall.surface = DenseSurface(BoxMesh(Vec3f(0.8f, 0.6f, 0.02f)), 0.002, rng);
  wall.camera_from_object = MakePose(AxisAngle(Vec3d::UnitY(), 0.2), Vec3d(0, 0, 1.0));
  wall.id = 1;
  real.surface = DenseSurface(plate, 0.0015, rng);
  real.camera_from_object = MakePose(AxisAngle(Vec3d(1, 1, 0).normalized(), 0.5), Vec3d(0.1, 0.05, 0.8));
  real.id = 2;
  const RenderedScene s = Render({wall, real}, LmoIntrinsics(), 0, true, rng);
  const std::vector<Pose> symmetries{MakePose(AxisAngle(Vec3d::UnitX(), M_PI), Vec3d::Zero()),
                                     MakePose(AxisAngle(Vec3d::UnitY(), M_PI), Vec3d::Zero()),
                                     MakePose(AxisAngle(Vec3d::UnitZ(), M_PI), Vec3d::Zero())};
  auto on_wall = [&](const Detection& d) {
    return (d.camera_from_object.translation() - real.camera_from_object.translation()).norm() > 0.1;
  };
  PpfOptions options;
  options.calibration.clear();           // the verification score's outline term is under test
  options.min_score = 0.6;
  options.remove_support_plane = false;  // the wall stays in the scene
  options.reference_stride = 10;         // (fewer reference points: a faster test)
  auto best_patch = [&](const std::vector<Detection>& list, int* accepted) {
    double best = -1;
    *accepted = 0;
    for (const auto& d : list)
      if (on_wall(d)) best = std::max(best, d.score), *accepted += d.score >= options.min_score;
    return best;
  };
  const auto dets = PpfDetector(model, options, symmetries).Detect(s.frame);
  ASSERT_FALSE(dets.empty());
  EXPECT_FALSE(on_wall(dets[0])) << "best detection at z " << dets[0].camera_from_object.translation().z()
                                 << ", outline " << dets[0].outline;
  EXPECT_LT(AddS(plate.vertices, dets[0].camera_from_object, real.camera_from_object), 0.1 * model->diameter());
  EXPECT_LT(dets[0].outline, 0.3);
  int accepted = 0, accepted_without = 0;
  const double with_term = best_patch(dets, &accepted);
  // The oracle: without the outline term the wall patches score higher and more are accepted.
  options.boundary_weight = 0;
  const double without_term = best_patch(PpfDetector(model, options, symmetries).Detect(s.frame), &accepted_without);
  std::printf("wall patches: best score %.3f (%d accepted), without the outline term %.3f (%d accepted)\n",
              with_term, accepted, without_term, accepted_without);
  EXPECT_GT(without_term, 0.9) << "the scene does not test the outline term";
  EXPECT_LT(with_term, without_term - 0.2);
  EXPECT_LT(accepted, accepted_without);
}

// Plank paper 4.1: with `segment`, only the top Euclidean cluster (nearest to the camera, or
// highest along `up_axis`) is matched, so of two separate ducks only the top one is returned.
TEST(PpfDetector, SegmentMatchesOnlyTheTopCluster) {
  if (!LmoAvailable()) GTEST_SKIP() << "LM-O models not found";
  const Mesh duck = LoadLmo(9);
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(duck));
  Rng rng(31);
  const PointCloud surface = DenseSurface(duck, 0.0015, rng);
  std::vector<SceneObject> objects(2);
  objects[0].camera_from_object = MakePose(RandomRotation(rng), Vec3d(-0.1, 0.0, 0.75));  // near
  objects[1].camera_from_object = MakePose(RandomRotation(rng), Vec3d(0.1, 0.05, 0.95));  // far
  for (int i = 0; i < 2; ++i) objects[i].surface = surface, objects[i].id = i + 1;
  const RenderedScene s = Render(objects, LmoIntrinsics(), 0, true, rng);
  auto found = [&](const std::vector<Detection>& dets, int i) {
    for (const Detection& d : dets)
      if (Add(duck.vertices, d.camera_from_object, objects[i].camera_from_object) < 0.1 * model->diameter()) return true;
    return false;
  };
  const auto all = PpfDetector(model).Detect(s.frame);
  EXPECT_TRUE(found(all, 0) && found(all, 1)) << "without segmentation both ducks are found";
  PpfOptions options;
  options.segment = true;
  PpfStats stats;
  const auto top = PpfDetector(model, options).Detect(s.frame, &stats);
  EXPECT_TRUE(found(top, 0)) << "the near duck is the top cluster";
  for (const Detection& d : top) EXPECT_LT(d.camera_from_object.translation().z(), 0.85) << "a detection off the top cluster";
  // Highest along an up axis pointing away from the camera (+z): the far duck instead.
  options.up_axis = {0, 0, 1};
  const auto deepest = PpfDetector(model, options).Detect(s.frame);
  EXPECT_TRUE(found(deepest, 1));
  for (const Detection& d : deepest) EXPECT_GT(d.camera_from_object.translation().z(), 0.85);
}

// segment_max_tilt: with up known (the frame's, from the camera's pose), a bin wall nearer the
// camera (a thin plate, its face 75 degrees from up) is not the top region; the board below is.
// Without up, or with the test off, the wall is the top region and the board is not searched.
TEST(PpfDetector, SegmentSkipsRegionsSteeperThanTheTiltFromUp) {
  const Mesh board = BoxMesh(Vec3f(0.3f, 0.08f, 0.02f));
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(board));
  Rng rng(33);
  std::vector<SceneObject> objects(2);
  objects[0].surface = DenseSurface(BoxMesh(Vec3f(0.3f, 0.15f, 0.003f)), 0.0015, rng);  // the wall
  objects[0].camera_from_object = MakePose(AxisAngle(Vec3d::UnitX(), 75.0 * M_PI / 180.0), Vec3d(-0.05, -0.12, 0.78));
  objects[1].surface = DenseSurface(board, 0.0015, rng);
  objects[1].camera_from_object = MakePose(AxisAngle(Vec3d(1, 1, 0), 0.4), Vec3d(0.02, 0.08, 0.95));  // 23 degrees
  objects[0].id = 1, objects[1].id = 2;
  RenderedScene s = Render(objects, LmoIntrinsics(), 0, true, rng);
  std::vector<Pose> sym;
  for (int a = 0; a < 3; ++a) sym.push_back(MakePose(AxisAngle(Vec3d::Unit(a), M_PI), Vec3d::Zero()));
  PpfOptions options;
  options.segment = true;
  options.segment_tolerance = 0.025;  // the scene voxel is 5 % of the 0.31 m diameter
  options.segment_max_tilt = 65.0 * M_PI / 180.0;
  const auto board_found = [&](const PpfOptions& o) {
    for (const Detection& d : PpfDetector(model, o, sym).Detect(s.frame))
      if (AddS(model->cloud().points, d.camera_from_object, objects[1].camera_from_object) < 0.05 * model->diameter())
        return true;
    return false;
  };
  EXPECT_FALSE(board_found(options)) << "without up, the wall is the top region";
  s.frame.up = Vec3d(0, 0, -2);  // the camera looks straight down (need not be unit)
  EXPECT_TRUE(board_found(options)) << "with up, the board below";
  PpfOptions off = options;
  off.segment_max_tilt = 0;
  EXPECT_FALSE(board_found(off)) << "with the test off, the wall again";
  s.frame.up = Vec3d(0, 0, std::nan(""));
  EXPECT_THROW(PpfDetector(model, options, sym).Detect(s.frame), Error);
}

// segment_regions: when the top cluster holds no duck (a box nearer the camera), the next
// cluster down is tried; with one region only, nothing is found.
TEST(PpfDetector, SegmentTriesTheNextRegionWhenTheTopOneGivesNothing) {
  if (!LmoAvailable()) GTEST_SKIP() << "LM-O models not found";
  const Mesh duck = LoadLmo(9);
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(duck));
  Rng rng(32);
  std::vector<SceneObject> objects(2);
  objects[0].surface = DenseSurface(test_support::BoxMesh(Vec3f(0.06f, 0.05f, 0.02f)), 0.0015, rng);  // a box, near
  objects[0].camera_from_object = MakePose(RandomRotation(rng), Vec3d(-0.1, 0.0, 0.72));
  objects[1].surface = DenseSurface(duck, 0.0015, rng);  // the duck, far
  objects[1].camera_from_object = MakePose(RandomRotation(rng), Vec3d(0.1, 0.05, 0.95));
  objects[0].id = 1, objects[1].id = 2;
  const RenderedScene s = Render(objects, LmoIntrinsics(), 0, true, rng);
  PpfOptions options;
  options.segment = true;
  options.min_score = 0.8;  // the duck fitted onto the box's faces scores 0.58-0.65: nothing there
  const auto top = PpfDetector(model, options).Detect(s.frame);
  EXPECT_TRUE(top.empty()) << "one region: the box's, and the duck behind it is not searched";
  options.segment_regions = 3;
  PpfStats stats;
  const auto next = PpfDetector(model, options).Detect(s.frame, &stats);
  ASSERT_FALSE(next.empty());
  EXPECT_LT(Add(duck.vertices, next[0].camera_from_object, objects[1].camera_from_object), 0.1 * model->diameter());
  EXPECT_GT(stats.preprocess, 0);
}

TEST(PpfDetector, SceneWithoutTheObjectGivesNoAcceptedEstimate) {
  if (!LmoAvailable()) GTEST_SKIP() << "LM-O models not found";
  auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(LoadLmo(8)));  // driller
  Rng rng(4);
  std::vector<SceneObject> objects;
  int id = 1;
  for (int obj : {1, 5, 9}) {  // ape, can, duck; no driller
    SceneObject o;
    o.surface = DenseSurface(LoadLmo(obj), 0.0015, rng);
    o.camera_from_object = MakePose(RandomRotation(rng), Vec3d(-0.12 + 0.12 * (id - 1), 0.0, 0.85));
    o.id = id++;
    objects.push_back(o);
  }
  const RenderedScene s = Render(objects, LmoIntrinsics(), 0, true, rng);
  PpfOptions o;
  const auto dets = PpfDetector(model, o).Detect(s.frame);
  for (const auto& d : dets) EXPECT_LT(d.score, o.min_score);
  EXPECT_TRUE(dets.empty()) << dets.size() << " detections, best score " << dets[0].score;
}

}  // namespace
}  // namespace pickpose

namespace pickpose {
namespace {

struct FieldCounter {
  int n = 0;
  template <class T> void operator()(const char*, T&, const char*, const char*) { ++n; }
};

TEST(PpfOptions, DefaultsAreValidAndChecksExplain) {
  EXPECT_EQ(PpfOptions{}.Check(), "");
  EXPECT_EQ(PpfModelOptions{}.Check(), "");
  PpfOptions o;
  o.up_axis = {0, 0};
  EXPECT_NE(o.Check().find("up_axis"), std::string::npos);
  o = PpfOptions{};
  o.plane_distance = -1;
  EXPECT_NE(o.Check().find("plane_distance"), std::string::npos);
  o = PpfOptions{};
  o.verify_distance = 2;
  EXPECT_NE(o.Check().find("verify_distance"), std::string::npos);
  PpfModelOptions m;
  m.alpha_bins = 40;  // the duplicate-vote flags hold 32 bits
  EXPECT_NE(m.Check().find("alpha_bins"), std::string::npos);
  // Every field is visited once (config files and `pickpose config --print` rely on it).
  FieldCounter c;
  o.Visit(c);
  EXPECT_EQ(c.n, 47);
  o = PpfOptions{};
  o.vote_weight = -0.1;
  EXPECT_NE(o.Check().find("vote_weight"), std::string::npos);
  o = PpfOptions{};
  o.segment_normal_angle = -1;
  EXPECT_NE(o.Check().find("segment_normal_angle"), std::string::npos);
  o.segment_normal_angle = 0;
  o.segment_max_tilt = 4;
  EXPECT_NE(o.Check().find("segment_max_tilt"), std::string::npos);
  o = PpfOptions{};
  o.segment_regions = 0;
  EXPECT_NE(o.Check().find("segment_regions"), std::string::npos);
  o = PpfOptions{};
  o.refine_max_drop = 3;
  EXPECT_NE(o.Check().find("refine_max_drop"), std::string::npos);
}

}  // namespace
}  // namespace pickpose
