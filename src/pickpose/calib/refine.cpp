#include "pickpose/calib/refine.h"

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat12 = Eigen::Matrix<double, 12, 12>;

// X * [AxisAngle(w) | v] for the 6-vector (w, v).
Pose Increment(const Pose& X, const Eigen::Matrix<double, 6, 1>& d) {
  const Vec3d w = d.head<3>();
  const double angle = w.norm();
  return X * MakePose(angle > 0 ? AxisAngle(w / angle, angle) : Mat3d::Identity(), d.tail<3>());
}

struct Problem {
  const std::vector<Pose>& base_from_hand;
  const std::vector<TargetObservation>& observations;
  const std::vector<Vec3d>& model;
  const Intrinsics& k;

  // Residuals (u, v per corner) for hand_from_camera X and base_from_target T.
  Eigen::VectorXd Residuals(const Pose& X, const Pose& T) const {
    std::size_t n = 0;
    for (const auto& o : observations) n += o.corners.size();
    Eigen::VectorXd r(2 * n);
    std::size_t j = 0;
    for (std::size_t i = 0; i < observations.size(); ++i) {
      const Pose camera_from_target = (base_from_hand[i] * X).inverse() * T;
      const TargetObservation& o = observations[i];
      for (std::size_t m = 0; m < o.corners.size(); ++m) {
        const Vec3d p = camera_from_target * model[static_cast<std::size_t>(o.ids[m])];
        const Vec2d e = p.z() > 1e-6 ? Vec2d(k.Project(p) - o.corners[m]) : Vec2d(1e3, 1e3);
        r[2 * j] = e.x();
        r[2 * j + 1] = e.y();
        ++j;
      }
    }
    return r;
  }
  Pose X(const Pose& X0, const Vec12& d) const { return Increment(X0, d.head<6>()); }
  Pose T(const Pose& T0, const Vec12& d) const { return Increment(T0, d.tail<6>()); }
};

}  // namespace

std::string HandEyeRefineOptions::Check() const {
  if (max_iterations < 1 || max_iterations > 10000) return "max_iterations must be in 1..10000";
  if (!(tolerance > 0 && tolerance < 1)) return "tolerance must be in (0, 1)";
  return {};
}

HandEyeRefinement RefineHandEye(const std::vector<Pose>& base_from_hand, const std::vector<TargetObservation>& observations,
                                const CalibrationTarget& target, const Intrinsics& intrinsics,
                                const Pose& hand_from_camera, const Pose& base_from_target,
                                const HandEyeRefineOptions& options) {
  RequireValid(options, "hand-eye refinement options");
  RequireValid(target, "hand-eye refinement: target");
  RequireValid(intrinsics, "hand-eye refinement: intrinsics");
  const std::vector<Vec3d> model = target.Corners();
  Require(base_from_hand.size() == observations.size() && !observations.empty(), "hand-eye refinement: ",
          base_from_hand.size(), " poses and ", observations.size(),
          " corner sets (equal counts, at least one, needed)");
  for (std::size_t i = 0; i < observations.size(); ++i) {
    const TargetObservation& o = observations[i];
    Require(o.corners.size() == o.ids.size() && !o.corners.empty(), "hand-eye refinement: capture ", i, " has ",
            o.corners.size(), " corners and ", o.ids.size(), " ids (equal, at least one)");
    for (int id : o.ids)
      Require(id >= 0 && static_cast<std::size_t>(id) < model.size(), "hand-eye refinement: capture ", i,
              ": corner id ", id, " outside the target's ", model.size(), " corners");
  }
  const Problem problem{base_from_hand, observations, model, intrinsics};
  Pose X = hand_from_camera, T = base_from_target;
  Eigen::VectorXd r = problem.Residuals(X, T);
  double cost = r.squaredNorm();
  HandEyeRefinement out;
  out.initial_rms_px = std::sqrt(cost / (r.size() / 2.0));
  double lambda = 1e-3;
  const double h = 1e-7;  // rad or m: central-difference step
  for (int it = 0; it < options.max_iterations; ++it) {
    out.iterations = it + 1;
    Eigen::MatrixXd J(r.size(), 12);
    for (int p = 0; p < 12; ++p) {
      Vec12 d = Vec12::Zero();
      d[p] = h;
      const Eigen::VectorXd plus = problem.Residuals(problem.X(X, d), problem.T(T, d));
      d[p] = -h;
      const Eigen::VectorXd minus = problem.Residuals(problem.X(X, d), problem.T(T, d));
      J.col(p) = (plus - minus) / (2 * h);
    }
    if (!options.refine_rotation) J.leftCols(3).setZero();  // hand_from_camera's rotation kept
    Mat12 JtJ = J.transpose() * J;
    const Vec12 Jtr = J.transpose() * r;
    if (!options.refine_rotation) JtJ.topLeftCorner(3, 3) = Eigen::Matrix3d::Identity();  // zero step there
    bool improved = false;
    for (int tries = 0; tries < 20 && !improved; ++tries) {
      Mat12 A = JtJ;
      A.diagonal() += lambda * JtJ.diagonal().cwiseMax(1e-12);
      const Vec12 step = A.ldlt().solve(-Jtr);
      const Pose X1 = problem.X(X, step), T1 = problem.T(T, step);
      const Eigen::VectorXd r1 = problem.Residuals(X1, T1);
      const double cost1 = r1.squaredNorm();
      if (std::isfinite(cost1) && cost1 < cost) {
        const double decrease = (cost - cost1) / std::max(cost, 1e-300);
        X = X1;
        T = T1;
        r = r1;
        cost = cost1;
        lambda = std::max(lambda / 10, 1e-12);
        improved = true;
        if (decrease < options.tolerance) it = options.max_iterations;  // converged
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  out.hand_from_camera = MakePose(Orthonormalize(X.linear()), X.translation());
  out.base_from_target = MakePose(Orthonormalize(T.linear()), T.translation());
  out.final_rms_px = std::sqrt(cost / (r.size() / 2.0));
  return out;
}

}  // namespace pickpose
