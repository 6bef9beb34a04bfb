#include "notereach/engine/plateau_detector.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include "internal.h"

namespace notereach::engine {
namespace {

using internal::Fail;

void CheckFinite(double v, const char* what) {
  if (!std::isfinite(v)) {
    std::ostringstream msg;
    msg << what << ": non-finite value " << v;
    Fail(msg.str());
  }
}

void CheckWindow(int window, const char* what) {
  if (window < 2) Fail(std::string(what) + ": window must be >= 2, got " + std::to_string(window));
}

// Least-squares slope of values at abscissae 0..n−1, with the abscissae centred so that the sums
// stay small: Σ (i − ī) vᵢ / Σ (i − ī)² (Σ (i − ī) v̄ = 0).
template <typename Get>
double CentredSlope(int n, const Get& get) {
  if (n < 2) return 0;
  const double mean_i = 0.5 * (n - 1);
  double sxy = 0;
  for (int i = 0; i < n; ++i) sxy += (i - mean_i) * get(i);
  const double nn = static_cast<double>(n);
  const double sxx = nn * (nn * nn - 1) / 12;  // Σ (i − ī)² for i = 0..n−1
  return sxy / sxx;
}

}  // namespace

double LeastSquaresSlope(std::span<const double> values) {
  for (double v : values) CheckFinite(v, "LeastSquaresSlope");
  return CentredSlope(static_cast<int>(values.size()),
                      [&](int i) { return values[static_cast<std::size_t>(i)]; });
}

std::vector<double> Derivative(std::span<const double> series, int window) {
  CheckWindow(window, "Derivative");
  for (double v : series) CheckFinite(v, "Derivative");
  std::vector<double> out(series.size(), 0.0);
  for (std::size_t i = 1; i < series.size(); ++i) {
    const std::size_t first =
        i + 1 >= static_cast<std::size_t>(window) ? i + 1 - static_cast<std::size_t>(window) : 0;
    out[i] = CentredSlope(static_cast<int>(i - first + 1),
                          [&](int k) { return series[first + static_cast<std::size_t>(k)]; });
  }
  return out;
}

void Validate(const PlateauOptions& o) {
  CheckWindow(o.window, "PlateauOptions");
  if (!std::isfinite(o.threshold) || o.threshold < 0) {
    std::ostringstream msg;
    msg << "PlateauOptions: threshold must be finite and >= 0, got " << o.threshold;
    Fail(msg.str());
  }
  if (o.patience < 1)
    Fail("PlateauOptions: patience must be >= 1, got " + std::to_string(o.patience));
  if (o.min_samples < 1)
    Fail("PlateauOptions: min_samples must be >= 1, got " + std::to_string(o.min_samples));
}

PlateauDetector::PlateauDetector(PlateauOptions options) : options_(options) {
  Validate(options_);
  ring_.assign(static_cast<std::size_t>(options_.window), 0.0);
}

bool PlateauDetector::Add(double value) {
  CheckFinite(value, "PlateauDetector::Add");
  const int w = options_.window;
  ring_[static_cast<std::size_t>(count_ % w)] = value;
  ++count_;
  const int n = std::min(count_, w);
  const int oldest = count_ <= w ? 0 : count_ % w;  // ring index of the oldest value kept
  progress_ =
      CentredSlope(n, [&](int k) { return ring_[static_cast<std::size_t>((oldest + k) % w)]; });
  const bool flat = count_ >= 2 && std::abs(progress_) <= options_.threshold;
  flat_run_ = flat ? flat_run_ + 1 : 0;
  if (!plateau_ && count_ >= options_.min_samples && flat_run_ >= options_.patience)
    plateau_ = count_;
  return plateau_.has_value();
}

std::optional<int> DetectPlateau(std::span<const double> series, const PlateauOptions& options) {
  PlateauDetector d(options);
  for (double v : series) d.Add(v);
  return d.plateau_sample();
}

}  // namespace notereach::engine
