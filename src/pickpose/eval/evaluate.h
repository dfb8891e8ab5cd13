// pickpose/eval/evaluate.h: scores a BOP result file against a dataset's ground truth.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "pickpose/eval/pose_error.h"
#include "pickpose/io/bop.h"

namespace pickpose {

struct EvalOptions {
  double add_threshold = 0.1;         // fraction of the diameter (ADD(-S) < 0.1 d)
  double pick_translation = 0.003;    // metres (plank paper: 3 mm)
  double pick_rotation_deg = 2.0;     // degrees (plank paper: 2 degrees)
  // ADD-S for these objects (PVNet's convention for LM-O: eggbox 10, glue 11); when empty, ADD-S
  // is used for objects with symmetries in models_info.json.
  std::vector<double> adds_obj_ids = {};
  // Instances less visible than this (scene_gt_info.json visib_fract) are not scored (BOP uses
  // 0.1 for LM-O); 0 scores every instance, and images without scene_gt_info score every one.
  double min_visib_fract = 0.0;
  template <class V> void Visit(V& v) {
    v("add_threshold", add_threshold, "diameter", "ADD(-S) threshold as a fraction of the diameter");
    v("pick_translation", pick_translation, "m", "picking criterion translation error");
    v("pick_rotation_deg", pick_rotation_deg, "deg", "picking criterion rotation error");
    v("adds_obj_ids", adds_obj_ids, "-", "objects scored with ADD-S (default: those with symmetries)");
    v("min_visib_fract", min_visib_fract, "1", "instances less visible than this are not scored (BOP LM-O: 0.1)");
  }
  std::string Check() const;
};

// Errors of one estimate against the ground-truth instance it was matched to.
struct InstanceErrors {
  int scene_id = 0, im_id = 0, obj_id = 0, gt_index = -1;
  double score = 0;
  double add = -1, adds = -1, mssd = -1, mspd = -1;  // metres, metres, metres, pixels
  PoseError picking;                                  // minimised over symmetries
};

struct ObjectScores {
  int instances = 0;            // ground-truth instances
  int images = 0;               // images that contain the object
  double add_recall = 0;        // ADD(-S) < threshold, per instance
  double pick_rate = 0;         // per image: best-scoring estimate correct for any instance
  double mssd_recall = 0;       // BOP: mean over thresholds 0.05..0.5 d
  double mspd_recall = 0;       // BOP: mean over thresholds 5..50 px (x image width / 640)
  double mean_time = -1;        // seconds per image (-1 when unknown)
  // Every estimate of the object (not only the n best) that matches no instance within the
  // ADD(-S) threshold (each instance matched once), in images of the dataset: wrong poses a
  // cell would act on. Also counted in images without the object.
  int false_positives = 0;
  int estimates = 0;            // estimates of the object in images of the dataset
};

struct EvalReport {
  std::map<int, ObjectScores> per_object;
  // Recalls: instance-weighted means; pick_rate: over (image, object) pairs; images and
  // mean_time: over distinct images that contain a selected object.
  ObjectScores overall;
  // One per estimate matched to a ground-truth instance (greedy by ADD(-S), no threshold).
  std::vector<InstanceErrors> instances;
  // Rows whose image is not in the dataset or whose object is not selected (not scored).
  int ignored_estimates = 0;
  // A cell picks one thing per image: over the images that contain a selected object, the
  // fraction whose highest-scoring estimate of any selected object is correct for picking
  // (pick_translation, pick_rotation_deg) for an instance of that same object. With one model
  // per board (a plank library) it says whether the chosen board was found and named right.
  double image_pick_rate = 0;
};

// {I}, the discrete symmetries, and the continuous ones discretised in steps of at most
// `max_step` radians (combined with the discrete ones), as bop_toolkit's
// get_symmetry_transformations (BOP: max_sym_disc_step 0.01 -> 315 steps). Metres.
std::vector<Pose> SymmetryTransforms(const BopObjectInfo& info, double max_step = 0.01);

// For each image and object, estimates are matched greedily to ground-truth instances in order
// of decreasing score (BOP protocol: each instance matched at most once, by the smallest error).
// As in BOP, only the n highest-scoring estimates count for an image with n instances of the
// object (recall metrics; the picking rate uses the highest-scoring one). Metric points are
// the vertices of models_eval/ when present. `obj_ids` empty = every object in
// models_info.json. Throws Error for unknown object ids, non-finite estimates or invalid
// options.
EvalReport Evaluate(const BopDataset& dataset, const std::vector<PoseEstimate>& estimates,
                    const std::vector<int>& obj_ids, const EvalOptions& options = {});

}  // namespace pickpose
