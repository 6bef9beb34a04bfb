#pragma once

#include <span>

namespace notereach::engine {

/// log Σᵢ exp(vᵢ), stable; −∞ for an empty span or when every vᵢ is −∞.
double LogSumExp(std::span<const double> v);

/// Regularised lower incomplete gamma P(a, x) = γ(a, x)/Γ(a), for a > 0, x ≥ 0.
/// Throws std::invalid_argument outside that domain.
double RegularizedGammaP(double a, double x);

/// CDF of the χ² distribution with `dof` degrees of freedom at x.
double ChiSquareCdf(double x, double dof);

/// Quantile of χ²(dof): the x with ChiSquareCdf(x, dof) = p, for 0 < p < 1, dof > 0.
/// Relative accuracy ≈ 1e-12. Throws std::invalid_argument outside that domain.
double ChiSquareQuantile(double p, double dof);

/// Standard normal CDF Φ(z).
double NormalCdf(double z);

}  // namespace notereach::engine
