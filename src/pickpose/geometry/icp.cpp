#include "pickpose/geometry/icp.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/geometry/rounding.h"
#include "pickpose/geometry/sampling.h"

namespace pickpose {

std::string IcpOptions::Check() const {
  std::ostringstream why;
  if (distance_schedule.empty()) {
    why << "distance_schedule is empty";
    return why.str();
  }
  for (std::size_t i = 0; i < distance_schedule.size(); ++i) {
    if (!(distance_schedule[i] > 0) || !std::isfinite(distance_schedule[i])) {
      why << "distance_schedule[" << i << "] = " << distance_schedule[i] << " m must be positive";
      return why.str();
    }
  }
  if (max_iterations_per_stage < 1) {
    why << "max_iterations_per_stage " << max_iterations_per_stage << " must be at least 1";
  } else if (kernel != "tukey" && kernel != "cauchy" && kernel != "none") {
    why << "kernel '" << kernel << "' is not one of tukey, cauchy, none";
  } else if (!(kernel_scale > 0) || !std::isfinite(kernel_scale)) {
    why << "kernel_scale " << kernel_scale << " must be positive";
  } else if (projective_window < 0 || projective_window > 20) {
    why << "projective_window " << projective_window << " must be in 0..20 pixels";
  } else if (!(min_translation_step >= 0) || !(min_rotation_step >= 0)) {
    why << "min_translation_step and min_rotation_step must not be negative";
  } else if (min_correspondences < 6) {
    why << "min_correspondences " << min_correspondences << " must be at least 6 (six unknowns)";
  } else if (!(visibility_tolerance > 0)) {
    why << "visibility_tolerance " << visibility_tolerance << " m must be positive";
  } else if (!(model_spacing >= 0) || !std::isfinite(model_spacing)) {
    why << "model_spacing " << model_spacing << " m must not be negative (0: estimate)";
  } else if (!(visibility_update >= 0)) {
    why << "visibility_update " << visibility_update << " m must not be negative";
  }
  return why.str();
}

struct IcpScene::Impl {
  PointCloud cloud;
  bool has_intrinsics = false;
  Intrinsics intrinsics;
  bool projective = false;
  int window_u = 0, window_v = 0;  // camera pixel of the organised cloud's (0, 0)
  int width = 0, height = 0;       // organised cloud size
  // Points usable for association (finite point and normal); NaN otherwise.
  std::vector<Vec3f> usable;
  std::unique_ptr<KdTree> tree;
};

IcpScene::IcpScene(const PointCloud& scene, const Intrinsics* intrinsics) : impl_(std::make_unique<Impl>()) {
  Require(scene.empty() || scene.HasNormals(), "IcpScene: the scene cloud of ", scene.size(),
          " points has no normals (estimate them first: EstimateNormalsOrganized or EstimateNormalsKnn)");
  impl_->cloud = scene;
  if (intrinsics) {
    const std::string why = intrinsics->Check();
    Require(why.empty(), "IcpScene: camera: ", why);
    impl_->has_intrinsics = true;
    impl_->intrinsics = *intrinsics;
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  impl_->usable.resize(scene.size());
  for (std::size_t i = 0; i < scene.size(); ++i) {
    const bool ok = scene.points[i].allFinite() && scene.normals[i].allFinite();
    impl_->usable[i] = ok ? scene.points[i] : Vec3f::Constant(nan);
  }
  if (intrinsics && scene.Organized()) {
    Require(scene.width == intrinsics->width && scene.height == intrinsics->height, "IcpScene: the organised cloud is ",
            scene.width, "x", scene.height, " but the camera is ", intrinsics->width, "x", intrinsics->height);
    impl_->projective = true;
    impl_->width = scene.width;
    impl_->height = scene.height;
  } else {
    impl_->tree = std::make_unique<KdTree>(impl_->usable);
  }
}

IcpScene::IcpScene(const PointCloud& window, const Intrinsics& camera, int window_u, int window_v)
    : IcpScene(PointCloud{}, &camera) {
  Require(window.Organized() && !window.empty(), "IcpScene: the window cloud is not organised (", window.width, "x",
          window.height, " for ", window.size(), " points)");
  Require(window.HasNormals(), "IcpScene: the window cloud has no normals (estimate them first)");
  Require(window_u >= 0 && window_v >= 0 && window_u + window.width <= camera.width &&
              window_v + window.height <= camera.height,
          "IcpScene: the ", window.width, "x", window.height, " window at (", window_u, ", ", window_v,
          ") leaves the ", camera.width, "x", camera.height, " image");
  impl_->cloud = window;
  impl_->usable.resize(window.size());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < window.size(); ++i) {
    const bool ok = window.points[i].allFinite() && window.normals[i].allFinite();
    impl_->usable[i] = ok ? window.points[i] : Vec3f::Constant(nan);
  }
  impl_->tree.reset();
  impl_->projective = true;
  impl_->window_u = window_u;
  impl_->window_v = window_v;
  impl_->width = window.width;
  impl_->height = window.height;
}

IcpScene::~IcpScene() = default;
IcpScene::IcpScene(IcpScene&&) noexcept = default;
const PointCloud& IcpScene::cloud() const { return impl_->cloud; }
const Intrinsics* IcpScene::intrinsics() const { return impl_->has_intrinsics ? &impl_->intrinsics : nullptr; }

int IcpScene::Associate(const Vec3f& p, float max_distance, int window) const {
  if (!p.allFinite() || !(max_distance > 0)) return -1;
  const float max_d2 = max_distance * max_distance;
  if (!impl_->projective) {
    float d2 = 0;
    const int j = impl_->tree->Nearest(p, &d2);
    return j >= 0 && d2 <= max_d2 ? j : -1;
  }
  // Projective association (Blais and Levine 1995; KinectFusion): the pixel p projects to, and
  // the closest valid scene point in the (2w+1)^2 window around it.
  if (!(p.z() > 0)) return -1;
  const Intrinsics& k = impl_->intrinsics;
  const int w = impl_->width, h = impl_->height;
  // Pixel in the organised cloud (a window of the camera image, or all of it).
  const int u = RoundToInt(k.fx * p.x() / p.z() + k.cx) - impl_->window_u;
  const int v = RoundToInt(k.fy * p.y() / p.z() + k.cy) - impl_->window_v;
  const int u0 = std::max(0, u - window), u1 = std::min(w - 1, u + window);
  const int v0 = std::max(0, v - window), v1 = std::min(h - 1, v + window);
  int best = -1;
  float best_d2 = max_d2;
  for (int vv = v0; vv <= v1; ++vv) {
    const Vec3f* row = impl_->usable.data() + static_cast<std::size_t>(vv) * w;
    for (int uu = u0; uu <= u1; ++uu) {
      const float d2 = (row[uu] - p).squaredNorm();  // NaN compares false
      if (d2 <= best_d2) {
        if (d2 < best_d2 || best < 0) best = vv * w + uu;
        best_d2 = d2;
      }
    }
  }
  return best;
}

namespace {

double KernelWeight(int kernel, double r, double c) {
  switch (kernel) {
    case 0: {  // Tukey biweight
      const double x = r / c;
      return std::abs(x) < 1 ? (1 - x * x) * (1 - x * x) : 0.0;
    }
    case 1: {  // Cauchy
      const double x = r / c;
      return 1.0 / (1.0 + x * x);
    }
    default:
      return 1.0;
  }
}

// Sums of one linearised point-to-plane system (Low 2004, Eq. 6-8): for a model point p (already
// in the camera frame) paired with a scene point q of normal n, the residual after a small motion
// (rotation vector w about the centre c, then translation t) is r + ((p - c) x n) . w + n . t,
// with r = n . (p - q). Rotating about the model's centre rather than the camera origin keeps
// rotation and translation decoupled (the camera origin is ~1 m away: a small rotation about it
// is mostly a translation, and the linearisation error grows with that lever arm).
struct NormalEquations {
  Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> atb = Eigen::Matrix<double, 6, 1>::Zero();
  double weighted_r2 = 0, weights = 0;
  int count = 0;
  void Add(const NormalEquations& o) {
    ata += o.ata, atb += o.atb, weighted_r2 += o.weighted_r2, weights += o.weights, count += o.count;
  }
};

struct Pairing {
  const PointCloud& model;
  const IcpScene& scene;
  const Eigen::Matrix3f r;
  const Vec3f t;
  float max_distance;
  int window;
  int kernel;
  double kernel_width;
  Vec3d centre;
  // Accumulates the model points idx[begin, end).
  void Accumulate(const std::vector<int>& idx, std::size_t begin, std::size_t end, NormalEquations& eq) const {
    const PointCloud& s = scene.cloud();
    Eigen::Matrix<double, 6, 1> j;
    for (std::size_t k = begin; k < end; ++k) {
      const Vec3f p = r * model.points[idx[k]] + t;
      const int m = scene.Associate(p, max_distance, window);
      if (m < 0) continue;
      const Vec3d pd = p.cast<double>(), n = s.normals[m].cast<double>();
      const double residual = n.dot(pd - s.points[m].cast<double>());
      const double w = KernelWeight(kernel, residual, kernel_width);
      if (!(w > 0)) continue;
      j << (pd - centre).cross(n), n;
      // eq.ata.selfadjointView<Eigen::Lower>().rankUpdate(j, w), written out (the same
      // products, (w j_c) j_r for r >= c, in the same order; Eigen's generic path is a call).
      for (int c = 0; c < 6; ++c) {
        const double wc = w * j[c];
        for (int r = c; r < 6; ++r) eq.ata(r, c) += wc * j[r];
      }
      eq.atb -= w * residual * j;
      eq.weighted_r2 += w * residual * residual;
      eq.weights += w;
      ++eq.count;
    }
  }
};

// Fixed chunks summed in order: the parallel and the serial paths give identical sums.
NormalEquations BuildSystem(const Pairing& pairing, const std::vector<int>& idx, bool parallel) {
  constexpr std::size_t kChunk = 512;
  const int chunks = static_cast<int>((idx.size() + kChunk - 1) / kChunk);
  std::vector<NormalEquations> parts(static_cast<std::size_t>(chunks));
  auto run = [&](int c) {
    pairing.Accumulate(idx, c * kChunk, std::min(idx.size(), (c + 1) * kChunk), parts[c]);
  };
  if (parallel && chunks > 1) {
#pragma omp parallel for schedule(static)
    for (int c = 0; c < chunks; ++c) run(c);
  } else {
    for (int c = 0; c < chunks; ++c) run(c);
  }
  NormalEquations total;
  for (const NormalEquations& part : parts) total.Add(part);
  return total;
}

// Point-to-plane inlier statistics at a pose (Euclidean distance within max_distance).
void Statistics(const PointCloud& model, const IcpScene& scene, const Pose& pose, const std::vector<int>& idx,
                float max_distance, int window, IcpResult& result) {
  const Eigen::Matrix3f r = pose.rotation().cast<float>();
  const Vec3f t = pose.translation().cast<float>();
  double r2 = 0;
  int inliers = 0;
  for (int i : idx) {
    const Vec3f p = r * model.points[i] + t;
    const int m = scene.Associate(p, max_distance, window);
    if (m < 0) continue;
    const double residual = scene.cloud().normals[m].cast<double>().dot((p - scene.cloud().points[m]).cast<double>());
    r2 += residual * residual;
    ++inliers;
  }
  result.inliers = inliers;
  result.rms = inliers > 0 ? std::sqrt(r2 / inliers) : 0.0;
  result.fitness = idx.empty() ? 0.0 : static_cast<double>(inliers) / idx.size();
}

}  // namespace

IcpResult RefineIcp(const PointCloud& model, const IcpScene& scene, const Pose& camera_from_model,
                    const IcpOptions& options, const Intrinsics* render_intrinsics) {
  RequireValid(options, "RefineIcp");
  Require(model.empty() || model.HasNormals(), "RefineIcp: the model cloud of ", model.size(),
          " points has no normals (point-to-plane ICP needs outward model normals)");
  Require(camera_from_model.matrix().allFinite(), "RefineIcp: the initial pose is not finite");
  const Intrinsics* camera = render_intrinsics ? render_intrinsics : scene.intrinsics();
  if (camera) {
    const std::string why = camera->Check();
    Require(why.empty(), "RefineIcp: render camera: ", why);
  }
  const bool visibility = options.visible_only && camera != nullptr;
  const double spacing =
      !visibility ? 0.0 : (options.model_spacing > 0 ? options.model_spacing : PointSpacing(model.points));
  std::vector<int> all;
  if (!visibility) {
    for (int i = 0; i < static_cast<int>(model.size()); ++i)
      if (model.points[i].allFinite() && model.normals[i].allFinite()) all.push_back(i);
  }
  Vec3d model_centre = Vec3d::Zero();
  int finite_points = 0;
  for (const Vec3f& p : model.points) {
    if (p.allFinite()) model_centre += p.cast<double>(), ++finite_points;
  }
  if (finite_points > 0) model_centre /= finite_points;
  double model_radius = 0;  // largest distance of a model point from the centre
  for (const Vec3f& p : model.points) {
    if (p.allFinite()) model_radius = std::max(model_radius, (p.cast<double>() - model_centre).norm());
  }
  const int kernel = options.kernel == "tukey" ? 0 : (options.kernel == "cauchy" ? 1 : 2);
  // How far a pose moved from another: the larger displacement of a model point (|dc| + angle r).
  auto motion_between = [&](const Pose& a, const Pose& b) {
    return (b * model_centre - a * model_centre).norm() + RotationAngle(a.linear(), b.linear()) * model_radius;
  };
  auto same_pose = [&](const Pose& a, const Pose& b) {
    return (b * model_centre - a * model_centre).norm() < options.min_translation_step &&
           RotationAngle(a.linear(), b.linear()) < options.min_rotation_step;
  };
  IcpResult result;
  Pose pose = camera_from_model;
  std::vector<int> visible;
  Pose visible_at = pose;
  bool stopped = false;
  for (std::size_t stage = 0; stage < options.distance_schedule.size() && !stopped; ++stage) {
    const double distance = options.distance_schedule[stage];
    result.converged = false;
    Pose previous = pose, before_previous = pose;
    for (int it = 0; it < options.max_iterations_per_stage; ++it) {
      // The visible model points, recomputed at each stage's start and whenever the model moved
      // more than visibility_update since they were last computed.
      if (visibility && (it == 0 || motion_between(visible_at, pose) > options.visibility_update)) {
        visible = VisibleModelPoints(model, pose, *camera, options.visibility_tolerance, spacing);
        visible_at = pose;
      }
      const std::vector<int>& idx = visibility ? visible : all;
      const Pairing pairing{model, scene, pose.rotation().cast<float>(), pose.translation().cast<float>(),
                            static_cast<float>(distance), options.projective_window, kernel,
                            options.kernel_scale * distance, pose * model_centre};
      const NormalEquations eq = BuildSystem(pairing, idx, options.parallel);
      if (eq.count < options.min_correspondences) {
        stopped = true;
        break;
      }
      // Low 2004, Eq. 8: (A^T W A) x = A^T W b, x = (rotation vector, translation).
      const Eigen::Matrix<double, 6, 6> ata = eq.ata.selfadjointView<Eigen::Lower>();
      const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(ata);
      Eigen::Matrix<double, 6, 1> x = ldlt.solve(eq.atb);
      if (ldlt.info() != Eigen::Success || !x.allFinite()) {
        stopped = true;
        break;
      }
      // Trust region: pairs found within `distance` say nothing about motions larger than that, so
      // a step that would move some model point farther (|t| + |w| r bounds the motion of a point
      // at radius r from the centre) is shortened along its direction.
      const double motion = x.tail<3>().norm() + x.head<3>().norm() * model_radius;
      if (motion > distance) x *= distance / motion;
      const Vec3d w = x.head<3>(), t = x.tail<3>();
      // x -> R (x - c) + c + t, with R the exact rotation of the vector w (not its linearisation).
      const Vec3d c = pairing.centre;
      Pose update = Pose::Identity();
      const double angle = w.norm();
      if (angle > 0) update.linear() = AxisAngle(w / angle, angle);
      update.translation() = c - update.linear() * c + t;
      before_previous = previous;
      previous = pose;
      pose = update * pose;
      pose.linear() = Orthonormalize(pose.linear());
      ++result.iterations;
      // Converged when the step is below the thresholds, or when the pose came back to where it
      // was two steps ago (projective pairs flipping between two neighbouring pixels).
      if ((t.norm() < options.min_translation_step && angle < options.min_rotation_step) ||
          (it >= 2 && same_pose(before_previous, pose))) {
        result.converged = true;
        break;
      }
    }
  }
  if (stopped) result.converged = false;
  result.camera_from_model = pose;
  // Statistics at the final pose, with its visible points (reused when still up to date).
  if (visibility && (visible.empty() || motion_between(visible_at, pose) > options.visibility_update)) {
    visible = VisibleModelPoints(model, pose, *camera, options.visibility_tolerance, spacing);
  }
  const std::vector<int>& final_idx = visibility ? visible : all;
  Statistics(model, scene, pose, final_idx, static_cast<float>(options.distance_schedule.back()),
             options.projective_window, result);
  return result;
}

}  // namespace pickpose
