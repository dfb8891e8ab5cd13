// pickpose/ppf/detector_test_util.h: occluded LM-O scenes and recall counting for the PPF tests.
#pragma once

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pickpose/core/transform.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose::ppf_test {

using namespace testing_scene;

inline std::string LmoDir() { return std::string(PICKPOSE_SHARED_DATA) + "/lmo"; }
inline bool LmoAvailable() { return std::filesystem::exists(LmoDir() + "/models/obj_000001.ply"); }
inline const std::vector<int>& LmoIds() {
  static const std::vector<int> ids{1, 5, 6, 8, 9, 10, 11, 12};
  return ids;
}

inline const Mesh& LoadLmo(int id) {
  static std::map<int, Mesh> cache;
  auto it = cache.find(id);
  if (it != cache.end()) return it->second;
  char name[64];
  std::snprintf(name, sizeof(name), "/models/obj_%06d.ply", id);
  return cache[id] = ReadPly(LmoDir() + name, 0.001);
}

inline const PointCloud& LmoSurface(int id) {
  static std::map<int, PointCloud> cache;
  auto it = cache.find(id);
  if (it != cache.end()) return it->second;
  Rng rng(100 + id);
  return cache[id] = DenseSurface(LoadLmo(id), 0.0015, rng);
}

// Discrete symmetries from models_info.json (translations in mm -> m).
inline std::vector<Pose> LmoSymmetries(int id) {
  std::ifstream in(LmoDir() + "/models/models_info.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  std::vector<Pose> out;
  const auto& o = j.at(std::to_string(id));
  if (o.contains("symmetries_discrete"))
    for (const auto& m : o["symmetries_discrete"]) out.push_back(PoseFromRowMajor(m.get<std::vector<double>>(), 0.001));
  return out;
}

// Subsampled scene with normals, as the detector's front end makes it.
inline PointCloud SceneForVoting(const RgbdFrame& frame, const PpfModel& model, double step) {
  PointCloud cloud;
  for (int v = 0; v < frame.depth.height; ++v)
    for (int u = 0; u < frame.depth.width; ++u)
      if (frame.depth.At(u, v) > 0) cloud.points.push_back(frame.intrinsics.Backproject(u, v, frame.depth.At(u, v)).cast<float>());
  return VoxelDownsampleWithNormals(cloud, static_cast<float>(step * model.diameter()), Vec3f::Zero(), false);
}

struct OccludedScene {
  RenderedScene rendered;
  Pose truth = Pose::Identity();
  double occlusion = 0;
};

// The target at a random pose 0.6-1.4 m away, with 1-3 other LM-O models in front of it so that
// `min_occlusion`..`max_occlusion` of its pixels are hidden (retried until so), on a slanted plane.
inline OccludedScene MakeOccludedScene(const Mesh& target, double diameter, Rng& rng, double min_occlusion,
                                       double max_occlusion, int exclude_id = 0) {
  const Intrinsics k = LmoIntrinsics();
  static std::map<const Mesh*, PointCloud> surfaces;
  if (!surfaces.count(&target)) {
    Rng srng(5);
    surfaces[&target] = DenseSurface(target, 0.0015, srng);
  }
  for (int attempt = 0;; ++attempt) {
    OccludedScene s;
    const double z = rng.Uniform(0.6, 1.4);
    SceneObject t;
    t.surface = surfaces[&target];
    t.camera_from_object = MakePose(RandomRotation(rng), Vec3d(rng.Uniform(-0.12, 0.12) * z, rng.Uniform(-0.08, 0.08) * z, z));
    t.id = 1;
    s.truth = t.camera_from_object;
    std::vector<SceneObject> objects{t};
    const RenderedScene alone = Render(objects, k, 0, false, rng);
    const int full = CountLabel(alone.labels, 1);
    if (full < 200) continue;
    if (max_occlusion > 0) {
      const int n = 1 + static_cast<int>(rng.Below(3));
      for (int i = 0; i < n; ++i) {
        int other;
        do other = LmoIds()[rng.Below(static_cast<std::uint32_t>(LmoIds().size()))]; while (other == exclude_id);
        SceneObject o;
        o.surface = LmoSurface(other);
        const double dz = rng.Uniform(0.1, 0.25);
        const Vec3d c = s.truth.translation();
        const double lateral = rng.Uniform(0.4, 1.0) * diameter;
        const double angle = rng.Uniform(0, 2 * M_PI);
        const Vec3d at = (c + Vec3d(lateral * std::cos(angle), lateral * std::sin(angle), 0)) * (c.z() - dz) / c.z();
        o.camera_from_object = MakePose(RandomRotation(rng), at);
        o.id = 2 + i;
        objects.push_back(o);
      }
    }
    s.rendered = Render(objects, k, 0, true, rng);
    s.occlusion = 1.0 - static_cast<double>(CountLabel(s.rendered.labels, 1)) / full;
    if ((s.occlusion >= min_occlusion && s.occlusion <= max_occlusion) || attempt > 200) return s;
  }
}

// The options of the recall tests on these rendered scenes: the defaults with the uncalibrated
// ranking (score + vote term, min_score 0.6). The scenes have no table, background or unknown
// clutter; the only occluders are other LM-O models, on which wrong poses can gather more votes
// than the true pose. The calibrated default (fitted on simulated clutter, where the vote share
// is the best evidence and the score is not) ranks such wrong poses first: 3 / 8 ape and 5 / 8
// duck in LmoOccludedFewScenes, against 7 / 8 each (docs/ppf.md, "calibrated score").
inline PpfOptions RenderedSceneOptions() {
  PpfOptions o;
  o.calibration.clear();
  o.min_score = 0.6;
  return o;
}

struct RecallResult {
  int scenes = 0;
  int correct = 0;
  double seconds = 0;  // detection time, total
};

inline const std::shared_ptr<PpfModel>& LmoModel(int id, const std::string& method = "ppf") {
  static std::map<std::pair<int, std::string>, std::shared_ptr<PpfModel>> cache;
  auto& m = cache[{id, method}];
  if (!m) {
    PpfModelOptions o;
    o.method = method;
    m = std::make_shared<PpfModel>(PpfModel::FromMesh(LoadLmo(id), o));
  }
  return m;
}

// ADD(-S) < 0.1 d recall of the best detection over `scenes` occluded scenes of LM-O object `id`.
inline RecallResult RunOccludedScenes(int id, int scenes, std::uint64_t seed, const PpfOptions& options,
                                      const std::string& method = "ppf") {
  const auto& model = LmoModel(id, method);
  const std::vector<Pose> symmetries = LmoSymmetries(id);
  const bool symmetric = !symmetries.empty();
  PpfDetector detector(model, options, symmetries);
  RecallResult r;
  Rng rng(seed);
  for (int i = 0; i < scenes; ++i) {
    const OccludedScene s = MakeOccludedScene(LoadLmo(id), model->diameter(), rng, 0.3, 0.7, id);
    const auto t0 = std::chrono::steady_clock::now();
    const auto dets = detector.Detect(s.rendered.frame);
    r.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++r.scenes;
    if (dets.empty()) continue;
    const auto& v = LoadLmo(id).vertices;
    const double e = symmetric ? AddS(v, dets[0].camera_from_object, s.truth) : Add(v, dets[0].camera_from_object, s.truth);
    if (e < 0.1 * model->diameter()) ++r.correct;
  }
  return r;
}

}  // namespace pickpose::ppf_test
