// pickpose/core/logistic.h: logistic regression (Platt scaling with several inputs) and the
// reliability of predicted probabilities. Every detector's score is calibrated with it to
// P(pose correct, ADD(-S) < 0.1 d) (CONVENTIONS.md): PPF and CPPF (ppf/calibration.h) and the
// keypoint network (keypoints/detector.h).
#pragma once

#include <string>
#include <vector>

namespace pickpose {

// sigmoid(w . x) for a row of any length (w and x of equal size; not checked: hot path).
double LogisticProbability(const std::vector<double>& w, const double* x);
// LogisticProbability of every row (rows of w's size).
std::vector<double> LogisticProbabilities(const std::vector<std::vector<double>>& rows, const std::vector<double>& w);

struct LogisticFitOptions {
  double l2 = 1e-3;       // ridge penalty on the coefficients (not the intercept), per sample
  int max_iterations = 50;
  double tolerance = 1e-9;  // stop when the Newton step's largest element is below this
  template <class V> void Visit(V& v) {
    v("l2", l2, "1", "ridge penalty per sample on the non-intercept coefficients");
    v("max_iterations", max_iterations, "count", "Newton (IRLS) iterations at most");
    v("tolerance", tolerance, "1", "stop when every coefficient moves less than this");
  }
  std::string Check() const;
};

// Logistic regression by Newton's method (iteratively reweighted least squares) with a small
// ridge term, so that separable data still gives finite coefficients. rows[i] are the features
// (first entry 1), labels[i] 0 or 1. Throws Error for empty, ragged or non-finite input.
std::vector<double> FitLogistic(const std::vector<std::vector<double>>& rows, const std::vector<int>& labels,
                                const LogisticFitOptions& options = {});

// Reliability diagram: predictions binned into `bins` equal-width bins of [0, 1]; per bin the
// count, mean predicted probability and observed frequency of correct poses.
struct ReliabilityBin {
  double lower = 0, upper = 0;
  int count = 0;
  double mean_predicted = 0, observed = 0;
};
std::vector<ReliabilityBin> Reliability(const std::vector<double>& predicted, const std::vector<int>& labels,
                                        int bins = 10);
// Expected calibration error: sum over bins of count / total * |observed - mean_predicted|.
double ExpectedCalibrationError(const std::vector<ReliabilityBin>& bins);

}  // namespace pickpose
