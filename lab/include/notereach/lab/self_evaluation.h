#pragma once

// Self-evaluation from the models alone (paper §IV-D, §IV-E; ARCHITECTURE §4): how precisely the
// robot believes it can find each goal, how likely it believes each pairwise goal and a whole
// repetition of the sequence are to succeed, and a sentence an instructor can read.

#include <random>
#include <string>
#include <vector>

#include "notereach/engine/body_model.h"
#include "notereach/lab/instrument.h"
#include "notereach/sim/controller.h"

namespace notereach::lab {

struct ImitationOptions;

/// The robot's estimate for one pairwise goal.
struct PairEstimate {
  int from = 0, to = 0;  ///< Goal indices (0-based).
  double success = 0;    ///< Estimated probability that the attempt from→to succeeds.
  /// For an instructor: "likely (0.82)", "uncertain (0.55)", "unlikely (0.21): 2→3 needs a faster
  /// reach than I can make" (goals numbered from 1).
  std::string text;
};

struct SelfEvaluation {
  std::vector<double> estimated_precision;  ///< Per goal, §IV-D.
  std::vector<PairEstimate> pairs;          ///< G^PW order: (0,1), (1,2), ..., (n−1,0).
  /// Estimated probability that one whole repetition (every pair in turn) succeeds.
  double sequence_success = 0;
  std::string sequence_text;
};

/// From the models alone (no oracle). `goal_durations_s[i]` is the perceived duration (IOI) of
/// goal i. For each pair a→b, `draws` times: the robot plans the reach into a (from a position of
/// X(a−1), with a's predecessor's duration), draws where it comes to rest and how late it is done
/// from the body model, then plans a→b from there with the time that is left (a's duration less
/// the lateness or the thinking time) exactly as Imitate would, and takes that plan's estimated
/// success (draws where the arm is still busy after a's note count as failures). The draws whose
/// rest position the instrument model does not hear as a are redrawn (up to 4 times), because a
/// pair is attempted only from a. The sequence estimate is the product over the pairs. Throws
/// std::invalid_argument if the instrument model is empty, the durations do not match the goals,
/// or draws < 1.
SelfEvaluation EvaluateSelf(const InstrumentLearner& instrument, const engine::BodyModel& body,
                            const std::vector<double>& goal_durations_s, const sim::ControllerOptions& controller,
                            std::mt19937_64& rng, int draws = 200);
/// The same with the planner's options (candidates, movement times, thinking time...).
SelfEvaluation EvaluateSelf(const InstrumentLearner& instrument, const engine::BodyModel& body,
                            const std::vector<double>& goal_durations_s, const sim::ControllerOptions& controller,
                            std::mt19937_64& rng, int draws, const ImitationOptions& imitation);

/// "likely (0.82)" (≥ 0.7), "uncertain (0.55)" (≥ 0.4), "unlikely (0.21)" (below).
std::string DescribeLikelihood(double p);

/// The goals' durations as perceived: the IOI entry (last) of each goal vector.
std::vector<double> GoalDurations(const InstrumentLearner& instrument);

}  // namespace notereach::lab
