// `pickpose calibrate handeye`: hand_from_camera of an eye-in-hand camera from images of a
// chessboard and the recorded base_from_hand poses (docs/calibration.md).
#if defined(PICKPOSE_HAS_CALIB)

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "command.h"
#include "pickpose/calib/calibrate.h"
#include "pickpose/calib/capture_io.h"
#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/config.h"
#include "pickpose/io/image_io.h"

namespace pickpose::app {
namespace {

namespace fs = std::filesystem;

struct HandEyeArgs {
  std::string images, poses, camera, out, overlay, config;
  std::string target = "chessboard:9x6:0.025";
  std::string method = "tsai";
  CornerDetectionOptions detection;
  HandEyeOptions handeye;
  HandEyeRefineOptions refine;
  bool no_refine = false;
};

nlohmann::ordered_json PoseJson(const Pose& p) { return nlohmann::ordered_json::parse(PoseToJson(p).dump()); }

nlohmann::ordered_json ResultJson(const MethodResult& r) {
  nlohmann::ordered_json j;
  j["method"] = HandEyeMethodName(r.closed_form.method);
  j["refined"] = r.refined;
  j["hand_from_camera"] = PoseJson(r.hand_from_camera);
  j["residuals"] = {{"translation_rms_mm", r.residuals.translation_rms_mm},
                    {"rotation_rms_deg", r.residuals.rotation_rms_deg},
                    {"reprojection_rms_px", r.reprojection_rms_px}};
  j["base_from_target"] = PoseJson(r.residuals.base_from_target);
  j["closed_form"] = {{"hand_from_camera", PoseJson(r.closed_form.hand_from_camera)},
                      {"translation_rms_mm", r.closed_form.residuals.translation_rms_mm},
                      {"rotation_rms_deg", r.closed_form.residuals.rotation_rms_deg}};
  return j;
}

void Dot(ImageU8& im, const Vec2d& p, int radius, const Rgb8& c) {
  for (int dv = -radius; dv <= radius; ++dv)
    for (int du = -radius; du <= radius; ++du) {
      const int u = static_cast<int>(std::lround(p.x())) + du, v = static_cast<int>(std::lround(p.y())) + dv;
      if (du * du + dv * dv <= radius * radius && im.Contains(u, v))
        for (int ch = 0; ch < 3; ++ch) im.At(u, v, ch) = c[ch];
    }
}

// The detected corners drawn on the image: each row of inner corners as a line in its own colour
// (red at row 0 to blue at the last), corner 0 (or the first seen) as a large red dot, as
// OpenCV's drawChessboardCorners.
ImageU8 DrawCorners(ImageU8 im, const CaptureReport& c, const CalibrationTarget& t) {
  std::map<int, Vec2d> at;
  for (std::size_t i = 0; i < c.corners.size(); ++i) at[c.ids[i]] = c.corners[i];
  for (const auto& [id, p] : at) {
    const int r = id / t.cols, col = id % t.cols;
    const double f = t.rows > 1 ? static_cast<double>(r) / (t.rows - 1) : 0;
    const Rgb8 colour(static_cast<std::uint8_t>(255 * (1 - f)), static_cast<std::uint8_t>(180 * std::sin(3.14159 * f)),
                      static_cast<std::uint8_t>(255 * f));
    const auto next = at.find(id + 1);
    if (col + 1 < t.cols && next != at.end()) {
      const Vec2d q = next->second;
      const int steps = static_cast<int>((q - p).norm()) + 1;
      for (int k = 0; k <= steps; ++k) Dot(im, p + (q - p) * k / steps, 0, colour);
    }
    Dot(im, p, 2, colour);
  }
  if (!at.empty()) Dot(im, at.begin()->second, 5, Rgb8(255, 0, 0));
  return im;
}

// The config file's sections first, then every flag given on the command line again: flags win.
void ApplyConfig(HandEyeArgs& a, CLI::App& sub) {
  if (a.config.empty()) return;
  const nlohmann::json cfg = ReadConfigFile(a.config);
  ApplyConfigSection(cfg, "calib_corners", a.detection, a.config);
  ApplyConfigSection(cfg, "handeye", a.handeye, a.config);
  ApplyConfigSection(cfg, "handeye_refine", a.refine, a.config);
  for (CLI::Option* option : sub.get_options())
    if (option->count() > 0 && option->get_name() != "--config") option->run_callback();
}

void RunHandEye(const HandEyeArgs& a) {
  const CalibrationTarget target = ParseTarget(a.target);
  std::vector<HandEyeMethod> methods;
  if (a.method == "all") methods = AllHandEyeMethods();
  else methods.push_back(ParseHandEyeMethod(a.method));
  HandEyeRefineOptions refine = a.refine;
  if (a.no_refine) refine.enabled = false;
  RequireValid(a.detection, "calibrate handeye: detection");
  RequireValid(a.handeye, "calibrate handeye");
  RequireValid(refine, "calibrate handeye: refinement");

  const std::vector<CaptureFile> files = PairCaptures(a.images, a.poses);
  Intrinsics intrinsics = ReadBopCamera(a.camera).intrinsics;
  std::vector<HandEyeCapture> captures;
  for (const CaptureFile& f : files) {
    HandEyeCapture c;
    c.name = fs::path(f.image_path).filename().string();
    c.image = ReadImageU8(f.image_path);
    c.base_from_hand = f.base_from_hand;
    if (intrinsics.width == 0 && intrinsics.height == 0) {  // scene_camera.json gives no size
      intrinsics.width = c.image.width;
      intrinsics.height = c.image.height;
    }
    captures.push_back(std::move(c));
  }
  const HandEyeCalibration cal =
      CalibrateHandEyeFromImages(captures, target, intrinsics, methods, a.detection, a.handeye, refine);

  if (!a.overlay.empty()) {
    std::error_code ec;
    fs::create_directories(a.overlay, ec);
    Require(!ec, a.overlay, ": cannot create the folder (", ec.message(), ")");
    for (std::size_t i = 0; i < cal.captures.size(); ++i)
      if (cal.captures[i].found)
        WritePng((fs::path(a.overlay) / (fs::path(cal.captures[i].name).stem().string() + ".png")).string(),
                 DrawCorners(captures[i].image, cal.captures[i], target));
  }
  const int found = static_cast<int>(cal.captures.size() - cal.skipped.size());
  std::printf("target %s found in %d of %zu images\n", target.ToString().c_str(), found, cal.captures.size());
  std::printf("%-16s %s\n", "image", "reprojection RMS (px)");
  for (const CaptureReport& c : cal.captures) {
    if (c.found) std::printf("%-16s %.3f\n", c.name.c_str(), c.reprojection_rms_px);
    else std::printf("%-16s not found (skipped)\n", c.name.c_str());
  }
  std::printf("\n%-11s %9s %9s %9s %8s %8s %8s %10s %10s %9s\n", "method", "t_x mm", "t_y mm", "t_z mm", "r_x deg",
              "r_y deg", "r_z deg", "spread mm", "spread deg", "reproj px");
  std::size_t best = 0;
  for (std::size_t i = 0; i < cal.results.size(); ++i) {
    const MethodResult& r = cal.results[i];
    const Eigen::AngleAxisd aa(r.hand_from_camera.linear());
    const Vec3d rv = aa.axis() * aa.angle() * 180.0 / 3.14159265358979323846;
    const Vec3d t = 1000.0 * r.hand_from_camera.translation();
    std::printf("%-11s %9.3f %9.3f %9.3f %8.4f %8.4f %8.4f %10.3f %10.4f %9.3f\n",
                HandEyeMethodName(r.closed_form.method).c_str(), t.x(), t.y(), t.z(), rv.x(), rv.y(), rv.z(),
                r.residuals.translation_rms_mm, r.residuals.rotation_rms_deg, r.reprojection_rms_px);
    if (r.reprojection_rms_px < cal.results[best].reprojection_rms_px) best = i;
  }
  std::printf("(rotation as a rotation vector; spread: of base_from_target over the images; %s)\n",
              refine.enabled ? "translation refined on every corner's reprojection error"
                             : "closed form, not refined");

  nlohmann::ordered_json report;
  report["target"] = target.ToString();
  report["images"] = nlohmann::ordered_json::array();
  for (const CaptureReport& c : cal.captures) {
    nlohmann::ordered_json e;
    e["image"] = c.name;
    e["found"] = c.found;
    if (c.found) e["reprojection_rms_px"] = c.reprojection_rms_px;
    report["images"].push_back(e);
  }
  report["skipped"] = cal.skipped;
  const MethodResult& chosen = cal.results[best];
  report["method"] = HandEyeMethodName(chosen.closed_form.method);
  report["hand_from_camera"] = PoseJson(chosen.hand_from_camera);
  report["residuals"] = ResultJson(chosen)["residuals"];
  report["methods"] = nlohmann::ordered_json::array();
  for (const MethodResult& r : cal.results) report["methods"].push_back(ResultJson(r));

  nlohmann::ordered_json answer;
  answer["method"] = report["method"];
  answer["hand_from_camera"] = report["hand_from_camera"];
  answer["residuals"] = report["residuals"];
  std::printf("\n%s\n", answer.dump(2).c_str());
  if (!a.out.empty()) {
    std::ofstream out(a.out);
    Require(static_cast<bool>(out), a.out, ": cannot write");
    out << report.dump(2) << "\n";
    Require(static_cast<bool>(out), a.out, ": write failed");
    std::printf("wrote %s\n", a.out.c_str());
  }
}

const RegisterCommand kCalibrateHandEye{{
    "calibrate",
    "hand-eye calibration of an eye-in-hand camera: `calibrate handeye --images DIR --poses FILE --camera FILE`",
    [](CLI::App& sub) {
      sub.require_subcommand(1);
      auto a = std::make_shared<HandEyeArgs>();
      CLI::App* h = sub.add_subcommand(
          "handeye", "hand_from_camera from chessboard images and the recorded base_from_hand (cv::calibrateHandEye)");
      h->footer(
          "Files (docs/calibration.md): POSES.json = {\"poses\": [{\"image\": \"000000.png\", \"R\": [9, row-major], "
          "\"t\": [3, metres]}, ...]}, the base_from_hand of each image; CAMERA.json = BOP camera.json.\n"
          "Examples:\n"
          "  pickpose sim calib --out calib_sim --captures 15 --seed 1\n"
          "  pickpose calibrate handeye --images calib_sim/images --poses calib_sim/poses.json "
          "--camera calib_sim/camera.json --method all --out hand_eye.json");
      h->add_option("--images", a->images, "folder of the target's images (.png/.jpg, sorted by name)")->required();
      h->add_option("--poses", a->poses, "POSES.json: the recorded base_from_hand per image")->required();
      h->add_option("--camera", a->camera, "BOP camera.json of the (rectified) colour camera")->required();
      h->add_option("--target", a->target,
                    "chessboard:COLSxROWS:SQUARE_M or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] (inner corners; "
                    "sides in metres)")
          ->capture_default_str();
      h->add_option("--method", a->method, "tsai, park, horaud, andreff, daniilidis, or all (side by side)")
          ->check(CLI::IsMember({"tsai", "park", "horaud", "andreff", "daniilidis", "all"}))
          ->capture_default_str();
      h->add_option("--detector", a->detection.detector, "corner detector: sb (findChessboardCornersSB) or classic")
          ->check(CLI::IsMember({"sb", "classic"}))
          ->capture_default_str();
      h->add_flag("--no-refine", a->no_refine, "closed-form answer only (no refinement on the corners' reprojection error)");
      h->add_flag("--refine-rotation", a->refine.refine_rotation,
                  "also refine hand_from_camera's rotation (weakly determined when every view looks down; refine.h)");
      h->add_option("--out", a->out, "write the full report (every image and method) as JSON");
      h->add_option("--overlay", a->overlay, "write each image with its detected corners drawn into this folder (PNG)");
      h->add_option("--config", a->config,
                    "JSON/YAML config with sections calib_corners, handeye, handeye_refine (flags given override it)");
      h->callback([a, h] {
        ApplyConfig(*a, *h);
        RunHandEye(*a);
      });
    },
    32}};

}  // namespace
}  // namespace pickpose::app

#endif  // PICKPOSE_HAS_CALIB
