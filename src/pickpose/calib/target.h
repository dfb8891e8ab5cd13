// pickpose/calib/target.h: a calibration target (chessboard or ChArUco), its corners in images, its pose.
//
// Target frame (metres): origin at the first inner corner, x along a row of inner corners
// (`cols` of them), y along a column (`rows`), z = x cross y pointing into the board, away from a
// camera that sees the printed side (OpenCV's convention). Inner corner (c, r) lies at
// (c * square, r * square, 0) and has index r * cols + c. The square outside corner (0, 0), at
// (-square/2, -square/2), is black. A chessboard needs cols + rows odd: then the square outside
// the last corner is white, which tells the two 180-degree orderings apart (Check() asks for it).
// A ChArUco board (OpenCV contrib's aruco, Garrido-Jurado et al. 2014) carries markers in its
// white squares: corners are identified by the markers, so any size works and a board partly out
// of view still gives its visible corners; its corner ids are the indices above (OpenCV's
// CharucoBoard ids, whose frame is ours shifted by one square).
// OpenCV (findChessboardCornersSB, cornerSubPix, aruco, solvePnP) appears only in target.cpp.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct CalibrationTarget {
  std::string kind = "chessboard";          // "chessboard" or "charuco"
  int cols = 9;                             // inner corners along the target's x
  int rows = 6;                             // inner corners along the target's y
  double square = 0.03;                     // m: side of a square
  double marker = 0;                        // m: ChArUco marker side (below square)
  std::string dictionary = "DICT_5X5_100";  // ChArUco: OpenCV's predefined dictionary
                                            // (DICT_4X4_50 ... DICT_7X7_1000)
  // Empty when valid, else what is wrong (sizes, a chessboard symmetric under 180 degrees, a
  // ChArUco board with too few markers in its dictionary or a build without OpenCV's aruco).
  std::string Check() const;
  // Corner positions in the target frame, row by row (index r * cols + c), metres.
  std::vector<Vec3d> Corners() const;
  // "chessboard:9x6:0.03", "charuco:9x6:0.03:0.022:DICT_5X5_100"
  std::string ToString() const;
};

// Whether this build has OpenCV's aruco module (ChArUco targets).
bool CharucoAvailable();

// Parses "chessboard:COLSxROWS:SQUARE_M" (e.g. "chessboard:9x6:0.03") or
// "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]" (COLSxROWS: inner corners, i.e. squares - 1);
// throws Error naming the text and the problem.
CalibrationTarget ParseTarget(const std::string& spec);

// The printed board as seen from the front (ChArUco: drawn by OpenCV's CharucoBoard::draw):
// pixel (u, v) covers target (x, y) with x right and y down; `px_per_square` pixels per square
// and a white margin of `margin_squares` squares around the (cols + 1) x (rows + 1) squares. RGB. Target point (x, y) is at pixel
// ((x / square + 1 + margin) * px_per_square - 0.5, same for y): pixel centres at integers.
ImageU8 RenderTargetImage(const CalibrationTarget& target, int px_per_square, double margin_squares = 1.0);

struct CornerDetectionOptions {
  // "sb": cv::findChessboardCornersSB (Duda & Frese 2018, sub-pixel by itself);
  // "classic": cv::findChessboardCorners + cv::cornerSubPix.
  std::string detector = "sb";
  int subpix_half_window = 5;      // px: half size of cornerSubPix's window (classic)
  int min_corners = 6;             // ChArUco: fewer interpolated corners count as not found
  template <class V> void Visit(V& v) {
    v("detector", detector, "-", "corner detector: sb (findChessboardCornersSB) or classic (+ cornerSubPix)");
    v("subpix_half_window", subpix_half_window, "px", "half window of cornerSubPix (classic detector)");
    v("min_corners", min_corners, "-", "ChArUco: fewest corners for a usable view");
  }
  std::string Check() const;
};

struct TargetObservation {
  bool found = false;
  std::vector<Vec2d> corners;  // px; empty when not found
  std::vector<int> ids;        // index into CalibrationTarget::Corners() of each corner (increasing;
                               // a chessboard: all of them, 0..cols*rows-1)
};

// Finds the inner corners in an RGB or grey image. A chessboard's are ordered as the target's
// corners (the two mirrored orderings are ruled out by the sign of the projected x cross y, the
// two rotated ones by the black square outside corner 0); a ChArUco board's are the corners
// next to detected markers (cv::aruco::interpolateCornersCharuco), at least min_corners. Not
// finding the board is not an error (found = false); a bad image or options are.
TargetObservation DetectTarget(const ImageU8& image, const CalibrationTarget& target,
                               const CornerDetectionOptions& options = {});

struct TargetPose {
  Pose camera_from_target = Pose::Identity();
  double reprojection_rms_px = 0;  // px: RMS distance of the reprojected corners to the detected ones
};

// camera_from_target from the detected corners (cv::solvePnP, IPPE for the planar start, then
// Levenberg-Marquardt on the reprojection error). Intrinsics without distortion (rectified
// images, as everywhere in pickpose). Throws Error for fewer than 4 corners, ids out of range or
// counts that do not match.
TargetPose EstimateTargetPose(const TargetObservation& observation, const CalibrationTarget& target,
                              const Intrinsics& intrinsics);
// The same for a full grid (corners in CalibrationTarget::Corners() order).
TargetPose EstimateTargetPose(const std::vector<Vec2d>& corners, const CalibrationTarget& target,
                              const Intrinsics& intrinsics);

}  // namespace pickpose
