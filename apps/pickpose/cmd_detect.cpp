// pickpose model build / pickpose detect: PPF and colour PPF (CPPF) model databases and detection.
//   pickpose model build --method ppf|cppf --model MESH_OR_CLOUD [--scale 0.001] --out FILE
//   pickpose detect --dataset DIR --method ppf|cppf [--split test] [--obj-ids 1,5] --out results.csv
//   pickpose detect --rgb PNG --depth PNG --camera JSON --model FILE [--overlay out.png]
// Only flags, options structs and library calls here (apps/pickpose/command.h).
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "command.h"

#if defined(PICKPOSE_HAS_PPF) && defined(PICKPOSE_HAS_IO)
#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/parallel.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/config.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/interpretation.h"
#include "pickpose/ppf/model.h"

namespace pickpose::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct PpfConfig {
  PpfModelOptions model;
  PpfOptions detect;
  InterpretationOptions interpretation;
};

PpfConfig LoadConfig(const std::string& path, const std::string& method) {
  PpfConfig c;
  c.detect.threads = 0;  // the CLI uses every core unless the config or --threads says otherwise
  if (!path.empty()) {
    const nlohmann::json j = ReadConfigFile(path);
    if (j.is_object() && j.contains("ppf_model")) ApplyOptions(j.at("ppf_model"), c.model, path + ": ppf_model");
    if (j.is_object() && j.contains("ppf")) ApplyOptions(j.at("ppf"), c.detect, path + ": ppf");
    if (j.is_object() && j.contains("interpretation"))
      ApplyOptions(j.at("interpretation"), c.interpretation, path + ": interpretation");
  }
  if (!method.empty()) c.model.method = method;
  if (ThreadsGiven()) c.detect.threads = RequestedThreads();  // flags override the config
  RequireValid(c.model, path.empty() ? "ppf_model options" : path + ": ppf_model");
  RequireValid(c.detect, path.empty() ? "ppf options" : path + ": ppf");
  RequireValid(c.interpretation, path.empty() ? "interpretation options" : path + ": interpretation");
  return c;
}

bool HasExtension(const std::string& path, const std::string& ext) {
  std::string e = fs::path(path).extension().string();
  for (auto& ch : e) ch = static_cast<char>(std::tolower(ch));
  return e == ext;
}

// A database from a mesh (faces: surface sampling) or a bare cloud (.pcd or a PLY without faces).
PpfModel BuildModel(const std::string& path, double scale, const PpfModelOptions& options) {
  const Mesh mesh = ReadMesh(path, scale);
  // Bin-picking objects span millimetres to a few metres; a larger model is almost surely a
  // file in millimetres read as metres, which would silently find nothing.
  const Bounds bounds = ComputeBounds(mesh.vertices);
  const double span = bounds.Valid() ? (bounds.max - bounds.min).cast<double>().norm() : 0.0;
  Require(span <= 5.0, path, ": the model spans ", span, " m after --scale ", scale,
          "; if the file is in millimetres pass --scale 0.001");
  if (!mesh.faces.empty()) return PpfModel::FromMesh(mesh, options);
  PointCloud cloud;
  cloud.points = mesh.vertices;
  if (mesh.HasNormals()) cloud.normals = mesh.normals;
  if (mesh.HasColors()) cloud.colors = mesh.colors;
  if (HasExtension(path, ".pcd")) cloud = ReadCloud(path, scale);
  return PpfModel::FromCloud(cloud, options);
}

// Loads a cached database when it was built with the same options, else builds and caches it.
std::shared_ptr<PpfModel> CachedModel(const std::string& source, double scale, const PpfModelOptions& options,
                                      const std::string& cache_file) {
  if (fs::exists(cache_file)) {
    try {
      PpfModel m = PpfModel::Load(cache_file);
      if (OptionsToJson(m.options()) == OptionsToJson(options)) return std::make_shared<PpfModel>(std::move(m));
    } catch (const Error&) {
      // A stale or foreign cache file is rebuilt below.
    }
  }
  auto m = std::make_shared<PpfModel>(BuildModel(source, scale, options));
  m->Save(cache_file);
  return m;
}

nlohmann::json DetectionJson(const Detection& d) {
  return {{"camera_from_object", RowMajor(d.camera_from_object)},
          {"score", d.score},
          {"confidence", d.confidence},
          {"votes", d.votes},
          {"fitness", d.fitness},
          {"outline", d.outline}};
}

// --- pickpose model build -------------------------------------------------------------------
struct BuildArgs {
  std::string method = "ppf", model, out, config;
  double scale = 1.0;
};

void RunBuild(const BuildArgs& a) {
  const PpfConfig c = LoadConfig(a.config, a.method);
  const auto t0 = Clock::now();
  const PpfModel m = BuildModel(a.model, a.scale, c.model);
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  m.Save(a.out);
  nlohmann::json j = {{"model", a.model},       {"out", a.out},
                      {"method", c.model.method}, {"diameter_m", m.diameter()},
                      {"points", m.cloud().size()}, {"pairs", m.num_entries()},
                      {"keys", m.num_keys()},     {"train_time_s", seconds}};
  std::cout << j.dump() << std::endl;
}

// --- pickpose detect --------------------------------------------------------------------------
struct DetectArgs {
  std::string method = "ppf", dataset, split = "test", out, cache_dir, config;
  std::vector<int> obj_ids;
  std::string rgb, depth, camera, model, overlay, cloud;
  double scale = 1.0;
  bool each_alone = false;  // dataset mode: no cross-object interpretation
  int image_id = -1;        // --image-id: which image of a scene_camera.json --camera
};

// --camera: a camera.json, or a scene_camera.json with --image-id (io/bop.h ReadBopCamera).
// Sizes a scene_camera.json does not give come from the depth image (or the cloud).
Intrinsics ReadCamera(const DetectArgs& a, double* depth_scale, int width = 0, int height = 0) {
  const BopCamera cam = ReadBopCamera(a.camera, a.image_id >= 0 ? std::optional<int>(a.image_id) : std::nullopt);
  Intrinsics k = cam.intrinsics;
  if (k.width <= 0 || k.height <= 0) {
    k.width = width;
    k.height = height;
  }
  const std::string why = k.Check();
  Require(why.empty(), a.camera, ": ", why);
  *depth_scale = cam.depth_scale;
  return k;
}

void DrawOverlay(ImageU8& image, const PpfModel& model, const std::vector<Detection>& dets, const Intrinsics& k) {
  const Rgb8 colors[3] = {Rgb8(0, 255, 0), Rgb8(255, 200, 0), Rgb8(255, 0, 255)};
  for (std::size_t i = 0; i < dets.size(); ++i) {
    const Rgb8 c = colors[std::min<std::size_t>(i, 2)];
    for (const Vec3f& p : model.cloud().points) {
      const Vec3d q = dets[i].camera_from_object * p.cast<double>();
      if (q.z() <= 0) continue;
      const Vec2d uv = k.Project(q);
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      if (!image.Contains(u, v)) continue;
      for (int ch = 0; ch < 3 && ch < image.channels; ++ch) image.At(u, v, ch) = c[ch];
    }
  }
}

// An organised PCD / PLY scene (metres, camera frame) as an RGB-D frame; its intrinsics from
// --camera or, when absent, fitted to the cloud's pixel grid.
RgbdFrame FrameFromCloud(const DetectArgs& a) {
  const PointCloud cloud = ReadCloud(a.cloud);
  Require(cloud.Organized() && cloud.height > 1, a.cloud, ": the scene cloud is not organised (", cloud.width, "x",
          cloud.height, "): one-frame detection needs an organised cloud or --depth");
  RgbdFrame frame;
  double depth_scale = 1.0;
  frame.intrinsics =
      a.camera.empty() ? IntrinsicsFromOrganizedCloud(cloud) : ReadCamera(a, &depth_scale, cloud.width, cloud.height);
  Require(frame.intrinsics.width == cloud.width && frame.intrinsics.height == cloud.height, a.cloud, ": ", cloud.width,
          "x", cloud.height, " points but the camera is ", frame.intrinsics.width, "x", frame.intrinsics.height);
  frame.depth = DepthFromCloud(cloud);
  if (cloud.HasColors()) {
    frame.color = ImageU8(cloud.width, cloud.height, 3, 0);
    for (std::size_t i = 0; i < cloud.size(); ++i)
      for (int ch = 0; ch < 3; ++ch) frame.color.data[3 * i + ch] = cloud.colors[i][ch];
  }
  return frame;
}

void RunDetectFrame(const DetectArgs& a, const PpfConfig& c) {
  Require(!a.model.empty() && (!a.cloud.empty() || (!a.depth.empty() && !a.camera.empty())),
          "detect on one frame needs --model and either --depth with --camera (and --rgb for cppf or --overlay) "
          "or an organised --cloud");
  RgbdFrame frame;
  if (!a.cloud.empty()) {
    frame = FrameFromCloud(a);
  } else {
    double depth_scale = 1.0;
    const ImageU16 raw = ReadImageU16(a.depth);  // its size fills in a scene_camera.json's
    const Intrinsics camera = ReadCamera(a, &depth_scale, raw.width, raw.height);
    frame = ReadRgbdFrame(a.rgb, a.depth, camera, depth_scale);
  }
  const Intrinsics& k = frame.intrinsics;
  std::shared_ptr<PpfModel> model;
  if (HasExtension(a.model, ".ppf")) model = std::make_shared<PpfModel>(PpfModel::Load(a.model));
  else model = std::make_shared<PpfModel>(BuildModel(a.model, a.scale, c.model));
  PpfDetector detector(model, c.detect);
  PpfStats stats;
  const auto t0 = Clock::now();
  const std::vector<Detection> dets = detector.Detect(frame, &stats);
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  nlohmann::json out = {{"model", a.model}, {"method", model->options().method}, {"time_s", seconds},
                        {"threads", c.detect.threads}};
  out["detections"] = nlohmann::json::array();
  for (const auto& d : dets) out["detections"].push_back(DetectionJson(d));
  out["stages_s"] = {{"preprocess", stats.preprocess}, {"voting", stats.voting}, {"clustering", stats.clustering},
                     {"verification", stats.verification}, {"refinement", stats.refinement}};
  out["counts"] = {{"scene_points", stats.scene_points}, {"reference_points", stats.reference_points},
                   {"hypotheses", stats.hypotheses}, {"clusters", stats.clusters}};
  std::cout << out.dump(2) << std::endl;
  if (!a.overlay.empty()) {
    ImageU8 image = frame.color;
    if (image.Empty()) {
      image = ImageU8(k.width, k.height, 3, 0);
      for (int v = 0; v < k.height; ++v)
        for (int u = 0; u < k.width; ++u) {
          const float z = frame.depth.At(u, v);
          const auto g = static_cast<std::uint8_t>(z > 0 ? std::clamp(255.0 - 120.0 * z, 30.0, 255.0) : 0.0);
          for (int ch = 0; ch < 3; ++ch) image.At(u, v, ch) = g;
        }
    }
    DrawOverlay(image, *model, dets, k);
    WritePng(a.overlay, image);
  }
}

void RunDetectDataset(const DetectArgs& a, const PpfConfig& c) {
  Require(!a.out.empty(), "detect --dataset needs --out results.csv");
  // Detection never reads ground truth: the images are those with rgb/ or depth/ files (or the
  // ones test_targets_bop19.json names), each with its own cam_K and depth_scale.
  BopReadOptions read;
  read.split = a.split;
  read.ground_truth = false;
  const BopDataset dataset = BopDataset::Open(a.dataset, read);
  std::vector<int> ids = a.obj_ids;
  if (ids.empty())
    for (const auto& [id, info] : dataset.objects()) ids.push_back(id);
  const std::string cache = a.cache_dir.empty() ? a.out + ".ppf_cache" : a.cache_dir;
  fs::create_directories(cache);
  // The objects of an image run in parallel, one per worker, each detector serial: every core
  // stays busy through the serial stages too (scene voxels, planes). Detections do not depend
  // on it (each object's go to its own slot; the library's threads give identical results).
  const int workers = WorkerCount(c.detect.threads, ids.size());
  PpfOptions per_object = c.detect;
  if (workers > 1) per_object.threads = 1;
  std::vector<std::unique_ptr<PpfDetector>> detectors;
  std::vector<std::shared_ptr<const PpfModel>> models;
  for (int id : ids) {
    char name[64];
    std::snprintf(name, sizeof name, "obj_%06d_%s.ppf", id, c.model.method.c_str());
    auto model = CachedModel(dataset.ModelPath(id), 0.001, c.model, (fs::path(cache) / name).string());
    detectors.push_back(std::make_unique<PpfDetector>(model, per_object, dataset.object(id).symmetries_discrete));
    models.push_back(model);
  }
  // Longest first (balanced workers): the smaller the object, the more scene points its voxel
  // grid keeps, and the longer its detection.
  std::vector<std::size_t> order(ids.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t x, std::size_t y) { return models[x]->diameter() < models[y]->diameter(); });
  std::vector<PoseEstimate> estimates;
  double total = 0;
  int images = 0, dropped = 0;
  int skipped_no_depth = 0;
  for (const BopImage& image : dataset.images()) {
    const RgbdFrame frame = dataset.LoadFrame(image);
    if (frame.depth.Empty()) {
      ++skipped_no_depth;
      continue;
    }
    // test_targets_bop19.json names the objects of each image (and how many instances): only
    // those are detected, and at most inst_count estimates per object are written, as the BOP
    // 6D-localisation task scores them. Without targets every selected object is detected.
    // (An image without targets, as in test_targets_bop24.json, has every object as a target.)
    std::vector<int> max_estimates(ids.size(), image.targets.empty() ? -1 : 0);
    for (const BopTarget& t : image.targets)
      for (std::size_t i = 0; i < ids.size(); ++i)
        if (ids[i] == t.obj_id) max_estimates[i] += t.inst_count;
    std::vector<PoseEstimate> rows;
    const auto t0 = Clock::now();
    std::vector<ObjectDetections> found(ids.size());
    std::vector<std::size_t> todo;  // indices into ids, in `order`
    for (std::size_t i = 0; i < ids.size(); ++i) {
      found[i].obj_id = ids[i];
      found[i].model = models[i];
    }
    for (std::size_t k : order)
      if (max_estimates[k] != 0) todo.push_back(k);
    std::atomic<std::size_t> next{0};  // the next object to detect: workers take them in turn
    RunWorkers(std::min<int>(workers, std::max<std::size_t>(todo.size(), 1)), [&](int) {
      for (std::size_t k = next++; k < todo.size(); k = next++) found[todo[k]].detections = detectors[todo[k]]->Detect(frame);
    });
    // Each measured surface is one object's: detections fitted onto a larger one of another
    // object are dropped (ppf/interpretation.h).
    if (!a.each_alone && ids.size() > 1) dropped += ResolveSharedSurfaces(found, frame, c.interpretation);
    for (std::size_t i = 0; i < ids.size(); ++i) {
      auto& dets = found[i].detections;  // best first
      if (max_estimates[i] >= 0 && dets.size() > static_cast<std::size_t>(max_estimates[i])) dets.resize(max_estimates[i]);
      for (const Detection& d : dets) {
        PoseEstimate e;
        e.scene_id = image.scene_id;
        e.im_id = image.im_id;
        e.obj_id = ids[i];
        e.score = d.confidence;  // the detector's ranking value (score plus the vote term)
        e.camera_from_object = d.camera_from_object;
        rows.push_back(e);
      }
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    for (auto& r : rows) r.time = seconds;
    estimates.insert(estimates.end(), rows.begin(), rows.end());
    total += seconds;
    ++images;
  }
  WriteResultsCsv(a.out, estimates);
  std::cout << nlohmann::json{{"images", images}, {"estimates", estimates.size()}, {"out", a.out},
                              {"mean_time_s", images ? total / images : 0.0}, {"cache", cache},
                              {"dropped_shared", dropped}, {"skipped_without_depth", skipped_no_depth},
                              {"targets", dataset.targets_file()}}
                   .dump()
            << std::endl;
}

void RunDetect(const DetectArgs& a) {
  const PpfConfig c = LoadConfig(a.config, a.method);
  if (!a.dataset.empty()) RunDetectDataset(a, c);
  else RunDetectFrame(a, c);
}

const RegisterCommand kModel{{
    "model",
    "object model databases: `model build --method ppf|cppf --model MESH --out FILE`",
    [](CLI::App& sub) {
      sub.require_subcommand(1);
      CLI::App* build = sub.add_subcommand("build", "build a PPF / CPPF database from a mesh or cloud");
      auto args = std::make_shared<BuildArgs>();
      build->add_option("--method", args->method, "ppf or cppf")->check(CLI::IsMember({"ppf", "cppf"}))->capture_default_str();
      build->add_option("--model", args->model, "mesh (PLY/OBJ, surface-sampled) or cloud (PCD, PLY without faces)")->required();
      build->add_option("--scale", args->scale, "multiplies coordinates: 0.001 for files in mm")->capture_default_str();
      build->add_option("--out", args->out, "database file to write (.ppf)")->required();
      build->add_option("--config", args->config, "JSON/YAML config file (section \"ppf_model\")");
      build->callback([args] { RunBuild(*args); });
    },
    30}};

const RegisterCommand kDetect{{
    "detect",
    "PPF / CPPF detection: a BOP dataset (--dataset, BOP CSV) or one frame (--depth --camera --model, JSON)",
    [](CLI::App& sub) {
      auto args = std::make_shared<DetectArgs>();
      sub.add_option("--method", args->method, "ppf or cppf")->check(CLI::IsMember({"ppf", "cppf"}))->capture_default_str();
      sub.add_option("--dataset", args->dataset, "BOP dataset folder (every image of the split)");
      sub.add_option("--split", args->split, "split folder")->capture_default_str();
      sub.add_option("--obj-ids", args->obj_ids, "objects to detect (default: all in models_info.json)")->delimiter(',');
      sub.add_option("--out", args->out, "result CSV (dataset mode)");
      sub.add_option("--cache-dir", args->cache_dir, "where model databases are cached (default: OUT.ppf_cache)");
      sub.add_flag("--each-alone", args->each_alone, "dataset mode: keep every object's detections, even those fitted onto another object's surface");
      sub.add_option("--rgb", args->rgb, "colour image (one-frame mode; needed by cppf)");
      sub.add_option("--depth", args->depth, "16-bit depth PNG (one-frame mode)");
      sub.add_option("--camera", args->camera,
                     "BOP camera.json (fx fy cx cy width height depth_scale) or scene_camera.json (with --image-id)");
      sub.add_option("--image-id", args->image_id, "which image of a scene_camera.json --camera (its cam_K, depth_scale)");
      sub.add_option("--cloud", args->cloud, "organised scene cloud (PCD/PLY, metres) instead of --depth; intrinsics fitted unless --camera");
      sub.add_option("--model", args->model, "database (.ppf) or mesh / cloud file (one-frame mode)");
      sub.add_option("--scale", args->scale, "mesh coordinate scale when --model is a mesh (0.001 for mm)")->capture_default_str();
      sub.add_option("--overlay", args->overlay, "write the detections drawn on the image to this PNG");
      sub.add_option("--config", args->config, "JSON/YAML config file (sections \"ppf\" and \"ppf_model\")");
      sub.callback([args] { RunDetect(*args); });
    },
    31}};

}  // namespace
}  // namespace pickpose::app
#endif  // PICKPOSE_HAS_PPF && PICKPOSE_HAS_IO
