// Tests of the outline refinement (outline.h): the rendered depth is the box's, and a board
// slid along its length (what ICP leaves from above) comes back to the measured outline.
#include "pickpose/lpppf/outline.h"
#include "pickpose/geometry/zbuffer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "pickpose/core/error.h"

namespace pickpose {
namespace {

Mesh Box(float lx, float ly, float lz) {
  Mesh m;
  const float x = lx / 2, y = ly / 2, z = lz / 2;
  m.vertices = {{-x, -y, -z}, {x, -y, -z}, {x, y, -z}, {-x, y, -z}, {-x, -y, z}, {x, -y, z}, {x, y, z}, {-x, y, z}};
  m.faces = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
             {2, 3, 7}, {2, 7, 6}, {1, 2, 6}, {1, 6, 5}, {3, 0, 4}, {3, 4, 7}};
  return m;
}

Intrinsics Camera() {
  Intrinsics K;
  K.width = 640; K.height = 480; K.fx = K.fy = 570; K.cx = 319.5; K.cy = 239.5;
  return K;
}

// A board 0.6 x 0.1 x 0.02 m lying on a floor 1 m from a camera looking down, turned 30 degrees.
Pose BoardPose() {
  Pose p = Pose::Identity();
  p.linear() = (Eigen::AngleAxisd(M_PI, Vec3d::UnitX()) * Eigen::AngleAxisd(0.52, Vec3d::UnitZ())).toRotationMatrix();
  p.translation() = Vec3d(0.02, -0.01, 0.97);
  return p;
}

ImageF Scene(const Mesh& board, const Pose& pose) {
  ImageF depth = RenderMeshDepth(board, pose, Camera());
  for (float& z : depth.data)
    if (z <= 0) z = 0.99f;  // the floor under the board
  return depth;
}

// Another board drawn into `depth` where it is nearer (a neighbour in the pile).
void AddBoard(ImageF& depth, const Mesh& board, const Pose& pose) {
  const ImageF other = RenderMeshDepth(board, pose, Camera());
  for (std::size_t i = 0; i < depth.data.size(); ++i)
    if (other.data[i] > 0 && other.data[i] < depth.data[i]) depth.data[i] = other.data[i];
}

// (translation error in m, rotation error in rad) of `p` against `truth`.
std::pair<double, double> PoseErrors(const Pose& truth, const Pose& p) {
  const Vec3d e = truth.linear().transpose() * (p.translation() - truth.translation());
  return {e.norm(), Eigen::AngleAxisd(truth.linear().transpose() * p.linear()).angle()};
}

TEST(Outline, RenderedDepthIsTheBoardsTopFace) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  const ImageF depth = RenderMeshDepth(board, BoardPose(), Camera());
  const Vec2d centre = Camera().Project(BoardPose().translation());
  EXPECT_NEAR(depth.At(static_cast<int>(std::lround(centre.x())), static_cast<int>(std::lround(centre.y()))), 0.96, 1e-3);
  EXPECT_EQ(depth.At(5, 5), 0.0f);
  int covered = 0;
  for (float z : depth.data) covered += z > 0;
  // About 0.6 x 0.1 m at 0.96 m: (570 / 0.96)^2 * 0.06 = 21k pixels.
  EXPECT_NEAR(covered, 21150, 1500);
}

TEST(Outline, ABoardSlidAlongItsLengthComesBack) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  const Pose truth = BoardPose();
  const ImageF depth = Scene(board, truth);
  for (double slide : {-0.022, 0.027}) {
    Pose start = truth;
    start.translation() += truth.linear() * Vec3d(slide, 0.004, 0);
    const OutlineFit fit = RefineOutline(board, start, depth, Camera());
    const Vec3d error = truth.linear().transpose() * (fit.camera_from_object.translation() - truth.translation());
    EXPECT_LT(std::abs(error.x()), 0.0015) << slide;
    EXPECT_LT(std::abs(error.y()), 0.0015) << slide;
    EXPECT_GT(fit.agreement, fit.initial) << slide;
  }
}

// The voting leaves the board a few millimetres off along its normal and tilted by a degree or
// two; the search moves it only in the plane. The face fit puts the face on the measured plane.
TEST(Outline, ABoardOffAlongItsNormalAndTiltedLandsOnTheMeasuredFace) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  Pose truth = BoardPose();
  truth.linear() = truth.linear() * Eigen::AngleAxisd(0.15, Vec3d::UnitX()).toRotationMatrix();  // leaning 9 degrees
  ImageF depth = Scene(board, truth);
  // Sensor-like noise, +-1 mm, deterministic.
  for (std::size_t i = 0; i < depth.data.size(); ++i)
    depth.data[i] += 0.001f * static_cast<float>(static_cast<int>((i * 7919) % 21) - 10) / 10.0f;
  Pose start = truth;
  start.translation() += truth.linear() * Vec3d(0.006, 0.002, 0.003);
  start.linear() = start.linear() * (Eigen::AngleAxisd(0.026, Vec3d::UnitX()) * Eigen::AngleAxisd(0.017, Vec3d::UnitY())).toRotationMatrix();
  const auto errors = [&](const Pose& p) {
    const Vec3d e = truth.linear().transpose() * (p.translation() - truth.translation());
    const double tilt = std::acos(std::min(1.0, p.linear().col(2).dot(truth.linear().col(2))));
    return std::pair<double, double>(std::abs(e.z()), tilt);
  };
  const OutlineFit fit = RefineOutline(board, start, depth, Camera());
  const auto [normal_error, tilt] = errors(fit.camera_from_object);
  EXPECT_LT(normal_error, 0.0004);
  EXPECT_LT(tilt, 0.004);  // 0.23 degrees
  const Vec3d e = truth.linear().transpose() * (fit.camera_from_object.translation() - truth.translation());
  EXPECT_LT(e.head<2>().norm(), 0.002);
  OutlineRefineOptions off;
  off.fit_face = false;
  EXPECT_GT(errors(RefineOutline(board, start, depth, Camera(), off).camera_from_object).first, 0.002);
  // A correction beyond face_max_shift is a wrong board: not applied.
  OutlineRefineOptions tight;
  tight.face_max_shift = 0.001;
  tight.search_roll = 0;
  EXPECT_GT(errors(RefineOutline(board, start, depth, Camera(), tight).camera_from_object).first, 0.002);
}

// Voting can leave a board a third of its length off (one end hidden or out of view); the long
// search along the length brings it back, which the +-30 mm grid alone cannot.
TEST(Outline, ABoardSlidAThirdOfItsLengthComesBack) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  const Pose truth = BoardPose();
  const ImageF depth = Scene(board, truth);
  Pose start = truth;
  start.translation() += truth.linear() * Vec3d(0.17, 0.003, 0);
  const auto along = [&](const Pose& p) { return std::abs((truth.linear().transpose() * (p.translation() - truth.translation())).x()); };
  EXPECT_LT(along(RefineOutline(board, start, depth, Camera()).camera_from_object), 0.0015);
  OutlineRefineOptions short_search;
  short_search.search_along = 0;
  EXPECT_GT(along(RefineOutline(board, start, depth, Camera(), short_search).camera_from_object), 0.1);
}

// A board turned 3 degrees about a point near one end: that end lies right, the other is 30 mm
// off across. Turns about the centre alone would move the right end away; turns about the end
// pivots bring the board back.
TEST(Outline, ABoardTurnedAboutOneEndComesBack) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  const Pose truth = BoardPose();
  // A neighbour flush along its side, 5 mm lower: its surface agrees within the tolerance, so
  // the side towards it does not fix the board.
  Pose neighbour = truth;
  neighbour.translation() += truth.linear() * Vec3d(0.05, 0.1, -0.005);
  ImageF depth = Scene(board, truth);
  AddBoard(depth, board, neighbour);
  const double turn = 0.052;
  Pose delta = Pose::Identity();  // p' = Rz (p - pivot) + pivot, pivot (0.25, 0, 0)
  delta.linear() = Eigen::AngleAxisd(turn, Vec3d::UnitZ()).toRotationMatrix();
  delta.translation() = Vec3d(0.25, 0, 0) - delta.linear() * Vec3d(0.25, 0, 0);
  const Pose start = truth * delta;
  const auto errors = [&](const Pose& p) { return PoseErrors(truth, p); };
  const auto [shift, angle] = errors(RefineOutline(board, start, depth, Camera()).camera_from_object);
  EXPECT_LT(shift, 0.002);
  EXPECT_LT(angle, 0.006);  // 0.35 degrees
  OutlineRefineOptions centre_only;
  centre_only.pivot_fraction = 0;
  const auto [shift0, angle0] = errors(RefineOutline(board, start, depth, Camera(), centre_only).camera_from_object);
  EXPECT_GT(angle0, 0.02) << shift0;  // measured: 2.5 degrees and 10 mm left
}

// A board the voting left turned 3.5 degrees and slid 100 mm along its length, its +x end out of
// the image and its -x end continued by a board flush with it, 5 mm lower (no depth edge). At
// the voting's turn the long search finds no better place; once the turns have turned the
// board, the long search along the turned axis (`along_after_turn`) brings it back.
TEST(Outline, ABoardTurnedAndSlidComesBackWithTheLongSearchAfterTheTurn) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  Pose truth = BoardPose();
  truth.translation() += truth.linear() * Vec3d(0.21, 0, 0);  // the +x end out of the image
  ImageF depth = Scene(board, truth);
  Pose neighbour = truth;
  neighbour.translation() += truth.linear() * Vec3d(-0.35, 0, -0.005);
  AddBoard(depth, board, neighbour);
  Pose delta = Pose::Identity();
  delta.linear() = Eigen::AngleAxisd(0.061, Vec3d::UnitZ()).toRotationMatrix();
  delta.translation() = Vec3d(-0.10, 0, 0);
  const Pose start = truth * delta;
  const auto errors = [&](const Pose& p) { return PoseErrors(truth, p); };
  const auto [shift, angle] = errors(RefineOutline(board, start, depth, Camera()).camera_from_object);
  EXPECT_LT(shift, 0.003);
  EXPECT_LT(angle, 0.006);  // 0.35 degrees
  OutlineRefineOptions once;
  once.along_after_turn = false;
  const auto [shift0, angle0] = errors(RefineOutline(board, start, depth, Camera(), once).camera_from_object);
  EXPECT_GT(shift0, 0.05) << angle0;  // measured: 100 mm, 0.39 degrees
}

TEST(Outline, ThreadsGiveTheSerialResult) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  const Pose truth = BoardPose();
  const ImageF depth = Scene(board, truth);
  Pose start = truth;
  start.translation() += truth.linear() * Vec3d(0.019, -0.003, 0);
  start.linear() = start.linear() * Eigen::AngleAxisd(0.01, Vec3d::UnitZ()).toRotationMatrix();
  OutlineRefineOptions serial, threaded;
  threaded.threads = 3;
  const OutlineFit a = RefineOutline(board, start, depth, Camera(), serial);
  const OutlineFit b = RefineOutline(board, start, depth, Camera(), threaded);
  EXPECT_TRUE(a.camera_from_object.matrix() == b.camera_from_object.matrix());
  EXPECT_EQ(a.agreement, b.agreement);
  EXPECT_EQ(a.rendered, b.rendered);
  OutlineRefineOptions bad;
  bad.threads = -1;
  EXPECT_THROW(RefineOutline(board, start, depth, Camera(), bad), Error);
}

// The along evidence counts the ends that fix the board along its length: about 2 for a board
// whose two ends are seen, about 1 when a board lying across covers one end, near 0 when boards
// across cover both (the outline cannot place it: PlankDetector holds such a board back).
TEST(Outline, TheAlongEvidenceCountsTheBoardsClearEnds) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  const Pose truth = BoardPose();
  // A board across the end at +-x, lying on it (its face 22 mm nearer the camera).
  const auto across = [&](double x) {
    Pose p = truth;
    p.translation() += truth.linear() * Vec3d(x, 0, 0.022);
    p.linear() = truth.linear() * Eigen::AngleAxisd(M_PI / 2, Vec3d::UnitZ()).toRotationMatrix();
    return p;
  };
  ImageF free_ends = Scene(board, truth);
  ImageF one_end = free_ends;
  AddBoard(one_end, board, across(0.28));
  ImageF both_ends = one_end;
  AddBoard(both_ends, board, across(-0.28));
  const double two = RefineOutline(board, truth, free_ends, Camera()).along_evidence;
  const double one = RefineOutline(board, truth, one_end, Camera()).along_evidence;
  const double none = RefineOutline(board, truth, both_ends, Camera()).along_evidence;
  EXPECT_GT(two, 1.6);
  EXPECT_LT(two, 2.6);
  EXPECT_GT(one, 0.6);
  EXPECT_LT(one, 1.4);
  EXPECT_LT(none, 0.3);
  EXPECT_GE(none, 0.0);
  // Not measured without a slide.
  OutlineRefineOptions off;
  off.evidence_shift = 0;
  off.min_along_evidence = 0;
  EXPECT_EQ(RefineOutline(board, truth, free_ends, Camera(), off).along_evidence, -1.0);
  off.min_along_evidence = 0.3;  // a threshold on what is not measured
  EXPECT_NE(off.Check(), "");
  OutlineRefineOptions bad;
  bad.min_along_evidence = 3;
  EXPECT_NE(bad.Check(), "");
}

TEST(Outline, BadInputIsRefused) {
  const Mesh board = Box(0.6f, 0.1f, 0.02f);
  ImageF small(320, 240, 1, 1.0f);
  EXPECT_THROW(RefineOutline(board, BoardPose(), small, Camera()), Error);
  OutlineRefineOptions o;
  o.fine_step = 0;
  EXPECT_THROW(RefineOutline(board, BoardPose(), Scene(board, BoardPose()), Camera(), o), Error);
  // Behind the camera: the input pose comes back untouched.
  Pose behind = BoardPose();
  behind.translation().z() = -1;
  const OutlineFit fit = RefineOutline(board, behind, Scene(board, BoardPose()), Camera());
  EXPECT_EQ(fit.rendered, 0);
  EXPECT_TRUE(fit.camera_from_object.isApprox(behind));
}

}  // namespace
}  // namespace pickpose
