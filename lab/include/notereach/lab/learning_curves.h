#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "notereach/engine/plateau_detector.h"
#include "notereach/lab/experiments.h"

/// The paper's learning-curve experiments: snapshots of p(X|S=g) during exploration (Figs. 7, 8)
/// and learning progress, real against estimated, with plateau detection (Fig. 12, §IV-D).
namespace notereach::lab {

/// One goal at one stage of learning.
struct GoalSnapshot {
  sim::Sound goal;                         ///< Oracle: the sound the demonstration played.
  std::vector<Eigen::Vector2d> positions;  ///< Draws of p(X|S=g), keyboard frame (m).
  double estimated_precision = 0;  ///< §IV-D, from the model alone (options.eval_draws draws).
  double real_precision = 0;       ///< §IV-A, oracle (options.eval_draws draws).
};

/// The model after `samples` samples.
struct Snapshot {
  int samples = 0;
  int num_components = 0;
  std::vector<GoalSnapshot> goals;  ///< In demonstration order.
  double mean_estimated() const;
  double mean_real() const;
};

/// One exploration run with its snapshots.
struct SnapshotRun {
  int run = 0;
  std::uint64_t seed = 0;        ///< World seed (RunSeed(options.seed, run)).
  std::vector<Snapshot> stages;  ///< Ascending sample counts.
};

/// Figs. 7/8: the runs SelectedRuns(options) names (all `options.runs` by default) (run r uses world seed RunSeed(options.seed, r), as RunStrategies) of
/// strategy options.instrument.strategy on options.layout, each exploring max(stages) samples
/// (options.samples is not used) and snapshotting the model when the sample count reaches a
/// stage: `draws_per_goal` positions of p(X|S=g) per goal, the estimated and the real precision.
/// Deterministic for a given seed whatever options.jobs. `stages` are sorted and deduplicated.
/// Throws std::invalid_argument on an empty stage list, a stage < 1, draws_per_goal < 0, or
/// runs/jobs < 1.
std::vector<SnapshotRun> RunSnapshots(const ExperimentOptions& options,
                                      std::vector<int> stages = {20, 80, 200},
                                      int draws_per_goal = 300, const ProgressFn& progress = {});

/// How the progress curves are turned into learning progress.
struct ProgressOptions {
  /// Trailing window (samples) of the least-squares slope that estimates d precision / d sample
  /// for the reported derivatives and their correlation. Wider: less of the jitter that single
  /// component creations put in the curves, but short-lived changes are averaged away.
  int window = 20;
  /// The plateau detector run on both curves (its own `window` is used for its progress).
  engine::PlateauOptions plateau;
};
/// Throws std::invalid_argument naming the bad field.
void Validate(const ProgressOptions& options);

/// Fig. 12 for one run.
struct ProgressReport {
  int run = 0;
  std::uint64_t seed = 0;
  std::vector<double> real_precision;        ///< Mean over the goals, index i: after i+1 samples.
  std::vector<double> estimated_precision;   ///< Same, from the model alone.
  std::vector<double> real_derivative;       ///< engine::Derivative(real_precision, window).
  std::vector<double> estimated_derivative;  ///< engine::Derivative(estimated_precision, window).
  /// Pearson correlation of the two derivatives over samples 2..N (sample 1 has no slope). NaN if
  /// it is undefined: fewer than 3 samples, or a derivative constant over the run.
  double derivative_correlation = 0;
  /// Pearson correlation of the two precision curves themselves (NaN as above).
  double precision_correlation = 0;
  /// What the robot detects alone: the plateau of its estimated precision (1-based sample).
  std::optional<int> estimated_plateau;
  /// The same detector on the oracle's curve, for comparison.
  std::optional<int> real_plateau;
  int samples_to_target = -1;  ///< First sample count with real precision ≥ target; −1: never.
  std::vector<ModelDiagnosis> diagnosis;  ///< With ExperimentOptions::diagnose (oracle-side).
  /// Per goal after every sample ([sample][goal]).
  std::vector<std::vector<double>> real_by_goal, estimated_by_goal;
};

/// Derivatives, correlations and plateaus of one RunProgress result. Throws std::invalid_argument
/// if the run has no estimated curve or the curves differ in length, or as Validate.
ProgressReport MakeProgressReport(const PrecisionRun& run, const ProgressOptions& options = {});

/// The runs SelectedRuns(options) names (all `options.runs` by default) of RunProgress (run r: world seed RunSeed(options.seed, r)) on options.jobs
/// threads, each made into a ProgressReport. Deterministic whatever options.jobs. Throws as
/// RunProgress and MakeProgressReport, and on runs/samples/jobs < 1.
std::vector<ProgressReport> RunProgressReports(const ExperimentOptions& options,
                                               const ProgressOptions& progress_options = {},
                                               const ProgressFn& progress = {});

}  // namespace notereach::lab
