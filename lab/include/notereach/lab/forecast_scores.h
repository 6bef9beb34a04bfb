#pragma once

// How good the robot's forecasts of its own success were (issue 13): the Brier score, the
// constant predictor at the observed rate it must beat, the expected calibration error and a
// reliability table. Pure arithmetic on (forecast, outcome) pairs; no world, no models.

#include <vector>

namespace notereach::lab {

/// One forecast of success, in [0, 1], and whether the attempt succeeded.
struct ScoredForecast {
  double p = 0;
  bool outcome = false;
};

/// One bin of the reliability table: forecasts in [from, to) (the last bin includes 1).
struct ReliabilityBin {
  double from = 0, to = 0;
  int forecasts = 0;
  double mean_forecast = 0;  ///< 0 for an empty bin.
  double observed = 0;       ///< Share of successes, 0 for an empty bin.
};

struct ForecastScores {
  int forecasts = 0;
  double brier = 0;           ///< mean (p − outcome)².
  double observed_rate = 0;   ///< mean outcome.
  /// The Brier score of the constant forecast at the observed rate: rate · (1 − rate).
  double brier_constant = 0;
  /// Expected calibration error: Σ_bins (n_b / N) · |mean forecast_b − observed_b|.
  double ece = 0;
  std::vector<ReliabilityBin> reliability;
};

/// Scores `forecasts` with `bins` equal-width bins on [0, 1] for the ECE and the reliability
/// table. An empty list gives zeros (forecasts = 0) and empty bins. Throws std::invalid_argument
/// for bins < 1 or a forecast outside [0, 1] (or NaN).
ForecastScores ScoreForecasts(const std::vector<ScoredForecast>& forecasts, int bins = 10);

}  // namespace notereach::lab
