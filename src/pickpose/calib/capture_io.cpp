#include "pickpose/calib/capture_io.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/bop.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;

std::vector<double> Numbers(const nlohmann::json& j, const char* key, std::size_t n, const std::string& context) {
  Require(j.is_object() && j.contains(key), context, ": missing \"", key, "\"");
  const nlohmann::json& a = j.at(key);
  Require(a.is_array() && a.size() == n, context, ": \"", key, "\" must be an array of ", n, " numbers");
  std::vector<double> out;
  for (const auto& v : a) {
    Require(v.is_number(), context, ": \"", key, "\" must hold numbers only");
    out.push_back(v.get<double>());
    Require(std::isfinite(out.back()), context, ": \"", key, "\" holds a non-finite number");
  }
  return out;
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

nlohmann::json PoseToJson(const Pose& pose) {
  nlohmann::json j;
  std::vector<double> R;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) R.push_back(pose.linear()(i, k));
  j["R"] = R;
  j["t"] = {pose.translation().x(), pose.translation().y(), pose.translation().z()};
  return j;
}

Pose PoseFromJson(const nlohmann::json& j, const std::string& context) {
  const std::vector<double> r = Numbers(j, "R", 9, context);
  const std::vector<double> t = Numbers(j, "t", 3, context);
  Mat3d R;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) R(i, k) = r[static_cast<std::size_t>(3 * i + k)];
  const double err = (R.transpose() * R - Mat3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  Require(err <= kBopRotationTolerance && det > 0, context, ": R is not a rotation matrix (max |(R^T R - I)_ij| = ",
          err, ", det = ", det, "; tolerance ", kBopRotationTolerance, ")");
  return MakePose(Orthonormalize(R), Vec3d(t[0], t[1], t[2]));
}

void WriteHandPoses(const std::string& path, const std::vector<RecordedHandPose>& poses) {
  nlohmann::ordered_json j;
  j["frame"] = "base_from_hand";
  j["units"] = "m";
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const auto& p : poses) {
    nlohmann::ordered_json e;
    if (!p.image.empty()) e["image"] = p.image;
    const nlohmann::json pose = PoseToJson(p.base_from_hand);
    e["R"] = pose["R"];
    e["t"] = pose["t"];
    list.push_back(e);
  }
  j["poses"] = list;
  std::ofstream out(path);
  Require(static_cast<bool>(out), path, ": cannot write");
  out << j.dump(2) << "\n";
  Require(static_cast<bool>(out), path, ": write failed");
}

std::vector<RecordedHandPose> ReadHandPoses(const std::string& path) {
  std::ifstream in(path);
  Require(static_cast<bool>(in), path, ": cannot open the poses file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    Fail(path, ": not valid JSON (", e.what(), ")");
  }
  Require(j.is_object() && j.contains("poses") && j.at("poses").is_array(), path,
          ": expected an object with a \"poses\" array (docs/calibration.md)");
  if (j.contains("frame"))
    Require(j.at("frame") == "base_from_hand", path, ": \"frame\" must be \"base_from_hand\"");
  if (j.contains("units")) Require(j.at("units") == "m", path, ": \"units\" must be \"m\" (metres)");
  std::vector<RecordedHandPose> poses;
  const auto& list = j.at("poses");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string context = path + ": poses[" + std::to_string(i) + "]";
    RecordedHandPose p;
    Require(list[i].is_object(), context, ": expected an object with \"R\" and \"t\"");
    if (list[i].contains("image")) {
      Require(list[i].at("image").is_string(), context, ": \"image\" must be a file name");
      p.image = list[i].at("image").get<std::string>();
    }
    p.base_from_hand = PoseFromJson(list[i], context);
    poses.push_back(p);
  }
  Require(!poses.empty(), path, ": no poses");
  return poses;
}

std::vector<std::string> ListImages(const std::string& dir) {
  std::error_code ec;
  Require(fs::is_directory(dir, ec), dir, ": no such folder of images");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file()) continue;
    const std::string ext = Lower(e.path().extension().string());
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") files.push_back(e.path().filename().string());
  }
  Require(!ec, dir, ": cannot list the folder (", ec.message(), ")");
  Require(!files.empty(), dir, ": no .png or .jpg images");
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<CaptureFile> PairCaptures(const std::string& images_dir, const std::string& poses_path) {
  const std::vector<std::string> images = ListImages(images_dir);
  const std::vector<RecordedHandPose> poses = ReadHandPoses(poses_path);
  Require(images.size() == poses.size(), images_dir, " holds ", images.size(), " images but ", poses_path, " has ",
          poses.size(), " poses (one recorded base_from_hand per image)");
  const bool named = std::any_of(poses.begin(), poses.end(), [](const RecordedHandPose& p) { return !p.image.empty(); });
  std::vector<CaptureFile> out;
  if (!named) {
    for (std::size_t i = 0; i < images.size(); ++i)
      out.push_back({(fs::path(images_dir) / images[i]).string(), poses[i].base_from_hand});
    return out;
  }
  const std::set<std::string> present(images.begin(), images.end());
  std::set<std::string> used;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const std::string& name = poses[i].image;
    Require(!name.empty(), poses_path, ": poses[", i, "] has no \"image\" while others have one");
    Require(present.count(name) > 0, poses_path, ": poses[", i, "] names ", name, ", not in ", images_dir);
    Require(used.insert(name).second, poses_path, ": ", name, " is named by two poses");
    out.push_back({(fs::path(images_dir) / name).string(), poses[i].base_from_hand});
  }
  return out;
}

}  // namespace pickpose
