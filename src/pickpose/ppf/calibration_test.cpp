#include "pickpose/ppf/calibration.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/io/test_util.h"
#include "pickpose/ppf/detector.h"

namespace pickpose {
namespace {

TEST(Calibration, BadInputIsRefusedWithTheReason) {
  Detection d;
  EXPECT_ERROR_WITH(CalibratedProbability(d, {1.0, 2.0}), "expected 7 coefficients");
  PpfOptions o;
  o.calibration = {1, 2, 3};
  EXPECT_NE(o.Check().find("calibration must be empty or 7"), std::string::npos);
}

TEST(Calibration, ProbabilityIsTheSigmoidOfTheFeatures) {
  Detection d;
  d.score = 0.8;
  d.fitness = 0.7;
  d.outline = 0.1;
  d.seen = 0.9;
  d.vote_share = 0.5;
  d.vote_density = 0.25;
  const std::vector<double> w = {-2, 1, 2, -1, 0.5, 3, 4};
  const double z = -2 + 0.8 + 1.4 - 0.1 + 0.45 + 1.5 + 1.0;
  EXPECT_NEAR(CalibratedProbability(d, w), 1 / (1 + std::exp(-z)), 1e-12);
  // More fitness or votes never lowers the probability when their coefficients are positive.
  Detection more = d;
  more.fitness = 0.9;
  EXPECT_GT(CalibratedProbability(more, w), CalibratedProbability(d, w));
}

}  // namespace
}  // namespace pickpose
