#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "notereach/lab/instrument.h"

namespace notereach::lab {

/// Called as runs finish: (finished, total). Must be thread-safe (runs execute on `jobs` threads).
using ProgressFn = std::function<void(int done, int total)>;

/// Options shared by the paper's experiments.
struct ExperimentOptions {
  int runs = 30;
  int samples = 200;
  std::uint64_t seed = 1;
  sim::Layout layout = sim::Unimodal();
  sim::Timbre timbre = sim::Timbre::kGuitar;
  std::string goals = "C:0.5 F:0.5 D:0.5 E:1";
  InstrumentOptions instrument;
  /// Draws of p(X|S=g) per goal for the real precision (the paper uses 1000).
  int eval_draws = 1000;
  /// Worker threads for independent runs (1 = sequential). Results do not depend on it.
  int jobs = 2;
  /// Precision that counts as "reached" (paper: 60 %).
  double target_precision = 0.6;
};

/// One exploration run: mean real precision over the goals after every sample.
struct PrecisionRun {
  std::string strategy;
  int run = 0;
  std::uint64_t seed = 0;
  std::vector<double> real_precision;       ///< index i: after i+1 samples
  std::vector<double> estimated_precision;  ///< same, from the model alone (§IV-D); may be empty
  int samples_to_target = -1;               ///< first sample count with precision ≥ target; −1: never
};

/// Run r of an experiment before any exploration: its world (seed + r), the demonstration as
/// heard there, and an instrument learner with those goals and `strategy`. Throws
/// std::runtime_error if the demonstration is not heard as one event per note.
struct RunSetup {
  std::uint64_t seed = 0;
  std::vector<sim::Sound> sequence;  ///< Oracle: what was demonstrated.
  std::unique_ptr<SimWorld> world;
  std::unique_ptr<InstrumentLearner> learner;
};
RunSetup SetUpRun(const ExperimentOptions& options, int run, engine::Strategy strategy,
                  std::shared_ptr<const BagOfFeatures> bof = {});

/// Targets in the goal regions: a draw of p(X|S=g) for a goal g drawn uniformly (the imitative
/// reaches of body learning, and test targets). `learner` must outlive the function.
std::function<Eigen::Vector2d(std::mt19937_64&)> GoalRegionTargets(const InstrumentLearner& learner);

/// Fig. 6: every strategy × `runs` runs; run r of every strategy uses world seed seed + r
/// (same arm, same touch noise stream, same BoF model), so strategies are compared pairwise.
std::vector<PrecisionRun> RunStrategies(const ExperimentOptions& options, const std::vector<engine::Strategy>& strategies,
                                        const ProgressFn& progress = {});

/// One run with both real and estimated precision after every sample (Fig. 12).
PrecisionRun RunProgress(const ExperimentOptions& options, int run);

}  // namespace notereach::lab
