#include "pickpose/pipeline/object_detectors.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cctype>
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/fnv1a.h"
#include "pickpose/core/options.h"
#include "pickpose/core/parallel.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/io/config.h"
#include "pickpose/io/mesh_io.h"
#if defined(PICKPOSE_PIPELINE_LPPPF)
#include "pickpose/learn/autoencoder.h"
#include "pickpose/lpppf/plank_detector.h"
#endif

namespace pickpose {
namespace {

namespace fs = std::filesystem;

bool HasExtension(const std::string& path, const std::string& ext) {
  std::string e = fs::path(path).extension().string();
  for (auto& ch : e) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return e == ext;
}

// Bin-picking objects span millimetres to a few metres; a larger model is almost surely a file
// in millimetres read as metres, which would silently find nothing.
void RequirePlausibleSize(const Mesh& mesh, const std::string& path, double scale) {
  const Bounds bounds = ComputeBounds(mesh.vertices);
  const double span = bounds.Valid() ? (bounds.max - bounds.min).cast<double>().norm() : 0.0;
  Require(span <= 5.0, path, ": the model spans ", span, " m after --scale ", scale,
          "; if the file is in millimetres pass --scale 0.001");
}

}  // namespace

bool HasDepthMethod(const std::string& method) {
#if defined(PICKPOSE_PIPELINE_LPPPF)
  if (method == "lpppf" || method == "lpi") return true;
#endif
  return method == "ppf" || method == "cppf";
}

std::string DefaultPatchWeightsPath() { return std::string(PICKPOSE_SOURCE_DIR) + "/data/weights/patch_autoencoder.pae"; }

DetectorConfig LoadDetectorConfig(const std::string& path, const std::string& method, int threads) {
  Require(method == "ppf" || method == "cppf" || method == "lpppf" || method == "lpi", "unknown depth method '", method,
          "' (ppf, cppf, lpppf or lpi)");
  Require(HasDepthMethod(method), "method ", method, ": this build has no libtorch (the learn module); install libtorch-dev and rebuild");
  DetectorConfig c;
  c.method = method;
  c.model.method = method == "cppf" ? "cppf" : "ppf";
#if defined(PICKPOSE_PIPELINE_LPPPF)
  if (method == "lpppf" || method == "lpi") {
    // The measured LPPPF defaults (docs/planks.md): the board sampled at 2.5 % of its diameter,
    // the top cluster only, every pair voting; config sections override. LPI shares the model,
    // the front end, verification, ICP and the outline, and has its own matching (section lpi).
    const PlankDetectorConfig plank = DefaultPlankDetectorConfig();
    c.model = plank.model;
    c.detect = plank.detect;
    c.lpppf_match = plank.match;
    c.outline = plank.outline;
    c.lpi = plank.lpi;
    c.appearance = plank.appearance;
  }
#endif
  if (threads >= 0) c.detect.threads = threads;
  const std::string where = path.empty() ? std::string("defaults") : path;
  if (!path.empty()) {
    const nlohmann::json j = ReadConfigFile(path);
    if (j.is_object() && j.contains("ppf_model")) ApplyOptions(j.at("ppf_model"), c.model, path + ": ppf_model");
    if (j.is_object() && j.contains("ppf")) ApplyOptions(j.at("ppf"), c.detect, path + ": ppf");
    if (j.is_object() && j.contains("interpretation"))
      ApplyOptions(j.at("interpretation"), c.interpretation, path + ": interpretation");
#if defined(PICKPOSE_PIPELINE_LPPPF)
    if (j.is_object() && j.contains("lpppf_match")) ApplyOptions(j.at("lpppf_match"), c.lpppf_match, path + ": lpppf_match");
    if (j.is_object() && j.contains("lpppf_outline")) ApplyOptions(j.at("lpppf_outline"), c.outline, path + ": lpppf_outline");
    if (j.is_object() && j.contains("lpi")) ApplyOptions(j.at("lpi"), c.lpi, path + ": lpi");
    if (j.is_object() && j.contains("lpppf_appearance"))
      ApplyOptions(j.at("lpppf_appearance"), c.appearance, path + ": lpppf_appearance");
#endif
  }
  // The database's kind follows the method, whatever a config's ppf_model says.
  c.model.method = method == "cppf" ? "cppf" : "ppf";
  RequireValid(c.model, where + ": ppf_model");
  RequireValid(c.detect, where + ": ppf");
  RequireValid(c.interpretation, where + ": interpretation");
#if defined(PICKPOSE_PIPELINE_LPPPF)
  RequireValid(c.lpppf_match, where + ": lpppf_match");
  RequireValid(c.outline, where + ": lpppf_outline");
  RequireValid(c.lpi, where + ": lpi");
  RequireValid(c.appearance, where + ": lpppf_appearance");
#endif
  return c;
}

PpfModel BuildPpfModel(const std::string& path, double scale, const PpfModelOptions& options) {
  const Mesh mesh = ReadMesh(path, scale);
  RequirePlausibleSize(mesh, path, scale);
  if (!mesh.faces.empty()) return PpfModel::FromMesh(mesh, options);
  PointCloud cloud;
  cloud.points = mesh.vertices;
  if (mesh.HasNormals()) cloud.normals = mesh.normals;
  if (mesh.HasColors()) cloud.colors = mesh.colors;
  if (HasExtension(path, ".pcd")) cloud = ReadCloud(path, scale);
  return PpfModel::FromCloud(cloud, options);
}

std::shared_ptr<PpfModel> CachedPpfModel(const std::string& source, double scale, const PpfModelOptions& options,
                                         const std::string& cache_file) {
  if (fs::exists(cache_file)) {
    try {
      PpfModel m = PpfModel::Load(cache_file);
      if (OptionsToJson(m.options()) == OptionsToJson(options)) return std::make_shared<PpfModel>(std::move(m));
    } catch (const Error&) {
      // A stale, foreign or corrupt cache file is rebuilt below.
    }
  }
  auto m = std::make_shared<PpfModel>(BuildPpfModel(source, scale, options));
  m->Save(cache_file);
  return m;
}

#if defined(PICKPOSE_PIPELINE_LPPPF)
namespace {

// FNV-1a of a mesh's geometry, texture coordinates and texture.
std::uint64_t MeshContentHash(const Mesh& mesh) {
  Fnv1a h;
  const auto add = [&h](const auto& v) {
    const std::uint64_t n = v.size();
    h.Add(&n, sizeof n);
    if (n) h.Add(v.data(), n * sizeof(v[0]));
  };
  add(mesh.vertices);
  add(mesh.faces);
  add(mesh.uvs);
  add(mesh.texture.data);
  const int dims[3] = {mesh.texture.width, mesh.texture.height, mesh.texture.channels};
  h.Add(dims, sizeof dims);
  return h.value;
}

// The LPPPF database of `board` from `cache_file` when it was made with these options and
// weights (LpppfModel::Load checks the weights), else built and saved there.
std::shared_ptr<LpppfModel> CachedLpppfModel(const Mesh& board, const PpfModelOptions& options,
                                             const PatchAutoencoder& encoder, const PatchOptions& patch,
                                             const std::string& cache_file) {
  if (fs::exists(cache_file)) {
    try {
      LpppfModel m = LpppfModel::Load(cache_file, encoder);
      if (OptionsToJson(m.geometry()->options()) == OptionsToJson(options) &&
          OptionsToJson(m.patch_options()) == OptionsToJson(patch))
        return std::make_shared<LpppfModel>(std::move(m));
    } catch (const Error&) {
      // Stale (other weights or options), foreign or corrupt: rebuilt below.
    }
  }
  auto m = std::make_shared<LpppfModel>(LpppfModel::Build(board, options, encoder, patch));
  m->Save(cache_file, encoder);
  return m;
}

}  // namespace
#endif

struct ObjectDetectors::Impl {
  int workers = 1;
  std::vector<std::unique_ptr<PpfDetector>> detectors;
  std::vector<std::shared_ptr<const PpfModel>> models;
  std::vector<std::size_t> order;  // the order in which workers take the objects
#if defined(PICKPOSE_PIPELINE_LPPPF)
  std::vector<std::unique_ptr<PlankDetector>> planks;  // lpppf, lpi (then `detectors` is empty)
#endif
};

#if defined(PICKPOSE_PIPELINE_LPPPF)
PlankDetectorConfig PlankConfigOf(const DetectorConfig& config) {
  PlankDetectorConfig plank;
  plank.method = config.method;
  plank.model = config.model;
  plank.detect = config.detect;
  plank.match = config.lpppf_match;
  plank.outline = config.outline;
  plank.lpi = config.lpi;
  plank.appearance = config.appearance;
  return plank;
}
#endif

ObjectDetectors::ObjectDetectors(const BopModels& models, const std::vector<int>& obj_ids, const DetectorConfig& config,
                                 const std::string& cache_dir)
    : ids_(obj_ids), cache_(cache_dir), config_(config), impl_(std::make_unique<Impl>()) {
  Require(HasDepthMethod(config.method), "unknown or unavailable depth method '", config.method, "'");
  if (ids_.empty())
    for (const auto& [id, info] : models.objects) ids_.push_back(id);
  for (int id : ids_) models.object(id);  // unknown ids fail here, naming the folder
  // The objects of an image run in parallel, one per worker, each detector serial: every core
  // stays busy through the serial stages too (scene voxels, planes). Detections do not depend on
  // it (each object's go to its own slot; the library's threads give identical results).
  impl_->workers = WorkerCount(config.detect.threads, ids_.size());
  PpfOptions per_object = config.detect;
  if (impl_->workers > 1) per_object.threads = 1;
#if defined(PICKPOSE_PIPELINE_LPPPF)
  if (config.method == "lpppf" || config.method == "lpi") {
    const std::string path = config.weights.empty() ? DefaultPatchWeightsPath() : config.weights;
    auto encoder = std::make_shared<PatchAutoencoder>(PatchAutoencoder::Load(path));
    const PatchOptions patch = PatchOptionsOf(*encoder, path);
    fs::create_directories(cache_);
    PlankDetectorConfig plank = PlankConfigOf(config);
    plank.detect = per_object;
    for (int id : ids_) {
      const Mesh mesh = models.Load(id);
      // The file name carries the board's content hash: another scan under the same id (a new
      // dataset sharing the cache folder) is another database.
      char name[96];
      std::snprintf(name, sizeof name, "obj_%06d_lpppf_%016llx.lppf", id,
                    static_cast<unsigned long long>(MeshContentHash(mesh)));
      auto lpppf = CachedLpppfModel(mesh, config.model, *encoder, patch, (fs::path(cache_) / name).string());
      impl_->models.push_back(lpppf->geometry());
      impl_->planks.push_back(
          std::make_unique<PlankDetector>(mesh, lpppf, encoder, plank, models.object(id).symmetries_discrete));
    }
  }
#endif
  if (config.method != "lpppf" && config.method != "lpi") {
    fs::create_directories(cache_);
    for (int id : ids_) {
      char name[64];
      std::snprintf(name, sizeof name, "obj_%06d_%s.ppf", id, config.model.method.c_str());
      auto model = CachedPpfModel(models.MeshPath(id), 0.001, config.model, (fs::path(cache_) / name).string());
      impl_->detectors.push_back(std::make_unique<PpfDetector>(model, per_object, models.object(id).symmetries_discrete));
      impl_->models.push_back(model);
    }
  }
  // Longest first (balanced workers): the smaller the object, the more scene points its voxel
  // grid keeps, and the longer its detection.
  impl_->order.resize(ids_.size());
  for (std::size_t i = 0; i < impl_->order.size(); ++i) impl_->order[i] = i;
  std::stable_sort(impl_->order.begin(), impl_->order.end(), [&](std::size_t x, std::size_t y) {
    return impl_->models[x]->diameter() < impl_->models[y]->diameter();
  });
}

ObjectDetectors::~ObjectDetectors() = default;

std::shared_ptr<const PpfModel> ObjectDetectors::model(int obj_id) const {
  for (std::size_t i = 0; i < ids_.size(); ++i)
    if (ids_[i] == obj_id) return impl_->models[i];
  Fail("object ", obj_id, " is not loaded");
}

std::vector<ObjectDetections> ObjectDetectors::Detect(const RgbdFrame& frame, const std::vector<int>& max_estimates,
                                                      std::vector<ObjectDetectStats>* stats) const {
  Require(max_estimates.empty() || max_estimates.size() == ids_.size(), "ObjectDetectors::Detect: ",
          max_estimates.size(), " max_estimates entries for ", ids_.size(), " objects");
  std::vector<ObjectDetections> found(ids_.size());
  std::vector<std::size_t> todo;  // indices into ids_, in `order`
  for (std::size_t i = 0; i < ids_.size(); ++i) {
    found[i].obj_id = ids_[i];
    found[i].model = impl_->models[i];
  }
  for (std::size_t k : impl_->order)
    if (max_estimates.empty() || max_estimates[k] != 0) todo.push_back(k);
  // One back-projection for every object (PpfDetector::Detect(frame) would make one each).
  Require(!frame.depth.Empty(), "detection: the frame has no depth (the depth methods need it)");
  const std::string why = frame.Check();
  Require(why.empty(), "detection: invalid frame: ", why);
  const PointCloud cloud = CloudFromDepth(frame.depth, frame.intrinsics, frame.color.Empty() ? nullptr : &frame.color);
  if (stats) stats->assign(ids_.size(), ObjectDetectStats{});
  std::atomic<std::size_t> next{0};  // the next object to detect: workers take them in turn
  RunWorkers(std::min<int>(impl_->workers, static_cast<int>(std::max<std::size_t>(todo.size(), 1))), [&](int) {
    for (std::size_t k = next++; k < todo.size(); k = next++) {
      std::vector<Detection>& dets = found[todo[k]].detections;
      ObjectDetectStats* s = stats ? &(*stats)[todo[k]] : nullptr;  // each worker writes its own entries
      const auto t0 = std::chrono::steady_clock::now();
#if defined(PICKPOSE_PIPELINE_LPPPF)
      // Boards: region by region, the outline (boards slide along their length under ICP) and
      // the optional appearance check (lpppf/plank_detector.h).
      if (!impl_->planks.empty()) {
        dets = impl_->planks[todo[k]]->Detect(frame, s ? &s->ppf : nullptr, s ? &s->outline : nullptr, &cloud);
      } else
#endif
      {
        dets = impl_->detectors[todo[k]]->Detect(cloud, &frame.intrinsics, s ? &s->ppf : nullptr, {},
                                                 frame.up ? &*frame.up : nullptr);
      }
      if (s) s->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  });
  return found;
}

int ObjectDetectors::Interpret(std::vector<ObjectDetections>& found, const RgbdFrame& frame) const {
  if (found.size() < 2) return 0;
  return ResolveSharedSurfaces(found, frame, config_.interpretation);
}

}  // namespace pickpose
