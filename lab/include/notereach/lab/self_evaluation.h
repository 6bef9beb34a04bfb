#pragma once

// Self-evaluation from the models alone (paper §IV-D, §IV-E; ARCHITECTURE §4): how precisely the
// robot believes it can find each goal, how likely it believes each pairwise goal and a whole
// repetition of the sequence are to succeed, and a sentence an instructor can read.

#include <memory>
#include <random>
#include <utility>
#include <string>
#include <vector>

#include "notereach/engine/body_model.h"
#include "notereach/lab/instrument.h"
#include "notereach/sim/controller.h"
#include "notereach/sim/keyboard.h"

namespace notereach::lab {

struct ImitationOptions;
class ReachPlanner;

/// A success the robot forecast for one of its own reaches, and whether it heard the goal.
struct SuccessForecast {
  int goal = 0;
  double estimated = 0;  ///< The forecast, in [0, 1].
  bool heard_goal = false;
  bool rehearsal = false;  ///< The reach was planned as imitation plans (ImitationOptions::rehearsal_share).
  /// The note the reach started in was heard as the goal before `goal` in the sequence: the
  /// robot's own evidence that the reach was an attempt of the pair (goal − 1) → goal.
  bool from_previous_goal = false;
  /// The reach before it (into the note it started in) was a rehearsal too: it started where a
  /// reach planned as imitation plans ended, as an attempt of a repetition does.
  bool after_rehearsal = false;
  /// Where the reach started (the fingertip at rest, by proprioception) and the time from its
  /// start to the next onset it was planned for: the state the robot was in when it decided.
  /// The pairwise self-evaluation replays the reaches of its rehearsals from these states
  /// (issue 13, fifth round). deadline_s 0: not recorded (a record stored before them).
  Eigen::Vector2d start_K = Eigen::Vector2d::Zero();
  double deadline_s = 0;
  /// The reach's commanded movement time T (0: not recorded).
  double movement_time_s = 0;
  /// The command the reach was sent to (what the planner chose for the goal then; zero: not
  /// recorded). For diagnosis: practice learns the instrument model as it goes, so a rehearsal's
  /// aim may lie elsewhere than imitation's later aim for the same goal.
  Eigen::Vector2d command_K = Eigen::Vector2d::Zero();
  /// The position of X(goal) the plan aimed at (before the body model's correction; zero: not
  /// recorded). RecalibrationRelevance::kBelieved asks whether the robot still believes it sounds
  /// like the goal.
  Eigen::Vector2d target_K = Eigen::Vector2d::Zero();
  /// Oracle, for diagnosis and scoring only (the robot never reads it): the sound the key under
  /// the touch truly made (empty note for a rest).
  sim::Sound played_oracle{"", 0};
};

/// Which of practice's forecasts the recalibration learns from.
enum class RecalibrationData {
  kAll,                     ///< Every forecast.
  kRehearsals,              ///< Those of rehearsals (planned as imitation plans).
  kRehearsalsFromPrevious,  ///< Rehearsals that started on the previous goal, as heard.
  /// Rehearsals, all of them, with where they started as a covariate: p' = σ(a + b · logit p +
  /// c · f), f = 1 for a rehearsal that started on the previous goal as heard. A pair's attempt
  /// starts there, so the map applied is that of f = 1; the reaches that started elsewhere (back
  /// to the first goal from wherever the robot stood) still teach a and b.
  kRehearsalsByStart,
  /// As kRehearsalsByStart with a second covariate, f · r, r = 1 for a rehearsal after a
  /// rehearsal (imitation's regime: the previous reach was planned, not perturbed); applied at
  /// f = r = 1.
  kRehearsalsByRegime,
};

/// A covariate of the recalibration from the plan a forecast scored (beyond the paper; issue 13's
/// thirteenth round): its movement time T against the time τ it had to the next onset.
enum class RecalibrationSlack {
  kOff,
  /// h = clamp(T − τ, 0, 0.3 s) / 0.1 s: how late the reach is at the onset (0 when it lands in
  /// time). Practice's reaches still in flight at the onset succeed far less often than their
  /// forecasts say, and those that land in time more often.
  kLateness,
  /// h = clamp(τ − T, −0.3 s, 0.3 s) / 0.1 s: the slack, both ways.
  kSlack,
};

/// Which of the chosen forecasts still speak for the plans the recalibration will score (beyond
/// the paper; issue 13's fourteenth round).
enum class RecalibrationRelevance {
  kAll,  ///< Every one.
  /// Those whose plan aimed where the instrument model, as it is when the map is fitted, still
  /// believes the goal sounds (ReachPlanner::SoundsLike of SuccessForecast::target_K): practice
  /// learns the instrument model as it goes, and a goal's early aims (where a key of the same
  /// note and another length turned out to sound) say nothing of where imitation now aims.
  /// Forecasts recorded without a target count.
  kBelieved,
};

/// What Apply's refit near a plan's command (SuccessRecalibration::Fit's `near_m`) draws its
/// coefficients towards (beyond the paper; issue 13's fifteenth round).
enum class RecalibrationNearPrior {
  kIdentity,  ///< The identity map, as Fit's maps: far from every forecast, the raw forecast.
  /// The goal's own map (Fit's over all its forecasts), with the same σ: a hierarchical prior, so
  /// far from every forecast a plan gets the goal's map and near many, their own.
  kGoal,
};

/// The covariate h of `slack` for a plan of movement time `movement_time_s` with `deadline_s` to
/// the next onset; 0 for kOff or when either is not recorded (≤ 0).
double RecalibrationSlackCovariate(RecalibrationSlack slack, double movement_time_s, double deadline_s);

/// Fewer such forecasts of a goal than this and its recalibration learns from all of them.
inline constexpr int kMinRehearsalForecasts = 10;

/// What the robot learns about its own forecasts from practice: per goal, a logistic map
/// p' = σ(a + b · logit p) fitted to the forecasts it made for its practice reaches and what it
/// then heard (maximum a posteriori, a ~ 𝒩(0, σ²), b ~ 𝒩(1, σ²), c ~ 𝒩(0, σ²) for the start
/// covariate of kRehearsalsByStart, σ = `prior_sd`, 1 by default; Newton's method, each step
/// halved until the objective does not rise). Forecasts that were too sure where the models are
/// wrong in this world (a key that does not sound as the instrument model says, reaches that
/// overshoot at this speed) are tempered by what happened, and too timid ones sharpened. The
/// identity map until fitted, and for a goal with no forecasts.
/// With `progress` (beyond the paper; issue 13's tenth round), a covariate e · t, t = (i + 1)/N − 1
/// for the i-th of the N forecasts (−1 at the start of practice, 0 at its last reach), e ~ 𝒩(0, σ²):
/// a robot whose reaches got better (or worse) through practice than its forecasts did learns the
/// trend, and the map applied is the one at the end of practice. With `slack` other than kOff, a
/// covariate s · h (RecalibrationSlackCovariate of the forecast's T and τ), s ~ 𝒩(0, σ²), applied
/// at the h of the plan being scored. With `weights` (one per forecast, ≥ 0), each forecast's
/// log-likelihood counts that many times (0 leaves it out; RecalibrationRelevance's weights).
/// With `near_m` > 0 (beyond the paper; issue 13's fourteenth round, an option), Apply given a
/// plan's command refits the goal's map with each forecast's weight also multiplied by
/// exp(−½ ‖c − command‖² / near_m²), c the command the forecast's reach was sent to, drawn
/// towards `near_prior`'s map.
class SuccessRecalibration {
 public:
  using Row = Eigen::Matrix<double, 6, 1>;  ///< One forecast's covariates.
  SuccessRecalibration() = default;
  /// Throws std::invalid_argument for a goal outside [0, goals) or a forecast outside [0, 1].
  /// With `data` other than kAll, a goal with at least kMinRehearsalForecasts forecasts of that
  /// kind is fitted to those alone.
  /// Throws std::invalid_argument unless prior_sd is positive and finite, or if `weights` is
  /// given with another size than `forecasts` or a weight that is negative or not finite.
  static SuccessRecalibration Fit(const std::vector<SuccessForecast>& forecasts, int goals,
                                  RecalibrationData data = RecalibrationData::kAll, double prior_sd = 1,
                                  bool progress = false, RecalibrationSlack slack = RecalibrationSlack::kOff,
                                  const std::vector<double>* weights = nullptr, double near_m = 0,
                                  RecalibrationNearPrior near_prior = RecalibrationNearPrior::kIdentity);
  /// The recalibrated forecast for `goal` (p itself for a goal it has no map for), for a reach
  /// that starts on the previous goal (kRehearsalsByStart: f = 1), of movement time
  /// `movement_time_s` with `deadline_s` to the next onset (used by the slack covariate only),
  /// sent to `command` (used with near_m only).
  double Apply(int goal, double p, double movement_time_s = 0, double deadline_s = 0,
               const Eigen::Vector2d* command = nullptr) const;
  /// Intercept and slope of goal `goal`'s map as Apply uses it at h = 0 ((a + c, b) with the start
  /// covariate; (0, 1) for the identity).
  std::pair<double, double> Map(int goal) const;
  /// The slack covariate's coefficient s of goal `goal`'s map (0 without it).
  double SlackCoefficient(int goal) const;

 private:
  struct GoalMap {
    double intercept = 0, slope = 1, slack = 0;
  };
  static GoalMap MapOf(const Row& theta);
  std::vector<GoalMap> maps_;  // per goal
  RecalibrationSlack slack_ = RecalibrationSlack::kOff;
  // With near_m: per goal, the rows Fit learnt from, to refit near a plan's command.
  struct GoalRows {
    std::vector<Row> rows;
    std::vector<double> heard, weight;
    std::vector<Eigen::Vector2d> commands;
    Row prior_mean;  // what the refit is drawn towards (RecalibrationNearPrior)
  };
  std::shared_ptr<const std::vector<GoalRows>> rows_;
  double near_m_ = 0, prior_precision_ = 1;
};

/// RecalibrationRelevance::kBelieved's weights, one per forecast: 1 where `planner` (on the
/// instrument model as it is now) believes the forecast's target sounds like its goal or the
/// target was not recorded, else 0.
std::vector<double> BelievedRelevance(const std::vector<SuccessForecast>& forecasts, ReachPlanner& planner);

/// The robot's estimate for one pairwise goal.
struct PairEstimate {
  int from = 0, to = 0;  ///< Goal indices (0-based).
  double success = 0;    ///< Estimated probability that the attempt from→to succeeds.
  /// Why, in figures (means over the evaluation's draws; −1 where the pair was not planned): the
  /// estimated precision of goal `to`, the time the reach from `from` has, and the time it takes
  /// (T + Δt of eqs. 9, 11: mean and standard deviation over the draws and the time-error model).
  double target_precision = -1;
  double time_available_s = -1;
  double reach_time_s = -1, reach_time_sd_s = -1;
  /// For an instructor, always with its reason (goals numbered from 1): "likely (0.82): goal 2 at
  /// 91 % estimated precision; from goal 1 I have 0.45 s and take 0.38 ± 0.05 s"; "unlikely (0.21):
  /// 2→3 needs a faster reach than I can make: I have 0.20 s and take 0.41 ± 0.06 s"; "unlikely
  /// (0.02): I have not found where goal 3 sounds yet (I would try where it most likely is)".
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
/// goal i. With ImitationOptions::self_evaluation = kRollout (an option), imitation is played in
/// the robot's models: from a position of X(g) for each goal g, `draws` notes are decided as Imitate
/// decides them (where the robot believes it is, ŝ's or the goal's duration, the time left after
/// thinking or after the last reach's lateness, the plan), the touch at the next onset and the
/// lateness drawn from the body model; a pair a→b's estimate is the mean estimated success of the
/// plans made while the robot believed it stood on a. With kPairs (the default), each pair alone, `draws` times:
/// the reach into a planned from a position of X(a−1), its rest position and lateness drawn (redrawn
/// up to 4 times until it sounds like a), then a→b planned with the time left; a draw where the
/// arm is still busy after a's note is what ImitationOptions::busy_arrivals says (by default an
/// arrival at leisure replaces it: imitation makes no attempt in a note it is moving through). With ImitationOptions::self_starts =
/// kRehearsed (an option) and `experience` (practice's forecasts), a pair with at least
/// kMinRehearsedStates of them starts its draws instead from the states practice was in when it
/// had heard a after a reach into a planned as imitation plans (SuccessForecast::after_rehearsal
/// and from_previous_goal): where the hand rested and the time to b's onset. The sequence estimate is the first pair's
/// estimate times, for every later pair, its success in turn (a busy arrival there fails: the
/// pair must follow the one before); with BusyArrivals::kFailure, the product over the pairs. Throws std::invalid_argument if the instrument model is empty, the durations do not
/// match the goals, or draws < 1.
SelfEvaluation EvaluateSelf(const InstrumentLearner& instrument, const engine::BodyModel& body,
                            const std::vector<double>& goal_durations_s, const sim::ControllerOptions& controller,
                            std::mt19937_64& rng, int draws = 200);
/// The same with the planner's options (candidates, movement times, thinking time...) and, if
/// given, the recalibration of its forecasts learnt in practice.
SelfEvaluation EvaluateSelf(const InstrumentLearner& instrument, const engine::BodyModel& body,
                            const std::vector<double>& goal_durations_s, const sim::ControllerOptions& controller,
                            std::mt19937_64& rng, int draws, const ImitationOptions& imitation,
                            const SuccessRecalibration* recalibration = nullptr,
                            const std::vector<SuccessForecast>* experience = nullptr);

/// Fewer practice states of standing on a pair's first goal than this and the pairwise
/// self-evaluation draws the state from its models (ImitationOptions::self_starts).
inline constexpr int kMinRehearsedStates = 5;

/// One imitation attempt as the evaluation counts it (what a session journals for each trial).
struct TrialOutcome {
  int from = 0, to = 0;
  bool success = false;  ///< Oracle: the next note was the goal's sound.
  bool with_body_model = false;
  /// Attempts of one repetition of the sequence (SequenceAttempt: from goal 1, every pair in
  /// turn until one fails) share it; −1: the attempt belongs to none.
  std::int64_t repetition = 0;
};
struct ObservedCounts {
  int attempts = 0, successes = 0;
};
/// What was observed of the robot's imitation (oracle side).
struct ObservedImitation {
  /// Per pair from goal i (G^PW order): every attempt, those with and those without the body model.
  std::vector<ObservedCounts> pairs, with_body, without_body;
  /// Repetitions (as `experiment calibration` counts them): a success if every pair was
  /// attempted and succeeded; one cut short by a failure is a failed repetition.
  ObservedCounts sequences;
};
/// Counts `trials` of a sequence of `goals` goals; trials from a goal outside [0, goals) (of an
/// earlier demonstration) are not counted.
ObservedImitation Observe(const std::vector<TrialOutcome>& trials, int goals);

/// "likely (0.82)" (≥ 0.7), "uncertain (0.55)" (≥ 0.4), "unlikely (0.21)" (below).
std::string DescribeLikelihood(double p);

/// The goals' durations as perceived: the IOI entry (last) of each goal vector.
std::vector<double> GoalDurations(const InstrumentLearner& instrument);

}  // namespace notereach::lab
