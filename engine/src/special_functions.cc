#include "notereach/engine/special_functions.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace notereach::engine {

double LogSumExp(std::span<const double> v) {
  double m = -std::numeric_limits<double>::infinity();
  for (double x : v) m = std::max(m, x);
  if (!std::isfinite(m)) return m;
  double s = 0;
  for (double x : v) s += std::exp(x - m);
  return m + std::log(s);
}

double RegularizedGammaP(double a, double x) {
  if (!(a > 0) || !(x >= 0) || !std::isfinite(a) || std::isnan(x)) {
    std::ostringstream msg;
    msg << "RegularizedGammaP needs a > 0 and x >= 0, got a=" << a << " x=" << x;
    throw std::invalid_argument(msg.str());
  }
  if (x == 0) return 0;
  if (std::isinf(x)) return 1;
  const double log_prefix = a * std::log(x) - x - std::lgamma(a);
  constexpr int kMaxIter = 10000;
  constexpr double kEps = 1e-16;
  if (x < a + 1) {
    // Series: P = e^{−x} x^a / Γ(a+1) Σ x^n / ((a+1)…(a+n)).
    double term = 1.0 / a, sum = term, ap = a;
    for (int n = 0; n < kMaxIter; ++n) {
      ap += 1;
      term *= x / ap;
      sum += term;
      if (std::fabs(term) < std::fabs(sum) * kEps) break;
    }
    return std::clamp(sum * std::exp(log_prefix), 0.0, 1.0);
  }
  // Continued fraction for Q = 1 − P (modified Lentz).
  constexpr double kTiny = 1e-300;
  double b = x + 1 - a, c = 1 / kTiny, d = 1 / b, h = d;
  for (int i = 1; i < kMaxIter; ++i) {
    const double an = -i * (i - a);
    b += 2;
    d = an * d + b;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = b + an / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1 / d;
    const double delta = d * c;
    h *= delta;
    if (std::fabs(delta - 1) < kEps) break;
  }
  return std::clamp(1.0 - std::exp(log_prefix) * h, 0.0, 1.0);
}

double ChiSquareCdf(double x, double dof) {
  if (x <= 0) return 0;
  return RegularizedGammaP(0.5 * dof, 0.5 * x);
}

double ChiSquareQuantile(double p, double dof) {
  if (!(p > 0 && p < 1) || !(dof > 0) || !std::isfinite(dof)) {
    std::ostringstream msg;
    msg << "ChiSquareQuantile needs 0 < p < 1 and dof > 0, got p=" << p << " dof=" << dof;
    throw std::invalid_argument(msg.str());
  }
  // Bracket, then bisect on the CDF (monotone), finishing with a few Newton steps.
  double lo = 0, hi = std::max(1.0, dof);
  while (ChiSquareCdf(hi, dof) < p) {
    lo = hi;
    hi *= 2;
  }
  for (int i = 0; i < 200 && (hi - lo) > 1e-13 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (ChiSquareCdf(mid, dof) < p ? lo : hi) = mid;
  }
  double x = 0.5 * (lo + hi);
  const double k = 0.5 * dof;
  for (int i = 0; i < 3; ++i) {
    const double log_pdf = (k - 1) * std::log(x) - 0.5 * x - k * std::log(2.0) - std::lgamma(k);
    const double pdf = std::exp(log_pdf);
    if (!(pdf > 0)) break;
    const double next = x - (ChiSquareCdf(x, dof) - p) / pdf;
    if (!(next > lo && next < hi)) break;
    x = next;
  }
  return x;
}

double NormalCdf(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

}  // namespace notereach::engine
