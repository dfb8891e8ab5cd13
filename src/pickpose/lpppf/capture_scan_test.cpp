// Tests of the capture scan (capture_scan.h): a board rendered into a synthetic RGB-D capture
// with its texture is taught back from its four top-face corners, and its texture is painted
// back from the capture; bad input is refused with a message.
#include "pickpose/lpppf/capture_scan.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/lpppf/test_board.h"

namespace pickpose {
namespace {

Intrinsics Camera() { return TestBoardCamera(); }

// The board 0.6 m below a camera looking down, turned 25 degrees about its normal and tilted
// 15 degrees, on a floor 0.1 m below it.
Pose BoardPose() {
  Pose p = Pose::Identity();
  p.linear() = (Eigen::AngleAxisd(M_PI, Vec3d::UnitX()) * Eigen::AngleAxisd(0.26, Vec3d::UnitY()) *
                Eigen::AngleAxisd(0.44, Vec3d::UnitZ()))
                   .toRotationMatrix();
  p.translation() = Vec3d(0.015, -0.02, 0.6);
  return p;
}

RgbdFrame Capture(const Mesh& board, const Pose& camera_from_board) {
  return TexturedBoardCapture(board, camera_from_board, Camera(), 0.72f);
}

std::array<Vec2d, 4> TopCorners(const Pose& camera_from_board) {
  const Vec3d corners[4] = {{-0.15, -0.05, 0.01}, {0.15, -0.05, 0.01}, {0.15, 0.05, 0.01}, {-0.15, 0.05, 0.01}};
  std::array<Vec2d, 4> px;
  for (int i = 0; i < 4; ++i) px[i] = Camera().Project(camera_from_board * corners[i]);
  return px;
}

TEST(CaptureScan, TheTopFaceCornersGiveTheBoardsPose) {
  const Mesh board = TexturedBoard(3);
  const Pose truth = BoardPose();
  const RgbdFrame frame = Capture(board, truth);
  const std::array<Vec2d, 4> corners = TopCorners(truth);
  for (bool reversed : {false, true}) {
    std::array<Vec2d, 4> c = corners;
    if (reversed) std::reverse(c.begin(), c.end());
    const TaughtPose taught = PoseFromTopFaceCorners(board, frame, c);
    EXPECT_NEAR(taught.measured_size[0], 0.3, 0.003);
    EXPECT_NEAR(taught.measured_size[1], 0.1, 0.003);
    EXPECT_LT(taught.plane_rms, 5e-4);
    const Mat3d& r = taught.camera_from_object.linear();
    // The up axis and the long axis (up to its sign: a box's turn by pi) agree within 1 degree.
    EXPECT_GT(r.col(2).dot(truth.linear().col(2)), std::cos(M_PI / 180));
    EXPECT_GT(std::abs(r.col(0).dot(truth.linear().col(0))), std::cos(M_PI / 180));
    EXPECT_NEAR(r.determinant(), 1.0, 1e-9);
    EXPECT_LT((taught.camera_from_object.translation() - truth.translation()).norm(), 0.002) << reversed;
  }
}

TEST(CaptureScan, TheTexturePaintedFromTheCaptureIsTheBoards) {
  const Mesh board = TexturedBoard(3);
  const Pose truth = BoardPose();
  const RgbdFrame frame = Capture(board, truth);
  Mesh blank = board;
  blank.texture = ImageU8();
  CaptureTextureOptions o;
  o.texture_size = 300;
  const CaptureTexture scan = TextureFromCapture(blank, truth, frame, o);
  ASSERT_EQ(scan.mesh.texture.width, 300);
  ASSERT_TRUE(scan.mesh.HasTexture());
  ASSERT_EQ(scan.mesh.texture.channels, 4);
  int opaque = 0;
  for (int i = 0; i < 300 * 300; ++i) opaque += scan.mesh.texture.data[4 * i + 3] == 255;
  EXPECT_EQ(opaque, scan.texels_seen);
  // The top face (300 x 100 texels of the board's own 300 x 120 layout, here 300 x 250 of a
  // square 300 texture) is seen; the side faces are seen at most in part; the bottom never.
  EXPECT_GT(scan.texels_seen, 0.8 * 300 * 250);
  double diff = 0;
  int n = 0;
  for (int y = 5; y < 245; ++y)
    for (int x = 5; x < 295; ++x) {
      const int ty = y * 120 / 300;  // the same uv in the board's texture
      diff += std::abs(scan.mesh.texture.At(x, y, 1) - board.texture.At(x, ty, 1));  // channel G
      ++n;
    }
  EXPECT_LT(diff / n, 6.0) << scan.texels_seen;  // resampling blur only
  // A pose 5 cm nearer the camera than the board sees none of it.
  Pose wrong = truth;
  wrong.translation().z() -= 0.05;
  try {
    TextureFromCapture(blank, wrong, frame, o);
    FAIL() << "a pose off the measured depth was painted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no texel"), std::string::npos) << e.what();
  }
}

TEST(CaptureScan, BadInputIsRefusedByName) {
  const Mesh board = TexturedBoard(3);
  const RgbdFrame frame = Capture(board, BoardPose());
  std::array<Vec2d, 4> c = TopCorners(BoardPose());
  auto refused = [&](const Mesh& m, const RgbdFrame& f, const std::array<Vec2d, 4>& corners, const std::string& word) {
    try {
      PoseFromTopFaceCorners(m, f, corners);
      ADD_FAILURE() << "accepted; expected an error naming '" << word << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
  };
  std::array<Vec2d, 4> outside = c;
  outside[2] = Vec2d(700, 10);
  refused(board, frame, outside, "outside");
  std::array<Vec2d, 4> crossed = c;
  std::swap(crossed[1], crossed[2]);
  refused(board, frame, crossed, "convex");
  Mesh doubled = board;
  for (Vec3f& v : doubled.vertices) v *= 2.0f;
  refused(doubled, frame, c, "model's largest face");
  RgbdFrame empty = frame;
  for (float& z : empty.depth.data) z = std::nanf("");
  refused(board, empty, c, "depth points");
  Mesh no_uvs = board;
  no_uvs.uvs.clear();
  EXPECT_THROW(TextureFromCapture(no_uvs, BoardPose(), frame), Error);
  RgbdFrame grey = frame;
  grey.color = ImageU8();
  EXPECT_THROW(TextureFromCapture(board, BoardPose(), grey), Error);
  CaptureTextureOptions bad;
  bad.texture_size = 4;
  EXPECT_THROW(TextureFromCapture(board, BoardPose(), frame, bad), Error);
}

}  // namespace
}  // namespace pickpose
