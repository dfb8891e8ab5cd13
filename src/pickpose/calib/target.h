// pickpose/calib/target.h: a calibration target (chessboard), its corners in images, its pose.
//
// Target frame (metres): origin at the first inner corner, x along a row of inner corners
// (`cols` of them), y along a column (`rows`), z = x cross y pointing into the board, away from a
// camera that sees the printed side (OpenCV's convention). Inner corner (c, r) lies at
// (c * square, r * square, 0). The square outside corner (0, 0), at (-square/2, -square/2), is
// black; with cols + rows odd the square outside the last corner is white, which tells the two
// 180-degree orderings apart (Check() asks for it).
// OpenCV (findChessboardCornersSB, cornerSubPix, solvePnP) appears only in target.cpp.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct CalibrationTarget {
  int cols = 9;           // inner corners along the target's x
  int rows = 6;           // inner corners along the target's y
  double square = 0.03;   // m: side of a square
  // Empty when valid, else what is wrong (sizes, or a board symmetric under 180 degrees).
  std::string Check() const;
  // Corner positions in the target frame, row by row (index r * cols + c), metres.
  std::vector<Vec3d> Corners() const;
  // "chessboard:9x6:0.03"
  std::string ToString() const;
};

// Parses "chessboard:COLSxROWS:SQUARE_M" (e.g. "chessboard:9x6:0.03"); throws Error naming the
// text and the problem.
CalibrationTarget ParseTarget(const std::string& spec);

// The printed board as seen from the front: pixel (u, v) covers target (x, y) with x right and
// y down; `px_per_square` pixels per square and a white margin of `margin_squares` squares
// around the (cols + 1) x (rows + 1) squares. RGB. Target point (x, y) is at pixel
// ((x / square + 1 + margin) * px_per_square - 0.5, same for y): pixel centres at integers.
ImageU8 RenderTargetImage(const CalibrationTarget& target, int px_per_square, double margin_squares = 1.0);

struct CornerDetectionOptions {
  // "sb": cv::findChessboardCornersSB (Duda & Frese 2018, sub-pixel by itself);
  // "classic": cv::findChessboardCorners + cv::cornerSubPix.
  std::string detector = "sb";
  int subpix_half_window = 5;      // px: half size of cornerSubPix's window (classic)
  template <class V> void Visit(V& v) {
    v("detector", detector, "-", "corner detector: sb (findChessboardCornersSB) or classic (+ cornerSubPix)");
    v("subpix_half_window", subpix_half_window, "px", "half window of cornerSubPix (classic detector)");
  }
  std::string Check() const;
};

struct TargetObservation {
  bool found = false;
  std::vector<Vec2d> corners;  // px, in the order of CalibrationTarget::Corners(); empty when not found
};

// Finds the inner corners in an RGB or grey image and orders them as the target's corners
// (the two mirrored orderings are ruled out by the sign of the projected x cross y, the two
// rotated ones by the black square outside corner 0). Not finding the board is not an error
// (found = false); a bad image or options are.
TargetObservation DetectTarget(const ImageU8& image, const CalibrationTarget& target,
                               const CornerDetectionOptions& options = {});

struct TargetPose {
  Pose camera_from_target = Pose::Identity();
  double reprojection_rms_px = 0;  // px: RMS distance of the reprojected corners to the detected ones
};

// camera_from_target from the detected corners (cv::solvePnP, IPPE for the planar start, then
// Levenberg-Marquardt on the reprojection error). Intrinsics without distortion (rectified
// images, as everywhere in pickpose). Throws Error for a count that does not match the target.
TargetPose EstimateTargetPose(const std::vector<Vec2d>& corners, const CalibrationTarget& target,
                              const Intrinsics& intrinsics);

}  // namespace pickpose
