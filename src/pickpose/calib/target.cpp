#include "pickpose/calib/target.h"

#include <algorithm>
#include <map>
#include <cmath>
#include <sstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#ifdef PICKPOSE_CALIB_CHARUCO
#include <opencv2/aruco/charuco.hpp>
#endif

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

// OpenCV's predefined dictionaries by name, with their marker counts.
struct DictionaryName {
  const char* name;
  int id;
  int markers;
};
constexpr DictionaryName kDictionaries[] = {
    {"DICT_4X4_50", 0, 50},    {"DICT_4X4_100", 1, 100},   {"DICT_4X4_250", 2, 250},   {"DICT_4X4_1000", 3, 1000},
    {"DICT_5X5_50", 4, 50},    {"DICT_5X5_100", 5, 100},   {"DICT_5X5_250", 6, 250},   {"DICT_5X5_1000", 7, 1000},
    {"DICT_6X6_50", 8, 50},    {"DICT_6X6_100", 9, 100},   {"DICT_6X6_250", 10, 250},  {"DICT_6X6_1000", 11, 1000},
    {"DICT_7X7_50", 12, 50},   {"DICT_7X7_100", 13, 100},  {"DICT_7X7_250", 14, 250},  {"DICT_7X7_1000", 15, 1000},
};
const DictionaryName* FindDictionary(const std::string& name) {
  for (const auto& d : kDictionaries)
    if (name == d.name) return &d;
  return nullptr;
}

#ifdef PICKPOSE_CALIB_CHARUCO
// OpenCV's board: squares = inner corners + 1; its frame is the target frame shifted by one square.
cv::Ptr<cv::aruco::CharucoBoard> MakeCharucoBoard(const CalibrationTarget& t) {
  const auto dictionary = cv::aruco::getPredefinedDictionary(FindDictionary(t.dictionary)->id);
  return cv::aruco::CharucoBoard::create(t.cols + 1, t.rows + 1, static_cast<float>(t.square),
                                         static_cast<float>(t.marker), dictionary);
}
#endif

}  // namespace

bool CharucoAvailable() {
#ifdef PICKPOSE_CALIB_CHARUCO
  return true;
#else
  return false;
#endif
}

std::string CalibrationTarget::Check() const {
  if (cols < 2 || rows < 2) return "a chessboard needs at least 2 x 2 inner corners";
  if (cols > 200 || rows > 200) return "more than 200 inner corners along a side";
  if (!(square > 0) || !std::isfinite(square) || square > 1.0)
    return "square must be a positive size in metres (at most 1 m)";
  if (kind == "chessboard") {
    if ((cols + rows) % 2 == 0)
      return "cols + rows must be odd (e.g. 9 x 6): otherwise the board looks the same turned by 180 degrees "
             "and its corners cannot be ordered";
    return {};
  }
  if (kind != "charuco") return "kind must be chessboard or charuco, not '" + kind + "'";
  if (!CharucoAvailable()) return "ChArUco targets need OpenCV's aruco module (libopencv-contrib-dev), absent from this build";
  if (!(marker > 0 && marker < square)) return "the ChArUco marker side must be positive and below the square side";
  const DictionaryName* d = FindDictionary(dictionary);
  if (!d) return "unknown ArUco dictionary '" + dictionary + "' (known: DICT_4X4_50 ... DICT_7X7_1000)";
  const int markers = ((cols + 1) * (rows + 1)) / 2;
  if (markers > d->markers)
    return "the board needs " + std::to_string(markers) + " markers but " + dictionary + " has " +
           std::to_string(d->markers);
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
  out << kind << ":" << cols << "x" << rows << ":" << square;
  if (kind == "charuco") out << ":" << marker << ":" << dictionary;
  return out.str();
}

CalibrationTarget ParseTarget(const std::string& spec) {
  const std::string usage =
      "expected chessboard:COLSxROWS:SQUARE_M (e.g. chessboard:9x6:0.03) or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] "
      "(e.g. charuco:9x6:0.03:0.022:DICT_5X5_100), COLSxROWS counting inner corners";
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const auto colon = spec.find(':', start);
    parts.push_back(spec.substr(start, colon == std::string::npos ? std::string::npos : colon - start));
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  CalibrationTarget t;
  t.kind = parts[0];
  Require(t.kind == "chessboard" || t.kind == "charuco", "target '", spec, "': unknown kind '", t.kind,
          "' (known: chessboard, charuco)");
  const bool charuco = t.kind == "charuco";
  Require(charuco ? (parts.size() == 4 || parts.size() == 5) : parts.size() == 3, "target '", spec, "': ", usage);
  auto number = [&](const std::string& text) {
    std::size_t used = 0;
    double value = 0;
    try {
      value = std::stod(text, &used);
    } catch (const std::logic_error&) {  // not a number, out of range
      used = 0;
    }
    Require(used > 0 && used == text.size(), "target '", spec, "': '", text, "' is not a number; ", usage);
    return value;
  };
  const std::string& size = parts[1];
  const auto x = size.find('x');
  Require(x != std::string::npos && x > 0 && x + 1 < size.size(), "target '", spec, "': ", usage);
  const double cols = number(size.substr(0, x)), rows = number(size.substr(x + 1));
  Require(cols == std::floor(cols) && rows == std::floor(rows) && cols < 1e4 && rows < 1e4, "target '", spec,
          "': COLS and ROWS must be whole numbers; ", usage);
  t.cols = static_cast<int>(cols);
  t.rows = static_cast<int>(rows);
  t.square = number(parts[2]);
  if (charuco) {
    t.marker = number(parts[3]);
    if (parts.size() == 5) t.dictionary = parts[4];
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
#ifdef PICKPOSE_CALIB_CHARUCO
  if (target.kind == "charuco") {
    cv::Mat drawn;
    MakeCharucoBoard(target)->draw(cv::Size(w, h), drawn, margin, 1);
    Require(drawn.cols == w && drawn.rows == h && drawn.type() == CV_8UC1, "RenderTargetImage: unexpected board image");
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u)
        for (int ch = 0; ch < 3; ++ch) image.At(u, v, ch) = drawn.at<std::uint8_t>(v, u);
    return image;
  }
#endif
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
  if (min_corners < 4) return "min_corners must be at least 4 (a planar pose needs 4 points)";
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

  TargetObservation obs;
#ifdef PICKPOSE_CALIB_CHARUCO
  if (target.kind == "charuco") {
    const auto board = MakeCharucoBoard(target);
    std::vector<std::vector<cv::Point2f>> marker_corners;
    std::vector<int> marker_ids;
    cv::aruco::detectMarkers(grey, board->dictionary, marker_corners, marker_ids);
    if (marker_ids.empty()) return obs;
    std::vector<cv::Point2f> corners;
    std::vector<int> ids;
    cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, grey, board, corners, ids);
    if (static_cast<int>(ids.size()) < options.min_corners) return obs;
    std::vector<std::pair<int, Vec2d>> sorted;
    for (std::size_t i = 0; i < ids.size(); ++i) sorted.emplace_back(ids[i], Vec2d(corners[i].x, corners[i].y));
    std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    obs.found = true;
    for (const auto& [id, p] : sorted) {
      obs.ids.push_back(id);
      obs.corners.push_back(p);
    }
    return obs;
  }
#endif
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
    for (int c = 0; c < cols; ++c) {
      obs.corners.push_back(at(r, c, best_r, best_c));
      obs.ids.push_back(r * cols + c);
    }
  return obs;
}

TargetPose EstimateTargetPose(const std::vector<Vec2d>& corners, const CalibrationTarget& target,
                              const Intrinsics& intrinsics) {
  RequireValid(target, "EstimateTargetPose: target");
  const std::size_t n = static_cast<std::size_t>(target.cols) * target.rows;
  Require(corners.size() == n, "EstimateTargetPose: ", corners.size(), " corners for a ", target.cols, " x ",
          target.rows, " target (", n, " expected)");
  TargetObservation obs;
  obs.found = true;
  obs.corners = corners;
  for (std::size_t i = 0; i < n; ++i) obs.ids.push_back(static_cast<int>(i));
  return EstimateTargetPose(obs, target, intrinsics);
}

TargetPose EstimateTargetPose(const TargetObservation& observation, const CalibrationTarget& target,
                              const Intrinsics& intrinsics) {
  RequireValid(target, "EstimateTargetPose: target");
  RequireValid(intrinsics, "EstimateTargetPose: intrinsics");
  const std::vector<Vec3d> model = target.Corners();
  const auto& corners = observation.corners;
  const auto& ids = observation.ids;
  Require(corners.size() == ids.size(), "EstimateTargetPose: ", corners.size(), " corners but ", ids.size(), " ids");
  Require(corners.size() >= 4, "EstimateTargetPose: ", corners.size(), " corners, at least 4 needed");
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> pixels;
  for (std::size_t i = 0; i < corners.size(); ++i) {
    Require(ids[i] >= 0 && static_cast<std::size_t>(ids[i]) < model.size(), "EstimateTargetPose: corner id ", ids[i],
            " outside the target's ", model.size(), " corners");
    Require(std::isfinite(corners[i].x()) && std::isfinite(corners[i].y()), "EstimateTargetPose: corner ", i,
            " is not finite");
    const Vec3d& p = model[static_cast<std::size_t>(ids[i])];
    object.emplace_back(p.x(), p.y(), p.z());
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
  for (std::size_t i = 0; i < corners.size(); ++i)
    sum += (intrinsics.Project(result.camera_from_target * model[static_cast<std::size_t>(ids[i])]) - corners[i])
               .squaredNorm();
  result.reprojection_rms_px = std::sqrt(sum / static_cast<double>(corners.size()));
  return result;
}

}  // namespace pickpose
