#include "notereach/engine/special_functions.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace notereach::engine {
namespace {

TEST(ChiSquare, QuantileOfTwoDofIsClosedForm) {
  // χ²(2) is exponential with mean 2: F(x) = 1 − e^{−x/2}.
  for (double p : {0.01, 0.1, 0.5, 0.9, 0.95, 0.999}) {
    EXPECT_NEAR(ChiSquareQuantile(p, 2), -2 * std::log(1 - p), 1e-10 * (1 - 2 * std::log(1 - p)));
  }
}

TEST(ChiSquare, QuantileMatchesTabulatedValues) {
  // Standard tables (Abramowitz & Stegun 26.8; NIST handbook).
  EXPECT_NEAR(ChiSquareQuantile(0.95, 1), 3.841458820694124, 1e-9);
  EXPECT_NEAR(ChiSquareQuantile(0.95, 10), 18.307038053275146, 1e-9);
  EXPECT_NEAR(ChiSquareQuantile(0.99, 5), 15.086272469388989, 1e-9);
  EXPECT_NEAR(ChiSquareQuantile(0.05, 30), 18.492660981953467, 1e-8);
}

TEST(ChiSquare, QuantileInvertsCdf) {
  for (double dof : {1.0, 2.0, 3.0, 5.0, 41.0, 100.0}) {
    for (double p : {1e-6, 0.01, 0.3, 0.5, 0.9, 0.99, 1 - 1e-9}) {
      const double x = ChiSquareQuantile(p, dof);
      EXPECT_NEAR(ChiSquareCdf(x, dof), p, 1e-11) << "dof=" << dof << " p=" << p;
    }
  }
}

TEST(ChiSquare, CdfOfEvenDofIsPoissonTail) {
  // For dof = 2k: F(x) = 1 − e^{−x/2} Σ_{i<k} (x/2)^i / i!.
  for (int k : {1, 3, 7, 20}) {
    for (double x : {0.5, 3.0, 10.0, 40.0}) {
      double term = 1, sum = 0;
      for (int i = 0; i < k; ++i) {
        if (i > 0) term *= (x / 2) / i;
        sum += term;
      }
      EXPECT_NEAR(ChiSquareCdf(x, 2 * k), 1 - std::exp(-x / 2) * sum, 1e-12);
    }
  }
}

TEST(ChiSquare, BadArgumentsThrow) {
  EXPECT_THROW(ChiSquareQuantile(0, 2), std::invalid_argument);
  EXPECT_THROW(ChiSquareQuantile(1, 2), std::invalid_argument);
  EXPECT_THROW(ChiSquareQuantile(0.5, -1), std::invalid_argument);
  EXPECT_THROW(ChiSquareQuantile(std::nan(""), 3), std::invalid_argument);
  EXPECT_THROW(RegularizedGammaP(-1, 1), std::invalid_argument);
}

TEST(LogSumExp, StableAndExact) {
  const std::vector<double> v = {-1000, -1000};
  EXPECT_NEAR(LogSumExp(v), -1000 + std::log(2.0), 1e-12);
  const std::vector<double> w = {std::log(0.25), std::log(0.75)};
  EXPECT_NEAR(LogSumExp(w), 0.0, 1e-15);
  const std::vector<double> none = {-std::numeric_limits<double>::infinity()};
  EXPECT_EQ(LogSumExp(none), -std::numeric_limits<double>::infinity());
}

TEST(NormalCdf, KnownValues) {
  EXPECT_NEAR(NormalCdf(0), 0.5, 1e-15);
  EXPECT_NEAR(NormalCdf(1.959963984540054), 0.975, 1e-12);
}

}  // namespace
}  // namespace notereach::engine
