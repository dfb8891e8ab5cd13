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

#include "pickpose/core/logistic.h"  // LogisticProbability, FitLogistic, Reliability, ExpectedCalibrationError

namespace pickpose {

struct Detection;

// Features of a detection, in this order: 1 (intercept), score, fitness, outline, seen,
// vote_share, vote_density. All in [-1, 1] or [0, 2], so that the coefficients compare.
constexpr int kScoreFeatures = 7;
std::array<double, kScoreFeatures> ScoreFeatures(const Detection& detection);
const char* ScoreFeatureName(int index);

// sigmoid(w . features); `coefficients` must have kScoreFeatures entries.
double CalibratedProbability(const Detection& detection, const std::vector<double>& coefficients);
}  // namespace pickpose
