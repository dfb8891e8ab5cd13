// Pose error functions: Hodan et al. 2016 ("On evaluation of 6D object pose estimation"),
// Hodan et al. 2020 (BOP challenge 2019/2020: MSSD, MSPD), Hinterstoisser et al. 2012 (ADD,
// ADD-S), plank paper section 5.2 (3 mm / 2 degree picking criterion).
#include "pickpose/eval/pose_error.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/kdtree.h"

namespace pickpose {
namespace {

bool FinitePose(const Pose& p) { return p.matrix().allFinite(); }

void RequireInputs(const char* what, const std::vector<Vec3f>& points, const Pose& estimate,
                   const Pose& truth) {
  Require(!points.empty(), what, ": the model has no points");
  Require(FinitePose(estimate), what, ": the estimated pose has non-finite entries");
  Require(FinitePose(truth), what, ": the ground-truth pose has non-finite entries");
}

// {I} followed by the given symmetries: every function here minimises over this set, so an
// identity listed again is harmless.
std::vector<Pose> WithIdentity(const std::vector<Pose>& symmetries) {
  std::vector<Pose> all;
  all.reserve(symmetries.size() + 1);
  all.push_back(Pose::Identity());
  for (const Pose& s : symmetries) {
    Require(FinitePose(s), "pose error: a symmetry transform has non-finite entries");
    all.push_back(s);
  }
  return all;
}

// Cost that orders candidates when none satisfies the picking criterion: each error in units of
// its default threshold (3 mm, 2 degrees), summed.
double PickingCost(const PoseError& e) {
  return e.translation / 0.003 + e.rotation / (2.0 * M_PI / 180.0);
}

}  // namespace

PoseError ComputePoseError(const Pose& estimate, const Pose& truth) {
  PoseError e;
  // Hodan 2016, Eq. (rotation error): e_RE = arccos((tr(R_e R_g^T) - 1) / 2), computed by atan2.
  e.rotation = RotationAngle(truth.linear(), estimate.linear());
  // Hodan 2016, translation error: e_TE = ||t_e - t_g||_2.
  e.translation = (estimate.translation() - truth.translation()).norm();
  return e;
}

PoseError SymmetricPoseError(const Pose& estimate, const Pose& truth,
                             const std::vector<Pose>& symmetries) {
  // Lexicographic: candidates passing 3 mm / 2 degrees come first; among equals, the smallest
  // e_t / 3 mm + e_R / 2 degrees.
  PoseError best;
  bool best_passes = false;
  double best_cost = std::numeric_limits<double>::infinity();
  for (const Pose& s : WithIdentity(symmetries)) {
    // P and P * S are the same physical pose (CONVENTIONS.md).
    const PoseError e = ComputePoseError(estimate, truth * s);
    const bool passes = e.translation < 0.003 && e.rotation < 2.0 * M_PI / 180.0;
    const double cost = PickingCost(e);
    if ((passes && !best_passes) || (passes == best_passes && cost < best_cost)) {
      best = e;
      best_passes = passes;
      best_cost = cost;
    }
  }
  return best;
}

bool CorrectForPicking(const Pose& estimate, const Pose& truth, const std::vector<Pose>& symmetries,
                       double max_translation, double max_rotation) {
  // Plank paper section 5.2: correct when the translation error is below 3 mm and the rotation
  // error below 2 degrees, for some symmetric equivalent of the ground truth.
  for (const Pose& s : WithIdentity(symmetries)) {
    const PoseError e = ComputePoseError(estimate, truth * s);
    if (e.translation < max_translation && e.rotation < max_rotation) return true;
  }
  return false;
}

double Add(const std::vector<Vec3f>& points, const Pose& estimate, const Pose& truth) {
  RequireInputs("ADD", points, estimate, truth);
  // Hinterstoisser 2012: e_ADD = avg_x || P_e x - P_g x ||.
  // (P_e - P_g) x = (R_e - R_g) x + (t_e - t_g): one 3x4 product per point.
  const Mat3d dr = estimate.linear() - truth.linear();
  const Vec3d dt = estimate.translation() - truth.translation();
  double sum = 0;
  for (const Vec3f& x : points) sum += (dr * x.cast<double>() + dt).norm();
  return sum / static_cast<double>(points.size());
}

double AddS(const std::vector<Vec3f>& points, const Pose& estimate, const Pose& truth) {
  RequireInputs("ADD-S", points, estimate, truth);
  return AddS(KdTree(points), points, estimate, truth);
}

double AddS(const KdTree& tree, const std::vector<Vec3f>& points, const Pose& estimate, const Pose& truth) {
  RequireInputs("ADD-S", points, estimate, truth);
  Require(tree.size() > 0, "ADD-S: the model has no finite points");
  // Hinterstoisser 2012 / Hodan 2016 (ADI): e = avg_x1 min_x2 || P_e x1 - P_g x2 ||.
  // Rigid motions keep distances, so search in the model frame: min_x2 || P_g^-1 P_e x1 - x2 ||.
  const Pose model_from_estimate = truth.inverse() * estimate;
  double sum = 0;
  for (const Vec3f& x : points) {
    const Vec3d q = model_from_estimate * x.cast<double>();
    const int nearest = tree.Nearest(q.cast<float>());
    // Distance recomputed in double from the nearest point (the tree's squared distance is float).
    sum += nearest < 0 ? 0.0 : (q - points[nearest].cast<double>()).norm();
  }
  return sum / static_cast<double>(points.size());
}

double Mssd(const std::vector<Vec3f>& points, const Pose& estimate, const Pose& truth,
            const std::vector<Pose>& symmetries) {
  RequireInputs("MSSD", points, estimate, truth);
  // Hodan 2020 (BOP 2019), MSSD: e = min_S max_x || P_e x - P_g S x ||.
  double best = std::numeric_limits<double>::infinity();
  for (const Pose& s : WithIdentity(symmetries)) {
    const Pose gs = truth * s;
    const Mat3d dr = estimate.linear() - gs.linear();
    const Vec3d dt = estimate.translation() - gs.translation();
    double worst = 0;
    for (const Vec3f& x : points) {
      worst = std::max(worst, (dr * x.cast<double>() + dt).norm());
      if (worst >= best) break;  // cannot beat the best symmetry any more
    }
    best = std::min(best, worst);
  }
  return best;
}

double Mspd(const std::vector<Vec3f>& points, const Intrinsics& intrinsics, const Pose& estimate,
            const Pose& truth, const std::vector<Pose>& symmetries) {
  RequireInputs("MSPD", points, estimate, truth);
  const std::string why = intrinsics.Check();
  Require(why.empty(), "MSPD: invalid intrinsics: ", why);
  // Hodan 2020 (BOP 2019), MSPD: e = min_S max_x || proj(P_e x) - proj(P_g S x) ||.
  // Points behind the camera have no projection; BOP projects them anyway (the division flips
  // sign), and so do we: the error is then large, as it should be.
  std::vector<Vec2d> projected(points.size());
  for (std::size_t i = 0; i < points.size(); ++i)
    projected[i] = intrinsics.Project(estimate * points[i].cast<double>());
  double best = std::numeric_limits<double>::infinity();
  for (const Pose& s : WithIdentity(symmetries)) {
    const Pose gs = truth * s;
    double worst = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Vec2d g = intrinsics.Project(gs * points[i].cast<double>());
      worst = std::max(worst, (projected[i] - g).norm());
      if (worst >= best) break;
    }
    best = std::min(best, worst);
  }
  return best;
}

}  // namespace pickpose
