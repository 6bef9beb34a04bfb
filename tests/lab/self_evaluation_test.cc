#include "notereach/lab/self_evaluation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <tuple>

#include "notereach/lab/experiments.h"
#include "notereach/lab/imitation.h"
#include "lab/lab_test_util.h"

namespace notereach::lab {
namespace {

using testing::HandMadeInstrument;

TEST(ReachPlanner, GoalProbabilityFollowsTheInstrumentModel) {
  const InstrumentLearner instrument = HandMadeInstrument();
  const engine::BodyModel body;
  ReachPlanner planner(instrument, body, 0.4, ImitationOptions{});
  EXPECT_GT(planner.GoalProbability({0.05, 0.02}, 0), 0.95);
  EXPECT_LT(planner.GoalProbability({0.05, 0.02}, 1), 0.05);
  EXPECT_GT(planner.GoalProbability({0.11, 0.02}, 1), 0.95);
  EXPECT_LT(planner.GoalProbability({0.11, 0.02}, 2), 0.05);
  std::mt19937_64 rng(1);
  EXPECT_TRUE(planner.Candidates(2, 4, rng).empty());
  const std::vector<Eigen::Vector2d> c = planner.Candidates(1, 4, rng);
  ASSERT_EQ(c.size(), 4u);
  for (const auto& x : c) EXPECT_LT((x - Eigen::Vector2d(0.11, 0.02)).norm(), 0.03);
}

// The success the robot reports is scored on the calibrated draws (the errors its body model
// made on similar reaches); plans are compared on the model's own draws.
TEST(ReachPlanner, ReportsSuccessOnCalibratedDrawsAndComparesOnTheModels) {
  const InstrumentLearner instrument = HandMadeInstrument();
  engine::BodyModel body;
  std::mt19937_64 rng(4);
  std::normal_distribution<double> n(0.0, 0.001);
  // Reaches from goal 1 (5, 2) cm to goal 2 (11, 2) cm whose touch at the deadline is 4.5 cm to
  // either side of the goal, alternately: short of it, the touch is nearer goal 1's region.
  for (int i = 0; i < 200; ++i) {
    engine::DeadlineSample s;
    s.start = Eigen::Vector2d(0.05 + n(rng), 0.02 + n(rng));
    s.goal = Eigen::Vector2d(0.11 + n(rng), 0.02 + n(rng));
    s.movement_time_s = 0.5;
    s.deadline_s = 0.6;
    s.touch = s.goal + Eigen::Vector2d(i % 2 == 0 ? 0.045 : -0.045, 0.0);
    body.AddAtDeadline(s);
  }
  ReachPlanner planner(instrument, body, 0.4, ImitationOptions{});
  const Eigen::Vector2d start(0.05, 0.02), command(0.11, 0.02);
  std::mt19937_64 a(9), b(9);
  const double calibrated = planner.EstimateCalibratedSuccess(start, command, 0.5, 0.6, 1, 400, a);
  double by_hand = 0;
  for (const Eigen::Vector2d& x : body.SampleCalibratedPositionsAtDeadline(start, command, 0.5, 0.6, 400, b)) {
    by_hand += planner.GoalProbability(x, 1) / 400;
  }
  EXPECT_NEAR(calibrated, by_hand, 1e-12);
  // Half the reaches fall short into goal 1's region.
  EXPECT_NEAR(calibrated, 0.5, 0.1);
  std::mt19937_64 c(2);
  const ReachPlan plan = planner.Plan(start, 1, 0.6, true, c);
  // The planner aims past goal 2 (its model's draws say the short half then lands nearer it); the
  // success it reports is the calibrated estimate of that command.
  EXPECT_GT(plan.command.x(), 0.115);
  std::mt19937_64 d(3);
  EXPECT_NEAR(plan.success, planner.EstimateCalibratedSuccess(start, plan.command, plan.movement_time_s, 0.6, 1, 4000, d),
              0.08);
  // In this world the touch is the command ± 4.5 cm: aimed under 1 cm past goal 2, the short half
  // still lands nearer goal 1 (short of 8 cm), so the truth stays 0.5, and so does the report.
  EXPECT_LT(plan.command.x(), 0.12);
  EXPECT_NEAR(plan.success, 0.5, 0.1);
}

TEST(SelfEvaluation, SaysWhatItHasNotFoundAndMultipliesThePairs) {
  const InstrumentLearner instrument = HandMadeInstrument();
  const engine::BodyModel body;  // no reach yet: the priors
  std::mt19937_64 rng(7);
  const SelfEvaluation self = EvaluateSelf(instrument, body, GoalDurations(instrument), sim::ControllerOptions{}, rng, 20);
  ASSERT_EQ(self.estimated_precision.size(), 3u);
  EXPECT_GT(self.estimated_precision[0], 0.5);
  ASSERT_EQ(self.pairs.size(), 3u);
  double product = 1;
  for (int i = 0; i < 3; ++i) {
    const PairEstimate& p = self.pairs[static_cast<std::size_t>(i)];
    EXPECT_EQ(p.from, i);
    EXPECT_EQ(p.to, (i + 1) % 3);
    EXPECT_GE(p.success, 0.0);
    EXPECT_LE(p.success, 1.0);
    EXPECT_FALSE(p.text.empty());
    product *= p.success;
  }
  EXPECT_DOUBLE_EQ(self.sequence_success, product);
  // 2→3 and 3→1 involve goal 3, which the robot never heard.
  // Imitation would still try where goal 3 most likely is; nothing sounds like it there.
  EXPECT_LT(self.pairs[1].success, 0.05);
  EXPECT_NE(self.pairs[1].text.find("I have not found where goal 3 sounds yet"), std::string::npos) << self.pairs[1].text;
  EXPECT_NE(self.pairs[2].text.find("goal 3"), std::string::npos) << self.pairs[2].text;
  EXPECT_NE(self.sequence_text.find("unlikely"), std::string::npos);
  // 6 cm in 0.5 s with a 1 cm prior error on 4 cm keys: possible, not sure.
  EXPECT_GT(self.pairs[0].success, 0.0);
  std::vector<double> wrong = {0.5};
  EXPECT_THROW(EvaluateSelf(instrument, body, wrong, sim::ControllerOptions{}, rng, 10), std::invalid_argument);
}

// The pairwise self-evaluation starts a pair where practice stood on its first goal (issue 13,
// fifth round). States with the arm still busy at the next onset (0.03 s left) make 1→2 fail
// where the models' own draw (a start on X(goal 1) with the time the note leaves) said it could
// succeed; states with the hand on goal 1 and the note's time give the plans' own estimate; fewer
// than kMinRehearsedStates states, none, or SelfStarts::kModelled, change nothing; and only states
// of standing on the pair's first goal after a rehearsal into it count.
TEST(SelfEvaluation, PairsStartWherePracticeStoodOnTheFirstGoal) {
  const InstrumentLearner instrument = HandMadeInstrument();
  const engine::BodyModel body;
  const std::vector<double> durations = GoalDurations(instrument);
  auto evaluate = [&](const std::vector<SuccessForecast>* experience, SelfStarts starts) {
    ImitationOptions o;
    o.self_starts = starts;
    std::mt19937_64 rng(7);
    return EvaluateSelf(instrument, body, durations, sim::ControllerOptions{}, rng, 20, o, nullptr, experience);
  };
  auto states = [](int count, double deadline_s, bool after_rehearsal = true) {
    std::vector<SuccessForecast> out;
    for (int i = 0; i < count; ++i) {
      SuccessForecast f{1, 0.5, true, false, true};  // a reach towards goal 2, started on goal 1 as heard
      f.after_rehearsal = after_rehearsal;
      f.start_K = Eigen::Vector2d(0.05 + 0.001 * i, 0.02);
      f.deadline_s = deadline_s;
      out.push_back(f);
    }
    return out;
  };
  const SelfEvaluation modelled = evaluate(nullptr, SelfStarts::kModelled);
  EXPECT_EQ(evaluate(nullptr, SelfStarts::kRehearsed).pairs[0].success, modelled.pairs[0].success);  // no experience
  ASSERT_GT(modelled.pairs[0].success, 0.1);
  const std::vector<SuccessForecast> busy = states(8, 0.03);
  EXPECT_EQ(evaluate(&busy, SelfStarts::kRehearsed).pairs[0].success, 0.0);
  EXPECT_EQ(evaluate(&busy, SelfStarts::kModelled).pairs[0].success, modelled.pairs[0].success);
  const std::vector<SuccessForecast> few = states(kMinRehearsedStates - 1, 0.03);
  EXPECT_EQ(evaluate(&few, SelfStarts::kRehearsed).pairs[0].success, modelled.pairs[0].success);
  const std::vector<SuccessForecast> perturbed_into = states(8, 0.03, /*after_rehearsal=*/false);
  EXPECT_EQ(evaluate(&perturbed_into, SelfStarts::kRehearsed).pairs[0].success, modelled.pairs[0].success);
  // On goal 1 with the time its note leaves: what a plan from there estimates.
  const std::vector<SuccessForecast> ready = states(8, durations[0] - ImitationOptions{}.think_s);
  const double from_states = evaluate(&ready, SelfStarts::kRehearsed).pairs[0].success;
  ReachPlanner planner(instrument, body, sim::ControllerOptions{}.min_movement_time_s, ImitationOptions{});
  std::mt19937_64 rng(3);
  double plans = 0;
  for (const SuccessForecast& f : ready) plans += planner.Plan(f.start_K, 1, f.deadline_s, true, rng).success / 8;
  EXPECT_NEAR(from_states, plans, 0.1);
  EXPECT_GT(from_states, 0.1);
}

// A body model whose every reach is done 0.8 s after its movement time, with millimetre errors:
// a reach into goal 1 planned in a 0.5 s note is still moving when goal 1's note ends. Imitation
// makes no attempt then, and the experiments score a pair against the attempts it made (issue
// 13, eighth round). BusyArrivals::kFailure announces 1→2 near 0; kNoAttempt and kAtLeisure
// estimate the attempts made at rest on goal 1 with the note's time, kNextNote those made in
// the repeated note of goal 1 with what it leaves (0.45 s less the 0.2 s the arm is still busy
// in it), from the same models; the sequence still fails (its second pair must follow the
// first in turn and cannot). With notes long enough for the arm to be free, all are the same
// evaluation, bit for bit.
TEST(SelfEvaluation, ABusyArrivalIsNoAttemptOfThePair) {
  const InstrumentLearner instrument = HandMadeInstrument();
  engine::BodyModel body(LabBodyModelOptions());
  std::mt19937_64 noise(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> mm(0.0, 0.001);
  const std::vector<double> times = ImitationOptions{}.movement_times;
  for (int i = 0; i < 400; ++i) {
    engine::BodySample s;
    s.start = Eigen::Vector2d(0.02 + 0.12 * u(noise), 0.01 + 0.03 * u(noise));
    s.goal = Eigen::Vector2d(0.02 + 0.12 * u(noise), 0.01 + 0.03 * u(noise));
    s.movement_time_s = times[static_cast<std::size_t>(i) % times.size()];
    s.reached = s.goal + Eigen::Vector2d(mm(noise), mm(noise));
    s.time_s = s.movement_time_s + 0.8 + 0.02 * mm(noise) / 0.001;
    body.Add(s);
  }
  const auto evaluate = [&](BusyArrivals busy, const std::vector<double>& durations) {
    ImitationOptions o;
    o.busy_arrivals = busy;
    std::mt19937_64 rng(11);
    return EvaluateSelf(instrument, body, durations, sim::ControllerOptions{}, rng, 40, o);
  };
  const std::vector<double> short_notes = {0.5, 0.5, 0.5};
  const SelfEvaluation failure = evaluate(BusyArrivals::kFailure, short_notes);
  EXPECT_LT(failure.pairs[0].success, 0.05) << failure.pairs[0].text;
  for (BusyArrivals busy : {BusyArrivals::kNoAttempt, BusyArrivals::kAtLeisure, BusyArrivals::kNextNote}) {
    const SelfEvaluation e = evaluate(busy, short_notes);
    EXPECT_GT(e.pairs[0].success, 0.5) << e.pairs[0].text;
    if (busy == BusyArrivals::kNextNote) {
      EXPECT_NEAR(e.pairs[0].time_available_s, 0.25, 0.06) << e.pairs[0].text;
    } else {
      EXPECT_NEAR(e.pairs[0].time_available_s, 0.45, 1e-9) << e.pairs[0].text;
    }
    EXPECT_NE(e.pairs[0].text.find("still moving"), std::string::npos) << e.pairs[0].text;
    EXPECT_LT(e.sequence_success, 0.05);
  }
  const std::vector<double> long_notes = {3, 3, 3};
  const SelfEvaluation base = evaluate(BusyArrivals::kFailure, long_notes);
  for (BusyArrivals busy : {BusyArrivals::kNoAttempt, BusyArrivals::kAtLeisure, BusyArrivals::kNextNote}) {
    const SelfEvaluation e = evaluate(busy, long_notes);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_EQ(e.pairs[i].success, base.pairs[i].success);
      EXPECT_EQ(e.pairs[i].text, base.pairs[i].text);
    }
    EXPECT_EQ(e.sequence_success, base.sequence_success);
  }
  EXPECT_GT(base.pairs[0].success, 0.5);
}

// The rollout plays the sequence in the robot's models. Goal 3 was never heard: a walk that
// reaches for it is lost and goes back to goal 1 (so 2→3 is attempted and unlikely), and the robot
// never believes it stands on goal 3, so 3→1 is never attempted in the walks and is estimated
// alone, as each pair alone estimates it (a reach from where goal 3 most likely is: possible).
// Estimates lie in [0, 1], their product is the sequence's, and the same seed gives the same
// evaluation.
TEST(SelfEvaluation, TheRolloutPlaysTheSequenceInTheModels) {
  const InstrumentLearner instrument = HandMadeInstrument();
  const engine::BodyModel body;
  ImitationOptions rollout, pairs;
  rollout.self_evaluation = SelfEvaluationMethod::kRollout;
  pairs.self_evaluation = SelfEvaluationMethod::kPairs;
  auto evaluate = [&](const ImitationOptions& o, int draws) {
    std::mt19937_64 rng(7);
    return EvaluateSelf(instrument, body, GoalDurations(instrument), sim::ControllerOptions{}, rng, draws, o);
  };
  const SelfEvaluation a = evaluate(rollout, 60), again = evaluate(rollout, 60), b = evaluate(pairs, 60);
  ASSERT_EQ(a.pairs.size(), 3u);
  double product = 1;
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(a.pairs[i].success, again.pairs[i].success);
    EXPECT_GE(a.pairs[i].success, 0.0);
    EXPECT_LE(a.pairs[i].success, 1.0);
    product *= a.pairs[i].success;
    std::cout << "pair " << i + 1 << ": rollout " << a.pairs[i].success << ", pairs " << b.pairs[i].success << "\n";
  }
  EXPECT_DOUBLE_EQ(a.sequence_success, product);
  EXPECT_GT(a.pairs[0].success, 0.5);
  EXPECT_LT(a.pairs[1].success, 0.05);
  EXPECT_GT(a.pairs[2].success, 0.5);
  EXPECT_GT(b.pairs[2].success, 0.5);
  EXPECT_NE(a.pairs[1].text.find("I have not found where goal 3 sounds yet"), std::string::npos) << a.pairs[1].text;
  EXPECT_GT(a.pairs[0].time_available_s, 0.0);
  EXPECT_GT(a.pairs[0].reach_time_s, 0.0);
}

TEST(SelfEvaluation, DescribesLikelihoodsInWords) {
  EXPECT_EQ(DescribeLikelihood(0.82), "likely (0.82)");
  EXPECT_EQ(DescribeLikelihood(0.55), "uncertain (0.55)");
  EXPECT_EQ(DescribeLikelihood(0.21), "unlikely (0.21)");
}

double Sigmoid(double z) { return 1 / (1 + std::exp(-z)); }

// Forecasts p ~ U(0.02, 0.98) for goal `goal`, outcomes drawn with P = σ(a + b logit p).
std::vector<SuccessForecast> Forecasts(int goal, double a, double b, int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.02, 0.98), v(0.0, 1.0);
  std::vector<SuccessForecast> out;
  for (int i = 0; i < n; ++i) {
    const double p = u(rng);
    out.push_back({goal, p, v(rng) < Sigmoid(a + b * std::log(p / (1 - p)))});
  }
  return out;
}

// The penalised negative log-likelihood the fit minimises (for an independent check).
double Objective(const std::vector<SuccessForecast>& f, int goal, double a, double b) {
  double v = 0.5 * a * a + 0.5 * (b - 1) * (b - 1);
  for (const SuccessForecast& x : f) {
    if (x.goal != goal) continue;
    const double q = Sigmoid(a + b * std::log(x.estimated / (1 - x.estimated)));
    v -= x.heard_goal ? std::log(q) : std::log(1 - q);
  }
  return v;
}

TEST(SuccessRecalibration, IsTheIdentityWithoutForecasts) {
  const SuccessRecalibration none = SuccessRecalibration::Fit({}, 3), unfitted;
  for (double p : {0.01, 0.2, 0.5, 0.93}) {
    EXPECT_NEAR(none.Apply(1, p), p, 1e-12);
    EXPECT_NEAR(unfitted.Apply(0, p), p, 1e-12);
  }
  EXPECT_EQ(none.Map(2), (std::pair{0.0, 1.0}));
}

// Many forecasts: the fit recovers the map that generated the outcomes, per goal, and leaves a
// goal without forecasts alone.
TEST(SuccessRecalibration, RecoversTheMapThatMadeTheOutcomes) {
  std::mt19937_64 rng(11);
  std::vector<SuccessForecast> f = Forecasts(0, -1.0, 0.5, 20000, rng);  // over-confident
  const std::vector<SuccessForecast> timid = Forecasts(1, 0.5, 2.0, 20000, rng);
  f.insert(f.end(), timid.begin(), timid.end());
  const SuccessRecalibration r = SuccessRecalibration::Fit(f, 3);
  EXPECT_NEAR(r.Map(0).first, -1.0, 0.08);
  EXPECT_NEAR(r.Map(0).second, 0.5, 0.05);
  EXPECT_NEAR(r.Map(1).first, 0.5, 0.08);
  EXPECT_NEAR(r.Map(1).second, 2.0, 0.1);
  EXPECT_EQ(r.Map(2), (std::pair{0.0, 1.0}));
  EXPECT_NEAR(r.Apply(0, 0.9), Sigmoid(r.Map(0).first + r.Map(0).second * std::log(9.0)), 1e-12);
  // Monotone, inside (0, 1).
  double last = 0;
  for (double p = 0.0; p <= 1.0; p += 0.05) {
    const double q = r.Apply(1, p);
    EXPECT_GT(q, 0);
    EXPECT_LT(q, 1);
    EXPECT_GE(q, last);
    last = q;
  }
}

// Few forecasts: the fit is the minimum of the penalised likelihood (checked against a grid
// search), which the prior keeps near the identity.
TEST(SuccessRecalibration, FewForecastsFitTheMinimumOfThePenalisedLikelihood) {
  std::mt19937_64 rng(5);
  const std::vector<SuccessForecast> f = Forecasts(0, -2.0, 0.3, 25, rng);
  const SuccessRecalibration r = SuccessRecalibration::Fit(f, 1);
  const auto [a, b] = r.Map(0);
  double best = std::numeric_limits<double>::infinity(), best_a = 0, best_b = 0;
  auto search = [&](double a0, double a1, double b0, double b1, double step) {
    for (double x = a0; x <= a1; x += step) {
      for (double y = b0; y <= b1; y += step) {
        const double v = Objective(f, 0, x, y);
        if (v < best) std::tie(best, best_a, best_b) = std::tuple{v, x, y};
      }
    }
  };
  search(-4, 4, -2, 4, 0.05);  // coarse, then fine around the coarse minimum
  search(best_a - 0.06, best_a + 0.06, best_b - 0.06, best_b + 0.06, 0.002);
  EXPECT_NEAR(a, best_a, 0.02);
  EXPECT_NEAR(b, best_b, 0.02);
  EXPECT_LE(Objective(f, 0, a, b), best + 1e-9);
}

// Rehearsals (planned as imitation plans) that were too timid, among perturbed reaches that were
// calibrated: learning from the rehearsals alone sharpens the rehearsals' forecasts; with fewer
// than kMinRehearsalForecasts of them a goal learns from every forecast.
TEST(SuccessRecalibration, RehearsalsAloneTeachTheImitationRegime) {
  std::vector<SuccessForecast> f;
  for (int i = 0; i < 200; ++i) f.push_back({0, 0.5, i % 2 == 0, false});  // calibrated at 0.5
  for (int i = 0; i < 40; ++i) f.push_back({0, 0.5, i % 10 != 0, true});   // 90 % at 0.5
  for (int i = 0; i < kMinRehearsalForecasts - 1; ++i) f.push_back({1, 0.5, true, true});
  for (int i = 0; i < 40; ++i) f.push_back({1, 0.5, i % 2 == 0, false});
  const SuccessRecalibration all = SuccessRecalibration::Fit(f, 2);
  const SuccessRecalibration rehearsals = SuccessRecalibration::Fit(f, 2, RecalibrationData::kRehearsals);
  EXPECT_NEAR(all.Apply(0, 0.5), (100.0 + 36) / 240, 0.03);  // the pooled rate
  EXPECT_NEAR(rehearsals.Apply(0, 0.5), 0.9, 0.05);  // the prior pulls a little towards 0.5
  EXPECT_GT(rehearsals.Apply(0, 0.5), 0.85);
  // Goal 2 has too few rehearsals: both fits are the same.
  EXPECT_DOUBLE_EQ(all.Apply(1, 0.5), rehearsals.Apply(1, 0.5));
}

// Where a rehearsal started is a covariate: rehearsals that started on the previous goal succeed
// 90 % at a forecast of 0.5, those that started elsewhere 50 %. With every forecast at 0.5
// (logit 0) the MAP has a closed form in the limit of many forecasts: a → logit 0.5 = 0 for the
// others, a + c → logit 0.9; Apply is the map of a pair's attempt (f = 1). Pooling them gives
// their mixed rate.
TEST(SuccessRecalibration, TheStartCovariateSeparatesRehearsalsFromThePreviousGoal) {
  std::vector<SuccessForecast> f;
  for (int i = 0; i < 2000; ++i) {
    SuccessForecast x{0, 0.5, false, true};
    x.from_previous_goal = i % 2 == 0;
    x.heard_goal = x.from_previous_goal ? (i / 2) % 10 != 0 : (i / 2) % 2 == 0;
    f.push_back(x);
  }
  const SuccessRecalibration by_start = SuccessRecalibration::Fit(f, 1, RecalibrationData::kRehearsalsByStart);
  const SuccessRecalibration pooled = SuccessRecalibration::Fit(f, 1, RecalibrationData::kRehearsals);
  EXPECT_NEAR(by_start.Apply(0, 0.5), 0.9, 0.005);
  EXPECT_NEAR(pooled.Apply(0, 0.5), 0.7, 0.005);
  // The slope is not identified by forecasts at logit 0: it stays at its prior mean.
  EXPECT_NEAR(by_start.Map(0).second, 1.0, 1e-9);
}

// Imitation's regime is a rehearsal from the previous goal after a rehearsal: 95 % of those
// succeed at a forecast of 0.5, 70 % of those after a perturbed reach, 50 % of the others. In the
// limit of many forecasts the MAP gives logit 0.95 at f = r = 1 (kRehearsalsByRegime), while the
// start covariate alone gives the rate of every rehearsal from the previous goal.
TEST(SuccessRecalibration, TheRegimeCovariateSeparatesRehearsalsAfterRehearsals) {
  std::vector<SuccessForecast> f;
  for (int i = 0; i < 3000; ++i) {
    SuccessForecast x{0, 0.5, false, true};
    const int kind = i % 3, k = i / 3;
    x.from_previous_goal = kind != 2;
    x.after_rehearsal = kind == 0;
    x.heard_goal = kind == 0 ? k % 20 != 0 : (kind == 1 ? k % 10 < 7 : k % 2 == 0);
    f.push_back(x);
  }
  const SuccessRecalibration regime = SuccessRecalibration::Fit(f, 1, RecalibrationData::kRehearsalsByRegime);
  const SuccessRecalibration start = SuccessRecalibration::Fit(f, 1, RecalibrationData::kRehearsalsByStart);
  EXPECT_NEAR(regime.Apply(0, 0.5), 0.95, 0.005);
  EXPECT_NEAR(start.Apply(0, 0.5), 0.825, 0.005);
}

// Few forecasts of both kinds: the fit is the minimum of the penalised likelihood with the start
// covariate (a ~ N(0, σ²), b ~ N(1, σ²), c ~ N(0, σ²)), checked against perturbations of it, for the
// default σ = 1 and a wider prior.
TEST(SuccessRecalibration, TheStartCovariateFitIsTheMinimumOfThePenalisedLikelihood) {
  std::mt19937_64 rng(8);
  std::vector<SuccessForecast> f = Forecasts(0, 0.7, 0.8, 30, rng);
  for (std::size_t i = 0; i < f.size(); ++i) {
    f[i].rehearsal = true;
    f[i].from_previous_goal = i % 3 != 0;
  }
  for (const double sd : {1.0, 2.5}) {
    const SuccessRecalibration r = SuccessRecalibration::Fit(f, 1, RecalibrationData::kRehearsalsByStart, sd);
    // Recover (a, b, c) from the map of f = 1 (a + c, b) and of f = 0: Apply at two forecasts.
    const auto [ac, b] = r.Map(0);
    const auto objective = [&](double a, double slope, double c) {
      double v = (0.5 * a * a + 0.5 * (slope - 1) * (slope - 1) + 0.5 * c * c) / (sd * sd);
      for (const SuccessForecast& x : f) {
        const double q = Sigmoid(a + slope * std::log(x.estimated / (1 - x.estimated)) + (x.from_previous_goal ? c : 0.0));
        v -= x.heard_goal ? std::log(q) : std::log(1 - q);
      }
      return v;
    };
    // Minimise over c along the line a = ac − c (the fit's own a + c), then check no step of any
    // parameter lowers the objective.
    double best_c = 0, best = std::numeric_limits<double>::infinity();
    for (double c = -3; c <= 3; c += 0.0005) {
      const double v = objective(ac - c, b, c);
      if (v < best) std::tie(best, best_c) = std::pair{v, c};
    }
    const double a = ac - best_c;
    for (const double h : {1e-3, -1e-3}) {
      EXPECT_GE(objective(a + h, b, best_c), best - 1e-9) << sd;
      EXPECT_GE(objective(a, b + h, best_c), best - 1e-9) << sd;
      EXPECT_GE(objective(a, b, best_c + h), best - 1e-9) << sd;
    }
  }
}

// The slack covariate's closed forms: lateness is how far T overruns τ, in 0.1 s, bounded at
// 0.3 s; slack is τ − T both ways; either is 0 when T or τ was not recorded, and off is 0.
TEST(SuccessRecalibration, TheSlackCovariateIsTheTimeAPlanOverrunsItsDeadline) {
  using S = RecalibrationSlack;
  EXPECT_DOUBLE_EQ(RecalibrationSlackCovariate(S::kLateness, 0.4, 0.25), 1.5);
  EXPECT_DOUBLE_EQ(RecalibrationSlackCovariate(S::kLateness, 0.4, 0.45), 0.0);
  EXPECT_DOUBLE_EQ(RecalibrationSlackCovariate(S::kLateness, 0.6, 0.1), 3.0);
  EXPECT_NEAR(RecalibrationSlackCovariate(S::kSlack, 0.4, 0.25), -1.5, 1e-12);
  EXPECT_NEAR(RecalibrationSlackCovariate(S::kSlack, 0.3, 0.42), 1.2, 1e-12);
  EXPECT_DOUBLE_EQ(RecalibrationSlackCovariate(S::kSlack, 0.2, 0.9), 3.0);
  EXPECT_DOUBLE_EQ(RecalibrationSlackCovariate(S::kOff, 0.6, 0.1), 0.0);
  EXPECT_DOUBLE_EQ(RecalibrationSlackCovariate(S::kLateness, 0.6, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(RecalibrationSlackCovariate(S::kSlack, 0.0, 0.3), 0.0);
}

// Reaches that land in time succeed 90 % at a forecast of 0.5, those 0.2 s late at the onset
// 20 %. With every forecast at 0.5 (logit 0) the MAP has a closed form in the limit of many
// forecasts: a → logit 0.9 at lateness 0 and a + 2 s → logit 0.2 at lateness 2 (0.2 s), so Apply
// gives each regime its own rate at the plan's own T and τ, while the plain map gives the pooled
// rate to both. A forecast stored without T and τ counts as in time.
TEST(SuccessRecalibration, TheLatenessCovariateSeparatesReachesInFlightAtTheOnset) {
  std::vector<SuccessForecast> f;
  for (int i = 0; i < 4000; ++i) {
    SuccessForecast x{0, 0.5, false, false};
    const bool late = i % 2 == 0;
    x.movement_time_s = 0.4;
    x.deadline_s = late ? 0.2 : 0.45;
    x.heard_goal = late ? (i / 2) % 5 == 0 : (i / 2) % 10 != 0;
    f.push_back(x);
  }
  const SuccessRecalibration lateness =
      SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kLateness);
  const SuccessRecalibration plain = SuccessRecalibration::Fit(f, 1);
  EXPECT_NEAR(lateness.Apply(0, 0.5, 0.4, 0.45), 0.9, 0.005);
  EXPECT_NEAR(lateness.Apply(0, 0.5, 0.4, 0.2), 0.2, 0.005);
  EXPECT_NEAR(lateness.Apply(0, 0.5), 0.9, 0.005);
  EXPECT_NEAR(lateness.SlackCoefficient(0), (std::log(0.2 / 0.8) - std::log(0.9 / 0.1)) / 2, 0.02);
  EXPECT_NEAR(plain.Apply(0, 0.5, 0.4, 0.2), 0.55, 0.005);
  EXPECT_NEAR(plain.Apply(0, 0.5, 0.4, 0.45), 0.55, 0.005);
  EXPECT_EQ(plain.SlackCoefficient(0), 0.0);
  // The two-sided slack sees the same split: h = +0.5 in time, −2 late.
  const SuccessRecalibration slack =
      SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false, RecalibrationSlack::kSlack);
  EXPECT_NEAR(slack.Apply(0, 0.5, 0.4, 0.45), 0.9, 0.005);
  EXPECT_NEAR(slack.Apply(0, 0.5, 0.4, 0.2), 0.2, 0.005);
}

// A goal whose rehearsals were forecast near 0 or 1 (dev world 2, run 3, goal 2 of the default
// method: 45 of the run's 299 forecasts, estimates as practice_forecasts.csv prints them). An
// undamped Newton step from the identity overshoots there, and before issue 13's thirteenth round
// the iterates ran off to a step-function map (a + c + d = 79.8, b = 211.8: every forecast above
// 0.31 announced as 1). The fit is the MAP: gradient descent on the same penalised objective,
// run to convergence, finds the same coefficients.
TEST(SuccessRecalibration, ForecastsNearZeroOrOneFitTheMapNotAStepFunction) {
  struct Row {
    int index;
    double estimated;
    bool heard, from_previous, after_rehearsal;
  };
  const std::vector<Row> goal_rows = {
      {54, 0.9776, false, false, false}, {62, 0.9798, true, true, true}, {78, 0.9724, true, true, false},
      {80, 0.02131, false, true, false}, {85, 0.9863, true, true, true}, {90, 0.997, true, true, false},
      {94, 0.996, true, true, true}, {104, 0.9999, true, true, true}, {108, 0.9996, true, true, true},
      {112, 0.999, true, true, true}, {122, 0.1904, true, true, true}, {125, 0.9816, true, true, false},
      {130, 0.999, true, true, true}, {137, 0.9998, true, true, true}, {141, 0.9985, true, true, true},
      {146, 0.01409, false, true, false}, {151, 0.9901, true, true, true}, {154, 0.3364, false, false, false},
      {158, 0.999, true, true, true}, {161, 0.9996, true, true, true}, {169, 0.999, true, true, false},
      {174, 0.9997, true, true, true}, {180, 0.995, true, true, true}, {184, 0.9993, true, true, true},
      {193, 0.9977, true, true, true}, {196, 0.7077, true, true, false}, {200, 0.9996, false, true, false},
      {210, 0.9744, true, true, true}, {213, 0.9988, true, true, true}, {215, 6.896e-05, false, true, false},
      {220, 0.998, true, true, false}, {222, 6.674e-05, false, true, false}, {230, 0.9957, false, true, false},
      {236, 0.9979, true, true, true}, {240, 0.9992, true, true, false}, {242, 0.3695, true, true, false},
      {246, 0.9996, true, true, true}, {250, 0.06247, false, false, false}, {258, 0.6114, true, true, false},
      {262, 0.9918, true, true, true}, {268, 0.9959, true, true, false}, {281, 0.9994, true, true, true},
      {285, 0.9998, true, true, false}, {289, 0.9906, true, true, false}, {292, 0.5917, true, true, false}};
  const int n = 299;
  std::vector<SuccessForecast> f;
  std::size_t next = 0;
  for (int i = 0; i < n; ++i) {
    SuccessForecast x{0, 0.5, i % 2 == 0, true};  // another goal, calibrated at 0.5
    if (next < goal_rows.size() && goal_rows[next].index == i) {
      const Row& r = goal_rows[next++];
      x = SuccessForecast{1, r.estimated, r.heard, true};
      x.from_previous_goal = r.from_previous;
      x.after_rehearsal = r.after_rehearsal;
    }
    f.push_back(x);
  }
  const SuccessRecalibration r = SuccessRecalibration::Fit(f, 2, RecalibrationData::kRehearsalsByRegime, 1, true);
  const auto [map_a, map_b] = r.Map(1);
  ASSERT_TRUE(std::isfinite(map_a) && std::isfinite(map_b));
  EXPECT_LT(std::abs(map_b), 3.0);
  EXPECT_GT(r.Apply(1, 0.5), 0.05);
  EXPECT_LT(r.Apply(1, 0.5), 0.95);
  // The objective in (a, b, c, d, e), as Fit defines it, and its minimum by gradient descent.
  std::vector<std::array<double, 5>> x;
  std::vector<double> y;
  for (int i = 0; i < n; ++i) {
    if (f[i].goal != 1) continue;
    const double p = std::clamp(f[i].estimated, 1e-3, 1 - 1e-3);
    const double from = f[i].from_previous_goal ? 1.0 : 0.0;
    x.push_back({1.0, std::log(p / (1 - p)), from, f[i].after_rehearsal ? from : 0.0, (i + 1.0) / n - 1});
    y.push_back(f[i].heard_goal ? 1.0 : 0.0);
  }
  std::array<double, 5> t{0, 1, 0, 0, 0};
  for (int iteration = 0; iteration < 400000; ++iteration) {
    std::array<double, 5> g{t[0], t[1] - 1, t[2], t[3], t[4]};
    for (std::size_t k = 0; k < x.size(); ++k) {
      double z = 0;
      for (int j = 0; j < 5; ++j) z += t[j] * x[k][j];
      const double q = Sigmoid(z);
      for (int j = 0; j < 5; ++j) g[j] += (q - y[k]) * x[k][j];
    }
    for (int j = 0; j < 5; ++j) t[j] -= 1e-3 * g[j];
  }
  EXPECT_NEAR(map_a, t[0] + t[2] + t[3], 1e-4);
  EXPECT_NEAR(map_b, t[1], 1e-4);
}

// A robot whose reaches got better through practice than its forecasts did: every forecast says
// 0.5, and the outcomes follow logit q = α + β t, t = (i + 1)/N − 1 (−1 at the start of practice, 0
// at its end), α = logit 0.9, β = 3 (0.31 at the start). In the limit of many forecasts the
// progress covariate's MAP recovers α, so the map applied at the end of practice gives 0.9; without
// it the map gives practice's mean rate.
TEST(SuccessRecalibration, TheProgressCovariateAppliesTheMapAtTheEndOfPractice) {
  const int n = 6000, block = 100;
  const double alpha = std::log(0.9 / 0.1), beta = 3;
  std::vector<SuccessForecast> f;
  double heard = 0;
  for (int k = 0; k < n / block; ++k) {
    const double t = (k * block + block / 2.0) / n - 1;
    const int successes = static_cast<int>(std::lround(block * Sigmoid(alpha + beta * t)));
    for (int j = 0; j < block; ++j) f.push_back({0, 0.5, j < successes, false});
    heard += successes;
  }
  const SuccessRecalibration progress = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, true);
  const SuccessRecalibration plain = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, false);
  EXPECT_NEAR(progress.Apply(0, 0.5), 0.9, 0.01);
  EXPECT_NEAR(plain.Apply(0, 0.5), heard / n, 0.005);
  EXPECT_LT(plain.Apply(0, 0.5), 0.75);
  // No trend: the covariate learns none and the map is practice's rate either way.
  std::vector<SuccessForecast> flat;
  for (int i = 0; i < n; ++i) flat.push_back({0, 0.5, i % 4 != 0, false});
  EXPECT_NEAR(SuccessRecalibration::Fit(flat, 1, RecalibrationData::kAll, 1, true).Apply(0, 0.5), 0.75, 0.005);
}

// Few forecasts: with the progress covariate the fit is still the minimum of the penalised
// likelihood (a ~ N(0, σ²), b ~ N(1, σ²), e ~ N(0, σ²)), checked against perturbations of it.
TEST(SuccessRecalibration, TheProgressFitIsTheMinimumOfThePenalisedLikelihood) {
  std::mt19937_64 rng(9);
  std::vector<SuccessForecast> f = Forecasts(0, 0.4, 0.9, 40, rng);
  for (std::size_t i = f.size() / 2; i < f.size(); ++i) f[i].heard_goal = f[i].heard_goal || i % 2 == 0;
  const double n = static_cast<double>(f.size());
  const auto [a, b] = SuccessRecalibration::Fit(f, 1, RecalibrationData::kAll, 1, true).Map(0);
  const auto objective = [&](double a0, double slope, double e) {
    double v = 0.5 * a0 * a0 + 0.5 * (slope - 1) * (slope - 1) + 0.5 * e * e;
    for (std::size_t i = 0; i < f.size(); ++i) {
      const double t = static_cast<double>(i + 1) / n - 1;
      const double q = Sigmoid(a0 + slope * std::log(f[i].estimated / (1 - f[i].estimated)) + e * t);
      v -= f[i].heard_goal ? std::log(q) : std::log(1 - q);
    }
    return v;
  };
  double best_e = 0, best = std::numeric_limits<double>::infinity();
  for (double e = -4; e <= 4; e += 0.0005) {
    const double v = objective(a, b, e);
    if (v < best) std::tie(best, best_e) = std::pair{v, e};
  }
  EXPECT_GT(best_e, 0.1);  // the later half succeeds more: a rising trend
  for (const double h : {1e-3, -1e-3}) {
    EXPECT_GE(objective(a + h, b, best_e), best - 1e-9);
    EXPECT_GE(objective(a, b + h, best_e), best - 1e-9);
    EXPECT_GE(objective(a, b, best_e + h), best - 1e-9);
  }
}

TEST(SuccessRecalibration, RejectsBadForecasts) {
  EXPECT_THROW(SuccessRecalibration::Fit({{3, 0.5, true}}, 3), std::invalid_argument);
  EXPECT_THROW(SuccessRecalibration::Fit({{-1, 0.5, true}}, 3), std::invalid_argument);
  EXPECT_THROW(SuccessRecalibration::Fit({{0, 1.5, true}}, 3), std::invalid_argument);
  EXPECT_THROW(SuccessRecalibration::Fit({{0, std::nan(""), false}}, 3), std::invalid_argument);
  EXPECT_THROW(SuccessRecalibration::Fit({}, -1), std::invalid_argument);
  EXPECT_THROW(SuccessRecalibration::Fit({}, 1, RecalibrationData::kAll, 0), std::invalid_argument);
  EXPECT_THROW(SuccessRecalibration::Fit({}, 1, RecalibrationData::kAll, std::nan("")), std::invalid_argument);
}

using testing::Bof;

RunSetup SetUpWith(const InstrumentOptions& io) {
  ExperimentOptions o;
  o.instrument = io;
  return SetUpRun(o, 0, io.strategy, Bof());
}

TEST(Explore, StopsByItselfAtTheLearningPlateau) {
  InstrumentOptions io;
  io.candidates = 20;
  io.stop_on_plateau = true;
  io.plateau_draws = 30;
  // A generous threshold: every sample is "flat", so the plateau comes at max(min_samples, patience + 1).
  io.plateau = engine::PlateauOptions{.window = 5, .threshold = 1.0, .patience = 5, .min_samples = 12};
  RunSetup s = SetUpWith(io);
  int last = 0;
  bool plateau = false;
  const int learnt = Explore(*s.world, *s.learner, 200, [&](const ExplorationStep& step) {
    last = step.sample;
    plateau = step.plateau;
    EXPECT_GE(step.estimated_precision, 0.0);
    return true;
  });
  EXPECT_EQ(learnt, 12);
  EXPECT_EQ(last, 12);
  EXPECT_TRUE(plateau);
  EXPECT_EQ(s.learner->model().num_samples(), 12);
}

TEST(Explore, WithoutPlateauDetectionRunsToTheCap) {
  InstrumentOptions io;
  io.candidates = 20;
  io.plateau = engine::PlateauOptions{.window = 5, .threshold = 1.0, .patience = 5, .min_samples = 12};
  RunSetup s = SetUpWith(io);  // stop_on_plateau = false
  const int learnt = Explore(*s.world, *s.learner, 20, [&](const ExplorationStep& step) {
    EXPECT_FALSE(step.plateau);
    EXPECT_LT(step.estimated_precision, 0.0);
    return true;
  });
  EXPECT_EQ(learnt, 20);
}

// Observe's counts against a hand count: 3 goals, two whole repetitions (one all right), one cut
// short (a failed repetition, as experiment calibration counts it), an attempt in no repetition,
// attempts with and without the body model, and one from an earlier demonstration's goal.
TEST(Observe, CountsPairsByBodyModelAndWholeRepetitionsOnly) {
  const std::vector<TrialOutcome> trials = {
      {0, 1, true, false, 0},  {1, 2, false, false, 0}, {2, 0, true, false, 0},  // whole, failed
      {0, 1, true, true, 1},   {1, 2, true, true, 1},   {2, 0, true, true, 1},   // whole, all right
      {0, 1, true, true, 2},   {1, 2, false, true, 2},                          // cut short
      {2, 0, true, true, -1},                                                   // in none
      {5, 0, true, true, 3}};                                                   // goal 5: not counted
  const ObservedImitation o = Observe(trials, 3);
  ASSERT_EQ(o.pairs.size(), 3u);
  EXPECT_EQ(o.pairs[0].attempts, 3);
  EXPECT_EQ(o.pairs[0].successes, 3);
  EXPECT_EQ(o.with_body[0].attempts, 2);
  EXPECT_EQ(o.with_body[0].successes, 2);
  EXPECT_EQ(o.without_body[0].attempts, 1);
  EXPECT_EQ(o.without_body[0].successes, 1);
  EXPECT_EQ(o.pairs[1].successes, 1);
  EXPECT_EQ(o.without_body[1].successes, 0);
  EXPECT_EQ(o.pairs[2].attempts, 3);
  EXPECT_EQ(o.sequences.attempts, 3);
  EXPECT_EQ(o.sequences.successes, 1);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(o.with_body[k].attempts + o.without_body[k].attempts, o.pairs[k].attempts);
  }
  EXPECT_TRUE(Observe({}, 0).pairs.empty());
}

}  // namespace
}  // namespace notereach::lab
