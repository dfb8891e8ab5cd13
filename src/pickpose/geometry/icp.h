// pickpose/geometry/icp.h: point-to-plane ICP refinement of a model pose against a scene.
//
// At each iteration only the model points visible at the current pose are used (back-face
// culling + z-buffer, sampling.h), each paired with its scene point: projective data
// association when the scene is an organised frame (look up the pixel the model point projects
// to, and a small window around it), kd-tree nearest neighbour otherwise. Pairs farther than the
// current stage's distance are rejected; residuals are weighted by a robust kernel; the 6-DoF
// update solves the linearised point-to-plane normal equations (Low 2004). Stages of decreasing
// correspondence distance (20/10/5 mm by default) run until the update is below the thresholds
// (or the pose returns to where it was two iterations before: projective pairs oscillating).
// Updates rotate about the model's centre and are shortened so that no model point moves farther
// than the stage's distance (a trust region). Visibility is recomputed at each stage start and
// whenever the model moved more than `visibility_update` since (0: every iteration).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct IcpOptions {
  std::vector<double> distance_schedule = {0.02, 0.01, 0.005};  // metres per stage
  int max_iterations_per_stage = 15;
  std::string kernel = "tukey";       // "tukey", "cauchy" or "none"
  double kernel_scale = 1.0;          // kernel width as a fraction of the stage distance
  bool visible_only = true;           // use only model points visible at the current pose
  int projective_window = 2;          // pixels: search radius for projective association
  double min_translation_step = 1e-5; // metres: converged below this update ...
  double min_rotation_step = 1e-5;    // radians: ... and this one
  int min_correspondences = 6;
  double visibility_tolerance = 0.005;  // metres: z-buffer tolerance of the model visibility test
  double visibility_update = 0.001;     // metres: recompute visibility once the model moved this far
  double model_spacing = 0;             // metres: model sampling spacing for the surfel z-buffer;
                                        // 0 = estimate (PointSpacing) at every call
  bool parallel = false;                // OpenMP over fixed chunks; same result as serial (5k points
                                        // are too few to pay for threads on a busy machine)
  template <class V> void Visit(V& v) {
    v("distance_schedule", distance_schedule, "m", "correspondence distance of each stage, decreasing");
    v("max_iterations_per_stage", max_iterations_per_stage, "count", "iterations per stage at most");
    v("kernel", kernel, "-", "robust kernel: tukey, cauchy or none");
    v("kernel_scale", kernel_scale, "1", "kernel width as a fraction of the stage distance");
    v("visible_only", visible_only, "-", "use only model points visible at the current pose");
    v("projective_window", projective_window, "pixels", "search radius of projective association in organised scenes");
    v("min_translation_step", min_translation_step, "m", "a stage ends when the update is smaller than this");
    v("min_rotation_step", min_rotation_step, "rad", "and the rotation update smaller than this");
    v("min_correspondences", min_correspondences, "count", "fewer pairs stop the refinement");
    v("visibility_tolerance", visibility_tolerance, "m", "z-buffer tolerance when selecting visible model points");
    v("model_spacing", model_spacing, "m", "spacing of the model points for visibility (0: estimate per call; pass PointSpacing(model) when refining many poses)");
    v("visibility_update", visibility_update, "m", "recompute the visible points when a model point moved this far since (0: every iteration)");
    v("parallel", parallel, "-", "use OpenMP threads (identical results to the serial path)");
  }
  std::string Check() const;
};

struct IcpResult {
  Pose camera_from_model = Pose::Identity();
  double rms = 0;            // metres, point-to-plane residual of inliers at the final pose
  int inliers = 0;           // correspondences within the last stage's distance at the final pose
  double fitness = 0;        // inliers / visible model points
  int iterations = 0;        // all stages together
  bool converged = false;    // the last stage ended below the step thresholds
};

// The scene side of ICP, prepared once per frame and shared by every refinement in it.
// Organised clouds (with intrinsics) use projective association; others get a kd-tree.
// Scene normals are required (estimated by the caller; Error otherwise, unless the scene is
// empty); points with NaN normals are ignored. The scene is copied.
class IcpScene {
 public:
  IcpScene(const PointCloud& scene, const Intrinsics* intrinsics = nullptr);
  // An organised cloud of a window of `camera`'s image whose top-left pixel is (window_u,
  // window_v), e.g. a crop around the objects to refine: projective association in the camera's
  // pixels, indices into the window's cloud. Error when the window leaves the image.
  IcpScene(const PointCloud& window, const Intrinsics& camera, int window_u, int window_v);
  ~IcpScene();
  IcpScene(IcpScene&&) noexcept;
  const PointCloud& cloud() const;
  const Intrinsics* intrinsics() const;
  // Nearest valid scene point to p (camera frame) within max_distance; -1 if none.
  int Associate(const Vec3f& p_in_camera, float max_distance, int window) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Refines camera_from_model. `model` holds points with outward normals in the model frame.
// `render_intrinsics` is used for model visibility (defaults to the scene's intrinsics; required
// for unorganised scenes when visible_only is set, otherwise all model points are used).
// Throws Error for a model without normals, a non-finite pose or invalid options. With fewer
// than min_correspondences pairs (empty scene, pose far off) it stops and returns the pose
// reached so far with converged = false.
IcpResult RefineIcp(const PointCloud& model, const IcpScene& scene, const Pose& camera_from_model,
                    const IcpOptions& options = {}, const Intrinsics* render_intrinsics = nullptr);

}  // namespace pickpose
