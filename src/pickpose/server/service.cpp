#include "pickpose/server/service.h"

#include <algorithm>
#include <chrono>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/io/config.h"

namespace pickpose {
namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point since) { return std::chrono::duration<double, std::milli>(Clock::now() - since).count(); }

std::string DefaultCache(const std::string& models_dir) {
  std::string dir = models_dir;
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  return dir + ".pickpose_cache";
}

// The message prefixes of the errors that are the request's fault (4xx, not 5xx).
constexpr const char* kUnknownObject = "unknown object: ";
constexpr const char* kUnknownMethod = "unknown method: ";

}  // namespace

DetectionService::DetectionService(const ServiceOptions& options) : options_(options) {
  Require(!options_.methods.empty(), "serve: no methods to serve");
  models_ = ReadBopModels(options_.models_dir);
  if (options_.cache_dir.empty()) options_.cache_dir = DefaultCache(options_.models_dir);
  if (!options_.config.empty()) {
    const nlohmann::json j = ReadConfigFile(options_.config);
    ApplyConfigSection(j, "judge_agreement", judge_, options_.config);
    ApplyConfigSection(j, "suction_gripper", gripper_, options_.config);
    ApplyConfigSection(j, "suction_plan", plan_, options_.config);
  }
  RequireValid(judge_, options_.config.empty() ? "judge_agreement options" : options_.config + ": judge_agreement");
  RequireValid(gripper_, options_.config.empty() ? "suction_gripper options" : options_.config + ": suction_gripper");
  RequireValid(plan_, options_.config.empty() ? "suction_plan options" : options_.config + ": suction_plan");
  std::vector<int> ids = options_.obj_ids;
  if (ids.empty())
    for (const auto& [id, info] : models_.objects) ids.push_back(id);
  for (const std::string& method : options_.methods) {
    Require(!configs_.count(method), "serve: method ", method, " given twice");
    DetectorConfig c = LoadDetectorConfig(options_.config, method, options_.threads);
    configs_[method] = c;
    sets_[method] = std::make_shared<const ObjectDetectors>(models_, ids, c, options_.cache_dir + "/" + method);
  }
}

std::shared_ptr<const ObjectDetectors> DetectionService::Detectors(const std::string& method) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sets_.find(method);
  if (it == sets_.end()) {
    std::string served;
    for (const auto& [m, s] : sets_) served += (served.empty() ? "" : ", ") + m;
    Fail(kUnknownMethod, "'", method, "' is not served (served: ", served, "; start the server with --methods)");
  }
  return it->second;
}

std::vector<int> DetectionService::loaded_ids() const { return Detectors(default_method())->ids(); }

std::shared_ptr<const PpfModel> DetectionService::model(int obj_id) const {
  const auto set = Detectors(default_method());
  const auto& ids = set->ids();
  if (std::find(ids.begin(), ids.end(), obj_id) == ids.end()) return nullptr;
  return set->model(obj_id);
}

std::shared_ptr<const Mesh> DetectionService::MeshOf(int obj_id) const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = meshes_.find(obj_id);
    if (it != meshes_.end()) return it->second;
  }
  auto mesh = std::make_shared<const Mesh>(models_.Load(obj_id));  // outside the lock: a slow read
  std::lock_guard<std::mutex> lock(mutex_);
  return meshes_.emplace(obj_id, mesh).first->second;
}

void DetectionService::LoadObject(int obj_id) {
  Require(models_.objects.count(obj_id) > 0, kUnknownObject, obj_id, " is not in ", models_.dir, "/models_info.json");
  // One load at a time; the sets in use are replaced, never changed (requests hold their own).
  std::lock_guard<std::mutex> one(loading_);
  std::vector<std::pair<std::string, std::shared_ptr<const ObjectDetectors>>> rebuilt;
  for (const std::string& method : options_.methods) {
    std::vector<int> ids = Detectors(method)->ids();
    if (std::find(ids.begin(), ids.end(), obj_id) != ids.end()) continue;
    ids.push_back(obj_id);
    std::sort(ids.begin(), ids.end());
    rebuilt.emplace_back(method, std::make_shared<const ObjectDetectors>(models_, ids, configs_.at(method),
                                                                         options_.cache_dir + "/" + method));
  }
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& [method, set] : rebuilt) sets_[method] = set;
}

nlohmann::json DetectionService::ModelsJson() const {
  nlohmann::json j;
  j["models_dir"] = models_.dir;
  j["methods"] = options_.methods;
  j["default_method"] = default_method();
  const std::vector<int> loaded = loaded_ids();
  j["objects"] = nlohmann::json::array();
  for (const auto& [id, info] : models_.objects) {
    j["objects"].push_back({{"obj_id", id},
                            {"diameter_m", info.diameter},
                            {"symmetric", info.Symmetric()},
                            {"loaded", std::find(loaded.begin(), loaded.end(), id) != loaded.end()}});
  }
  return j;
}

DetectResult DetectionService::Detect(const DetectRequest& request) const {
  DetectResult result;
  result.method = request.method.empty() ? default_method() : request.method;
  const std::shared_ptr<const ObjectDetectors> set = Detectors(result.method);
  const std::vector<int>& ids = set->ids();
  std::vector<int> max_estimates(ids.size(), request.obj_ids.empty() ? -1 : 0);
  for (int id : request.obj_ids) {
    const auto it = std::find(ids.begin(), ids.end(), id);
    if (it == ids.end()) {
      std::string loaded;
      for (int i : ids) loaded += (loaded.empty() ? "" : ", ") + std::to_string(i);
      Fail(kUnknownObject, id, " is not loaded (loaded: ", loaded,
           models_.objects.count(id) ? "; POST /v1/models/" + std::to_string(id) + " loads it)" : "; not in models_info.json)");
    }
    max_estimates[static_cast<std::size_t>(it - ids.begin())] = -1;
  }
  // The same calls, in the same order, as `pickpose detect --dataset` (the CSV's time column).
  const auto t_detect = Clock::now();
  std::vector<ObjectDetections> found = set->Detect(request.frame, max_estimates);
  result.dropped_shared = set->Interpret(found, request.frame);
  result.stage_ms["detect"] = Ms(t_detect);

  for (const ObjectDetections& o : found)
    for (const Detection& d : o.detections) {
      ServedDetection s;
      s.obj_id = o.obj_id;
      s.score = d.confidence;
      s.camera_from_object = d.camera_from_object;
      if (request.base_from_camera) s.base_from_object = *request.base_from_camera * d.camera_from_object;
      s.detection = d;
      result.detections.push_back(std::move(s));
    }
  std::stable_sort(result.detections.begin(), result.detections.end(),
                   [](const ServedDetection& a, const ServedDetection& b) { return a.score > b.score; });
  if (request.max_detections >= 0 && result.detections.size() > static_cast<std::size_t>(request.max_detections))
    result.detections.resize(static_cast<std::size_t>(request.max_detections));

  if (request.judge) {  // our rendered-vs-measured depth judgment (judge/judge.h)
    const auto t = Clock::now();
    for (ServedDetection& s : result.detections) {
      try {
        s.photo = JudgeByDepthAgreement(request.frame.depth, request.frame.intrinsics, s.camera_from_object,
                                        *MeshOf(s.obj_id), judge_);
      } catch (const Error& e) {  // e.g. a model without faces: this detection has no verdict
        s.photo = AgreementJudgment{};
        s.photo->reason = e.what();
      }
    }
    result.stage_ms["judge"] = Ms(t);
  }
  if (request.grasp == "suction") {  // plank paper's six-cup gripper on the top face (grasp/suction.h)
    const auto t = Clock::now();
    const Pose base_from_camera = request.base_from_camera.value_or(Pose::Identity());
    const PointCloud cloud = CloudFromDepth(request.frame.depth, request.frame.intrinsics);
    std::vector<Vec3f> points_in_base;
    points_in_base.reserve(cloud.size());
    for (const Vec3f& p : cloud.points)
      if (std::isfinite(p.x())) points_in_base.push_back((base_from_camera * p.cast<double>()).cast<float>());
    for (ServedDetection& s : result.detections) {
      try {
        s.grasp = PlanSuctionGrasp(base_from_camera * s.camera_from_object, models_.object(s.obj_id).bounds,
                                   points_in_base, gripper_, plan_);
      } catch (const Error& e) {
        s.grasp = SuctionGrasp{};
        s.grasp->reason = e.what();
      }
    }
    result.stage_ms["grasp"] = Ms(t);
  }
  return result;
}

}  // namespace pickpose
