// Oracles for the pose errors: exact values for known offsets, the 3 mm / 2 degree edges,
// brute-force references for ADD-S, MSSD and MSPD, and the LM-O eggbox's symmetry.
#include "pickpose/eval/pose_error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/core/test_support.h"

namespace pickpose {
namespace {

constexpr double kDeg = M_PI / 180.0;

using test_support::RandomPose;
using test_support::RandomUnit;

std::vector<Vec3f> RandomPoints(Rng& rng, int n, double half_size) {
  std::vector<Vec3f> points;
  for (int i = 0; i < n; ++i)
    points.emplace_back(rng.Uniform(-half_size, half_size), rng.Uniform(-half_size, half_size),
                        rng.Uniform(-half_size, half_size));
  return points;
}

double BruteAddS(const std::vector<Vec3f>& pts, const Pose& e, const Pose& g) {
  double sum = 0;
  for (const Vec3f& a : pts) {
    double best = std::numeric_limits<double>::infinity();
    for (const Vec3f& b : pts) best = std::min(best, (e * a.cast<double>() - g * b.cast<double>()).norm());
    sum += best;
  }
  return sum / pts.size();
}

double BruteMssd(const std::vector<Vec3f>& pts, const Pose& e, const Pose& g, const std::vector<Pose>& syms) {
  std::vector<Pose> all{Pose::Identity()};
  all.insert(all.end(), syms.begin(), syms.end());
  double best = std::numeric_limits<double>::infinity();
  for (const Pose& s : all) {
    double worst = 0;
    for (const Vec3f& x : pts) worst = std::max(worst, (e * x.cast<double>() - g * s * x.cast<double>()).norm());
    best = std::min(best, worst);
  }
  return best;
}

double BruteMspd(const std::vector<Vec3f>& pts, const Intrinsics& k, const Pose& e, const Pose& g,
                 const std::vector<Pose>& syms) {
  std::vector<Pose> all{Pose::Identity()};
  all.insert(all.end(), syms.begin(), syms.end());
  double best = std::numeric_limits<double>::infinity();
  for (const Pose& s : all) {
    double worst = 0;
    for (const Vec3f& x : pts) {
      const Vec3d pe = e * x.cast<double>(), pg = g * s * x.cast<double>();
      const Vec2d ue(k.fx * pe.x() / pe.z() + k.cx, k.fy * pe.y() / pe.z() + k.cy);
      const Vec2d ug(k.fx * pg.x() / pg.z() + k.cx, k.fy * pg.y() / pg.z() + k.cy);
      worst = std::max(worst, (ue - ug).norm());
    }
    best = std::min(best, worst);
  }
  return best;
}

TEST(PoseError, GroundTruthHasZeroError) {
  Rng rng(7);
  const auto pts = RandomPoints(rng, 300, 0.05);
  const Pose truth = RandomPose(rng);
  EXPECT_NEAR(Add(pts, truth, truth), 0.0, 1e-12);
  EXPECT_NEAR(AddS(pts, truth, truth), 0.0, 1e-6);
  EXPECT_NEAR(Mssd(pts, truth, truth, {}), 0.0, 1e-12);
  EXPECT_NEAR(Mspd(pts, test_support::LmoKinectIntrinsics(), truth, truth, {}), 0.0, 1e-9);
  const PoseError e = ComputePoseError(truth, truth);
  EXPECT_NEAR(e.rotation, 0.0, 1e-7);
  EXPECT_NEAR(e.translation, 0.0, 1e-12);
  EXPECT_TRUE(CorrectForPicking(truth, truth, {}));
}

TEST(PoseError, TranslationShiftGivesItsLength) {
  Rng rng(8);
  const auto pts = RandomPoints(rng, 200, 0.05);
  const Pose truth = RandomPose(rng);
  Pose shifted = truth;
  shifted.translation() += 0.005 * RandomUnit(rng);
  // Every point moves by the same 5 mm: ADD = MSSD = 5 mm, ADD-S <= 5 mm.
  EXPECT_NEAR(Add(pts, shifted, truth), 0.005, 1e-12);
  EXPECT_NEAR(Mssd(pts, shifted, truth, {}), 0.005, 1e-12);
  EXPECT_LE(AddS(pts, shifted, truth), 0.005 + 1e-9);
  EXPECT_NEAR(ComputePoseError(shifted, truth).translation, 0.005, 1e-12);
  EXPECT_FALSE(CorrectForPicking(shifted, truth, {}));
}

TEST(PoseError, PickingCriterionEdges) {
  Rng rng(9);
  const Pose truth = RandomPose(rng);
  for (int trial = 0; trial < 20; ++trial) {
    const Vec3d dir = RandomUnit(rng);
    Pose t29 = truth, t31 = truth;
    t29.translation() += 0.0029 * dir;
    t31.translation() += 0.0031 * dir;
    EXPECT_TRUE(CorrectForPicking(t29, truth, {}));
    EXPECT_FALSE(CorrectForPicking(t31, truth, {}));
    const Vec3d axis = RandomUnit(rng);
    Pose r19 = truth, r21 = truth;
    r19.linear() = AxisAngle(axis, 1.9 * kDeg) * truth.linear();
    r21.linear() = truth.linear() * AxisAngle(axis, 2.1 * kDeg);
    EXPECT_NEAR(ComputePoseError(r19, truth).rotation, 1.9 * kDeg, 1e-9);
    EXPECT_NEAR(ComputePoseError(r21, truth).rotation, 2.1 * kDeg, 1e-9);
    EXPECT_TRUE(CorrectForPicking(r19, truth, {}));
    EXPECT_FALSE(CorrectForPicking(r21, truth, {}));
    // Both errors just inside: correct; one just outside: not.
    Pose both = r19;
    both.translation() += 0.0029 * dir;
    EXPECT_TRUE(CorrectForPicking(both, truth, {}));
    both.translation() = truth.translation() + 0.0031 * dir;
    EXPECT_FALSE(CorrectForPicking(both, truth, {}));
  }
  // Custom thresholds.
  Pose t = truth;
  t.translation().x() += 0.004;
  EXPECT_TRUE(CorrectForPicking(t, truth, {}, 0.005, 2 * kDeg));
}

TEST(PoseError, MatchesBruteForce) {
  Rng rng(10);
  const auto pts = RandomPoints(rng, 400, 0.06);
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  // A symmetry: half-turn about z through a point off the origin (mm-scale offset).
  const Pose sym = MakePose(AxisAngle(Vec3d::UnitZ(), M_PI), Vec3d(0.001, -0.0005, 0.0));
  const KdTree tree(pts);
  for (int trial = 0; trial < 6; ++trial) {
    const Pose truth = RandomPose(rng);
    Pose est = truth;
    est.linear() = AxisAngle(RandomUnit(rng), rng.Uniform(0, 0.5)) * truth.linear();
    est.translation() += rng.Uniform(0, 0.02) * RandomUnit(rng);
    if (trial % 2) est = est * sym;  // near the symmetric equivalent
    EXPECT_NEAR(AddS(pts, est, truth), BruteAddS(pts, est, truth), 1e-6) << trial;
    EXPECT_EQ(AddS(tree, pts, est, truth), AddS(pts, est, truth)) << trial;
    EXPECT_NEAR(Mssd(pts, est, truth, {sym}), BruteMssd(pts, est, truth, {sym}), 1e-9) << trial;
    EXPECT_NEAR(Mspd(pts, k, est, truth, {sym}), BruteMspd(pts, k, est, truth, {sym}), 1e-6) << trial;
    EXPECT_NEAR(Mssd(pts, est, truth, {}), BruteMssd(pts, est, truth, {}), 1e-9) << trial;
    double add = 0;
    for (const Vec3f& x : pts) add += (est * x.cast<double>() - truth * x.cast<double>()).norm();
    EXPECT_NEAR(Add(pts, est, truth), add / pts.size(), 1e-12) << trial;
    // ADD-S never exceeds ADD; MSSD with symmetries never exceeds MSSD without.
    EXPECT_LE(AddS(pts, est, truth), Add(pts, est, truth) + 1e-9);
    EXPECT_LE(Mssd(pts, est, truth, {sym}), Mssd(pts, est, truth, {}) + 1e-12);
  }
}

TEST(PoseError, SymmetricPoseErrorUsesTheSymmetry) {
  Rng rng(11);
  const Pose truth = RandomPose(rng);
  const Pose sym = MakePose(AxisAngle(Vec3d::UnitX(), M_PI), Vec3d::Zero());
  const Pose est = truth * sym;
  EXPECT_NEAR(ComputePoseError(est, truth).rotation, M_PI, 1e-6);
  const PoseError e = SymmetricPoseError(est, truth, {sym});
  EXPECT_NEAR(e.rotation, 0.0, 1e-6);
  EXPECT_NEAR(e.translation, 0.0, 1e-12);
  EXPECT_FALSE(CorrectForPicking(est, truth, {}));
  EXPECT_TRUE(CorrectForPicking(est, truth, {sym}));
}

TEST(PoseError, BadInputIsAnError) {
  const Pose p = Pose::Identity();
  EXPECT_THROW(Add({}, p, p), Error);
  EXPECT_THROW(AddS({}, p, p), Error);
  EXPECT_THROW(Mssd({}, p, p, {}), Error);
  std::vector<Vec3f> pts{Vec3f(0, 0, 1)};
  Pose nan = p;
  nan.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Add(pts, nan, p), Error);
  EXPECT_THROW(AddS(pts, p, nan), Error);
  EXPECT_THROW(Mspd(pts, Intrinsics{}, p, p, {}), Error);  // invalid intrinsics
}

// The LM-O eggbox (obj 10) posed as GT * S (its symmetries_discrete entry): correct under ADD-S
// and the 3 mm / 2 degree criterion minimised over symmetries, wrong under ADD.
TEST(PoseError, EggboxSymmetryFromLmo) {
  const std::string dir = std::string(PICKPOSE_SHARED_DATA) + "/lmo";
  const std::string model_path = dir + "/models_eval/obj_000010.ply";
  const std::string info_path = dir + "/models/models_info.json";
  if (!std::filesystem::exists(model_path) || !std::filesystem::exists(info_path))
    GTEST_SKIP() << "LM-O data absent (" << model_path << ")";
  const nlohmann::json info = nlohmann::json::parse(std::ifstream(info_path));
  const auto& egg = info.at("10");
  const double diameter = egg.at("diameter").get<double>() / 1000.0;
  const auto sym_rows = egg.at("symmetries_discrete");
  ASSERT_EQ(sym_rows.size(), 1u);
  const Pose sym = PoseFromRowMajor(sym_rows[0].get<std::vector<double>>(), 0.001);  // mm -> m
  const std::vector<Vec3f> pts = ReadPly(model_path, 0.001).vertices;
  ASSERT_GT(pts.size(), 100u);

  Rng rng(12);
  for (int trial = 0; trial < 3; ++trial) {
    const Pose truth = RandomPose(rng);
    const Pose est = truth * sym;
    EXPECT_LT(AddS(pts, est, truth), 0.1 * diameter);
    EXPECT_GT(Add(pts, est, truth), 0.1 * diameter);
    EXPECT_TRUE(CorrectForPicking(est, truth, {sym}));
    EXPECT_FALSE(CorrectForPicking(est, truth, {}));
    EXPECT_NEAR(Mssd(pts, est, truth, {sym}), 0.0, 1e-12);
    EXPECT_GT(Mssd(pts, est, truth, {}), 0.1 * diameter);
  }
}

}  // namespace
}  // namespace pickpose
