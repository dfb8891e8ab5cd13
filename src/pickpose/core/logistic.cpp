#include "pickpose/core/logistic.h"

#include <algorithm>
#include <cmath>
#include <Eigen/Dense>

#include "pickpose/core/error.h"

namespace pickpose {

double LogisticProbability(const std::vector<double>& w, const double* x) {
  double z = 0;
  for (std::size_t i = 0; i < w.size(); ++i) z += w[i] * x[i];
  return 1.0 / (1.0 + std::exp(-z));
}

std::vector<double> LogisticProbabilities(const std::vector<std::vector<double>>& rows, const std::vector<double>& w) {
  std::vector<double> p;
  p.reserve(rows.size());
  for (const auto& r : rows) p.push_back(LogisticProbability(w, r.data()));
  return p;
}

std::string LogisticFitOptions::Check() const {
  if (!(l2 >= 0 && std::isfinite(l2))) return "l2 must be a finite number >= 0";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (!(tolerance > 0)) return "tolerance must be positive";
  return "";
}

std::vector<double> FitLogistic(const std::vector<std::vector<double>>& rows, const std::vector<int>& labels,
                                const LogisticFitOptions& options) {
  const std::string why = options.Check();
  Require(why.empty(), "logistic fit: ", why);
  Require(!rows.empty(), "logistic fit: no samples");
  Require(rows.size() == labels.size(), "logistic fit: ", rows.size(), " rows but ", labels.size(), " labels");
  const int n = static_cast<int>(rows.size()), k = static_cast<int>(rows[0].size());
  Require(k >= 1, "logistic fit: rows have no features");
  Eigen::MatrixXd x(n, k);
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) {
    Require(static_cast<int>(rows[i].size()) == k, "logistic fit: row ", i, " has ", rows[i].size(), " features, expected ", k);
    Require(labels[i] == 0 || labels[i] == 1, "logistic fit: label ", i, " is ", labels[i], ", expected 0 or 1");
    for (int j = 0; j < k; ++j) {
      Require(std::isfinite(rows[i][j]), "logistic fit: row ", i, " feature ", j, " is not finite");
      x(i, j) = rows[i][j];
    }
    y[i] = labels[i];
  }
  Eigen::VectorXd w = Eigen::VectorXd::Zero(k);
  Eigen::VectorXd ridge = Eigen::VectorXd::Constant(k, options.l2 * n);
  ridge[0] = 0;  // the intercept is not penalised
  for (int it = 0; it < options.max_iterations; ++it) {
    const Eigen::VectorXd z = x * w;
    Eigen::VectorXd p(n), s(n);
    for (int i = 0; i < n; ++i) {
      p[i] = 1.0 / (1.0 + std::exp(-z[i]));
      s[i] = std::max(p[i] * (1 - p[i]), 1e-12);
    }
    // Newton step on the penalised log-likelihood: (X^T S X + R) dw = X^T (y - p) - R w.
    Eigen::MatrixXd h = x.transpose() * s.asDiagonal() * x;
    h.diagonal() += ridge;
    const Eigen::VectorXd g = x.transpose() * (y - p) - ridge.cwiseProduct(w);
    const Eigen::VectorXd step = h.ldlt().solve(g);
    Require(step.allFinite(), "logistic fit: singular system (features constant or collinear)");
    w += step;
    if (step.cwiseAbs().maxCoeff() < options.tolerance) break;
  }
  return std::vector<double>(w.data(), w.data() + k);
}

std::vector<ReliabilityBin> Reliability(const std::vector<double>& predicted, const std::vector<int>& labels, int bins) {
  Require(bins >= 1, "reliability: bins must be >= 1");
  Require(predicted.size() == labels.size(), "reliability: ", predicted.size(), " predictions but ", labels.size(), " labels");
  std::vector<ReliabilityBin> out(bins);
  for (int b = 0; b < bins; ++b) {
    out[b].lower = static_cast<double>(b) / bins;
    out[b].upper = static_cast<double>(b + 1) / bins;
  }
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    Require(predicted[i] >= 0 && predicted[i] <= 1, "reliability: prediction ", i, " = ", predicted[i], " is not in [0, 1]");
    const int b = std::min(bins - 1, static_cast<int>(predicted[i] * bins));
    out[b].count += 1;
    out[b].mean_predicted += predicted[i];
    out[b].observed += labels[i] != 0;
  }
  for (ReliabilityBin& b : out)
    if (b.count > 0) {
      b.mean_predicted /= b.count;
      b.observed /= b.count;
    }
  return out;
}

double ExpectedCalibrationError(const std::vector<ReliabilityBin>& bins) {
  double total = 0, error = 0;
  for (const ReliabilityBin& b : bins) total += b.count;
  if (total == 0) return 0;
  for (const ReliabilityBin& b : bins) error += b.count / total * std::abs(b.observed - b.mean_predicted);
  return error;
}

}  // namespace pickpose
