#pragma once

#include <Eigen/Core>
#include <optional>
#include <random>
#include <vector>

#include "notereach/engine/body_model.h"
#include "notereach/lab/body.h"
#include "notereach/lab/instrument.h"

namespace notereach::lab {

/// How the robot imitates (paper §IV-C, Figs. 10, 13, 15).
struct ImitationOptions {
  /// Pairwise attempts to make (a→b with the robot truly at a when it starts).
  int attempts = 120;
  /// With the body model: candidates are corrected and filtered by the time-error CDF, and the
  /// movement time is chosen; without: the first position of X(g) at the fastest speed.
  bool use_body_model = true;
  /// Positions of X(g) (eq. 5) considered per decision.
  int candidates = 16;
  /// Movement times tried (s); only those that fit before the next note are kept.
  std::vector<double> movement_times = {0.4, 0.5, 0.6, 0.7, 0.85, 1.0, 1.2, 1.5};
  /// End positions drawn from the body model per (candidate, time) to estimate landing.
  int end_samples = 24;
  /// Simulated thinking time charged per decision (s).
  double think_s = 0.05;
};

/// One pairwise attempt.
struct PairAttempt {
  int from = 0, to = 0;     ///< Goal indices (pair from→to of G^PW).
  double estimated = -1;    ///< The robot's estimated probability of success (−1: not estimated).
  bool success = false;     ///< Oracle: the next note was the goal's sound.
  double movement_time_s = 0;
  double time_available_s = 0;
};

/// Plays the sequence over and over in `world` until `options.attempts` pairwise attempts were
/// made. `truth` is the demonstrated sequence (oracle only, to score attempts). The models are
/// not changed.
std::vector<PairAttempt> Imitate(SimWorld& world, const InstrumentLearner& instrument, const engine::BodyModel& body,
                                 const std::vector<sim::Sound>& truth, const ImitationOptions& options,
                                 std::mt19937_64& rng);

/// Fig. 15: per run, explore, learn the body model, then imitate without and with it.
struct ImitationExperimentOptions {
  ExperimentOptions common;
  int body_reaches = 300;
  engine::BodyModelOptions body = LabBodyModelOptions();
  ImitationOptions imitation;
};

struct ImitationRun {
  int run = 0;
  std::uint64_t seed = 0;
  std::vector<PairAttempt> without, with;
};

std::vector<ImitationRun> RunImitationExperiment(const ImitationExperimentOptions& options, const ProgressFn& progress = {});

}  // namespace notereach::lab
