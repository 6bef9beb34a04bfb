// The recalibration's weights and RecalibrationRelevance::kBelieved (issue 13's fourteenth round).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "lab/lab_test_util.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/self_evaluation.h"

namespace notereach::lab {
namespace {

SuccessForecast Aimed(int goal, double estimated, bool heard, Eigen::Vector2d target) {
  SuccessForecast f{goal, estimated, heard, /*rehearsal=*/true};
  f.target_K = target;
  return f;
}

// Forecasts of one goal at several levels, with outcomes that make a map other than the identity.
std::vector<SuccessForecast> Mixed() {
  std::vector<SuccessForecast> f;
  for (int i = 0; i < 24; ++i) {
    const double p = 0.1 + 0.035 * i;
    f.push_back(Aimed(0, p, i % 3 != 0, {0.05, 0.02}));
  }
  return f;
}

TEST(SuccessRecalibration, AWeightCountsAForecastThatManyTimes) {
  const std::vector<SuccessForecast> f = Mixed();
  // Weight 0 is the fit without the forecast.
  std::vector<double> w(f.size(), 1.0);
  std::vector<SuccessForecast> kept;
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (i % 4 == 1) {
      w[i] = 0;
    } else {
      kept.push_back(f[i]);
    }
  }
  const auto weighted = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, &w);
  const auto subset = SuccessRecalibration::Fit(kept, 1);
  EXPECT_NEAR(weighted.Map(0).first, subset.Map(0).first, 1e-9);
  EXPECT_NEAR(weighted.Map(0).second, subset.Map(0).second, 1e-9);
  // Weight 2 is the forecast twice.
  std::vector<double> twice(f.size(), 1.0);
  std::vector<SuccessForecast> doubled = f;
  for (std::size_t i = 0; i < f.size(); i += 5) {
    twice[i] = 2;
    doubled.push_back(f[i]);
  }
  const auto heavy = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, &twice);
  const auto repeated = SuccessRecalibration::Fit(doubled, 1);
  EXPECT_NEAR(heavy.Map(0).first, repeated.Map(0).first, 1e-9);
  EXPECT_NEAR(heavy.Map(0).second, repeated.Map(0).second, 1e-9);
  // Every weight 0 is the identity (the prior's mean).
  const std::vector<double> none(f.size(), 0.0);
  const auto prior = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, &none);
  EXPECT_NEAR(prior.Map(0).first, 0.0, 1e-12);
  EXPECT_NEAR(prior.Map(0).second, 1.0, 1e-12);
}

TEST(SuccessRecalibration, RefusesBadWeights) {
  const std::vector<SuccessForecast> f = Mixed();
  const auto fit = [&f](std::vector<double> w) {
    return SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, &w);
  };
  EXPECT_THROW(fit(std::vector<double>(f.size() - 1, 1.0)), std::invalid_argument);
  std::vector<double> w(f.size(), 1.0);
  w[3] = -0.5;
  EXPECT_THROW(fit(w), std::invalid_argument);
  w[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(fit(w), std::invalid_argument);
  w[3] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(fit(w), std::invalid_argument);
}

// The hand-made model believes goal 1 sounds around (5, 2) cm and goal 2 around (11, 2) cm.
TEST(BelievedRelevance, KeepsTheForecastsAimedWhereTheGoalIsStillBelievedToSound) {
  const InstrumentLearner instrument = testing::HandMadeInstrument();
  const engine::BodyModel body;
  ReachPlanner planner(instrument, body, 0.4, ImitationOptions{});
  const std::vector<SuccessForecast> f = {Aimed(0, 0.5, true, {0.05, 0.02}), Aimed(0, 0.5, false, {0.11, 0.02}),
                                          Aimed(1, 0.5, true, {0.11, 0.021}), Aimed(1, 0.5, false, {0.05, 0.02}),
                                          SuccessForecast{0, 0.5, false, true}};
  EXPECT_EQ(BelievedRelevance(f, planner), (std::vector<double>{1, 0, 1, 0, 1}));
}

// The fourteenth round's diagnosis in miniature: practice aimed goal 1 first where goal 2 turned
// out to sound (and failed), then where goal 1 sounds (and succeeded). Fitted over all of them,
// the map announces a plan aimed where goal 1 sounds far below what those reaches did.
TEST(BelievedRelevance, AGoalsOldAimsDoNotLowerTheMapOfItsNewOnes) {
  const InstrumentLearner instrument = testing::HandMadeInstrument();
  const engine::BodyModel body;
  ReachPlanner planner(instrument, body, 0.4, ImitationOptions{});
  std::vector<SuccessForecast> f;
  for (int i = 0; i < 20; ++i) f.push_back(Aimed(0, 0.6, i == 0, {0.11, 0.02}));
  for (int i = 0; i < 12; ++i) f.push_back(Aimed(0, 0.6, i != 0, {0.05, 0.02}));
  const std::vector<double> w = BelievedRelevance(f, planner);
  const auto all = SuccessRecalibration::Fit(f, 1);
  const auto believed = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, &w);
  EXPECT_LT(all.Apply(0, 0.6), 0.45);        // 12 of 32 heard
  EXPECT_GT(believed.Apply(0, 0.6), 0.75);   // 11 of 12 heard
}

// Two places the robot aimed goal 1 at: at (5, 2) cm the reaches were heard 1 time in 6, at
// (11, 2) cm 11 times in 12, at the same forecasts.
std::vector<SuccessForecast> TwoPlaces() {
  std::vector<SuccessForecast> f;
  for (int i = 0; i < 24; ++i) {
    const bool near_first = i % 2 == 0;
    SuccessForecast x = Aimed(0, 0.6, near_first ? i % 12 == 0 : i != 23, {0, 0});
    x.command_K = near_first ? Eigen::Vector2d(0.05, 0.02) : Eigen::Vector2d(0.11, 0.02);
    f.push_back(x);
  }
  return f;
}

TEST(SuccessRecalibration, NearAPlansCommandIsTheFitWeightedByTheKernelAroundIt) {
  const std::vector<SuccessForecast> f = TwoPlaces();
  const double near = 0.01;
  const auto fit = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, nullptr, near);
  // Without a command, and with near_m 0, the map is the one over every forecast.
  const auto plain = SuccessRecalibration::Fit(f, 1);
  EXPECT_EQ(fit.Apply(0, 0.6), plain.Apply(0, 0.6));
  EXPECT_EQ(fit.Map(0), plain.Map(0));
  const Eigen::Vector2d command(0.06, 0.025);
  EXPECT_EQ(plain.Apply(0, 0.6, 0, 0, &command), plain.Apply(0, 0.6));
  // With a command: the fit whose weights are the kernel's, computed here.
  std::vector<double> w;
  for (const SuccessForecast& x : f) w.push_back(std::exp(-0.5 * (x.command_K - command).squaredNorm() / (near * near)));
  const auto weighted = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, &w);
  EXPECT_NEAR(fit.Apply(0, 0.6, 0, 0, &command), weighted.Apply(0, 0.6), 1e-12);
  // Each place gets (about) its own rate; the map over both, the pooled one.
  const Eigen::Vector2d first(0.05, 0.02), second(0.11, 0.02);
  EXPECT_LT(fit.Apply(0, 0.6, 0, 0, &first), 0.35);
  EXPECT_GT(fit.Apply(0, 0.6, 0, 0, &second), 0.8);
  EXPECT_GT(plain.Apply(0, 0.6), 0.4);
  EXPECT_LT(plain.Apply(0, 0.6), 0.65);
  // Far from every forecast's command, the prior: the identity.
  const Eigen::Vector2d far(0.25, 0.1);
  EXPECT_NEAR(fit.Apply(0, 0.6, 0, 0, &far), 0.6, 1e-6);
  // A forecast recorded without a command keeps its weight wherever the plan goes.
  std::vector<SuccessForecast> unrecorded = f;
  for (SuccessForecast& x : unrecorded) x.command_K.setZero();
  const auto everywhere =
      SuccessRecalibration::Fit(unrecorded, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, nullptr, near);
  EXPECT_NEAR(everywhere.Apply(0, 0.6, 0, 0, &far), plain.Apply(0, 0.6), 1e-12);
}

TEST(SuccessRecalibration, NearAPlansCommandTheGoalPriorDrawsTowardsTheGoalsOwnMap) {
  const std::vector<SuccessForecast> f = TwoPlaces();
  const double near = 0.01;
  const auto goal = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, nullptr,
                                              near, RecalibrationNearPrior::kGoal);
  const auto identity = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff,
                                                  nullptr, near, RecalibrationNearPrior::kIdentity);
  const auto plain = SuccessRecalibration::Fit(f, 1);
  // Fit's own maps do not depend on the refit's prior.
  EXPECT_EQ(goal.Map(0), plain.Map(0));
  // Far from every forecast's command, the goal's map, where the identity prior gives the identity.
  const Eigen::Vector2d far(0.25, 0.1);
  EXPECT_NEAR(goal.Apply(0, 0.6, 0, 0, &far), plain.Apply(0, 0.6), 1e-12);
  EXPECT_NEAR(goal.Apply(0, 0.3, 0, 0, &far), plain.Apply(0, 0.3), 1e-12);
  EXPECT_NEAR(identity.Apply(0, 0.6, 0, 0, &far), 0.6, 1e-12);
  // Near a place, the MAP under 𝒩((a_g, b_g), 1): the gradient of the log-posterior vanishes. The
  // map (a, b) is read back from Apply at two forecasts (logit p' = a + b · logit p).
  const auto logit = [](double p) { return std::log(p / (1 - p)); };
  for (const Eigen::Vector2d& command : {Eigen::Vector2d(0.05, 0.02), Eigen::Vector2d(0.11, 0.02), Eigen::Vector2d(0.08, 0.02)}) {
    const double l1 = logit(0.6), l2 = logit(0.3);
    const double b = (logit(goal.Apply(0, 0.6, 0, 0, &command)) - logit(goal.Apply(0, 0.3, 0, 0, &command))) / (l1 - l2);
    const double a = logit(goal.Apply(0, 0.6, 0, 0, &command)) - b * l1;
    const auto [a_g, b_g] = plain.Map(0);
    Eigen::Vector2d gradient(a - a_g, b - b_g);
    for (const SuccessForecast& x : f) {
      const double w = std::exp(-0.5 * (x.command_K - command).squaredNorm() / (near * near));
      const double l = logit(x.estimated);
      gradient += w * (1 / (1 + std::exp(-(a + b * l))) - (x.heard_goal ? 1.0 : 0.0)) * Eigen::Vector2d(1, l);
    }
    EXPECT_LT(gradient.norm(), 1e-8) << command.transpose();
  }
  // Each place still gets (about) its own rate.
  const Eigen::Vector2d first(0.05, 0.02), second(0.11, 0.02);
  EXPECT_LT(goal.Apply(0, 0.6, 0, 0, &first), 0.35);
  EXPECT_GT(goal.Apply(0, 0.6, 0, 0, &second), 0.8);
}

TEST(SuccessRecalibration, RefusesABadKernelScale) {
  const std::vector<SuccessForecast> f = TwoPlaces();
  for (double near : {-0.01, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    EXPECT_THROW(SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kOff, nullptr, near),
                 std::invalid_argument)
        << near;
  }
}

}  // namespace
}  // namespace notereach::lab
