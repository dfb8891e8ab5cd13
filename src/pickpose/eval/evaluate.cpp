// Scoring a BOP result file: ADD(-S) recall (Hinterstoisser 2012, PVNet's LM-O convention),
// picking rate (plank paper section 5.2), MSSD / MSPD recall (Hodan et al. 2020, BOP 2019).
#include "pickpose/eval/evaluate.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <set>
#include <tuple>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/kdtree.h"

namespace pickpose {

std::string EvalOptions::Check() const {
  if (!(add_threshold > 0) || !std::isfinite(add_threshold))
    return "add_threshold must be a positive fraction of the diameter";
  if (!(pick_translation > 0) || !std::isfinite(pick_translation))
    return "pick_translation must be a positive distance in metres";
  if (!(pick_rotation_deg > 0) || !(pick_rotation_deg <= 180))
    return "pick_rotation_deg must be in (0, 180] degrees";
  if (!(min_visib_fract >= 0) || !(min_visib_fract <= 1)) return "min_visib_fract must be in [0, 1]";
  for (double id : adds_obj_ids)
    if (!(id >= 1) || id != std::floor(id)) return "adds_obj_ids must hold positive integer object ids";
  return "";
}

std::vector<Pose> SymmetryTransforms(const BopObjectInfo& info, double max_step) {
  Require(max_step > 0 && std::isfinite(max_step), "SymmetryTransforms: max_step must be positive");
  std::vector<Pose> discrete{Pose::Identity()};
  for (const Pose& s : info.symmetries_discrete) discrete.push_back(s);
  if (info.symmetries_continuous.empty()) return discrete;
  // bop_toolkit misc.get_symmetry_transformations: rotations about each continuous axis through
  // its offset, in ceil(pi / max_step) steps, each combined with every discrete symmetry.
  const int steps = static_cast<int>(std::ceil(M_PI / max_step));
  std::vector<Pose> all;
  for (const auto& c : info.symmetries_continuous) {
    Require(c.axis.norm() > 0, "object ", info.obj_id, ": continuous symmetry with a zero axis");
    for (int i = 0; i < steps; ++i) {
      const Mat3d r = AxisAngle(c.axis, 2.0 * M_PI * i / steps);
      const Pose cont = MakePose(r, c.offset - r * c.offset);
      for (const Pose& d : discrete) all.push_back(cont * d);
    }
  }
  return all;
}

namespace {

struct ObjectModel {
  std::vector<Vec3f> points;     // models_eval vertices, metres
  std::vector<Pose> symmetries;  // including the identity
  double diameter = 0;           // metres
  bool use_adds = false;
  std::unique_ptr<KdTree> tree;  // over points, for ADD-S
};

using ErrorMatrix = std::vector<std::vector<double>>;  // [estimate][gt]

// BOP matching: estimates in decreasing score (rows are already in that order) each take the
// unmatched ground truth with the smallest error below the threshold. Returns the match count.
int GreedyMatches(const ErrorMatrix& errors, std::size_t num_gt, double threshold) {
  std::vector<bool> taken(num_gt, false);
  int matches = 0;
  for (const auto& row : errors) {
    int best = -1;
    for (std::size_t g = 0; g < num_gt; ++g)
      if (!taken[g] && row[g] < threshold && (best < 0 || row[g] < row[best])) best = static_cast<int>(g);
    if (best >= 0) {
      taken[best] = true;
      ++matches;
    }
  }
  return matches;
}

struct Tally {
  int instances = 0, images = 0;
  double add_hits = 0, pick_hits = 0, mssd_hits = 0, mspd_hits = 0;
  double time_sum = 0;
  int time_count = 0;
  int false_positives = 0, estimates = 0;
};

ObjectScores ScoresFrom(const Tally& t) {
  ObjectScores s;
  s.instances = t.instances;
  s.images = t.images;
  if (t.instances > 0) {
    s.add_recall = t.add_hits / t.instances;
    s.mssd_recall = t.mssd_hits / t.instances;
    s.mspd_recall = t.mspd_hits / t.instances;
  }
  if (t.images > 0) s.pick_rate = t.pick_hits / t.images;
  s.mean_time = t.time_count > 0 ? t.time_sum / t.time_count : -1;
  s.false_positives = t.false_positives;
  s.estimates = t.estimates;
  return s;
}

}  // namespace

EvalReport Evaluate(const BopDataset& dataset, const std::vector<PoseEstimate>& estimates,
                    const std::vector<int>& obj_ids, const EvalOptions& options) {
  RequireValid(options, "eval options");
  std::set<int> selected;
  if (obj_ids.empty()) {
    for (const auto& [id, info] : dataset.objects()) selected.insert(id);
  } else {
    for (int id : obj_ids) {
      Require(dataset.objects().count(id) > 0, dataset.dir(), ": object ", id,
              " is not in models_info.json");
      selected.insert(id);
    }
  }
  const std::set<int> adds_ids(options.adds_obj_ids.begin(), options.adds_obj_ids.end());

  // Estimates grouped by (scene, image, object); image times (per image, not per row).
  std::map<std::tuple<int, int, int>, std::vector<const PoseEstimate*>> by_target;
  std::map<std::pair<int, int>, double> image_time;
  EvalReport report;
  for (std::size_t i = 0; i < estimates.size(); ++i) {
    const PoseEstimate& e = estimates[i];
    Require(e.camera_from_object.matrix().allFinite(), "results row ", i + 1, " (scene ", e.scene_id,
            ", image ", e.im_id, ", object ", e.obj_id, "): the pose has non-finite entries");
    Require(std::isfinite(e.score), "results row ", i + 1, ": the score is not finite");
    // The time belongs to the image: any of its rows gives it, whichever object it names.
    if (e.time >= 0 && std::isfinite(e.time)) image_time.emplace(std::make_pair(e.scene_id, e.im_id), e.time);
    if (!dataset.FindImage(e.scene_id, e.im_id) || !selected.count(e.obj_id)) {
      ++report.ignored_estimates;
      continue;
    }
    by_target[{e.scene_id, e.im_id, e.obj_id}].push_back(&e);
  }
  for (auto& [key, list] : by_target)
    std::stable_sort(list.begin(), list.end(),
                     [](const PoseEstimate* a, const PoseEstimate* b) { return a->score > b->score; });

  std::map<int, ObjectModel> models;  // loaded when first needed
  auto model_of = [&](int obj_id) -> const ObjectModel& {
    auto it = models.find(obj_id);
    if (it != models.end()) return it->second;
    const BopObjectInfo& info = dataset.object(obj_id);
    ObjectModel m;
    m.points = dataset.LoadModel(obj_id, true).vertices;
    Require(!m.points.empty(), dataset.ModelPath(obj_id, true), ": the model has no vertices");
    Require(info.diameter > 0, dataset.dir(), ": object ", obj_id, " has no positive diameter");
    m.diameter = info.diameter;
    m.symmetries = SymmetryTransforms(info);
    m.use_adds = adds_ids.empty() ? info.Symmetric() : adds_ids.count(obj_id) > 0;
    ObjectModel& stored = models.emplace(obj_id, std::move(m)).first->second;
    // The tree refers to the vector it indexes: build it on the stored one (map nodes are stable).
    stored.tree = std::make_unique<KdTree>(stored.points);
    return stored;
  };

  std::map<int, Tally> tallies;
  Tally overall;  // images counts (image, object) pairs here, for the picking rate
  int distinct_images = 0;
  const double pick_rotation = options.pick_rotation_deg * M_PI / 180.0;
  int image_picks = 0;
  for (const BopImage& image : dataset.images()) {
    bool image_counted = false;
    double best_score = -std::numeric_limits<double>::infinity();  // the image's best estimate, any object
    bool best_correct = false;
    for (int obj_id : selected) {
      // A targets file (test_targets_bop19.json) says which objects of the image are scored,
      // as the BOP toolkit does.
      if (!image.targets.empty() && std::none_of(image.targets.begin(), image.targets.end(),
                                                 [&](const BopTarget& t) { return t.obj_id == obj_id; }))
        continue;
      std::vector<int> gts;
      const bool has_info = image.gt_info.size() == image.gt.size();
      for (std::size_t g = 0; g < image.gt.size(); ++g)
        if (image.gt[g].obj_id == obj_id &&
            (options.min_visib_fract <= 0 || !has_info || image.gt_info[g].visib_fract >= options.min_visib_fract))
          gts.push_back(static_cast<int>(g));
      // ADD(-S) of every estimate (best first) to every instance. False positives: the
      // estimates (not only the n best) that match no instance; recall uses the n best rows.
      ErrorMatrix add_all;
      if (const auto all_it = by_target.find({image.scene_id, image.im_id, obj_id}); all_it != by_target.end()) {
        const ObjectModel& model = model_of(obj_id);
        const std::vector<const PoseEstimate*>& list = all_it->second;
        if (!list.empty() && list[0]->score > best_score) {
          best_score = list[0]->score;
          best_correct = false;
          for (int g : gts)
            if (CorrectForPicking(list[0]->camera_from_object, image.gt[g].camera_from_object, model.symmetries,
                                  options.pick_translation, pick_rotation)) {
              best_correct = true;
              break;
            }
        }
        add_all.assign(list.size(), std::vector<double>(gts.size()));
        for (std::size_t e = 0; e < list.size(); ++e)
          for (std::size_t g = 0; g < gts.size(); ++g) {
            const Pose& truth = image.gt[gts[g]].camera_from_object;
            add_all[e][g] = model.use_adds ? AddS(*model.tree, model.points, list[e]->camera_from_object, truth)
                                           : Add(model.points, list[e]->camera_from_object, truth);
          }
        const int matched = gts.empty() ? 0 : GreedyMatches(add_all, gts.size(), options.add_threshold * model.diameter);
        Tally& t = tallies[obj_id];
        t.estimates += static_cast<int>(list.size());
        t.false_positives += static_cast<int>(list.size()) - matched;
        overall.estimates += static_cast<int>(list.size());
        overall.false_positives += static_cast<int>(list.size()) - matched;
      }
      if (gts.empty()) continue;
      const ObjectModel& model = model_of(obj_id);
      Tally& tally = tallies[obj_id];
      tally.instances += static_cast<int>(gts.size());
      tally.images += 1;
      overall.instances += static_cast<int>(gts.size());
      overall.images += 1;
      const auto time_it = image_time.find({image.scene_id, image.im_id});
      if (time_it != image_time.end()) {
        tally.time_sum += time_it->second;
        tally.time_count += 1;
      }
      if (!image_counted) {
        image_counted = true;
        ++distinct_images;
        if (time_it != image_time.end()) {
          overall.time_sum += time_it->second;
          overall.time_count += 1;
        }
      }

      const auto est_it = by_target.find({image.scene_id, image.im_id, obj_id});
      if (est_it == by_target.end()) continue;
      const std::vector<const PoseEstimate*>& all_ests = est_it->second;
      // BOP: the n best-scoring estimates for n instances.
      const std::size_t n = std::min(all_ests.size(), gts.size());

      // Picking: the highest-scoring estimate correct for any instance (plank paper 5.2).
      for (int g : gts) {
        if (CorrectForPicking(all_ests[0]->camera_from_object, image.gt[g].camera_from_object,
                              model.symmetries, options.pick_translation, pick_rotation)) {
          tally.pick_hits += 1;
          overall.pick_hits += 1;
          break;
        }
      }

      ErrorMatrix add(n, std::vector<double>(gts.size())), mssd = add, mspd = add;
      for (std::size_t e = 0; e < n; ++e) {
        const Pose& est = all_ests[e]->camera_from_object;
        for (std::size_t g = 0; g < gts.size(); ++g) {
          const Pose& truth = image.gt[gts[g]].camera_from_object;
          add[e][g] = add_all[e][g];
          mssd[e][g] = Mssd(model.points, est, truth, model.symmetries);
          mspd[e][g] = Mspd(model.points, image.intrinsics, est, truth, model.symmetries);
        }
      }
      // ADD(-S) < 0.1 d (PVNet's convention: ADD-S for symmetric objects).
      const int add_hits = GreedyMatches(add, gts.size(), options.add_threshold * model.diameter);
      tally.add_hits += add_hits;
      overall.add_hits += add_hits;
      // BOP 2019 (Hodan 2020): recall averaged over thresholds 0.05..0.5 d and 5..50 px
      // (pixel thresholds scaled by image width / 640).
      double mssd_hits = 0, mspd_hits = 0;
      const double px_scale = image.intrinsics.width / 640.0;
      for (int k = 1; k <= 10; ++k) {
        mssd_hits += GreedyMatches(mssd, gts.size(), 0.05 * k * model.diameter);
        mspd_hits += GreedyMatches(mspd, gts.size(), 5.0 * k * px_scale);
      }
      tally.mssd_hits += mssd_hits / 10.0;
      tally.mspd_hits += mspd_hits / 10.0;
      overall.mssd_hits += mssd_hits / 10.0;
      overall.mspd_hits += mspd_hits / 10.0;

      // Per-instance report: greedy by smallest ADD(-S), no threshold.
      std::vector<bool> taken(gts.size(), false);
      for (std::size_t e = 0; e < n; ++e) {
        int best = -1;
        for (std::size_t g = 0; g < gts.size(); ++g)
          if (!taken[g] && (best < 0 || add[e][g] < add[e][best])) best = static_cast<int>(g);
        if (best < 0) break;
        taken[best] = true;
        const Pose& truth = image.gt[gts[best]].camera_from_object;
        InstanceErrors ie;
        ie.scene_id = image.scene_id;
        ie.im_id = image.im_id;
        ie.obj_id = obj_id;
        ie.gt_index = gts[best];
        ie.score = all_ests[e]->score;
        ie.add = Add(model.points, all_ests[e]->camera_from_object, truth);
        ie.adds = AddS(*model.tree, model.points, all_ests[e]->camera_from_object, truth);
        ie.mssd = mssd[e][best];
        ie.mspd = mspd[e][best];
        ie.picking = SymmetricPoseError(all_ests[e]->camera_from_object, truth, model.symmetries);
        report.instances.push_back(ie);
      }
    }
    if (image_counted && best_correct) ++image_picks;
  }
  report.image_pick_rate = distinct_images > 0 ? static_cast<double>(image_picks) / distinct_images : 0.0;
  for (const auto& [id, t] : tallies) report.per_object[id] = ScoresFrom(t);
  report.overall = ScoresFrom(overall);
  report.overall.images = distinct_images;
  return report;
}

}  // namespace pickpose
