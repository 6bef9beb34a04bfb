// The body model's conditionals against the closed form of the joint, and the §IV-C probability of
// success built on them.
#include "notereach/engine/body_model.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "engine/body_model_test_util.h"
#include "notereach/engine/special_functions.h"

namespace notereach::engine {
namespace {

using testing::kInf;
using testing::kNaN;
using testing::Trained;
using testing::Trained150;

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

}  // namespace
}  // namespace notereach::engine
