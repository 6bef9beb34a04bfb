#pragma once

#include <chrono>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "notereach/engine/gaussian_mixture.h"
#include "notereach/engine/incremental_gmm.h"

namespace notereach::engine {

/// Scores candidate positions by the expected decrease of the predictive entropy bound
/// H(X|S=G) after a *simulated* update of the instrument model with (x, ŝ(x)) (eq. 14,
/// Algorithm 1, lines 9–10), without copying the model: only the components the sample would
/// change are recomputed, from caches built once per decision.
///
/// The model's dimensions split into positions X (`x_dims`, strictly ascending) and sounds S (the
/// rest, ascending); goals are vectors over S.
///
/// How a goal set combines: p(X|S=G) is the uniform mixture (1/|G|) Σ_g p(X|S=g) (the
/// distribution eq. 15 draws candidates from). Eq. (13) applied to that |G|·N-component mixture
/// gives H(X|S=G) ≤ log|G| + (1/|G|) Σ_g H̄(X|S=g): the mean of the per-goal bounds plus a
/// constant. Each p(X|S=g) is weighted as `weights` says (§IV-A normalisation by default).
///
/// The simulated update follows IncrementalGmm::Update exactly (novelty test, posteriors,
/// skipping of negligible posteriors, pruning) except that it leaves out the periodic
/// refactorisation, which changes results only at round-off level unless the variance floor
/// binds. Not thread-safe (it owns scratch space); use one scorer per thread.
/// An axis-aligned box of positions (the robot's safe workspace), over the X dimensions.
struct Box {
  Vector lower, upper;
  /// Throws std::invalid_argument unless sizes match, entries are finite and lower < upper.
  void Validate(int dim) const;
  bool Contains(const Vector& x) const;
  Vector Clamp(const Vector& x) const;
};

/// Goals the model has not heard yet (beyond the paper; issue 12). §IV-A conditions p(X|S=g) on g
/// however far every component's sound is from it, so a goal no key has sounded like yet is looked
/// for where the least-far component is — a key that sounds otherwise — and sampling there only
/// makes that belief tighter (the entropy of eq. 14 rewards confidence, not being right). With a
/// radius, a goal is *discovered* once some component's mean sound lies within it (the ε of
/// eqs. 5–6: the robot would call that sound the goal); until then p(X|S=g) is the flat prior over
/// the workspace, and the simulated update of a position no component covers in X counts, with
/// probability `share`, as hearing one of the undiscovered goals there.
struct GoalSearch {
  double radius = 0;   ///< 0: off (the paper's model: every goal is conditioned on as it is).
  double share = 0.5;  ///< In (0, 1]: split evenly among the undiscovered goals.
  /// How likely a position is to sound like nothing heard yet. 0 (default): certain where x lies
  /// outside every component's X-novelty region (d²_X above the χ² quantile), never elsewhere.
  /// > 0: a rule of succession on the evidence, p_new(x) = α / (α + n(x)) with n(x) =
  /// Σₖ spₖ exp(−½ ‖(x − μ_X,k) / σ₀‖²), σ₀ the initial X scale: the plucks heard near x, each
  /// component's counted at its mean. The hard rule's regions (and a kernel of each component's
  /// own covariance) reach over the neighbouring keys, so a key whose neighbours were heard
  /// counted as charted and was never tried (issue 12).
  double concentration = 0;
  /// If true (with a radius), p(X|S=g) is conditioned only on the components whose mean sound lies
  /// within the radius of g: the ones that sound like g (the rule of DiscoveredGoals). Off: on
  /// every component, as §IV-A does. Beyond the paper (issue 12, fifth round): in 40-D the goal's
  /// likelihood is lower under a tight, well-learnt component of g's key than under a fresh broad
  /// one of another key, so a single pluck elsewhere took the whole weight of p(X|S=g) and the
  /// goal's precision fell from about 0.9 to 0 for good.
  bool near_only = false;
  /// Where a reach aimed at x may touch (beyond the paper; issue 12, ninth round): misses
  /// (touch − aim) of past reaches. Empty (default): the touch is the aim. Else, with
  /// concentration > 0, p_new is the mean of p_new(x + mᵢ) (clamped into the workspace) over
  /// these misses: an aim whose touch may land on a key already heard is less likely to sound
  /// new. Without a body model most misses are about a centimetre, and a quarter of the aims at
  /// an uncharted key touched one heard before (README).
  std::vector<Vector> landing;
  /// The radius p(X|S=g) keeps components within: `radius` with near_only, else 0 (every component).
  double near_radius() const { return near_only ? radius : 0.0; }
};

/// True for each goal that some component's mean sound (over the S dimensions, the complement of
/// `x_dims`) lies within `radius` of; all true if radius is 0.
std::vector<char> DiscoveredGoals(const IncrementalGmm& model, const Indices& x_dims,
                                  const std::vector<Vector>& goals, double radius);

/// p(X|S=g) with `weights`. With near_radius > 0, over the components whose mean sound lies within
/// near_radius of g only (GoalSearch::near_only), and nullopt if there is none; with 0, over every
/// component (§IV-A). Throws std::invalid_argument on an empty model or a goal of the wrong size.
std::optional<GaussianMixture> GoalConditional(const IncrementalGmm& model, const Indices& x_dims,
                                               const Vector& goal, const WeightOptions& weights,
                                               double near_radius = 0);

class EntropyScorer {
 public:
  /// Throws std::invalid_argument if the model is empty, x_dims are invalid or not ascending,
  /// or a goal has the wrong size or non-finite entries. Copies what it needs from `model`.
  /// With `search` on, `workspace` is the box whose flat prior stands for an undiscovered goal.
  EntropyScorer(const IncrementalGmm& model, Indices x_dims, std::vector<Vector> goals,
                WeightOptions weights = {},
                SoundPrediction prediction = SoundPrediction::kMostResponsible,
                GoalSearch search = {}, const Box* workspace = nullptr);

  /// H̄(X|S=G) of the model as it is.
  double entropy() const { return entropy_; }
  /// ŝ(x), eq. (4), over the S dimensions (same rule as PredictOutput).
  Vector PredictSound(const Vector& x);
  /// P(err(S, g) < ε | x) under the model's predictive p(S|x) = Σₖ wₖ(x) N(S; mₖ(x), ·), each
  /// component's conditional taken at its mean mₖ(x): Σₖ wₖ(x) [‖mₖ(x) − g‖ < ε] with wₖ(x) the
  /// X-marginal responsibilities. Where one position sounds two ways (a note whose perception has
  /// two variants), this is the share of the way that matches g, where ŝ(x) gives all or nothing.
  double ProbabilityNear(const Vector& x, const Vector& g, double epsilon);
  /// True if x lies inside the X-novelty region (d²_X within the χ²_{d_X} quantile of the novelty
  /// test) of a component whose mean sound is within ε of g: x is where the robot has heard g.
  bool WhereHeard(const Vector& x, const Vector& g, double epsilon);
  /// H̄(X|S=G) after a simulated update with the joint sample (x, s).
  double EntropyAfter(const Vector& x, const Vector& s);
  /// entropy() − EntropyAfter(x, ŝ(x)): expected decrease of predictive entropy. With a goal
  /// search and undiscovered goals, at a position no component covers in X (d²_X above the χ²
  /// quantile of the novelty test for every component) the expectation also takes the outcomes
  /// "one of the undiscovered goals sounds here" (GoalSearch::share).
  double Score(const Vector& x);

  int dim_x() const { return dim_x_; }
  int dim_s() const { return dim_s_; }
  int num_goals() const { return static_cast<int>(goals_.size()); }
  /// Components whose exact joint Mahalanobis distance the last call had to compute (the rest
  /// were ruled out by the bound d² ≥ d²_X + ‖s − E[S|x]‖² / tr(Σ_S|X)).
  int last_exact_evaluations() const { return last_exact_; }
  /// Components the last simulated update changed.
  int last_touched() const { return last_touched_; }

 private:
  // Everything one component contributes, in the permuted order [X, S].
  struct Cache {
    Vector mean;         // μ, permuted
    Matrix precision;    // Λ, permuted
    double log_det = 0;  // log|Σ|
    double support = 0;
    double log_support = 0;
    std::int64_t created_at = 0;
    Matrix sxx_inv;      // (Σ_XX)⁻¹
    double log_det_sxx = 0;
    Matrix b;            // Σ_SX Σ_XX⁻¹: conditional mean of S moves by b (x − μ_X)
    double inv_trace_cond = 0;  // 1 / tr(Σ_S|X): λ_min(Λ_SS) ≥ this
    Matrix ps;           // (Σ_SS)⁻¹ = Λ_SS − Λ_SX Λ_XX⁻¹ Λ_XS (Schur complement)
    double log_det_ss = 0;
    double h = 0;        // ½ (d_X log 2πe + log|Σ_X|S|)
    std::vector<char> near;  // |G|: p(X|S=g) may use this component (GoalSearch::near_only)
    Matrix r;            // d_S × |G|: P_S (g − μ_S)
    Vector q;            // |G|: (g − μ_S)ᵀ P_S (g − μ_S)
    Vector a;            // |G|: log sp − ½ (d_S log 2π + log|Σ_SS| + q)
  };
  void ScreenX(const Vector& x);
  int BestForSound() const;
  double EntropyFromTerms(int count, const std::vector<char>& discovered);
  bool Near(const Vector& mean_s, std::size_t goal) const;
  // Row `row` of the terms gets component k's cached a, near flags and h.
  void RestoreTerms(std::size_t row, std::size_t k);

  Indices x_dims_, s_dims_;
  int dim_x_ = 0, dim_s_ = 0, dim_ = 0;
  std::vector<Vector> goals_;
  GoalSearch search_;
  double log_volume_ = 0;           // log of the workspace box's volume (an undiscovered goal's H)
  Box workspace_;                   // with a goal search: where a landing is clamped
  double NewAt(const Vector& x) const;  // p_new(x) of the rule of succession
  double x_novelty_threshold_ = 0;  // χ²_{d_X} quantile: a position no component covers
  std::vector<char> discovered_, discovered_after_;
  int undiscovered_ = 0;
  WeightOptions weights_;
  SoundPrediction prediction_ = SoundPrediction::kMostResponsible;
  IncrementalGmmOptions options_;
  double novelty_threshold_ = 0;
  std::int64_t num_samples_ = 0;
  std::vector<Cache> caches_;
  double entropy_ = 0;
  // New-component constants (diagonal initial covariance, permuted order).
  Vector init_var_;
  double new_log_det_ = 0, new_h_ = 0, new_log_det_s_ = 0;
  // Scratch.
  std::vector<double> d2x_, upper_, log_resp_, exact_d2_, log_p_, gamma_;
  std::vector<char> exact_known_;
  Matrix terms_a_;  // (N+1) × |G|
  Eigen::Matrix<char, Eigen::Dynamic, Eigen::Dynamic> terms_near_;  // (N+1) × |G|
  std::vector<double> terms_h_, terms_support_, weights_scratch_, log_w_scratch_;
  std::vector<int> terms_source_;
  Vector z_, e_, tmp_, es_, v_, mean_s_;
  int last_exact_ = 0, last_touched_ = 0;
};

/// How candidates are drawn (paper §IV-A, Fig. 6).
enum class Strategy {
  kRandom,     ///< Baseline: one draw of p(X|S=G), no scoring ("no active learning").
  kPrior,      ///< Candidates uniform over the workspace box, eq. (16) ("uniform sampling").
  kPosterior,  ///< Candidates drawn from p(X|S=G), eq. (15) ("conditional sampling").
};
/// "random" | "prior" | "posterior"; throws std::invalid_argument otherwise.
Strategy ParseStrategy(const std::string& name);
std::string ToString(Strategy strategy);


/// Where a reach aimed at x lands, learnt from the reaches made so far (beyond the paper: Algorithm 1
/// assumes the touch is the aim, but at the keyboard's corners the arm stops centimetres short, and
/// a simulated update at an aim it never reaches rewards aiming there for ever). Nadaraya–Watson
/// regression of the miss (touch − aim) with a Gaussian kernel of width `scale`, shrunk towards no
/// miss by a prior weight of kPriorWeight: far from every past aim the touch is predicted at the aim.
class ReachMemory {
 public:
  static constexpr double kPriorWeight = 0.1;
  /// Throws std::invalid_argument unless scale is positive and finite.
  explicit ReachMemory(double scale);
  /// Throws std::invalid_argument for non-finite or mismatched positions.
  void Add(const Vector& aim, const Vector& touch);
  Vector PredictTouch(const Vector& aim) const;
  int size() const { return static_cast<int>(aims_.size()); }
  /// touch − aim of every reach, in order.
  const std::vector<Vector>& misses() const { return misses_; }

 private:
  double inv_two_var_;
  std::vector<Vector> aims_, misses_;
};

/// Budget and selection settings for one decision of Algorithm 1.
struct SelectionOptions {
  Strategy strategy = Strategy::kPrior;
  /// Softmax temperature on scores (nats); smaller is greedier. Default 0.01: a candidate whose
  /// entropy decrease is 0.05 nats below the best is e⁵ ≈ 150× less likely.
  double temperature = 0.01;
  /// At most this many candidates (0: no count limit).
  int max_candidates = 0;
  /// Stop scoring at this instant (anytime). At least one of the two budgets must be set.
  std::optional<std::chrono::steady_clock::time_point> deadline;
  /// Keep at most this many scored candidates (positions and scores) in the result, for display.
  int keep_candidates = 0;
  WeightOptions weights;
  /// ŝ(x) of the simulated update (x, ŝ(x)).
  SoundPrediction prediction = SoundPrediction::kMostResponsible;
  /// Undiscovered goals (off by default: the paper's model).
  GoalSearch search;
  /// If set, active strategies score a candidate aim x at the touch predicted for it (clamped into
  /// the box); the chosen position is still the aim. Null (default): touch = aim, as in the paper.
  const ReachMemory* reaches = nullptr;
};

struct Selection {
  Vector position;             ///< The chosen position (inside the box).
  int candidates_scored = 0;   ///< How many candidates were scored within the budget.
  double score = 0;            ///< Entropy decrease of the chosen candidate (0 for kRandom).
  double entropy = 0;          ///< H̄(X|S=G) before the decision (0 for an empty model).
  std::vector<Vector> candidates;  ///< The first keep_candidates scored candidates.
  std::vector<double> scores;
  double elapsed_s = 0;        ///< Wall time spent.
};

/// Draws a position from p(X|S=G) (uniform over the box while the model is empty). Draws outside
/// the box are redrawn up to 16 times, then clamped into it.
class GoalSampler {
 public:
  /// A goal that DiscoveredGoals(…, discovery_radius) calls undiscovered is drawn from the flat
  /// prior over the box (GoalSearch); with near_only, a discovered one from GoalConditional(…,
  /// discovery_radius).
  GoalSampler(const IncrementalGmm& model, const Indices& x_dims, const std::vector<Vector>& goals,
              Box box, const WeightOptions& weights, double discovery_radius = 0,
              bool near_only = false);
  Vector Draw(std::mt19937_64& rng) const;

 private:
  Box box_;
  Vector UniformDraw(std::mt19937_64& rng) const;
  std::vector<std::optional<MixtureSampler>> samplers_;  // one per goal (none: flat prior); empty while the model is empty
};

/// err(s_a, s_b) = ‖s_a − s_b‖, eq. (6): how far apart two sound vectors are.
double SoundError(const Vector& a, const Vector& b);

/// X(s) of eq. (5): positions drawn from p(X|S=s) whose predicted sound ŝ(x) (eq. 4) lies within
/// `epsilon` of s. Draws until `n` are accepted or `max_draws` were made. With near_radius > 0,
/// p(X|S=s) is GoalConditional(…, near_radius): none is drawn if no component sounds like s.
struct FilteredPositions {
  std::vector<Vector> positions;  ///< Accepted draws, in draw order.
  int draws = 0;                  ///< Draws made (acceptance rate = positions.size() / draws).
};
/// Throws std::invalid_argument on an empty model, bad sizes, n < 0, epsilon < 0 or NaN.
FilteredPositions SampleFilteredPositions(const IncrementalGmm& model, const Indices& x_dims,
                                          const Vector& sound, int n, double epsilon,
                                          int max_draws, std::mt19937_64& rng,
                                          const WeightOptions& weights = {},
                                          SoundPrediction prediction = SoundPrediction::kMostResponsible,
                                          double near_radius = 0);

/// Algorithm 1: chooses the next position to explore. Scores candidates until the budget runs
/// out, then picks one by softmax over scores with the given temperature (Gumbel-max, so no
/// candidate needs to be stored). Throws std::invalid_argument on bad options or inputs.
Selection SelectNextPosition(const IncrementalGmm& model, const Indices& x_dims,
                             const std::vector<Vector>& goals, const Box& box,
                             const SelectionOptions& options, std::mt19937_64& rng);

}  // namespace notereach::engine
