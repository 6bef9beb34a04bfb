#include "notereach/engine/statistics.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "notereach/engine/special_functions.h"
#include "internal.h"

namespace notereach::engine {
namespace {

using internal::Fail;

void CheckSample(std::span<const double> v, const char* what) {
  if (v.empty()) Fail(std::string(what) + ": empty sample");
  for (double x : v) {
    if (!std::isfinite(x)) Fail(std::string(what) + ": non-finite value in sample");
  }
}

// Coefficients of the Gaussian binomial [m+n choose m]_q: c[u] = number of arrangements with U = u.
std::vector<double> ExactUCounts(int m, int n) {
  const int max_u = m * n;
  std::vector<double> c(static_cast<std::size_t>(max_u) + 1, 0.0);
  c[0] = 1;
  int degree = 0;
  for (int i = 1; i <= m; ++i) {
    // Multiply by (1 − q^{n+i}).
    const int shift = n + i;
    degree += shift;
    for (int u = std::min(degree, max_u); u >= shift; --u) c[static_cast<std::size_t>(u)] -= c[static_cast<std::size_t>(u - shift)];
    // Divide by (1 − q^i): c[u] += c[u − i] ascending.
    degree -= i;
    for (int u = i; u <= max_u; ++u) c[static_cast<std::size_t>(u)] += c[static_cast<std::size_t>(u - i)];
  }
  return c;
}

}  // namespace

double MannWhitneyExactCdf(int m, int n, double u) {
  if (m <= 0 || n <= 0) Fail("MannWhitneyExactCdf: sample sizes must be positive");
  if (u < 0) return 0;
  const std::vector<double> c = ExactUCounts(m, n);
  const double total = std::accumulate(c.begin(), c.end(), 0.0);
  double acc = 0;
  const int top = std::min(static_cast<int>(std::floor(u + 1e-9)), m * n);
  for (int i = 0; i <= top; ++i) acc += c[static_cast<std::size_t>(i)];
  return std::min(1.0, acc / total);
}

MannWhitneyResult MannWhitneyU(std::span<const double> a, std::span<const double> b,
                               int exact_max_pairs) {
  CheckSample(a, "MannWhitneyU");
  CheckSample(b, "MannWhitneyU");
  const std::size_t na = a.size(), nb = b.size(), n = na + nb;
  std::vector<std::pair<double, int>> all;
  all.reserve(n);
  for (double x : a) all.emplace_back(x, 0);
  for (double x : b) all.emplace_back(x, 1);
  std::sort(all.begin(), all.end(), [](const auto& l, const auto& r) { return l.first < r.first; });
  double rank_sum_a = 0, tie_term = 0;
  bool ties = false;
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i;
    while (j < n && all[j].first == all[i].first) ++j;
    const double t = static_cast<double>(j - i);
    const double mid_rank = 0.5 * static_cast<double>(i + 1 + j);  // ranks i+1..j
    for (std::size_t k = i; k < j; ++k) {
      if (all[k].second == 0) rank_sum_a += mid_rank;
    }
    if (t > 1) {
      ties = true;
      tie_term += t * t * t - t;
    }
    i = j;
  }
  const double dna = static_cast<double>(na), dnb = static_cast<double>(nb), dn = static_cast<double>(n);
  MannWhitneyResult r;
  r.u_a = rank_sum_a - dna * (dna + 1) / 2;
  r.u_b = dna * dnb - r.u_a;
  const double mean = dna * dnb / 2;
  const double var = dna * dnb / 12 * ((dn + 1) - tie_term / (dn * (dn - 1)));
  if (var > 0) {
    const double dev = std::max(0.0, std::fabs(r.u_a - mean) - 0.5);
    r.z = (r.u_a >= mean ? 1 : -1) * dev / std::sqrt(var);
  }
  if (!ties && dna * dnb <= exact_max_pairs) {
    r.exact = true;
    const double u_min = std::min(r.u_a, r.u_b);
    r.p_value = std::min(1.0, 2 * MannWhitneyExactCdf(static_cast<int>(na), static_cast<int>(nb), u_min));
  } else {
    r.p_value = var > 0 ? std::min(1.0, std::erfc(std::fabs(r.z) / std::sqrt(2.0))) : 1.0;
  }
  return r;
}

double Quantile(std::span<const double> values, double q) {
  CheckSample(values, "Quantile");
  if (!(q >= 0 && q <= 1)) Fail("Quantile: q must lie in [0, 1]");
  std::vector<double> v(values.begin(), values.end());
  std::sort(v.begin(), v.end());
  const double h = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (h - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

double Median(std::span<const double> values) { return Quantile(values, 0.5); }

double RobustSpread(std::span<const double> values) {
  CheckSample(values, "RobustSpread");
  const double median = Median(values);
  std::vector<double> deviations(values.size());
  std::transform(values.begin(), values.end(), deviations.begin(), [&](double x) { return std::abs(x - median); });
  const double kNormalMadToSd = 1.482602218505602;  // 1 / Φ⁻¹(3/4)
  const double mad = kNormalMadToSd * Median(deviations);
  if (mad > 0 || values.size() < 2) return mad;
  return Summarize(values).stddev;
}

Summary Summarize(std::span<const double> values) {
  CheckSample(values, "Summarize");
  Summary s;
  s.n = static_cast<int>(values.size());
  s.mean = std::accumulate(values.begin(), values.end(), 0.0) / s.n;
  double ss = 0;
  for (double x : values) ss += (x - s.mean) * (x - s.mean);
  s.stddev = s.n > 1 ? std::sqrt(ss / (s.n - 1)) : 0.0;
  s.min = *std::min_element(values.begin(), values.end());
  s.max = *std::max_element(values.begin(), values.end());
  s.q1 = Quantile(values, 0.25);
  s.median = Quantile(values, 0.5);
  s.q3 = Quantile(values, 0.75);
  return s;
}

double PearsonCorrelation(std::span<const double> a, std::span<const double> b) {
  CheckSample(a, "PearsonCorrelation");
  CheckSample(b, "PearsonCorrelation");
  if (a.size() != b.size() || a.size() < 2) Fail("PearsonCorrelation: need two series of equal length >= 2");
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(a.begin(), a.end(), 0.0) / n;
  const double mb = std::accumulate(b.begin(), b.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  if (!(saa > 0) || !(sbb > 0)) Fail("PearsonCorrelation: a series is constant");
  return sab / std::sqrt(saa * sbb);
}

std::vector<double> Histogram::edges() const {
  std::vector<double> e(counts.size() + 1);
  for (std::size_t i = 0; i < e.size(); ++i) {
    e[i] = lo + (hi - lo) * static_cast<double>(i) / static_cast<double>(counts.size());
  }
  return e;
}

Histogram MakeHistogram(std::span<const double> values, double lo, double hi, int bins) {
  if (!(bins > 0) || !(lo < hi) || !std::isfinite(lo) || !std::isfinite(hi)) {
    std::ostringstream msg;
    msg << "MakeHistogram: need bins > 0 and finite lo < hi, got bins=" << bins << " lo=" << lo
        << " hi=" << hi;
    Fail(msg.str());
  }
  Histogram h;
  h.lo = lo;
  h.hi = hi;
  h.counts.assign(static_cast<std::size_t>(bins), 0);
  for (double x : values) {
    if (!std::isfinite(x)) Fail("MakeHistogram: non-finite value");
    if (x < lo) {
      ++h.below;
    } else if (x > hi) {
      ++h.above;
    } else {
      auto i = static_cast<int>((x - lo) / (hi - lo) * bins);
      h.counts[static_cast<std::size_t>(std::min(i, bins - 1))]++;
    }
  }
  return h;
}

}  // namespace notereach::engine
