// pickpose/ppf/calibration.h: an honest detection score, the probability that a pose is correct.
//
// The verification score alone is no probability: on real clutter a wrong pose mostly hidden
// behind measured surfaces is scored on the few points the camera could see and reaches 0.9,
// while the true pose of a partly occluded object scores 0.7-0.8 (docs/ppf.md, "calibrated
// score"). The evidence that separates them is spread over several numbers of a Detection: the
// explained fraction of all visible model points (fitness), the fraction the camera could see
// at all (seen), the outline contradiction and the pose cluster's share of the frame's votes.
// A logistic model over those features (Platt 1999 scaling, with several inputs) maps them to
// P(ADD(-S) < 0.1 d), fitted on simulated clutter scenes by `pickpose calibrate ppf`; the
// default coefficients (PpfOptions::calibration) are that command's output, recorded in
// docs/ppf.md. One threshold on the probability then serves every model and cell.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace pickpose {

struct Detection;

// Features of a detection, in this order: 1 (intercept), score, fitness, outline, seen,
// vote_share, vote_density. All in [-1, 1] or [0, 2], so that the coefficients compare.
constexpr int kScoreFeatures = 7;
std::array<double, kScoreFeatures> ScoreFeatures(const Detection& detection);
const char* ScoreFeatureName(int index);

// sigmoid(w . features); `coefficients` must have kScoreFeatures entries.
double CalibratedProbability(const Detection& detection, const std::vector<double>& coefficients);
// sigmoid(w . x) for a row of any length (w and x of equal size; not checked: hot path).
double LogisticProbability(const std::vector<double>& w, const double* x);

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
