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
  /// WorldOptions::perception and WorldOptions::bof of every run's world.
  sim::PerceptionOptions perception;
  BofOptions bof;
  /// Draws of p(X|S=g) per goal for the real precision (the paper uses 1000).
  int eval_draws = 1000;
  /// Worker threads for independent runs (1 = sequential). Results do not depend on it.
  int jobs = 2;
  /// Precision that counts as "reached" (paper: 60 %).
  double target_precision = 0.6;
  /// Records a ModelDiagnosis after every sample (oracle-side, for diagnosis only; slower).
  bool diagnose = false;
  /// WorldOptions::command_margin_m of every run's world (0: commands clamped onto the keyboard).
  double command_margin_m = 0;
  /// The runs this process computes (a shard of the experiment, `--shard I/N`): distinct indices in
  /// [0, runs), ascending. Empty: every run 0..runs-1. A run's result does not depend on which other
  /// runs are computed, so shards' results put together equal the whole experiment's.
  std::vector<int> run_indices;
};

/// The runs `options` selects (ExperimentOptions::run_indices, or 0..runs-1 if it is empty). Throws
/// std::invalid_argument on an index outside [0, runs) or indices not strictly ascending.
std::vector<int> SelectedRuns(const ExperimentOptions& options);

/// Oracle-side diagnosis of the instrument model after one sample, FOR DIAGNOSIS ONLY: it uses the
/// keys the samples really came from, which the robot never sees. Every sample learnt so far is
/// given its responsibilities under the current model; a component's key mass is the sum of the
/// responsibilities of the samples of each key.
struct ModelDiagnosis {
  int components = 0;
  /// Components whose key mass has at least two keys with ≥ kMixedKeyShare of it each.
  int mixed_components = 0;
  /// Share of all samples' responsibility mass held by mixed components.
  double mixed_share = 0;
  /// Most keys holding ≥ kMixedKeyShare of one component's mass.
  int max_keys_per_component = 0;
  /// Per goal: the spread of p(X|S=g), √(trace Cov) of its draws, in mm.
  std::vector<double> goal_spread_mm;
  /// Per goal: the estimated precision (§IV-D) when ŝ(x) is the conditional mean of the component
  /// most responsible for x (MAP component) instead of the one with the highest conditional peak.
  std::vector<double> estimated_map;
};
inline constexpr double kMixedKeyShare = 0.1;

/// One exploration run: mean real precision over the goals after every sample.
struct PrecisionRun {
  std::string strategy;
  int run = 0;
  std::uint64_t seed = 0;
  std::vector<double> real_precision;       ///< index i: after i+1 samples
  std::vector<double> estimated_precision;  ///< same, from the model alone (§IV-D); may be empty
  int samples_to_target = -1;               ///< first sample count with precision ≥ target; −1: never
  std::vector<ModelDiagnosis> diagnosis;    ///< with ExperimentOptions::diagnose, one per sample
  /// Per goal after every sample ([sample][goal]); estimated only where estimated_precision is.
  std::vector<std::vector<double>> real_by_goal, estimated_by_goal;
  /// Per decision, the mean of candidates scored and of the thinking charged (s): what the budget
  /// (fixed candidates, anytime, or the time left in the note) gave.
  double mean_candidates_scored = 0, mean_think_s = 0;
};

/// The oracle-side diagnosis of `learner`'s model given every sample learnt so far (positions,
/// what they sounded like and where) — see ModelDiagnosis. `draws` draws of p(X|S=g) per goal.
ModelDiagnosis DiagnoseModel(const InstrumentLearner& learner, const std::vector<Eigen::VectorXd>& samples,
                             const std::vector<int>& sample_keys, int draws, std::mt19937_64& rng);

/// The world seed of run `run` of an experiment with seed `seed`: SplitMix64 of the pair, so that no
/// two (seed, run) pairs share a world (with seed + run, seed 2's run 0 was seed 1's run 1).
std::uint64_t RunSeed(std::uint64_t seed, int run);
/// The world of run `run`: the options' layout, timbre and command margin, seed RunSeed(seed, run).
WorldOptions RunWorld(const ExperimentOptions& options, int run);

/// Run r of an experiment before any exploration: its world (RunSeed(seed, r)), the demonstration as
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

/// Fig. 6: every strategy × the runs SelectedRuns(options) names (run-major); run r of every strategy uses world seed RunSeed(seed, r)
/// (same arm, same touch noise stream, same BoF model), so strategies are compared pairwise.
std::vector<PrecisionRun> RunStrategies(const ExperimentOptions& options, const std::vector<engine::Strategy>& strategies,
                                        const ProgressFn& progress = {});

/// One run with both real and estimated precision after every sample (Fig. 12).
PrecisionRun RunProgress(const ExperimentOptions& options, int run);

}  // namespace notereach::lab
