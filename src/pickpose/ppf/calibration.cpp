#include "pickpose/ppf/calibration.h"

#include "pickpose/core/error.h"
#include "pickpose/ppf/detector.h"

namespace pickpose {

std::array<double, kScoreFeatures> ScoreFeatures(const Detection& d) {
  return {1.0, d.score, d.fitness, d.outline, d.seen, d.vote_share, d.vote_density};
}

const char* ScoreFeatureName(int index) {
  static const char* const names[kScoreFeatures] = {"intercept", "score", "fitness", "outline", "seen", "vote_share", "vote_density"};
  Require(index >= 0 && index < kScoreFeatures, "score feature index ", index, " out of range");
  return names[index];
}

double CalibratedProbability(const Detection& detection, const std::vector<double>& coefficients) {
  Require(coefficients.size() == kScoreFeatures, "score calibration: expected ", kScoreFeatures,
          " coefficients (intercept, score, fitness, outline, seen, vote_share, vote_density), got ", coefficients.size());
  const auto f = ScoreFeatures(detection);
  return LogisticProbability(coefficients, f.data());
}

}  // namespace pickpose
