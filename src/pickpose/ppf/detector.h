// pickpose/ppf/detector.h: PPF / CPPF object detection in a depth (RGB-D) frame.
//
// Pipeline (Drost et al. 2010 with Vidal et al. 2018's improvements; plank paper Sec. 3-4):
//  1. scene front end: voxel subsampling at tau_d * diameter with PCA normals from the full-
//     resolution points (towards the camera); optionally Euclidean clusters and the top one
//     (plank paper Sec. 4.1: smallest mean depth, or highest along an "up" axis);
//  2. every k-th scene point is a reference point s_r; pairs (s_r, s_i) within the model
//     diameter (kd-tree radius search) are matched (matcher.h) and vote in a 2-D accumulator
//     over (model reference point, alpha), alpha = alpha_m - alpha_s (Eq. 8-9), at most once per
//     (quantised feature, alpha_s bin) and reference point (Vidal 2018);
//  3. several peaks per reference point give pose hypotheses (Eq. 8);
//  4. hypotheses are clustered (translation of the model centre and rotation thresholds, after
//     mapping each pose to its symmetry-closest form); a cluster's votes are summed, its pose is
//     the vote-weighted mean (chordal L2 mean for rotations);
//  5. the best clusters are verified against the scene: the (residual-weighted) fraction of visible model points
//     (back-face culling + z-buffer) explained by the scene within verify_distance, minus those
//     lying in front of the measured depth (free-space violations, organised frames only);
//  6. optional ICP refinement (geometry/icp.h), re-scoring, non-maximum suppression, and every
//     detection above min_score is returned, best first: ranked by the calibrated probability
//     that the pose is correct (calibration.h; those under min_probability are dropped), or,
//     with an empty calibration, by the score plus a small share (vote_weight) of the votes
//     relative to the frame's most-voted cluster. At most max_references reference points.
// Units: metres and radians; fractions are relative to the model diameter.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/ppf/matcher.h"
#include "pickpose/ppf/model.h"

namespace pickpose {

struct PpfOptions {
  double scene_step = 0.05;          // fraction of the diameter: scene voxel size (Drost: tau_d)
  int reference_stride = 5;          // every k-th subsampled scene point is a reference point
  int max_references = 2500;         // at most this many reference points (the stride grows); 0: no limit
  int pair_stride = 1;               // each reference pairs with every k-th scene point within the diameter
  bool spread_keys = true;           // Vidal 2018: look up neighbouring bins near borders
  double spread_margin = 0.25;       // fraction of a bin: values this close to a border also look up the neighbour
  bool deduplicate_votes = true;     // Vidal 2018: one vote per (feature, alpha_s bin) and reference
  double common_features = 0.01;     // the model's most common features, at most this fraction of its pairs, do not vote
  int peaks_per_reference = 3;       // accumulator peaks kept per reference point
  double peak_fraction = 0.8;        // a peak must have this fraction of the reference's best votes
  int min_votes = 3;                 // peaks with fewer votes are ignored
  double cluster_translation = 0.1;  // fraction of the diameter: pose clustering distance
  double cluster_rotation = 0.2094;  // radians (12 deg): pose clustering angle
  int max_clusters = 100;            // best clusters (by votes) verified against the scene
  double verify_distance = 0.05;     // fraction of the diameter: a model point is explained within it
  double boundary_weight = 0.5;      // score penalty per unit fraction of the outline where the surface goes on
  double boundary_gap = 0.01;        // metres (at most verify_distance): depth step that ends a surface
  double min_score = 0.4;            // detections with a lower verification score are dropped (before calibration)
  double vote_weight = 0.1;          // ranking: score plus this times votes / the frame's most-voted cluster
  // Score calibration (calibration.h): logistic coefficients over ScoreFeatures (intercept,
  // score, fitness, outline, seen, vote_share, vote_density). Non-empty: detections are ranked by the
  // probability that the pose is correct (Detection::probability, also in `confidence`) and
  // those below min_probability are dropped. Empty: the uncalibrated ranking above.
  // The default is `pickpose calibrate ppf` on 100 simulated scenes of the 8 LM-O objects (40
  // with 12 unknown objects, 30 with 24, 30 plain tables; docs/ppf.md, "calibrated score") with
  // these defaults, fitted on score, outline, vote_share and vote_density (fitness and seen
  // left at 0: they penalise occlusion, which real frames have more of than the simulator);
  // refit it when changing the options above.
  std::vector<double> calibration = {-7.0030, 1.1913, 0.0, -2.9306, 0.0, 6.5147, 0.9800};
  double min_probability = 0.5;      // detections less likely correct are dropped (calibrated only)
  double nms_distance = 0.3;         // fraction of the diameter: closer model centres are one object
  int max_detections = 10;           // at most this many detections
  bool refine = true;                // ICP refinement of the verified detections
  int max_refined = 5;               // refine at most this many best detections
  bool refine_full_resolution = true; // organised frames: ICP on every pixel (else the subsampled scene)
  double refine_max_drop = 0.05;     // ICP's pose is kept unless its verification score is lower by more than this
  bool remove_support_plane = true;  // drop the dominant plane when it is much larger than the model
  double plane_distance = 0.006;     // metres: support-plane inlier distance ...
  double plane_noise = 0.006;        // ... or this times depth^2 (m per m^2: depth noise grows with z^2), if larger
  double plane_min_fraction = 0.2;   // the plane must hold this fraction of the subsampled scene ...
  double plane_min_extent = 2.0;     // ... and span more than this many model diameters ...
  double plane_max_behind = 0.1;     // ... and have fewer scene points behind it (within a diameter) than this fraction of its own
  int support_planes = 3;            // at most this many such planes are removed, one after the other
  bool segment = false;              // plank paper 4.1: keep only the top Euclidean cluster
  double segment_tolerance = 0.01;   // metres: neighbour distance linking points into a cluster
  int segment_min_points = 30;       // subsampled points: smaller clusters are ignored
  double segment_normal_angle = 0.0; // radians: > 0 grows smooth regions (a plank's top face) instead of distance clusters
  double segment_max_view_angle = 0.0; // radians: > 0 skips clusters whose mean normal turns further from the camera (bin walls)
  double segment_max_tilt = 0.0;     // radians: > 0, with an up direction (the frame's or up_axis), skips clusters whose mean normal is further from up (walls, boards on an edge)
  double segment_max_extent = 0.0;   // diameters: > 0 skips clusters whose bounding box diagonal is larger
  double segment_plane_distance = 0.0; // metres: with segment_normal_angle, neighbours lie within this of the tangent plane
  double segment_min_width = 0.0;    // > 0: clusters narrower than this times the model's middle bounding-box side are not the top (bin rims)
  double segment_margin = 0.0;       // metres: the top cluster also takes the scene points this close to it (a board's sides)
  int segment_regions = 1;           // clusters tried from the top down until one gives a detection (1: the top only)
  std::vector<double> up_axis;       // camera frame; empty: the frame's up (RgbdFrame::up) when given, else the top cluster = smallest mean depth
  int threads = 1;                   // worker threads for voting (results do not depend on it)

  template <class V> void Visit(V& v) {
    v("scene_step", scene_step, "1", "scene voxel size as a fraction of the model diameter");
    v("reference_stride", reference_stride, "count", "every k-th scene point is a reference point");
    v("max_references", max_references, "count", "at most this many reference points per frame: the stride grows with the scene (0: no limit)");
    v("pair_stride", pair_stride, "count", "each reference point pairs with every k-th scene point within the model diameter");
    v("spread_keys", spread_keys, "-", "also look up neighbouring quantisation bins near borders (Vidal 2018)");
    v("spread_margin", spread_margin, "1", "fraction of a bin width: feature values this close to a border also look up the neighbouring bin");
    v("deduplicate_votes", deduplicate_votes, "-", "vote once per feature and alpha bin per reference point (Vidal 2018)");
    v("common_features", common_features, "1", "the largest table slots, holding together at most this fraction of the model's pairs, do not vote (0: all vote)");
    v("peaks_per_reference", peaks_per_reference, "count", "accumulator peaks kept per reference point");
    v("peak_fraction", peak_fraction, "1", "peaks need this fraction of the reference point's best votes");
    v("min_votes", min_votes, "votes", "peaks with fewer votes are ignored");
    v("cluster_translation", cluster_translation, "1", "pose clustering distance as a fraction of the diameter");
    v("cluster_rotation", cluster_rotation, "rad", "pose clustering angle");
    v("max_clusters", max_clusters, "count", "best pose clusters verified against the scene");
    v("verify_distance", verify_distance, "1", "inlier distance of verification as a fraction of the diameter");
    v("boundary_weight", boundary_weight, "1", "score penalty times the outline fraction where the measured surface continues past the model (organised frames)");
    v("boundary_gap", boundary_gap, "m", "a depth step larger than this (or verify_distance) ends a surface at the model's outline");
    v("min_score", min_score, "1", "minimum verification score (explained minus violating visible fraction)");
    v("vote_weight", vote_weight, "1", "detections are ranked by score plus this times their votes relative to the frame's most-voted pose cluster");
    v("calibration", calibration, "-", "logistic coefficients over (1, score, fitness, outline, seen, vote_share, vote_density) giving the probability that a pose is correct; empty: rank by score + vote term");
    v("min_probability", min_probability, "1", "calibrated: detections with a lower probability of being correct are not returned");
    v("nms_distance", nms_distance, "1", "detections whose centres are closer (fraction of diameter) are one object");
    v("max_detections", max_detections, "count", "most detections returned");
    v("refine", refine, "-", "refine detections with ICP");
    v("max_refined", max_refined, "count", "refine at most this many best detections");
    v("refine_max_drop", refine_max_drop, "1", "keep ICP's pose unless its verification score drops by more than this");
    v("refine_full_resolution", refine_full_resolution, "-", "organised frames: ICP against every pixel with projective association");
    v("remove_support_plane", remove_support_plane, "-", "remove the dominant plane (table, bin floor) when it is much larger than the model");
    v("plane_distance", plane_distance, "m", "support-plane inlier distance");
    v("plane_noise", plane_noise, "m/m^2", "support-plane points also lie within this times depth squared (depth noise band)");
    v("plane_min_fraction", plane_min_fraction, "1", "the support plane must hold this fraction of the subsampled scene");
    v("plane_min_extent", plane_min_extent, "diameters", "and span more than this many model diameters");
    v("plane_max_behind", plane_max_behind, "1", "and have fewer scene points behind it (within a model diameter) than this fraction of its own points: a plane through objects is no support");
    v("support_planes", support_planes, "count", "remove at most this many large planes (table, floor, bin walls), one after the other");
    v("segment", segment, "-", "keep only the top Euclidean cluster of the scene (plank paper 4.1)");
    v("segment_tolerance", segment_tolerance, "m", "distance linking scene points into one cluster");
    v("segment_min_points", segment_min_points, "points", "smaller clusters (subsampled points) are ignored");
    v("segment_max_tilt", segment_max_tilt, "rad", "> 0: with an up direction (the frame's or up_axis), clusters whose mean normal is further than this from up are not the top (bin walls, boards on an edge)");
    v("segment_max_view_angle", segment_max_view_angle, "rad", "> 0: clusters whose mean normal is further than this from the direction to the camera are not the top (bin walls)");
    v("segment_max_extent", segment_max_extent, "diameters", "> 0: clusters larger than this (bounding box diagonal) are not the top");
    v("segment_plane_distance", segment_plane_distance, "m", "with segment_normal_angle: neighbours must lie within this of a point's tangent plane (a depth step ends a region)");
    v("segment_min_width", segment_min_width, "1", "> 0: clusters narrower (second principal extent) than this times the model's middle bounding-box side are not the top (rims, cables)");
    v("segment_margin", segment_margin, "m", "the top cluster also takes the scene points this close to it (a smooth region's edges and sides)");
    v("segment_regions", segment_regions, "count", "segment: qualifying clusters tried from the top down until one gives a detection (1: the top only)");
    v("segment_normal_angle", segment_normal_angle, "rad", "> 0: clusters are smooth regions whose neighbouring normals differ by less than this (a plank's top face)");
    v("up_axis", up_axis, "camera frame", "direction of up; empty: the frame's up when known (the camera's pose), else the top cluster has the smallest mean depth");
    v("threads", threads, "count", "worker threads for voting (the result does not depend on it)");
  }
  std::string Check() const;
};

struct Detection {
  Pose camera_from_object = Pose::Identity();  // metres
  double score = 0;     // verification score in [-1, 1] (explained minus violating fraction)
  double confidence = 0;  // ranking value: score + vote_weight * votes / votes of the frame's best cluster
  int votes = 0;        // summed votes of the pose cluster
  double fitness = 0;   // fraction of visible model points explained by the scene
  double outline = 0;   // fraction of the outline where the measured surface goes on (organised frames)
  double seen = 0;      // fraction of the visible model points not hidden behind measured surfaces
  double vote_share = 0;  // votes / votes of the frame's most-voted pose cluster, in (0, 1]
  double vote_density = 0;  // votes * reference stride * pair stride / explained^2, at most 2
  int explained = 0;    // visible model points explained by the scene
  double probability = 0; // calibrated P(pose correct, ADD(-S) < 0.1 d); 0 without calibration
};

// Times of the stages of the last Detect call, seconds.
struct PpfStats {
  double preprocess = 0, describe = 0, voting = 0, clustering = 0, verification = 0, refinement = 0;  // describe: PairMatcher::Prepare (LPPPF codes)
  double subsample = 0, planes = 0;  // parts of preprocess: voxel grid and normals, support planes
  int scene_points = 0, reference_points = 0, hypotheses = 0, clusters = 0;
};

// One vote peak: a pose hypothesis with its vote count.
struct PoseHypothesis {
  Pose camera_from_object = Pose::Identity();
  int votes = 0;
};

// Step 2-3: voting over every `reference_stride`-th point of `scene` (subsampled, with normals).
// Serial for threads <= 1; the parallel version gives identical hypotheses in the same order.
// `context` is the matcher's Prepare() result for this scene (may be null).
std::vector<PoseHypothesis> VoteHypotheses(const PointCloud& scene, const PpfModel& model,
                                           const PairMatcher& matcher, const PpfOptions& options,
                                           int* num_references = nullptr, const MatchContext* context = nullptr);

// Step 4: greedy clustering of hypotheses (sorted by votes) with symmetry-canonical poses.
// `symmetries` are object_from_object transforms S (P and P * S are the same physical pose).
std::vector<PoseHypothesis> ClusterPoses(std::vector<PoseHypothesis> hypotheses, const Vec3f& model_center,
                                         double max_translation, double max_rotation,
                                         const std::vector<Pose>& symmetries);

// Steps 2-3 by something other than pair voting: pose hypotheses from the front end's scene
// (step 1) and the frame, which then go through clustering, verification and ICP (steps 4-6) as
// votes do (the LPI baseline's code correspondences and RANSAC, lpppf/lpi.h). Generate may run
// from several threads at once.
class HypothesisSource {
 public:
  virtual ~HypothesisSource() = default;
  // `scene`: subsampled, with normals, after the front end (support planes, top cluster);
  // `organised`, `depth`, `intrinsics`: the frame, each null when the input is a bare cloud.
  // A hypothesis's `votes` is its evidence (LPI: inlier correspondences). May set
  // stats.describe (seconds spent on descriptors) and stats.reference_points.
  virtual std::vector<PoseHypothesis> Generate(const PointCloud& scene, const PointCloud* organised, const ImageF* depth,
                                               const Intrinsics* intrinsics, PpfStats& stats) const = 0;
};

class PpfDetector {
 public:
  PpfDetector(std::shared_ptr<const PpfModel> model, const PpfOptions& options = {},
              std::vector<Pose> symmetries = {});
  // With a custom matcher (e.g. LPPPF's learned codes).
  PpfDetector(std::shared_ptr<const PpfModel> model, std::unique_ptr<PairMatcher> matcher,
              const PpfOptions& options, std::vector<Pose> symmetries = {});
  // With another source of pose hypotheses instead of voting (steps 2-3; the front end and
  // steps 4-6 as above).
  PpfDetector(std::shared_ptr<const PpfModel> model, std::unique_ptr<HypothesisSource> source,
              const PpfOptions& options, std::vector<Pose> symmetries = {});
  ~PpfDetector();

  // Detections in an RGB-D frame (colour used by CPPF), best first.
  std::vector<Detection> Detect(const RgbdFrame& frame, PpfStats* stats = nullptr) const;
  // Detections in a cloud in the camera frame. Organised clouds with `intrinsics` are verified
  // against their depth (free space); otherwise against the nearest scene points. Normals of
  // the cloud are ignored (re-estimated on the subsampled scene).
  // With segment, regions are tried from the top down (segment_regions of them) while one gives
  // no detection. `region_step`, when given, runs on each region's detections before that test
  // and may refine, drop or reorder them (the plank recogniser's outline and appearance steps).
  using RegionStep = std::function<void(std::vector<Detection>& detections)>;
  // `up`: up in the camera frame when known (RgbdFrame::up); options' up_axis comes first.
  std::vector<Detection> Detect(const PointCloud& scene, const Intrinsics* intrinsics,
                                PpfStats* stats = nullptr, const RegionStep& region_step = {},
                                const Vec3d* up = nullptr) const;

  const PpfModel& model() const { return *model_; }
  const PpfOptions& options() const { return options_; }

 private:
  std::shared_ptr<const PpfModel> model_;
  std::unique_ptr<PairMatcher> matcher_;       // null with a hypothesis source
  std::unique_ptr<HypothesisSource> source_;  // null when voting
  PpfOptions options_;
  std::vector<Pose> symmetries_;
  double model_spacing_ = 0;  // PointSpacing of the model's points (ICP visibility surfels)

  // Steps 1-6 on one region: with segment, the region-th qualifying cluster from the top (0: the
  // top one); without, the whole scene (region 0). `no_region` is set when there is no such
  // region (nothing further down to try).
  std::vector<Detection> DetectInRegion(const PointCloud& scene, const Intrinsics* intrinsics, int region,
                                        PpfStats* stats, bool* no_region, const Vec3d* up) const;
};

}  // namespace pickpose
