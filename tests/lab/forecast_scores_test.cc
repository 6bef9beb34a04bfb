#include "notereach/lab/forecast_scores.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace notereach::lab {
namespace {

std::vector<ScoredForecast> RandomForecasts(std::uint64_t seed, int n, bool bin_centres) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<ScoredForecast> f;
  for (int i = 0; i < n; ++i) {
    double p = u(rng);
    if (bin_centres) p = (std::floor(p * 10) + 0.5) / 10;
    // Outcomes drawn at a distorted rate, so the forecasts are miscalibrated.
    f.push_back({p, u(rng) < p * p});
  }
  return f;
}

TEST(ForecastScores, TheConstantAtTheObservedRateScoresTheBaseline) {
  std::vector<ScoredForecast> f = RandomForecasts(5, 400, false);
  double rate = 0;
  for (const ScoredForecast& x : f) rate += x.outcome;
  rate /= static_cast<double>(f.size());
  for (ScoredForecast& x : f) x.p = rate;
  const ForecastScores s = ScoreForecasts(f);
  EXPECT_NEAR(s.brier, s.brier_constant, 1e-12);
  EXPECT_NEAR(s.brier_constant, rate * (1 - rate), 1e-12);
  EXPECT_NEAR(s.ece, 0.0, 1e-12);  // one bin whose mean forecast is its observed rate
}

// Murphy's decomposition: when the forecasts are constant within each bin, Brier = reliability −
// resolution + uncertainty, and the ECE is the same bins' weighted absolute gap.
TEST(ForecastScores, BrierEqualsMurphysDecompositionAndEceItsWeightedGap) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const std::vector<ScoredForecast> f = RandomForecasts(seed, 1000, true);
    const ForecastScores s = ScoreForecasts(f, 10);
    double reliability = 0, resolution = 0, ece = 0;
    int total = 0;
    for (const ReliabilityBin& b : s.reliability) total += b.forecasts;
    ASSERT_EQ(total, 1000);
    for (const ReliabilityBin& b : s.reliability) {
      if (b.forecasts == 0) continue;
      const double w = static_cast<double>(b.forecasts) / total;
      reliability += w * (b.mean_forecast - b.observed) * (b.mean_forecast - b.observed);
      resolution += w * (b.observed - s.observed_rate) * (b.observed - s.observed_rate);
      ece += w * std::abs(b.mean_forecast - b.observed);
    }
    EXPECT_NEAR(s.brier, reliability - resolution + s.brier_constant, 1e-12);
    EXPECT_NEAR(s.ece, ece, 1e-12);
    EXPECT_GT(s.ece, 0.1);  // outcomes at rate p² are far from p
  }
}

TEST(ForecastScores, BinsFollowTheForecastsAndOneBelongsToTheLastBin) {
  const ForecastScores s = ScoreForecasts({{0.0, false}, {0.05, true}, {0.95, true}, {1.0, true}, {0.5, false}}, 10);
  EXPECT_EQ(s.reliability.front().forecasts, 2);
  EXPECT_NEAR(s.reliability.front().mean_forecast, 0.025, 1e-12);
  EXPECT_NEAR(s.reliability.front().observed, 0.5, 1e-12);
  EXPECT_EQ(s.reliability.back().forecasts, 2);
  EXPECT_EQ(s.reliability[5].forecasts, 1);
  EXPECT_NEAR(s.brier, (0.0 + 0.95 * 0.95 + 0.05 * 0.05 + 0.0 + 0.25) / 5, 1e-12);
  // |0.025 − 0.5|·2/5 + |0.975 − 1|·2/5 + |0.5 − 0|·1/5
  EXPECT_NEAR(s.ece, 0.475 * 0.4 + 0.025 * 0.4 + 0.5 * 0.2, 1e-12);
}

TEST(ForecastScores, NothingToScoreGivesZeros) {
  const ForecastScores s = ScoreForecasts({}, 5);
  EXPECT_EQ(s.forecasts, 0);
  EXPECT_EQ(s.brier, 0);
  EXPECT_EQ(s.ece, 0);
  EXPECT_EQ(s.reliability.size(), 5u);
}

TEST(ForecastScores, BadInputIsRefused) {
  EXPECT_THROW(ScoreForecasts({{0.5, true}}, 0), std::invalid_argument);
  EXPECT_THROW(ScoreForecasts({{1.5, true}}), std::invalid_argument);
  EXPECT_THROW(ScoreForecasts({{-0.1, true}}), std::invalid_argument);
  EXPECT_THROW(ScoreForecasts({{std::numeric_limits<double>::quiet_NaN(), true}}), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::lab
