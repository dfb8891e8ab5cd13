// Tests of the LPI baseline (lpi.h): RANSAC recovers a known rigid motion from correspondences
// with outliers, whatever the thread count; on a rendered pile of two textured boards LPI (codes,
// RANSAC, ICP, the outline) finds the top board; invalid options are refused.
#include "pickpose/lpppf/lpi.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/geometry/zbuffer.h"
#include "pickpose/learn/patch.h"
#include "pickpose/lpppf/plank_detector.h"
#include "pickpose/lpppf/test_board.h"
#if defined(PICKPOSE_LPI_TEST_SIM)
#include "pickpose/sim/content.h"
#endif

namespace pickpose {
namespace {

Pose KnownPose() {
  Pose p = Pose::Identity();
  p.linear() = (Eigen::AngleAxisd(0.7, Vec3d(0.3, -0.5, 0.8).normalized())).toRotationMatrix();
  p.translation() = Vec3d(0.05, -0.02, 0.9);
  return p;
}

Vec3f RandomUnit(Rng& rng) {
  Vec3f v(static_cast<float>(rng.Normal()), static_cast<float>(rng.Normal()), static_cast<float>(rng.Normal()));
  return v.normalized();
}

// Model points in a 0.3 x 0.1 x 0.02 m box, the scene the same points at KnownPose with 0.5 mm
// noise; `good` scene points have their true match first, every scene point also 2 random ones,
// and `bad` further scene points only random ones.
struct Correspondences {
  std::vector<Vec3f> model_points, model_normals, scene_points, scene_normals;
  std::vector<PointMatch> matches;
};

Correspondences MakeCorrespondences(int good, int bad, std::uint64_t seed) {
  Correspondences c;
  Rng rng(seed);
  const Pose truth = KnownPose();
  const int n = good + bad;
  for (int i = 0; i < n; ++i) {
    const Vec3f m(static_cast<float>(rng.Uniform(-0.15, 0.15)), static_cast<float>(rng.Uniform(-0.05, 0.05)),
                  static_cast<float>(rng.Uniform(-0.01, 0.01)));
    const Vec3f mn = RandomUnit(rng);
    c.model_points.push_back(m);
    c.model_normals.push_back(mn);
    const Vec3f noise(static_cast<float>(rng.Normal(0, 0.0005)), static_cast<float>(rng.Normal(0, 0.0005)),
                      static_cast<float>(rng.Normal(0, 0.0005)));
    c.scene_points.push_back((truth * m.cast<double>()).cast<float>() + noise);
    c.scene_normals.push_back((truth.linear() * mn.cast<double>()).cast<float>());
  }
  for (int i = 0; i < n; ++i) {
    if (i < good) c.matches.push_back({i, i, 0.1f});
    for (int k = 0; k < 2; ++k) c.matches.push_back({i, static_cast<int>(rng.Below(static_cast<std::uint32_t>(n))), 0.3f});
  }
  return c;
}

double RotationErrorDeg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

TEST(Lpi, RansacRecoversAKnownPoseAmongOutliers) {
  // 40 true scene points among 160 (25 %), and 2 wrong candidates per point: 1 in 12 matches is right.
  const Correspondences c = MakeCorrespondences(40, 120, 7);
  LpiOptions o;
  o.poses = 1;
  for (double normal_angle : {0.0, 0.5}) {
  o.inlier_normal_angle = normal_angle;
  SCOPED_TRACE(normal_angle);
  const std::vector<RansacPose> serial =
      RansacRigidPoses(c.scene_points, c.scene_normals, c.model_points, c.model_normals, c.matches, 0.32, o, 1);
  ASSERT_EQ(serial.size(), 1u);
  const Pose& found = serial[0].camera_from_object;
  EXPECT_LT((found.translation() - KnownPose().translation()).norm(), 0.001);
  EXPECT_LT(RotationErrorDeg(found, KnownPose()), 0.3);
  // The inliers are the true points (a random candidate may land within 6.4 mm by chance).
  int true_inliers = 0;
  for (int s : serial[0].inliers) true_inliers += s < 40;
  EXPECT_EQ(true_inliers, 40);
  EXPECT_LE(serial[0].inliers.size(), 44u);
  // Per-sample random streams: the same result on 3 threads.
  const std::vector<RansacPose> parallel =
      RansacRigidPoses(c.scene_points, c.scene_normals, c.model_points, c.model_normals, c.matches, 0.32, o, 3);
  ASSERT_EQ(parallel.size(), 1u);
  EXPECT_TRUE(parallel[0].camera_from_object.isApprox(found, 0));
  EXPECT_EQ(parallel[0].inliers, serial[0].inliers);
  }
}

TEST(Lpi, RansacFindsNothingInRandomMatchesAndSeveralPosesInTwoCopies) {
  // No true match: no pose reaches 12 inliers (the gate that keeps noise out of the detector).
  const Correspondences c = MakeCorrespondences(0, 160, 8);
  LpiOptions o;
  o.min_inliers = 12;
  EXPECT_TRUE(RansacRigidPoses(c.scene_points, c.scene_normals, c.model_points, c.model_normals, c.matches, 0.32, o).empty());
  // A second pose comes from what the first left: two copies of the model, two poses.
  Correspondences two = MakeCorrespondences(40, 0, 9);
  const std::size_t n = two.model_points.size();
  Pose second = KnownPose();
  second.translation().x() += 0.4;
  for (std::size_t i = 0; i < n; ++i) {
    two.scene_points.push_back((second * two.model_points[i].cast<double>()).cast<float>());
    two.scene_normals.push_back((second.linear() * two.model_normals[i].cast<double>()).cast<float>());
    two.matches.push_back({static_cast<int>(n + i), static_cast<int>(i), 0.1f});
  }
  LpiOptions o2;
  o2.poses = 3;
  const std::vector<RansacPose> poses =
      RansacRigidPoses(two.scene_points, two.scene_normals, two.model_points, two.model_normals, two.matches, 0.32, o2);
  ASSERT_GE(poses.size(), 2u);
  const double x0 = poses[0].camera_from_object.translation().x(), x1 = poses[1].camera_from_object.translation().x();
  EXPECT_NEAR(std::min(x0, x1), KnownPose().translation().x(), 0.002);
  EXPECT_NEAR(std::max(x0, x1), second.translation().x(), 0.002);
  // Or both from one round: its best two samples with distinct poses.
  LpiOptions o3;
  o3.poses = 1;
  o3.candidates = 2;
  const std::vector<RansacPose> round =
      RansacRigidPoses(two.scene_points, two.scene_normals, two.model_points, two.model_normals, two.matches, 0.32, o3);
  ASSERT_EQ(round.size(), 2u);
  const double r0 = round[0].camera_from_object.translation().x(), r1 = round[1].camera_from_object.translation().x();
  EXPECT_NEAR(std::min(r0, r1), KnownPose().translation().x(), 0.002);
  EXPECT_NEAR(std::max(r0, r1), second.translation().x(), 0.002);
}

TEST(Lpi, OptionsCheckRefusesBadValues) {
  EXPECT_EQ(LpiOptions{}.Check(), "");
  const auto bad = [](auto change) {
    LpiOptions o;
    change(o);
    return o.Check();
  };
  EXPECT_NE(bad([](LpiOptions& o) { o.neighbours = 0; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.max_code_distance = 2.5; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.ratio = 0; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.ratio = 1.2; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.iterations = 0; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.inlier_distance = 0; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.inlier_normal_angle = -0.1; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.min_sample_distance = 1; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.min_inliers = 2; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.poses = 0; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.candidates = 0; }), "");
  EXPECT_NE(bad([](LpiOptions& o) { o.seed = -1; }), "");
  LpiOptions o;
  o.neighbours = 0;
  const Correspondences c = MakeCorrespondences(10, 0, 1);
  EXPECT_THROW(RansacRigidPoses(c.scene_points, {}, c.model_points, {}, c.matches, 0.32, o), Error);
  std::vector<PointMatch> out_of_range = {{0, 99, 0.f}};
  EXPECT_THROW(RansacRigidPoses(c.scene_points, {}, c.model_points, {}, out_of_range, 0.32, LpiOptions{}), Error);
  // The detector refuses them too, and an encoder of another code size.
  AutoencoderOptions ao;
  ao.width = 4;
  ao.code_dim = 8;
  auto encoder = std::make_shared<PatchAutoencoder>(ao, 1);
  PpfModelOptions mo;
  mo.tau_d = 0.05;
  auto model = std::make_shared<LpppfModel>(LpppfModel::Build(TexturedBoard(3), mo, *encoder, PatchOptions{}));
  EXPECT_THROW(LpiHypotheses(model, encoder, o), Error);
  AutoencoderOptions other = ao;
  other.code_dim = 4;
  EXPECT_THROW(LpiHypotheses(model, std::make_shared<PatchAutoencoder>(other, 1)), Error);
  PlankDetectorConfig config = DefaultPlankDetectorConfig();
  config.method = "lpx";
  EXPECT_THROW(PlankDetector(TexturedBoard(3), encoder, PatchOptions{}, config), Error);
}

#if defined(PICKPOSE_LPI_TEST_SIM)
Intrinsics Camera() {
  Intrinsics K;
  K.width = 640; K.height = 480; K.fx = K.fy = 570; K.cx = 319.5; K.cy = 239.5;
  return K;
}

// Boards lying face up (object +z towards the camera) under a camera looking down, on a floor.
Pose FaceUp(double turn, const Vec3d& t) {
  Pose p = Pose::Identity();
  p.linear() = (Eigen::AngleAxisd(M_PI, Vec3d::UnitX()) * Eigen::AngleAxisd(turn, Vec3d::UnitZ())).toRotationMatrix();
  p.translation() = t;
  return p;
}

// The RGB-D frame of the boards at their poses over a floor 1 m away: depth from the z-buffer,
// colour from each board's texture (the floor a random speckle).
RgbdFrame RenderPile(const std::vector<Mesh>& boards, const std::vector<Pose>& poses) {
  const Intrinsics K = Camera();
  RgbdFrame frame;
  frame.intrinsics = K;
  frame.depth = ImageF(K.width, K.height, 1, 1.0f);
  frame.color = ImageU8(K.width, K.height, 3, 128);
  std::vector<int> owner(static_cast<std::size_t>(K.width) * K.height, -1);
  for (std::size_t b = 0; b < boards.size(); ++b) {
    const ImageF d = RenderMeshDepth(boards[b], poses[b], K);
    for (std::size_t i = 0; i < d.data.size(); ++i)
      if (d.data[i] > 0 && d.data[i] < frame.depth.data[i]) {
        frame.depth.data[i] = d.data[i];
        owner[i] = static_cast<int>(b);
      }
  }
  // Each face's texture, by the face's normal (object frame).
  std::vector<ImageF> greys;
  for (const Mesh& m : boards) greys.push_back(GreyImage(m.texture));
  std::vector<std::vector<SurfaceLookup>> faces(boards.size());
  for (std::size_t b = 0; b < boards.size(); ++b)
    for (int axis = 0; axis < 3; ++axis)
      for (float sign : {1.0f, -1.0f})
        faces[b].push_back(TexturedMeshLookup(boards[b], greys[b], sign * Vec3f::Unit(axis), 0.001));
  Rng rng(5);
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * K.width + u;
      float g = owner[i] < 0 ? static_cast<float>(rng.Uniform(0.3, 0.7)) : 0.55f;
      if (owner[i] >= 0) {
        const Vec3d p = K.Backproject(u, v, frame.depth.data[i]);
        const Vec3f q = (poses[static_cast<std::size_t>(owner[i])].inverse() * p).cast<float>();
        for (const SurfaceLookup& face : faces[static_cast<std::size_t>(owner[i])])
          if (face(q, &g)) break;
      }
      for (int c = 0; c < 3; ++c) frame.color.At(u, v, c) = static_cast<std::uint8_t>(std::clamp(255.0f * g, 0.0f, 255.0f));
    }
  return frame;
}

TEST(Lpi, FindsTheTopBoardOfASmallPile) {
  const std::string weights = std::string(PICKPOSE_SOURCE_DIR) + "/data/weights/patch_autoencoder.pae";
  ASSERT_TRUE(std::filesystem::exists(weights)) << weights;
  auto encoder = std::make_shared<PatchAutoencoder>(PatchAutoencoder::Load(weights));
  // Procedural boards as `sim planks` makes them (600 x 100 x 20 mm); the top board is the
  // model's, the one under it crosses it with another texture.
  PlankOptions plank;
  plank.size_jitter = 0;
  const auto board = [&](std::uint64_t item) {
    Rng rng = Rng::ForItem(777, item);
    return MakeProceduralPlank(plank, WoodOptions{}, rng).mesh;
  };
  const Mesh model = board(0);
  const std::vector<Mesh> boards = {board(0), board(1)};
  const Pose top = FaceUp(0.5, Vec3d(0.02, -0.01, 0.95));
  const std::vector<Pose> poses = {top, FaceUp(2.0, Vec3d(-0.03, 0.02, 0.98))};
  const RgbdFrame frame = RenderPile(boards, poses);
  PlankDetectorConfig config = DefaultPlankDetectorConfig();
  config.method = "lpi";
  const PlankDetector detector(model, encoder, PatchOptionsOf(*encoder, weights), config);
  PpfStats stats;
  const std::vector<Detection> dets = detector.Detect(frame, &stats);
  ASSERT_FALSE(dets.empty());
  EXPECT_GT(stats.reference_points, 50);  // scene points with a code
  // The board's box symmetries (eval is symmetry-aware): the best of P * S.
  double best_t = 1e9, best_r = 1e9;
  for (int axis = 0; axis < 3; ++axis)
    for (double angle : {0.0, M_PI}) {
      Pose s = Pose::Identity();
      s.linear() = Eigen::AngleAxisd(angle, Vec3d::Unit(axis)).toRotationMatrix();
      const Pose p = dets[0].camera_from_object * s;
      const double t = (p.translation() - top.translation()).norm(), r = RotationErrorDeg(p, top);
      if (t + 0.001 * r < best_t + 0.001 * best_r) { best_t = t; best_r = r; }
    }
  EXPECT_LT(best_t, 0.003);
  EXPECT_LT(best_r, 2.0);
  // Without colour there are no codes, so nothing is found.
  RgbdFrame grey = frame;
  grey.color = ImageU8();
  EXPECT_TRUE(detector.Detect(grey).empty());
}

#endif  // PICKPOSE_LPI_TEST_SIM

}  // namespace
}  // namespace pickpose
