#include "notereach/engine/body_model.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "notereach/engine/special_functions.h"

namespace notereach::engine {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// A synthetic arm on a 28 × 12 cm workspace with a known, smooth systematic reaching error
// ΔX = f(xᵍ) + noise (a 3° rotation about the centre, an offset and a sine across the keyboard:
// up to ≈ 2 cm) and a speed-dependent delay Δt = a − b T + noise.
struct SyntheticArm {
  Eigen::Vector2d centre{0.0, 0.25};
  Eigen::Vector2d half_size{0.14, 0.06};
  double rotation_rad = 0.05;
  Eigen::Vector2d offset_m{0.004, -0.003};
  double sine_amplitude_m = 0.006;
  double sine_wavelength_m = 0.28;
  double position_noise_m = 0.001;
  double delay_s = 0.35;          // a
  double delay_per_second = 0.2;  // b
  double time_noise_s = 0.03;
  double min_time_s = 0.4, max_time_s = 1.6;

  Eigen::Vector2d Error(const Eigen::Vector2d& goal) const {
    const Eigen::Vector2d d = goal - centre;
    const double c = std::cos(rotation_rad), s = std::sin(rotation_rad);
    const Eigen::Vector2d rotated(c * d.x() - s * d.y(), s * d.x() + c * d.y());
    const double phase = 2 * std::numbers::pi * d.x() / sine_wavelength_m;
    return rotated - d + offset_m +
           sine_amplitude_m * Eigen::Vector2d(std::sin(phase), 0.5 * std::cos(phase + 1.0));
  }
  double MeanTimeError(double movement_time_s) const {
    return delay_s - delay_per_second * movement_time_s;
  }
  Eigen::Vector2d RandomTarget(std::mt19937_64& rng) const {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const double ux = u(rng);
    const double uy = u(rng);
    return centre + Eigen::Vector2d(half_size.x() * ux, half_size.y() * uy);
  }
  double RandomTime(std::mt19937_64& rng) const {
    return std::uniform_real_distribution<double>(min_time_s, max_time_s)(rng);
  }
  // One reach from `start` to `goal`.
  BodySample Reach(const Eigen::Vector2d& start, const Eigen::Vector2d& goal, double t,
                   std::mt19937_64& rng) const {
    std::normal_distribution<double> n(0.0, 1.0);
    BodySample s;
    s.start = start;
    s.goal = goal;
    s.movement_time_s = t;
    const double nx = n(rng);
    const double ny = n(rng);
    s.reached = goal + Error(goal) + position_noise_m * Eigen::Vector2d(nx, ny);
    s.time_s = t + MeanTimeError(t) + time_noise_s * n(rng);
    return s;
  }
  // A chain of reaches to random targets, each starting where the previous one ended.
  std::vector<BodySample> Reaches(int n, std::mt19937_64& rng) const {
    std::vector<BodySample> out;
    Eigen::Vector2d start = centre;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d goal = RandomTarget(rng);
      const double t = RandomTime(rng);
      out.push_back(Reach(start, goal, t, rng));
      start = out.back().reached;
    }
    return out;
  }
};

BodyModel Learn(const std::vector<BodySample>& samples, BodyModelOptions options = {}) {
  BodyModel body(std::move(options));
  for (const BodySample& s : samples) body.Add(s);
  return body;
}

struct Trained {
  SyntheticArm arm;
  BodyModel body;
  std::vector<BodySample> held_out;
};

// 150 training reaches and 300 held-out ones (independent streams), built once.
const Trained& Trained150() {
  static const Trained trained = [] {
    SyntheticArm arm;
    std::mt19937_64 train_rng(20240601), test_rng(777);
    BodyModel body = Learn(arm.Reaches(150, train_rng));
    return Trained{arm, std::move(body), arm.Reaches(300, test_rng)};
  }();
  return trained;
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// ---------------------------------------------------------------------------------------------
// Before any reach: the documented priors.

TEST(BodyModel, AnswersFromThePriorBeforeAnyReach) {
  const BodyModelOptions o;
  const BodyModel body(o);
  EXPECT_TRUE(body.empty());
  EXPECT_EQ(body.num_samples(), 0);
  const Eigen::Vector2d start(0.0, 0.25), goal(0.05, 0.22);
  const double t = 0.7;

  const GaussianMixture dx = body.PositionError(start, goal, t);
  ASSERT_EQ(dx.size(), 1);
  ASSERT_EQ(dx.dim(), 2);
  EXPECT_EQ(dx.components[0].mean, Vector::Zero(2));
  const double var = o.prior_position_error_stddev_m * o.prior_position_error_stddev_m;
  EXPECT_TRUE(dx.components[0].covariance.isApprox(var * Matrix::Identity(2, 2)));
  EXPECT_EQ(body.ExpectedPositionError(start, goal, t), Eigen::Vector2d::Zero());

  const GaussianMixture dt = body.TimeError(start, goal, t);
  ASSERT_EQ(dt.size(), 1);
  ASSERT_EQ(dt.dim(), 1);
  EXPECT_DOUBLE_EQ(dt.components[0].mean(0), o.prior_time_error_mean_s);
  EXPECT_DOUBLE_EQ(std::sqrt(dt.components[0].covariance(0, 0)), o.prior_time_error_stddev_s);
  EXPECT_DOUBLE_EQ(body.ExpectedTimeError(start, goal, t), o.prior_time_error_mean_s);
  // §III-E's example: T = 0.7 s before an event in 1 s leaves a 0.3 s margin.
  const double z = (0.3 - o.prior_time_error_mean_s) / o.prior_time_error_stddev_s;
  EXPECT_NEAR(body.ProbabilityOnTime(start, goal, t, 0.3), NormalCdf(z), 1e-15);
  EXPECT_NEAR(body.ProbabilityOnTime(start, goal, t, o.prior_time_error_mean_s), 0.5, 1e-15);

  const GoalCorrection c = body.CorrectGoal(start, goal, t);
  EXPECT_EQ(c.command, goal);
  EXPECT_EQ(c.expected_error, Eigen::Vector2d::Zero());
  EXPECT_EQ(body.CorrectedGoal(start, goal, t), goal);

  // End positions: 𝒩(goal, σ² I). Mean within 5 standard errors, σ within 5 %.
  std::mt19937_64 rng(3);
  const int n = 4000;
  const std::vector<Eigen::Vector2d> ends = body.SampleEndPositions(start, goal, t, n, rng);
  ASSERT_EQ(ends.size(), static_cast<std::size_t>(n));
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& e : ends) mean += e;
  mean /= n;
  double ss = 0;
  for (const auto& e : ends) ss += (e - mean).squaredNorm();
  const double sd = std::sqrt(ss / (2.0 * (n - 1)));
  const double se = o.prior_position_error_stddev_m / std::sqrt(double(n));
  EXPECT_LT((mean - goal).cwiseAbs().maxCoeff(), 5 * se);
  EXPECT_NEAR(sd, o.prior_position_error_stddev_m, 0.05 * o.prior_position_error_stddev_m);
}

TEST(BodyModel, JointFollowsEquation7) {
  BodySample s;
  s.start = {0.01, 0.02};
  s.goal = {0.03, 0.04};
  s.movement_time_s = 0.8;
  s.reached = {0.035, 0.038};
  s.time_s = 0.95;
  const Vector z = BodyModel::Joint(s);
  ASSERT_EQ(z.size(), BodyModel::kDim);
  EXPECT_DOUBLE_EQ(z(0), 0.035 - 0.03);
  EXPECT_DOUBLE_EQ(z(1), 0.038 - 0.04);
  EXPECT_DOUBLE_EQ(z(2), 0.95 - 0.8);
  EXPECT_EQ(z.segment<2>(BodyModel::kStart), s.start);
  EXPECT_EQ(z.segment<2>(BodyModel::kGoal), s.goal);
  EXPECT_EQ(z(BodyModel::kMovementTime), 0.8);
}

// ---------------------------------------------------------------------------------------------
// Learning a known error field.

TEST(BodyModel, ExpectedErrorPredictsHeldOutReachingErrors) {
  const Trained& tr = Trained150();
  EXPECT_EQ(tr.body.num_samples(), 150);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const BodySample& s : tr.held_out) mean += s.position_error();
  mean /= static_cast<double>(tr.held_out.size());
  double ss_res = 0, ss_tot = 0;
  for (const BodySample& s : tr.held_out) {
    const Eigen::Vector2d predicted =
        tr.body.ExpectedPositionError(s.start, s.goal, s.movement_time_s);
    ss_res += (s.position_error() - predicted).squaredNorm();
    ss_tot += (s.position_error() - mean).squaredNorm();
  }
  const double r2 = 1 - ss_res / ss_tot;
  RecordProperty("r2_position_error", std::to_string(r2));
  RecordProperty("components", std::to_string(tr.body.model().num_components()));
  std::printf("held-out R² of E[ΔX]: %.3f (%d components)\n", r2, tr.body.model().num_components());
  EXPECT_GE(r2, 0.7);
}

TEST(BodyModel, CorrectedGoalReducesHeldOutLandingError) {
  const Trained& tr = Trained150();
  std::vector<double> direct, corrected;
  int converged = 0;
  for (const BodySample& s : tr.held_out) {
    const Eigen::Vector2d target = s.goal;
    const GoalCorrection c = tr.body.CorrectGoal(s.start, target, s.movement_time_s);
    // The defining property: the expected landing point of the command is the target.
    if (c.converged) {
      ++converged;
      EXPECT_LT(c.residual_m, 1e-4);
    }
    EXPECT_LE((c.command - target).norm(), tr.body.options().max_correction_m + 1e-15);
    EXPECT_EQ(c.command, tr.body.CorrectedGoal(s.start, target, s.movement_time_s));
    EXPECT_NEAR((c.command + c.expected_error - target).norm(), c.residual_m, 1e-15);
    direct.push_back(tr.arm.Error(target).norm());
    corrected.push_back((c.command + tr.arm.Error(c.command) - target).norm());
  }
  const double gain = 1 - Mean(corrected) / Mean(direct);
  RecordProperty("mean_error_direct_mm", std::to_string(1e3 * Mean(direct)));
  RecordProperty("mean_error_corrected_mm", std::to_string(1e3 * Mean(corrected)));
  RecordProperty("correction_gain", std::to_string(gain));
  std::printf("landing error: direct %.2f mm, corrected %.2f mm (gain %.0f %%), %d/%zu converged\n",
              1e3 * Mean(direct), 1e3 * Mean(corrected), 100 * gain, converged, tr.held_out.size());
  EXPECT_GE(gain, 0.6);
  EXPECT_GE(converged, static_cast<int>(0.9 * static_cast<double>(tr.held_out.size())));
}

TEST(BodyModel, CorrectedGoalUndoesAConstantOffset) {
  // With a constant error the fixed point is exactly target − offset.
  SyntheticArm arm;
  arm.rotation_rad = 0;
  arm.sine_amplitude_m = 0;
  arm.offset_m = {0.008, -0.006};
  std::mt19937_64 rng(5);
  const BodyModel body = Learn(arm.Reaches(80, rng));
  const Eigen::Vector2d start(0.02, 0.24), target(-0.05, 0.27);
  const GoalCorrection c = body.CorrectGoal(start, target, 0.8);
  EXPECT_TRUE(c.converged);
  EXPECT_LT((c.command - (target - arm.offset_m)).norm(), 1e-3);
}

TEST(BodyModel, CorrectionIsCappedAtMaxCorrection) {
  SyntheticArm arm;
  arm.rotation_rad = 0;
  arm.sine_amplitude_m = 0;
  arm.offset_m = {0.008, -0.006};
  std::mt19937_64 rng(5);
  BodyModelOptions o;
  o.max_correction_m = 0.002;
  const BodyModel body = Learn(arm.Reaches(80, rng), o);
  const Eigen::Vector2d target(-0.05, 0.27);
  const GoalCorrection c = body.CorrectGoal({0.0, 0.25}, target, 0.8);
  EXPECT_LE((c.command - target).norm(), 0.002 + 1e-15);
  EXPECT_NEAR((c.command - target).norm(), 0.002, 1e-9);  // it wanted to go 1 cm
}

// For margins m across the range of Δt: |mean predicted P(Δt ≤ m) − observed on-time rate|
// over all reaches, and separately over fast (T < 1 s) and slow (T ≥ 1 s) ones (Δt depends on T,
// so a model that ignored T would be calibrated overall but not per band). The worst of each.
struct Calibration {
  double overall = 0;
  double per_band = 0;
};
Calibration CalibrationGaps(const BodyModel& body, const std::vector<BodySample>& held_out) {
  Calibration worst;
  for (double m : {0.05, 0.1, 0.15, 0.2, 0.25}) {
    for (int band = 0; band < 3; ++band) {  // 0: all, 1: T < 1 s, 2: T ≥ 1 s
      double predicted = 0, observed = 0;
      int count = 0;
      for (const BodySample& s : held_out) {
        if (band == 1 && s.movement_time_s >= 1.0) continue;
        if (band == 2 && s.movement_time_s < 1.0) continue;
        predicted += body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, m);
        observed += s.time_error_s() <= m ? 1 : 0;
        ++count;
      }
      EXPECT_GT(count, 300);
      const double gap = std::fabs(predicted - observed) / count;
      double& w = band == 0 ? worst.overall : worst.per_band;
      w = std::max(w, gap);
    }
  }
  return worst;
}

TEST(BodyModel, ProbabilityOnTimeIsMonotoneBoundedAndCalibrated) {
  const Trained& tr = Trained150();
  // Monotone in the margin, ~0 far below and ~1 far above.
  for (int i = 0; i < 20; ++i) {
    const BodySample& s = tr.held_out[static_cast<std::size_t>(i)];
    double last = -1;
    for (double m = -1.0; m <= 2.0; m += 0.01) {
      const double p = tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, m);
      ASSERT_GE(p, last) << "margin " << m;
      ASSERT_GE(p, 0.0);
      ASSERT_LE(p, 1.0);
      last = p;
    }
    EXPECT_LT(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, -1.0), 1e-6);
    EXPECT_GT(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, 2.0), 1 - 1e-6);
    EXPECT_EQ(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, -kInf), 0.0);
    EXPECT_EQ(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, kInf), 1.0);
  }
  // Calibration on 1000 fresh held-out reaches (standard error of an on-time rate ≤ 0.016
  // overall, ≤ 0.023 per band).
  std::mt19937_64 test_rng(778);
  const std::vector<BodySample> fresh = tr.arm.Reaches(1000, test_rng);
  const Calibration at150 = CalibrationGaps(tr.body, fresh);
  RecordProperty("on_time_gap_overall", std::to_string(at150.overall));
  RecordProperty("on_time_gap_per_band", std::to_string(at150.per_band));
  std::printf(
      "P(on time) calibration after 150 reaches: worst |predicted − observed| %.3f overall, "
      "%.3f within a band of T\n",
      at150.overall, at150.per_band);
  EXPECT_LE(at150.overall, 0.1);
  // Within fast or slow commands the learnt slope of Δt on T is still a little flat after 150
  // reaches (the sample is split over ~15 local components); the gap shrinks with data.
  EXPECT_LE(at150.per_band, 0.15);
  std::mt19937_64 more_rng(20240602);
  const BodyModel body400 = Learn(tr.arm.Reaches(400, more_rng));
  const Calibration at400 = CalibrationGaps(body400, fresh);
  RecordProperty("on_time_gap_per_band_400", std::to_string(at400.per_band));
  std::printf("P(on time) calibration after 400 reaches: %.3f overall, %.3f within a band\n",
              at400.overall, at400.per_band);
  EXPECT_LE(at400.overall, 0.1);
  EXPECT_LE(at400.per_band, 0.1);
  // And the expected time error follows a − b T.
  double ss_res = 0, ss_tot = 0, mean = 0;
  for (const BodySample& s : tr.held_out) mean += s.time_error_s();
  mean /= static_cast<double>(tr.held_out.size());
  for (const BodySample& s : tr.held_out) {
    const double e = tr.body.ExpectedTimeError(s.start, s.goal, s.movement_time_s);
    ss_res += std::pow(s.time_error_s() - e, 2);
    ss_tot += std::pow(s.time_error_s() - mean, 2);
  }
  RecordProperty("r2_time_error", std::to_string(1 - ss_res / ss_tot));
  EXPECT_GE(1 - ss_res / ss_tot, 0.5);
}

// ---------------------------------------------------------------------------------------------
// The conditionals against the closed form, computed independently here.

// p(T | G = g) per component in covariance form, with weights ∝ πₖ 𝒩(g | μ_G, Σ_GG).
GaussianMixture ClosedFormConditional(const GaussianMixture& joint, const Indices& target,
                                      const Indices& given, const Vector& g) {
  GaussianMixture out;
  std::vector<double> log_w;
  for (std::size_t k = 0; k < joint.components.size(); ++k) {
    const Gaussian& c = joint.components[k];
    const Matrix s_gg = c.covariance(given, given);
    const Matrix s_tg = c.covariance(target, given);
    const Eigen::LDLT<Matrix> ldlt(s_gg);
    const Vector e = g - c.mean(given);
    Gaussian r;
    r.mean = c.mean(target) + s_tg * ldlt.solve(e);
    r.covariance = c.covariance(target, target) - s_tg * ldlt.solve(s_tg.transpose());
    out.components.push_back(r);
    const double log_det = ldlt.vectorD().array().log().sum();
    log_w.push_back(std::log(joint.weights[k]) -
                    0.5 * (static_cast<double>(given.size()) * std::log(2 * std::numbers::pi) +
                           log_det + e.dot(ldlt.solve(e))));
  }
  const double top = *std::max_element(log_w.begin(), log_w.end());
  double sum = 0;
  for (double& w : log_w) sum += (w = std::exp(w - top));
  for (double w : log_w) out.weights.push_back(w / sum);
  return out;
}

void ExpectSameMixture(const GaussianMixture& a, const GaussianMixture& b, double tol) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.dim(), b.dim());
  for (int k = 0; k < a.size(); ++k) {
    const auto i = static_cast<std::size_t>(k);
    EXPECT_NEAR(a.weights[i], b.weights[i], tol) << "component " << k;
    const double scale = b.components[i].covariance.norm();
    EXPECT_LT((a.components[i].mean - b.components[i].mean).norm(), tol * 0.01) << k;
    EXPECT_LT((a.components[i].covariance - b.components[i].covariance).norm(), tol * scale) << k;
  }
}

TEST(BodyModel, ConditionalsEqualTheClosedFormOfTheJoint) {
  const Trained& tr = Trained150();
  const GaussianMixture joint = tr.body.model().Mixture();
  ASSERT_GT(joint.size(), 1);
  const Indices given = {3, 4, 5, 6, 7};
  for (int i = 0; i < 10; ++i) {
    const BodySample& s = tr.held_out[static_cast<std::size_t>(i)];
    const Vector g = BodyModel::Command(s.start, s.goal, s.movement_time_s);
    const GaussianMixture dx = tr.body.PositionError(s.start, s.goal, s.movement_time_s);
    const GaussianMixture dt = tr.body.TimeError(s.start, s.goal, s.movement_time_s);
    ExpectSameMixture(dx, ClosedFormConditional(joint, {0, 1}, given, g), 1e-9);
    ExpectSameMixture(dt, ClosedFormConditional(joint, {2}, given, g), 1e-9);
    // And the engine's own Condition on the marginal over [ΔX, command] agrees.
    const GaussianMixture dx_only = Marginal(joint, {0, 1, 3, 4, 5, 6, 7});
    ExpectSameMixture(
        dx,
        Condition(dx_only, {2, 3, 4, 5, 6}, g, WeightOptions{.mapping = WeightMapping::kPosterior}),
        1e-9);
    // Expected values are the mixtures' means.
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (int k = 0; k < dx.size(); ++k) {
      mean +=
          dx.weights[static_cast<std::size_t>(k)] * dx.components[static_cast<std::size_t>(k)].mean;
    }
    EXPECT_LT((tr.body.ExpectedPositionError(s.start, s.goal, s.movement_time_s) - mean).norm(),
              1e-15);
    EXPECT_NEAR(tr.body.ExpectedTimeError(s.start, s.goal, s.movement_time_s), MixtureMean(dt)(0),
                1e-15);
  }
}

TEST(BodyModel, TimeCdfEqualsTheIntegralOfItsDensity) {
  const Trained& tr = Trained150();
  for (int i = 0; i < 5; ++i) {
    const BodySample& s = tr.held_out[static_cast<std::size_t>(i)];
    const GaussianMixture dt = tr.body.TimeError(s.start, s.goal, s.movement_time_s);
    double lo = kInf;
    for (const Gaussian& g : dt.components) {
      lo = std::min(lo, g.mean(0) - 12 * std::sqrt(g.covariance(0, 0)));
    }
    auto density = [&](double x) { return std::exp(LogDensity(dt, Vector::Constant(1, x))); };
    for (double m : {-0.1, 0.05, 0.12, 0.2, 0.4}) {
      // Composite Simpson on [lo, m].
      const int n = 6000;
      const double h = (m - lo) / n;
      double sum = density(lo) + density(m);
      for (int j = 1; j < n; ++j) sum += (j % 2 ? 4 : 2) * density(lo + j * h);
      const double integral = sum * h / 3;
      EXPECT_NEAR(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, m), integral, 1e-7)
          << "margin " << m;
    }
  }
}

TEST(UnivariateMixtureCdf, IsTheWeightedSumOfNormalCdfs) {
  GaussianMixture g;
  g.weights = {0.25, 0.75};
  g.components.push_back(
      Gaussian::FromCovariance(Vector::Constant(1, -1.0), Matrix::Constant(1, 1, 4.0)));
  g.components.push_back(
      Gaussian::FromCovariance(Vector::Constant(1, 2.0), Matrix::Constant(1, 1, 0.25)));
  for (double x : {-3.0, 0.0, 1.5, 2.0, 5.0}) {
    EXPECT_NEAR(UnivariateMixtureCdf(g, x),
                0.25 * NormalCdf((x + 1) / 2) + 0.75 * NormalCdf((x - 2) / 0.5), 1e-15);
  }
  EXPECT_THROW(UnivariateMixtureCdf(g, kNaN), std::invalid_argument);
  GaussianMixture two;
  two.weights = {1.0};
  two.components.push_back(Gaussian::FromCovariance(Vector::Zero(2), Matrix::Identity(2, 2)));
  EXPECT_THROW(UnivariateMixtureCdf(two, 0.0), std::invalid_argument);
  EXPECT_THROW(MixtureMean(GaussianMixture{}), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// §IV-C candidate filtering.

TEST(ProbabilityOfSuccess, IsOnTimeProbabilityTimesTheShareThatLandsRight) {
  const BodyModelOptions o;
  const BodyModel prior(o);
  const Eigen::Vector2d start(0.0, 0.25), command(0.05, 0.22);
  const double t = 0.7, budget = 1.0;
  const double on_time = prior.ProbabilityOnTime(start, command, t, budget - t);
  std::mt19937_64 rng(11);
  auto always = [](const Eigen::Vector2d&) { return true; };
  auto never = [](const Eigen::Vector2d&) { return false; };
  EXPECT_DOUBLE_EQ(ProbabilityOfSuccess(prior, start, command, t, budget, always, 10, rng),
                   on_time);
  EXPECT_EQ(ProbabilityOfSuccess(prior, start, command, t, budget, never, 10, rng), 0.0);
  // A disc of radius r around the command: under the isotropic prior the share inside is
  // 1 − exp(−r² / 2σ²) (Rayleigh), here with r = σ: 0.393.
  const double r = o.prior_position_error_stddev_m;
  auto inside = [&](const Eigen::Vector2d& x) { return (x - command).norm() <= r; };
  const int n = 4000;
  const double p = ProbabilityOfSuccess(prior, start, command, t, budget, inside, n, rng);
  const double share = 1 - std::exp(-0.5);
  EXPECT_NEAR(p / on_time, share, 5 * std::sqrt(share * (1 - share) / n));
  // A shorter budget can only lower it.
  std::mt19937_64 a(1), b(1);
  EXPECT_LE(ProbabilityOfSuccess(prior, start, command, t, 0.8, inside, 200, a),
            ProbabilityOfSuccess(prior, start, command, t, 1.2, inside, 200, b));

  EXPECT_THROW(ProbabilityOfSuccess(prior, start, command, t, budget, inside, 0, rng),
               std::invalid_argument);
  EXPECT_THROW(ProbabilityOfSuccess(prior, start, command, t, budget, {}, 10, rng),
               std::invalid_argument);
  EXPECT_THROW(ProbabilityOfSuccess(prior, start, command, t, kNaN, inside, 10, rng),
               std::invalid_argument);
  EXPECT_THROW(ProbabilityOfSuccess(prior, start, command, -t, budget, inside, 10, rng),
               std::invalid_argument);
}

TEST(ProbabilityOfSuccess, PrefersTheCorrectedCommandOnASmallKey) {
  // A 1 cm key at the target: the learnt model says the corrected command lands on it far more
  // often than the target itself.
  const Trained& tr = Trained150();
  int better = 0, total = 0;
  for (int i = 0; i < 40; ++i) {
    const BodySample& s = tr.held_out[static_cast<std::size_t>(i)];
    const Eigen::Vector2d target = s.goal;
    if (tr.arm.Error(target).norm() < 0.008) continue;  // only where the error matters
    auto on_key = [&](const Eigen::Vector2d& x) {
      return (x - target).cwiseAbs().maxCoeff() < 0.005;
    };
    std::mt19937_64 a(i), b(i);
    const double raw =
        ProbabilityOfSuccess(tr.body, s.start, target, s.movement_time_s, 2.0, on_key, 200, a);
    const double fixed = ProbabilityOfSuccess(
        tr.body, s.start, tr.body.CorrectedGoal(s.start, target, s.movement_time_s),
        s.movement_time_s, 2.0, on_key, 200, b);
    better += fixed > raw ? 1 : 0;
    ++total;
  }
  ASSERT_GT(total, 10);
  EXPECT_GE(better, static_cast<int>(0.9 * total)) << better << " of " << total;
}

// ---------------------------------------------------------------------------------------------
// State, determinism, errors.

TEST(BodyModel, StateRoundTripContinuesBitForBit) {
  SyntheticArm arm;
  std::mt19937_64 rng(99);
  const std::vector<BodySample> first = arm.Reaches(70, rng);
  const std::vector<BodySample> second = arm.Reaches(50, rng);
  BodyModel original = Learn(first);
  const BodyModelState state = original.State();  // plain and copyable
  BodyModelState copy = state;
  BodyModel restored = BodyModel::FromState(std::move(copy));
  EXPECT_EQ(restored.Fingerprint(), original.Fingerprint());
  EXPECT_EQ(restored.num_samples(), 70);
  for (const BodySample& s : second) {
    original.Add(s);
    restored.Add(s);
  }
  EXPECT_EQ(restored.Fingerprint(), original.Fingerprint());
  EXPECT_EQ(restored.model().Fingerprint(), original.model().Fingerprint());
  const BodySample& q = second.front();
  EXPECT_EQ(restored.CorrectedGoal(q.start, q.goal, 0.9),
            original.CorrectedGoal(q.start, q.goal, 0.9));
  EXPECT_EQ(restored.ProbabilityOnTime(q.start, q.goal, 0.9, 0.1),
            original.ProbabilityOnTime(q.start, q.goal, 0.9, 0.1));
  // The empty model round-trips too.
  const BodyModel empty;
  EXPECT_EQ(BodyModel::FromState(empty.State()).Fingerprint(), empty.Fingerprint());
  // Options are part of the fingerprint.
  BodyModelOptions other;
  other.prior_time_error_mean_s = 0.2;
  EXPECT_NE(BodyModel(other).Fingerprint(), empty.Fingerprint());
}

TEST(BodyModel, FromStateRejectsInconsistentState) {
  SyntheticArm arm;
  std::mt19937_64 rng(1);
  const BodyModel body = Learn(arm.Reaches(10, rng));
  BodyModelState s = body.State();
  s.options.gmm.novelty_quantile = 0.9;
  EXPECT_THROW(BodyModel::FromState(s), std::invalid_argument);
  s = body.State();
  s.gmm.components.front().support = -1;
  EXPECT_THROW(BodyModel::FromState(s), std::invalid_argument);
}

TEST(BodyModel, IsDeterministic) {
  SyntheticArm arm;
  std::mt19937_64 r1(8), r2(8);
  const BodyModel a = Learn(arm.Reaches(60, r1));
  const BodyModel b = Learn(arm.Reaches(60, r2));
  EXPECT_EQ(a.Fingerprint(), b.Fingerprint());
  const Eigen::Vector2d start(0.01, 0.24), goal(0.08, 0.27);
  std::mt19937_64 s1(4), s2(4);
  EXPECT_EQ(a.SampleEndPositions(start, goal, 0.6, 50, s1),
            b.SampleEndPositions(start, goal, 0.6, 50, s2));
  auto right = [](const Eigen::Vector2d& x) { return x.x() > 0.08; };
  EXPECT_EQ(ProbabilityOfSuccess(a, start, goal, 0.6, 1.0, right, 100, s1),
            ProbabilityOfSuccess(b, start, goal, 0.6, 1.0, right, 100, s2));
  // Queries do not change the model.
  const auto before = a.Fingerprint();
  (void)a.CorrectGoal(start, goal, 0.6);
  EXPECT_EQ(a.Fingerprint(), before);
}

void ExpectThrowMentioning(const std::function<void()>& f, const std::vector<std::string>& words) {
  try {
    f();
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    for (const std::string& w : words) {
      EXPECT_NE(what.find(w), std::string::npos) << "'" << what << "' lacks '" << w << "'";
    }
  }
}

TEST(BodyModel, BadSamplesThrowNamingTheValueAndLeaveTheModelUnchanged) {
  SyntheticArm arm;
  std::mt19937_64 rng(2);
  const std::vector<BodySample> good = arm.Reaches(20, rng);
  BodyModel body = Learn(good);
  const auto before = body.Fingerprint();
  const BodySample base = good.back();
  auto bad = [&](auto edit, std::vector<std::string> words) {
    BodySample s = base;
    edit(s);
    ExpectThrowMentioning([&] { body.Add(s); }, words);
    EXPECT_EQ(body.Fingerprint(), before);
    EXPECT_EQ(body.num_samples(), 20);
  };
  bad([](BodySample& s) { s.start.x() = kNaN; }, {"start", "nan"});
  bad([](BodySample& s) { s.goal.y() = kInf; }, {"goal", "inf"});
  bad([](BodySample& s) { s.reached.x() = -kInf; }, {"reached", "-inf"});
  bad([](BodySample& s) { s.movement_time_s = 0; }, {"movement_time_s", "0"});
  bad([](BodySample& s) { s.movement_time_s = -0.5; }, {"movement_time_s", "-0.5"});
  bad([](BodySample& s) { s.movement_time_s = kNaN; }, {"movement_time_s", "nan"});
  bad([](BodySample& s) { s.time_s = kNaN; }, {"time_s", "nan"});
  bad([](BodySample& s) { s.time_s = -1; }, {"time_s", "-1"});
  bad(
      [](BodySample& s) {
        s.reached.x() = 1.7e308;
        s.goal.x() = -1.7e308;
      },
      {"overflow"});

  // Queries reject bad inputs too, on an empty model and on a learnt one.
  const BodyModel empty;
  for (const BodyModel* m : {static_cast<const BodyModel*>(&body), &empty}) {
    const Eigen::Vector2d ok(0.0, 0.25), nan(kNaN, 0.25);
    ExpectThrowMentioning([&] { m->PositionError(nan, ok, 0.5); }, {"start", "nan"});
    ExpectThrowMentioning([&] { m->TimeError(ok, nan, 0.5); }, {"goal", "nan"});
    ExpectThrowMentioning([&] { m->ExpectedPositionError(ok, ok, -1); }, {"movement_time_s", "-1"});
    ExpectThrowMentioning([&] { m->ProbabilityOnTime(ok, ok, 0.5, kNaN); }, {"margin_s"});
    ExpectThrowMentioning([&] { m->CorrectGoal(ok, nan, 0.5); }, {"target", "nan"});
    std::mt19937_64 r(0);
    ExpectThrowMentioning([&] { m->SampleEndPositions(ok, ok, 0.5, -2, r); }, {"n", "-2"});
    EXPECT_TRUE(m->SampleEndPositions(ok, ok, 0.5, 0, r).empty());
  }
}

TEST(BodyModel, BadOptionsThrow) {
  auto with = [](auto edit) {
    BodyModelOptions o;
    edit(o);
    return o;
  };
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.gmm.initial_scale = Vector::Ones(7); })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.gmm.initial_scale(2) = 0; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.prior_time_error_stddev_s = 0; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.prior_time_error_mean_s = kNaN; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.prior_position_error_stddev_m = -1; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.correction_damping = 0; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.correction_damping = 1.5; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.correction_max_iterations = -1; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.correction_tolerance_m = kNaN; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.max_correction_m = 0; })),
               std::invalid_argument);
  EXPECT_NO_THROW(BodyModel(with([](BodyModelOptions& o) { o.max_correction_m = kInf; })));
}

// ---------------------------------------------------------------------------------------------
// The approach inputs (BodyInputs::kApproach): a controller that stops short along the direction
// it came from.

TEST(BodyModel, ApproachIsTheUnitDirectionShrinkingBelowTheSaturation) {
  const Eigen::Vector2d start(0.01, 0.2);
  EXPECT_EQ(BodyModel::Approach(start, start, 0.01), Eigen::Vector2d::Zero());
  const Eigen::Vector2d far = BodyModel::Approach(start, start + Eigen::Vector2d(0.03, -0.04), 0.01);
  EXPECT_NEAR(far.norm(), 1.0, 1e-15);
  EXPECT_NEAR(far.x(), 0.6, 1e-15);
  EXPECT_NEAR(far.y(), -0.8, 1e-15);
  // Below r₀ it shrinks linearly, so that it is continuous in the start.
  const Eigen::Vector2d near = BodyModel::Approach(start, start + Eigen::Vector2d(0.0, 0.004), 0.01);
  EXPECT_NEAR(near.y(), 0.4, 1e-15);
  EXPECT_NEAR(near.x(), 0.0, 1e-15);

  BodySample s;
  s.start = start;
  s.goal = start + Eigen::Vector2d(0.03, -0.04);
  s.movement_time_s = 1.2;
  s.reached = s.goal + Eigen::Vector2d(0.001, 0.002);
  s.time_s = 1.0;
  const BodyModel paper;  // kStart: z is eq. (7)
  EXPECT_EQ(paper.JointOf(s), BodyModel::Joint(s));
  EXPECT_EQ(paper.CommandOf(s.start, s.goal, 1.2), BodyModel::Command(s.start, s.goal, 1.2));
  BodyModelOptions o;
  o.inputs = BodyInputs::kApproach;
  const BodyModel approach(o);
  Vector z = BodyModel::Joint(s);
  z.segment<2>(BodyModel::kStart) = far;
  EXPECT_EQ(approach.JointOf(s), z);
  EXPECT_EQ(approach.CommandOf(s.start, s.goal, 1.2), z.tail<5>());
  o.approach_saturation_m = 0;
  EXPECT_THROW(BodyModel{o}, std::invalid_argument);
  o.approach_saturation_m = kNaN;
  EXPECT_THROW(BodyModel{o}, std::invalid_argument);
}

namespace approach {

// A controller that stops once its estimate is within 5 mm of the goal: it lands 4 mm short of
// the goal along the direction it came from (less for reaches shorter than 1 cm, which barely
// move), besides SyntheticArm's smooth field of the goal and 1 mm of touch noise. Starts and
// goals come from four goal regions (as the lab's imitative reaches), a quarter of the reaches
// within one region, where the direction turns round.
struct StopShortArm {
  SyntheticArm field;
  double stop_short_m = 0.004;
  std::vector<Eigen::Vector2d> regions = {{-0.09, 0.22}, {-0.03, 0.28}, {0.03, 0.23}, {0.1, 0.27}};

  Eigen::Vector2d Error(const Eigen::Vector2d& start, const Eigen::Vector2d& command) const {
    return field.Error(command) - stop_short_m * BodyModel::Approach(start, command, 0.01);
  }
  Eigen::Vector2d Target(std::mt19937_64& rng) const {
    std::normal_distribution<double> n(0.0, 0.01);
    const auto& c = regions[std::uniform_int_distribution<std::size_t>(0, regions.size() - 1)(rng)];
    const double nx = n(rng);
    const double ny = n(rng);
    return c + Eigen::Vector2d(nx, ny);
  }
  BodySample Reach(const Eigen::Vector2d& start, const Eigen::Vector2d& goal, double t, std::mt19937_64& rng) const {
    std::normal_distribution<double> n(0.0, field.position_noise_m);
    BodySample s;
    s.start = start;
    s.goal = goal;
    s.movement_time_s = t;
    const double nx = n(rng);
    const double ny = n(rng);
    s.reached = goal + Error(start, goal) + Eigen::Vector2d(nx, ny);
    s.time_s = t;
    return s;
  }
};

// The share of `tests` held-out (start, target) pairs whose corrected command lands (noise-free)
// within `within_m` of the target, for a model learnt from `reaches` reaches.
double ShareCorrectedWithin(BodyModelOptions options, int reaches, int tests, double within_m) {
  const StopShortArm arm;
  std::mt19937_64 rng(91);
  BodyModel body(std::move(options));
  Eigen::Vector2d start = arm.regions[0];
  for (int i = 0; i < reaches; ++i) {
    const BodySample s = arm.Reach(start, arm.Target(rng), 1.25, rng);
    body.Add(s);
    start = s.reached;
  }
  int hits = 0;
  for (int i = 0; i < tests; ++i) {
    const Eigen::Vector2d from = arm.Target(rng), target = arm.Target(rng);
    const Eigen::Vector2d c = body.CorrectedGoal(from, target, 1.25);
    hits += (c + arm.Error(from, c) - target).norm() <= within_m ? 1 : 0;
  }
  return static_cast<double>(hits) / tests;
}

}  // namespace approach

// The cause of issue 12's item 5: with Xⁱ as input, a locally linear component cannot follow a
// stop-short error whose direction turns with the start; with the approach it can. Fails on the
// paper's inputs at the same scales (and on the approach with a saturation far below the 5 mm
// tolerance, where the direction jumps for the shortest reaches).
TEST(BodyModel, ApproachInputsCorrectAStopShortAlongTheDirectionOfTheReach) {
  BodyModelOptions start;
  start.gmm.initial_scale.segment<4>(BodyModel::kStart).setConstant(0.03);
  BodyModelOptions approach = start;
  approach.inputs = BodyInputs::kApproach;
  approach.gmm.initial_scale.segment<2>(BodyModel::kStart).setConstant(0.5);
  const double with_start = approach::ShareCorrectedWithin(start, 300, 400, 0.002);
  const double with_approach = approach::ShareCorrectedWithin(approach, 300, 400, 0.002);
  RecordProperty("share_within_2mm_start", std::to_string(with_start));
  RecordProperty("share_within_2mm_approach", std::to_string(with_approach));
  std::printf("corrected within 2 mm (noise-free landing): inputs Xⁱ %.3f, approach %.3f\n", with_start,
              with_approach);
  EXPECT_GE(with_approach, with_start + 0.05);  // measured 0.960 vs 0.860
  EXPECT_GE(with_approach, 0.8);
}

TEST(BodyModel, ApproachModelsAreDeterministicAndRoundTrip) {
  BodyModelOptions o;
  o.inputs = BodyInputs::kApproach;
  SyntheticArm arm;
  std::mt19937_64 r1(8), r2(8);
  const BodyModel a = Learn(arm.Reaches(60, r1), o);
  const BodyModel b = Learn(arm.Reaches(60, r2), o);
  EXPECT_EQ(a.Fingerprint(), b.Fingerprint());
  std::mt19937_64 r3(8);
  EXPECT_NE(a.Fingerprint(), Learn(arm.Reaches(60, r3)).Fingerprint());  // kStart learns another z
  const BodyModel c = BodyModel::FromState(a.State());
  EXPECT_EQ(c.Fingerprint(), a.Fingerprint());
  const Eigen::Vector2d start(0.01, 0.24), goal(0.08, 0.27);
  EXPECT_EQ(c.CorrectedGoal(start, goal, 0.9), a.CorrectedGoal(start, goal, 0.9));
}

// ---------------------------------------------------------------------------------------------
// The deadline model: where a reach is when the next note starts.

namespace deadline {

// A reach that covers a share min(1, τ / (T + 0.3)) of its way to the goal by the deadline τ
// and lands 8 mm to the right of the goal: ΔX^τ = (share − 1)(xᵍ − xⁱ) + (8 mm, 0) · share.
DeadlineSample Reach(const Eigen::Vector2d& start, const Eigen::Vector2d& goal, double t, double tau,
                     std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 0.0005);
  const double share = std::min(1.0, tau / (t + 0.3));
  DeadlineSample s;
  s.start = start;
  s.goal = goal;
  s.movement_time_s = t;
  s.deadline_s = tau;
  const double nx = n(rng);
  const double ny = n(rng);
  s.touch = start + share * (goal - start) + share * Eigen::Vector2d(0.008, 0) + Eigen::Vector2d(nx, ny);
  return s;
}

}  // namespace deadline

TEST(BodyModelDeadline, FallsBackOnTheRestModelBeforeAnyDeadlineSample) {
  SyntheticArm arm;
  std::mt19937_64 rng(5);
  const BodyModel body = Learn(arm.Reaches(80, rng));
  EXPECT_EQ(body.num_deadline_samples(), 0);
  const Eigen::Vector2d start(0.0, 0.25), goal(0.05, 0.27);
  EXPECT_EQ(body.ExpectedPositionErrorAtDeadline(start, goal, 0.8, 0.3),
            body.ExpectedPositionError(start, goal, 0.8));
  EXPECT_EQ(body.CorrectGoalAtDeadline(start, goal, 0.8, 0.3).command, body.CorrectedGoal(start, goal, 0.8));
}

TEST(BodyModelDeadline, LearnsWhereTheReachIsAtTheDeadlineAndAimsPastTheTarget) {
  std::mt19937_64 rng(11);
  BodyModel body;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // Reaches of 2–6 cm to the right, T in [0.4, 0.6], deadlines in [0.3, 1.2].
  for (int i = 0; i < 1500; ++i) {
    const Eigen::Vector2d start(0.05 + 0.1 * u(rng), 0.02 + 0.08 * u(rng));
    const Eigen::Vector2d goal = start + Eigen::Vector2d(0.02 + 0.04 * u(rng), 0.0);
    body.AddAtDeadline(deadline::Reach(start, goal, 0.4 + 0.2 * u(rng), 0.3 + 0.9 * u(rng), rng));
  }
  EXPECT_EQ(body.num_deadline_samples(), 1500);
  const Eigen::Vector2d start(0.10, 0.06), target(0.14, 0.06);
  // A late deadline: the reach is done and 8 mm to the right, so the command is to the left (the
  // mixture's local-linear fit around the kink at share = 1 leaves it a few mm off 8 mm).
  const GoalCorrection late = body.CorrectGoalAtDeadline(start, target, 0.5, 1.1);
  EXPECT_LT(late.command.x(), target.x() - 0.004);
  EXPECT_GT(late.command.x(), target.x() - 0.016);
  // An early one (share 0.5 at τ = 0.4, T = 0.5): to be on the target then, aim beyond it.
  const GoalCorrection early = body.CorrectGoalAtDeadline(start, target, 0.5, 0.4);
  EXPECT_GT(early.command.x(), target.x() + 0.01);
  EXPECT_LT(early.residual_m, 0.003);
  // The landing distribution at the deadline is centred on the target for the corrected command.
  std::vector<Eigen::Vector2d> ends = body.SamplePositionsAtDeadline(start, early.command, 0.5, 0.4, 400, rng);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& e : ends) mean += e / 400.0;
  EXPECT_LT((mean - target).norm(), 0.004);
}

TEST(BodyModelDeadline, RejectsBadSamplesAndKeepsThemInTheState) {
  BodyModel body;
  DeadlineSample s;
  s.start = {0.1, 0.05};
  s.goal = {0.12, 0.05};
  s.movement_time_s = 0.5;
  s.deadline_s = 0;
  s.touch = {0.11, 0.05};
  EXPECT_THROW(body.AddAtDeadline(s), std::invalid_argument);
  s.deadline_s = 0.4;
  s.touch.x() = kNaN;
  EXPECT_THROW(body.AddAtDeadline(s), std::invalid_argument);
  EXPECT_EQ(body.num_deadline_samples(), 0);
  EXPECT_THROW(body.PositionErrorAtDeadline(s.start, s.goal, 0.5, -1.0), std::invalid_argument);
  s.touch.x() = 0.11;
  const std::uint64_t before = body.Fingerprint();
  body.AddAtDeadline(s);
  EXPECT_NE(body.Fingerprint(), before);
  const BodyModel restored = BodyModel::FromState(body.State());
  EXPECT_EQ(restored.Fingerprint(), body.Fingerprint());
  EXPECT_EQ(restored.num_deadline_samples(), 1);
  BodyModelState bad = body.State();
  bad.options.deadline_gmm.novelty_quantile = 0.5;
  EXPECT_THROW(BodyModel::FromState(bad), std::invalid_argument);
}

// The calibrated draws: E[ΔX^τ] plus the errors the model made on similar reaches.

namespace deadline {

// A reach whose touch at the deadline is 15 mm right or 15 mm left of its goal, at random: a
// bimodal error the model's mean (≈ 0) explains badly. Commands near (0.10, 0.06) → (0.14, 0.06).
DeadlineSample Bimodal(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-0.002, 0.002);
  DeadlineSample s;
  s.start = Eigen::Vector2d(0.10 + u(rng), 0.06 + u(rng));
  s.goal = Eigen::Vector2d(0.14 + u(rng), 0.06 + u(rng));
  s.movement_time_s = 0.5;
  s.deadline_s = 0.6;
  const double side = std::bernoulli_distribution(0.5)(rng) ? 0.015 : -0.015;
  s.touch = s.goal + Eigen::Vector2d(side, 0);
  return s;
}

}  // namespace deadline

TEST(BodyModelDeadline, KeepsOnePrequentialResidualPerSample) {
  std::mt19937_64 rng(3);
  BodyModel body;
  const DeadlineSample first = deadline::Bimodal(rng);
  // Before anything was learnt the expectation is the prior's (zero): the residual is the error.
  body.AddAtDeadline(first);
  ASSERT_EQ(body.deadline_residuals().size(), 1u);
  EXPECT_EQ(body.deadline_residuals()[0].error, first.position_error());
  EXPECT_EQ(body.deadline_residuals()[0].deadline_s, first.deadline_s);
  // Later ones are measured against the model as it was just before them.
  const DeadlineSample second = deadline::Bimodal(rng);
  const Eigen::Vector2d expected =
      body.ExpectedPositionErrorAtDeadline(second.start, second.goal, second.movement_time_s, second.deadline_s);
  body.AddAtDeadline(second);
  ASSERT_EQ(body.deadline_residuals().size(), 2u);
  EXPECT_EQ(body.deadline_residuals()[1].error, second.position_error() - expected);
}

TEST(BodyModelDeadline, CalibratedDrawsAreAsWrongAsTheModelWasNearby) {
  std::mt19937_64 rng(21);
  BodyModel body;
  for (int i = 0; i < 400; ++i) body.AddAtDeadline(deadline::Bimodal(rng));
  const Eigen::Vector2d start(0.10, 0.06), goal(0.14, 0.06);
  const Eigen::Vector2d mean = body.ExpectedPositionErrorAtDeadline(start, goal, 0.5, 0.6);
  const int n = 4000;
  const std::vector<Eigen::Vector2d> calibrated = body.SampleCalibratedPositionsAtDeadline(start, goal, 0.5, 0.6, n, rng);
  // Every residual draw is the mean plus one stored residual; a share n₀ / (n₀ + Σw) ≈ 2 / 402
  // comes from the GMM instead.
  int residual_draws = 0;
  for (const Eigen::Vector2d& x : calibrated) {
    for (const DeadlineResidual& r : body.deadline_residuals()) {
      if ((x - (goal + mean + r.error)).norm() < 1e-12) {
        ++residual_draws;
        break;
      }
    }
  }
  EXPECT_GT(residual_draws, 0.98 * n);
  // The residuals' spread is the 15 mm of the two modes (less the early mean's wandering): the
  // draws' x deviation is close to it, however sharp the GMM's own components are.
  double var = 0;
  for (const Eigen::Vector2d& x : calibrated) var += (x.x() - goal.x() - mean.x()) * (x.x() - goal.x() - mean.x()) / n;
  EXPECT_NEAR(std::sqrt(var), 0.015, 0.002);
  // About half the draws land within 5 mm of either mode, none near the goal itself.
  int near_goal = 0;
  for (const Eigen::Vector2d& x : calibrated) near_goal += std::abs(x.x() - goal.x()) < 0.005;
  EXPECT_LT(near_goal, 0.1 * n);
}

TEST(BodyModelDeadline, CalibratedDrawsFallBackOnTheGmmFarFromPractice) {
  std::mt19937_64 rng(22);
  BodyModel body;
  for (int i = 0; i < 200; ++i) body.AddAtDeadline(deadline::Bimodal(rng));
  // 30 cm from every practised command: every kernel weight underflows, every draw is the GMM's.
  const Eigen::Vector2d start(0.40, 0.36), goal(0.44, 0.36);
  std::mt19937_64 a(5), b(5);
  const std::vector<Eigen::Vector2d> calibrated = body.SampleCalibratedPositionsAtDeadline(start, goal, 0.5, 0.6, 2000, a);
  const std::vector<Eigen::Vector2d> plain = body.SamplePositionsAtDeadline(start, goal, 0.5, 0.6, 2000, b);
  Eigen::Vector2d m1 = Eigen::Vector2d::Zero(), m2 = Eigen::Vector2d::Zero();
  for (int i = 0; i < 2000; ++i) {
    m1 += calibrated[static_cast<std::size_t>(i)] / 2000.0;
    m2 += plain[static_cast<std::size_t>(i)] / 2000.0;
  }
  EXPECT_LT((m1 - m2).norm(), 0.002);
  // With a prior count of 0 the calibrated draws are the GMM's, draw for draw.
  BodyModelOptions off;
  off.deadline_residual_prior_count = 0;
  BodyModel plain_body(off);
  std::mt19937_64 again(22);
  for (int i = 0; i < 200; ++i) plain_body.AddAtDeadline(deadline::Bimodal(again));
  std::mt19937_64 c(6), d(6);
  EXPECT_EQ(plain_body.SampleCalibratedPositionsAtDeadline(Eigen::Vector2d(0.1, 0.06), Eigen::Vector2d(0.14, 0.06), 0.5,
                                                           0.6, 50, c),
            plain_body.SamplePositionsAtDeadline(Eigen::Vector2d(0.1, 0.06), Eigen::Vector2d(0.14, 0.06), 0.5, 0.6, 50, d));
}

TEST(BodyModelDeadline, ResidualsRoundTripAndBadOnesAreRejected) {
  std::mt19937_64 rng(23);
  BodyModel body;
  for (int i = 0; i < 30; ++i) body.AddAtDeadline(deadline::Bimodal(rng));
  BodyModel restored = BodyModel::FromState(body.State());
  EXPECT_EQ(restored.Fingerprint(), body.Fingerprint());
  const DeadlineSample next = deadline::Bimodal(rng);
  body.AddAtDeadline(next);
  restored.AddAtDeadline(next);
  EXPECT_EQ(restored.Fingerprint(), body.Fingerprint());
  std::mt19937_64 a(1), b(1);
  EXPECT_EQ(restored.SampleCalibratedPositionsAtDeadline(next.start, next.goal, 0.5, 0.6, 20, a),
            body.SampleCalibratedPositionsAtDeadline(next.start, next.goal, 0.5, 0.6, 20, b));
  BodyModelState missing = body.State();
  missing.deadline_residuals.pop_back();
  EXPECT_THROW(BodyModel::FromState(missing), std::invalid_argument);
  BodyModelState bad = body.State();
  bad.deadline_residuals[3].error.x() = kNaN;
  EXPECT_THROW(BodyModel::FromState(bad), std::invalid_argument);
  bad = body.State();
  bad.deadline_residuals[0].deadline_s = 0;
  EXPECT_THROW(BodyModel::FromState(bad), std::invalid_argument);
  // The prior count is an option: NaN is refused, and it is part of the fingerprint.
  BodyModelOptions nan;
  nan.deadline_residual_prior_count = kNaN;
  EXPECT_THROW(BodyModel{nan}, std::invalid_argument);
  BodyModelOptions other;
  other.deadline_residual_prior_count = 5;
  EXPECT_NE(BodyModel(other).Fingerprint(), BodyModel().Fingerprint());
  EXPECT_THROW(body.SampleCalibratedPositionsAtDeadline(next.start, next.goal, 0.5, 0.6, -1, a), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::engine
