#include "pickpose/core/logistic.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/io/test_util.h"  // EXPECT_ERROR_WITH (header only)

namespace pickpose {
namespace {

// Oracle: labels drawn from a known logistic model are fitted back to its coefficients.
TEST(Logistic, LogisticFitRecoversKnownCoefficients) {
  const std::vector<double> truth = {-1.0, 3.0, -2.0};
  Rng rng(7);
  std::vector<std::vector<double>> rows;
  std::vector<int> labels;
  for (int i = 0; i < 20000; ++i) {
    const double a = rng.Uniform(-1.0, 1.0), b = rng.Uniform(0.0, 1.0);
    const double p = 1 / (1 + std::exp(-(truth[0] + truth[1] * a + truth[2] * b)));
    rows.push_back({1.0, a, b});
    labels.push_back(rng.Uniform(0.0, 1.0) < p);
  }
  LogisticFitOptions options;
  options.l2 = 0;
  const std::vector<double> w = FitLogistic(rows, labels, options);
  ASSERT_EQ(w.size(), 3u);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(w[k], truth[k], 0.15) << "coefficient " << k;
  // Its predictions are calibrated on fresh samples from the same model.
  std::vector<double> predicted;
  std::vector<int> fresh;
  for (int i = 0; i < 20000; ++i) {
    const double a = rng.Uniform(-1.0, 1.0), b = rng.Uniform(0.0, 1.0);
    const double p = 1 / (1 + std::exp(-(truth[0] + truth[1] * a + truth[2] * b)));
    predicted.push_back(1 / (1 + std::exp(-(w[0] + w[1] * a + w[2] * b))));
    fresh.push_back(rng.Uniform(0.0, 1.0) < p);
  }
  EXPECT_LT(ExpectedCalibrationError(Reliability(predicted, fresh)), 0.02);
}

TEST(Logistic, SeparableDataStaysFiniteWithTheRidge) {
  std::vector<std::vector<double>> rows;
  std::vector<int> labels;
  for (int i = 0; i < 100; ++i) {
    rows.push_back({1.0, i < 50 ? -1.0 - i * 0.01 : 1.0 + i * 0.01});
    labels.push_back(i >= 50);
  }
  const std::vector<double> w = FitLogistic(rows, labels);
  EXPECT_TRUE(std::isfinite(w[0]) && std::isfinite(w[1]));
  EXPECT_GT(w[1], 1.0);
}

TEST(Logistic, ReliabilityBinsCountAndAverage) {
  const auto bins = Reliability({0.05, 0.15, 0.12, 0.95, 1.0}, {0, 1, 0, 1, 1}, 10);
  ASSERT_EQ(bins.size(), 10u);
  EXPECT_EQ(bins[0].count, 1);
  EXPECT_EQ(bins[1].count, 2);
  EXPECT_NEAR(bins[1].mean_predicted, 0.135, 1e-12);
  EXPECT_NEAR(bins[1].observed, 0.5, 1e-12);
  EXPECT_EQ(bins[9].count, 2);  // 1.0 falls in the last bin
  EXPECT_NEAR(ExpectedCalibrationError(bins), (1 * 0.05 + 2 * std::abs(0.5 - 0.135) + 2 * 0.025) / 5, 1e-12);
}

TEST(Logistic, ProbabilitiesAreTheSigmoidOfEachRow) {
  const std::vector<double> w = {-1.0, 2.0};
  const std::vector<double> p = LogisticProbabilities({{1.0, 0.0}, {1.0, 0.5}, {1.0, 3.0}}, w);
  ASSERT_EQ(p.size(), 3u);
  EXPECT_NEAR(p[0], 1 / (1 + std::exp(1.0)), 1e-15);
  EXPECT_NEAR(p[1], 0.5, 1e-15);
  EXPECT_NEAR(p[2], 1 / (1 + std::exp(-5.0)), 1e-15);
}

TEST(Logistic, BadInputIsRefusedWithTheReason) {
  EXPECT_ERROR_WITH(FitLogistic({}, {}), "no samples");
  EXPECT_ERROR_WITH(FitLogistic({{1.0, 2.0}, {1.0}}, {0, 1}), "row 1 has 1 features");
  EXPECT_ERROR_WITH(FitLogistic({{1.0, NAN}}, {1}), "not finite");
  EXPECT_ERROR_WITH(FitLogistic({{1.0, 0.5}}, {2}), "expected 0 or 1");
  EXPECT_ERROR_WITH(Reliability({1.5}, {1}), "not in [0, 1]");
}

}  // namespace
}  // namespace pickpose
