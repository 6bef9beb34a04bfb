#include "notereach/engine/body_model.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "notereach/engine/check.h"
#include "notereach/engine/special_functions.h"
#include "internal.h"

namespace notereach::engine {
namespace {

using internal::Fail;

std::string Show(const Eigen::Vector2d& v) {
  std::ostringstream s;
  s.precision(17);
  s << "(" << v.x() << ", " << v.y() << ")";
  return s.str();
}

std::string Show(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

// z^τ = [ΔX^τ (0, 1), Xⁱ (2, 3), Xᵍ (4, 5), T (6), τ (7)]; queries condition on dims 2..7.
const Indices& DeadlineCommandDims() {
  static const Indices& dims = *new Indices{2, 3, 4, 5, 6, 7};  // never destroyed (as CommandDims)
  return dims;
}

void CheckDeadline(double tau, const char* what) {
  if (!(tau > 0) || !std::isfinite(tau)) {
    Fail(std::string(what) + ": deadline_s must be positive and finite, got " + Show(tau));
  }
}

// The dimensions of z a query conditions on: Xⁱ, Xᵍ, T.
const Indices& CommandDims() {
  // Never destroyed: a query on another thread may outlive static destruction at exit (fuzz_http:
  // an evaluation in flight when the fuzzer exited read the destroyed vector).
  static const Indices& dims = *new Indices{BodyModel::kStart, BodyModel::kStart + 1, BodyModel::kGoal,
                                            BodyModel::kGoal + 1, BodyModel::kMovementTime};
  return dims;
}

void CheckPosition(const Eigen::Vector2d& p, const char* name, const char* what) {
  if (!p.allFinite()) Fail(std::string(what) + ": " + name + " must be finite, got " + Show(p));
}

void CheckMovementTime(double t, const char* what) {
  if (!(t > 0) || !std::isfinite(t)) {
    Fail(std::string(what) + ": movement_time_s must be positive and finite, got " + Show(t));
  }
}

void CheckPositive(double v, const char* name) {
  if (!(v > 0) || !std::isfinite(v)) {
    Fail(std::string("BodyModelOptions: ") + name + " must be positive and finite, got " + Show(v));
  }
}

BodyModelOptions Validated(BodyModelOptions o) {
  if (o.gmm.initial_scale.size() != BodyModel::kDim) {
    Fail("BodyModelOptions: gmm.initial_scale has " + std::to_string(o.gmm.initial_scale.size()) +
         " entries, the body model's joint z has " + std::to_string(BodyModel::kDim));
  }
  if (o.deadline_gmm.initial_scale.size() != 8) {
    Fail("BodyModelOptions: deadline_gmm.initial_scale has " +
         std::to_string(o.deadline_gmm.initial_scale.size()) +
         " entries, the deadline joint z^τ has 8");
  }
  if (!std::isfinite(o.prior_time_error_mean_s)) {
    Fail("BodyModelOptions: prior_time_error_mean_s must be finite, got " +
         Show(o.prior_time_error_mean_s));
  }
  CheckPositive(o.prior_time_error_stddev_s, "prior_time_error_stddev_s");
  CheckPositive(o.prior_position_error_stddev_m, "prior_position_error_stddev_m");
  if (o.correction_max_iterations < 0) {
    Fail("BodyModelOptions: correction_max_iterations must be >= 0, got " +
         std::to_string(o.correction_max_iterations));
  }
  if (!(o.correction_tolerance_m >= 0) || !std::isfinite(o.correction_tolerance_m)) {
    Fail("BodyModelOptions: correction_tolerance_m must be >= 0 and finite, got " +
         Show(o.correction_tolerance_m));
  }
  if (!(o.correction_damping > 0 && o.correction_damping <= 1)) {
    Fail("BodyModelOptions: correction_damping must lie in (0, 1], got " +
         Show(o.correction_damping));
  }
  if (!std::isfinite(o.deadline_residual_prior_count)) {
    Fail("BodyModelOptions: deadline_residual_prior_count must be finite, got " +
         Show(o.deadline_residual_prior_count));
  }
  if (!(o.deadline_residual_half_life >= 0) || !std::isfinite(o.deadline_residual_half_life)) {
    Fail("BodyModelOptions: deadline_residual_half_life must be >= 0 and finite, got " +
         Show(o.deadline_residual_half_life));
  }
  if (!(o.deadline_residual_bandwidth > 0) || !std::isfinite(o.deadline_residual_bandwidth)) {
    Fail("BodyModelOptions: deadline_residual_bandwidth must be positive and finite, got " +
         Show(o.deadline_residual_bandwidth));
  }
  if (!(o.deadline_residual_time_scale_s >= 0) || !std::isfinite(o.deadline_residual_time_scale_s)) {
    Fail("BodyModelOptions: deadline_residual_time_scale_s must be >= 0 and finite, got " +
         Show(o.deadline_residual_time_scale_s));
  }
  if (o.inputs != BodyInputs::kStart && o.inputs != BodyInputs::kApproach) {
    Fail("BodyModelOptions: inputs is not a BodyInputs value");
  }
  CheckPositive(o.approach_saturation_m, "approach_saturation_m");
  if (!(o.max_correction_m > 0)) {
    Fail("BodyModelOptions: max_correction_m must be positive, got " + Show(o.max_correction_m));
  }
  return o;
}

bool SameVector(const Vector& a, const Vector& b) {
  return a.size() == b.size() && (a.array() == b.array()).all();
}

bool SameGmmOptions(const IncrementalGmmOptions& a, const IncrementalGmmOptions& b) {
  return SameVector(a.initial_scale, b.initial_scale) && SameVector(a.min_scale, b.min_scale) &&
         a.novelty_quantile == b.novelty_quantile && a.min_posterior == b.min_posterior &&
         a.prune_min_age == b.prune_min_age && a.prune_min_support == b.prune_min_support &&
         a.refactor_every == b.refactor_every;
}

GaussianMixture SingleGaussian(Vector mean, Matrix covariance) {
  GaussianMixture g;
  g.weights = {1.0};
  g.components.push_back(Gaussian::FromCovariance(std::move(mean), std::move(covariance)));
  return g;
}

}  // namespace

IncrementalGmmOptions DefaultBodyGmmOptions() {
  IncrementalGmmOptions o;
  o.initial_scale.resize(BodyModel::kDim);
  // [ΔX (m), Δt (s), Xⁱ (m), Xᵍ (m), T (s)], eq. (7).
  o.initial_scale << 0.005, 0.005, 0.1, 0.04, 0.04, 0.04, 0.04, 0.3;
  return o;
}

IncrementalGmmOptions DefaultDeadlineGmmOptions() {
  IncrementalGmmOptions o;
  o.initial_scale.resize(8);
  // [ΔX^τ (m), Xⁱ (m), Xᵍ (m), T (s), τ (s)].
  o.initial_scale << 0.008, 0.008, 0.04, 0.04, 0.04, 0.04, 0.3, 0.3;
  return o;
}

BodyModel::BodyModel(BodyModelOptions options)
    : options_(Validated(std::move(options))),
      gmm_(options_.gmm),
      deadline_gmm_(options_.deadline_gmm),
      residual_bandwidth_(options_.deadline_residual_bandwidth) {}

BodyModel BodyModel::FromState(BodyModelState state) {
  if (!SameGmmOptions(state.options.gmm, state.gmm.options)) {
    Fail("BodyModel state: options.gmm differs from gmm.options");
  }
  if (!SameGmmOptions(state.options.deadline_gmm, state.deadline_gmm.options)) {
    Fail("BodyModel state: options.deadline_gmm differs from deadline_gmm.options");
  }
  BodyModel body(std::move(state.options));
  body.gmm_ = IncrementalGmm::FromState(std::move(state.gmm));
  body.deadline_gmm_ = IncrementalGmm::FromState(std::move(state.deadline_gmm));
  if (static_cast<std::int64_t>(state.deadline_residuals.size()) != body.deadline_gmm_.num_samples()) {
    Fail("BodyModel state: " + std::to_string(state.deadline_residuals.size()) + " deadline residuals for " +
         std::to_string(body.deadline_gmm_.num_samples()) + " deadline samples");
  }
  for (const DeadlineResidual& r : state.deadline_residuals) {
    if (!r.start.allFinite() || !r.goal.allFinite() || !r.error.allFinite() || !(r.movement_time_s > 0) ||
        !std::isfinite(r.movement_time_s) || !(r.deadline_s > 0) || !std::isfinite(r.deadline_s)) {
      Fail("BodyModel state: a deadline residual is not finite or has a non-positive time");
    }
  }
  body.residuals_ = std::move(state.deadline_residuals);
  body.RefitResidualBandwidth();
  body.RefitResidualTrend();
  body.RefreshMixture();
  body.RefreshCurrentErrors();
  return body;
}

Vector BodyModel::Joint(const BodySample& s) {
  Vector z(kDim);
  z.segment<2>(kPositionError) = s.position_error();
  z(kTimeError) = s.time_error_s();
  z.segment<2>(kStart) = s.start;
  z.segment<2>(kGoal) = s.goal;
  z(kMovementTime) = s.movement_time_s;
  return z;
}

Vector BodyModel::Command(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                          double movement_time_s) {
  Vector c(5);
  c << start, goal, movement_time_s;
  return c;
}

Eigen::Vector2d BodyModel::Approach(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                   double saturation_m) {
  const Eigen::Vector2d d = goal - start;
  return d / std::max(d.norm(), saturation_m);
}

Vector BodyModel::JointOf(const BodySample& sample) const {
  Vector z = Joint(sample);
  if (options_.inputs == BodyInputs::kApproach) {
    z.segment<2>(kStart) = Approach(sample.start, sample.goal, options_.approach_saturation_m);
  }
  return z;
}

Vector BodyModel::CommandOf(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                            double movement_time_s) const {
  if (options_.inputs == BodyInputs::kApproach) {
    return Command(Approach(start, goal, options_.approach_saturation_m), goal, movement_time_s);
  }
  return Command(start, goal, movement_time_s);
}

void BodyModel::Add(const BodySample& sample) {
  constexpr const char* kWhat = "BodyModel::Add";
  CheckPosition(sample.start, "start", kWhat);
  CheckPosition(sample.goal, "goal", kWhat);
  CheckPosition(sample.reached, "reached", kWhat);
  CheckMovementTime(sample.movement_time_s, kWhat);
  if (!(sample.time_s >= 0) || !std::isfinite(sample.time_s)) {
    Fail(std::string(kWhat) + ": time_s must be non-negative and finite, got " +
         Show(sample.time_s));
  }
  const Vector z = JointOf(sample);
  // Differences of finite values can still overflow (|x| near DBL_MAX).
  if (!z.allFinite()) Fail(std::string(kWhat) + ": errors of the sample overflow");
  gmm_.Update(z);
  RefreshMixture();
}

void BodyModel::AddAtDeadline(const DeadlineSample& sample) {
  constexpr const char* kWhat = "BodyModel::AddAtDeadline";
  CheckPosition(sample.start, "start", kWhat);
  CheckPosition(sample.goal, "goal", kWhat);
  CheckPosition(sample.touch, "touch", kWhat);
  CheckMovementTime(sample.movement_time_s, kWhat);
  CheckDeadline(sample.deadline_s, kWhat);
  const Eigen::Vector2d error = sample.position_error();
  Vector z(8);
  z(0) = error.x();
  z(1) = error.y();
  z(2) = sample.start.x();
  z(3) = sample.start.y();
  z(4) = sample.goal.x();
  z(5) = sample.goal.y();
  z(6) = sample.movement_time_s;
  z(7) = sample.deadline_s;
  if (!z.allFinite()) Fail(std::string(kWhat) + ": errors of the sample overflow");
  // Prequential: how far off the model's expectation was before it learns this reach.
  const Eigen::Vector2d residual =
      error - ExpectedPositionErrorAtDeadline(sample.start, sample.goal, sample.movement_time_s, sample.deadline_s);
  if (!residual.allFinite()) Fail(std::string(kWhat) + ": errors of the sample overflow");
  deadline_gmm_.Update(z);
  residuals_.push_back(
      DeadlineResidual{sample.start, sample.goal, sample.movement_time_s, sample.deadline_s, residual, error});
  if (ResidualKernel::RefitPoint(residuals_.size()) == residuals_.size()) RefitResidualBandwidth();
  RefitResidualTrend();
  RefreshMixture();
  RefreshCurrentErrors();
}

void BodyModel::RefreshMixture() {
  if (gmm_.empty()) {
    mixture_.reset();
  } else {
    mixture_ = gmm_.Mixture();
  }
  if (deadline_gmm_.empty()) {
    deadline_mixture_.reset();
  } else {
    deadline_mixture_ = deadline_gmm_.Mixture();
  }
}

BodyModelState BodyModel::State() const {
  BodyModelState s;
  s.options = options_;
  s.gmm = gmm_.State();
  s.deadline_gmm = deadline_gmm_.State();
  s.deadline_residuals = residuals_;
  return s;
}

std::uint64_t BodyModel::Fingerprint() const {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  auto mix = [&h](std::uint64_t v) {
    for (int i = 0; i < 8; ++i) {
      h ^= (v >> (8 * i)) & 0xffu;
      h *= 1099511628211ull;
    }
  };
  auto mix_double = [&](double v) { mix(std::bit_cast<std::uint64_t>(v)); };
  mix(gmm_.Fingerprint());
  mix(deadline_gmm_.Fingerprint());
  for (const DeadlineResidual& r : residuals_) {
    for (double v : {r.start.x(), r.start.y(), r.goal.x(), r.goal.y(), r.movement_time_s, r.deadline_s, r.error.x(),
                     r.error.y()}) {
      mix_double(v);
    }
  }
  mix_double(options_.deadline_residual_prior_count);
  mix_double(options_.deadline_residual_half_life);
  mix_double(options_.deadline_residual_bandwidth);
  mix(options_.deadline_residual_cross_validate ? 1u : 0u);
  // Each option below is mixed only when on, so models without it keep their fingerprints.
  if (options_.deadline_residual_trend) mix(2u);
  if (options_.deadline_residual_centred) mix(3u);
  if (options_.deadline_residual_time_scale_s > 0) {
    mix(4u);
    mix_double(options_.deadline_residual_time_scale_s);
  }
  if (options_.deadline_residual_current) {
    mix(1u);
    for (const DeadlineResidual& r : residuals_) {
      mix_double(r.observed.x());
      mix_double(r.observed.y());
    }
  }
  mix_double(options_.prior_time_error_mean_s);
  mix_double(options_.prior_time_error_stddev_s);
  mix_double(options_.prior_position_error_stddev_m);
  mix(static_cast<std::uint64_t>(options_.correction_max_iterations));
  mix_double(options_.correction_tolerance_m);
  mix_double(options_.correction_damping);
  mix_double(options_.max_correction_m);
  if (options_.inputs != BodyInputs::kStart) {  // kStart models keep their fingerprints
    mix(static_cast<std::uint64_t>(options_.inputs));
    mix_double(options_.approach_saturation_m);
  }
  return h;
}

GaussianMixture BodyModel::ErrorGivenCommand(const Eigen::Vector2d& start,
                                             const Eigen::Vector2d& goal, double movement_time_s,
                                             const char* what) const {
  CheckPosition(start, "start", what);
  CheckPosition(goal, "goal", what);
  CheckMovementTime(movement_time_s, what);
  NR_DEMAND(mixture_.has_value());
  // eqs. (8)–(11): p(ΔX, Δt | Xⁱ, Xᵍ, T) with Bayes weights P(c_m | xⁱ, xᵍ, T).
  return Condition(*mixture_, CommandDims(), CommandOf(start, goal, movement_time_s),
                   WeightOptions{.mapping = WeightMapping::kPosterior});
}

GaussianMixture BodyModel::PositionError(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                         double movement_time_s) const {
  constexpr const char* kWhat = "BodyModel::PositionError";
  if (empty()) {
    CheckPosition(start, "start", kWhat);
    CheckPosition(goal, "goal", kWhat);
    CheckMovementTime(movement_time_s, kWhat);
    const double var =
        options_.prior_position_error_stddev_m * options_.prior_position_error_stddev_m;
    return SingleGaussian(Vector::Zero(2), var * Matrix::Identity(2, 2));
  }
  return Marginal(ErrorGivenCommand(start, goal, movement_time_s, kWhat),
                  {kPositionError, kPositionError + 1});
}

Eigen::Vector2d BodyModel::ExpectedPositionError(const Eigen::Vector2d& start,
                                                 const Eigen::Vector2d& goal,
                                                 double movement_time_s) const {
  constexpr const char* kWhat = "BodyModel::ExpectedPositionError";
  if (empty()) {
    CheckPosition(start, "start", kWhat);
    CheckPosition(goal, "goal", kWhat);
    CheckMovementTime(movement_time_s, kWhat);
    return Eigen::Vector2d::Zero();
  }
  const Vector mean = MixtureMean(ErrorGivenCommand(start, goal, movement_time_s, kWhat));
  return mean.segment<2>(kPositionError);
}

GaussianMixture BodyModel::TimeError(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                     double movement_time_s) const {
  constexpr const char* kWhat = "BodyModel::TimeError";
  if (empty()) {
    CheckPosition(start, "start", kWhat);
    CheckPosition(goal, "goal", kWhat);
    CheckMovementTime(movement_time_s, kWhat);
    const double sd = options_.prior_time_error_stddev_s;
    return SingleGaussian(Vector::Constant(1, options_.prior_time_error_mean_s),
                          Matrix::Constant(1, 1, sd * sd));
  }
  return Marginal(ErrorGivenCommand(start, goal, movement_time_s, kWhat), {kTimeError});
}

double BodyModel::ExpectedTimeError(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                    double movement_time_s) const {
  return MixtureMean(TimeError(start, goal, movement_time_s))(0);
}

double BodyModel::ProbabilityOnTime(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                    double movement_time_s, double margin_s) const {
  if (std::isnan(margin_s)) Fail("BodyModel::ProbabilityOnTime: margin_s is NaN");
  // The CDF of eq. (11)'s mixture at the margin.
  return UnivariateMixtureCdf(TimeError(start, goal, movement_time_s), margin_s);
}

GoalCorrection BodyModel::Correct(
    const Eigen::Vector2d& target,
    const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& expected_error) const {
  GoalCorrection best;
  best.command = target;
  const double alpha = options_.correction_damping;
  const double cap = options_.max_correction_m;
  best.residual_m = std::numeric_limits<double>::infinity();
  Eigen::Vector2d c = target;
  for (int iteration = 0;; ++iteration) {
    const Eigen::Vector2d e = expected_error(c);
    const double residual = (c + e - target).norm();
    if (residual < best.residual_m) {
      best.command = c;
      best.expected_error = e;
      best.residual_m = residual;
    }
    if (iteration == options_.correction_max_iterations) break;
    // Fig. 13's feed-forward correction, damped: c ← (1−α) c + α (target − E[ΔX | xⁱ, c, T]).
    Eigen::Vector2d next = (1 - alpha) * c + alpha * (target - e);
    const Eigen::Vector2d offset = next - target;
    if (offset.norm() > cap) next = target + offset * (cap / offset.norm());
    const double step = (next - c).norm();
    c = next;
    best.iterations = iteration + 1;
    if (step < options_.correction_tolerance_m) {
      best.converged = true;
      // Score the final iterate too; it is the fixed point the loop was heading for.
      const Eigen::Vector2d e_final = expected_error(c);
      const double r_final = (c + e_final - target).norm();
      if (r_final <= best.residual_m) {
        best.command = c;
        best.expected_error = e_final;
        best.residual_m = r_final;
      }
      break;
    }
  }
  return best;
}

GoalCorrection BodyModel::CorrectGoal(const Eigen::Vector2d& start, const Eigen::Vector2d& target,
                                      double movement_time_s) const {
  constexpr const char* kWhat = "BodyModel::CorrectGoal";
  CheckPosition(start, "start", kWhat);
  CheckPosition(target, "target", kWhat);
  CheckMovementTime(movement_time_s, kWhat);
  if (empty()) {
    GoalCorrection none;
    none.command = target;
    none.converged = true;
    return none;
  }
  return Correct(target, [&](const Eigen::Vector2d& c) {
    return ExpectedPositionError(start, c, movement_time_s);
  });
}

GaussianMixture BodyModel::PositionErrorAtDeadline(const Eigen::Vector2d& start,
                                                   const Eigen::Vector2d& goal,
                                                   double movement_time_s,
                                                   double deadline_s) const {
  constexpr const char* kWhat = "BodyModel::PositionErrorAtDeadline";
  CheckDeadline(deadline_s, kWhat);
  if (!deadline_mixture_) return PositionError(start, goal, movement_time_s);
  CheckPosition(start, "start", kWhat);
  CheckPosition(goal, "goal", kWhat);
  CheckMovementTime(movement_time_s, kWhat);
  Vector given(6);
  given(0) = start.x();
  given(1) = start.y();
  given(2) = goal.x();
  given(3) = goal.y();
  given(4) = movement_time_s;
  given(5) = deadline_s;
  return Condition(*deadline_mixture_, DeadlineCommandDims(), given,
                   WeightOptions{.mapping = WeightMapping::kPosterior});
}

Eigen::Vector2d BodyModel::ExpectedPositionErrorAtDeadline(const Eigen::Vector2d& start,
                                                           const Eigen::Vector2d& goal,
                                                           double movement_time_s,
                                                           double deadline_s) const {
  const Vector mean = MixtureMean(PositionErrorAtDeadline(start, goal, movement_time_s, deadline_s));
  return mean.head<2>();
}

GoalCorrection BodyModel::CorrectGoalAtDeadline(const Eigen::Vector2d& start,
                                                const Eigen::Vector2d& target,
                                                double movement_time_s, double deadline_s) const {
  constexpr const char* kWhat = "BodyModel::CorrectGoalAtDeadline";
  CheckPosition(start, "start", kWhat);
  CheckPosition(target, "target", kWhat);
  CheckMovementTime(movement_time_s, kWhat);
  CheckDeadline(deadline_s, kWhat);
  if (!deadline_mixture_) return CorrectGoal(start, target, movement_time_s);
  return Correct(target, [&](const Eigen::Vector2d& c) {
    return ExpectedPositionErrorAtDeadline(start, c, movement_time_s, deadline_s);
  });
}

std::vector<Eigen::Vector2d> BodyModel::SamplePositionsAtDeadline(
    const Eigen::Vector2d& start, const Eigen::Vector2d& goal, double movement_time_s,
    double deadline_s, int n, std::mt19937_64& rng) const {
  if (n < 0) Fail("BodyModel::SamplePositionsAtDeadline: n must be >= 0, got " + std::to_string(n));
  const MixtureSampler sampler(PositionErrorAtDeadline(start, goal, movement_time_s, deadline_s));
  const Matrix draws = sampler.Draw(n, rng);
  std::vector<Eigen::Vector2d> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) out.emplace_back(goal + draws.col(j));
  return out;
}

Eigen::Vector2d BodyModel::CorrectedGoal(const Eigen::Vector2d& start,
                                         const Eigen::Vector2d& target,
                                         double movement_time_s) const {
  return CorrectGoal(start, target, movement_time_s).command;
}

std::vector<Eigen::Vector2d> BodyModel::SampleEndPositions(const Eigen::Vector2d& start,
                                                           const Eigen::Vector2d& goal,
                                                           double movement_time_s, int n,
                                                           std::mt19937_64& rng) const {
  if (n < 0) Fail("BodyModel::SampleEndPositions: n must be >= 0, got " + std::to_string(n));
  // eq. (8): x̂ = xᵍ + ΔX, ΔX ~ p(ΔX | xⁱ, xᵍ, T).
  const MixtureSampler sampler(PositionError(start, goal, movement_time_s));
  const Matrix draws = sampler.Draw(n, rng);
  std::vector<Eigen::Vector2d> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) out.emplace_back(goal + draws.col(j));
  return out;
}

double UnivariateMixtureCdf(const GaussianMixture& mixture, double x) {
  mixture.Validate();
  if (mixture.dim() != 1) {
    Fail("UnivariateMixtureCdf: the mixture is " + std::to_string(mixture.dim()) + "-D, not 1-D");
  }
  if (std::isnan(x)) Fail("UnivariateMixtureCdf: x is NaN");
  // Exact limits (the weights sum to 1 only up to round-off).
  if (x == std::numeric_limits<double>::infinity()) return 1;
  if (x == -std::numeric_limits<double>::infinity()) return 0;
  double p = 0;
  for (int k = 0; k < mixture.size(); ++k) {
    const Gaussian& g = mixture.components[static_cast<std::size_t>(k)];
    const double w = mixture.weights[static_cast<std::size_t>(k)];
    if (w == 0) continue;
    p += w * NormalCdf((x - g.mean(0)) / std::sqrt(g.covariance(0, 0)));
  }
  return std::clamp(p, 0.0, 1.0);
}

Vector MixtureMean(const GaussianMixture& mixture) {
  if (mixture.components.empty()) Fail("MixtureMean: empty mixture");
  Vector mean = Vector::Zero(mixture.dim());
  for (std::size_t k = 0; k < mixture.components.size(); ++k) {
    mean += mixture.weights[k] * mixture.components[k].mean;
  }
  return mean;
}

double ProbabilityOfSuccess(const BodyModel& body, const Eigen::Vector2d& start,
                            const Eigen::Vector2d& command, double movement_time_s,
                            double time_budget_s,
                            const std::function<bool(const Eigen::Vector2d&)>& lands_right, int n,
                            std::mt19937_64& rng) {
  if (n < 1) Fail("ProbabilityOfSuccess: n must be >= 1, got " + std::to_string(n));
  if (!lands_right) Fail("ProbabilityOfSuccess: lands_right is empty");
  if (std::isnan(time_budget_s)) Fail("ProbabilityOfSuccess: time_budget_s is NaN");
  // Done in time: t̂ = T + Δt ≤ budget ⇔ Δt ≤ budget − T (CDF of eq. 11).
  const double on_time =
      body.ProbabilityOnTime(start, command, movement_time_s, time_budget_s - movement_time_s);
  // Lands right: Monte Carlo over eq. (8)'s end positions.
  const std::vector<Eigen::Vector2d> ends =
      body.SampleEndPositions(start, command, movement_time_s, n, rng);
  int hits = 0;
  for (const Eigen::Vector2d& x : ends) hits += lands_right(x) ? 1 : 0;
  return on_time * (static_cast<double>(hits) / n);
}

}  // namespace notereach::engine
