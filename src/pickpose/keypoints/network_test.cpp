// Tests of network.h, training_data.h and detector.h: a tiny network's loss drops in a few
// steps on a synthetic set, save/load round trip, corrupt / truncated weights refused with clear
// errors, another mesh refused, checkpoints resume, Eq. 1 targets, the detector's contract.
#include "pickpose/keypoints/network.h"

#include <gtest/gtest.h>

#include <cmath>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <unistd.h>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/test_support.h"
#include "pickpose/io/test_support.h"
#include "pickpose/keypoints/crop.h"
#include "pickpose/keypoints/detector.h"
#include "pickpose/keypoints/training_data.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;

// The process's scratch folder, removed when the test process ends.
struct ScratchDir {
  fs::path path = fs::temp_directory_path() / ("pickpose_kpnet_" + std::to_string(::getpid()));
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

std::string TempPath(const std::string& name) {
  static const ScratchDir scratch;
  fs::create_directories(scratch.path);
  return (scratch.path / name).string();
}

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
void WriteFileBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

KeypointSet FourKeypoints(const std::string& sha = std::string(64, 'a')) {
  KeypointSet s;
  s.points = {Vec3f(0.01f, 0, 0), Vec3f(0, 0.01f, 0), Vec3f(0, 0, 0.01f), Vec3f(0, 0, 0)};
  s.mesh_sha256 = sha;
  return s;
}

KeypointNetOptions Tiny() {
  KeypointNetOptions o;
  o.keypoints = 4;
  o.width = 4;
  o.residual_blocks = 1;
  o.crop_size = 32;
  return o;
}

// A synthetic set: a bright disc on a noisy dark background at a random place and size; its
// keypoints are its centre and three points at fixed offsets (two of them outside the disc).
KeypointTrainingData DiscData(int count) {
  KeypointTrainingData d;
  d.count = count;
  d.size = 32;
  d.make = [](std::uint64_t stream, int index, KeypointSample& s) {
    Rng rng = Rng::ForItem(77, static_cast<std::uint64_t>(index));  // the same 'frames' every epoch
    const double cx = rng.Uniform(10, 22), cy = rng.Uniform(10, 22), r = rng.Uniform(4, 8);
    ImageU8 rgb(32, 32, 3), labels(32, 32, 1, 0);
    for (int v = 0; v < 32; ++v)
      for (int u = 0; u < 32; ++u) {
        const bool in = (u - cx) * (u - cx) + (v - cy) * (v - cy) < r * r;
        labels.At(u, v) = in ? 1 : 0;
        for (int c = 0; c < 3; ++c)
          rgb.At(u, v, c) = static_cast<std::uint8_t>(in ? 200 + (c == 0 ? 40 : 0) : 20 + rng.Below(40));
      }
    const std::vector<std::vector<Vec2d>> kp = {
        {Vec2d(cx, cy), Vec2d(cx + 1.5 * r, cy), Vec2d(cx, cy - 1.5 * r), Vec2d(cx - 0.5 * r, cy + 0.5 * r)}};
    CropWindow w;
    w.width = w.height = 32;
    s.image = SampleWindow(rgb, w);
    KeypointDataOptions o;
    o.noise_max = 0.01;
    o.blur_probability = 0;
    AugmentColour(s.image, 32, 32, o, stream);
    WindowTargets(labels, kp, HalfWindow(w), s.mask, s.vectors);
  };
  return d;
}

TEST(KeypointNetwork, TinyNetworkLossDropsInAFewSteps) {
  KeypointNetwork net(Tiny(), FourKeypoints(), 6, 1);
  const KeypointTrainingData data = DiscData(96);
  const std::vector<double> before = net.EvaluateLoss(data, 1u << 30, 48);
  KeypointTrainOptions t;
  t.epochs = 6;
  t.batch = 8;
  t.learning_rate = 3e-3;
  const auto history = net.Train(data, t);
  const std::vector<double> after = net.EvaluateLoss(data, 1u << 30, 48);
  ASSERT_EQ(history.size(), 6u);
  std::printf("loss (eval) %.4f -> %.4f (mask %.4f -> %.4f, vectors %.4f -> %.4f); train epoch 1 %.4f, epoch 6 %.4f\n",
              before[0], after[0], before[1], after[1], before[2], after[2], history.front().loss, history.back().loss);
  EXPECT_LT(history.back().loss, 0.7 * history.front().loss);
  EXPECT_LT(after[0], 0.7 * before[0]);
  EXPECT_LT(after[1], before[1]);
  EXPECT_LT(after[2], before[2]);
}

TEST(KeypointNetwork, SaveLoadRoundTripGivesTheSamePrediction) {
  KeypointNetwork net(Tiny(), FourKeypoints(), 6, 3);
  net.set_metadata(R"({"command":"test"})");
  const std::string path = TempPath("round.pkw");
  net.Save(path);
  const KeypointNetwork back = KeypointNetwork::Load(path);
  EXPECT_EQ(back.obj_id(), 6);
  EXPECT_EQ(back.options().width, 4);
  EXPECT_EQ(back.options().crop_size, 32);
  EXPECT_EQ(back.keypoints().mesh_sha256, std::string(64, 'a'));
  ASSERT_EQ(back.keypoints().points.size(), 4u);
  EXPECT_EQ(back.keypoints().points[1], Vec3f(0, 0.01f, 0));
  EXPECT_EQ(back.metadata(), R"({"command":"test"})");
  KeypointSample s;
  DiscData(1).make(5, 0, s);
  const KeypointNetOutput a = net.Predict(s.image, 32, 32), b = back.Predict(s.image, 32, 32);
  EXPECT_EQ(a.field.data, b.field.data);
  EXPECT_EQ(a.foreground.data, b.foreground.data);
  EXPECT_EQ(a.field.width, 16);
  EXPECT_EQ(a.field.keypoints, 4);
  // Any multiple of 8 runs (the coarse pass: 160 x 120).
  const KeypointNetOutput c = net.Predict(std::vector<float>(3 * 40 * 24, 0.5f), 40, 24);
  EXPECT_EQ(c.foreground.width, 20);
  EXPECT_EQ(c.foreground.height, 12);
  EXPECT_THROW(net.Predict(std::vector<float>(3 * 30 * 30), 30, 30), Error);
  EXPECT_GT(net.MultiplyAdds(32, 32), 0);
}

TEST(KeypointNetwork, InitialiseFromCopiesTheWeightsAndKeepsItsOwnObject) {
  KeypointNetwork trained(Tiny(), FourKeypoints(), 6, 3);
  KeypointTrainOptions t;
  t.epochs = 1;
  t.batch = 8;
  (void)trained.Train(DiscData(16), t);  // moves the batch-norm statistics off their start
  KeypointSet other = FourKeypoints(std::string(64, 'b'));
  other.points[0] = Vec3f(0.02f, 0, 0);
  KeypointNetwork fresh(Tiny(), other, 8, 4);
  KeypointSample s;
  DiscData(1).make(5, 0, s);
  EXPECT_NE(fresh.Predict(s.image, 32, 32).field.data, trained.Predict(s.image, 32, 32).field.data);
  fresh.InitialiseFrom(trained, "test");
  EXPECT_EQ(fresh.Predict(s.image, 32, 32).field.data, trained.Predict(s.image, 32, 32).field.data);
  EXPECT_EQ(fresh.Predict(s.image, 32, 32).foreground.data, trained.Predict(s.image, 32, 32).foreground.data);
  EXPECT_EQ(fresh.obj_id(), 8);
  EXPECT_EQ(fresh.keypoints().mesh_sha256, std::string(64, 'b'));
  EXPECT_EQ(fresh.keypoints().points[0], Vec3f(0.02f, 0, 0));
  KeypointNetOptions wider = Tiny();
  wider.width = 8;
  KeypointNetwork mismatched(wider, FourKeypoints(), 6, 1);
  try {
    mismatched.InitialiseFrom(trained, "init.pkw");
    ADD_FAILURE() << "a network of another width was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("init.pkw"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("width 4"), std::string::npos) << e.what();
  }
}

std::string LoadError(const std::string& path) {
  try {
    (void)KeypointNetwork::Load(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(KeypointNetwork, CorruptOrTruncatedWeightsAreRefused) {
  KeypointNetwork net(Tiny(), FourKeypoints(), 6, 1);
  const std::string path = TempPath("good.pkw");
  net.Save(path);
  const std::string bytes = ReadFileBytes(path);
  const std::string bad = TempPath("bad.pkw");
  // Truncated anywhere: the header, inside a block, before the checksum.
  for (std::size_t cut : {std::size_t{0}, std::size_t{5}, std::size_t{14}, bytes.size() / 2, bytes.size() - 3}) {
    WriteFileBytes(bad, bytes.substr(0, cut));
    const std::string e = LoadError(bad);
    EXPECT_NE(e.find(bad), std::string::npos) << e;
    EXPECT_TRUE(e.find("truncated") != std::string::npos || e.find("not a pickpose") != std::string::npos) << cut << ": " << e;
  }
  // One flipped byte in the parameters: the checksum.
  std::string flipped = bytes;
  flipped[bytes.size() - 100] ^= 0x5a;
  WriteFileBytes(bad, flipped);
  EXPECT_NE(LoadError(bad).find("checksum mismatch"), std::string::npos) << LoadError(bad);
  // Bad magic, another version, trailing bytes, no file.
  std::string magic = bytes;
  magic[0] = 'X';
  WriteFileBytes(bad, magic);
  EXPECT_NE(LoadError(bad).find("bad magic"), std::string::npos);
  std::string version = bytes;
  version[8] = 9;
  WriteFileBytes(bad, version);
  EXPECT_NE(LoadError(bad).find("version 9"), std::string::npos) << LoadError(bad);
  WriteFileBytes(bad, bytes + "xx");
  EXPECT_NE(LoadError(bad).find("unexpected bytes"), std::string::npos) << LoadError(bad);
  EXPECT_NE(LoadError(TempPath("absent.pkw")).find("cannot open"), std::string::npos);
  // The patch autoencoder's magic differs: a wrong kind of file is named as such.
  WriteFileBytes(bad, std::string("PICKPAE\0", 8) + bytes.substr(8));
  EXPECT_NE(LoadError(bad).find("not a pickpose keypoint network"), std::string::npos) << LoadError(bad);
}

TEST(KeypointNetwork, AnotherMeshIsRefusedNamingBothHashes) {
  KeypointNetwork net(Tiny(), FourKeypoints(std::string(64, 'b')), 6, 1);
  const std::string path = TempPath("mesh.pkw");
  net.Save(path);
  const KeypointNetwork back = KeypointNetwork::Load(path);
  EXPECT_NO_THROW(back.RequireMesh(std::string(64, 'b'), "obj_000006.ply"));
  try {
    back.RequireMesh(std::string(64, 'c'), "obj_000008.ply");
    FAIL() << "another mesh accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("obj_000008.ply"), std::string::npos) << m;
    EXPECT_NE(m.find(std::string(64, 'b')), std::string::npos) << m;
    EXPECT_NE(m.find(std::string(64, 'c')), std::string::npos) << m;
  }
  EXPECT_THROW(KeypointNetwork(Tiny(), FourKeypoints("not-a-hash"), 6), Error);
  KeypointNetOptions nine = Tiny();
  nine.keypoints = 9;
  EXPECT_THROW(KeypointNetwork(nine, FourKeypoints(), 6), Error);  // 4 points for 9 channels
}

TEST(KeypointNetwork, CheckpointResumesWhereItStopped) {
  const KeypointTrainingData data = DiscData(32);
  KeypointTrainOptions t;
  t.epochs = 2;
  t.batch = 8;
  t.checkpoint = TempPath("run.ckpt");
  KeypointNetwork a(Tiny(), FourKeypoints(), 6, 1);
  const auto first = a.Train(data, t);
  t.epochs = 3;
  KeypointNetwork b(Tiny(), FourKeypoints(), 6, 1);
  const auto resumed = b.Train(data, t, t.checkpoint);
  ASSERT_EQ(resumed.size(), 3u);
  EXPECT_DOUBLE_EQ(resumed[0].loss, first[0].loss);
  EXPECT_DOUBLE_EQ(resumed[1].loss, first[1].loss);
  // A checkpoint of another network is refused.
  KeypointNetOptions other = Tiny();
  other.width = 6;
  KeypointNetwork c(other, FourKeypoints(), 6, 1);
  EXPECT_THROW(c.Train(data, t, t.checkpoint), Error);
  KeypointNetwork d(Tiny(), FourKeypoints(std::string(64, 'e')), 6, 1);
  EXPECT_THROW(d.Train(data, t, t.checkpoint), Error);
}

TEST(KeypointTargets, WindowTargetsAreEquationOne) {
  // At scale 1 and no shift the targets equal the exact field of voting.h at the grid's pixels.
  ImageU8 labels(64, 64, 1, 0);
  for (int v = 20; v < 40; ++v)
    for (int u = 10; u < 50; ++u) labels.At(u, v) = 1;
  const std::vector<std::vector<Vec2d>> kp = {{Vec2d(30.25, 10), Vec2d(70, 30), Vec2d(5, 5), Vec2d(31, 31)}};
  CropWindow w;
  w.width = w.height = 64;
  std::vector<std::uint8_t> mask;
  std::vector<float> vectors;
  WindowTargets(labels, kp, w, mask, vectors);
  const VectorField exact = ExactVectorField(labels, kp[0]);
  const std::size_t n = 64 * 64;
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u)
      for (int k = 0; k < 4; ++k) {
        const std::size_t o = static_cast<std::size_t>(v) * 64 + u;
        EXPECT_EQ(mask[o], labels.At(u, v) ? 1 : 0);
        EXPECT_NEAR(vectors[2 * k * n + o], exact.At(u, v, k).x(), 1e-6);
        EXPECT_NEAR(vectors[(2 * k + 1) * n + o], exact.At(u, v, k).y(), 1e-6);
      }
}

TEST(KeypointDetector, SilhouetteInAWindowIsTheFramesSilhouetteCut) {
  // A crop whose principal point lies far outside it (cx' = -75): the same pixels as the frame's.
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const Mesh box = test_support::BoxMesh(Vec3f(0.04f, 0.03f, 0.02f));
  Pose pose = Pose::Identity();
  pose.linear() = Eigen::AngleAxisd(0.5, Vec3d(1, 2, 0.5).normalized()).toRotationMatrix();
  pose.translation() = Vec3d(0.15, 0.02, 0.7);
  const ImageU8 full = RenderSilhouette(box, pose, k);
  CropWindow w;
  w.x0 = 400;
  w.y0 = 200;
  w.width = w.height = 64;
  const Intrinsics ki = CropIntrinsics(k, w);
  ASSERT_FALSE(ki.Valid());  // a camera with this principal point would be refused
  const ImageU8 cut = RenderSilhouetteInWindow(box, pose, ki);
  int differ = 0, set = 0;
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u) {
      differ += (cut.At(u, v) != 0) != (full.At(u + 400, v + 200) != 0);
      set += cut.At(u, v) != 0;
    }
  EXPECT_GT(set, 500);
  EXPECT_LE(differ, 2);  // float rounding at edges only
}

TEST(KeypointDetector, VotesInACropGiveTheFramePose) {
  // The exact field of Eq. 1 in a crop's output grid (scale 0.8, principal point outside):
  // votes mapped to the frame, PnP with the camera's intrinsics -> the true pose.
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  const Mesh box = test_support::BoxMesh(Vec3f(0.05f, 0.04f, 0.03f));
  const std::vector<Vec3f> pts = {Vec3f(0.05f, 0.04f, 0.03f), Vec3f(-0.05f, 0.04f, -0.03f), Vec3f(0.05f, -0.04f, -0.03f),
                                  Vec3f(-0.05f, -0.04f, 0.03f), Vec3f(0.05f, 0.04f, -0.03f), Vec3f(0, 0, 0)};
  Pose pose = Pose::Identity();
  pose.linear() = Eigen::AngleAxisd(0.7, Vec3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  pose.translation() = Vec3d(0.12, -0.05, 0.8);
  const CropWindow crop = SquareWindowAround({380, 130, 130, 130}, 1.2, 128);
  const CropWindow grid = HalfWindow(crop);
  const Intrinsics kg = CropIntrinsics(k, grid);
  const ImageU8 mask = RenderSilhouetteInWindow(box, pose, kg);
  std::vector<Vec2d> px;
  for (const Vec3f& p : pts) px.push_back(kg.Project(pose * p.cast<double>()));
  const std::vector<KeypointVote> votes = VoteKeypoints(mask, ExactVectorField(mask, px));
  const std::vector<KeypointVote> frame = VotesInFrame(votes, grid);
  for (std::size_t i = 0; i < pts.size(); ++i)
    EXPECT_NEAR((frame[i].mean - k.Project(pose * pts[i].cast<double>())).norm(), 0, 1e-3) << i;
  const Pose est = SolveUncertaintyPnp(pts, frame, k).camera_from_object;
  EXPECT_LT(Eigen::AngleAxisd(est.linear().transpose() * pose.linear()).angle(), 1e-4);
  EXPECT_LT((est.translation() - pose.translation()).norm(), 1e-4);
}

TEST(KeypointDetector, RunsOnAFrameAndKeepsTheScoreInTheUnitInterval) {
  KeypointNetOptions o = Tiny();
  o.crop_size = 64;
  KeypointNetwork net(o, FourKeypoints(), 6, 1);
  Intrinsics k = test_support::LmoKinectIntrinsics();
  ImageU8 rgb(640, 480, 3, 90);
  const Mesh box = test_support::BoxMesh(Vec3f(0.03f, 0.03f, 0.03f));
  KeypointDetectorOptions d;
  d.foreground_threshold = 0.01;  // an untrained network: let it find something
  d.min_crop_pixels = 2;
  const KeypointDetection r = DetectWithKeypoints(net, rgb, k, box, d);
  EXPECT_GE(r.score, 0);
  EXPECT_LE(r.score, 1);
  EXPECT_EQ(r.coarse_window.width, 160);
  EXPECT_EQ(r.coarse_window.height, 120);
  if (r.found) {
    EXPECT_EQ(r.crop_intrinsics.width, 32);
  }
  EXPECT_THROW(DetectWithKeypoints(net, ImageU8(320, 240, 3), k, box, d), Error);
  if (!r.found) GTEST_SKIP() << "the untrained network found nothing: the calibrated score is not exercised";
  EXPECT_EQ(r.score, r.raw_score);  // uncalibrated weights: the raw score
  // Calibrated weights: score = sigmoid(w . KeypointScoreFeatures), here sigmoid(2 overlap - 1).
  net.set_metadata(R"({"score_calibration": {"coefficients": [-1, 2, 0, 0, 0]}})");
  ASSERT_EQ(net.score_calibration().size(), 5u);
  const KeypointDetection c = DetectWithKeypoints(net, rgb, k, box, d);
  ASSERT_TRUE(c.found);
  EXPECT_EQ(c.raw_score, r.raw_score);
  EXPECT_NEAR(c.score, 1 / (1 + std::exp(1 - 2 * c.mask_check.overlap)), 1e-12);
}

TEST(KeypointNetwork, ScoreCalibrationTravelsWithTheWeightsAndBadOnesAreRefused) {
  KeypointNetwork net(Tiny(), FourKeypoints(), 6, 1);
  EXPECT_TRUE(net.score_calibration().empty());
  net.set_metadata(R"({"command": "x", "score_calibration": {"coefficients": [-3, 1, 2, 3, 0.5], "ece": 0.01}})");
  const std::string path = TempPath("calibrated.pkw");
  net.Save(path);
  const KeypointNetwork back = KeypointNetwork::Load(path);
  EXPECT_EQ(back.score_calibration(), (std::vector<double>{-3, 1, 2, 3, 0.5}));
  for (const char* bad : {R"({"score_calibration": {"coefficients": [1, 2]}})", R"({"score_calibration": {"ece": 1}})",
                          R"({"score_calibration": {"coefficients": [1, 2, "a", 4, 5]}})"}) {
    try {
      net.set_metadata(bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("score_calibration"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(net.score_calibration().size(), 5u);  // a refused metadata leaves the old one
}

}  // namespace
}  // namespace pickpose

namespace pickpose {
namespace {

// The shipped weights of the LM-O cat (data/weights/, docs/keypoints.md) load, belong to the
// LM-O mesh and run on a frame.
// The shipped weights (cat and driller) load, carry a score calibration, belong to the LM-O
// meshes and run on a frame.
class ShippedWeights : public ::testing::TestWithParam<int> {};

TEST_P(ShippedWeights, LoadCarryACalibrationAndRun) {
  const int id = GetParam();
  char name[64];
  std::snprintf(name, sizeof(name), "obj_%06d", id);
  const std::string weights = std::string(PICKPOSE_SOURCE_DIR) + "/data/weights/keypoints_" + name + ".pkw";
  const std::string mesh = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models/" + name + ".ply";
  ASSERT_TRUE(fs::exists(weights)) << weights << " is shipped (docs/keypoints.md)";
  const KeypointNetwork net = KeypointNetwork::Load(weights);
  EXPECT_EQ(net.obj_id(), id);
  EXPECT_EQ(net.keypoints().points.size(), 9u);
  EXPECT_EQ(net.score_calibration().size(), static_cast<std::size_t>(kKeypointScoreFeatures));
  if (!test_support::HasLmoModel(id)) GTEST_SKIP() << mesh << " absent (the weights loaded)";
  EXPECT_NO_THROW(net.RequireMesh(MeshFileSha256(mesh), mesh));
  ImageU8 rgb(640, 480, 3);
  Rng rng(5);
  for (auto& v : rgb.data) v = static_cast<std::uint8_t>(rng.Below(256));
  const KeypointDetection d = DetectWithKeypoints(net, rgb, test_support::LmoKinectIntrinsics(), test_support::BoxMesh(Vec3f(0.03f, 0.03f, 0.03f)));
  EXPECT_GE(d.score, 0);
  EXPECT_LE(d.score, 1);
}

INSTANTIATE_TEST_SUITE_P(CatAndDriller, ShippedWeights, ::testing::Values(6, 8));

}  // namespace
}  // namespace pickpose
