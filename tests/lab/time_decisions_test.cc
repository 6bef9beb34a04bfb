// Issue 13, item 3: the paper's decisions in time. Imitation's time filter (eqs. 9–11), measured
// thinking, and Algorithm 1's budget from the time left in the note.
#include "notereach/lab/imitation.h"

#include <gtest/gtest.h>

#include <chrono>
#include <iostream>
#include <random>
#include <thread>
#include <vector>

#include "notereach/lab/instrument.h"
#include "notereach/lab/teaching_run.h"

namespace notereach::lab {
namespace {

constexpr double kFastS = 0.4, kSlowS = 1.0;

// Two sounds: g1 in a 2 cm strip at x ∈ [0.19, 0.21] (any y), g0 everywhere else on the keyboard.
InstrumentLearner TwoKeyInstrument(std::mt19937_64& rng) {
  const sim::Layout layout = sim::Unimodal();
  InstrumentLearner learner({Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)}, layout);
  std::uniform_real_distribution<double> ux(0.0, layout.width_m), uy(0.0, layout.height_m);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (int i = 0; i < 600; ++i) {
    const Eigen::Vector2d x(i % 3 == 0 ? 0.19 + 0.02 * (ux(rng) / layout.width_m) : ux(rng), uy(rng));
    const bool g1 = x.x() >= 0.19 && x.x() <= 0.21;
    learner.AddSample(x, Eigen::Vector2d((g1 ? 1.0 : 0.0) + noise(rng), noise(rng)));
  }
  return learner;
}

// A body whose fast reaches land within a millimetre but a second late, and whose slow reaches are
// on time but scatter by 1.5 cm: the deadline draws (no deadline sample yet: eq. 7's landing)
// prefer the fast reach, which cannot be done before a note due 1.2 s after the command.
engine::BodyModel LateFastBody(const Eigen::Vector2d& start, std::mt19937_64& rng) {
  engine::BodyModelOptions o;
  o.gmm.initial_scale(engine::BodyModel::kPositionError) = 0.015;
  o.gmm.initial_scale(engine::BodyModel::kPositionError + 1) = 0.015;
  engine::BodyModel body(o);
  std::uniform_real_distribution<double> gx(0.16, 0.24), gy(0.03, 0.09);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 400; ++i) {
    engine::BodySample s;
    s.start = start + 0.002 * Eigen::Vector2d(unit(rng), unit(rng));
    s.goal = Eigen::Vector2d(gx(rng), gy(rng));
    const bool fast = i % 2 == 0;
    s.movement_time_s = fast ? kFastS : kSlowS;
    s.reached = s.goal + (fast ? 0.001 : 0.015) * Eigen::Vector2d(unit(rng), unit(rng));
    s.time_s = s.movement_time_s + (fast ? 1.0 : 0.0) + 0.03 * unit(rng);
    body.Add(s);
  }
  return body;
}

ReachPlan PlanWith(TimeFilter filter, const InstrumentLearner& instrument, const engine::BodyModel& body,
                   const Eigen::Vector2d& start, double deadline_s) {
  ImitationOptions o;
  o.movement_times = {kFastS, kSlowS};
  o.candidates = 8;
  o.end_samples = 64;
  o.time_filter = filter;
  ReachPlanner planner(instrument, body, kFastS, o);
  std::mt19937_64 rng(7);
  return planner.Plan(start, /*goal=*/1, deadline_s, /*use_body_model=*/true, rng);
}

TEST(TimeFilter, RefusesAReachThatCannotBeOnTimeWhereTheLandingAlonePickedIt) {
  std::mt19937_64 rng(1);
  const InstrumentLearner instrument = TwoKeyInstrument(rng);
  const Eigen::Vector2d start(0.05, 0.06);
  const engine::BodyModel body = LateFastBody(start, rng);
  const double deadline_s = 1.2;
  // The fast reach is late for sure (Δt ≈ 1 s against a margin of 0.8 s); the slow one is on time.
  EXPECT_LT(body.ProbabilityOnTime(start, {0.2, 0.06}, kFastS, deadline_s - kFastS), 0.01);
  EXPECT_GT(body.ProbabilityOnTime(start, {0.2, 0.06}, kSlowS, deadline_s - kSlowS), 0.99);

  const ReachPlan old = PlanWith(TimeFilter::kOff, instrument, body, start, deadline_s);
  EXPECT_EQ(old.movement_time_s, kFastS) << "the landing alone picks the precise, late reach";
  EXPECT_LT(old.on_time, 0.01);
  for (const TimeFilter filter : {TimeFilter::kProduct, TimeFilter::kRest}) {
    const ReachPlan plan = PlanWith(filter, instrument, body, start, deadline_s);
    std::cout << "filter " << static_cast<int>(filter) << ": T " << plan.movement_time_s << ", on time "
              << plan.on_time << ", score " << plan.score << " (off: score " << old.score << ")\n";
    EXPECT_EQ(plan.movement_time_s, kSlowS);
    EXPECT_GT(plan.on_time, 0.99);
    EXPECT_GT(plan.score, 0.0);
    EXPECT_LE(plan.score, 1.0);
  }
  // With time to spare, the fast reach is on time too, and every filter keeps the surer landing.
  for (const TimeFilter filter : {TimeFilter::kOff, TimeFilter::kProduct, TimeFilter::kRest}) {
    EXPECT_EQ(PlanWith(filter, instrument, body, start, 2.5).movement_time_s, kFastS) << static_cast<int>(filter);
  }
}

TEST(MeasuredThinking, AdvancesTheClockByTheElapsedWallTime) {
  SimWorld world(WorldOptions{});
  const double before = world.now_s();
  const auto wall_start = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  const double charged = ChargeMeasuredThinking(world, wall_start);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  EXPECT_GE(charged, 0.030);
  EXPECT_LE(charged, wall);
  EXPECT_DOUBLE_EQ(world.now_s() - before, charged);
}

TEST(AutoBudget, IsTheTimeLeftBeforeTheReachMustStartAndNeverBelowTheFloor) {
  InstrumentOptions o;
  o.auto_budget = true;
  // A note ending at 1.3 s, now 0.5 s, min movement 0.4 s, margin 0.05 s: 0.35 s to think.
  EXPECT_DOUBLE_EQ(AutoBudgetS(o, 1.3, 0.5, 0.4), 1.3 - 0.5 - 0.4 - o.reach_margin_s);
  EXPECT_DOUBLE_EQ(AutoBudgetS(o, 0.8, 0.5, 0.4), o.auto_budget_floor_s);
  EXPECT_GT(o.auto_budget_floor_s, 0.0);
  EXPECT_THROW(AutoBudgetS(o, std::numeric_limits<double>::quiet_NaN(), 0.5, 0.4), std::invalid_argument);
}

TEST(AutoBudget, ScoresMoreCandidatesWhenMoreOfTheNoteIsLeft) {
  std::mt19937_64 rng(3);
  InstrumentOptions io;
  io.candidates = 0;  // no count cap: the time decides
  io.auto_budget = true;
  const sim::Layout layout = sim::Unimodal();
  InstrumentLearner learner({Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)}, layout, io);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 60; ++i) {
    const Eigen::Vector2d x(layout.width_m * u(rng), layout.height_m * u(rng));
    learner.AddSample(x, Eigen::Vector2d(x.x() > 0.14 ? 1.0 : 0.0, 0.0));
  }
  auto scored = [&](double event_end_s) {
    const double budget_s = AutoBudgetS(io, event_end_s, /*now_s=*/0.0, /*min_movement_time_s=*/0.4);
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(budget_s));
    return learner.Choose(rng, deadline).candidates_scored;
  };
  const int little = scored(0.4);   // nothing left: the floor
  const int much = scored(0.65);    // 0.2 s left
  std::cout << "auto budget: " << little << " candidates at the floor, " << much << " with 0.2 s left\n";
  EXPECT_GE(little, 1);
  EXPECT_GT(much, 2 * little);
}

// Exploration with the auto budget thinks within the note and charges what it took.
TEST(AutoBudget, ExplorationThinksWithinTheNote) {
  SimWorld world(WorldOptions{.seed = 5});
  std::vector<Eigen::VectorXd> goals;
  for (const HeardEvent& h : world.Listen(sim::ParseSequence("C:0.5 F:0.5 D:0.5 E:1"))) goals.push_back(h.sound);
  InstrumentOptions io;
  io.candidates = 0;
  io.auto_budget = true;
  InstrumentLearner learner(goals, world.oracle().layout(), io);
  int steps = 0, decisions = 0;
  Explore(world, learner, 6, [&](const ExplorationStep& s) {
    // A note during which a reach was on its way past the onset makes no decision (reach_ahead).
    if (s.sample > 1 && s.selection.position.size() > 0) {
      ++decisions;
      EXPECT_GE(s.selection.candidates_scored, 1);
      EXPECT_LT(s.selection.elapsed_s, 2.0);  // at most about the longest note
    }
    ++steps;
    return true;
  });
  EXPECT_EQ(steps, 6);
  EXPECT_GE(decisions, 1);  // wall-time budgets: how many notes pass without one depends on the machine
}

// How success is estimated does not change what is played: the estimate draws from its own
// stream, so two estimators (the GMM's draws, the residual draws) are compared on the very same
// attempts (issue 13, fourth round: without this, switching the estimator re-drew every later
// decision, and the per-world calibration figures moved as much with that as with the method).
TEST(CalibratedDraws, TheEstimatorDoesNotChangeTheAttempts) {
  auto attempts = [](double prior_count) {
    ImitationExperimentOptions o;
    o.common.layout = sim::Multimodal();
    o.common.seed = 11;
    o.body_reaches = 80;
    o.imitation.attempts = 24;
    o.body.deadline_residual_prior_count = prior_count;
    TeachingRun teaching(TeachingOptions(o, 0));
    teaching.Demonstrate(sim::ParseSequence(o.common.goals));
    teaching.Explore(120, ExploreSettings{.candidates = 40}, false);
    teaching.Practise(o.body_reaches);
    return teaching.Imitate(o.imitation.attempts, true);
  };
  const std::vector<PairAttempt> gmm = attempts(0), residual = attempts(2);
  ASSERT_EQ(gmm.size(), residual.size());
  int estimates_differ = 0;
  for (std::size_t i = 0; i < gmm.size(); ++i) {
    EXPECT_EQ(gmm[i].touch_K, residual[i].touch_K) << i;
    EXPECT_EQ(gmm[i].command_K, residual[i].command_K) << i;
    EXPECT_EQ(gmm[i].success, residual[i].success) << i;
    estimates_differ += gmm[i].estimated != residual[i].estimated;
  }
  EXPECT_GT(estimates_differ, 0);
}

}  // namespace
}  // namespace notereach::lab
