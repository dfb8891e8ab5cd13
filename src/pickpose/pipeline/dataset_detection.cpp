#include "pickpose/pipeline/dataset_detection.h"

#include <chrono>

namespace pickpose {
namespace {

void Add(const ObjectDetectStats& s, ObjectDetectStats& total) {
  PpfStats& t = total.ppf;
  t.preprocess += s.ppf.preprocess;
  t.subsample += s.ppf.subsample;
  t.planes += s.ppf.planes;
  t.describe += s.ppf.describe;
  t.voting += s.ppf.voting;
  t.clustering += s.ppf.clustering;
  t.verification += s.ppf.verification;
  t.refinement += s.ppf.refinement;
  t.scene_points += s.ppf.scene_points;
  t.reference_points += s.ppf.reference_points;
  t.hypotheses += s.ppf.hypotheses;
  t.clusters += s.ppf.clusters;
  total.outline += s.outline;
  total.seconds += s.seconds;
}

}  // namespace

ObjectDetectStats DatasetDetection::MeanStages() const {
  ObjectDetectStats mean = stages;
  const double n = images > 0 ? images : 1;
  PpfStats& s = mean.ppf;
  for (double* v : {&s.preprocess, &s.subsample, &s.planes, &s.describe, &s.voting, &s.clustering, &s.verification,
                    &s.refinement, &mean.outline, &mean.seconds})
    *v /= n;
  return mean;
}

DatasetDetection DetectDataset(const ObjectDetectors& set, const BopDataset& dataset,
                               const DatasetDetectionOptions& options, const DatasetProgress& progress) {
  using Clock = std::chrono::steady_clock;
  const std::vector<int>& ids = set.ids();
  DatasetDetection run;
  const int total = static_cast<int>(dataset.images().size());
  int done = 0;
  for (const BopImage& image : dataset.images()) {
    RgbdFrame frame = dataset.LoadFrame(image);
    if (options.roi && !frame.depth.Empty()) MaskDepthOutsideRoi(frame.depth, *options.roi);
    if (frame.depth.Empty()) {
      ++run.skipped_without_depth;
      if (progress) progress(++done, total);
      continue;
    }
    // Without targets every selected object is detected (an image without targets, as in
    // test_targets_bop24.json, has every object as a target).
    std::vector<int> max_estimates(ids.size(), image.targets.empty() ? -1 : 0);
    for (const BopTarget& t : image.targets)
      for (std::size_t i = 0; i < ids.size(); ++i)
        if (ids[i] == t.obj_id) max_estimates[i] += t.inst_count;
    std::vector<PoseEstimate> rows;
    std::vector<ObjectDetectStats> stats;
    const auto t0 = Clock::now();
    std::vector<ObjectDetections> found = set.Detect(frame, max_estimates, &stats);
    // Each measured surface is one object's: detections fitted onto a larger one of another
    // object are dropped (ppf/interpretation.h).
    if (!options.each_alone) run.dropped_shared += set.Interpret(found, frame);
    for (std::size_t i = 0; i < ids.size(); ++i) {
      auto& dets = found[i].detections;  // best first
      if (max_estimates[i] >= 0 && dets.size() > static_cast<std::size_t>(max_estimates[i])) dets.resize(max_estimates[i]);
      for (const Detection& d : dets) {
        PoseEstimate e;
        e.scene_id = image.scene_id;
        e.im_id = image.im_id;
        e.obj_id = ids[i];
        e.score = d.confidence;  // the ranking value: the calibrated probability (or score + vote term)
        e.camera_from_object = d.camera_from_object;
        rows.push_back(e);
      }
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    for (PoseEstimate& r : rows) r.time = seconds;
    run.estimates.insert(run.estimates.end(), rows.begin(), rows.end());
    for (const ObjectDetectStats& s : stats) Add(s, run.stages);
    run.total_seconds += seconds;
    ++run.images;
    if (progress) progress(++done, total);
  }
  return run;
}

}  // namespace pickpose
