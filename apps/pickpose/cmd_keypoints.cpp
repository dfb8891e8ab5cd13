// `pickpose keypoints detect`: PVNet-style pose from colour alone with the keypoint network
// (docs/keypoints.md; src/pickpose/keypoints/detector.h). Depth is never read.
//   pickpose keypoints detect --dataset DIR [--split test] [--obj-ids 6,8] [--weights FILE ...]
//       [--models DIR] --out results.csv
//   pickpose keypoints detect --rgb IMAGE --camera JSON --model MESH [--obj-id 6 | --weights FILE]
//       [--overlay PNG]                                           (prints JSON)
//   pickpose calibrate keypoints --dataset DIR --obj-ids 6 [--weights FILE] --out FILE.pkw [--test]
// Weights default to data/weights/keypoints_obj_%06d.pkw (found like the demo's data); each
// records the sha256 of its mesh and refuses another one (--models: the meshes to check
// against and to use for the mask check, default the dataset's models/).
// Only flags, options structs and library calls here (apps/pickpose/command.h).
#if defined(PICKPOSE_HAS_KEYPOINTS_NET) && defined(PICKPOSE_HAS_LEARN)

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "command.h"
#include "keypoints_cli.h"
#include "reliability_json.h"
#include "pickpose/core/error.h"
#include "pickpose/core/logistic.h"
#include "pickpose/core/parallel.h"
#if defined(PICKPOSE_HAS_EVAL)
#include "pickpose/eval/pose_error.h"
#endif
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/output.h"
#include "pickpose/keypoints/crop.h"
#include "pickpose/keypoints/detector.h"
#include "pickpose/keypoints/keypoints.h"
#include "pickpose/keypoints/mask_check.h"
#include "pickpose/keypoints/network.h"
#include "pickpose/learn/autoencoder.h"  // SetTorchThreads

namespace pickpose::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct KeypointsArgs {
  std::string dataset, split = "test", out, models, rgb, camera, model, overlay;
  std::vector<int> obj_ids;
  std::vector<std::string> weights;
  int obj_id = -1;
  KeypointDetectorOptions detector;
};

std::string MeshName(int obj_id) {
  char name[32];
  std::snprintf(name, sizeof(name), "obj_%06d.ply", obj_id);
  return name;
}

void ApplyThreads(KeypointDetectorOptions& o) {
  SetTorchThreads(RequestedThreads());
  o.voting.threads = RequestedThreads();  // 0: the hardware's
}

struct ObjectModel {
  int obj_id = 0;
  std::unique_ptr<KeypointNetwork> net;
  Mesh mesh;  // metres
};

// The network of each object: --weights files by the obj_id they record, else the shipped file.
std::vector<ObjectModel> LoadModels(const std::vector<int>& ids, const std::vector<std::string>& weights,
                                    const std::string& models_dir) {
  std::map<int, std::string> by_id;
  for (const std::string& w : weights) by_id[KeypointNetwork::Load(w).obj_id()] = w;
  std::vector<ObjectModel> out;
  for (int id : ids) {
    ObjectModel m;
    m.obj_id = id;
    const std::string mesh = (fs::path(models_dir) / MeshName(id)).string();
    m.net = std::make_unique<KeypointNetwork>(
        LoadKeypointNetworkFor(id, by_id.count(id) ? by_id[id] : "", mesh, "keypoints detect"));
    m.mesh = ReadMesh(mesh, 0.001);
    out.push_back(std::move(m));
  }
  return out;
}

void RunDataset(KeypointsArgs a) {
  Require(!a.out.empty(), "keypoints detect --dataset needs --out results.csv");
  ApplyThreads(a.detector);
  BopReadOptions read;
  read.split = a.split;
  read.ground_truth = false;  // detection never reads ground truth
  const BopDataset dataset = BopDataset::Open(a.dataset, read);
  std::vector<int> ids = a.obj_ids;
  if (ids.empty())
    for (const auto& [id, info] : dataset.objects()) ids.push_back(id);
  const std::vector<ObjectModel> models = LoadModels(ids, a.weights, a.models.empty() ? a.dataset + "/models" : a.models);
  // Warm-up, as part of loading (CONVENTIONS.md: time excludes building cached models): the
  // first forward pass at each input size builds libtorch's kernels (about 0.3 s), once.
  if (!dataset.images().empty()) {
    const Intrinsics& k0 = dataset.images().front().intrinsics;
    const CropWindow coarse = ScaledFrameWindow(k0.width > 0 ? k0.width : 640, k0.height > 0 ? k0.height : 480,
                                                a.detector.coarse_scale, 8);
    for (const ObjectModel& m : models) {
      const int S = m.net->options().crop_size;
      (void)m.net->Predict(std::vector<float>(3ull * coarse.width * coarse.height, 0.5f), coarse.width, coarse.height);
      (void)m.net->Predict(std::vector<float>(3ull * S * S, 0.5f), S, S);
    }
  }
  // Several objects and threads: one object per thread with libtorch and the voting on one
  // thread each (a team of 2 on 2 cores loses to one descheduled thread: docs/keypoints.md).
  // Each object's result has its own slot and the rows keep the object order, so the output
  // does not depend on the thread count.
  const int threads = WorkerCount(RequestedThreads(), models.size());
  if (threads > 1) {
    SetTorchThreads(1);
    a.detector.voting.threads = 1;
  }
  std::vector<PoseEstimate> estimates;
  double total = 0;
  int images = 0, found = 0, accepted = 0, runs = 0;
  double coarse_s = 0, crop_s = 0, pose_s = 0;
  for (const BopImage& image : dataset.images()) {
    if (image.rgb_path.empty()) continue;
    const ImageU8 rgb = ReadImageU8(image.rgb_path);
    const auto t0 = Clock::now();
    std::vector<const ObjectModel*> targets;
    for (const ObjectModel& m : models)
      if (image.targets.empty() ||
          std::any_of(image.targets.begin(), image.targets.end(), [&](const BopTarget& t) { return t.obj_id == m.obj_id; }))
        targets.push_back(&m);
    std::vector<KeypointDetection> detections(targets.size());
    const int workers = std::min<int>(threads, static_cast<int>(std::max<std::size_t>(targets.size(), 1)));
    RunWorkers(workers, [&](int t) {
      for (std::size_t i = static_cast<std::size_t>(t); i < targets.size(); i += static_cast<std::size_t>(workers))
        detections[i] = DetectWithKeypoints(*targets[i]->net, rgb, image.intrinsics, targets[i]->mesh, a.detector);
    });
    std::vector<PoseEstimate> rows;
    for (std::size_t i = 0; i < targets.size(); ++i) {
      const ObjectModel& m = *targets[i];
      const KeypointDetection& d = detections[i];
      ++runs;
      coarse_s += d.coarse_seconds;
      crop_s += d.crop_seconds;
      pose_s += d.pose_seconds;
      if (!d.found) continue;
      ++found;
      accepted += d.mask_check.accepted ? 1 : 0;
      PoseEstimate e;
      e.scene_id = image.scene_id;
      e.im_id = image.im_id;
      e.obj_id = m.obj_id;
      e.score = d.score;
      e.camera_from_object = d.camera_from_object;
      rows.push_back(e);
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    for (auto& r : rows) r.time = seconds;
    estimates.insert(estimates.end(), rows.begin(), rows.end());
    total += seconds;
    ++images;
  }
  WriteResultsCsv(a.out, estimates);
  const double mean = images ? total / images : 0.0;
  std::cout << nlohmann::json{{"images", images}, {"estimates", estimates.size()}, {"out", a.out},
                              {"mean_time_s", mean}, {"frames_per_second", mean > 0 ? 1 / mean : 0.0},
                              {"mask_check_accepted", accepted}, {"found", found}, {"objects", ids},
                              {"threads", RequestedThreads()},
                              {"mean_stage_s_per_object", {{"coarse", runs ? coarse_s / runs : 0.0},
                                                           {"crop", runs ? crop_s / runs : 0.0},
                                                           {"pose_and_check", runs ? pose_s / runs : 0.0}}}}
                   .dump()
            << std::endl;
}

void DrawOverlay(ImageU8& img, const KeypointDetection& d, const Mesh& mesh, const Intrinsics& k) {
  const auto put = [&](int u, int v, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    if (!img.Contains(u, v)) return;
    img.At(u, v, 0) = r;
    img.At(u, v, 1) = g;
    img.At(u, v, 2) = b;
  };
  // The crop window (blue).
  const Vec2d a = FromWindow(d.crop_window, Vec2d(0, 0)), b = FromWindow(d.crop_window, Vec2d(d.crop_window.width, d.crop_window.height));
  for (int u = static_cast<int>(a.x()); u <= static_cast<int>(b.x()); ++u) {
    put(u, static_cast<int>(a.y()), 0, 128, 255);
    put(u, static_cast<int>(b.y()), 0, 128, 255);
  }
  for (int v = static_cast<int>(a.y()); v <= static_cast<int>(b.y()); ++v) {
    put(static_cast<int>(a.x()), v, 0, 128, 255);
    put(static_cast<int>(b.x()), v, 0, 128, 255);
  }
  if (!d.found) return;
  // The segmented mask (green tint), from the crop's output grid.
  const CropWindow grid = HalfWindow(d.crop_window);
  for (int v = static_cast<int>(a.y()); v <= static_cast<int>(b.y()); ++v)
    for (int u = static_cast<int>(a.x()); u <= static_cast<int>(b.x()); ++u) {
      const Vec2d q = ToWindow(grid, Vec2d(u, v));
      const int i = static_cast<int>(std::lround(q.x())), j = static_cast<int>(std::lround(q.y()));
      if (!img.Contains(u, v) || !d.crop_mask.Contains(i, j) || !d.crop_mask.At(i, j)) continue;
      img.At(u, v, 1) = static_cast<std::uint8_t>((img.At(u, v, 1) + 255) / 2);
    }
  // The projected model's outline (yellow) and the voted keypoints (red).
  const ImageU8 sil = RenderSilhouette(mesh, d.camera_from_object, k);
  for (int v = 1; v + 1 < k.height; ++v)
    for (int u = 1; u + 1 < k.width; ++u)
      if (sil.At(u, v) && (!sil.At(u - 1, v) || !sil.At(u + 1, v) || !sil.At(u, v - 1) || !sil.At(u, v + 1))) put(u, v, 255, 230, 0);
  for (const KeypointVote& vote : d.votes) {
    if (!vote.Valid()) continue;
    const Vec2d p = FromWindow(grid, vote.mean);
    for (int t = -3; t <= 3; ++t) {
      put(static_cast<int>(std::lround(p.x())) + t, static_cast<int>(std::lround(p.y())), 255, 0, 0);
      put(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())) + t, 255, 0, 0);
    }
  }
}

void RunOneFrame(KeypointsArgs a) {
  Require(!a.camera.empty() && !a.model.empty(), "keypoints detect --rgb needs --camera JSON and --model MESH");
  Require(!a.weights.empty() || a.obj_id > 0, "keypoints detect --rgb needs --weights FILE or --obj-id (shipped weights)");
  ApplyThreads(a.detector);
  const KeypointNetwork net = KeypointNetwork::Load(a.weights.empty() ? DefaultKeypointWeightsPath(a.obj_id) : a.weights.at(0));
  net.RequireMesh(MeshFileSha256(a.model), a.model);
  const Mesh mesh = ReadMesh(a.model, 0.001);
  ImageU8 rgb = ReadImageU8(a.rgb);
  Intrinsics k = ReadBopCamera(a.camera).intrinsics;
  if (k.width <= 0 || k.height <= 0) {
    k.width = rgb.width;
    k.height = rgb.height;
  }
  const auto t0 = Clock::now();
  const KeypointDetection d = DetectWithKeypoints(net, rgb, k, mesh, a.detector);
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  nlohmann::json j = {{"obj_id", net.obj_id()}, {"found", d.found}, {"score", d.score}, {"raw_score", d.raw_score},
                      {"score_calibrated", !net.score_calibration().empty()}, {"time_s", seconds},
                      {"inlier_fraction", d.inlier_fraction},
                      {"coarse", {{"blob_px", d.coarse_blob_pixels}, {"max_probability", d.coarse_max_probability}}},
                      {"times_s", {{"coarse", d.coarse_seconds}, {"crop", d.crop_seconds}, {"pose", d.pose_seconds}}}};
  if (!d.found) j["reason"] = d.reason;
  if (d.found) {
    const Mat3d R = d.camera_from_object.rotation();
    const Vec3d t = d.camera_from_object.translation() * 1000.0;
    j["cam_R_m2c"] = {R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)};
    j["cam_t_m2c_mm"] = {t.x(), t.y(), t.z()};
    j["mask_check"] = {{"overlap", d.mask_check.overlap}, {"iou", d.mask_check.iou}, {"accepted", d.mask_check.accepted},
                       {"segmented_px", d.mask_check.segmented}, {"projected_px", d.mask_check.projected},
                       {"min_overlap", a.detector.mask_check.min_overlap}};
  }
  j["crop"] = {{"x0", d.crop_window.x0}, {"y0", d.crop_window.y0}, {"scale", d.crop_window.scale}};
  // The voted keypoints in the frame (Eq. 2-3; null where no rays met) next to the model's
  // keypoints they belong to, so that a user can check the network's 2-D output by itself.
  const std::vector<KeypointVote> frame_votes = VotesInFrame(d.votes, HalfWindow(d.crop_window));
  nlohmann::json keypoints = nlohmann::json::array();
  for (std::size_t i = 0; i < frame_votes.size(); ++i) {
    const KeypointVote& vote = frame_votes[i];
    const Vec3f m = net.keypoints().points.at(i) * 1000.0f;
    nlohmann::json kp = {{"model_mm", {m.x(), m.y(), m.z()}}, {"uv", nullptr}};
    if (vote.Valid()) {
      kp["uv"] = {vote.mean.x(), vote.mean.y()};
      kp["cov_px2"] = {vote.covariance(0, 0), vote.covariance(0, 1), vote.covariance(1, 1)};
    }
    keypoints.push_back(kp);
  }
  j["keypoints"] = keypoints;
  if (!a.overlay.empty()) {
    DrawOverlay(rgb, d, mesh, k);
    WritePng(a.overlay, rgb);
    j["overlay"] = a.overlay;
  }
  std::cout << j.dump() << std::endl;
}

#if defined(PICKPOSE_HAS_EVAL)
// `calibrate keypoints`: the score calibration of one object's weights (CONVENTIONS.md: score =
// P(ADD(-S) < 0.1 d)). Every image of a dataset with ground truth is searched for the object, the
// one pose per image labelled correct when its ADD(-S) to an instance of the object is under
// 0.1 d (frames without the object give the negatives a cell sees), and a logistic model maps
// KeypointScoreFeatures to the label. The coefficients go into a copy of the weights (metadata
// "score_calibration"), so the file carries its own calibration. The fit's reliability is
// also measured on the odd poses (one per image at most) of a fit on the even ones. --test
// measures the calibration the weights already carry instead.
struct CalibrateKeypointsArgs {
  std::string dataset, split = "test", models, out, weights;
  std::vector<int> obj_ids;
  bool test = false;
  KeypointDetectorOptions detector;
};

void RunCalibrateKeypoints(CalibrateKeypointsArgs a) {
  Require(a.obj_ids.size() == 1, "calibrate keypoints: one object's weights at a time: give exactly one --obj-ids (got ",
          a.obj_ids.size(), ")");
  Require(a.test || !a.out.empty(), "calibrate keypoints: give --out FILE.pkw (the calibrated weights), or --test");
  if (!a.out.empty()) RequireWritableOutput(a.out);
  ApplyThreads(a.detector);
  const int id = a.obj_ids[0];
  const BopDataset dataset = BopDataset::Open(a.dataset, a.split);  // labels need ground truth
  std::vector<ObjectModel> models = LoadModels({id}, a.weights.empty() ? std::vector<std::string>{} : std::vector<std::string>{a.weights},
                                               a.models.empty() ? a.dataset + "/models" : a.models);
  KeypointNetwork& net = *models[0].net;
  Require(!a.test || !net.score_calibration().empty(), "calibrate keypoints --test: the weights carry no score calibration");
  const BopObjectInfo& info = dataset.object(id);
  const std::vector<Vec3f> points = dataset.LoadModel(id, true).vertices;
  std::vector<std::vector<double>> rows;
  std::vector<int> labels;
  std::vector<double> scores;
  int images = 0, with_object = 0;
  const auto t0 = Clock::now();
  for (const BopImage& image : dataset.images()) {
    if (image.rgb_path.empty()) continue;
    ++images;
    const bool present = std::any_of(image.gt.begin(), image.gt.end(), [&](const BopInstance& g) { return g.obj_id == id; });
    with_object += present;
    const KeypointDetection d = DetectWithKeypoints(net, ReadImageU8(image.rgb_path), image.intrinsics, models[0].mesh, a.detector);
    if (images % 10 == 0) std::fprintf(stderr, "\rcalibrate keypoints: %d images, %zu poses", images, rows.size() + d.found);
    if (!d.found) continue;
    double error = std::numeric_limits<double>::infinity();
    for (const BopInstance& g : image.gt)
      if (g.obj_id == id)
        error = std::min(error, info.Symmetric() ? AddS(points, d.camera_from_object, g.camera_from_object)
                                                 : Add(points, d.camera_from_object, g.camera_from_object));
    const auto f = KeypointScoreFeatures(d);
    rows.emplace_back(f.begin(), f.end());
    labels.push_back(error < 0.1 * info.diameter);
    scores.push_back(d.score);
  }
  std::fprintf(stderr, "\n");
  Require(!rows.empty(), "calibrate keypoints: no detections to calibrate on (", images, " images of ", a.dataset, ")");
  const int correct = static_cast<int>(std::count(labels.begin(), labels.end(), 1));
  nlohmann::json report = {{"dataset", a.dataset}, {"obj_id", id}, {"images", images}, {"images_with_object", with_object},
                           {"poses", rows.size()}, {"correct", correct},
                           {"seconds", std::chrono::duration<double>(Clock::now() - t0).count()}};
  if (a.test) {
    const auto bins = Reliability(scores, labels);
    report["ece"] = ExpectedCalibrationError(bins);
    report["bins"] = ReliabilityJson(bins);
    std::cout << nlohmann::json{{"calibration_test", report}}.dump() << std::endl;
    return;
  }
  Require(correct > 0 && correct < static_cast<int>(rows.size()), "calibrate keypoints: ", correct, " of ", rows.size(),
          " poses are correct; a calibration needs both correct and wrong poses (more or other images)");
  // Held out: fit on the even poses, measure on the odd ones.
  std::vector<std::vector<double>> fit_rows, test_rows;
  std::vector<int> fit_labels, test_labels;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    (i % 2 ? test_rows : fit_rows).push_back(rows[i]);
    (i % 2 ? test_labels : fit_labels).push_back(labels[i]);
  }
  nlohmann::json held_out = nullptr;
  if (std::count(fit_labels.begin(), fit_labels.end(), 1) > 0 && std::count(fit_labels.begin(), fit_labels.end(), 0) > 0) {
    const auto bins = Reliability(LogisticProbabilities(test_rows, FitLogistic(fit_rows, fit_labels)), test_labels);
    held_out = {{"poses", test_rows.size()}, {"ece", ExpectedCalibrationError(bins)}, {"bins", ReliabilityJson(bins)}};
  }
  const std::vector<double> w = FitLogistic(rows, labels);
  const auto bins = Reliability(LogisticProbabilities(rows, w), labels);
  nlohmann::json names = nlohmann::json::array();
  for (int k = 0; k < kKeypointScoreFeatures; ++k) names.push_back(KeypointScoreFeatureName(k));
  report["coefficients"] = w;
  report["features"] = names;
  report["ece"] = ExpectedCalibrationError(bins);
  report["bins"] = ReliabilityJson(bins);
  report["held_out"] = held_out;
  nlohmann::json meta = nlohmann::json::parse(net.metadata());
  meta["score_calibration"] = report;
  net.set_metadata(meta.dump());
  net.Save(a.out);
  report.erase("bins");
  std::cout << nlohmann::json{{"calibration", report}, {"out", a.out}}.dump() << std::endl;
}

const RegisterCommand kCalibrateKeypoints{{
    "calibrate",
    "score calibrations: `calibrate keypoints --dataset DIR --obj-ids 6 --out FILE.pkw`",
    [](CLI::App& sub) {
      auto a = std::make_shared<CalibrateKeypointsArgs>();
      CLI::App* k = sub.add_subcommand(
          "keypoints", "logistic calibration of the keypoint detector's score (P(ADD(-S) < 0.1 d)), written into the weights");
      k->add_option("--dataset", a->dataset, "BOP dataset with ground truth (simulated frames no training used)")->required();
      k->add_option("--split", a->split, "split folder")->capture_default_str();
      k->add_option("--obj-ids", a->obj_ids, "the object (one id)")->required()->delimiter(',');
      k->add_option("--weights", a->weights, "weights to calibrate (default: data/weights/keypoints_obj_%06d.pkw)");
      k->add_option("--models", a->models, "meshes the weights are checked against (default: DATASET/models)");
      k->add_option("--out", a->out, "the calibrated weights to write (.pkw; may be --weights itself)");
      k->add_flag("--test", a->test, "measure the calibration the weights carry (reliability, ECE) instead of fitting");
      k->callback([a] { RunCalibrateKeypoints(*a); });
    },
    37}};
#endif  // PICKPOSE_HAS_EVAL

const RegisterCommand kKeypoints{{
    "keypoints",
    "PVNet-style pose from colour: `keypoints detect` (keypoint network, voting, uncertainty PnP, mask check)",
    [](CLI::App& sub) {
      sub.require_subcommand(1);
      CLI::App* d = sub.add_subcommand("detect", "poses from colour images with the keypoint network (docs/keypoints.md)");
      auto a = std::make_shared<KeypointsArgs>();
      d->add_option("--dataset", a->dataset, "BOP dataset (colour images; depth is not read)");
      d->add_option("--split", a->split, "split folder")->capture_default_str();
      d->add_option("--obj-ids", a->obj_ids, "objects to detect (default: all in models_info.json)")->delimiter(',');
      d->add_option("--weights", a->weights, "keypoint network weights, one per object (default: data/weights/keypoints_obj_%06d.pkw)")
          ->delimiter(',');
      d->add_option("--models", a->models, "meshes the weights are checked against and the mask check uses (default: DATASET/models)");
      d->add_option("--out", a->out, "BOP results CSV (dataset mode)");
      d->add_option("--rgb", a->rgb, "one colour image (one-frame mode)");
      d->add_option("--camera", a->camera, "one-frame mode: camera.json (or scene_camera.json with one image)");
      d->add_option("--model", a->model, "one-frame mode: the object's mesh (mm)");
      d->add_option("--obj-id", a->obj_id, "one-frame mode: the object whose shipped weights to use");
      d->add_option("--overlay", a->overlay, "one-frame mode: PNG with the crop, the mask, the projected model and the keypoints");
      d->add_option("--min-overlap", a->detector.mask_check.min_overlap, "mask check sigma (Eq. 5)")->capture_default_str();
      d->add_option("--crop-pad", a->detector.crop_pad, "crop side over the coarse blob's side")->capture_default_str();
      d->add_option("--refine-passes", a->detector.refine_passes, "crops re-centred on the previous crop's mask")->capture_default_str();
      d->callback([a] {
        Require(a->dataset.empty() != a->rgb.empty(), "keypoints detect: give --dataset DIR or --rgb IMAGE (one of them)");
        if (!a->dataset.empty()) RunDataset(*a);
        else RunOneFrame(*a);
      });
    },
    36}};

}  // namespace

void RunKeypointsDetect(const KeypointsRequest& r) {
  KeypointsArgs a;
  a.dataset = r.dataset;
  a.split = r.split;
  a.out = r.out;
  a.rgb = r.rgb;
  a.camera = r.camera;
  a.model = r.model;
  a.overlay = r.overlay;
  a.obj_ids = r.obj_ids;
  a.models = r.models;
  if (!r.weights.empty()) a.weights.push_back(r.weights);
  if (r.weights.empty() && !r.model.empty()) {  // obj_000006.ply -> the shipped weights of object 6
    const std::string name = std::filesystem::path(r.model).filename().string();
    int id = -1;
    if (std::sscanf(name.c_str(), "obj_%d.ply", &id) == 1 && id >= 0) a.obj_id = id;
  }
  Require(a.dataset.empty() != a.rgb.empty(), "detect --method keypoints: give --dataset DIR or --rgb IMAGE (one of them)");
  if (!a.dataset.empty()) RunDataset(a);
  else RunOneFrame(a);
}

}  // namespace pickpose::app
#endif
