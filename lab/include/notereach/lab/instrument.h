#pragma once

#include <Eigen/Core>
#include <functional>
#include <optional>
#include <random>
#include <vector>

#include "notereach/engine/active_learning.h"
#include "notereach/engine/incremental_gmm.h"
#include "notereach/engine/plateau_detector.h"
#include "notereach/lab/world.h"

namespace notereach::lab {

/// How a new component of the instrument model is scaled in S.
enum class SoundScale {
  /// Every S dimension gets σ_S = ε / √χ²_D(q) (ε of eqs. 5–6, D = 2 + |S|, q the novelty
  /// quantile): at its own position a fresh component's novelty region in S is the ε-ball, so a
  /// sample whose sound the robot would not call the same (err ≥ ε) starts a component of its own
  /// instead of joining it. Default.
  kFromGoals,
  /// scale_bof for each BoF entry and kIoiWeight · scale_ioi_s for the IOI, whatever the goals
  /// (before issue 12: two keys of one note whose lengths differ by 0.5 s were 3.3 σ apart in
  /// the IOI, d² ≈ 11 + a few for x, far inside χ²₂₃(0.95) ≈ 35, and shared one component).
  kFixed,
};

/// How the estimated precision (§IV-D) scores a draw x of p(X|S=g).
enum class PrecisionEstimate {
  /// [err(ŝ(x), g) < ε] with ŝ(x) the sound the robot heard at its touch nearest to x (its own
  /// plucks, never the oracle): eq. (4)'s "most likely sound at x" predicted from experience by
  /// the nearest neighbour instead of by the mixture. Keys are rectangles and the mixture's
  /// Gaussians spill over their borders (11–19 mm): under the mixture, the neighbours' components
  /// hold ~12 % of the responsibility inside the goal's key, and the estimate falls behind the
  /// real precision as data grows. Default (issue 12, seventh round).
  kNearestPluck,
  /// P(err(S, g) < ε | x) under the model's p(S|x) (EntropyScorer::ProbabilityNear): where a key
  /// sounds two ways to the robot (a note whose perceived sound has two variants across plucks),
  /// the share of the way that matches the goal (issue 12, second to sixth rounds).
  kExpected,
  /// [err(ŝ(x), g) < ε] with ŝ(x) of eq. (4): all or nothing by the single most likely sound
  /// (before issue 12: 0 for a goal whose key mostly sounds the other variant, real precision 0.85).
  kPredicted,
  /// [x lies where the robot has heard g] (EntropyScorer::WhereHeard): inside the X-novelty region
  /// of a component whose mean sound is within ε of g.
  kWhereHeard,
};

/// One sample learnt: where the robot touched (X) and what it heard (S).
struct HeardSample {
  Eigen::Vector2d x_K;
  Eigen::VectorXd sound;
};

/// How the instrument model M_INST = p(X, S) is learnt and explored (paper §III-D, §III-F, §IV-A).
/// X is the touch position in the keyboard frame the table reports (metres);
/// S = [BoF, kIoiWeight · IOI] (bag_of_features.h).
struct InstrumentOptions {
  engine::Strategy strategy = engine::Strategy::kPrior;
  /// Candidates scored per decision (deterministic budget). 0 uses `think_s` of wall time instead
  /// (anytime, charged to the simulated clock: not reproducible bit for bit).
  int candidates = 300;
  /// Simulated seconds charged for a decision in deterministic mode (the robot thinks while the
  /// note plays; the reach can only start after).
  double think_s = 0.05;
  /// Algorithm 1's budget from the time left (paper Fig. 10): each decision may think, in wall
  /// time, for what is left of the note before its reach must start,
  ///   event end − now − the controller's min movement time − reach_margin_s
  /// (never below auto_budget_floor_s), and the elapsed time is charged to the clock. `candidates`
  /// still caps the count if > 0 (0: no cap). Off by default (deterministic candidates: runs
  /// reproduce bit for bit); thinking longer leaves faster, less accurate reaches.
  bool auto_budget = false;
  /// The least an auto budget thinks (s), even when the note has no time left. Default 5 ms: a
  /// few candidates.
  double auto_budget_floor_s = 0.005;
  /// Softmax temperature of Algorithm 1 (nats).
  double temperature = 0.01;
  /// Weights of p(X|S=g). Default kClampedRange (issue 12): §IV-A's linear map (kCompressedRange)
  /// flattened p(X|S=g) over other keys once tight components had spread the log-likelihoods
  /// over thousands of nats, and real precision fell as data grew.
  engine::WeightOptions weights{.mapping = engine::WeightMapping::kClampedRange};
  /// How a new component's sound scale is set (see SoundScale).
  SoundScale sound_scale = SoundScale::kFromGoals;
  /// Initial standard deviations of a new component: position (m), and with SoundScale::kFixed
  /// each BoF entry and the IOI (s).
  double scale_x_m = 0.015;
  double scale_bof = 0.3;
  double scale_ioi_s = 0.15;  // in seconds (×kIoiWeight in S)
  double novelty_quantile = 0.95;
  /// Pruning of the instrument model (IncrementalGmmOptions): a key heard once is knowledge,
  /// not noise, so the default keeps every component (0 disables pruning).
  std::int64_t prune_min_age = 0;
  /// Time kept free at the end of a note when timing a reach (s).
  double reach_margin_s = 0.05;
  /// ε of eqs. (5)–(6) as a fraction of the smallest distance between two different goals.
  double epsilon_fraction = 0.5;
  /// ŝ(x) of eq. (4) (exploration's simulated updates, the estimated precision, imitation).
  engine::SoundPrediction sound_prediction = engine::SoundPrediction::kMostResponsible;
  /// How EstimatedPrecision scores a draw.
  PrecisionEstimate estimate = PrecisionEstimate::kNearestPluck;
  /// Looks for goals no component sounds like yet (engine::GoalSearch with radius ε): until one
  /// is heard, p(X|S=g) is the flat prior and uncharted positions may reveal it. Beyond the paper
  /// (issue 12: without it a goal that is never heard early is never looked for).
  bool search_goals = true;
  double search_share = 0.5;
  /// If true (default), SampleGoal (acting, evaluation) also gives an undiscovered goal the flat
  /// prior; false: only exploration's decisions (Choose) see the search (`--goal-search explore`).
  bool search_in_sampling = true;
  /// Exploration scores an aim at the touch its past reaches predict (engine::ReachMemory), not at
  /// the aim itself. Beyond the paper (issue 12: at corners the arm never reaches, Algorithm 1
  /// aimed there again and again). Off by default (the paper's touch = aim): it raises late
  /// precision on the development worlds but slowed the first 60 samples of the short strategies
  /// check (README, third round).
  bool predict_touch = false;
  /// Exploration's goal search averages how new a position sounds over where a reach aimed there
  /// may touch: the aim plus each of the last `landing_misses` misses (touch − aim) of its reaches
  /// (engine::GoalSearch::landing). Beyond the paper (issue 12, ninth round; `--landing-novelty`).
  bool landing_novelty = false;
  int landing_misses = 16;
  /// A reach that would get less than reach_ahead_factor × the controller's least movement time
  /// (sim::ControllerOptions::min_movement_time_s) before the next onset is planned for the
  /// onset after (its time grows by the note now sounding, which sounds again at the next onset:
  /// the hand is still in the air), and no new reach is sent while one is on its way past an
  /// onset. Beyond the paper (issue 12, fourth round): exploration timed every reach to the next
  /// onset, after a 0.5 s note that left ≈ 0.4 s, the controller's least time, which it overruns
  /// (README: +0.34 s on average), so most of those reaches were still in the air at the onset and
  /// the touch was where they began; the reaches after them started late in turn. On by default
  /// since the fourth round (README: dev set and fifth test set); off is the earlier timing.
  bool reach_ahead = true;
  /// Default 2: 0.8 s with the controller's 0.4 s.
  double reach_ahead_factor = 2;
  /// engine::GoalSearch::concentration: α of the rule of succession (default 1, third round of
  /// issue 12); 0 is the second round's hard X-novelty rule (`--goal-search hard`).
  double search_concentration = 1;
  /// engine::GoalSearch::near_only: with search_goals, p(X|S=g) (exploration's scores, SampleGoal,
  /// imitation's candidates) is conditioned only on the components that sound like g (mean sound
  /// within ε). Beyond the paper (issue 12, fifth round; `--near-components off` is the paper's
  /// conditioning on every component).
  bool near_components = true;
  /// Ends exploration by itself once learning has converged (paper §IV-D, Fig. 12): after every
  /// sample the mean estimated precision over the goals (`plateau_draws` draws per goal) is fed
  /// to an engine::PlateauDetector, and Explore stops at its plateau (or at the sample cap).
  bool stop_on_plateau = false;
  engine::PlateauOptions plateau;
  int plateau_draws = 100;
  /// Scored candidates kept in each Selection (positions and scores), for display; 0 keeps none.
  int keep_candidates = 0;
};

/// The robot's instrument model and the goals it was shown.
class InstrumentLearner {
 public:
  /// `goals` are the perceived sound vectors of the demonstration. Throws on empty goals or
  /// goals of different sizes.
  InstrumentLearner(std::vector<Eigen::VectorXd> goals, const sim::Layout& layout, InstrumentOptions options = {});

  void AddSample(const Eigen::Vector2d& x_K, const Eigen::VectorXd& sound);
  /// Keeps a sample the model already holds (one restored from a snapshot) in the memory of what
  /// was heard where, without learning it again.
  void Remember(const Eigen::Vector2d& x_K, const Eigen::VectorXd& sound);
  /// Every sample learnt or remembered, in order (the nearest-pluck estimate's memory).
  const std::vector<HeardSample>& heard() const { return heard_; }
  /// Takes `from`'s model, its memory of what was heard where and (with predict_touch) of where
  /// aimed reaches touched: a learner of new goals or options, on which none of them depends
  /// (before issue 12's seventh round a new learner started with no reach memory).
  void ContinueFrom(const InstrumentLearner& from);
  /// A reach aimed at `aimed_K` touched `touched_K`: with predict_touch, Choose scores later aims
  /// at the touch this predicts for them (engine::ReachMemory, kernel width scale_x_m); without
  /// predict_touch nothing is kept.
  void NoteReach(const Eigen::Vector2d& aimed_K, const Eigen::Vector2d& touched_K);
  const engine::ReachMemory& reaches() const { return reaches_; }
  /// Replaces the model by a restored one (a snapshot); throws std::invalid_argument if its
  /// dimension is not 2 + the goals' size.
  void RestoreModel(engine::IncrementalGmm model);
  /// Algorithm 1 (or the random baseline) for the next position to explore.
  engine::Selection Choose(std::mt19937_64& rng, std::optional<std::chrono::steady_clock::time_point> deadline = {}) const;

  /// Draws n positions of p(X|S=goal i) (uniform over the keyboard while the model is empty).
  std::vector<Eigen::Vector2d> SampleGoal(int goal, int n, std::mt19937_64& rng) const;
  /// §IV-D: share of n draws of p(X|S=gᵢ) whose predicted sound ŝ(x) is within ε of gᵢ.
  double EstimatedPrecision(int goal, int n, std::mt19937_64& rng) const;
  /// ŝ(x), eq. (4); nullopt while the model is empty.
  std::optional<Eigen::VectorXd> PredictSound(const Eigen::Vector2d& x_K) const;
  /// Index of the goal nearest to `sound` if within ε (paper §IV-C), else nullopt.
  std::optional<int> IdentifyGoal(const Eigen::VectorXd& sound) const;

  const engine::IncrementalGmm& model() const { return model_; }
  /// ε of eqs. (5)–(6) for these goals: epsilon_fraction × the smallest distance between two
  /// different goals (goals closer than 0.05 are one note heard twice); 0.3 for a single goal.
  static double Epsilon(const std::vector<Eigen::VectorXd>& goals, double epsilon_fraction);
  const std::vector<Eigen::VectorXd>& goals() const { return goals_; }
  const engine::Box& workspace() const { return box_; }
  double epsilon() const { return epsilon_; }
  const InstrumentOptions& options() const { return options_; }
  /// The goal search the learner uses (radius 0 when search_goals is off).
  engine::GoalSearch goal_search() const;
  /// The goal search SampleGoal and imitation's candidates act with (none unless search_in_sampling).
  engine::GoalSearch sampling_search() const;

 private:
  InstrumentOptions options_;
  std::vector<Eigen::VectorXd> goals_;
  engine::Box box_;
  double epsilon_ = 0;
  engine::IncrementalGmm model_;
  std::vector<HeardSample> heard_;
  engine::ReachMemory reaches_;
};

/// One sample of the exploration: where the robot touched and what it heard.
struct ExplorationStep {
  int sample = 0;                 ///< 1-based count of samples learnt.
  Eigen::Vector2d x_K;            ///< The touch (the robot's X).
  Eigen::VectorXd sound;          ///< S heard.
  sim::Sound truth;               ///< Oracle: what really sounded.
  engine::Selection selection;    ///< The decision made during this event.
  Reach reach;                    ///< The reach towards the chosen position.
  /// With stop_on_plateau: the mean estimated precision after this sample, and whether the
  /// plateau detector has fired (exploration ends after this sample). −1 / false otherwise.
  double estimated_precision = -1;
  bool plateau = false;
};

/// Wall time an auto-budget decision may think (InstrumentOptions::auto_budget), from the clock
/// now: max(event_end_s − now_s − min_movement_time_s − reach_margin_s, auto_budget_floor_s).
double AutoBudgetS(const InstrumentOptions& options, double event_end_s, double now_s, double min_movement_time_s);

/// Runs exploration in `world` until `samples` samples are learnt (one per event: the touch at
/// an event's start, paired with that event's sound once the next one has begun), or, with
/// `stop_on_plateau`, until the learning progress has died down. Calls `on_sample` after each
/// learnt sample; if it returns false, stops early. Returns the samples learnt.
int Explore(SimWorld& world, InstrumentLearner& learner, int samples,
             const std::function<bool(const ExplorationStep&)>& on_sample);

/// Oracle-side real precision of goal i (paper §IV-A): the share of n draws of p(X|S=gᵢ) that lie
/// in a key producing `truth`.
double RealPrecision(const InstrumentLearner& learner, int goal, const sim::Sound& truth,
                     const sim::Oracle& oracle, int n, std::mt19937_64& rng);

}  // namespace notereach::lab
