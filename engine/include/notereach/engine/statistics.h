#pragma once

#include <span>
#include <vector>

namespace notereach::engine {

/// Result of a two-sided Mann–Whitney U test of samples a and b.
struct MannWhitneyResult {
  double u_a = 0;       ///< U of sample a: number of pairs (aᵢ, bⱼ) with aᵢ > bⱼ, ties counting ½.
  double u_b = 0;       ///< n_a n_b − u_a.
  double z = 0;         ///< Normal-approximation statistic (tie- and continuity-corrected).
  double p_value = 1;   ///< Two-sided p-value.
  bool exact = false;   ///< True if p comes from the exact null distribution (no ties, small n).
};

/// Two-sided Mann–Whitney U test. Exact when there are no ties and n_a·n_b ≤ `exact_max_pairs`;
/// otherwise the normal approximation with tie correction and continuity correction.
/// Throws std::invalid_argument if a sample is empty or has non-finite values.
MannWhitneyResult MannWhitneyU(std::span<const double> a, std::span<const double> b,
                               int exact_max_pairs = 10000);

/// P(U ≤ u) under the null for samples of sizes m and n without ties (exact).
double MannWhitneyExactCdf(int m, int n, double u);

/// Quantile by linear interpolation between order statistics (Hyndman–Fan type 7, the default of
/// R and numpy). 0 ≤ q ≤ 1. Throws on an empty sample or q outside [0, 1].
double Quantile(std::span<const double> values, double q);
double Median(std::span<const double> values);

/// A robust standard deviation: 1.4826 × the median absolute deviation from the median (equal
/// to σ for a normal sample in the limit; unmoved by a minority of outliers). Where more than half
/// the values are equal (MAD 0) it is the sample standard deviation, and 0 for a constant
/// sample. Throws on an empty sample or non-finite values.
double RobustSpread(std::span<const double> values);

struct Summary {
  int n = 0;
  double mean = 0, stddev = 0, min = 0, q1 = 0, median = 0, q3 = 0, max = 0;
};
/// n, mean, sample standard deviation (n−1), min, quartiles, max.
Summary Summarize(std::span<const double> values);

/// Pearson correlation coefficient; NaN-free: throws if sizes differ, n < 2 or a series is constant.
double PearsonCorrelation(std::span<const double> a, std::span<const double> b);

/// Fixed-width histogram over [lo, hi] with `bins` bins; values outside are counted in
/// `below` / `above`, the right edge belongs to the last bin.
struct Histogram {
  double lo = 0, hi = 1;
  std::vector<int> counts;
  int below = 0, above = 0;
  std::vector<double> edges() const;
};
Histogram MakeHistogram(std::span<const double> values, double lo, double hi, int bins);

}  // namespace notereach::engine
