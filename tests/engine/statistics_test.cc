#include "notereach/engine/statistics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

namespace notereach::engine {
namespace {

TEST(MannWhitney, CompleteSeparationHasClosedForm) {
  // All of a below all of b: U_a = 0, exact two-sided p = 2 / C(10, 5) = 2/252.
  const std::vector<double> a = {1, 2, 3, 4, 5}, b = {6, 7, 8, 9, 10};
  const MannWhitneyResult r = MannWhitneyU(a, b);
  EXPECT_TRUE(r.exact);
  EXPECT_DOUBLE_EQ(r.u_a, 0);
  EXPECT_DOUBLE_EQ(r.u_b, 25);
  EXPECT_NEAR(r.p_value, 2.0 / 252.0, 1e-15);
}

TEST(MannWhitney, ExactCdfMatchesBruteForceEnumeration) {
  // Enumerate every assignment of ranks 1..m+n to sample a and count U.
  for (auto [m, n] : std::vector<std::pair<int, int>>{{3, 4}, {5, 5}, {2, 7}, {6, 4}}) {
    std::vector<int> pick(static_cast<std::size_t>(m + n), 0);
    std::fill(pick.begin(), pick.begin() + m, 1);
    std::sort(pick.begin(), pick.end());
    std::vector<int> counts(static_cast<std::size_t>(m * n + 1), 0);
    int total = 0;
    do {
      int u = 0;  // pairs (a_i > b_j)
      for (int i = 0; i < m + n; ++i)
        for (int j = 0; j < i; ++j) u += pick[static_cast<std::size_t>(i)] && !pick[static_cast<std::size_t>(j)];
      counts[static_cast<std::size_t>(u)]++;
      ++total;
    } while (std::next_permutation(pick.begin(), pick.end()));
    int acc = 0;
    for (int u = 0; u <= m * n; ++u) {
      acc += counts[static_cast<std::size_t>(u)];
      EXPECT_NEAR(MannWhitneyExactCdf(m, n, u), double(acc) / total, 1e-12) << m << "," << n << " u=" << u;
    }
  }
}

TEST(MannWhitney, MatchesTabulatedCriticalValues) {
  // Two-sided α = 0.05 critical values of U (standard tables): reject iff U ≤ U_crit.
  struct Row { int n, crit; };
  for (const Row& row : {Row{5, 2}, Row{8, 13}, Row{10, 23}, Row{15, 64}, Row{20, 127}}) {
    EXPECT_LE(2 * MannWhitneyExactCdf(row.n, row.n, row.crit), 0.05) << "n=" << row.n;
    EXPECT_GT(2 * MannWhitneyExactCdf(row.n, row.n, row.crit + 1), 0.05) << "n=" << row.n;
  }
}

TEST(MannWhitney, NormalApproximationAgreesWithExactForLargeSamples) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01(0, 1);
  std::vector<double> a(40), b(45);
  for (double& x : a) x = n01(rng);
  for (double& x : b) x = n01(rng) + 0.5;
  const MannWhitneyResult exact = MannWhitneyU(a, b, 100000);
  const MannWhitneyResult approx = MannWhitneyU(a, b, 0);
  EXPECT_TRUE(exact.exact);
  EXPECT_FALSE(approx.exact);
  EXPECT_NEAR(approx.p_value, exact.p_value, 0.1 * exact.p_value + 1e-4);
}

TEST(MannWhitney, TiesUseMidranksAndCorrection) {
  // a = {1,2,2,3}, b = {2,3,4,4}: U_a by pair counting with ties as ½.
  const std::vector<double> a = {1, 2, 2, 3}, b = {2, 3, 4, 4};
  double u = 0;
  for (double x : a)
    for (double y : b) u += x > y ? 1 : x == y ? 0.5 : 0;
  const MannWhitneyResult r = MannWhitneyU(a, b);
  EXPECT_FALSE(r.exact);
  EXPECT_DOUBLE_EQ(r.u_a, u);
  EXPECT_GT(r.p_value, 0.05);
  EXPECT_LE(r.p_value, 1.0);
  // Identical samples: no evidence at all.
  EXPECT_NEAR(MannWhitneyU(a, a).p_value, 1.0, 1e-12);
}

TEST(MannWhitney, RejectsBadSamples) {
  const std::vector<double> empty, one = {1.0}, nan = {std::nan("")};
  EXPECT_THROW(MannWhitneyU(empty, one), std::invalid_argument);
  EXPECT_THROW(MannWhitneyU(one, nan), std::invalid_argument);
}

TEST(Quantile, Type7AsNumpy) {
  const std::vector<double> v = {7, 1, 3, 5};
  EXPECT_DOUBLE_EQ(Quantile(v, 0.0), 1);
  EXPECT_DOUBLE_EQ(Quantile(v, 1.0), 7);
  EXPECT_DOUBLE_EQ(Median(v), 4);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.25), 2.5);  // numpy.quantile([1,3,5,7], .25) = 2.5
  const Summary s = Summarize(v);
  EXPECT_DOUBLE_EQ(s.mean, 4);
  EXPECT_NEAR(s.stddev, std::sqrt(20.0 / 3), 1e-12);
  EXPECT_THROW(Quantile(v, 1.5), std::invalid_argument);
}

TEST(Histogram, CountsEveryValueOnce) {
  const std::vector<double> v = {-1, 0, 0.5, 0.99, 1, 2, 10};
  const Histogram h = MakeHistogram(v, 0, 2, 4);
  EXPECT_EQ(h.below, 1);
  EXPECT_EQ(h.above, 1);
  EXPECT_EQ(std::accumulate(h.counts.begin(), h.counts.end(), 0) + h.below + h.above, 7);
  EXPECT_EQ(h.counts[3], 1);  // right edge 2 in the last bin
  EXPECT_EQ(h.edges().size(), 5u);
  EXPECT_THROW(MakeHistogram(v, 1, 0, 3), std::invalid_argument);
}

TEST(RobustSpread, IsSigmaForNormalDataAndIgnoresAMinorityOfOutliers) {
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> normal(5.0, 3.0);
    std::vector<double> v(20000);
    for (double& x : v) x = normal(rng);
    EXPECT_NEAR(RobustSpread(v), 3.0, 0.06) << seed;
    for (std::size_t i = 0; i < v.size() / 10; ++i) v[i] = 1e6;  // 10 % far away
    EXPECT_NEAR(RobustSpread(v), 3.0 * 1.15, 0.6) << seed;        // the std would be ≈ 3e5
  }
}

TEST(RobustSpread, HandComputedAndDegenerateCases) {
  // median 3, |x − 3| = {2, 1, 0, 1, 97}, their median 1.
  EXPECT_DOUBLE_EQ(RobustSpread(std::vector<double>{1, 2, 3, 4, 100}), 1.482602218505602);
  // More than half equal: MAD 0, so the sample standard deviation (0.5 for {0, 0, 0, 1}).
  EXPECT_DOUBLE_EQ(RobustSpread(std::vector<double>{0, 0, 0, 1}), 0.5);
  EXPECT_EQ(RobustSpread(std::vector<double>{2, 2, 2}), 0);
  EXPECT_EQ(RobustSpread(std::vector<double>{7}), 0);
  EXPECT_THROW(RobustSpread(std::vector<double>{}), std::invalid_argument);
  EXPECT_THROW(RobustSpread(std::vector<double>{1, std::nan("")}), std::invalid_argument);
}

TEST(Pearson, PerfectAndNone) {
  const std::vector<double> a = {1, 2, 3, 4}, b = {2, 4, 6, 8}, c = {1, -1, -1, 1};
  EXPECT_NEAR(PearsonCorrelation(a, b), 1.0, 1e-15);
  EXPECT_NEAR(PearsonCorrelation(a, c), 0.0, 1e-15);
  EXPECT_THROW(PearsonCorrelation(a, std::vector<double>{1, 1, 1, 1}), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::engine
