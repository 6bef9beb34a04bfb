// The calibrated draws' treatment of the prequential residuals beyond the kernel (issue 13,
// eleventh round): rescaled by the trend of their size over practice, or centred on their
// weighted mean for the query; and the kernel's own bandwidth over time (twelfth round).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/QR>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "engine/body_model_test_util.h"
#include "notereach/engine/body_model.h"

namespace notereach::engine {
namespace {

namespace deadline {
using testing::deadline::LearntWithAndWithout;
using testing::deadline::Reach;
}  // namespace deadline

// ResidualKernel::TrendSlope (issue 13, eleventh round) against a closed form and an independent
// least-squares solve.
TEST(ResidualKernel, TrendSlopeIsTheLeastSquaresSlopeOfTheLogSquaredSizes) {
  // Sizes a · exp(b t / 2): log ‖r‖² = 2 log a + b t exactly, so the slope is b.
  std::vector<DeadlineResidual> exact(40);
  for (std::size_t j = 0; j < exact.size(); ++j) {
    const double t = (static_cast<double>(j) + 1) / 40.0 - 1;
    const double angle = 0.7 * static_cast<double>(j);
    exact[j].error = 0.004 * std::exp(-1.5 * t) * Eigen::Vector2d(std::cos(angle), std::sin(angle));
  }
  EXPECT_NEAR(ResidualKernel::TrendSlope(exact, exact.size()), -3.0, 1e-9);
  // Random sizes: the slope of a QR least-squares fit of [1 t] to log max(‖r‖², (0.1 mm)²).
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0, 0.01);
  std::vector<DeadlineResidual> random(123);
  for (DeadlineResidual& r : random) r.error = Eigen::Vector2d(noise(rng), noise(rng));
  random[7].error.setZero();  // an exact hit counts at the floor
  Eigen::MatrixXd design(123, 2);
  Eigen::VectorXd y(123);
  for (int j = 0; j < 123; ++j) {
    design(j, 0) = 1;
    design(j, 1) = (j + 1) / 123.0 - 1;
    y(j) = std::log(std::max(random[static_cast<std::size_t>(j)].error.squaredNorm(), 1e-8));
  }
  const Eigen::VectorXd fit = design.colPivHouseholderQr().solve(y);
  EXPECT_NEAR(ResidualKernel::TrendSlope(random, random.size()), fit(1), 1e-9);
  // Too few to tell, and more asked for than there are.
  EXPECT_EQ(ResidualKernel::TrendSlope(random, 7), 0.0);
  EXPECT_THROW(ResidualKernel::TrendSlope(random, 124), std::invalid_argument);
}

// With deadline_residual_trend the draws add each prequential residual brought to the size the
// trend gives at the end of practice: e_j · exp(−½ β t_j). A model that learns errs less as it
// goes, so the early residuals shrink most and the last one is drawn as it is.
TEST(BodyModelDeadline, TheTrendBringsEachResidualToTheSizeAtTheEndOfPractice) {
  BodyModelOptions trend;
  trend.deadline_residual_trend = true;
  const auto [with, without] = deadline::LearntWithAndWithout(trend, 300, 31);
  const std::vector<DeadlineResidual>& r = with.deadline_residuals();
  ASSERT_EQ(r.size(), 300u);
  EXPECT_EQ(without.residual_trend_slope(), 0.0);
  const double beta = with.residual_trend_slope();
  EXPECT_EQ(beta, ResidualKernel::TrendSlope(r, r.size()));
  EXPECT_LT(beta, 0);  // the prequential errors shrink as the model learns
  double prequential_early = 0, drawn_early = 0;
  for (std::size_t j = 0; j < r.size(); ++j) {
    EXPECT_EQ(r[j].error, without.deadline_residuals()[j].error);  // learnt alike
    const double t = (static_cast<double>(j) + 1) / 300.0 - 1;
    EXPECT_LT((with.draw_error(j) - r[j].error * std::exp(-0.5 * beta * t)).norm(), 1e-15);
    if (j < 50) {
      prequential_early += r[j].error.norm() / 50;
      drawn_early += with.draw_error(j).norm() / 50;
    }
  }
  EXPECT_EQ(with.draw_error(299), r[299].error);
  EXPECT_LT(drawn_early, prequential_early);
  // The draws around an early command: narrower than with the prequential residuals.
  std::mt19937_64 d(3), e(3);
  const auto& q = r[10];
  const Eigen::Vector2d centre = q.goal + with.ExpectedPositionErrorAtDeadline(
                                              q.start, q.goal, q.movement_time_s, q.deadline_s);
  double spread = 0, prequential_spread = 0;
  for (const Eigen::Vector2d& x : with.SampleCalibratedPositionsAtDeadline(
           q.start, q.goal, q.movement_time_s, q.deadline_s, 4000, d)) {
    spread += (x - centre).norm() / 4000.0;
  }
  for (const Eigen::Vector2d& x : without.SampleCalibratedPositionsAtDeadline(
           q.start, q.goal, q.movement_time_s, q.deadline_s, 4000, e)) {
    prequential_spread += (x - centre).norm() / 4000.0;
  }
  EXPECT_LT(spread, prequential_spread);
  // The option is part of the fingerprint, and a state restores the same slope.
  EXPECT_NE(with.Fingerprint(), without.Fingerprint());
  const BodyModel restored = BodyModel::FromState(with.State());
  EXPECT_EQ(restored.residual_trend_slope(), beta);
  EXPECT_EQ(restored.Fingerprint(), with.Fingerprint());
}

// With deadline_residual_centred a draw from a residual is E_N + r_k − r̄, r̄ the residuals' mean
// under the query's kernel weights (the bias of the models they were made by): with almost every
// draw from a residual, the draws' mean is today's expectation, where without centring it is that
// expectation plus r̄. Each r̄ here is computed independently, from the kernel's weights.
TEST(BodyModelDeadline, CentredResidualsKeepTheirSpreadAndDropTheirMean) {
  BodyModelOptions centred, plain;
  centred.deadline_residual_prior_count = plain.deadline_residual_prior_count = 1e-6;
  centred.deadline_residual_centred = true;
  // Few reaches: the early model's errors are far from today's (the prequential bias is large).
  const auto [with, without] = deadline::LearntWithAndWithout(centred, 60, 41, plain);
  const std::vector<DeadlineResidual>& r = with.deadline_residuals();
  ASSERT_EQ(r.size(), 60u);
  const DeadlineResidual& q = r[5];
  Eigen::Matrix<double, 6, 1> query;
  query << q.start, q.goal, q.movement_time_s, q.deadline_s;
  std::vector<double> w;
  with.residual_kernel().Weights(r, r.size(), query, with.residual_bandwidth(), r.size(), w);
  Eigen::Vector2d bias = Eigen::Vector2d::Zero();
  double total = 0, spread_of_residuals = 0;
  for (std::size_t j = 0; j < r.size(); ++j) {
    bias += w[j] * r[j].error;
    total += w[j];
  }
  bias /= total;
  for (std::size_t j = 0; j < r.size(); ++j)
    spread_of_residuals += w[j] * (r[j].error - bias).norm() / total;
  ASSERT_GT(bias.norm(), 0.001);  // the case the option is for: a bias of over 1 mm
  const Eigen::Vector2d expected = q.goal + with.ExpectedPositionErrorAtDeadline(
                                                q.start, q.goal, q.movement_time_s, q.deadline_s);
  constexpr int kDraws = 20000;
  std::mt19937_64 d(9), e(9);
  const std::vector<Eigen::Vector2d> cd = with.SampleCalibratedPositionsAtDeadline(
      q.start, q.goal, q.movement_time_s, q.deadline_s, kDraws, d);
  const std::vector<Eigen::Vector2d> pd = without.SampleCalibratedPositionsAtDeadline(
      q.start, q.goal, q.movement_time_s, q.deadline_s, kDraws, e);
  Eigen::Vector2d cm = Eigen::Vector2d::Zero(), pm = Eigen::Vector2d::Zero();
  for (int i = 0; i < kDraws; ++i) {
    cm += cd[static_cast<std::size_t>(i)] / kDraws;
    pm += pd[static_cast<std::size_t>(i)] / kDraws;
  }
  // The Monte Carlo error of a mean of 20 000 draws of a spread of a few mm is ≈ 0.05 mm.
  EXPECT_LT((cm - expected).norm(), 2e-4);
  EXPECT_LT((pm - (expected + bias)).norm(), 2e-4);
  // The same residuals, shifted: each centred draw is a plain one minus r̄ (same random stream).
  for (int i = 0; i < kDraws; ++i) {
    EXPECT_LT((cd[static_cast<std::size_t>(i)] - (pd[static_cast<std::size_t>(i)] - bias)).norm(),
              1e-12);
  }
  double spread = 0;
  for (const Eigen::Vector2d& x : cd) spread += (x - cm).norm() / kDraws;
  EXPECT_NEAR(spread, spread_of_residuals, 3e-4);
  EXPECT_NE(with.Fingerprint(), without.Fingerprint());
}

// deadline_residual_time_scale_s (issue 13, twelfth round) sets the kernel's bandwidth over T and
// τ in seconds and leaves the positions' alone. With the deadline GMM's 0.3 s, a reach still in
// flight at its deadline counts for a plan that lands long before its own; a narrower time scale
// leaves the draws of such a plan the errors of reaches that had landed, as the real touches have.
TEST(BodyModelDeadline, ATimeScaleKeepsTheErrorsOfReachesInFlightOutOfPlansThatLand) {
  BodyModelOptions narrow;
  narrow.deadline_residual_time_scale_s = 0.05;
  const auto [with, without] = deadline::LearntWithAndWithout(narrow, 300, 17);
  const Eigen::Matrix<double, 6, 1> base = without.residual_kernel().scales;
  const Eigen::Matrix<double, 6, 1> scales = with.residual_kernel().scales;
  EXPECT_EQ(base.tail<2>(), Eigen::Vector2d::Constant(0.3));
  EXPECT_EQ(scales.head<4>(), base.head<4>());
  EXPECT_EQ(scales.tail<2>(), Eigen::Vector2d::Constant(0.05));
  // The weights' closed form: a residual 0.05 s from the query in τ alone weighs exp(−½).
  std::vector<DeadlineResidual> one(1);
  one[0].start = Eigen::Vector2d(0.05, 0.05);
  one[0].goal = Eigen::Vector2d(0.15, 0.05);
  one[0].movement_time_s = 0.5;
  one[0].deadline_s = 0.75;
  Eigen::Matrix<double, 6, 1> query = ResidualKernel::Command(one[0]);
  query(5) = 0.8;
  std::vector<double> w;
  with.residual_kernel().Weights(one, 1, query, 1.0, 1, w);
  EXPECT_NEAR(w[0], std::exp(-0.5), 1e-12);
  without.residual_kernel().Weights(one, 1, query, 1.0, 1, w);
  EXPECT_NEAR(w[0], std::exp(-0.5 * (0.05 / 0.3) * (0.05 / 0.3)), 1e-12);
  // A plan that has landed by its deadline (τ ≥ T + 0.3 in the synthetic arm): its real touches
  // scatter by the arm's 0.5 mm noise. The draws' scatter about the real touches' mean comes
  // nearer to the real touches' own with the narrow scale.
  const Eigen::Vector2d start(0.06, 0.06), goal(0.16, 0.06);
  constexpr double kT = 0.5, kTau = 1.1;
  std::mt19937_64 arm(4);
  std::vector<Eigen::Vector2d> touches;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (int i = 0; i < 2000; ++i) {
    touches.push_back(deadline::Reach(start, goal, kT, kTau, arm).touch);
    mean += touches.back() / 2000.0;
  }
  double real = 0;
  for (const Eigen::Vector2d& x : touches) real += (x - mean).norm() / 2000.0;
  const auto scatter = [&](const BodyModel& body) {
    std::mt19937_64 rng(8);
    double d = 0;
    for (const Eigen::Vector2d& x : body.SampleCalibratedPositionsAtDeadline(start, goal, kT, kTau, 4000, rng))
      d += (x - mean).norm() / 4000.0;
    return d;
  };
  const double narrow_scatter = scatter(with), wide_scatter = scatter(without);
  EXPECT_LT(std::abs(narrow_scatter - real), std::abs(wide_scatter - real));
  EXPECT_LT(narrow_scatter, wide_scatter);
  // Learnt alike; the option is part of the fingerprint and survives a state.
  for (std::size_t j = 0; j < with.deadline_residuals().size(); ++j)
    EXPECT_EQ(with.deadline_residuals()[j].error, without.deadline_residuals()[j].error);
  EXPECT_NE(with.Fingerprint(), without.Fingerprint());
  EXPECT_EQ(BodyModel::FromState(with.State()).Fingerprint(), with.Fingerprint());
  // A negative or non-finite scale is refused.
  BodyModelOptions bad;
  bad.deadline_residual_time_scale_s = -0.1;
  EXPECT_THROW(BodyModel{bad}, std::invalid_argument);
  bad.deadline_residual_time_scale_s = std::numeric_limits<double>::infinity();
  EXPECT_THROW(BodyModel{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace notereach::engine
