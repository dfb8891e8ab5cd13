// pickpose/lpppf/lpi.h: the LPI baseline of the plank paper's Table 2.
//
// "LPI only used the local image patch proposed here to match the feature points and ICP
// calculated the pose, and did not use the point pair method to match" (plank paper, Table 2).
// So, on the same top region of the pile as LPPPF (Sec. 4.1, the PpfDetector front end):
//  1. every scene point's patch code (learn/patch.h, one encoder batch, as LPPPF);
//  2. its `neighbours` nearest model points in code (a nanoflann kd-tree over the model's unit
//     codes, both turns of each patch), gated by `max_code_distance` and Lowe's ratio test
//     (Lowe 2004, Sec. 7.1, generalised to k: the k-th candidate against the next model point);
//  3. a rigid pose from these 3-D/3-D correspondences by RANSAC (Fischler & Bolles 1981) over
//     3-point samples, each pose by Kabsch/Umeyama (Umeyama 1991, Eq. 40-42), inliers within
//     `inlier_distance` of the diameter (and normals within `inlier_normal_angle`), the best
//     refitted on its inliers; sequentially, the next pose from the correspondences left;
//  4. these poses, their inlier counts as votes, go through the PPF detector's clustering (with
//     the object's symmetries), verification, ICP (geometry/icp.h) and ranking, so that LPI's
//     detections are scored and ranked as the other methods' are.
// Units: metres and radians; fractions are relative to the model diameter.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pickpose/core/types.h"
#include "pickpose/learn/autoencoder.h"
#include "pickpose/lpppf/lpppf.h"
#include "pickpose/ppf/detector.h"

namespace pickpose {

struct LpiOptions {
  int neighbours = 3;                  // model points nearest in code per scene point (k)
  double max_code_distance = 0;        // unit codes: larger Euclidean distances never match (0: from the code size, CodeGateDistance)
  double ratio = 1.0;                  // Lowe: keep a scene point when d_k <= ratio * d_(k+1) (1: off)
  int iterations = 4000;               // RANSAC samples per pose
  double inlier_distance = 0.02;       // fraction of the diameter: an inlier's model point lies this close
  double inlier_normal_angle = 0.0;    // radians: > 0: and its turned normal this close to the scene's (docs/planks.md compares 0.5)
  double min_sample_distance = 0.05;   // fraction of the diameter: a sample's scene points lie further apart
  int min_inliers = 8;                 // poses with fewer inlier scene points are not returned
  int poses = 5;                       // sequential RANSAC: at most this many rounds per frame
  int candidates = 1;                  // poses per round: its best samples with distinct poses
  int refits = 3;                      // least-squares refits of the best sample on its inliers
  int seed = 1;                        // RANSAC samples: sample i of pose p draws from Rng::ForItem(seed, p * iterations + i)

  template <class V> void Visit(V& v) {
    v("neighbours", neighbours, "count", "model points nearest in texture code that each scene point may correspond to");
    v("max_code_distance", max_code_distance, "1", "largest distance between unit texture codes that corresponds (0: from the code size, 1.0 at 32-D)");
    v("ratio", ratio, "1", "Lowe's ratio test: a scene point is kept when its k-th code distance is at most this times the (k+1)-th (1: off)");
    v("iterations", iterations, "count", "RANSAC samples of 3 correspondences per pose");
    v("inlier_distance", inlier_distance, "1", "a correspondence is an inlier when its model point lies this close (fraction of the diameter)");
    v("inlier_normal_angle", inlier_normal_angle, "rad", "and its turned model normal this close to the scene normal (0: not checked)");
    v("min_sample_distance", min_sample_distance, "1", "the 3 scene points of a sample lie further apart than this (fraction of the diameter)");
    v("min_inliers", min_inliers, "count", "poses with fewer inlier scene points are not kept");
    v("poses", poses, "count", "sequential RANSAC: at most this many poses, each from the correspondences the previous ones left");
    v("candidates", candidates, "count", "poses per round: the round's best samples whose poses differ (10 % of the diameter or 12 degrees); the first one's inliers leave the pool");
    v("refits", refits, "count", "least-squares refits of the best sample's pose on its inliers");
    v("seed", seed, "-", "RANSAC random streams (results do not depend on the thread count)");
  }
  std::string Check() const;
};

// A scene point s and a model point m that may be the same surface point (indices).
struct PointMatch {
  int scene = 0;
  int model = 0;
  float code_distance = 0;  // Euclidean distance of the unit codes
};

// One RANSAC pose and the scene points it explains.
struct RansacPose {
  Pose camera_from_object = Pose::Identity();
  std::vector<int> inliers;  // scene point indices, ascending (each counted once)
};

// Steps 3 (above): up to options.poses rigid poses camera_from_object with
// scene ~ camera_from_object * model over `matches`, best first, each with at least
// options.min_inliers inlier scene points; later poses use only the matches of scene points
// that earlier poses left unexplained. Normals (unit; model out of the object, scene towards
// the camera) are used when both are given (else empty). Sample i of pose p draws from its own
// random stream, so the result does not depend on `threads`.
std::vector<RansacPose> RansacRigidPoses(const std::vector<Vec3f>& scene_points, const std::vector<Vec3f>& scene_normals,
                                         const std::vector<Vec3f>& model_points, const std::vector<Vec3f>& model_normals,
                                         const std::vector<PointMatch>& matches, double model_diameter,
                                         const LpiOptions& options, int threads = 1);

// The LPI hypotheses (steps 1-3) for the PPF detector's front end and steps 4-6.
class LpiHypotheses : public HypothesisSource {
 public:
  // Throws Error for invalid options, or an encoder whose codes differ from the model's.
  LpiHypotheses(std::shared_ptr<const LpppfModel> model, std::shared_ptr<const PatchAutoencoder> encoder,
                const LpiOptions& options = {}, int threads = 1);
  ~LpiHypotheses() override;
  // Step 2: the matches of scene codes (unit rows; row r belongs to scene point which[r]).
  std::vector<PointMatch> Match(const Eigen::MatrixXf& scene_codes, const std::vector<int>& which) const;
  // Steps 1-3 on the front end's scene; nothing for a frame without colour or depth.
  std::vector<PoseHypothesis> Generate(const PointCloud& scene, const PointCloud* organised, const ImageF* depth,
                                       const Intrinsics* intrinsics, PpfStats& stats) const override;
  const LpiOptions& options() const { return options_; }

 private:
  struct Index;
  std::shared_ptr<const LpppfModel> model_;
  std::shared_ptr<const PatchAutoencoder> encoder_;
  LpiOptions options_;
  int threads_ = 1;
  std::unique_ptr<Index> index_;  // kd-tree over the model's valid codes
};

// The LPI detector: the PPF detector's front end (`detect`: LpppfDetectorOptions, the top
// region) and steps 4-6 around LpiHypotheses (threads from detect.threads).
std::unique_ptr<PpfDetector> MakeLpiDetector(std::shared_ptr<const LpppfModel> model,
                                             std::shared_ptr<const PatchAutoencoder> encoder, const LpiOptions& options,
                                             const PpfOptions& detect, std::vector<Pose> symmetries = {});

}  // namespace pickpose
