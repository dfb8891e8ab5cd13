#include "pickpose/keypoints/pnp.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"

namespace pickpose {

std::string PnpOptions::Check() const {
  if (start != "epnp" && start != "sqpnp") return "start must be epnp or sqpnp (is \"" + start + "\")";
  if (!(min_variance > 0 && std::isfinite(min_variance))) return "min_variance must be positive (square pixels)";
  if (max_iterations < 0) return "max_iterations must be >= 0";
  return "";
}

namespace {

// Whitened reprojection residual of one keypoint: L^T (pi(R p + t) - h), L L^T = Sigma^-1, so that
// its squared norm is the keypoint's term of Eq. 4.
struct MahalanobisReprojection {
  Vec3d p;               // object frame, metres
  Vec2d h;               // vote mean, pixels
  Eigen::Matrix2d whiten;  // L^T
  double fx, fy, cx, cy;

  template <typename T>
  bool operator()(const T* angle_axis, const T* translation, T* residual) const {
    const T point[3] = {T(p.x()), T(p.y()), T(p.z())};
    T q[3];
    ceres::AngleAxisRotatePoint(angle_axis, point, q);
    q[0] += translation[0];
    q[1] += translation[1];
    q[2] += translation[2];
    if (!(q[2] > T(1e-9))) return false;  // behind the camera: the step is rejected
    const T eu = T(fx) * q[0] / q[2] + T(cx) - T(h.x());
    const T ev = T(fy) * q[1] / q[2] + T(cy) - T(h.y());
    residual[0] = T(whiten(0, 0)) * eu + T(whiten(0, 1)) * ev;
    residual[1] = T(whiten(1, 0)) * eu + T(whiten(1, 1)) * ev;
    return true;
  }
};

}  // namespace

PnpResult SolveUncertaintyPnp(const std::vector<Vec3f>& object_points, const std::vector<KeypointVote>& votes,
                              const Intrinsics& intrinsics, const PnpOptions& options) {
  RequireValid(options, "SolveUncertaintyPnp options");
  const std::string camera = intrinsics.Check();
  Require(camera.empty(), "SolveUncertaintyPnp: invalid intrinsics: ", camera);
  Require(object_points.size() == votes.size(), "SolveUncertaintyPnp: ", object_points.size(),
          " object keypoints but ", votes.size(), " votes (one per keypoint expected)");

  std::vector<cv::Point3d> cv_points;
  std::vector<cv::Point2d> cv_pixels;
  std::vector<MahalanobisReprojection> terms;
  for (std::size_t k = 0; k < votes.size(); ++k) {
    Require(object_points[k].allFinite(), "SolveUncertaintyPnp: object keypoint ", k, " is not finite");
    const KeypointVote& vote = votes[k];
    if (!vote.Valid()) continue;
    Require(vote.mean.allFinite() && vote.covariance.allFinite(), "SolveUncertaintyPnp: the vote of keypoint ", k,
            " has a non-finite mean or covariance");
    Eigen::Matrix2d sigma = Eigen::Matrix2d::Identity();
    if (options.use_covariance) {
      const Eigen::Matrix2d c = 0.5 * (vote.covariance + vote.covariance.transpose());
      const double smallest = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(c, Eigen::EigenvaluesOnly).eigenvalues()(0);
      Require(smallest >= -1e-9 * std::max(1.0, c.trace()), "SolveUncertaintyPnp: the covariance of keypoint ", k,
              " is not positive semi-definite (smallest eigenvalue ", smallest, " px^2)");
      sigma = c + options.min_variance * Eigen::Matrix2d::Identity();
    }
    const Eigen::LLT<Eigen::Matrix2d> info(sigma.inverse());
    Require(info.info() == Eigen::Success, "SolveUncertaintyPnp: the covariance of keypoint ", k, " cannot be inverted");
    const Vec3d p = object_points[k].cast<double>();
    terms.push_back({p, vote.mean, info.matrixL().transpose(), intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy});
    cv_points.emplace_back(p.x(), p.y(), p.z());
    cv_pixels.emplace_back(vote.mean.x(), vote.mean.y());
  }
  Require(terms.size() >= 4, "SolveUncertaintyPnp: ", terms.size(), " of ", votes.size(),
          " keypoints have a valid vote; PnP needs at least 4");

  // Start: OpenCV's solvePnP on the vote means (no distortion: images are rectified).
  const cv::Mat K = (cv::Mat_<double>(3, 3) << intrinsics.fx, 0, intrinsics.cx, 0, intrinsics.fy, intrinsics.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  const int flag = options.start == "epnp" ? cv::SOLVEPNP_EPNP : cv::SOLVEPNP_SQPNP;
  bool found = false;
  try {
    found = cv::solvePnP(cv_points, cv_pixels, K, cv::noArray(), rvec, tvec, false, flag);
  } catch (const cv::Exception& e) {
    Fail("SolveUncertaintyPnp: OpenCV solvePnP failed on ", terms.size(), " keypoints: ", e.what());
  }
  Require(found, "SolveUncertaintyPnp: OpenCV solvePnP (", options.start, ") found no pose for ", terms.size(), " keypoints");
  double angle_axis[3] = {rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2)};
  double translation[3] = {tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)};
  Require(std::isfinite(angle_axis[0] + angle_axis[1] + angle_axis[2] + translation[0] + translation[1] + translation[2]),
          "SolveUncertaintyPnp: OpenCV solvePnP returned a non-finite pose");

  // Eq. 4 by Levenberg-Marquardt.
  ceres::Problem problem;
  for (const MahalanobisReprojection& term : terms)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<MahalanobisReprojection, 2, 3, 3>(new MahalanobisReprojection(term)),
                             nullptr, angle_axis, translation);
  PnpResult result;
  result.keypoints = static_cast<int>(terms.size());
  ceres::Problem::EvaluateOptions evaluate;
  if (!problem.Evaluate(evaluate, &result.start_cost, nullptr, nullptr, nullptr))
    result.start_cost = std::numeric_limits<double>::infinity();  // a keypoint behind the camera at the start
  result.final_cost = result.start_cost;
  if (options.max_iterations > 0) {
    ceres::Solver::Options solver;
    solver.linear_solver_type = ceres::DENSE_QR;
    solver.minimizer_type = ceres::TRUST_REGION;
    solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    solver.max_num_iterations = options.max_iterations;
    solver.num_threads = 1;
    solver.logging_type = ceres::SILENT;
    solver.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    result.iterations = static_cast<int>(summary.iterations.size()) - 1;
    if (std::isfinite(summary.final_cost)) result.final_cost = summary.final_cost;
  }
  const Vec3d w(angle_axis[0], angle_axis[1], angle_axis[2]);
  const double angle = w.norm();
  const Mat3d R = angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Mat3d::Identity();
  result.camera_from_object.linear() = R;
  result.camera_from_object.translation() = Vec3d(translation[0], translation[1], translation[2]);
  return result;
}

}  // namespace pickpose
