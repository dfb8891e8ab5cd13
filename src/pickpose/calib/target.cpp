#include "pickpose/calib/target.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

// Mean grey level of a (2 r + 1)^2 window around a pixel (clamped to the image).
double MeanGrey(const cv::Mat& grey, const Vec2d& p, int r) {
  const int u0 = static_cast<int>(std::lround(p.x())), v0 = static_cast<int>(std::lround(p.y()));
  double sum = 0;
  int n = 0;
  for (int v = v0 - r; v <= v0 + r; ++v)
    for (int u = u0 - r; u <= u0 + r; ++u) {
      if (u < 0 || v < 0 || u >= grey.cols || v >= grey.rows) continue;
      sum += grey.at<std::uint8_t>(v, u);
      ++n;
    }
  return n > 0 ? sum / n : -1;
}

}  // namespace

std::string CalibrationTarget::Check() const {
  if (cols < 2 || rows < 2) return "a chessboard needs at least 2 x 2 inner corners";
  if (cols > 200 || rows > 200) return "more than 200 inner corners along a side";
  if (!(square > 0) || !std::isfinite(square) || square > 1.0)
    return "square must be a positive size in metres (at most 1 m)";
  if ((cols + rows) % 2 == 0)
    return "cols + rows must be odd (e.g. 9 x 6): otherwise the board looks the same turned by 180 degrees "
           "and its corners cannot be ordered";
  return {};
}

std::vector<Vec3d> CalibrationTarget::Corners() const {
  std::vector<Vec3d> corners;
  corners.reserve(static_cast<std::size_t>(cols) * rows);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) corners.emplace_back(c * square, r * square, 0.0);
  return corners;
}

std::string CalibrationTarget::ToString() const {
  std::ostringstream out;
  out << "chessboard:" << cols << "x" << rows << ":" << square;
  return out.str();
}

CalibrationTarget ParseTarget(const std::string& spec) {
  const std::string usage = "expected chessboard:COLSxROWS:SQUARE_M, e.g. chessboard:9x6:0.03";
  const auto first = spec.find(':');
  const auto second = first == std::string::npos ? std::string::npos : spec.find(':', first + 1);
  Require(second != std::string::npos, "target '", spec, "': ", usage);
  const std::string kind = spec.substr(0, first);
  Require(kind == "chessboard", "target '", spec, "': unknown kind '", kind, "' (known: chessboard)");
  const std::string size = spec.substr(first + 1, second - first - 1);
  const std::string square = spec.substr(second + 1);
  CalibrationTarget t;
  try {
    const auto x = size.find('x');
    Require(x != std::string::npos, "target '", spec, "': ", usage);
    std::size_t used = 0;
    t.cols = std::stoi(size.substr(0, x), &used);
    Require(used == x, "target '", spec, "': ", usage);
    t.rows = std::stoi(size.substr(x + 1), &used);
    Require(used == size.size() - x - 1, "target '", spec, "': ", usage);
    t.square = std::stod(square, &used);
    Require(used == square.size(), "target '", spec, "': ", usage);
  } catch (const std::logic_error&) {  // stoi / stod: not a number, out of range
    Fail("target '", spec, "': ", usage);
  }
  const std::string why = t.Check();
  Require(why.empty(), "target '", spec, "': ", why);
  return t;
}

ImageU8 RenderTargetImage(const CalibrationTarget& target, int px_per_square, double margin_squares) {
  RequireValid(target, "RenderTargetImage");
  Require(px_per_square >= 4 && margin_squares >= 0, "RenderTargetImage: px_per_square >= 4 and margin >= 0 needed");
  const int margin = static_cast<int>(std::lround(margin_squares * px_per_square));
  const int w = (target.cols + 1) * px_per_square + 2 * margin;
  const int h = (target.rows + 1) * px_per_square + 2 * margin;
  ImageU8 image(w, h, 3, 255);
  for (int v = margin; v < h - margin; ++v)
    for (int u = margin; u < w - margin; ++u) {
      const int i = (u - margin) / px_per_square, j = (v - margin) / px_per_square;
      if ((i + j) % 2 == 0)  // square (0, 0), outside corner (0, 0), is black
        for (int ch = 0; ch < 3; ++ch) image.At(u, v, ch) = 0;
    }
  return image;
}

std::string CornerDetectionOptions::Check() const {
  if (detector != "sb" && detector != "classic") return "detector must be sb or classic, not '" + detector + "'";
  if (subpix_half_window < 1 || subpix_half_window > 50) return "subpix_half_window must be in 1..50 px";
  return {};
}

TargetObservation DetectTarget(const ImageU8& image, const CalibrationTarget& target,
                               const CornerDetectionOptions& options) {
  RequireValid(target, "DetectTarget: target");
  RequireValid(options, "DetectTarget: options");
  Require(!image.Empty() && (image.channels == 1 || image.channels == 3 || image.channels == 4) &&
              image.data.size() == static_cast<std::size_t>(image.width) * image.height * image.channels,
          "DetectTarget: the image must be a non-empty grey, RGB or RGBA image");
  const int type = image.channels == 1 ? CV_8UC1 : image.channels == 3 ? CV_8UC3 : CV_8UC4;
  const cv::Mat wrapped(image.height, image.width, type, const_cast<std::uint8_t*>(image.data.data()));
  cv::Mat grey;
  if (image.channels == 1) grey = wrapped.clone();
  else cv::cvtColor(wrapped, grey, image.channels == 3 ? cv::COLOR_RGB2GRAY : cv::COLOR_RGBA2GRAY);

  const cv::Size pattern(target.cols, target.rows);
  std::vector<cv::Point2f> found;
  bool ok = false;
  if (options.detector == "sb") {
    ok = cv::findChessboardCornersSB(grey, pattern, found, cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY);
  } else {
    ok = cv::findChessboardCorners(grey, pattern, found, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    if (ok) {
      const int r = options.subpix_half_window;
      cv::cornerSubPix(grey, found, cv::Size(r, r), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
    }
  }
  TargetObservation obs;
  if (!ok || found.size() != static_cast<std::size_t>(target.cols) * target.rows) return obs;

  // OpenCV returns the grid row by row, but starting from any of its four corners. Of the four
  // orderings (flip columns, flip rows), keep those where the image of target x cross y points
  // into the image (a camera sees the printed side), then the one whose corner 0 has the black
  // square outside it.
  const int cols = target.cols, rows = target.rows;
  auto at = [&](int r, int c, bool flip_r, bool flip_c) {
    const int rr = flip_r ? rows - 1 - r : r, cc = flip_c ? cols - 1 - c : c;
    const cv::Point2f& p = found[static_cast<std::size_t>(rr) * cols + cc];
    return Vec2d(p.x, p.y);
  };
  double best_contrast = -1e9;
  bool best_r = false, best_c = false;
  for (int k = 0; k < 4; ++k) {
    const bool fr = (k & 1) != 0, fc = (k & 2) != 0;
    const Vec2d o = at(0, 0, fr, fc);
    const Vec2d dx = (at(0, cols - 1, fr, fc) - o) / (cols - 1);
    const Vec2d dy = (at(rows - 1, 0, fr, fc) - o) / (rows - 1);
    if (dx.x() * dy.y() - dx.y() * dy.x() <= 0) continue;  // mirrored ordering
    // Square centres next to corner 0 from its neighbours (local, so perspective barely matters).
    const Vec2d ex = at(0, 1, fr, fc) - o, ey = at(1, 0, fr, fc) - o;
    const Vec2d outside = o - 0.5 * ex - 0.5 * ey;  // the black square (-1/2, -1/2)
    const Vec2d beside = o + 0.5 * ex - 0.5 * ey;   // its white neighbour (+1/2, -1/2)
    const int r = std::max(1, static_cast<int>(0.15 * std::min(ex.norm(), ey.norm())));
    const double contrast = MeanGrey(grey, beside, r) - MeanGrey(grey, outside, r);
    if (contrast > best_contrast) {
      best_contrast = contrast;
      best_r = fr;
      best_c = fc;
    }
  }
  if (best_contrast <= 0) return obs;  // no ordering has the black square where it belongs
  obs.found = true;
  obs.corners.reserve(found.size());
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) obs.corners.push_back(at(r, c, best_r, best_c));
  return obs;
}

TargetPose EstimateTargetPose(const std::vector<Vec2d>& corners, const CalibrationTarget& target,
                              const Intrinsics& intrinsics) {
  RequireValid(target, "EstimateTargetPose: target");
  RequireValid(intrinsics, "EstimateTargetPose: intrinsics");
  const std::vector<Vec3d> model = target.Corners();
  Require(corners.size() == model.size(), "EstimateTargetPose: ", corners.size(), " corners for a ", target.cols, " x ",
          target.rows, " target (", model.size(), " expected)");
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> pixels;
  for (std::size_t i = 0; i < model.size(); ++i) {
    Require(std::isfinite(corners[i].x()) && std::isfinite(corners[i].y()), "EstimateTargetPose: corner ", i,
            " is not finite");
    object.emplace_back(model[i].x(), model[i].y(), model[i].z());
    pixels.emplace_back(corners[i].x(), corners[i].y());
  }
  const cv::Mat K =
      (cv::Mat_<double>(3, 3) << intrinsics.fx, 0, intrinsics.cx, 0, intrinsics.fy, intrinsics.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  bool ok = false;
  try {
    ok = cv::solvePnP(object, pixels, K, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE);
    if (ok) cv::solvePnPRefineLM(object, pixels, K, cv::noArray(), rvec, tvec);
  } catch (const cv::Exception& e) {
    Fail("EstimateTargetPose: solvePnP failed: ", e.what());
  }
  Require(ok, "EstimateTargetPose: solvePnP found no pose");
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Mat3d rotation;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rotation(i, j) = R.at<double>(i, j);
  TargetPose result;
  result.camera_from_target =
      MakePose(Orthonormalize(rotation), Vec3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  double sum = 0;
  for (std::size_t i = 0; i < model.size(); ++i)
    sum += (intrinsics.Project(result.camera_from_target * model[i]) - corners[i]).squaredNorm();
  result.reprojection_rms_px = std::sqrt(sum / static_cast<double>(model.size()));
  return result;
}

}  // namespace pickpose
