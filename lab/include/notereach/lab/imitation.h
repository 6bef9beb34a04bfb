#pragma once

#include <Eigen/Core>
#include <chrono>
#include <functional>
#include <optional>
#include <random>
#include <utility>
#include <vector>

#include "notereach/engine/body_model.h"
#include "notereach/lab/body.h"
#include "notereach/lab/instrument.h"
#include "notereach/lab/self_evaluation.h"

namespace notereach::lab {

/// How EvaluateSelf forecasts each pair's success.
enum class SelfEvaluationMethod {
  /// Imitation played in the robot's own models (an option, beyond the paper's per-pair account;
  /// on the dev worlds no better: README, "Calibration on worlds nobody tuned for"): walks of decisions as Imitate makes them, each plan's estimate counted for the pair
  /// the robot believed it was attempting, from the starts and with the time it would have.
  kRollout,
  /// Each pair alone: a start drawn on X(previous goal), the reach into the pair's first goal,
  /// then the pair's reach from where it comes to rest (the default).
  kPairs,
};

/// Where the pairwise self-evaluation starts a pair a→b (kPairs).
enum class SelfStarts {
  /// From the states practice was in when it stood on a after a reach planned as imitation plans
  /// (where the hand rested, the time left), where it has at least kMinRehearsedStates of them;
  /// else as kModelled (issue 13, fifth round; an option: worse on the dev worlds, README).
  kRehearsed,
  /// The reach into a planned from a position of X(a − 1), its end and lateness drawn from the
  /// body model (the default).
  kModelled,
};

/// What the pairwise self-evaluation (kPairs, modelled starts) does with a draw whose reach into
/// the pair's first goal a is still moving when a's note ends (issue 13, eighth round).
enum class BusyArrivals {
  /// It counts as a failed attempt of a→b (before the eighth round; an option). But imitation makes no
  /// attempt in a note it is still moving through, and the experiments score a pair's
  /// announcement against the attempts made: a pair whose reaches into a are mostly busy was
  /// announced near 0 where the attempts the robot did make (from a at rest) mostly succeeded.
  kFailure,
  /// No attempt: the pair's estimate is that of the draws where the arm was free in a's note
  /// (the attempts imitation makes), and where none was, of arrivals at leisure (a reach into a
  /// planned with a comfortable time, as when the robot goes back to a goal). The sequence still
  /// counts a busy arrival as a failure: every pair after the first must follow in turn.
  kNoAttempt,
  /// As kNoAttempt, but each busy draw is replaced by one arrival at leisure (a mixture: the
  /// robot that was too slow reaches a again later, at rest). The default.
  kAtLeisure,
  /// What imitation does then: the arm comes to rest where it was drawn to (on a: the draw is
  /// redrawn until it sounds like a), so the next note is a's sound again, and the attempt of
  /// a→b is made in the first such note the arm is free in, with the time that note leaves. The
  /// sequence still counts it as a failure (a repeated note is not the next pair in turn).
  kNextNote,
};

/// How ReachPlanner::Plan scores a (candidate, movement time) with the body model.
enum class TimeFilter {
  /// Where the deadline model's draws put the touch at the next onset, P(x^τ ∈ X(g)), alone
  /// (before issue 13). Lateness enters only through those draws: a reach still moving at τ is
  /// scored by where it is then.
  kOff,
  /// The same times P(Δt ≤ τ − T | xⁱ, command, T), the CDF of eq. (11). Counts lateness twice
  /// (the deadline draws already hold it): a conservative filter that prefers reaches the time
  /// model is sure will be done.
  kProduct,
  /// The paper's §IV-C (Fig. 10, eqs. 8–11): the landing at rest of eq. (8) (command corrected by
  /// CorrectGoal, draws of p(ΔX | xⁱ, xᵍ, T)) times P(Δt ≤ τ − T), the two independent and each
  /// counted once (engine::ProbabilityOfSuccess). The reported estimate stays that of the
  /// deadline draws.
  kRest,
};

/// Which command ReachPlanner::Plan scores (to choose) and estimates (to report). The world plays a
/// command clamped onto the keyboard (SimWorld::ReachTo, WorldOptions::command_margin_m 0 in every
/// world imitation and practice run in). Where the arm falls short of an edge key, the body model's
/// correction asks for a command past the edge: scored there, the plan looked sure, the clamped
/// command was played and fell short (issue 13, ninth round: one traced pair announced 0.94
/// succeeded 11 % of the time; on the seen test sets edge commands' plans were 0.07–0.24 too
/// hopeful).
enum class PlanCommands {
  /// The corrected command as computed, even off the keyboard, for both (the default).
  kAsCorrected,
  /// Chosen as kAsCorrected (the same attempts are played), estimated for the command played.
  kEstimatePlayed,
  /// Both on the command played: a plan whose clamped command falls short is not chosen.
  kPlayed,
};

/// What a decision's thinking costs on the simulated clock.
enum class ThinkCharge {
  /// ImitationOptions::think_s whatever the planning took: bit for bit reproducible (default).
  kFixed,
  /// The measured wall time of the decision (planning included). The plan still assumes think_s
  /// (its deadline is computed before it runs); if it thought longer, its reach starts later and
  /// has less time than it planned for.
  kMeasured,
};

/// How the robot imitates (paper §IV-C, Figs. 10, 13, 15).
struct ImitationOptions {
  /// Pairwise attempts to make (a→b with the robot truly at a when it starts).
  int attempts = 120;
  /// With the body model: candidates of X(g) are corrected by the body model so that the touch
  /// *when the next note starts* lands on them, each (candidate, movement time) is scored by the
  /// probability that this touch produces the goal, and the best is played; without: the first
  /// position of X(g) at the fastest speed.
  bool use_body_model = true;
  /// Positions of X(g) (eq. 5) considered per decision.
  int candidates = 16;
  /// Movement times tried (s); only those that fit before the next note are kept (the fastest
  /// always is).
  std::vector<double> movement_times = {0.4, 0.5, 0.6, 0.7, 0.85, 1.0, 1.2, 1.5};
  /// Landing positions drawn from the body model per (candidate, time) to compare them.
  int end_samples = 24;
  /// Fresh landing draws for the chosen plan's estimated success (the comparison draws would
  /// make the winner look better than it is).
  int estimate_samples = 96;
  /// Simulated thinking time per decision (s): what the plan assumes it takes, and, with
  /// ThinkCharge::kFixed, what is charged to the clock.
  double think_s = 0.05;
  /// kFixed (default: reproducible) or kMeasured (honest: the wall time of each decision).
  ThinkCharge think = ThinkCharge::kFixed;
  /// How the body model's plans are scored (see TimeFilter). Default kOff, chosen on the dev
  /// worlds (README, "Decisions in time (issue 13)"): kProduct succeeded about as often (0.761
  /// vs 0.773 over 960 attempts; better on the multimodal worlds, worse where kOff was near
  /// perfect) with worse Brier scores; kRest, the paper's literal form, far less (0.615).
  TimeFilter time_filter = TimeFilter::kOff;
  /// Candidates closer than this to the keyboard's edge are not considered (m).
  double edge_margin_m = 0.004;
  /// Which command Plan scores and estimates (see PlanCommands). Default kAsCorrected: kPlayed
  /// made the edge attempts' plans honest on every seen set and lowered the summed pooled ECE over
  /// the dev set and test sets 7–10 (0.695 → 0.665), but one world fewer met every bar (10 of 30
  /// against 11), so the rule fixed beforehand kept the default (README, issue 13's ninth round).
  PlanCommands plan_commands = PlanCommands::kAsCorrected;
  /// GoalProbability counts each component by the probability that its sound, S ~ p(S | x, c_m),
  /// lies within ε of the goal (normal approximation of ‖S − g‖²), not only its mean: a region
  /// heard once, whose component is still broad, is less sure than one heard many times. Off by
  /// default: it did not change the failures it was meant for (a goal region the instrument model
  /// has wrong yet well supported) in the one world where it was tried.
  bool sound_spread = false;
  /// A goal's sounds include the variants heard at its place (beyond the paper): perception hears
  /// some keys as one of two word sets from pluck to pluck, and when the demonstration was the
  /// rare one, the robot playing the right key mostly hears the other, and believed it had failed.
  /// A component is a variant of goal g when its sound has g's duration (IOI within
  /// kVariantIoiTolerance) and its X-mean lies within one pooled standard deviation of a
  /// component that sounds like g (the same place; a neighbouring key's is several away) and it
  /// sounds like no other goal. Where the robot is, what it plans for and what it hears as the goal
  /// (ReachPlanner::GoalAt, GoalProbability, HearAs) count such variants as g.
  bool sound_variants = true;
  /// Practice: the share of reaches planned exactly as imitation plans them (with the body model
  /// learnt so far), once it has `rehearse_after` reaches; the others aim at a perturbed position
  /// of X(next goal). Rehearsal teaches the models in imitation's own regime: where its
  /// corrected, unperturbed commands land, and what the keys it then aims at really sound like.
  double rehearsal_share = 0.5;
  int rehearse_after = 50;
  /// Practice decides rehearsal or perturbed reach once per block of this many consecutive reaches
  /// (1: per reach, the first and second rounds' practice). In blocks, a rehearsal mostly starts
  /// where a rehearsal ended, as imitation's attempts start where an attempt ended.
  int rehearsal_block = 1;
  /// What the recalibration learns from: by default the forecasts of rehearsals only (reaches
  /// planned as imitation plans them, the regime whose success it forecasts), for a goal with at
  /// least kMinRehearsalForecasts of them (else from every practice forecast), with where each
  /// started and whether the reach before was a rehearsal too as covariates (kRehearsalsByRegime,
  /// chosen on the dev worlds by pooled ECE: README, "Calibration on worlds nobody tuned for").
  RecalibrationData recalibrate_on = RecalibrationData::kRehearsalsByRegime;
  /// The recalibration's prior scale σ (SuccessRecalibration::Fit): its coefficients are drawn
  /// towards the identity map with this standard deviation. Default 1: σ = 2 lowered the dev set's
  /// pooled ECE but not that of the dev set and test sets 7–10 (README, issue 13's ninth round).
  double recalibration_prior_sd = 1;
  /// The recalibration learns how far practice had come as a covariate and applies its map at the
  /// end of practice (SuccessRecalibration::Fit's `progress`). On by default since issue 13's tenth
  /// round: it met the rule fixed beforehand on the dev set and test sets 7–10 (README).
  bool recalibration_progress = true;
  /// The recalibration's covariate from a plan's movement time against its deadline
  /// (SuccessRecalibration::Fit's `slack`; issue 13's thirteenth round).
  RecalibrationSlack recalibration_slack = RecalibrationSlack::kOff;
  /// Which forecasts the recalibration learns from by where they aimed (see
  /// RecalibrationRelevance). kBelieved since issue 13's fourteenth round: it met the rule fixed
  /// beforehand on the dev set and test sets 7, 8 and 12 (README).
  RecalibrationRelevance recalibration_relevance = RecalibrationRelevance::kBelieved;
  /// The recalibration's kernel over the commands (SuccessRecalibration::Fit's `near_m`, m; 0:
  /// off). 0.01 since issue 13's fourteenth round: it met the rule fixed beforehand on the dev set
  /// and test sets 7, 8 and 12 (README).
  double recalibration_near_m = 0.01;
  /// What that refit draws its coefficients towards (see RecalibrationNearPrior).
  RecalibrationNearPrior recalibration_near_prior = RecalibrationNearPrior::kIdentity;
  /// How the self-evaluation forecasts a pair (see SelfEvaluationMethod).
  SelfEvaluationMethod self_evaluation = SelfEvaluationMethod::kPairs;
  /// Where the pairwise self-evaluation starts a pair's draws (see EvaluateSelf).
  SelfStarts self_starts = SelfStarts::kModelled;
  /// What a pair's draw whose arm is still busy after its first goal's note counts as (see
  /// BusyArrivals). kAtLeisure, chosen on the dev worlds by pooled ECE among the three ways that
  /// make it no failed attempt (README, issue 13's eighth round).
  BusyArrivals busy_arrivals = BusyArrivals::kAtLeisure;
};

/// Measured thinking: charges the wall time since `wall_start` to the world's clock and returns it
/// (s). What ThinkCharge::kMeasured does after each decision.
double ChargeMeasuredThinking(SimWorld& world, std::chrono::steady_clock::time_point wall_start);

/// One reach planned towards a goal for the deadline of the next note.
struct ReachPlan {
  Eigen::Vector2d target = Eigen::Vector2d::Zero();   ///< The position of X(g) aimed at.
  Eigen::Vector2d command = Eigen::Vector2d::Zero();  ///< The goal commanded (corrected).
  double movement_time_s = 0;
  double deadline_s = 0;   ///< τ: time from the command to the next note.
  double success = -1;     ///< Estimated P(the touch at τ produces the goal); −1: not estimated.
  double on_time = -1;     ///< P(the reach is done by τ), CDF of eq. (11); −1: not estimated.
  int candidates = 0;      ///< Positions of X(g) found (0: the goal's region is unknown).
  double score = -1;       ///< The winning (candidate, time)'s score under the time filter.
  double think_s = 0;      ///< Thinking charged to the clock for this decision (s).
};

/// Plans reaches from the models alone (§IV-C). Holds references to both models, which must
/// outlive it. Not thread-safe (ŝ(x) uses scratch space); one per thread.
class ReachPlanner {
 public:
  /// Throws std::invalid_argument if the instrument model is empty.
  ReachPlanner(const InstrumentLearner& instrument, const engine::BodyModel& body, double min_movement_time_s,
               ImitationOptions options);
  /// Whether the instrument model predicts goal `goal` at x: err(ŝ(x), g) < ε (or, with
  /// sound_variants, GoalAt(x) is `goal`).
  bool SoundsLike(const Eigen::Vector2d& x, int goal);
  /// The goal the robot believes a touch at x plays: IdentifyGoal(ŝ(x)); with sound_variants,
  /// else the goal of which the most responsible component at x is a variant. nullopt: none.
  std::optional<int> GoalAt(const Eigen::Vector2d& x);
  /// The goal the robot hears in sound `s` played by a touch at x: IdentifyGoal(s); with
  /// sound_variants, else the goal of a variant component whose X-region holds x (squared
  /// Mahalanobis distance < 9) and whose sound at x, E[S | x, c], is within ε of s.
  std::optional<int> HearAs(const Eigen::Vector2d& x, const Eigen::VectorXd& s) const;
  /// Per component of the instrument model: the goal it is a variant of, −1 for none.
  const std::vector<int>& variant_of() const { return variant_of_; }
  /// The instrument model's probability that a touch at x produces goal `goal`: the share of the
  /// mixture at x (Bayes weights P(c_m | x)) whose component predicts a sound within ε of g,
  /// Σ_m P(c_m | x) P(‖S − g‖ < ε | x, c_m) (with sound_spread; else [‖E[S | x, c_m] − g‖ < ε]).
  /// Unlike err(ŝ(x), g) < ε it is not all or
  /// nothing where components overlap (key edges, regions the model is unsure of).
  double GoalProbability(const Eigen::Vector2d& x, int goal) const;
  /// Positions of X(g) (up to `n`) on the keyboard (at least `edge_margin_m` inside the
  /// workspace); empty if none of the draws is predicted to sound like g.
  std::vector<Eigen::Vector2d> Candidates(int goal, int n, std::mt19937_64& rng);
  /// One position of X(g) (Candidates(goal, 1, …)), or a draw of p(X|S=g) if it has none.
  Eigen::Vector2d Position(int goal, std::mt19937_64& rng);
  /// With the body model: the (candidate, movement time) most likely to be touching goal `goal`
  /// `deadline_s` after the command, its command corrected for the deadline, its success
  /// estimated with fresh draws. Without: the first candidate at the fastest movement time.
  ReachPlan Plan(const Eigen::Vector2d& start, int goal, double deadline_s, bool use_body_model,
                 std::mt19937_64& rng);
  /// Estimated P(success) of a given command: the mean GoalProbability over `n` draws of the
  /// touch at the deadline (body model).
  double EstimateSuccess(const Eigen::Vector2d& start, const Eigen::Vector2d& command, double movement_time_s,
                         double deadline_s, int goal, int n, std::mt19937_64& rng);
  /// The same with the body model's calibrated draws (SampleCalibratedPositionsAtDeadline): what
  /// the robot reports as its chance of success.
  double EstimateCalibratedSuccess(const Eigen::Vector2d& start, const Eigen::Vector2d& command,
                                   double movement_time_s, double deadline_s, int goal, int n, std::mt19937_64& rng);

  const ImitationOptions& options() const { return options_; }
  double min_movement_time_s() const { return t_min_; }
  const engine::BodyModel& body_model() const { return body_; }
  /// EstimateCalibratedSuccess (and so each plan's success) passes through `r` if given
  /// (not owned; it must outlive the planner's use of it).
  void set_recalibration(const SuccessRecalibration* r) { recalibration_ = r; }
  /// Goals known to have no candidate (EvaluateSelf's finding): Candidates returns none for them
  /// at once instead of searching again (Plan then falls back to where the goal most likely is).
  void set_without_candidates(std::vector<bool> goals) { without_candidates_ = std::move(goals); }

 private:
  double MeanGoalProbability(const std::vector<Eigen::Vector2d>& touches, int goal) const;
  /// The command as the world will play it: clamped onto the keyboard.
  Eigen::Vector2d OnKeyboard(const Eigen::Vector2d& command) const;
  /// Each component's log Bayes weight at x, log πₖ + log 𝒩(x; μ_X, Σ_XX) up to a constant, into
  /// `log_w`; returns the most responsible component's index (0 if there is none).
  std::size_t LogWeightsAt(const Eigen::Vector2d& x, std::vector<double>& log_w) const;

  const InstrumentLearner& instrument_;
  const engine::BodyModel& body_;
  double t_min_;
  ImitationOptions options_;
  engine::EntropyScorer predictor_;
  const SuccessRecalibration* recalibration_ = nullptr;
  std::vector<bool> without_candidates_;
  // Per instrument component: log πₖ − ½ log|Σ_XX|, μ_X, Σ_XX⁻¹, μ_S and B = Σ_SX Σ_XX⁻¹.
  struct Component {
    double log_weight = 0;
    Eigen::Vector2d mean_x;
    Eigen::Matrix2d precision_x;
    Eigen::VectorXd mean_s;
    Eigen::MatrixXd slope;
    Eigen::MatrixXd cov_s;  // Σ_S|X
    double trace = 0, trace2 = 0;  // tr Σ_S|X, tr Σ_S|X²
  };
  std::vector<Component> components_;
  std::vector<int> variant_of_;  // per component: the goal it is a variant of (−1: none)
};

/// Relative IOI tolerance of a variant (ImitationOptions::sound_variants): the built-in keys'
/// durations are a factor 2 apart; perception's IOI is exact to a fraction of a millisecond.
inline constexpr double kVariantIoiTolerance = 0.1;

/// One pairwise attempt.
struct PairAttempt {
  int from = 0, to = 0;     ///< Goal indices (pair from→to of G^PW).
  double estimated = -1;    ///< The robot's estimated probability of success (−1: not estimated).
  double on_time = -1;      ///< Its estimated probability of being done before the next note.
  bool success = false;     ///< Oracle: the next note was the goal's sound.
  double movement_time_s = 0;
  double time_available_s = 0;
  Eigen::Vector2d start_K = Eigen::Vector2d::Zero();    ///< The touch the reach started from.
  Eigen::Vector2d target_K = Eigen::Vector2d::Zero();   ///< The position of X(g) aimed at.
  Eigen::Vector2d command_K = Eigen::Vector2d::Zero();  ///< The goal commanded.
  Eigen::Vector2d touch_K = Eigen::Vector2d::Zero();    ///< The touch when the next note started.
  double think_s = 0;  ///< Thinking charged to the clock for the decision (s).
  /// The index, among the repetitions this Imitate call completed (its `sequences`), of the
  /// repetition the attempt belongs to; −1: none (before one began, or one left unfinished).
  int repetition = -1;
};

/// One repetition of the whole sequence: from the robot truly on the first goal, every pair in
/// turn until one fails (or the robot cannot go on) or the sequence is back on the first goal.
struct SequenceAttempt {
  int pairs_succeeded = 0;
  bool success = false;  ///< All pairs succeeded.
};

/// Plays the sequence over and over in `world` until `options.attempts` pairwise attempts were
/// made. `truth` is the demonstrated sequence (oracle only, to score attempts). The models are
/// not changed. If `sequences` is given, it receives the repetitions of the whole sequence.
/// `on_note`, if given, sees every note as it begins (what the robot plays, attempt or not).
/// `recalibration`, if given, recalibrates each plan's estimated success.
std::vector<PairAttempt> Imitate(SimWorld& world, const InstrumentLearner& instrument, const engine::BodyModel& body,
                                 const std::vector<sim::Sound>& truth, const ImitationOptions& options,
                                 std::mt19937_64& rng, std::vector<SequenceAttempt>* sequences = nullptr,
                                 const std::function<void(const Beat&)>& on_note = {},
                                 const SuccessRecalibration* recalibration = nullptr);

/// Body learning by practice (paper §IV-B: "reaching movements associated with the goals that it
/// needed to imitate"): `reaches` reaches of the sequence in the event clock, each from where the
/// robot is to a position of X(next goal), perturbed by up to `perturbation_m` (so the model
/// knows the commands a correction will send) with a movement time drawn from those that fit,
/// or, for `options.rehearsal_share` of them once `options.rehearse_after` are learnt, planned
/// exactly as imitation would (ReachPlanner::Plan with the body model so far). Each reach teaches both parts of the body model: where and when it ended (eq. 7) and where it
/// was when the next note started. `on_sample`, if given, is called after each reach was learnt
/// (with both samples); returning false stops the practice.
inline constexpr double kPracticePerturbationM = 0.025;
using PracticeObserver = std::function<bool(const engine::BodySample&, const engine::DeadlineSample&)>;
void PracticeBody(SimWorld& world, const InstrumentLearner& instrument, engine::BodyModel& body, int reaches,
                  const ImitationOptions& options, std::mt19937_64& rng, double perturbation_m = kPracticePerturbationM,
                  const PracticeObserver& on_sample = {});
/// The same, and the robot keeps learning its instrument model from what it hears while it
/// practises: every event becomes a sample (the touch at its onset, its perceived sound), as in
/// exploration, and the planner follows the model as it changes. The practice reaches aim at the
/// goals' regions, so a region the model has wrong (a key that does not produce the goal) is
/// heard for what it is and corrected. The robot hears what perception completed by each onset
/// and does not wait for more (Hearing::kSoFar), so its reaches start when imitation's would.
/// If `forecasts` is given, it receives, for every practice reach whose next note was heard, the
/// success the robot forecast for it (EstimateCalibratedSuccess, before learning from it) and
/// whether the note it heard was the goal: what SuccessRecalibration::Fit learns from.
/// `on_heard`, if given, sees every event practice heard: the instrument sample it learnt from it
/// and, for a practice reach into it, the forecast resolved by it (what a journal must keep to
/// rebuild both the instrument model and the recalibration).
struct PracticeHeard {
  int event = 0;                         ///< The event's index in the clock.
  bool learnt = false;                   ///< An instrument sample was learnt from it:
  Eigen::Vector2d x_K = Eigen::Vector2d::Zero();  ///< the touch at its onset,
  Eigen::VectorXd sound;                 ///< and S as heard.
  std::optional<SuccessForecast> forecast;
};
using PracticeHearingObserver = std::function<void(const PracticeHeard&)>;
void PracticeBodyAndInstrument(SimWorld& world, InstrumentLearner& instrument, engine::BodyModel& body, int reaches,
                               const ImitationOptions& options, std::mt19937_64& rng, double perturbation_m = kPracticePerturbationM,
                               const PracticeObserver& on_sample = {}, std::vector<SuccessForecast>* forecasts = nullptr,
                               const PracticeHearingObserver& on_heard = {});

/// Fig. 15: per run, explore, learn the body model, then imitate without and with it.
struct ImitationExperimentOptions {
  ExperimentOptions common;
  int body_reaches = 300;
  engine::BodyModelOptions body = LabBodyModelOptions();
  ImitationOptions imitation;
  /// Draws per pair of the self-evaluation (0: none).
  int self_evaluation_draws = 40;
  /// Body practice also teaches the instrument model (PracticeBodyAndInstrument).
  bool practice_learns_instrument = true;
  /// The self-evaluation and imitation's estimates pass through the SuccessRecalibration learnt
  /// from practice's forecasts (needs practice_learns_instrument: only then is the next note heard).
  bool recalibrate = true;
};

struct ImitationRun {
  int run = 0;
  std::uint64_t seed = 0;
  std::vector<PairAttempt> without, with;
  std::vector<SequenceAttempt> sequences_without, sequences_with;
  /// The robot's self-evaluation (models alone) just before imitating with the body model.
  SelfEvaluation self;
  /// Practice's forecasts and what was heard (empty unless practice learnt the instrument).
  std::vector<SuccessForecast> practice_forecasts;
};

/// The runs SelectedRuns(options.common) names, in that order (all of them unless run_indices is
/// given: a shard's, `--shard I/N`); run r uses world seed RunSeed(seed, r) whichever runs are
/// computed with it.
std::vector<ImitationRun> RunImitationExperiment(const ImitationExperimentOptions& options, const ProgressFn& progress = {});

struct TeachingRunOptions;
/// The teaching run of run `run` of an imitation experiment (world seed RunSeed(seed, run)).
TeachingRunOptions TeachingOptions(const ImitationExperimentOptions& options, int run);

}  // namespace notereach::lab
