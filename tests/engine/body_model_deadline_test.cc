// The deadline model of the body model: where a reach is when the next note starts, and the
// calibrated draws around it.
#include "notereach/engine/body_model.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <iostream>
#include <random>
#include <vector>

#include "engine/body_model_test_util.h"

namespace notereach::engine {
namespace {

using testing::kNaN;
using testing::Learn;
using testing::SyntheticArm;

// ---------------------------------------------------------------------------------------------
// The deadline model: where a reach is when the next note starts.

namespace deadline {
using testing::deadline::LearnReachesToTheRight;
using testing::deadline::LearntWithAndWithout;
using testing::deadline::Reach;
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
  // Reaches of 2–6 cm to the right, T in [0.4, 0.6], deadlines in [0.3, 1.2].
  deadline::LearnReachesToTheRight(body, 1500, 0.05, 0.1, 0.02, 0.04, rng);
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

// Issue 13, fourth round: a prequential residual is the error of the model *as it was* when its
// sample came. On a field the model learns (reaches of 5–15 cm that have covered a share of their
// way by the deadline), the residuals of the first 50 reaches are several times those of the last
// 50, so residual draws mix the errors of a model that knew less into today's forecast. (A
// world of the ninth test set showed it at full size: 65.8 mm in the first sixth of practice,
// 18.6 mm in the last, draws three times as wide as the real touches. On the dev worlds' same
// attempts, drawing from the GMM alone did no better overall, so the lab keeps the residuals.)
TEST(BodyModelDeadline, PrequentialResidualsShrinkAsTheModelLearns) {
  std::mt19937_64 rng(31);
  BodyModel body;
  deadline::LearnReachesToTheRight(body, 300, 0.02, 0.08, 0.05, 0.10, rng);
  const std::vector<DeadlineResidual>& r = body.deadline_residuals();
  ASSERT_EQ(r.size(), 300u);
  double early = 0, late = 0;
  for (std::size_t j = 0; j < 50; ++j) early += r[j].error.norm() / 50;
  for (std::size_t j = r.size() - 50; j < r.size(); ++j) late += r[j].error.norm() / 50;
  std::cout << "prequential residuals, first / last 50 reaches: " << 1e3 * early << " / " << 1e3 * late << " mm\n";
  EXPECT_GT(early, 2.5 * late);
  EXPECT_GT(early, 0.006);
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

TEST(BodyModelDeadline, ARecencyHalfLifeWeighsResidualsByTheirAgeInClosedForm) {
  // Every reach has one command, so every kernel weight is 1 and residual j is drawn with
  // probability ∝ 2^(−age_j / (h N)); with a prior count near 0 every draw is a residual.
  BodyModelOptions o;
  o.deadline_residual_prior_count = 1e-12;
  o.deadline_residual_half_life = 0.25;
  BodyModel body(o);
  const Eigen::Vector2d start(0.10, 0.06), goal(0.14, 0.06);
  std::mt19937_64 rng(31);
  constexpr int kN = 40;
  for (int i = 0; i < kN; ++i) body.AddAtDeadline(deadline::Reach(start, goal, 0.5, 0.6, rng));
  const std::vector<DeadlineResidual>& residuals = body.deadline_residuals();
  ASSERT_EQ(static_cast<int>(residuals.size()), kN);
  const Eigen::Vector2d mean = body.ExpectedPositionErrorAtDeadline(start, goal, 0.5, 0.6);
  constexpr int kDraws = 40000;
  std::mt19937_64 draws_rng(32);
  const std::vector<Eigen::Vector2d> draws =
      body.SampleCalibratedPositionsAtDeadline(start, goal, 0.5, 0.6, kDraws, draws_rng);
  int recent = 0;  // draws of the last N/2 residuals
  for (const Eigen::Vector2d& d : draws) {
    const Eigen::Vector2d error = d - goal - mean;
    int nearest = 0;
    for (int j = 1; j < kN; ++j) {
      if ((residuals[j].error - error).norm() < (residuals[nearest].error - error).norm()) nearest = j;
    }
    ASSERT_LT((residuals[nearest].error - error).norm(), 1e-12);
    if (nearest >= kN / 2) ++recent;
  }
  // Ages 0..19 of 0..39 with half-life 10: (1 − 2^−2) / (1 − 2^−4) = 0.8.
  EXPECT_NEAR(static_cast<double>(recent) / kDraws, 0.8, 0.01);
  // Without a half-life every residual counts alike: half the draws are recent.
  BodyModelOptions flat = o;
  flat.deadline_residual_half_life = 0;
  BodyModel same(flat);
  std::mt19937_64 again(31);
  for (int i = 0; i < kN; ++i) same.AddAtDeadline(deadline::Reach(start, goal, 0.5, 0.6, again));
  std::mt19937_64 flat_rng(32);
  int flat_recent = 0;
  for (const Eigen::Vector2d& d : same.SampleCalibratedPositionsAtDeadline(start, goal, 0.5, 0.6, kDraws, flat_rng)) {
    const Eigen::Vector2d error = d - goal - mean;
    for (int j = kN / 2; j < kN; ++j) flat_recent += (residuals[j].error - error).norm() < 1e-12;
  }
  EXPECT_NEAR(static_cast<double>(flat_recent) / kDraws, 0.5, 0.01);
  BodyModelOptions bad;
  bad.deadline_residual_half_life = -1;
  EXPECT_THROW(BodyModel{bad}, std::invalid_argument);
  bad.deadline_residual_half_life = kNaN;
  EXPECT_THROW(BodyModel{bad}, std::invalid_argument);
  EXPECT_NE(BodyModel(o).Fingerprint(), BodyModel(flat).Fingerprint());
}

DeadlineResidual Residual(double x0, double t, double ex, double ey = 0) {
  DeadlineResidual r;
  r.start = Eigen::Vector2d(x0, 0.05);
  r.goal = Eigen::Vector2d(x0 + 0.04, 0.05);
  r.movement_time_s = t;
  r.deadline_s = 0.9;
  r.error = Eigen::Vector2d(ex, ey);
  return r;
}

TEST(ResidualKernel, TheLeaveOneOutEnergyScoreOfUnrelatedReachesHasItsClosedForm) {
  // Commands a metre apart: no residual is near another, so each forecast is the prior count
  // spread evenly over the other two, and ES = ½(‖a − r‖ + ‖b − r‖) − ¼‖a − b‖.
  const std::vector<DeadlineResidual> rs = {Residual(0.0, 0.5, 0.000), Residual(1.0, 0.5, 0.001),
                                            Residual(2.0, 0.5, 0.003)};
  ResidualKernel kernel;
  kernel.scales << 0.04, 0.04, 0.04, 0.04, 0.3, 0.3;
  // j = 0: ½(1 + 3) − ¼·2 = 1.5 mm; j = 1: ½(1 + 2) − ¼·3 = 0.75; j = 2: ½(3 + 2) − ¼·1 = 2.25.
  EXPECT_NEAR(kernel.LeaveOneOutScore(rs, 3, 1.0), 0.0015, 1e-12);
  EXPECT_NEAR(kernel.LeaveOneOutScore(rs, 3, 0.25), 0.0015, 1e-12);
  // Fewer than 8 residuals: the multiple stays 1.
  EXPECT_EQ(kernel.CrossValidatedBandwidth(rs, 3, ResidualKernel::DefaultGrid()), 1.0);
  EXPECT_THROW(kernel.CrossValidatedBandwidth(rs, 4, ResidualKernel::DefaultGrid()), std::invalid_argument);
  EXPECT_THROW(kernel.CrossValidatedBandwidth(rs, 3, {}), std::invalid_argument);
  EXPECT_THROW(kernel.CrossValidatedBandwidth(rs, 3, {0.5, -1}), std::invalid_argument);
  std::vector<double> w;
  EXPECT_THROW(kernel.Weights(rs, 3, Eigen::Matrix<double, 6, 1>::Zero(), 0, 3, w), std::invalid_argument);
  // Refits at 8, then each ⌈1.25×⌉: 10, 13, 17, 22, …
  EXPECT_EQ(ResidualKernel::RefitPoint(7), 0u);
  EXPECT_EQ(ResidualKernel::RefitPoint(8), 8u);
  EXPECT_EQ(ResidualKernel::RefitPoint(12), 10u);
  EXPECT_EQ(ResidualKernel::RefitPoint(13), 13u);
  EXPECT_EQ(ResidualKernel::RefitPoint(21), 17u);
  EXPECT_EQ(ResidualKernel::RefitPoint(22), 22u);
}

TEST(ResidualKernel, CrossValidationNarrowsTheKernelWhereErrorsChangeFasterThanItsScale) {
  // Reaches of 0.4 s miss by 2 cm, those of 0.6 s by 1 mm: 0.2 s apart, within the 0.3 s scale
  // of T, so a kernel at the scale mixes the two; a quarter of it keeps them apart.
  std::mt19937_64 rng(41);
  std::normal_distribution<double> noise(0.0, 0.0005);
  std::uniform_real_distribution<double> where(0.05, 0.07);
  std::vector<DeadlineResidual> rs;
  for (int i = 0; i < 120; ++i) {
    const bool fast = i % 2 == 0;
    rs.push_back(Residual(where(rng), fast ? 0.4 : 0.6, (fast ? 0.02 : 0.001) + noise(rng), noise(rng)));
  }
  ResidualKernel kernel;
  kernel.scales << 0.04, 0.04, 0.04, 0.04, 0.3, 0.3;
  EXPECT_LT(kernel.LeaveOneOutScore(rs, rs.size(), 0.25), kernel.LeaveOneOutScore(rs, rs.size(), 1.0));
  EXPECT_LE(kernel.CrossValidatedBandwidth(rs, rs.size(), ResidualKernel::DefaultGrid()), 0.35);
  // Errors that do not depend on the command: every multiple forecasts alike (within 5 %), where
  // on the two regimes the narrow kernel scores several times better than the wide one.
  std::vector<DeadlineResidual> flat;
  for (int i = 0; i < 120; ++i) flat.push_back(Residual(where(rng), i % 2 == 0 ? 0.4 : 0.6, noise(rng), noise(rng)));
  const double wide = kernel.LeaveOneOutScore(flat, flat.size(), 1.4);
  for (double m : ResidualKernel::DefaultGrid()) {
    EXPECT_NEAR(kernel.LeaveOneOutScore(flat, flat.size(), m), wide, 0.05 * wide) << m;
  }
  EXPECT_LT(2 * kernel.LeaveOneOutScore(rs, rs.size(), 0.25), kernel.LeaveOneOutScore(rs, rs.size(), 1.4));
}

TEST(BodyModelDeadline, ACrossValidatingModelRefitsItsBandwidthAndRestoresIt) {
  BodyModelOptions o;
  o.deadline_residual_cross_validate = true;
  o.deadline_residual_half_life = 0.25;
  BodyModel body(o);
  std::mt19937_64 rng(42);
  EXPECT_EQ(body.residual_bandwidth(), 1.0);
  for (int i = 0; i < 60; ++i) {
    const double t = i % 2 == 0 ? 0.4 : 0.6;
    body.AddAtDeadline(deadline::Reach(Eigen::Vector2d(0.10, 0.06), Eigen::Vector2d(0.14, 0.06), t, t == 0.4 ? 0.3 : 0.9, rng));
  }
  const ResidualKernel kernel{o.deadline_gmm.initial_scale.tail<6>(), o.deadline_residual_half_life,
                              o.deadline_residual_prior_count};
  EXPECT_EQ(body.residual_kernel().scales, kernel.scales);
  EXPECT_EQ(body.residual_kernel().half_life, 0.25);
  // Once the model has learnt both regimes its residuals are the touch noise alone, which the
  // widest kernel pools best: a model that never refitted (multiple 1) fails here.
  EXPECT_EQ(body.residual_bandwidth(), 1.4);
  EXPECT_EQ(body.residual_bandwidth(),
            kernel.CrossValidatedBandwidth(body.deadline_residuals(), ResidualKernel::RefitPoint(60), ResidualKernel::DefaultGrid()));
  const BodyModel restored = BodyModel::FromState(body.State());
  EXPECT_EQ(restored.residual_bandwidth(), body.residual_bandwidth());
  std::mt19937_64 a(3), b(3);
  EXPECT_EQ(restored.SampleCalibratedPositionsAtDeadline(Eigen::Vector2d(0.1, 0.06), Eigen::Vector2d(0.14, 0.06), 0.4, 0.3, 20, a),
            body.SampleCalibratedPositionsAtDeadline(Eigen::Vector2d(0.1, 0.06), Eigen::Vector2d(0.14, 0.06), 0.4, 0.3, 20, b));
  BodyModelOptions fixed;  // the default: the GMM's scales
  EXPECT_NE(BodyModel(o).Fingerprint(), BodyModel(fixed).Fingerprint());
  BodyModel fixed_body(fixed);
  std::mt19937_64 same(42);
  for (int i = 0; i < 60; ++i) {
    const double t = i % 2 == 0 ? 0.4 : 0.6;
    fixed_body.AddAtDeadline(deadline::Reach(Eigen::Vector2d(0.10, 0.06), Eigen::Vector2d(0.14, 0.06), t, t == 0.4 ? 0.3 : 0.9, same));
  }
  EXPECT_EQ(fixed_body.residual_bandwidth(), 1.0);
  fixed.deadline_residual_bandwidth = 0.5;
  EXPECT_EQ(BodyModel(fixed).residual_bandwidth(), 0.5);
  EXPECT_NE(BodyModel(fixed).Fingerprint(), BodyModel().Fingerprint());
  fixed.deadline_residual_bandwidth = 0;
  EXPECT_THROW(BodyModel{fixed}, std::invalid_argument);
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

// With deadline_residual_current the calibrated draws add today's model's errors on the practised
// reaches (issue 13, seventh round): by definition ΔX^τ_j − E[ΔX^τ | command_j] of the model as it
// is, so they no longer carry the errors of the model that knew less; without it, the prequential
// residuals themselves.
TEST(BodyModelDeadline, CurrentErrorsAreTodaysModelsErrorsOnThePractisedReaches) {
  BodyModelOptions current;
  current.deadline_residual_current = true;
  auto [with, without] = deadline::LearntWithAndWithout(current, 300, 31);
  const std::vector<DeadlineResidual>& r = with.deadline_residuals();
  ASSERT_EQ(r.size(), 300u);
  double prequential_early = 0, current_early = 0, current_late = 0, prequential_late = 0;
  for (std::size_t j = 0; j < r.size(); ++j) {
    // The same reaches learnt alike: the option changes only which errors the draws add.
    EXPECT_EQ(without.draw_error(j), without.deadline_residuals()[j].error);
    EXPECT_EQ(r[j].error, without.deadline_residuals()[j].error);
    const Eigen::Vector2d expected =
        r[j].observed - with.ExpectedPositionErrorAtDeadline(r[j].start, r[j].goal, r[j].movement_time_s, r[j].deadline_s);
    EXPECT_LT((with.draw_error(j) - expected).norm(), 1e-12);
    if (j < 50) {
      prequential_early += r[j].error.norm() / 50;
      current_early += with.draw_error(j).norm() / 50;
    } else if (j >= 250) {
      prequential_late += r[j].error.norm() / 50;
      current_late += with.draw_error(j).norm() / 50;
    }
  }
  std::cout << "first 50 reaches: prequential " << 1e3 * prequential_early << " mm, current " << 1e3 * current_early
            << " mm; last 50: " << 1e3 * prequential_late << " / " << 1e3 * current_late << " mm\n";
  // Today's model errs on the early reaches about as little as on the late ones.
  EXPECT_LT(current_early, 0.5 * prequential_early);
  EXPECT_LT(current_early, 2.0 * current_late + 0.001);
  EXPECT_LT(current_late, 1.5 * prequential_late);
  // The draws around a practised command: E + a current error, not a prequential one.
  std::mt19937_64 d(3);
  const std::vector<Eigen::Vector2d> draws =
      with.SampleCalibratedPositionsAtDeadline(r[10].start, r[10].goal, r[10].movement_time_s, r[10].deadline_s, 4000, d);
  const Eigen::Vector2d centre = r[10].goal + with.ExpectedPositionErrorAtDeadline(r[10].start, r[10].goal,
                                                                                  r[10].movement_time_s, r[10].deadline_s);
  double spread = 0;
  for (const Eigen::Vector2d& x : draws) spread += (x - centre).norm() / 4000.0;
  std::mt19937_64 e(3);
  double prequential_spread = 0;
  for (const Eigen::Vector2d& x :
       without.SampleCalibratedPositionsAtDeadline(r[10].start, r[10].goal, r[10].movement_time_s, r[10].deadline_s, 4000, e)) {
    prequential_spread += (x - centre).norm() / 4000.0;
  }
  EXPECT_LT(spread, prequential_spread);
  // A state keeps the observed errors; one stored without them keeps the prequential residuals.
  BodyModel restored = BodyModel::FromState(with.State());
  for (std::size_t j = 0; j < r.size(); ++j) EXPECT_EQ(restored.draw_error(j), with.draw_error(j));
  EXPECT_EQ(restored.Fingerprint(), with.Fingerprint());
  BodyModelState old = with.State();
  for (DeadlineResidual& x : old.deadline_residuals) x.observed = Eigen::Vector2d::Constant(kNaN);
  const BodyModel from_old = BodyModel::FromState(old);
  for (std::size_t j = 0; j < r.size(); ++j) EXPECT_EQ(from_old.draw_error(j), r[j].error);
  EXPECT_NE(from_old.Fingerprint(), with.Fingerprint());
}

}  // namespace
}  // namespace notereach::engine
