#include "pickpose/server/request.h"

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <set>

#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/io/image_io.h"

namespace pickpose {
namespace {

using Clock = std::chrono::steady_clock;

double FiniteNumber(const nlohmann::json& j, const char* key, const std::string& what) {
  Require(j.contains(key), what, ": missing \"", key, "\"");
  const nlohmann::json& v = j.at(key);
  Require(v.is_number(), what, ": \"", key, "\" must be a number, got ", v.type_name());
  const double x = v.get<double>();
  Require(std::isfinite(x), what, ": \"", key, "\" is not finite");
  return x;
}

nlohmann::json ParseJson(const std::string& text, const std::string& what) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  Require(!j.is_discarded(), what, ": not valid JSON");
  Require(j.is_object(), what, ": expected a JSON object, got ", j.type_name());
  return j;
}

std::vector<int> ParseIds(const std::string& text, const RequestLimits& limits) {
  std::vector<int> ids;
  std::set<int> seen;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    std::string item = text.substr(start, comma - start);
    while (!item.empty() && item.front() == ' ') item.erase(item.begin());
    while (!item.empty() && item.back() == ' ') item.pop_back();
    char* end = nullptr;
    const long v = item.empty() ? 0 : std::strtol(item.c_str(), &end, 10);
    Require(!item.empty() && end && *end == '\0' && v > 0 && v < 1000000, "field 'obj_ids': '", item,
            "' is not a positive object id (expected e.g. \"1,5,8\")");
    if (seen.insert(static_cast<int>(v)).second) ids.push_back(static_cast<int>(v));
    Require(static_cast<int>(ids.size()) <= limits.max_obj_ids, "field 'obj_ids': more than ", limits.max_obj_ids, " ids");
    start = comma + 1;
  }
  return ids;
}

// The header's size before any pixel is decoded: an oversized image costs nothing.
ImageInfo RequireSide(const std::string& bytes, const std::string& what, const RequestLimits& limits) {
  const ImageInfo info = DecodeImageInfo(bytes, what);
  Require(info.width > 0 && info.height > 0 && info.width <= limits.max_side && info.height <= limits.max_side, what,
          ": ", info.width, "x", info.height, " pixels; at most ", limits.max_side, " per side are served");
  return info;
}

// pixels = false: every check that needs no pixel decoded (image headers only).
DetectRequest Parse(const std::map<std::string, std::string>& fields, const RequestLimits& limits, bool pixels);

}  // namespace

DetectRequest ParseDetectRequest(const std::map<std::string, std::string>& fields, const RequestLimits& limits) {
  return Parse(fields, limits, true);
}

void CheckDetectFields(const std::map<std::string, std::string>& fields, const RequestLimits& limits) {
  Parse(fields, limits, false);
}

Pose ParsePoseJson(const std::string& text, const std::string& what) {
  const nlohmann::json j = ParseJson(text, what);
  Require(j.contains("R") && j.at("R").is_array() && j.at("R").size() == 9, what,
          ": \"R\" must be 9 numbers (row-major rotation)");
  Require(j.contains("t") && j.at("t").is_array() && j.at("t").size() == 3, what, ": \"t\" must be 3 numbers (metres)");
  Pose pose = Pose::Identity();
  for (int i = 0; i < 9; ++i) {
    const nlohmann::json& v = j.at("R")[i];
    Require(v.is_number() && std::isfinite(v.get<double>()), what, ": R[", i, "] is not a finite number");
    pose.linear()(i / 3, i % 3) = v.get<double>();
  }
  for (int i = 0; i < 3; ++i) {
    const nlohmann::json& v = j.at("t")[i];
    Require(v.is_number() && std::isfinite(v.get<double>()), what, ": t[", i, "] is not a finite number");
    pose.translation()(i) = v.get<double>();
  }
  const Mat3d r = pose.linear();
  const double orthogonality = (r.transpose() * r - Mat3d::Identity()).cwiseAbs().maxCoeff();
  Require(orthogonality <= 1e-3 && r.determinant() > 0, what, ": R is not a rotation (|R^T R - I| = ", orthogonality,
          ", det ", r.determinant(), ")");
  Require(pose.translation().norm() < 1000, what, ": t is ", pose.translation().norm(), " m away; t is in metres");
  return pose;
}

std::string PoseJson(const Pose& pose) {
  nlohmann::json j;
  j["R"] = nlohmann::json::array();
  for (int i = 0; i < 9; ++i) j["R"].push_back(pose.linear()(i / 3, i % 3));
  j["t"] = {pose.translation().x(), pose.translation().y(), pose.translation().z()};
  return j.dump();
}

namespace {

DetectRequest Parse(const std::map<std::string, std::string>& fields, const RequestLimits& limits, bool pixels) {
  static const std::set<std::string> kKnown = {"depth", "color",  "camera", "obj_ids",        "method", "roi",
                                               "base_from_camera", "judge",  "grasp", "max_detections"};
  for (const auto& [name, value] : fields)
    Require(kKnown.count(name) > 0, "unknown field '", name,
            "' (known: depth, color, camera, obj_ids, method, roi, base_from_camera, judge, grasp, max_detections)");
  const auto t0 = Clock::now();
  DetectRequest r;
  const auto field = [&](const char* name) -> const std::string* {
    auto it = fields.find(name);
    return it == fields.end() ? nullptr : &it->second;
  };
  // The keypoint method reads colour only: its frames may come without depth.
  const bool colour_only = field("method") && *field("method") == "keypoints" && !field("depth");
  Require(colour_only || field("depth") != nullptr, "field 'depth' is missing (a 16-bit PNG, raw * depth_scale = mm)");
  Require(!colour_only || (field("color") && !field("color")->empty()),
          "field 'color' is missing (method keypoints reads colour)");
  Require(field("camera") != nullptr, "field 'camera' is missing (JSON with fx, fy, cx, cy, depth_scale)");

  const nlohmann::json cam = ParseJson(*field("camera"), "field 'camera'");
  Intrinsics& k = r.frame.intrinsics;
  k.fx = FiniteNumber(cam, "fx", "field 'camera'");
  k.fy = FiniteNumber(cam, "fy", "field 'camera'");
  k.cx = FiniteNumber(cam, "cx", "field 'camera'");
  k.cy = FiniteNumber(cam, "cy", "field 'camera'");
  const double depth_scale = FiniteNumber(cam, "depth_scale", "field 'camera'");
  Require(depth_scale > 0 && depth_scale <= 100, "field 'camera': depth_scale ", depth_scale,
          " is not a plausible scale (raw * depth_scale = mm; 1 or 0.1 are usual)");

  if (colour_only) {
    const ImageInfo c = RequireSide(*field("color"), "field 'color'", limits);
    k.width = c.width;
    k.height = c.height;
  } else {
    const ImageInfo depth_info = RequireSide(*field("depth"), "field 'depth'", limits);
    Require(depth_info.format == "png" && depth_info.channels == 1, "field 'depth': expected a single-channel PNG, got ",
            depth_info.channels, " channels (", depth_info.format, ")");
    k.width = depth_info.width;
    k.height = depth_info.height;
  }
  if (cam.contains("width") || cam.contains("height")) {
    const double w = FiniteNumber(cam, "width", "field 'camera'"), h = FiniteNumber(cam, "height", "field 'camera'");
    Require(w == k.width && h == k.height, "field 'camera' says ", w, "x", h, " but field 'depth' is ", k.width, "x",
            k.height);
  }
  const std::string why = k.Check();
  Require(why.empty(), "field 'camera': ", why);
  const std::string* color = field("color");
  if (color && !color->empty()) {
    const ImageInfo c = RequireSide(*color, "field 'color'", limits);
    Require(c.width == k.width && c.height == k.height, "field 'color' is ", c.width, "x", c.height,
            " but field 'depth' is ", k.width, "x", k.height);
  }
  if (pixels) {
    if (!colour_only) {
      const ImageU16 raw = DecodeImageU16(*field("depth"), "field 'depth'");
      Require(raw.width == k.width && raw.height == k.height, "field 'depth': its pixels disagree with its header");
      r.frame.depth = DepthFromRaw(raw, depth_scale);
    }
    if (color && !color->empty()) r.frame.color = DecodeImageU8(*color, "field 'color'");
    if (colour_only) {  // RgbdFrame::Check wants depth; the colour's size is the intrinsics' by construction
      Require(r.frame.color.width == k.width && r.frame.color.height == k.height && r.frame.color.channels == 3,
              "field 'color': its pixels disagree with its header");
    } else {
      const std::string frame_why = r.frame.Check();
      Require(frame_why.empty(), "the frame: ", frame_why);
    }
  }

  if (const std::string* ids = field("obj_ids"); ids && !ids->empty()) r.obj_ids = ParseIds(*ids, limits);
  if (const std::string* method = field("method")) r.method = *method;
  if (const std::string* roi = field("roi"); roi && !roi->empty()) {
    try {
      r.roi = ParseRoi(*roi);
      ImageF probe = pixels && !colour_only ? ImageF() : ImageF(k.width, k.height, 1, 0.0f);  // the bounds check alone
      MaskDepthOutsideRoi(pixels && !colour_only ? r.frame.depth : probe, *r.roi);
    } catch (const Error& e) {
      Fail("field 'roi': ", e.what());
    }
  }
  if (const std::string* pose = field("base_from_camera"); pose && !pose->empty())
    r.base_from_camera = ParsePoseJson(*pose, "field 'base_from_camera'");
  if (const std::string* judge = field("judge")) {
    Require(*judge == "0" || *judge == "1" || *judge == "true" || *judge == "false", "field 'judge': '", *judge,
            "' (expected 1 or 0)");
    r.judge = *judge == "1" || *judge == "true";
  }
  if (const std::string* grasp = field("grasp")) {
    Require(grasp->empty() || *grasp == "suction" || *grasp == "jaw", "field 'grasp': '", *grasp,
            "' (the served grippers: \"suction\", the six-cup plank gripper; \"jaw\", the Robotiq 2F-85)");
    r.grasp = *grasp;
  }
  if (const std::string* m = field("max_detections")) {
    char* end = nullptr;
    const long v = std::strtol(m->c_str(), &end, 10);
    Require(!m->empty() && end && *end == '\0' && v >= 0 && v <= limits.max_detections, "field 'max_detections': '", *m,
            "' (expected 0..", limits.max_detections, ")");
    r.max_detections = static_cast<int>(v);
  }
  r.decode_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return r;
}

}  // namespace

}  // namespace pickpose
