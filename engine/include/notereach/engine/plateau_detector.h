#pragma once

#include <optional>
#include <span>
#include <vector>

/// Learning progress and plateau detection (paper §IV-D, Fig. 12): the robot watches the change of
/// its own estimated precision and stops exploring once that change has died down.
namespace notereach::engine {

/// Slope of the least-squares line through (0, v₀), (1, v₁), …, (n−1, vₙ₋₁), in units of v per
/// step: Σ (i − ī)(vᵢ − v̄) / Σ (i − ī)². 0 for fewer than two values. Throws
/// std::invalid_argument on a non-finite value.
double LeastSquaresSlope(std::span<const double> values);

/// Learning progress of a series sampled once per learning sample: out[i] is the least-squares
/// slope over the trailing window series[max(0, i−window+1) .. i] (a partial window at the start;
/// out[0] = 0, one point has no slope). Causal: out[i] uses nothing after i, so a robot can compute
/// it online. A linear series gets its exact slope for every i ≥ 1. The estimate lags the true
/// derivative by (window−1)/2 samples; a larger window trades lag for less noise (the slope's
/// noise falls as window^−3/2). Throws std::invalid_argument if window < 2 or a value is not
/// finite.
std::vector<double> Derivative(std::span<const double> series, int window);

/// When is learning "flat"? Defaults suit a precision in [0, 1] sampled once per sample over runs
/// of a few hundred samples.
struct PlateauOptions {
  /// Trailing window of the progress estimate (samples). Larger: steadier, but later detection.
  int window = 20;
  /// |progress| at or below this counts as flat (precision per sample; 0.002 is 4 percentage
  /// points per 20 samples). Lower: detects later and risks never detecting on a noisy estimate.
  double threshold = 0.002;
  /// Consecutive flat samples required. Higher: fewer false plateaus in a pause of learning.
  int patience = 20;
  /// No plateau is reported before this many samples (1-based count), whatever the progress.
  int min_samples = 40;
};

/// Throws std::invalid_argument naming the bad field (window < 2, threshold < 0 or not finite,
/// patience < 1, min_samples < 1).
void Validate(const PlateauOptions& options);

/// Online plateau detector: fed one value per learning sample (e.g. the mean estimated precision
/// after that sample). Sample n (1-based) is flat if its progress, the Derivative over the trailing
/// `window`, satisfies |progress| ≤ threshold; sample 1 (no slope yet) is never flat. The plateau
/// is the first n ≥ min_samples such that samples n−patience+1 .. n are all flat; once found it is
/// kept (later values do not undo it). So a constant series plateaus at
/// max(min_samples, patience + 1). O(window) per value.
class PlateauDetector {
 public:
  /// Throws as Validate.
  explicit PlateauDetector(PlateauOptions options = {});

  /// Feeds the value after one more sample. Returns true if a plateau has been detected (at this
  /// sample or before). Throws std::invalid_argument on a non-finite value (and changes nothing).
  bool Add(double value);

  /// Samples fed so far.
  int num_samples() const { return count_; }
  /// Progress at the last sample fed (0 before two samples).
  double progress() const { return progress_; }
  /// Current run of consecutive flat samples.
  int flat_run() const { return flat_run_; }
  /// The 1-based sample count at which the plateau was detected, if it was.
  std::optional<int> plateau_sample() const { return plateau_; }
  bool plateaued() const { return plateau_.has_value(); }
  const PlateauOptions& options() const { return options_; }

 private:
  PlateauOptions options_;
  std::vector<double> ring_;  // last `window` values, oldest at (count_ % window) once full
  int count_ = 0;
  double progress_ = 0;
  int flat_run_ = 0;
  std::optional<int> plateau_;
};

/// The detector run over a whole series: its plateau sample (1-based), or nullopt if it never
/// reports one. Throws as PlateauDetector.
std::optional<int> DetectPlateau(std::span<const double> series,
                                 const PlateauOptions& options = {});

}  // namespace notereach::engine
