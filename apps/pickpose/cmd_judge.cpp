// `pickpose judge`: real object vs printed photo (judge/judge.h) on a simulated BOP dataset with
// photos (PVNet picking paper Table 1). Real candidates are the ground-truth poses of
// scene_gt.json; photo candidates are the photographed objects as the prints show them
// (scene_photo_objects.json, written by `pickpose sim objects --photos K`), each moved a random
// distance of up to --offset-max along its viewing ray (paper Fig. 6 b-d). Both may be perturbed
// (--pose-noise-mm / --pose-noise-deg) as a detector's poses would be.
#include "command.h"

#if defined(PICKPOSE_HAS_JUDGE) && defined(PICKPOSE_HAS_IO)

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/config.h"
#include "pickpose/judge/judge.h"

namespace pickpose::app {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct JudgeArgs {
  std::string dataset, split = "test", method = "both", config, report;
  std::vector<int> obj_ids;
  SliceJudgeOptions slices;
  AgreementJudgeOptions agreement;
  double offset_max = 0.10;     // m
  double pose_noise_mm = 0;     // mm, per axis (Gaussian sigma)
  double pose_noise_deg = 0;    // deg (Gaussian sigma of the rotation angle, random axis)
  double min_visib = 0.5;       // real candidates: visible fraction (scene_gt_info.json)
  int seed = 1;
  bool verbose = false;
};

struct Candidate {
  int scene_id = 0, im_id = 0, obj_id = 0;
  bool real = false;
  double offset = 0;  // m, photos: along the ray (positive: away from the camera)
  Pose camera_from_object = Pose::Identity();
};

struct Tally {
  int objects = 0, objects_right = 0, photos = 0, photos_right = 0, no_data = 0;
  double seconds = 0;
  int calls = 0;
  double ObjectAccuracy() const { return objects > 0 ? 100.0 * objects_right / objects : 0.0; }
  double PhotoAccuracy() const { return photos > 0 ? 100.0 * photos_right / photos : 0.0; }
  double Average() const { return 0.5 * (ObjectAccuracy() + PhotoAccuracy()); }
  void Add(bool real, JudgeVerdict verdict) {
    if (verdict == JudgeVerdict::kNoData) ++no_data;
    if (real) { ++objects; objects_right += verdict == JudgeVerdict::kReal; }
    else { ++photos; photos_right += verdict != JudgeVerdict::kReal; }
  }
};

Pose Perturbed(const Pose& pose, double sigma_m, double sigma_rad, Rng& rng) {
  if (sigma_m <= 0 && sigma_rad <= 0) return pose;
  Pose out = pose;
  out.translation() += Vec3d(rng.Normal(0, sigma_m), rng.Normal(0, sigma_m), rng.Normal(0, sigma_m));
  Vec3d axis(rng.Normal(), rng.Normal(), rng.Normal());
  if (axis.norm() < 1e-9) axis = Vec3d::UnitZ();
  // Rotated about the object's centre (model origin), in the camera frame.
  out.linear() = AxisAngle(axis.normalized(), rng.Normal(0, sigma_rad)) * pose.linear();
  return out;
}

// scene_photo_objects.json of the image's scene: entries of image `im_id` (empty when absent).
std::vector<BopInstance> PhotoObjects(const BopImage& image, std::map<std::string, nlohmann::json>& cache) {
  const std::string path = image.scene_dir + "/scene_photo_objects.json";
  auto it = cache.find(path);
  if (it == cache.end()) {
    std::ifstream in(path);
    nlohmann::json j = nlohmann::json::object();
    if (in) {
      try {
        in >> j;
      } catch (const std::exception& e) {
        Fail(path, ": malformed JSON (", e.what(), ")");
      }
    }
    it = cache.emplace(path, std::move(j)).first;
  }
  std::vector<BopInstance> out;
  const std::string key = std::to_string(image.im_id);
  if (!it->second.contains(key)) return out;
  for (const auto& e : it->second.at(key)) {
    Require(e.contains("obj_id") && e.contains("cam_R_m2c") && e.contains("cam_t_m2c"), path, ": image ", key,
            ": an entry lacks obj_id, cam_R_m2c or cam_t_m2c");
    const std::vector<double> r = e.at("cam_R_m2c").get<std::vector<double>>();
    const std::vector<double> t = e.at("cam_t_m2c").get<std::vector<double>>();
    Require(r.size() == 9 && t.size() == 3, path, ": image ", key, ": cam_R_m2c needs 9 and cam_t_m2c 3 numbers");
    Mat3d R;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) R(a, b) = r[static_cast<std::size_t>(a * 3 + b)];
    Require((R.transpose() * R - Mat3d::Identity()).cwiseAbs().maxCoeff() <= kBopRotationTolerance && R.determinant() > 0,
            path, ": image ", key, ": cam_R_m2c is not a rotation");
    BopInstance inst;
    inst.obj_id = e.at("obj_id").get<int>();
    inst.camera_from_object = MakePose(Orthonormalize(R), Vec3d(t[0], t[1], t[2]) / 1000.0);
    out.push_back(inst);
  }
  return out;
}

nlohmann::json TallyJson(const Tally& t) {
  return {{"objects", t.objects}, {"photos", t.photos}, {"object_accuracy", t.ObjectAccuracy()},
          {"photo_accuracy", t.PhotoAccuracy()}, {"average", t.Average()}, {"no_data", t.no_data},
          {"mean_ms", t.calls > 0 ? 1000 * t.seconds / t.calls : 0.0}};
}

template <class Options>
nlohmann::json OptionsJson(Options options) {
  nlohmann::json j = nlohmann::json::object();
  auto visitor = [&j](const char* name, auto& value, const char*, const char*) { j[name] = value; };
  options.Visit(visitor);
  return j;
}

void RunJudge(const JudgeArgs& a) {
  Require(a.method == "slices" || a.method == "agreement" || a.method == "both", "--method: '", a.method,
          "' (slices, agreement or both)");
  Require(a.offset_max >= 0 && a.offset_max < 1, "--offset-max must be in [0, 1) m");
  Require(a.pose_noise_mm >= 0 && a.pose_noise_deg >= 0, "--pose-noise-mm and --pose-noise-deg must be >= 0");
  RequireValid(a.slices, "judge slices options");
  RequireValid(a.agreement, "judge agreement options");
  const bool run_slices = a.method != "agreement", run_agreement = a.method != "slices";
  const BopDataset dataset = BopDataset::Open(a.dataset, a.split);
  std::set<int> ids(a.obj_ids.begin(), a.obj_ids.end());
  if (ids.empty())
    for (const auto& [id, info] : dataset.objects()) ids.insert(id);
  std::map<int, Mesh> meshes;
  std::map<int, Bounds> bounds;
  for (const int id : ids) {
    dataset.object(id);  // throws for unknown ids
    meshes[id] = dataset.LoadModel(id);
    bounds[id] = ComputeBounds(meshes[id].vertices);
  }
  std::map<std::string, nlohmann::json> photo_files;
  Tally slices, agreement;
  int photos_hidden = 0, objects_hidden = 0, images_with_photos = 0;
  nlohmann::json rows = nlohmann::json::array();
  using Clock = std::chrono::steady_clock;
  for (const BopImage& image : dataset.images()) {
    const RgbdFrame frame = dataset.LoadFrame(image);
    Require(!frame.depth.Empty(), image.scene_dir, ": image ", image.im_id, " has no depth");
    std::vector<Candidate> candidates;
    for (std::size_t g = 0; g < image.gt.size(); ++g) {
      if (!ids.count(image.gt[g].obj_id)) continue;
      if (g < image.gt_info.size() && image.gt_info[g].visib_fract < a.min_visib) { ++objects_hidden; continue; }
      candidates.push_back({image.scene_id, image.im_id, image.gt[g].obj_id, true, 0, image.gt[g].camera_from_object});
    }
    const std::vector<BopInstance> photos = PhotoObjects(image, photo_files);
    images_with_photos += !photos.empty();
    for (const BopInstance& p : photos) {
      if (!ids.count(p.obj_id)) continue;
      // Visible: the print's centre (the object's centre) is in the image and the depth there is
      // the print's (no object lying on it).
      const Vec3d c = p.camera_from_object.translation();
      const Vec2d px = frame.intrinsics.Project(c);
      const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
      if (!(c.z() > 0) || !frame.depth.Contains(u, v) || std::abs(frame.depth.At(u, v) - c.z()) > 0.01) {
        ++photos_hidden;
        continue;
      }
      candidates.push_back({image.scene_id, image.im_id, p.obj_id, false, 0, p.camera_from_object});
    }
    for (std::size_t k = 0; k < candidates.size(); ++k) {
      Candidate& cand = candidates[k];
      Rng rng = Rng::ForItem(static_cast<std::uint64_t>(a.seed),
                             (static_cast<std::uint64_t>(image.scene_id) * 100000 + image.im_id) * 1000 + k);
      if (!cand.real) {
        const double magnitude = rng.Uniform(0, a.offset_max);
        cand.offset = rng.Uniform() < 0.5 ? -magnitude : magnitude;
        const Vec3d t = cand.camera_from_object.translation();
        cand.camera_from_object.translation() = t + cand.offset * t.normalized();
      }
      cand.camera_from_object = Perturbed(cand.camera_from_object, a.pose_noise_mm / 1000, a.pose_noise_deg * kPi / 180, rng);
      nlohmann::json row = {{"scene_id", cand.scene_id}, {"im_id", cand.im_id}, {"obj_id", cand.obj_id},
                            {"real", cand.real}, {"offset_m", cand.offset}};
      if (run_slices) {
        const auto t0 = Clock::now();
        const SliceJudgment j = JudgeBySlices(frame.depth, frame.intrinsics, cand.camera_from_object, bounds[cand.obj_id], a.slices);
        slices.seconds += std::chrono::duration<double>(Clock::now() - t0).count();
        ++slices.calls;
        slices.Add(cand.real, j.verdict);
        row["slices"] = {{"verdict", ToString(j.verdict)}, {"points", j.points}, {"counts", j.counts},
                         {"a", {j.coefficients(0), j.coefficients(1), j.coefficients(2)}}, {"curvature", j.curvature}, {"lowest", j.lowest}};
        if (a.verbose) std::printf("%d %d obj %d %s offset %+.3f  slices: %s\n", cand.scene_id, cand.im_id, cand.obj_id,
                                   cand.real ? "real " : "photo", cand.offset, j.reason.c_str());
      }
      if (run_agreement) {
        const auto t0 = Clock::now();
        const AgreementJudgment j = JudgeByDepthAgreement(frame.depth, frame.intrinsics, cand.camera_from_object,
                                                          meshes[cand.obj_id], a.agreement);
        agreement.seconds += std::chrono::duration<double>(Clock::now() - t0).count();
        ++agreement.calls;
        agreement.Add(cand.real, j.verdict);
        row["agreement"] = {{"verdict", ToString(j.verdict)}, {"rendered", j.rendered}, {"judged", j.judged}, {"missing", j.missing},
                            {"agree", j.agree}, {"in_front", j.in_front}, {"behind", j.behind},
                            {"rendered_relief_m", j.rendered_relief}, {"measured_relief_m", j.measured_relief}};
        if (a.verbose) std::printf("%d %d obj %d %s offset %+.3f  agreement: %s\n", cand.scene_id, cand.im_id,
                                   cand.obj_id, cand.real ? "real " : "photo", cand.offset, j.reason.c_str());
      }
      rows.push_back(std::move(row));
    }
  }
  Require(slices.objects + slices.photos + agreement.objects + agreement.photos > 0, a.dataset,
          ": no candidates (no visible objects of the selected ids, and no visible photos",
          images_with_photos == 0 ? "; the dataset has no scene_photo_objects.json: regenerate it with pickpose sim objects --photos K" : "",
          ")");
  std::printf("dataset %s: %zu images, candidates skipped: %d objects below visib_fract %.2f, %d photos hidden\n",
              a.dataset.c_str(), dataset.images().size(), objects_hidden, a.min_visib, photos_hidden);
  std::printf("method       objects  photos  object %%  photo %%  average %%  no data  ms/judgment\n");
  const auto print = [](const char* name, const Tally& t) {
    std::printf("%-10s %9d %7d %9.2f %8.2f %10.2f %8d %12.2f\n", name, t.objects, t.photos, t.ObjectAccuracy(),
                t.PhotoAccuracy(), t.Average(), t.no_data, t.calls > 0 ? 1000 * t.seconds / t.calls : 0.0);
  };
  if (run_slices) print("slices", slices);
  if (run_agreement) print("agreement", agreement);
  if (!a.report.empty()) {
    nlohmann::json report = {{"dataset", a.dataset}, {"split", a.split}, {"offset_max_m", a.offset_max},
                             {"pose_noise_mm", a.pose_noise_mm}, {"pose_noise_deg", a.pose_noise_deg},
                             {"min_visib", a.min_visib}, {"seed", a.seed}, {"candidates", rows}};
    if (run_slices) report["slices"] = {{"options", OptionsJson(a.slices)}, {"result", TallyJson(slices)}};
    if (run_agreement) report["agreement"] = {{"options", OptionsJson(a.agreement)}, {"result", TallyJson(agreement)}};
    std::ofstream out(a.report);
    out << report.dump(1) << "\n";
    Require(static_cast<bool>(out), a.report, ": cannot write");
  }
}

const RegisterCommand kJudge({
    "judge",
    "real object vs printed photo at candidate poses (PVNet picking paper Table 1) on a simulated dataset",
    [](CLI::App& sub) {
      auto a = std::make_shared<JudgeArgs>();
      sub.footer(
          "Examples:\n"
          "  pickpose sim objects --models ../shared/data/lmo/models --obj-ids 6 --photos 3 --scenes 20 --seed 7 "
          "--camera kg3 --distance 0.7 --out judge_ds\n"
          "  pickpose judge --dataset judge_ds --obj-ids 6 --method both --slices 10 --report judge.json\n"
          "scripts/bench-judge regenerates docs/judge.md's table.");
      sub.add_option("--dataset", a->dataset, "BOP dataset with scene_photo_objects.json (pickpose sim objects --photos K)")
          ->required();
      sub.add_option("--split", a->split, "BOP split")->capture_default_str();
      sub.add_option("--obj-ids", a->obj_ids, "objects to judge (default: all in models_info.json)")->delimiter(',');
      sub.add_option("--method", a->method, "slices (paper Sec. 3.3), agreement (ours) or both")->capture_default_str();
      sub.add_option("--slices", a->slices.slices, "slice judgment: number of depth slices n (Eq. 6)")->capture_default_str();
      sub.add_option("--margin", a->slices.margin, "slice judgment: bounding box grown by this (m)")->capture_default_str();
      sub.add_option("--range", a->slices.range, "slice judgment: depth range sliced, points (the crop's) or box")
          ->capture_default_str();
      sub.add_option("--rule", a->slices.rule, "slice judgment: curvature (a2 < 0 rejects) or lowest (P(i) < 0 rejects)")
          ->capture_default_str();
      sub.add_option("--offset-max", a->offset_max, "photo candidates: largest offset along the viewing ray (m)")
          ->capture_default_str();
      sub.add_option("--pose-noise-mm", a->pose_noise_mm, "Gaussian translation noise per axis on every candidate (mm)")
          ->capture_default_str();
      sub.add_option("--pose-noise-deg", a->pose_noise_deg, "Gaussian rotation noise on every candidate (deg)")
          ->capture_default_str();
      sub.add_option("--min-visib", a->min_visib, "real candidates: smallest visible fraction (scene_gt_info.json)")
          ->capture_default_str();
      sub.add_option("--seed", a->seed, "seed of the offsets and pose noise")->capture_default_str();
      sub.add_option("--config", a->config, "config file with sections judge_slices, judge_agreement (flags win)");
      sub.add_option("--report", a->report, "JSON report: options, accuracies, one row per candidate");
      sub.add_flag("--verbose", a->verbose, "one line per candidate and judgment");
      CLI::App* app = &sub;
      sub.callback([a, app] {
        if (!a->config.empty()) {
          const nlohmann::json cfg = ReadConfigFile(a->config);
          ApplyConfigSection(cfg, "judge_slices", a->slices, a->config);
          ApplyConfigSection(cfg, "judge_agreement", a->agreement, a->config);
          // Flags given on the command line override the config file.
          for (CLI::Option* option : app->get_options())
            if (option->count() > 0 && option->get_name() != "--config") option->run_callback();
        }
        RunJudge(*a);
      });
    },
    70,
});

}  // namespace
}  // namespace pickpose::app

#endif
