// pickpose/server/service.h: the detection behind the server: a BOP models folder's objects
// loaded once per served method and shared read-only by every request, then the optional stages
// (photo verdict, suction grasp) and the base frame (plank paper Eq. 10).
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pickpose/grasp/parallel_jaw.h"
#include "pickpose/grasp/suction.h"
#include "pickpose/judge/judge.h"
#include "pickpose/pipeline/object_detectors.h"
#include "pickpose/server/request.h"

namespace pickpose {

// Whether this build serves the keypoint (RGB) method (it needs libtorch).
bool DetectionServiceHasKeypoints();

struct ServiceOptions {
  std::string models_dir;               // BOP models folder (models_info.json, obj_%06d.ply in mm)
  std::string config;                   // detector config file (ppf_model, ppf, ...; judge_agreement, suction_gripper, suction_plan)
  std::string cache_dir;                // databases; "" = MODELS_DIR.pickpose_cache beside the folder
  std::vector<std::string> methods{"ppf"};  // served methods, built at start; the first is the default
                                        // (ppf, cppf, lpppf: depth; keypoints: colour only)
  std::string keypoint_weights;         // keypoints: folder of keypoints_obj_%06d.pkw ("" = data/weights/)
  std::vector<int> obj_ids;             // objects loaded at start; empty = every object of models_info.json
  int threads = 0;                      // detection threads per request (0 = every core)
};

// The keypoint method's mask reprojection check (PVNet picking paper Eq. 5).
struct ServedMaskCheck {
  double overlap = 0;  // |M_S n M_P| / |M_S|
  double iou = 0;
  int segmented = 0, projected = 0;
  bool accepted = false;  // overlap > sigma
  double sigma = 0.85;
};

struct ServedDetection {
  int obj_id = 0;
  double score = 0;                     // the detector's ranking value (Detection::confidence)
  Pose camera_from_object = Pose::Identity();
  std::optional<Pose> base_from_object;  // with base_from_camera: base_from_camera * camera_from_object
  Detection detection;                  // the detector's own fields (votes, fitness, ...)
  std::optional<AgreementJudgment> photo;  // judge = 1
  std::optional<SuctionGrasp> grasp;       // grasp = suction (in the base frame, or the camera's without one)
  std::optional<JawGrasp> jaw_grasp;       // grasp = jaw (the 2F-85; same frames)
  std::optional<ServedMaskCheck> mask_check;  // the keypoint method
};

struct DetectResult {
  std::string method;
  std::vector<ServedDetection> detections;  // by descending score
  int dropped_shared = 0;                   // removed by the cross-object interpretation
  std::map<std::string, double> stage_ms;   // detect, judge, grasp
};

class DetectionService {
 public:
  // Loads the models folder and builds (or loads from the cache) every served method's
  // databases. Throws Error naming the folder, file or option that is wrong.
  explicit DetectionService(const ServiceOptions& options);

  // Thread-safe. Throws Error for the request's faults: messages starting "unknown object: " (an
  // object not loaded) or "unknown method: " (not served), else what the detector refuses.
  DetectResult Detect(const DetectRequest& request) const;

  // Adds an object of models_info.json to every served method (databases built or cached); the
  // requests in flight keep the detector set they started with. Throws Error for unknown ids.
  void LoadObject(int obj_id);

  nlohmann::json ModelsJson() const;      // GET /v1/models
  const std::vector<std::string>& methods() const { return options_.methods; }
  const std::string& default_method() const { return options_.methods.front(); }
  std::vector<int> loaded_ids() const;
  // The sampled model points of a loaded object (the page's contours); null when not loaded.
  std::shared_ptr<const PpfModel> model(int obj_id) const;
  const BopModels& models() const { return models_; }

 private:
  std::shared_ptr<const ObjectDetectors> Detectors(const std::string& method) const;
  std::shared_ptr<const Mesh> MeshOf(int obj_id) const;
  void DetectKeypoints(const DetectRequest& request, DetectResult& result) const;
  struct Keypoints;  // the keypoint networks (keypoints_net), when built with libtorch

  ServiceOptions options_;
  BopModels models_;
  std::map<std::string, DetectorConfig> configs_;
  AgreementJudgeOptions judge_;
  SuctionGripper gripper_;
  SuctionPlanOptions plan_;
  JawGripper jaw_;
  JawPlanOptions jaw_plan_;
  std::mutex loading_;        // one LoadObject at a time
  mutable std::mutex mutex_;  // guards sets_ and meshes_ (the sets themselves are read-only)
  std::map<std::string, std::shared_ptr<const ObjectDetectors>> sets_;
  mutable std::map<int, std::shared_ptr<const Mesh>> meshes_;
  std::shared_ptr<const Keypoints> keypoints_;
};

}  // namespace pickpose
