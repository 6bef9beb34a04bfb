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

}  // namespace
}  // namespace notereach::lab
