#include "notereach/engine/plateau_detector.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

namespace notereach::engine {
namespace {

// The definition, written out directly: first n ≥ min_samples whose last `patience` samples (all
// n ≥ 2) have |Derivative| ≤ threshold.
std::optional<int> PlateauByDefinition(const std::vector<double>& s, const PlateauOptions& o) {
  const std::vector<double> d = Derivative(s, o.window);
  for (int n = o.min_samples; n <= static_cast<int>(s.size()); ++n) {
    if (n - o.patience + 1 < 2) continue;
    bool flat = true;
    for (int k = n - o.patience + 1; k <= n; ++k)
      flat = flat && std::abs(d[static_cast<std::size_t>(k - 1)]) <= o.threshold;
    if (flat) return n;
  }
  return std::nullopt;
}

TEST(Derivative, LinearSeriesHasItsExactSlopeForEveryWindow) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-2, 2);
  for (int trial = 0; trial < 20; ++trial) {
    const double a = u(rng), b = u(rng) / 10;
    std::vector<double> s(73);
    for (std::size_t i = 0; i < s.size(); ++i) s[i] = a + b * static_cast<double>(i);
    for (int window : {2, 3, 7, 20, 100}) {
      const std::vector<double> d = Derivative(s, window);
      ASSERT_EQ(d.size(), s.size());
      EXPECT_EQ(d[0], 0);  // one point has no slope
      for (std::size_t i = 1; i < d.size(); ++i)
        EXPECT_NEAR(d[i], b, 1e-12) << "window " << window << " i " << i;
    }
  }
}

TEST(Derivative, IsCausalAndMatchesTheLeastSquaresSlopeOfItsWindow) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 1);
  std::vector<double> s(40);
  for (double& v : s) v = n(rng);
  const int w = 9;
  const std::vector<double> d = Derivative(s, w);
  for (std::size_t i = 1; i < s.size(); ++i) {
    const std::size_t first = i + 1 >= w ? i + 1 - w : 0;
    const std::span<const double> win(s.data() + first, i - first + 1);
    EXPECT_NEAR(d[i], LeastSquaresSlope(win), 1e-12);
    // Changing the future leaves the past untouched.
    std::vector<double> t = s;
    for (std::size_t k = i + 1; k < t.size(); ++k) t[k] += 5;
    EXPECT_EQ(Derivative(t, w)[i], d[i]);
  }
  // The slope's defining property: residuals of the fitted line are orthogonal to the abscissae.
  const std::vector<double> v = {0.3, 0.1, 0.7, 0.4, 0.9};
  const double b = LeastSquaresSlope(v);
  double mean = 0;
  for (double x : v) mean += x / 5;
  double dot = 0;
  for (int i = 0; i < 5; ++i)
    dot += (i - 2.0) * (v[static_cast<std::size_t>(i)] - mean - b * (i - 2.0));
  EXPECT_NEAR(dot, 0, 1e-12);
}

TEST(Derivative, RejectsBadInput) {
  const std::vector<double> s = {1, 2, 3};
  EXPECT_THROW(Derivative(s, 1), std::invalid_argument);
  const std::vector<double> bad = {1, std::numeric_limits<double>::quiet_NaN(), 3};
  EXPECT_THROW(Derivative(bad, 3), std::invalid_argument);
  EXPECT_THROW(LeastSquaresSlope(bad), std::invalid_argument);
  EXPECT_TRUE(Derivative(std::vector<double>{}, 5).empty());
  EXPECT_EQ(LeastSquaresSlope(std::vector<double>{4}), 0);
}

TEST(PlateauDetector, NoiseFreeConstantPlateausAtTheMinimum) {
  for (int min_samples : {1, 5, 25, 40, 100}) {
    const PlateauOptions o{
        .window = 10, .threshold = 0.001, .patience = 12, .min_samples = min_samples};
    const std::vector<double> s(150, 0.42);
    // Sample 1 has no slope, so `patience` flat samples end at patience + 1 at the earliest.
    EXPECT_EQ(DetectPlateau(s, o), std::max(min_samples, o.patience + 1)) << min_samples;
    EXPECT_EQ(DetectPlateau(s, o), PlateauByDefinition(s, o));
  }
  // With the defaults (min_samples 40 > patience) exactly at the minimum.
  EXPECT_EQ(DetectPlateau(std::vector<double>(200, 0.8)), PlateauOptions{}.min_samples);
}

TEST(PlateauDetector, StepPlateausWhenTheWindowHasClearedTheStepAndNotBefore) {
  // 0.2 for samples 1..30, then 0.8: the window-10 slope is non-zero for samples 31..39 (their
  // windows straddle the step) and zero from 40 on, so 10 flat samples end at 49.
  std::vector<double> s(120, 0.8);
  for (int i = 0; i < 30; ++i) s[static_cast<std::size_t>(i)] = 0.2;
  const PlateauOptions o{.window = 10, .threshold = 0.001, .patience = 10, .min_samples = 35};
  EXPECT_EQ(DetectPlateau(s, o), 49);
  EXPECT_EQ(PlateauByDefinition(s, o), 49);
  // Before the step the series is flat too: a minimum below the step finds that first plateau.
  EXPECT_EQ(
      DetectPlateau(
          s, PlateauOptions{.window = 10, .threshold = 0.001, .patience = 10, .min_samples = 20}),
      20);
}

TEST(PlateauDetector, SaturatingCurvePlateausOnlyOnceItsSlopeHasDiedDown) {
  // p(n) = 0.9 (1 − e^(−n/τ)): slope 0.9 e^(−n/τ)/τ drops below the threshold at n* = τ ln(0.9/(τ
  // θ)).
  const double tau = 30, theta = 0.002;
  std::vector<double> s(300);
  for (std::size_t i = 0; i < s.size(); ++i)
    s[i] = 0.9 * (1 - std::exp(-static_cast<double>(i + 1) / tau));
  const PlateauOptions o{.window = 20, .threshold = theta, .patience = 20, .min_samples = 40};
  const auto p = DetectPlateau(s, o);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p, PlateauByDefinition(s, o));
  const double n_star = tau * std::log(0.9 / (tau * theta));  // ≈ 81
  // Flat only once the (lagging) window slope is below θ, then `patience` more samples; the lag of
  // a trailing window is (window − 1)/2 at most.
  EXPECT_GE(*p, n_star + o.patience - 1);
  EXPECT_LE(*p, n_star + (o.window - 1) / 2.0 + o.patience + 1);
  // Where it reports a plateau, the true slope is indeed small.
  EXPECT_LT(0.9 * std::exp(-*p / tau) / tau, theta);
}

TEST(PlateauDetector, RisingSeriesNeverPlateausAndNoisyFlatOneDoes) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0, 0.01);
  std::vector<double> rising(300), flat(300);
  for (std::size_t i = 0; i < rising.size(); ++i) {
    rising[i] = 0.003 * static_cast<double>(i) + noise(rng);
    flat[i] = 0.7 + noise(rng);
  }
  const PlateauOptions o;  // window 20: slope noise ≈ 0.01 · √(12 / (20 · 399)) ≈ 0.0004
  EXPECT_FALSE(DetectPlateau(rising, o).has_value());
  const auto p = DetectPlateau(flat, o);
  ASSERT_TRUE(p.has_value());
  EXPECT_LT(*p, 80);
  EXPECT_EQ(p, PlateauByDefinition(flat, o));
}

TEST(PlateauDetector, KeepsItsPlateauAndReportsProgressOnline) {
  PlateauDetector d(
      PlateauOptions{.window = 4, .threshold = 0.01, .patience = 3, .min_samples = 3});
  EXPECT_FALSE(d.Add(0.5));
  EXPECT_EQ(d.progress(), 0);
  EXPECT_FALSE(d.Add(0.5));
  EXPECT_FALSE(d.Add(0.5));  // two flat samples so far (sample 1 never is)
  EXPECT_TRUE(d.Add(0.5));
  EXPECT_EQ(d.plateau_sample(), 4);
  EXPECT_TRUE(d.Add(0.9));  // a later jump does not undo it
  EXPECT_EQ(d.plateau_sample(), 4);
  EXPECT_EQ(d.flat_run(), 0);
  EXPECT_NEAR(d.progress(), 0.12, 1e-12);  // slope of 0.5, 0.5, 0.5, 0.9
  EXPECT_EQ(d.num_samples(), 5);
  EXPECT_THROW(d.Add(std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_EQ(d.num_samples(), 5);
  // Online progress equals the batch Derivative.
  std::vector<double> s = {0.1, 0.3, 0.2, 0.6, 0.5, 0.9, 0.4};
  PlateauDetector e(PlateauOptions{.window = 3, .threshold = 0, .patience = 1, .min_samples = 1});
  const std::vector<double> ds = Derivative(s, 3);
  for (std::size_t i = 0; i < s.size(); ++i) {
    e.Add(s[i]);
    EXPECT_NEAR(e.progress(), ds[i], 1e-12);
  }
}

TEST(PlateauDetector, RejectsBadOptions) {
  EXPECT_THROW(PlateauDetector(PlateauOptions{.window = 1}), std::invalid_argument);
  EXPECT_THROW(PlateauDetector(PlateauOptions{.threshold = -1}), std::invalid_argument);
  EXPECT_THROW(PlateauDetector(PlateauOptions{.threshold = std::nan("")}), std::invalid_argument);
  EXPECT_THROW(PlateauDetector(PlateauOptions{.patience = 0}), std::invalid_argument);
  EXPECT_THROW(PlateauDetector(PlateauOptions{.min_samples = 0}), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::engine
