// Tests of the calib module: target parsing and corner ordering, target pose, AX = XB with exact
// poses for every method, degenerate inputs, the capture files, and the whole pipeline on
// rendered, noisy simulated captures (the 1 mm / 0.1 degree requirement).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "pickpose/calib/calibrate.h"
#include "pickpose/calib/capture_io.h"
#include "pickpose/calib/handeye.h"
#include "pickpose/calib/refine.h"
#include "pickpose/calib/target.h"
#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/image_io.h"
#ifdef PICKPOSE_CALIB_SIM
#include "pickpose/calib/sim_captures.h"
#include "pickpose/render/renderer.h"
#endif

#include <unistd.h>

namespace pickpose {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
double Deg(double rad) { return rad * 180.0 / kPi; }
double Rad(double deg) { return deg * kPi / 180.0; }

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("pickpose_calib_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

// A rotation about a uniformly drawn axis by an angle in [0, max_angle].
Mat3d RandomRotation(Rng& rng, double max_angle) {
  Vec3d axis(rng.Normal(), rng.Normal(), rng.Normal());
  axis.normalize();
  return AxisAngle(axis, rng.Uniform(0, max_angle));
}

// A mounting with rotation and offset, not the rig's plain 55 mm shift.
Pose TestHandFromCamera() {
  return MakePose(AxisAngle(Vec3d(0.3, -0.5, 0.8).normalized(), Rad(12.0)), Vec3d(0.012, 0.061, 0.034));
}

// Exact captures: base_from_target fixed, camera_from_target from (1) of handeye.h.
void ExactCaptures(int n, const Pose& hand_from_camera, std::vector<Pose>* base_from_hand,
                   std::vector<Pose>* camera_from_target, Pose* base_from_target) {
  Rng rng(7);
  *base_from_target = MakePose(AxisAngle(Vec3d::UnitZ(), 0.4), Vec3d(0.55, -0.05, 0.01));
  for (int i = 0; i < n; ++i) {
    // Hand above the target looking down (rotation by pi about x), turned by up to 35 degrees.
    const Mat3d R = RandomRotation(rng, Rad(35)) * AxisAngle(Vec3d::UnitX(), kPi);
    const Vec3d t(0.55 + rng.Uniform(-0.1, 0.1), rng.Uniform(-0.1, 0.1), 0.5 + rng.Uniform(-0.05, 0.05));
    base_from_hand->push_back(MakePose(R, t));
    camera_from_target->push_back(hand_from_camera.inverse() * base_from_hand->back().inverse() * *base_from_target);
  }
}

double TranslationErrorMm(const Pose& a, const Pose& b) { return 1000 * (a.translation() - b.translation()).norm(); }
double RotationErrorDeg(const Pose& a, const Pose& b) { return Deg(RotationAngle(a.linear(), b.linear())); }

template <class F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// --- target --------------------------------------------------------------------------------

TEST(CalibTarget, ParsesSpecsAndRefusesBadOnes) {
  const CalibrationTarget t = ParseTarget("chessboard:9x6:0.025");
  EXPECT_EQ(t.cols, 9);
  EXPECT_EQ(t.rows, 6);
  EXPECT_DOUBLE_EQ(t.square, 0.025);
  EXPECT_EQ(ParseTarget(t.ToString()).cols, 9);
  EXPECT_NE(ErrorOf([] { ParseTarget("chessboard:9x6"); }).find("COLSxROWS"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseTarget("aruco:9x6:0.02"); }).find("unknown kind"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseTarget("charuco:9x6:0.02"); }).find("MARKER_M"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseTarget("chessboard:9x6:abc"); }).find("chessboard:9x6:abc"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseTarget("chessboard:9x7:0.02"); }).find("180 degrees"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseTarget("chessboard:9x6:-1"); }).find("square"), std::string::npos);
  const std::vector<Vec3d> corners = t.Corners();
  ASSERT_EQ(corners.size(), 54u);
  EXPECT_TRUE(corners[10].isApprox(Vec3d(0.025, 0.025, 0)));
}

// The printed board, and the same board turned by 180 degrees in the image: corner 0 must be
// found at the same board corner both times (the black square outside it).
TEST(CalibTarget, DetectionOrdersCornersFromTheBlackSquare) {
  const CalibrationTarget t = ParseTarget("chessboard:9x6:0.025");
  const int pps = 24;
  const ImageU8 board = RenderTargetImage(t, pps, 1.0);
  // Pad with grey so the board does not touch the image border.
  ImageU8 image(board.width + 80, board.height + 80, 3, 128);
  for (int v = 0; v < board.height; ++v)
    for (int u = 0; u < board.width; ++u)
      for (int c = 0; c < 3; ++c) image.At(u + 40, v + 40, c) = board.At(u, v, c);
  auto expected = [&](int c, int r) {
    return Vec2d((c + 2) * pps - 0.5 + 40, (r + 2) * pps - 0.5 + 40);
  };
  for (const char* detector : {"sb", "classic"}) {
    CornerDetectionOptions o;
    o.detector = detector;
    const TargetObservation obs = DetectTarget(image, t, o);
    ASSERT_TRUE(obs.found) << detector;
    EXPECT_LT((obs.corners[0] - expected(0, 0)).norm(), 0.5) << detector << ": " << obs.corners[0].transpose();
    EXPECT_LT((obs.corners[53] - expected(8, 5)).norm(), 0.5) << detector;
    EXPECT_LT((obs.corners[8] - expected(8, 0)).norm(), 0.5) << detector;

    ImageU8 turned = image;
    for (int v = 0; v < image.height; ++v)
      for (int u = 0; u < image.width; ++u)
        for (int c = 0; c < 3; ++c) turned.At(u, v, c) = image.At(image.width - 1 - u, image.height - 1 - v, c);
    const TargetObservation obs2 = DetectTarget(turned, t, o);
    ASSERT_TRUE(obs2.found) << detector;
    const Vec2d e0(image.width - 1 - expected(0, 0).x(), image.height - 1 - expected(0, 0).y());
    EXPECT_LT((obs2.corners[0] - e0).norm(), 0.5) << detector << ": " << obs2.corners[0].transpose();
  }
  // A grey image: not found, no error.
  EXPECT_FALSE(DetectTarget(ImageU8(320, 240, 3, 128), t).found);
  EXPECT_NE(ErrorOf([&] { DetectTarget(ImageU8(), t); }).find("non-empty"), std::string::npos);
}

TEST(CalibTarget, PoseFromExactCornersIsExact) {
  const CalibrationTarget t = ParseTarget("chessboard:9x6:0.025");
  const Intrinsics k{640, 480, 570.3, 570.3, 319.5, 239.5};
  const Pose camera_from_target = MakePose(AxisAngle(Vec3d(0.2, 1, 0.1).normalized(), 0.5) * AxisAngle(Vec3d::UnitZ(), 0.3),
                                           Vec3d(-0.08, -0.05, 0.6));
  std::vector<Vec2d> corners;
  for (const Vec3d& p : t.Corners()) corners.push_back(k.Project(camera_from_target * p));
  const TargetPose pose = EstimateTargetPose(corners, t, k);
  EXPECT_LT(TranslationErrorMm(pose.camera_from_target, camera_from_target), 1e-6);
  EXPECT_LT(RotationErrorDeg(pose.camera_from_target, camera_from_target), 1e-6);
  EXPECT_LT(pose.reprojection_rms_px, 1e-6);
  corners.pop_back();
  EXPECT_NE(ErrorOf([&] { EstimateTargetPose(corners, t, k); }).find("53 corners"), std::string::npos);
}

// A ChArUco board: its corners are identified by the markers, also when part of it is hidden.
TEST(CalibTarget, CharucoCornersKeepTheirIdsWhenPartlyHidden) {
  if (!CharucoAvailable()) GTEST_SKIP() << "built without OpenCV's aruco module";
  const CalibrationTarget t = ParseTarget("charuco:7x4:0.035:0.026:DICT_5X5_100");
  EXPECT_EQ(ParseTarget(t.ToString()).dictionary, "DICT_5X5_100");
  EXPECT_NE(ErrorOf([] { ParseTarget("charuco:30x20:0.03:0.02:DICT_4X4_50"); }).find("markers"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseTarget("charuco:7x4:0.03:0.04"); }).find("marker side"), std::string::npos);
  const int pps = 40;
  const ImageU8 board = RenderTargetImage(t, pps, 1.0);
  ImageU8 image(board.width + 80, board.height + 80, 3, 128);
  for (int v = 0; v < board.height; ++v)
    for (int u = 0; u < board.width; ++u)
      for (int c = 0; c < 3; ++c) image.At(u + 40, v + 40, c) = board.At(u, v, c);
  auto expected = [&](int id) {
    return Vec2d((id % t.cols + 2) * pps - 0.5 + 40, (id / t.cols + 2) * pps - 0.5 + 40);
  };
  // OpenCV's ChArUco corners come out about 0.45 px off on this sharp, unblurred drawing (the
  // cornerSubPix windows reach the markers' edges), hence 1 px here; rendered views do better.
  TargetObservation obs = DetectTarget(image, t);
  ASSERT_TRUE(obs.found);
  EXPECT_EQ(obs.ids.size(), 28u);
  for (std::size_t i = 0; i < obs.ids.size(); ++i)
    EXPECT_LT((obs.corners[i] - expected(obs.ids[i])).norm(), 1.0) << obs.ids[i];
  // Hide the right half: the left corners remain, with their ids.
  for (int v = 0; v < image.height; ++v)
    for (int u = image.width / 2; u < image.width; ++u)
      for (int c = 0; c < 3; ++c) image.At(u, v, c) = 128;
  obs = DetectTarget(image, t);
  ASSERT_TRUE(obs.found);
  EXPECT_LT(obs.ids.size(), 28u);
  EXPECT_GE(obs.ids.size(), 8u);
  for (std::size_t i = 0; i < obs.ids.size(); ++i) {
    EXPECT_LT((obs.corners[i] - expected(obs.ids[i])).norm(), 1.0) << obs.ids[i];
    EXPECT_LT(obs.corners[i].x(), image.width / 2.0);
  }
}

// --- hand-eye ------------------------------------------------------------------------------

// (1) of handeye.h as AX = XB: A = inverse(base_from_hand_i) base_from_hand_j,
// B = camera_from_target_i inverse(camera_from_target_j); and the spread of exact data is zero.
TEST(CalibHandEye, FrameAlgebraRoundTrips) {
  const Pose X = TestHandFromCamera();
  std::vector<Pose> bh, ct;
  Pose base_from_target;
  ExactCaptures(6, X, &bh, &ct, &base_from_target);
  for (std::size_t i = 0; i + 1 < bh.size(); ++i) {
    const Pose A = bh[i].inverse() * bh[i + 1];
    const Pose B = ct[i] * ct[i + 1].inverse();
    EXPECT_LT(((A * X).matrix() - (X * B).matrix()).cwiseAbs().maxCoeff(), 1e-12);
  }
  const HandEyeResiduals r = HandEyeSpread(bh, X, ct);
  EXPECT_LT(r.translation_rms_mm, 1e-9);
  EXPECT_LT(r.rotation_rms_deg, 1e-6);
  EXPECT_LT(TranslationErrorMm(r.base_from_target, base_from_target), 1e-9);
  // A wrong mounting shows in the spread.
  Pose wrong = X;
  wrong.translation().x() += 0.01;
  EXPECT_GT(HandEyeSpread(bh, wrong, ct).translation_rms_mm, 1.0);
  // JSON round trip of a pose.
  const Pose back = PoseFromJson(PoseToJson(X), "test");
  EXPECT_LT(TranslationErrorMm(back, X), 1e-12);
  EXPECT_LT(RotationErrorDeg(back, X), 1e-9);
}

TEST(CalibHandEye, ExactPosesRecoverTheMountingWithEveryMethod) {
  const Pose X = TestHandFromCamera();
  std::vector<Pose> bh, ct;
  Pose base_from_target;
  ExactCaptures(10, X, &bh, &ct, &base_from_target);
  for (HandEyeMethod m : AllHandEyeMethods()) {
    const HandEyeResult r = CalibrateHandEye(bh, ct, m);
    EXPECT_EQ(r.method, m);
    EXPECT_LT((r.hand_from_camera.translation() - X.translation()).norm(), 1e-6) << HandEyeMethodName(m);
    EXPECT_LT(RotationAngle(r.hand_from_camera.linear(), X.linear()), 1e-6) << HandEyeMethodName(m);
    EXPECT_LT(r.residuals.translation_rms_mm, 1e-3) << HandEyeMethodName(m);
    EXPECT_EQ(r.residuals.translation_mm.size(), 10u);
  }
  EXPECT_EQ(ParseHandEyeMethod("daniilidis"), HandEyeMethod::kDaniilidis);
  EXPECT_NE(ErrorOf([] { ParseHandEyeMethod("magic"); }).find("tsai, park"), std::string::npos);
}

TEST(CalibHandEye, TooFewMismatchedOrDegenerateCapturesAreErrors) {
  const Pose X = TestHandFromCamera();
  std::vector<Pose> bh, ct;
  Pose base_from_target;
  ExactCaptures(6, X, &bh, &ct, &base_from_target);
  const std::vector<Pose> bh2(bh.begin(), bh.begin() + 2), ct2(ct.begin(), ct.begin() + 2);
  EXPECT_NE(ErrorOf([&] { CalibrateHandEye(bh2, ct2, HandEyeMethod::kTsai); }).find("2 usable captures, at least 3"),
            std::string::npos);
  std::vector<Pose> ct5(ct.begin(), ct.begin() + 5);
  EXPECT_NE(ErrorOf([&] { CalibrateHandEye(bh, ct5, HandEyeMethod::kPark); }).find("6 base_from_hand poses but 5"),
            std::string::npos);

  // Every hand pose turned about one axis (the base's z, e.g. only the first joint moving).
  std::vector<Pose> bh_axis, ct_axis;
  for (int i = 0; i < 6; ++i) {
    bh_axis.push_back(MakePose(AxisAngle(Vec3d::UnitZ(), 0.3 * i) * AxisAngle(Vec3d::UnitX(), kPi),
                               Vec3d(0.5 + 0.01 * i, 0.02 * i, 0.5)));
    ct_axis.push_back(X.inverse() * bh_axis.back().inverse() * base_from_target);
  }
  for (HandEyeMethod m : AllHandEyeMethods())
    EXPECT_NE(ErrorOf([&] { CalibrateHandEye(bh_axis, ct_axis, m); }).find("about one axis"), std::string::npos)
        << HandEyeMethodName(m);
  // Two axes 30 degrees apart are enough.
  std::vector<Pose> bh_two, ct_two;
  for (int i = 0; i < 4; ++i) {
    const Vec3d axis = i % 2 ? Vec3d::UnitZ() : Vec3d(std::sin(Rad(30)), 0, std::cos(Rad(30)));
    bh_two.push_back(MakePose(AxisAngle(axis, 0.2 * (i + 1)) * AxisAngle(Vec3d::UnitX(), kPi), Vec3d(0.5, 0.01 * i, 0.5)));
    ct_two.push_back(X.inverse() * bh_two.back().inverse() * base_from_target);
  }
  EXPECT_NO_THROW(CheckHandEyeMotions(bh_two, ct_two));
  // Pure translations: no rotation at all.
  std::vector<Pose> bh_shift, ct_shift;
  for (int i = 0; i < 4; ++i) {
    bh_shift.push_back(MakePose(AxisAngle(Vec3d::UnitX(), kPi), Vec3d(0.5 + 0.05 * i, 0.03 * i, 0.5)));
    ct_shift.push_back(X.inverse() * bh_shift.back().inverse() * base_from_target);
  }
  EXPECT_NE(ErrorOf([&] { CalibrateHandEye(bh_shift, ct_shift, HandEyeMethod::kTsai); }).find("degenerate"),
            std::string::npos);
  // A non-rotation.
  std::vector<Pose> bad = bh;
  bad[3].linear() *= 1.1;
  EXPECT_NE(ErrorOf([&] { CalibrateHandEye(bad, ct, HandEyeMethod::kTsai); }).find("capture 3"), std::string::npos);
}

// From exact corners, the refinement returns to the true mounting from a shifted start.
TEST(CalibHandEye, RefinementOnExactCornersRecoversTheMounting) {
  const CalibrationTarget t = ParseTarget("chessboard:9x6:0.025");
  const Intrinsics k{640, 480, 570.3, 570.3, 319.5, 239.5};
  const Pose X = TestHandFromCamera();
  std::vector<Pose> bh, ct;
  Pose base_from_target;
  ExactCaptures(8, X, &bh, &ct, &base_from_target);
  std::vector<TargetObservation> corners(bh.size());
  for (std::size_t i = 0; i < bh.size(); ++i) {
    const std::vector<Vec3d> model = t.Corners();
    for (std::size_t m = 0; m < model.size(); m += 1 + i % 2) {  // every other corner in odd captures
      corners[i].corners.push_back(k.Project(ct[i] * model[m]));
      corners[i].ids.push_back(static_cast<int>(m));
    }
  }
  Pose start = X;
  start.translation() += Vec3d(0.003, -0.002, 0.004);
  Pose target_start = base_from_target;
  target_start.translation() += Vec3d(-0.002, 0.001, 0.0);
  for (bool rotation : {false, true}) {
    HandEyeRefineOptions o;
    o.refine_rotation = rotation;
    Pose s = start;
    if (rotation) s.linear() = AxisAngle(Vec3d::UnitY(), Rad(0.3)) * X.linear();
    const HandEyeRefinement r = RefineHandEye(bh, corners, t, k, s, target_start, o);
    EXPECT_GT(r.initial_rms_px, 1.0);
    EXPECT_LT(r.final_rms_px, 1e-5) << rotation;
    EXPECT_LT(TranslationErrorMm(r.hand_from_camera, X), 1e-4) << rotation;
    EXPECT_LT(RotationErrorDeg(r.hand_from_camera, X), 1e-5) << rotation;
    EXPECT_LT(TranslationErrorMm(r.base_from_target, base_from_target), 1e-4) << rotation;
  }
  corners.pop_back();
  EXPECT_NE(ErrorOf([&] { RefineHandEye(bh, corners, t, k, X, base_from_target); }).find("equal counts"),
            std::string::npos);
}

// --- files ---------------------------------------------------------------------------------

TEST(CalibFiles, PosesRoundTripAndMalformedFilesAreErrors) {
  const std::string dir = TempDir("files");
  std::vector<RecordedHandPose> poses;
  const Pose X = TestHandFromCamera();
  for (int i = 0; i < 3; ++i) {
    RecordedHandPose p;
    p.image = "00000" + std::to_string(i) + ".png";
    p.base_from_hand = X * MakePose(AxisAngle(Vec3d::UnitY(), 0.1 * i), Vec3d(0.1 * i, 0, 0));
    poses.push_back(p);
  }
  WriteHandPoses(dir + "/poses.json", poses);
  const std::vector<RecordedHandPose> back = ReadHandPoses(dir + "/poses.json");
  ASSERT_EQ(back.size(), 3u);
  EXPECT_EQ(back[2].image, "000002.png");
  EXPECT_LT(TranslationErrorMm(back[2].base_from_hand, poses[2].base_from_hand), 1e-9);

  fs::create_directories(dir + "/images");
  for (int i = 0; i < 2; ++i) WritePng(dir + "/images/00000" + std::to_string(i) + ".png", ImageU8(8, 8, 3, 0));
  EXPECT_NE(ErrorOf([&] { PairCaptures(dir + "/images", dir + "/poses.json"); }).find("2 images but"),
            std::string::npos);
  WritePng(dir + "/images/000002.png", ImageU8(8, 8, 3, 0));
  EXPECT_EQ(PairCaptures(dir + "/images", dir + "/poses.json").size(), 3u);
  EXPECT_NE(ErrorOf([&] { PairCaptures(dir + "/missing", dir + "/poses.json"); }).find("no such folder"),
            std::string::npos);

  std::ofstream(dir + "/bad1.json") << "{\"poses\": [{\"R\": [1,0,0, 0,1,0, 0,0,1], \"t\": [0, 0]}]}";
  EXPECT_NE(ErrorOf([&] { ReadHandPoses(dir + "/bad1.json"); }).find("poses[0]"), std::string::npos);
  std::ofstream(dir + "/bad2.json") << "{\"poses\": [{\"R\": [2,0,0, 0,1,0, 0,0,1], \"t\": [0, 0, 0]}]}";
  EXPECT_NE(ErrorOf([&] { ReadHandPoses(dir + "/bad2.json"); }).find("not a rotation"), std::string::npos);
  std::ofstream(dir + "/bad3.json") << "{\"poses\": [";
  EXPECT_NE(ErrorOf([&] { ReadHandPoses(dir + "/bad3.json"); }).find("not valid JSON"), std::string::npos);
  fs::remove_all(dir);
}

// --- simulated, rendered captures ----------------------------------------------------------

#ifdef PICKPOSE_CALIB_SIM
bool RendererAvailable(std::string* why) {
  try {
    CreateRenderer();
    return true;
  } catch (const Error& e) {
    *why = e.what();
    return false;
  }
}

// The requirement: from noisy rendered captures (colour noise of the Xtion preset, encoder
// noise 0.1 mm / 0.01 degrees), a known, rotated mounting within 1 mm and 0.1 degrees.
TEST(CalibSim, NoisyRenderedCapturesRecoverAKnownMounting) {
  std::string why;
  if (!RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  SimCalibOptions o;
  o.captures = 15;
  o.seed = 3;
  o.hand_from_camera = TestHandFromCamera();
  const SimCaptureSet set = SimulateHandEyeCaptures(o);
  ASSERT_EQ(set.captures.size(), 15u);
  std::vector<HandEyeCapture> captures;
  for (std::size_t i = 0; i < set.captures.size(); ++i)
    captures.push_back({"capture " + std::to_string(i), set.captures[i].image, set.captures[i].base_from_hand_recorded});
  const HandEyeCalibration c =
      CalibrateHandEyeFromImages(captures, set.target, set.intrinsics, AllHandEyeMethods());
  EXPECT_TRUE(c.skipped.empty()) << c.skipped.size() << " images without the target";
  // Each target pose against the truth: the conventions of the target frame and the renderer agree.
  for (std::size_t i = 0; i < c.captures.size(); ++i) {
    if (!c.captures[i].found) continue;
    const Pose truth = (set.captures[i].base_from_hand * set.hand_from_camera).inverse() * set.base_from_target;
    EXPECT_LT(TranslationErrorMm(c.captures[i].camera_from_target, truth), 3.0) << i;
    EXPECT_LT(RotationErrorDeg(c.captures[i].camera_from_target, truth), 0.5) << i;
    EXPECT_LT(c.captures[i].reprojection_rms_px, 0.5) << i;
  }
  for (const MethodResult& r : c.results) {
    const std::string name = HandEyeMethodName(r.closed_form.method);
    const double t_mm = TranslationErrorMm(r.hand_from_camera, set.hand_from_camera);
    const double r_deg = RotationErrorDeg(r.hand_from_camera, set.hand_from_camera);
    std::printf("%-10s closed form %.3f mm %.4f deg; refined %.3f mm %.4f deg (%.3f px)\n", name.c_str(),
                TranslationErrorMm(r.closed_form.hand_from_camera, set.hand_from_camera),
                RotationErrorDeg(r.closed_form.hand_from_camera, set.hand_from_camera), t_mm, r_deg,
                r.reprojection_rms_px);
    EXPECT_TRUE(r.refined);
    EXPECT_LT(t_mm, 1.0) << name;
    EXPECT_LT(r_deg, 0.1) << name;
    EXPECT_LT(r.reprojection_rms_px, 0.5) << name;
  }
}

// A ChArUco board through the same pipeline (views that cut the board off still count).
TEST(CalibSim, CharucoCapturesRecoverAKnownMounting) {
  std::string why;
  if (!CharucoAvailable()) GTEST_SKIP() << "built without OpenCV's aruco module";
  if (!RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  SimCalibOptions o;
  o.captures = 12;
  o.seed = 4;
  o.target = "charuco:7x4:0.035:0.026:DICT_5X5_100";
  o.hand_from_camera = TestHandFromCamera();
  const SimCaptureSet set = SimulateHandEyeCaptures(o);
  std::vector<HandEyeCapture> captures;
  for (std::size_t i = 0; i < set.captures.size(); ++i)
    captures.push_back({"capture " + std::to_string(i), set.captures[i].image, set.captures[i].base_from_hand_recorded});
  const HandEyeCalibration c = CalibrateHandEyeFromImages(captures, set.target, set.intrinsics, {HandEyeMethod::kPark});
  EXPECT_LE(c.skipped.size(), 1u);
  const MethodResult& r = c.results.front();
  const double t_mm = TranslationErrorMm(r.hand_from_camera, set.hand_from_camera);
  const double r_deg = RotationErrorDeg(r.hand_from_camera, set.hand_from_camera);
  std::printf("charuco park: %.3f mm %.4f deg (%.3f px)\n", t_mm, r_deg, r.reprojection_rms_px);
  EXPECT_LT(t_mm, 1.0);
  EXPECT_LT(r_deg, 0.1);
}

// Images without the target are skipped and named; too few left is an error naming them.
TEST(CalibSim, ImagesWithoutTheTargetAreSkippedAndNamed) {
  std::string why;
  if (!RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  SimCalibOptions o;
  o.captures = 4;
  o.seed = 5;
  const SimCaptureSet set = SimulateHandEyeCaptures(o);
  std::vector<HandEyeCapture> captures;
  for (std::size_t i = 0; i < set.captures.size(); ++i)
    captures.push_back({"img" + std::to_string(i), set.captures[i].image, set.captures[i].base_from_hand_recorded});
  captures[2].image = ImageU8(set.intrinsics.width, set.intrinsics.height, 3, 90);  // lens cap on
  const HandEyeCalibration c =
      CalibrateHandEyeFromImages(captures, set.target, set.intrinsics, {HandEyeMethod::kPark});
  ASSERT_EQ(c.skipped.size(), 1u);
  EXPECT_EQ(c.skipped[0], "img2");
  EXPECT_FALSE(c.captures[2].found);
  captures[0].image = captures[2].image;
  const std::string e = ErrorOf([&] {
    CalibrateHandEyeFromImages(captures, set.target, set.intrinsics, {HandEyeMethod::kPark});
  });
  EXPECT_NE(e.find("found in 2 of 4 images"), std::string::npos) << e;
  EXPECT_NE(e.find("img0, img2"), std::string::npos) << e;
}
#endif

}  // namespace
}  // namespace pickpose
