#include "pickpose/server/service.h"

#include <algorithm>
#include <chrono>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/io/config.h"
#if defined(PICKPOSE_SERVER_KEYPOINTS)
#include <cstdio>
#include <filesystem>

#include "pickpose/keypoints/detector.h"
#include "pickpose/keypoints/keypoints.h"
#include "pickpose/keypoints/network.h"
#include "pickpose/learn/autoencoder.h"
#endif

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

bool DetectionServiceHasKeypoints() {
#if defined(PICKPOSE_SERVER_KEYPOINTS)
  return true;
#else
  return false;
#endif
}

// The keypoint networks of the objects that have weights, each checked against its mesh's sha256.
struct DetectionService::Keypoints {
#if defined(PICKPOSE_SERVER_KEYPOINTS)
  struct Object {
    std::unique_ptr<KeypointNetwork> net;
    Mesh mesh;
  };
  std::map<int, Object> objects;
  KeypointDetectorOptions options;
#endif
};

DetectionService::DetectionService(const ServiceOptions& options) : options_(options) {
  Require(!options_.methods.empty(), "serve: no methods to serve");
  models_ = ReadBopModels(options_.models_dir);
  if (options_.cache_dir.empty()) options_.cache_dir = DefaultCache(options_.models_dir);
  if (!options_.config.empty()) {
    const nlohmann::json j = ReadConfigFile(options_.config);
    ApplyConfigSection(j, "judge_agreement", judge_, options_.config);
    ApplyConfigSection(j, "suction_gripper", gripper_, options_.config);
    ApplyConfigSection(j, "suction_plan", plan_, options_.config);
    ApplyConfigSection(j, "jaw_gripper", jaw_, options_.config);
    ApplyConfigSection(j, "jaw_plan", jaw_plan_, options_.config);
  }
  RequireValid(judge_, options_.config.empty() ? "judge_agreement options" : options_.config + ": judge_agreement");
  RequireValid(gripper_, options_.config.empty() ? "suction_gripper options" : options_.config + ": suction_gripper");
  RequireValid(plan_, options_.config.empty() ? "suction_plan options" : options_.config + ": suction_plan");
  RequireValid(jaw_, options_.config.empty() ? "jaw_gripper options" : options_.config + ": jaw_gripper");
  RequireValid(jaw_plan_, options_.config.empty() ? "jaw_plan options" : options_.config + ": jaw_plan");
  std::vector<int> ids = options_.obj_ids;
  if (ids.empty())
    for (const auto& [id, info] : models_.objects) ids.push_back(id);
  for (const std::string& method : options_.methods) {
    Require(!configs_.count(method) && !(method == "keypoints" && keypoints_), "serve: method ", method, " given twice");
    if (method == "keypoints") {
#if defined(PICKPOSE_SERVER_KEYPOINTS)
      auto k = std::make_shared<Keypoints>();
      const std::string dir = options_.keypoint_weights.empty() ? std::string(PICKPOSE_SOURCE_DIR) + "/data/weights"
                                                                : options_.keypoint_weights;
      for (int id : ids) {
        char name[64];
        std::snprintf(name, sizeof name, "/keypoints_obj_%06d.pkw", id);
        if (!std::filesystem::exists(dir + name)) continue;  // objects without weights: depth methods only
        Keypoints::Object o;
        o.net = std::make_unique<KeypointNetwork>(KeypointNetwork::Load(dir + name));
        Require(o.net->obj_id() == id, dir + name, ": weights of object ", o.net->obj_id(), ", not ", id);
        o.net->RequireMesh(MeshFileSha256(models_.MeshPath(id)), models_.MeshPath(id));
        o.mesh = models_.Load(id);
        k->objects.emplace(id, std::move(o));
      }
      Require(!k->objects.empty(), "serve: --methods keypoints, but ", dir,
              " has no keypoints_obj_%06d.pkw of the loaded objects (train them: pickpose train keypoints)");
      keypoints_ = k;
      continue;
#else
      Fail("serve: method keypoints: this build has no libtorch (the keypoint network)");
#endif
    }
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

// The depth method that holds every loaded object (the keypoint method holds only those with weights).
static std::string DepthMethodOf(const std::vector<std::string>& methods) {
  for (const std::string& m : methods)
    if (m != "keypoints") return m;
  return "";
}

std::vector<int> DetectionService::loaded_ids() const {
  const std::string depth = DepthMethodOf(options_.methods);
  if (!depth.empty()) return Detectors(depth)->ids();
  std::vector<int> ids;
#if defined(PICKPOSE_SERVER_KEYPOINTS)
  for (const auto& [id, o] : keypoints_->objects) ids.push_back(id);
#endif
  return ids;
}

std::shared_ptr<const PpfModel> DetectionService::model(int obj_id) const {
  const std::string depth = DepthMethodOf(options_.methods);
  if (depth.empty()) return nullptr;
  const auto set = Detectors(depth);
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
    if (method == "keypoints") continue;  // its networks are trained per object; loaded at start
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
    bool keypoints = false;
#if defined(PICKPOSE_SERVER_KEYPOINTS)
    keypoints = keypoints_ && keypoints_->objects.count(id) > 0;
#endif
    j["objects"].push_back({{"obj_id", id},
                            {"diameter_m", info.diameter},
                            {"symmetric", info.Symmetric()},
                            {"loaded", std::find(loaded.begin(), loaded.end(), id) != loaded.end()},
                            {"keypoint_weights", keypoints}});
  }
  return j;
}

DetectResult DetectionService::Detect(const DetectRequest& request) const {
  DetectResult result;
  result.method = request.method.empty() ? default_method() : request.method;
  if (result.method == "keypoints" && keypoints_) {
    DetectKeypoints(request, result);
    return result;
  }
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
  if (request.grasp == "suction" || request.grasp == "jaw") {
    // The plank paper's six-cup gripper on the top face (grasp/suction.h) or the PVNet paper's
    // 2F-85 from above (grasp/parallel_jaw.h), from the pose, the model and the measured depth.
    const auto t = Clock::now();
    const Pose base_from_camera = request.base_from_camera.value_or(Pose::Identity());
    const PointCloud cloud = CloudFromDepth(request.frame.depth, request.frame.intrinsics);
    std::vector<Vec3f> points_in_base;
    points_in_base.reserve(cloud.size());
    for (const Vec3f& p : cloud.points)
      if (std::isfinite(p.x())) points_in_base.push_back((base_from_camera * p.cast<double>()).cast<float>());
    JawPlanOptions jaw_plan = jaw_plan_;
    // Without base_from_camera the grasp is in the camera frame, whose support is the surface
    // the camera looks down on: its normal points back at the camera.
    if (!request.base_from_camera) jaw_plan.support_normal = {0, 0, -1};
    for (ServedDetection& s : result.detections) {
      if (request.grasp == "jaw") {
        try {
          const std::shared_ptr<const PpfModel> m = model(s.obj_id);
          Require(m != nullptr, "object ", s.obj_id, " has no model points for grasp planning");
          s.jaw_grasp = PlanJawGrasp(base_from_camera * s.camera_from_object, m->cloud().points, points_in_base, jaw_,
                                     jaw_plan);
        } catch (const Error& e) {
          s.jaw_grasp = JawGrasp{};
          s.jaw_grasp->reason = e.what();
        }
        continue;
      }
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

void DetectionService::DetectKeypoints(const DetectRequest& request, DetectResult& result) const {
#if defined(PICKPOSE_SERVER_KEYPOINTS)
  Require(!request.frame.color.Empty(), "method keypoints: field 'color' is missing (the keypoint method reads colour only)");
  std::vector<int> ids = request.obj_ids;
  if (ids.empty())
    for (const auto& [id, o] : keypoints_->objects) ids.push_back(id);
  for (int id : ids)
    if (!keypoints_->objects.count(id))
      Fail(kUnknownObject, id, " has no keypoint weights (", keypoints_->objects.size(), " objects have; the depth methods serve the others)");
  const auto t = Clock::now();
  for (int id : ids) {
    const Keypoints::Object& o = keypoints_->objects.at(id);
    const KeypointDetection d =
        DetectWithKeypoints(*o.net, request.frame.color, request.frame.intrinsics, o.mesh, keypoints_->options);
    if (!d.found) continue;
    ServedDetection s;
    s.obj_id = id;
    s.score = d.score;
    s.camera_from_object = d.camera_from_object;
    if (request.base_from_camera) s.base_from_object = *request.base_from_camera * d.camera_from_object;
    s.detection.score = d.score;
    s.detection.confidence = d.score;
    ServedMaskCheck m;
    m.overlap = d.mask_check.overlap;
    m.iou = d.mask_check.iou;
    m.segmented = d.mask_check.segmented;
    m.projected = d.mask_check.projected;
    m.accepted = d.mask_check.accepted;
    m.sigma = keypoints_->options.mask_check.min_overlap;
    s.mask_check = m;
    result.detections.push_back(std::move(s));
  }
  result.stage_ms["detect"] = Ms(t);
  std::stable_sort(result.detections.begin(), result.detections.end(),
                   [](const ServedDetection& a, const ServedDetection& b) { return a.score > b.score; });
  if (request.max_detections >= 0 && result.detections.size() > static_cast<std::size_t>(request.max_detections))
    result.detections.resize(static_cast<std::size_t>(request.max_detections));
#else
  Fail(kUnknownMethod, "'keypoints' is not served (this build has no libtorch)");
#endif
}

}  // namespace pickpose
