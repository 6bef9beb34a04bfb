#include "notereach/lab/forecast_scores.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace notereach::lab {

ForecastScores ScoreForecasts(const std::vector<ScoredForecast>& forecasts, int bins) {
  if (bins < 1) throw std::invalid_argument("ScoreForecasts: bins must be at least 1, got " + std::to_string(bins));
  ForecastScores s;
  s.reliability.resize(static_cast<std::size_t>(bins));
  for (int b = 0; b < bins; ++b) {
    s.reliability[static_cast<std::size_t>(b)].from = static_cast<double>(b) / bins;
    s.reliability[static_cast<std::size_t>(b)].to = static_cast<double>(b + 1) / bins;
  }
  std::vector<int> successes(static_cast<std::size_t>(bins), 0);
  for (const ScoredForecast& f : forecasts) {
    if (!(f.p >= 0 && f.p <= 1)) {
      throw std::invalid_argument("ScoreForecasts: a forecast must lie in [0, 1], got " + std::to_string(f.p));
    }
    s.brier += (f.p - f.outcome) * (f.p - f.outcome);
    s.observed_rate += f.outcome;
    const int b = std::min(bins - 1, static_cast<int>(std::floor(f.p * bins)));
    ReliabilityBin& bin = s.reliability[static_cast<std::size_t>(b)];
    ++bin.forecasts;
    bin.mean_forecast += f.p;
    successes[static_cast<std::size_t>(b)] += f.outcome;
  }
  s.forecasts = static_cast<int>(forecasts.size());
  if (s.forecasts == 0) return s;
  s.brier /= s.forecasts;
  s.observed_rate /= s.forecasts;
  s.brier_constant = s.observed_rate * (1 - s.observed_rate);
  for (int b = 0; b < bins; ++b) {
    ReliabilityBin& bin = s.reliability[static_cast<std::size_t>(b)];
    if (bin.forecasts == 0) continue;
    bin.mean_forecast /= bin.forecasts;
    bin.observed = static_cast<double>(successes[static_cast<std::size_t>(b)]) / bin.forecasts;
    s.ece += static_cast<double>(bin.forecasts) / s.forecasts * std::abs(bin.mean_forecast - bin.observed);
  }
  return s;
}

}  // namespace notereach::lab
