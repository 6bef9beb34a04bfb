#pragma once

// The body model of paper §III-E: what the robot knows about its own reaching errors.
//
// A reach is commanded as "go from xⁱ to xᵍ in T seconds"; the robot then observes where it
// actually touched the table, xʳ, and how long it took, t̂. The model learns the joint density
// of the errors and the command, eq. (7),
//   M_BODY = p(ΔX, Δt, Xⁱ, Xᵍ, T),   ΔX = xʳ − xᵍ,  Δt = t̂ − T,
// as an incremental GMM over z = [ΔX (2), Δt (1), Xⁱ (2), Xᵍ (2), T (1)], and answers the
// questions of §IV-C and §IV-E: where will a command land (eqs. 8, 10), will it be done in time
// (eqs. 9, 11), and which command lands on a given target (Fig. 13). All positions are in the
// robot's frame as the robot knows it (its touch sensor), in metres; times in seconds.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <random>
#include <vector>

#include "notereach/engine/gaussian_mixture.h"
#include "notereach/engine/incremental_gmm.h"

namespace notereach::engine {

/// One reach, as the robot observed it.
struct BodySample {
  Eigen::Vector2d start = Eigen::Vector2d::Zero();  ///< xⁱ: fingertip when the command was sent.
  Eigen::Vector2d goal = Eigen::Vector2d::Zero();   ///< xᵍ: commanded goal.
  double movement_time_s = 0;                       ///< T: commanded movement time (> 0).
  Eigen::Vector2d reached = Eigen::Vector2d::Zero();  ///< xʳ: where the touch sensor saw the tip.
  double time_s = 0;                                  ///< t̂: actual time from command to done.

  Eigen::Vector2d position_error() const { return reached - goal; }  ///< ΔX = xʳ − xᵍ.
  double time_error_s() const { return time_s - movement_time_s; }   ///< Δt = t̂ − T.
};

/// Where a reach had brought the fingertip when a deadline came (the next note's onset, when the
/// key under the fingertip sounds), whether the arm was at rest by then or still moving.
struct DeadlineSample {
  Eigen::Vector2d start = Eigen::Vector2d::Zero();  ///< xⁱ: fingertip when the command was sent.
  Eigen::Vector2d goal = Eigen::Vector2d::Zero();   ///< xᵍ: commanded goal.
  double movement_time_s = 0;                       ///< T: commanded movement time (> 0).
  double deadline_s = 0;  ///< τ: from sending the command until the deadline (> 0).
  Eigen::Vector2d touch = Eigen::Vector2d::Zero();  ///< x^τ: the touch reported at the deadline.

  Eigen::Vector2d position_error() const { return touch - goal; }  ///< ΔX^τ = x^τ − xᵍ.
};

/// The incremental-GMM options used by default for the 8-D joint z of eq. (7), sized for a
/// keyboard workspace of about 28 × 12 cm, reaching errors of a few mm to 2 cm, time errors of a
/// few tenths of a second and movement times of 0.4–2 s:
///   initial_scale = [ΔX 5 mm, 5 mm | Δt 0.1 s | Xⁱ 4 cm, 4 cm | Xᵍ 4 cm, 4 cm | T 0.3 s];
///   novelty_quantile 0.95, prune_min_age 100, prune_min_support 1.5 (the IncrementalGmm
///   defaults). Smaller position scales make the model more local (it follows a faster-varying
///   error field but needs more reaches to cover the workspace); larger ones generalise sooner.
IncrementalGmmOptions DefaultBodyGmmOptions();

/// The incremental-GMM options used by default for the 8-D deadline joint
/// z^τ = [ΔX^τ (2), Xⁱ (2), Xᵍ (2), T (1), τ (1)]:
///   initial_scale = [ΔX^τ 8 mm, 8 mm | Xⁱ 4 cm, 4 cm | Xᵍ 4 cm, 4 cm | T 0.3 s | τ 0.3 s].
/// ΔX^τ is broader than the rest error ΔX: a reach still under way at its deadline is centimetres
/// short of its goal, by an amount that grows with the distance and shrinks with τ.
IncrementalGmmOptions DefaultDeadlineGmmOptions();

/// What the rest model's dims 3, 4 (eq. 7's Xⁱ) hold.
enum class BodyInputs {
  /// The start position xⁱ itself (paper eq. 7).
  kStart,
  /// The approach a = (xᵍ − xⁱ) / max(‖xᵍ − xⁱ‖, r₀) (BodyModelOptions::approach_saturation_m):
  /// the unit direction from the start to the goal, shrinking linearly to 0 for reaches shorter
  /// than r₀. Beyond the paper. A controller that stops once its estimate is within a tolerance of
  /// the goal (§IV-B: 5 mm) stops short *along the direction it came from*, by an amount that
  /// barely depends on where it came from: the error is a smooth function of (a, xᵍ, T) but a
  /// sharply non-linear one of (xⁱ, xᵍ) wherever the start is near the goal (the direction turns
  /// round), which locally linear components of Xⁱ cannot follow.
  kApproach,
};

/// Options of the body model; each default is documented with its trade-off.
struct BodyModelOptions {
  /// The learner of the 8-D joint z (its initial_scale must have 8 entries). Default
  /// DefaultBodyGmmOptions().
  IncrementalGmmOptions gmm = DefaultBodyGmmOptions();
  /// The learner of the deadline joint z^τ (8 entries). Default DefaultDeadlineGmmOptions().
  IncrementalGmmOptions deadline_gmm = DefaultDeadlineGmmOptions();
  /// The rest model's inputs besides Xᵍ and T (dims 3, 4 of z). Default kStart (eq. 7); the lab
  /// uses kApproach (LabBodyModelOptions). The deadline model always uses Xⁱ. With kApproach,
  /// gmm.initial_scale's entries 3, 4 are in units of the (dimensionless) approach.
  BodyInputs inputs = BodyInputs::kStart;
  /// r₀ of BodyInputs::kApproach: reaches shorter than this get an approach shorter than 1, so that
  /// it is continuous in xⁱ (0 when xⁱ = xᵍ). Default 1 cm, about twice the controller's 5 mm
  /// tolerance (a reach that short barely moves). Must be positive.
  double approach_saturation_m = 0.01;
  /// Prior of the time error before any reach: Δt ~ 𝒩(mean, stddev²). Default 0.1 s mean and
  /// 0.2 s standard deviation: controllers are usually a little late, and a broad prior keeps the
  /// first decisions cautious (P(on time) with a 0.3 s margin ≈ 0.84) without forbidding them.
  double prior_time_error_mean_s = 0.1;
  double prior_time_error_stddev_s = 0.2;
  /// Prior of the position error before any reach: ΔX ~ 𝒩(0, σ² I). Default σ = 1 cm, a typical
  /// calibrated-arm error; larger makes SampleEndPositions (and ProbabilityOfSuccess) more
  /// pessimistic on small targets before anything is learnt.
  double prior_position_error_stddev_m = 0.01;
  /// CorrectGoal: at most this many damped fixed-point steps. Default 50 (convergence usually
  /// takes well under 20; the cap only bounds the cost of a query).
  int correction_max_iterations = 50;
  /// CorrectGoal stops when a step moves the command by less than this. Default 10 µm, far below
  /// any reaching noise.
  double correction_tolerance_m = 1e-5;
  /// CorrectGoal damping α ∈ (0, 1]: c ← (1−α) c + α (target − E[ΔX | xⁱ, c, T]). The step
  /// contracts where every (real) eigenvalue λ of the error field's Jacobian ∂E[ΔX]/∂c satisfies
  /// |1 − α(1+λ)| < 1, i.e. −1 < λ < 2/α − 1. Default 0.5: −1 < λ < 3. α = 1 (undamped) is
  /// faster on flat fields but oscillates once λ ≥ 1. (λ ≤ −1 means c + ΔX(c) folds over and
  /// the target has no unique command.)
  double correction_damping = 0.5;
  /// CorrectGoal never moves the command farther than this from the target. Default 5 cm,
  /// beyond any error the model should learn; guards against extrapolation far from the data.
  double max_correction_m = 0.05;
  /// SampleCalibratedPositionsAtDeadline draws from the errors the model actually made: each deadline
  /// sample, before it is learnt, leaves its residual r = ΔX^τ − E[ΔX^τ | command] (the model's
  /// out-of-sample error there). A draw is E[ΔX^τ | command] + r_j with r_j picked with kernel
  /// weight w_j = exp(−½ Σ_d ((c_j,d − c_d) / h_d)²) over the command (h: the deadline GMM's
  /// initial_scale of Xⁱ, Xᵍ, T, τ), or, with probability n₀ / (n₀ + Σ w_j), a draw of the GMM
  /// conditional. n₀ = this prior count. Where reaches like the query were practised, the draws
  /// are as wrong as the model was on them (bias and heavy tails included); elsewhere the GMM
  /// speaks. Default 2. 0 or less: the GMM conditional alone.
  double deadline_residual_prior_count = 2;
  /// Recency of those residuals (beyond the paper; issue 13, sixth round). A residual is the error
  /// of the model as it was when that reach came, and a model that has learnt since errs less
  /// (prequential residuals shrink along practice). With h > 0 a residual's kernel weight is also
  /// multiplied by 2^(−age / (h · N)), age the number of deadline samples learnt after it and N
  /// how many there are: the last h·N reaches count at least half, older ones less. 0 (default):
  /// every residual counts alike (0.25 with the cross-validated kernel was better on the dev
  /// worlds and not on a fresh test set: README, issue 13's sixth round).
  double deadline_residual_half_life = 0;
  /// The kernel's bandwidths over the command are this times the deadline GMM's initial scales
  /// (beyond the paper; issue 13, sixth round) when not cross-validated. 1: the scales themselves.
  double deadline_residual_bandwidth = 1;
  /// If true, that multiple is chosen from the residuals themselves (ResidualKernel::
  /// CrossValidatedBandwidth) instead of taken from deadline_residual_bandwidth, refitted as
  /// the residuals grow by a quarter. At the GMM's scales (the default: false, multiple 1)
  /// reaches of 0.4 s that overran by 2 cm count for a plan of 0.6 s that rests within 3 mm, and
  /// on one traced dev pair the draws scattered 16 mm where the touches lay within 3; the
  /// cross-validated kernel (0.35 there) fixed that pair and the dev set's pooled scores, not a
  /// fresh test set's (README, issue 13's sixth round). Off by default.
  bool deadline_residual_cross_validate = false;
  /// Which errors the calibrated draws add (beyond the paper; issue 13, seventh round). false
  /// (default): the prequential residuals, each the error of the model as it was before that
  /// reach. true: the errors today's model makes on the same practised reaches, ΔX^τ_j −
  /// E[ΔX^τ | command_j] with the expectation of the model as it is now (in sample: the model
  /// has learnt them), recomputed after each deadline sample. The kernel that picks them is the
  /// same. A reach whose observed error is unknown (a state stored before it) keeps its
  /// prequential residual.
  bool deadline_residual_current = false;
  /// Rescales the errors the calibrated draws add by the trend of their size over practice
  /// (beyond the paper; issue 13, eleventh round). A prequential residual is the error of the
  /// model as it was then; on three traced seen runs the attempts after practice erred 2–6× less against
  /// today's model than the residuals the draws add. With this on, error j (of N) is multiplied by
  /// exp(−½ β t_j), t_j = (j + 1)/N − 1, where β is the least-squares slope of log ‖r_j‖² on t_j
  /// (ResidualKernel::TrendSlope): each residual is brought to the size the trend gives at the end
  /// of practice. Off by default.
  bool deadline_residual_trend = false;
  /// Centres the errors the calibrated draws add on their kernel-weighted mean for the query
  /// (beyond the paper; issue 13, eleventh round). A prequential residual r_j = ΔX_j − E_{j−1}[ΔX]
  /// holds the noise of reach j plus the bias the model had then, E_N − E_{j−1}, which today's
  /// expectation E_N has since learnt: added to E_N, that bias counts twice. With this on, a draw
  /// is E_N + r_k − r̄, r̄ = Σ w_j r_j / Σ w_j over the query's kernel weights: the residuals'
  /// spread without their mean. Off by default.
  bool deadline_residual_centred = false;
  /// The kernel's bandwidth over the movement time T and the deadline τ, in seconds (beyond the
  /// paper; issue 13, twelfth round). 0 (default): the deadline GMM's initial scales of T and τ
  /// (0.3 s) times the bandwidth multiple, as for the positions. That is as wide as the whole
  /// range of practice's deadlines after a short note (0.12–0.45 s, 5–95 %, in dev world 1), so the
  /// errors of reaches still in flight at their deadline widen the draws of a plan that has time
  /// to land, and the other way round. > 0: this, times the multiple, for T and τ. The lab's
  /// options set 0.1 s (lab::kLabResidualTimeScaleS).
  double deadline_residual_time_scale_s = 0;
};

/// Result of CorrectGoal, with what the iteration did.
struct GoalCorrection {
  Eigen::Vector2d command = Eigen::Vector2d::Zero();  ///< c: the goal to command.
  /// E[ΔX | xⁱ, c, T]: where c is expected to land, relative to c.
  Eigen::Vector2d expected_error = Eigen::Vector2d::Zero();
  /// ‖c + E[ΔX | xⁱ, c, T] − target‖: how far the expected landing point is from the target.
  double residual_m = 0;
  int iterations = 0;      ///< Fixed-point steps taken.
  bool converged = false;  ///< A step moved c by less than correction_tolerance_m.
};

/// How wrong the deadline model was about one reach before it learnt it (prequential).
struct DeadlineResidual {
  Eigen::Vector2d start = Eigen::Vector2d::Zero();  ///< xⁱ
  Eigen::Vector2d goal = Eigen::Vector2d::Zero();   ///< xᵍ
  double movement_time_s = 0;                       ///< T
  double deadline_s = 0;                            ///< τ
  /// ΔX^τ − E[ΔX^τ | xⁱ, xᵍ, T, τ], the expectation as the model had it before this reach.
  Eigen::Vector2d error = Eigen::Vector2d::Zero();
  /// ΔX^τ itself (the touch at the deadline minus xᵍ); NaN where unknown (a state stored before
  /// it was kept).
  Eigen::Vector2d observed = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
};

/// The kernel the calibrated draws pick residuals with (BodyModelOptions::
/// deadline_residual_prior_count): a residual's weight for a query command [xⁱ, xᵍ, T, τ] is
/// 2^(−age / (h · N)) (with a half-life share h > 0; 1 otherwise) times
/// exp(−½ Σ_d ((c_d − q_d) / (m · s_d))²), s the deadline GMM's initial scales of the command, m a
/// bandwidth multiple.
struct ResidualKernel {
  Eigen::Matrix<double, 6, 1> scales = Eigen::Matrix<double, 6, 1>::Ones();  ///< s (all > 0).
  double half_life = 0;  ///< h, a share of N; 0: no recency.
  double prior_count = 2;  ///< n₀, the weight of the draws that do not come from a residual.

  /// The command [xⁱ, xᵍ, T, τ] of a residual's reach, as the kernel compares them.
  static Eigen::Matrix<double, 6, 1> Command(const DeadlineResidual& r);
  /// The weights of residuals[0, n) for `query` with multiple m; `skip` (if < n) gets 0.
  void Weights(const std::vector<DeadlineResidual>& residuals, std::size_t n, const Eigen::Matrix<double, 6, 1>& query,
               double m, std::size_t skip, std::vector<double>& weights) const;
  /// The multiple m of `grid` whose leave-one-out predictions of residuals[0, n) score best:
  /// for up to 100 residuals j spread over [0, n), the others' residuals weighted for j's command
  /// (the prior count spread evenly over them, standing for the draws of the model itself) are a
  /// forecast of r_j, scored by the energy score E‖Y − r_j‖ − ½ E‖Y − Y′‖ (a proper score for a
  /// vector, lower is better; Gneiting & Raftery 2007). The lowest mean wins, the first of a tie.
  /// Returns 1 for n < 8 (too few residuals to tell). Throws std::invalid_argument on an empty
  /// grid, a non-positive multiple or n beyond the residuals.
  double CrossValidatedBandwidth(const std::vector<DeadlineResidual>& residuals, std::size_t n,
                                 const std::vector<double>& grid) const;
  /// The mean leave-one-out energy score of multiple m (what CrossValidatedBandwidth minimises).
  double LeaveOneOutScore(const std::vector<DeadlineResidual>& residuals, std::size_t n, double m) const;
  /// The grid the body model chooses from: 0.25, 0.35, 0.5, 0.7, 1, 1.4.
  static const std::vector<double>& DefaultGrid();
  /// The residual counts at which a cross-validating body model refits: 8, then each ⌈1.25×⌉ of
  /// the one before. The largest of them ≤ n (0 below 8).
  static std::size_t RefitPoint(std::size_t n);
  /// The least-squares slope β of log max(‖e_j‖², (0.1 mm)²) on t_j = (j + 1)/n − 1 over the
  /// errors e of residuals[0, n) (BodyModelOptions::deadline_residual_trend); 0 for n < 8.
  static double TrendSlope(const std::vector<DeadlineResidual>& residuals, std::size_t n);
};

/// The plain, copyable state of a BodyModel. Restoring it gives back a model that continues bit
/// for bit like the original. `options.gmm` must equal `gmm.options`.
struct BodyModelState {
  BodyModelOptions options;
  IncrementalGmmState gmm;
  /// The deadline model's learner; `options.deadline_gmm` must equal `deadline_gmm.options`.
  IncrementalGmmState deadline_gmm;
  /// One per deadline sample, in the order they were learnt.
  std::vector<DeadlineResidual> deadline_residuals;
};

/// M_BODY of eq. (7), learnt one reach at a time. Copyable; const queries are thread-safe.
///
/// Besides eq. (7) it learns, from the reaches that had a deadline (a note that starts whether
/// or not the arm is done), where the fingertip was at that deadline:
///   M_BODY^τ = p(ΔX^τ, Xⁱ, Xᵍ, T, τ),  ΔX^τ = x^τ − xᵍ,
/// with τ the time from the command to the deadline. When the arm is done before τ, x^τ is the
/// rest position and ΔX^τ = ΔX; when it is not, x^τ is wherever it was on its way. This is what
/// a note hears, and what a robot whose reaches overrun the note must plan with (§IV-C's time
/// filter folded into the landing distribution). Before any deadline sample, the deadline
/// queries fall back on eq. (7): ΔX^τ ~ p(ΔX | Xⁱ, Xᵍ, T).
///
/// Conditionals over the command (Xⁱ, Xᵍ, T) use Bayes weights
///   P(c_m | xⁱ, xᵍ, T) ∝ π_m 𝒩([xⁱ, xᵍ, T] | μ_m,in, Σ_m,in)
/// (Condition() with WeightMapping::kPosterior): the command space is only 5-D, so the raw
/// posteriors are meaningful and no compression (§IV-A) is wanted.
class BodyModel {
 public:
  /// Layout of z, eq. (7): z = [ΔX, Δt, Xⁱ, Xᵍ, T].
  static constexpr int kPositionError = 0;  ///< ΔX: dims 0, 1.
  static constexpr int kTimeError = 2;      ///< Δt: dim 2.
  static constexpr int kStart = 3;          ///< Xⁱ: dims 3, 4.
  static constexpr int kGoal = 5;           ///< Xᵍ: dims 5, 6.
  static constexpr int kMovementTime = 7;   ///< T: dim 7.
  static constexpr int kDim = 8;

  /// Throws std::invalid_argument if the options are inconsistent (gmm.initial_scale not 8-D,
  /// non-positive prior deviations, damping outside (0, 1], ...).
  explicit BodyModel(BodyModelOptions options = {});
  /// Restores a model; throws std::invalid_argument if the state is inconsistent.
  static BodyModel FromState(BodyModelState state);

  /// z of eq. (7) for one reach (BodyInputs::kStart).
  static Vector Joint(const BodySample& sample);
  /// The command part [xⁱ, xᵍ, T] of z (the dimensions Xⁱ, Xᵍ, T conditioned on; kStart).
  static Vector Command(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                        double movement_time_s);
  /// The approach (xᵍ − xⁱ) / max(‖xᵍ − xⁱ‖, r₀) of BodyInputs::kApproach (r₀ > 0).
  static Eigen::Vector2d Approach(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                  double saturation_m);
  /// z as this model learns it: Joint(sample) with dims 3, 4 per options().inputs.
  Vector JointOf(const BodySample& sample) const;
  /// The conditioned-on part of JointOf: [xⁱ or approach, xᵍ, T].
  Vector CommandOf(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                   double movement_time_s) const;

  /// Learns one reach. Throws std::invalid_argument, leaving the model unchanged, if any value
  /// is non-finite, movement_time_s ≤ 0 or time_s < 0.
  void Add(const BodySample& sample);

  /// Learns where one reach was at its deadline. Throws std::invalid_argument, leaving the model
  /// unchanged, if any value is non-finite or movement_time_s or deadline_s is ≤ 0.
  void AddAtDeadline(const DeadlineSample& sample);

  int num_samples() const { return static_cast<int>(gmm_.num_samples()); }
  int num_deadline_samples() const { return static_cast<int>(deadline_gmm_.num_samples()); }
  /// The deadline model's prequential residuals, one per deadline sample.
  const std::vector<DeadlineResidual>& deadline_residuals() const { return residuals_; }
  /// The kernel the calibrated draws weigh them with (from the options), and the bandwidth
  /// multiple they use now.
  ResidualKernel residual_kernel() const;
  double residual_bandwidth() const { return residual_bandwidth_; }
  /// The error the calibrated draws add for deadline sample j (< num_deadline_samples()): its
  /// prequential residual, or with deadline_residual_current today's model's error on that reach.
  /// With deadline_residual_trend, rescaled to the end of practice by the trend of their size.
  Eigen::Vector2d draw_error(std::size_t j) const;
  /// The slope β that deadline_residual_trend rescales with (0 when off).
  double residual_trend_slope() const { return residual_trend_slope_; }
  bool empty() const { return gmm_.empty(); }
  const IncrementalGmm& model() const { return gmm_; }
  const IncrementalGmm& deadline_model() const { return deadline_gmm_; }
  const BodyModelOptions& options() const { return options_; }
  BodyModelState State() const;
  /// Fingerprint of the exact state: the GMM's (IncrementalGmm::Fingerprint) mixed with the
  /// body-model options.
  std::uint64_t Fingerprint() const;

  // All queries throw std::invalid_argument on non-finite positions, movement_time_s ≤ 0 or
  // non-finite, or (where applicable) a NaN margin or n < 0.

  /// p(ΔX | Xⁱ = xⁱ, Xᵍ = xᵍ, T = t), eqs. (8) and (10): a 2-D mixture with Bayes weights
  /// P(c_m | xⁱ, xᵍ, t). Before any reach: 𝒩(0, prior_position_error_stddev_m² I).
  GaussianMixture PositionError(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                double movement_time_s) const;
  /// E[ΔX | xⁱ, xᵍ, t] = Σ_m P(c_m | ·) μ_m,ΔX|·; zero before any reach.
  Eigen::Vector2d ExpectedPositionError(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                        double movement_time_s) const;

  /// p(Δt | Xⁱ = xⁱ, Xᵍ = xᵍ, T = t), eqs. (9) and (11): a 1-D mixture with Bayes weights.
  /// Before any reach: 𝒩(prior_time_error_mean_s, prior_time_error_stddev_s²).
  GaussianMixture TimeError(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                            double movement_time_s) const;
  /// E[Δt | xⁱ, xᵍ, t].
  double ExpectedTimeError(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                           double movement_time_s) const;
  /// P(Δt ≤ margin_s | xⁱ, xᵍ, t) = Σ_m w_m Φ((margin_s − μ_m) / σ_m), the CDF of eq. (11)'s
  /// mixture (§III-E: a reach commanded with T = 0.7 s before an event due in 1 s is on time
  /// with probability P(Δt ≤ 0.3 s)). ±∞ margins give 1 and 0.
  double ProbabilityOnTime(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                           double movement_time_s, double margin_s) const;

  /// The feed-forward correction of Fig. 13 (§IV-E): the command c such that
  /// c + E[ΔX | xⁱ, c, T] ≈ target, by the damped fixed-point iteration
  ///   c₀ = target,  c ← (1−α) c + α (target − E[ΔX | xⁱ, c, T]),
  /// stopping when a step is shorter than correction_tolerance_m or after
  /// correction_max_iterations steps; the iterate with the smallest residual is returned, and
  /// ‖c − target‖ is capped at max_correction_m. Returns the target itself before any reach.
  GoalCorrection CorrectGoal(const Eigen::Vector2d& start, const Eigen::Vector2d& target,
                             double movement_time_s) const;
  /// CorrectGoal(start, target, movement_time_s).command.
  Eigen::Vector2d CorrectedGoal(const Eigen::Vector2d& start, const Eigen::Vector2d& target,
                                double movement_time_s) const;

  /// p(ΔX^τ | Xⁱ = xⁱ, Xᵍ = xᵍ, T = t, τ): where the fingertip is, relative to the commanded
  /// goal, `deadline_s` after the command. Before any deadline sample: PositionError(xⁱ, xᵍ, t).
  /// Also throws std::invalid_argument if deadline_s ≤ 0 or is not finite.
  GaussianMixture PositionErrorAtDeadline(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                          double movement_time_s, double deadline_s) const;
  /// E[ΔX^τ | xⁱ, xᵍ, t, τ].
  Eigen::Vector2d ExpectedPositionErrorAtDeadline(const Eigen::Vector2d& start,
                                                  const Eigen::Vector2d& goal,
                                                  double movement_time_s, double deadline_s) const;
  /// CorrectGoal for the deadline: the command c with c + E[ΔX^τ | xⁱ, c, T, τ] ≈ target, by the
  /// same damped iteration, stopping rule and cap. For a reach that will still be moving at τ the
  /// command lies beyond the target (the arm is aimed past it so as to be on it at τ).
  GoalCorrection CorrectGoalAtDeadline(const Eigen::Vector2d& start, const Eigen::Vector2d& target,
                                       double movement_time_s, double deadline_s) const;
  /// `n` fingertip positions at the deadline: x^τ = xᵍ + ΔX^τ, ΔX^τ ~ PositionErrorAtDeadline.
  std::vector<Eigen::Vector2d> SamplePositionsAtDeadline(const Eigen::Vector2d& start,
                                                         const Eigen::Vector2d& goal,
                                                         double movement_time_s, double deadline_s,
                                                         int n, std::mt19937_64& rng) const;

  /// `n` fingertip positions at the deadline drawn from what the model's errors were
  /// (BodyModelOptions::deadline_residual_prior_count): E[ΔX^τ] plus residuals of similar
  /// practised reaches, or GMM draws where there were none. For honest probabilities (the
  /// self-evaluation); the GMM draws of SamplePositionsAtDeadline compare commands.
  std::vector<Eigen::Vector2d> SampleCalibratedPositionsAtDeadline(const Eigen::Vector2d& start,
                                                                   const Eigen::Vector2d& goal,
                                                                   double movement_time_s,
                                                                   double deadline_s, int n,
                                                                   std::mt19937_64& rng) const;

  /// `n` expected end positions of a command (eq. 8): x̂ = xᵍ + ΔX, ΔX ~ p(ΔX | xⁱ, xᵍ, T)
  /// (the isotropic prior before any reach).
  std::vector<Eigen::Vector2d> SampleEndPositions(const Eigen::Vector2d& start,
                                                  const Eigen::Vector2d& goal,
                                                  double movement_time_s, int n,
                                                  std::mt19937_64& rng) const;

 private:
  // The conditional of the joint on the command: a mixture over [ΔX, Δt] (dims 0, 1, 2).
  GaussianMixture ErrorGivenCommand(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                    double movement_time_s, const char* what) const;
  void RefreshMixture();
  // The damped fixed-point correction of Fig. 13 for an expected-error function.
  GoalCorrection Correct(const Eigen::Vector2d& target,
                         const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& expected_error) const;

  BodyModelOptions options_;
  IncrementalGmm gmm_;
  std::optional<GaussianMixture> mixture_;  // gmm_.Mixture(), rebuilt on every Add
  IncrementalGmm deadline_gmm_;
  std::optional<GaussianMixture> deadline_mixture_;  // deadline_gmm_.Mixture()
  std::vector<DeadlineResidual> residuals_;
  // The calibrated draws' bandwidth multiple (cross-validated, or the option's).
  double residual_bandwidth_ = 1;
  // With deadline_residual_current: today's model's error on each practised reach (or its
  // prequential residual where the observed error is unknown). Empty otherwise.
  std::vector<Eigen::Vector2d> current_errors_;
  // With deadline_residual_trend: ResidualKernel::TrendSlope of the residuals; 0 otherwise.
  double residual_trend_slope_ = 0;
  void RefitResidualBandwidth();
  void RefitResidualTrend();
  void RefreshCurrentErrors();
};

/// The CDF of a univariate mixture at x: Σₖ wₖ Φ((x − μₖ) / σₖ), clamped to [0, 1]; exactly 0
/// and 1 at x = −∞ and +∞. Throws std::invalid_argument if the mixture is invalid or not 1-D, or
/// x is NaN.
double UnivariateMixtureCdf(const GaussianMixture& mixture, double x);

/// The mixture's mean Σₖ wₖ μₖ. Throws std::invalid_argument on an empty mixture.
Vector MixtureMean(const GaussianMixture& mixture);

/// §IV-C candidate filtering: the probability that commanding `command` from `start` with
/// movement time T both finishes in time and lands right,
///   P(t̂ ≤ time_budget_s) × (1/n) Σⱼ [lands_right(x̂ⱼ)],  x̂ⱼ ~ SampleEndPositions(...),
/// treating the two as independent. `time_budget_s` is the time from sending the command until
/// the reach must be done (the next event), so the margin on Δt is time_budget_s − T.
/// `lands_right` says whether a fingertip position (same frame as `command`) produces the
/// wanted outcome, e.g. whether the instrument model predicts the goal sound there. Throws
/// std::invalid_argument if n < 1, lands_right is empty, or on the inputs BodyModel rejects.
double ProbabilityOfSuccess(const BodyModel& body, const Eigen::Vector2d& start,
                            const Eigen::Vector2d& command, double movement_time_s,
                            double time_budget_s,
                            const std::function<bool(const Eigen::Vector2d&)>& lands_right, int n,
                            std::mt19937_64& rng);

}  // namespace notereach::engine
