// Tests of the appearance check (appearance.h) on a synthetic capture of a textured board:
// the NCC is high at the true pose and low beside it, the in-plane search brings a shifted and
// turned pose back, texels of unknown colour give no samples, bad options are refused.
#include "pickpose/lpppf/appearance.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/learn/patch.h"
#include "pickpose/lpppf/test_board.h"

namespace pickpose {
namespace {

Intrinsics Camera() { return TestBoardCamera(); }

// TexturedBoard with its top face printed like a carton: plain, with a label (a dark frame
// around text-like bars) and a barcode, nothing periodic.
Mesh PrintedBoard() {
  Mesh m = TexturedBoard(5);
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 300; ++x) {
      int g = 185;
      if (x >= 40 && x < 110 && y >= 20 && y < 60 && (x < 43 || x >= 107 || y < 23 || y >= 57)) g = 60;  // label frame
      if (x >= 50 && x < 100 && y >= 30 && y < 50 && ((x * 7 + y / 5 * 3) % 11 < 4)) g = 80;        // its text
      if (x >= 170 && x < 230 && y >= 55 && y < 85 && ((x * x) % 13 < 6)) g = 40;                  // barcode
      for (int c = 0; c < 3; ++c) m.texture.At(x, y, c) = static_cast<std::uint8_t>(g);
    }
  return m;
}

Pose BoardPose() {
  Pose p = Pose::Identity();
  p.linear() = (Eigen::AngleAxisd(M_PI, Vec3d::UnitX()) * Eigen::AngleAxisd(0.2, Vec3d::UnitY()) *
                Eigen::AngleAxisd(0.6, Vec3d::UnitZ()))
                   .toRotationMatrix();
  p.translation() = Vec3d(-0.01, 0.02, 0.55);
  return p;
}

// The board's pose moved in its own plane: dx, dy along its x and y, turned about its z.
Pose Moved(const Pose& p, double dx, double dy, double turn) {
  Pose q = p;
  q.translate(Vec3d(dx, dy, 0));
  q.rotate(Eigen::AngleAxisd(turn, Vec3d::UnitZ()));
  return q;
}

TEST(Appearance, TheTruePoseCorrelatesAndAShiftedOneDoesNot) {
  const Mesh board = PrintedBoard();
  const RgbdFrame frame = TexturedBoardCapture(board, BoardPose(), Camera(), 0.65f);
  const ImageF grey = GreyImage(frame.color);
  const AppearanceModel model = MakeAppearanceModel(board, 0.003);
  int seen = 0;
  const double truth = AppearanceNcc(model, BoardPose(), grey, frame.depth, frame.intrinsics, 0.01, &seen);
  EXPECT_GT(truth, 0.9);
  EXPECT_GT(seen, 2000);
  // 12 mm along the board.
  const double shifted = AppearanceNcc(model, Moved(BoardPose(), 0.012, 0, 0), grey, frame.depth, frame.intrinsics, 0.01);
  EXPECT_LT(shifted, truth - 0.3);
}

TEST(Appearance, TheInPlaneSearchBringsAShiftedAndTurnedPoseBack) {
  const Mesh board = PrintedBoard();
  const Pose truth = BoardPose();
  const RgbdFrame frame = TexturedBoardCapture(board, truth, Camera(), 0.65f);
  const ImageF grey = GreyImage(frame.color);
  const AppearanceModel model = MakeAppearanceModel(board, 0.003);
  AppearanceOptions o;
  o.enabled = true;
  const Pose start = Moved(truth, -0.014, 0.009, 0.12);  // 14 and 9 mm, 7 degrees
  const AppearanceFit fit = RefineAppearance(model, start, grey, frame.depth, frame.intrinsics, o);
  EXPECT_GT(fit.ncc, fit.initial + 0.3);
  // Back to the fine grid's resolution (1.5 mm, 1 degree).
  EXPECT_LT((fit.camera_from_object.translation() - truth.translation()).norm(), 0.002);
  const double turn = Eigen::AngleAxisd(fit.camera_from_object.linear().transpose() * truth.linear()).angle();
  EXPECT_LT(turn, 1.5 * M_PI / 180);
}

TEST(Appearance, UnknownTexelsGiveNoSamplesAndBadOptionsAreRefused) {
  Mesh board = TexturedBoard(5);
  // RGBA with the top face's left half unknown (alpha 0).
  ImageU8 rgba(board.texture.width, board.texture.height, 4, 255);
  for (int y = 0; y < rgba.height; ++y)
    for (int x = 0; x < rgba.width; ++x) {
      for (int c = 0; c < 3; ++c) rgba.At(x, y, c) = board.texture.At(x, y, c);
      if (x < rgba.width / 2 && y < 100) rgba.At(x, y, 3) = 0;
    }
  board.texture = rgba;
  const AppearanceModel model = MakeAppearanceModel(board, 0.003);
  int left = 0, right = 0;  // top-face samples either side of its middle (x = 0: u = 0.5)
  for (std::size_t i = 0; i < model.points.size(); ++i)
    if (model.normals[i].z() > 0.9f) (model.points[i].x() < -0.003f ? left : right) += 1;
  EXPECT_EQ(left, 0);
  EXPECT_NEAR(right, 0.15 * 0.1 / (0.003 * 0.003), 600);  // half the top face at 3 mm
  for (auto bad : {+[](AppearanceOptions& o) { o.min_ncc = 2; }, +[](AppearanceOptions& o) { o.sample_spacing = 0; },
                   +[](AppearanceOptions& o) { o.shift_step = 0; }, +[](AppearanceOptions& o) { o.detections = 0; },
                   +[](AppearanceOptions& o) { o.search_shift = 0.5, o.shift_step = 0.001; }}) {
    AppearanceOptions o;
    bad(o);
    EXPECT_FALSE(o.Check().empty());
  }
  Mesh plain = board;
  plain.texture = ImageU8();
  EXPECT_THROW(MakeAppearanceModel(plain, 0.003), Error);
}

}  // namespace
}  // namespace pickpose
