// pickpose model build / pickpose detect: PPF and colour PPF (CPPF) model databases and detection.
//   pickpose model build --method ppf|cppf --model MESH_OR_CLOUD [--scale 0.001] --out FILE
//   pickpose detect --dataset DIR --method ppf|cppf [--split test] [--obj-ids 1,5] --out results.csv
//   pickpose detect --rgb PNG --depth PNG --camera JSON --model FILE [--overlay out.png]
// Only flags, options structs and library calls here (apps/pickpose/command.h).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "command.h"
#if defined(PICKPOSE_HAS_KEYPOINTS_NET) && defined(PICKPOSE_HAS_LEARN)
#include "keypoints_cli.h"
#include "reliability_json.h"
#endif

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
#if defined(PICKPOSE_HAS_EVAL)
#include "pickpose/eval/overlay.h"
#include "pickpose/eval/pose_error.h"
#endif
#include "pickpose/ppf/calibration.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/interpretation.h"
#include "pickpose/ppf/model.h"
#include "pickpose/pipeline/dataset_detection.h"
#include "pickpose/pipeline/object_detectors.h"
#if defined(PICKPOSE_HAS_LPPPF)
#include "pickpose/learn/autoencoder.h"
#include "pickpose/lpppf/lpi.h"
#include "pickpose/lpppf/lpppf.h"
#include "pickpose/lpppf/outline.h"
#include "pickpose/lpppf/plank_detector.h"
#endif

namespace pickpose::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// The method's configuration as `detect` runs it: every core unless the config or --threads
// says otherwise (flags override the config); lpppf's encoder threads follow --threads
// (CONVENTIONS.md: the apps set them).
DetectorConfig LoadConfig(const std::string& path, const std::string& method) {
  DetectorConfig c = LoadDetectorConfig(path, method, 0);
#if defined(PICKPOSE_HAS_LPPPF)
  if ((method == "lpppf" || method == "lpi") && ThreadsGiven()) SetTorchThreads(RequestedThreads());
#endif
  if (ThreadsGiven()) c.detect.threads = RequestedThreads();
  return c;
}

nlohmann::json DetectionJson(const Detection& d) {
  return {{"camera_from_object", RowMajor(d.camera_from_object)},
          {"score", d.score},
          {"confidence", d.confidence},
          {"votes", d.votes},
          {"fitness", d.fitness},
          {"outline", d.outline},
          {"seen", d.seen},
          {"vote_share", d.vote_share},
          {"vote_density", d.vote_density},
          {"probability", d.probability}};
}

// --- pickpose model build -------------------------------------------------------------------
struct BuildArgs {
  std::string method = "ppf", model, out, config;
  double scale = 1.0;
};

void RunBuild(const BuildArgs& a) {
  const DetectorConfig c = LoadConfig(a.config, a.method);
  const auto t0 = Clock::now();
  const PpfModel m = BuildPpfModel(a.model, a.scale, c.model);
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
  std::string method = "ppf", dataset, split = "test", out, cache_dir, config, weights, models;
  std::vector<int> obj_ids;
  std::string rgb, depth, camera, model, overlay, cloud;
  double scale = 1.0;
  bool each_alone = false;  // dataset mode: no cross-object interpretation
  int image_id = -1;        // --image-id: which image of a scene_camera.json --camera
  std::string roi;          // --roi u0,v0,u1,v1: only these pixels are searched
};

// --camera: a camera.json, or a scene_camera.json with --image-id (io/bop.h ReadBopCamera).
// Sizes a scene_camera.json does not give come from the depth image (or the cloud). `up` gets
// up in the camera frame when the scene_camera.json gives the camera's pose (cam_R_w2c, world =
// robot base, z up).
Intrinsics ReadCamera(const DetectArgs& a, double* depth_scale, int width = 0, int height = 0,
                      std::optional<Vec3d>* up = nullptr) {
  const BopCamera cam = ReadBopCamera(a.camera, a.image_id >= 0 ? std::optional<int>(a.image_id) : std::nullopt);
  Intrinsics k = cam.intrinsics;
  if (k.width <= 0 || k.height <= 0) {
    k.width = width;
    k.height = height;
  }
  const std::string why = k.Check();
  Require(why.empty(), a.camera, ": ", why);
  *depth_scale = cam.depth_scale;
  if (up && cam.camera_from_world) *up = UpInCamera(*cam.camera_from_world);
  return k;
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
      a.camera.empty() ? IntrinsicsFromOrganizedCloud(cloud)
                       : ReadCamera(a, &depth_scale, cloud.width, cloud.height, &frame.up);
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

// The model's discrete symmetries when it lies in a BOP models folder (obj_NNNNNN.<ext> beside a
// models_info.json that lists that object), as dataset mode clusters poses with them; none
// otherwise. A malformed models_info.json there is an Error naming it.
std::vector<Pose> SymmetriesBesideModel(const std::string& model_path) {
  const fs::path path(model_path);
  const std::string name = path.stem().string();
  if (name.size() != 10 || name.rfind("obj_", 0) != 0 ||
      !std::all_of(name.begin() + 4, name.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
    return {};
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  if (!fs::exists(folder / "models_info.json")) return {};
  const BopModels models = ReadBopModels(folder.string());
  const auto it = models.objects.find(std::stoi(name.substr(4)));
  return it == models.objects.end() ? std::vector<Pose>{} : it->second.symmetries_discrete;
}

void RunDetectFrame(const DetectArgs& a, const DetectorConfig& c) {
  Require(!a.model.empty() && (!a.cloud.empty() || (!a.depth.empty() && !a.camera.empty())),
          "detect on one frame needs --model and either --depth with --camera (and --rgb for cppf or --overlay) "
          "or an organised --cloud");
  RgbdFrame frame;
  if (!a.cloud.empty()) {
    frame = FrameFromCloud(a);
  } else {
    double depth_scale = 1.0;
    const ImageU16 raw = ReadImageU16(a.depth);  // its size fills in a scene_camera.json's
    std::optional<Vec3d> up;
    const Intrinsics camera = ReadCamera(a, &depth_scale, raw.width, raw.height, &up);
    frame = ReadRgbdFrame(a.rgb, a.depth, camera, depth_scale);
    frame.up = up;
  }
  if (!a.roi.empty()) MaskDepthOutsideRoi(frame.depth, ParseRoi(a.roi));
  // LPI's correspondences are the patch codes alone: without colour it could find nothing.
  Require(c.method != "lpi" || !frame.color.Empty(),
          "detect --method lpi needs a colour image (--rgb, or a --cloud with colours) for the patch codes");
  const Intrinsics& k = frame.intrinsics;
  const std::vector<Pose> symmetries = SymmetriesBesideModel(a.model);
  std::shared_ptr<const PpfModel> model;
  PpfStats stats;
  std::vector<Detection> dets;
  std::vector<double> appearance;  // lpppf_appearance.enabled: each detection's NCC
  bool appearance_on = false;
  double outline_seconds = 0, seconds = 0;
#if defined(PICKPOSE_HAS_LPPPF)
  if (c.method == "lpppf" || c.method == "lpi") {
    // As in dataset mode (pipeline/): the plank recogniser, region by region, with the outline
    // and the optional appearance check (lpppf/plank_detector.h).
    const std::string path = a.weights.empty() ? DefaultPatchWeightsPath() : a.weights;
    auto encoder = std::make_shared<PatchAutoencoder>(PatchAutoencoder::Load(path));
    const PatchOptions patch = PatchOptionsOf(*encoder, path);
    const Mesh board = ReadMesh(a.model, a.scale);
    const Bounds bounds = ComputeBounds(board.vertices);
    const double span = bounds.Valid() ? (bounds.max - bounds.min).cast<double>().norm() : 0.0;
    Require(span <= 5.0, a.model, ": the model spans ", span, " m after --scale ", a.scale,
            "; if the file is in millimetres pass --scale 0.001");
    const PlankDetectorConfig plank = PlankConfigOf(c);
    auto lpppf = std::make_shared<LpppfModel>(LpppfModel::Build(board, c.model, *encoder, patch));
    model = lpppf->geometry();
    const PlankDetector detector(board, lpppf, encoder, plank, symmetries);
    const auto t0 = Clock::now();
    dets = detector.Detect(frame, &stats, &outline_seconds, nullptr, &appearance);
    appearance_on = plank.appearance.enabled;
    seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  }
#endif
  if (!model) {
    if (fs::path(a.model).extension() == ".ppf") model = std::make_shared<PpfModel>(PpfModel::Load(a.model));
    else model = std::make_shared<PpfModel>(BuildPpfModel(a.model, a.scale, c.model));
    const PpfDetector detector(model, c.detect, symmetries);
    const auto t0 = Clock::now();
    dets = detector.Detect(frame, &stats);
    seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  }
  const double describe_seconds = stats.describe;
  nlohmann::json out = {{"model", a.model}, {"method", c.method}, {"time_s", seconds},
                        {"threads", c.detect.threads}, {"symmetries", symmetries.size()}};
  out["detections"] = nlohmann::json::array();
  for (std::size_t i = 0; i < dets.size(); ++i) {
    nlohmann::json d = DetectionJson(dets[i]);
    if (appearance_on && i < appearance.size()) d["appearance_ncc"] = appearance[i];
    out["detections"].push_back(d);
  }
  out["stages_s"] = {{"preprocess", stats.preprocess}, {"subsample", stats.subsample}, {"planes", stats.planes},
                     {"describe", describe_seconds}, {"voting", stats.voting},
                     {"clustering", stats.clustering}, {"verification", stats.verification}, {"refinement", stats.refinement},
                     {"outline", outline_seconds}};
  out["counts"] = {{"scene_points", stats.scene_points}, {"reference_points", stats.reference_points},
                   {"hypotheses", stats.hypotheses}, {"clusters", stats.clusters}};
  std::cout << out.dump(2) << std::endl;
  if (!a.overlay.empty()) {  // the server viewer's drawing (eval/overlay.h): outlines and axes
#if !defined(PICKPOSE_HAS_EVAL)
    Fail("--overlay: this build has no eval module (PICKPOSE_MODULES)");
#else
    ImageU8 image = OverlayBase(frame);
    std::vector<OverlayItem> items;
    for (const Detection& d : dets) {
      OverlayItem item;
      item.model_points = &model->cloud().points;
      item.camera_from_object = d.camera_from_object;
      item.axis_length = 0.5 * model->diameter();
      item.point_radius = 0.6 * model->options().tau_d * model->diameter();
      items.push_back(item);
    }
    DrawOverlay(image, k, items);
    WritePng(a.overlay, image);
#endif
  }
}

void RunDetectDataset(const DetectArgs& a, const DetectorConfig& c) {
  Require(!a.out.empty(), "detect --dataset needs --out results.csv");
  // Detection never reads ground truth: the images are those with rgb/ or depth/ files (or the
  // ones test_targets_bop19.json names), each with its own cam_K and depth_scale.
  BopReadOptions read;
  read.split = a.split;
  read.ground_truth = false;
  const BopDataset dataset = BopDataset::Open(a.dataset, read);
  DetectorConfig config = c;
  config.weights = a.weights;
  const ObjectDetectors set(dataset.models(), a.obj_ids, config, a.cache_dir.empty() ? a.out + ".ppf_cache" : a.cache_dir);
  DatasetDetectionOptions options;
  if (!a.roi.empty()) options.roi = ParseRoi(a.roi);
  options.each_alone = a.each_alone;
  const DatasetDetection run = DetectDataset(set, dataset, options);
  WriteResultsCsv(a.out, run.estimates);
  // Where an image's time goes: each stage summed over the image's objects (which run in
  // parallel, so the sum exceeds the image's wall time with several workers), mean over images.
  const ObjectDetectStats mean = run.MeanStages();
  const PpfStats& st = mean.ppf;
  const nlohmann::json stages = {{"preprocess", st.preprocess},     {"subsample", st.subsample},
                                 {"planes", st.planes},             {"describe", st.describe},
                                 {"voting", st.voting},             {"clustering", st.clustering},
                                 {"verification", st.verification}, {"refinement", st.refinement},
                                 {"outline", mean.outline},         {"detectors", mean.seconds}};
  std::cout << nlohmann::json{{"images", run.images}, {"estimates", run.estimates.size()}, {"out", a.out},
                              {"mean_time_s", run.MeanSeconds()}, {"cache", set.cache_dir()},
                              {"dropped_shared", run.dropped_shared}, {"skipped_without_depth", run.skipped_without_depth},
                              {"targets", dataset.targets_file()}, {"mean_object_stages_s", stages}}
                   .dump()
            << std::endl;
}

#if defined(PICKPOSE_HAS_EVAL)
// --- pickpose calibrate ppf ------------------------------------------------------------------
// Fits the score calibration (ppf/calibration.h) on a BOP dataset with ground truth (simulated
// clutter scenes): every object of every image is detected with the uncalibrated detector, each
// returned pose is labelled correct when its ADD(-S) to an instance of that object is below
// 0.1 d (ADD-S for symmetric objects), and a logistic model maps its features to the label.
// Objects absent from an image are detected too: their poses are the negatives a cell sees.
struct CalibrateArgs {
  std::string method = "ppf", split = "test", out, cache_dir, config, samples;
  std::vector<std::string> datasets;
  std::vector<int> obj_ids;
  int per_object = 5;
  bool test = false;  // measure the configured calibration instead of fitting one
  std::string samples_in;               // fit from a samples CSV of an earlier run (no detection)
  std::vector<std::string> features;    // features the fit may use (others get 0); empty: all
};

bool ParseNumber(const std::string& text, double* value) {
  char* end = nullptr;
  *value = std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0' && std::isfinite(*value);
}

// A samples CSV written by `calibrate ppf --samples`: features and labels, in file order.
void ReadCalibrationSamples(const std::string& path, std::vector<std::vector<double>>& rows, std::vector<int>& labels,
                            std::vector<int>& images_of, std::vector<std::string>& lines) {
  std::ifstream in(path);
  Require(in.good(), path, ": cannot open the calibration samples");
  std::string line;
  std::getline(in, line);
  Require(line.rfind("scene_id,im_id,obj_id,score,fitness,outline,seen,vote_share,vote_density,", 0) == 0, path,
          ": not a samples CSV of this version (header ", line, ")");
  int image = -1;
  std::string last_key;
  for (int n = 2; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) {
      double x = 0;
      Require(ParseNumber(cell, &x), path, ": line ", n, ": '", cell, "' is not a number");
      v.push_back(x);
    }
    Require(v.size() == 13, path, ": line ", n, ": ", v.size(), " columns, expected 13");
    const std::string key = std::to_string(static_cast<long>(v[0])) + "/" + std::to_string(static_cast<long>(v[1]));
    if (key != last_key) ++image, last_key = key;
    rows.push_back({1.0, v[3], v[4], v[5], v[6], v[7], v[8]});
    labels.push_back(v[12] != 0);
    images_of.push_back(image);
    lines.push_back(line);
  }
}

void RunCalibrate(const CalibrateArgs& a) {
  DetectorConfig c = LoadConfig(a.config, a.method);
  if (a.test) {  // the detector as configured, every pose kept: is its probability honest?
    Require(!c.detect.calibration.empty(), "calibrate ppf --test: the configuration has no calibration to test");
    c.detect.min_probability = 0;
  } else {
    c.detect.calibration.clear();  // the features of the uncalibrated detector
  }
  c.detect.max_detections = a.per_object;
  std::vector<std::vector<double>> rows;
  std::vector<int> labels, images_of;
  std::vector<std::string> sample_lines;
  int images = 0;
  const auto t0 = Clock::now();
  Require(a.datasets.empty() != a.samples_in.empty(), "calibrate ppf: give --dataset (detect and label) or --samples-in (an earlier run's samples), not both");
  if (!a.samples_in.empty()) {
    ReadCalibrationSamples(a.samples_in, rows, labels, images_of, sample_lines);
    images = images_of.empty() ? 0 : images_of.back() + 1;
  }
  for (std::size_t n = 0; n < a.datasets.size(); ++n) {
    const BopDataset dataset = BopDataset::Open(a.datasets[n], a.split);  // labels need ground truth
    // One cache folder per dataset: two datasets may hold different meshes under one id.
    const std::string cache = (a.cache_dir.empty() ? a.out + ".ppf_cache" : a.cache_dir) + "/" + std::to_string(n);
    const ObjectDetectors set(dataset.models(), a.obj_ids, c, cache);
    std::map<int, std::vector<Vec3f>> points;  // evaluation models
    for (int id : set.ids()) points[id] = dataset.LoadModel(id, true).vertices;
    for (const BopImage& image : dataset.images()) {
      const RgbdFrame frame = dataset.LoadFrame(image);
      if (frame.depth.Empty()) continue;
      const std::vector<ObjectDetections> found = set.Detect(frame, std::vector<int>(set.ids().size(), -1));
      for (std::size_t i = 0; i < set.ids().size(); ++i) {
        const int id = set.ids()[i];
        const BopObjectInfo& info = dataset.object(id);
        for (const Detection& d : found[i].detections) {
          double error = std::numeric_limits<double>::infinity();
          for (const BopInstance& g : image.gt)
            if (g.obj_id == id)
              error = std::min(error, info.Symmetric() ? AddS(points[id], d.camera_from_object, g.camera_from_object)
                                                       : Add(points[id], d.camera_from_object, g.camera_from_object));
          const int correct = error < 0.1 * info.diameter;
          const auto f = ScoreFeatures(d);
          rows.emplace_back(f.begin(), f.end());
          labels.push_back(correct);
          images_of.push_back(images);
          char line[256];
          std::snprintf(line, sizeof line, "%d,%d,%d,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%d,%.6f,%.6f,%d",
                        image.scene_id, image.im_id, id, d.score, d.fitness, d.outline, d.seen, d.vote_share,
                        d.vote_density, d.votes, d.probability,
                        std::isfinite(error) ? error / info.diameter : -1.0, correct);
          sample_lines.push_back(line);
        }
      }
      ++images;
      std::fprintf(stderr, "\rcalibrate: dataset %zu / %zu, %d images, %zu poses", n + 1, a.datasets.size(), images,
                   rows.size());
    }
  }
  std::fprintf(stderr, "\n");
  Require(!rows.empty(), "calibrate: no detections to calibrate on (no depth images, or nothing detected)");
  if (!a.features.empty() && !a.test) {  // features left out get coefficient 0 (the ridge keeps it there)
    std::vector<bool> used(kScoreFeatures, false);
    used[0] = true;
    for (const std::string& f : a.features) {
      int k = 1;
      while (k < kScoreFeatures && f != ScoreFeatureName(k)) ++k;
      Require(k < kScoreFeatures, "calibrate ppf --features: unknown feature '", f,
              "' (score, fitness, outline, seen, vote_share, vote_density)");
      used[k] = true;
    }
    for (auto& r : rows)
      for (int k = 0; k < kScoreFeatures; ++k)
        if (!used[k]) r[k] = 0;
  }
  if (!a.samples.empty()) {
    std::ofstream sf(a.samples);
    Require(sf.good(), a.samples, ": cannot open for writing");
    sf << "scene_id,im_id,obj_id,score,fitness,outline,seen,vote_share,vote_density,votes,probability,add_over_d,correct\n";
    for (const auto& l : sample_lines) sf << l << "\n";
  }
  if (a.test) {
    const auto bins = Reliability(LogisticProbabilities(rows, c.detect.calibration), labels);
    int positives = 0;
    for (int l : labels) positives += l;
    const nlohmann::json report = {{"datasets", a.datasets}, {"samples_in", a.samples_in}, {"method", c.model.method}, {"images", images},
                                   {"poses", rows.size()}, {"correct", positives}, {"ece", ExpectedCalibrationError(bins)},
                                   {"bins", ReliabilityJson(bins)}};
    std::ofstream file(a.out);
    Require(file.good(), a.out, ": cannot open for writing");
    file << nlohmann::json{{"calibration_report", report}}.dump(2) << "\n";
    std::cout << report.dump() << std::endl;
    return;
  }
  // Held-out check: fit on the even images, measure the odd ones; then fit on all.
  std::vector<std::vector<double>> fit_rows, test_rows;
  std::vector<int> fit_labels, test_labels;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    (images_of[k] % 2 == 0 ? fit_rows : test_rows).push_back(rows[k]);
    (images_of[k] % 2 == 0 ? fit_labels : test_labels).push_back(labels[k]);
  }
  nlohmann::json held_out = nullptr;
  if (!fit_rows.empty() && !test_rows.empty()) {
    const std::vector<double> w = FitLogistic(fit_rows, fit_labels);
    const auto bins = Reliability(LogisticProbabilities(test_rows, w), test_labels);
    held_out = {{"poses", test_rows.size()}, {"ece", ExpectedCalibrationError(bins)}, {"bins", ReliabilityJson(bins)}};
  }
  const std::vector<double> w = FitLogistic(rows, labels);
  const auto bins = Reliability(LogisticProbabilities(rows, w), labels);
  int positives = 0;
  for (int l : labels) positives += l;
  nlohmann::json names = nlohmann::json::array();
  for (int k = 0; k < kScoreFeatures; ++k) names.push_back(ScoreFeatureName(k));
  const nlohmann::json out = {
      {"ppf", {{"calibration", w}, {"min_probability", c.detect.min_probability}}},
      {"calibration_report",
       {{"datasets", a.datasets}, {"samples_in", a.samples_in}, {"method", c.model.method}, {"images", images}, {"poses", rows.size()},
        {"correct", positives}, {"features", names}, {"ece", ExpectedCalibrationError(bins)},
        {"bins", ReliabilityJson(bins)}, {"held_out", held_out},
        {"seconds", std::chrono::duration<double>(Clock::now() - t0).count()}}}};
  std::ofstream file(a.out);
  Require(file.good(), a.out, ": cannot open for writing");
  file << out.dump(2) << "\n";
  Require(file.good(), a.out, ": write failed");
  std::cout << out["calibration_report"].dump() << "\n" << "calibration -> " << a.out << " (use it with --config)" << std::endl;
}
#endif  // PICKPOSE_HAS_EVAL

void RunDetect(const DetectArgs& a) {
  if (a.method == "keypoints") {  // colour only: the keypoint pipeline's own command does it
#if defined(PICKPOSE_HAS_KEYPOINTS_NET) && defined(PICKPOSE_HAS_LEARN)
    KeypointsRequest r;
    r.dataset = a.dataset;
    r.split = a.split;
    r.out = a.out;
    r.rgb = a.rgb;
    r.camera = a.camera;
    r.model = a.model;
    r.overlay = a.overlay;
    r.weights = a.weights;
    r.models = a.models;
    r.obj_ids = a.obj_ids;
    RunKeypointsDetect(r);
    return;
#else
    Fail("--method keypoints: this build has no libtorch (the keypoint network); install libtorch-dev and rebuild");
#endif
  }
  const DetectorConfig c = LoadConfig(a.config, a.method);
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
      sub.add_option("--method", args->method, "ppf, cppf, lpppf (boards: patch codes + PPF), lpi (boards: patch-code correspondences + RANSAC, Table 2's baseline) or keypoints (colour only: `keypoints detect`)")
          ->check(CLI::IsMember({"ppf", "cppf", "lpppf", "lpi", "keypoints"}))->capture_default_str();
      sub.add_option("--weights", args->weights, "lpppf, lpi: patch autoencoder weights (default: data/weights/patch_autoencoder.pae); keypoints: the network's (default: data/weights/keypoints_obj_%06d.pkw)");
      sub.add_option("--models", args->models, "keypoints: the meshes the weights are checked against (default: DATASET/models; simulated sets re-export them)");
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
      sub.add_option("--roi", args->roi, "u0,v0,u1,v1: search only these pixels (inclusive; e.g. the bin)");
      sub.add_option("--image-id", args->image_id, "which image of a scene_camera.json --camera (its cam_K, depth_scale)");
      sub.add_option("--cloud", args->cloud, "organised scene cloud (PCD/PLY, metres) instead of --depth; intrinsics fitted unless --camera");
      sub.add_option("--model", args->model, "database (.ppf) or mesh / cloud file (one-frame mode)");
      sub.add_option("--scale", args->scale, "mesh coordinate scale when --model is a mesh (0.001 for mm)")->capture_default_str();
      sub.add_option("--overlay", args->overlay, "write the detections drawn on the image to this PNG");
      sub.add_option("--config", args->config, "JSON/YAML config file (sections \"ppf\" and \"ppf_model\")");
      sub.callback([args] { RunDetect(*args); });
    },
    31}};

#if defined(PICKPOSE_HAS_EVAL)
const RegisterCommand kCalibrate{{
    "calibrate",
    "fit the PPF / CPPF score calibration on a BOP dataset with ground truth: `calibrate ppf --dataset DIR --out FILE`",
    [](CLI::App& sub) {
      sub.require_subcommand(1);
      CLI::App* ppf = sub.add_subcommand("ppf", "logistic calibration of the detection score (P(ADD(-S) < 0.1 d))");
      auto args = std::make_shared<CalibrateArgs>();
      ppf->add_option("--method", args->method, "ppf or cppf")->check(CLI::IsMember({"ppf", "cppf"}))->capture_default_str();
      ppf->add_option("--dataset", args->datasets, "BOP dataset with ground truth (simulated clutter scenes); repeat for several");
      ppf->add_option("--samples-in", args->samples_in, "fit from the --samples CSV of an earlier run instead of detecting");
      ppf->add_option("--features", args->features, "features the fit uses (default all): score,fitness,outline,seen,vote_share,vote_density")->delimiter(',');
      ppf->add_option("--split", args->split, "split folder")->capture_default_str();
      ppf->add_option("--obj-ids", args->obj_ids, "objects (default: all in models_info.json)")->delimiter(',');
      ppf->add_option("--out", args->out, "config file to write (JSON, section \"ppf\": calibration)")->required();
      ppf->add_option("--samples", args->samples, "also write every labelled pose's features to this CSV");
      ppf->add_option("--per-object", args->per_object, "poses kept per object and image")->capture_default_str();
      ppf->add_option("--cache-dir", args->cache_dir, "where model databases are cached (default: OUT.ppf_cache)");
      ppf->add_option("--config", args->config, "JSON/YAML config (sections \"ppf\", \"ppf_model\") of the detector to calibrate");
      ppf->add_flag("--test", args->test, "measure the configured calibration (reliability, ECE) on this dataset instead of fitting");
      ppf->callback([args] { RunCalibrate(*args); });
    },
    32}};
#endif

}  // namespace
}  // namespace pickpose::app
#endif  // PICKPOSE_HAS_PPF && PICKPOSE_HAS_IO
