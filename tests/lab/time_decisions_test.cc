// Issue 13, item 3: the paper's decisions in time. Imitation's time filter (eqs. 9–11), measured
// thinking, Algorithm 1's budget from the time left in the note, and plans scored on the command
// the world plays.
#include "notereach/lab/imitation.h"

#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <iostream>
#include <random>
#include <thread>
#include <tuple>
#include <utility>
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
// 400 practised reaches from about `start`, alternately fast and slow, to goals uniform over
// [x0, x1] × [0.03, 0.09] m; `rest(fast, noise, time_noise)` says how far from its goal each came
// to rest and how late, from standard normal draws. The body model's error scale is `scale`.
engine::BodyModel TwoSpeedBody(const Eigen::Vector2d& start, double x0, double x1, double scale, std::mt19937_64& rng,
                               const std::function<std::pair<Eigen::Vector2d, double>(bool, const Eigen::Vector2d&, double)>& rest) {
  engine::BodyModelOptions o;
  o.gmm.initial_scale(engine::BodyModel::kPositionError) = scale;
  o.gmm.initial_scale(engine::BodyModel::kPositionError + 1) = scale;
  engine::BodyModel body(o);
  std::uniform_real_distribution<double> gx(x0, x1), gy(0.03, 0.09);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 400; ++i) {
    engine::BodySample s;
    s.start = start + 0.002 * Eigen::Vector2d(unit(rng), unit(rng));
    s.goal = Eigen::Vector2d(gx(rng), gy(rng));
    const bool fast = i % 2 == 0;
    s.movement_time_s = fast ? kFastS : kSlowS;
    const Eigen::Vector2d noise(unit(rng), unit(rng));
    const auto [miss, late] = rest(fast, noise, unit(rng));
    s.reached = s.goal + miss;
    s.time_s = s.movement_time_s + late;
    body.Add(s);
  }
  return body;
}

engine::BodyModel LateFastBody(const Eigen::Vector2d& start, std::mt19937_64& rng) {
  return TwoSpeedBody(start, 0.16, 0.24, 0.015, rng, [](bool fast, const Eigen::Vector2d& noise, double time_noise) {
    return std::pair<Eigen::Vector2d, double>((fast ? 0.001 : 0.015) * noise, (fast ? 1.0 : 0.0) + 0.03 * time_noise);
  });
}

// A plan towards goal 1 with the two speeds only.
ReachPlan PlanTwoSpeeds(ImitationOptions o, const InstrumentLearner& instrument, const engine::BodyModel& body,
                        const Eigen::Vector2d& start, double deadline_s) {
  o.movement_times = {kFastS, kSlowS};
  o.candidates = 8;
  o.end_samples = 64;
  ReachPlanner planner(instrument, body, kFastS, o);
  std::mt19937_64 rng(7);
  return planner.Plan(start, /*goal=*/1, deadline_s, /*use_body_model=*/true, rng);
}

ReachPlan PlanWith(TimeFilter filter, const InstrumentLearner& instrument, const engine::BodyModel& body,
                   const Eigen::Vector2d& start, double deadline_s) {
  return PlanTwoSpeeds(ImitationOptions{.time_filter = filter}, instrument, body, start, deadline_s);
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

// Issue 13, ninth round: a plan is scored on the command the world plays. g1 sounds in the last
// 2 cm of the keyboard (x ∈ [0.26, 0.28]); fast reaches stop 3 cm short of their command, within
// a millimetre, and slow ones scatter 2 cm around it. To touch the strip at speed, the correction
// asks for a command 3 cm past the keyboard's edge, which the world clamps onto the edge: the
// touch then lands 3 cm short of the strip, on g0.
TEST(PlanCommands, AreScoredAsTheWorldPlaysThem) {
  std::mt19937_64 rng(2);
  const sim::Layout layout = sim::Unimodal();
  InstrumentLearner instrument({Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)}, layout);
  std::uniform_real_distribution<double> ux(0.0, layout.width_m), uy(0.0, layout.height_m), strip(0.26, 0.28);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 600; ++i) {
    const Eigen::Vector2d x(i % 3 == 0 ? strip(rng) : ux(rng), uy(rng));
    instrument.AddSample(x, Eigen::Vector2d((x.x() >= 0.26 ? 1.0 : 0.0) + 0.01 * unit(rng), 0.01 * unit(rng)));
  }
  const Eigen::Vector2d start(0.05, 0.06);
  const engine::BodyModel body =
      TwoSpeedBody(start, 0.18, 0.28, 0.01, rng, [](bool fast, const Eigen::Vector2d& noise, double time_noise) {
        const Eigen::Vector2d miss = fast ? Eigen::Vector2d(Eigen::Vector2d(-0.03, 0.0) + 0.001 * noise)
                                          : Eigen::Vector2d(0.02 * noise);
        return std::pair<Eigen::Vector2d, double>(miss, 0.02 * std::abs(time_noise));
      });
  ReachPlanner judge(instrument, body, kFastS, ImitationOptions{});
  auto plan = [&](PlanCommands commands) {
    const ReachPlan p = PlanTwoSpeeds(ImitationOptions{.plan_commands = commands}, instrument, body, start, 1.5);
    // What the world plays: the command clamped onto the keyboard, and its estimated success.
    const Eigen::Vector2d played = instrument.workspace().Clamp(p.command);
    std::mt19937_64 e(3);
    const double truth = judge.EstimateCalibratedSuccess(start, played, p.movement_time_s, 1.5, 1, 4000, e);
    return std::tuple(p, played, truth);
  };
  const auto [before, played_before, truth_before] = plan(PlanCommands::kAsCorrected);
  std::cout << "off the keyboard: T " << before.movement_time_s << ", command x " << before.command.x() << ", estimate "
            << before.success << ", played " << truth_before << "\n";
  EXPECT_EQ(before.movement_time_s, kFastS) << "the precise fast reach, commanded past the edge";
  EXPECT_GT(before.command.x(), layout.width_m);
  EXPECT_GT(before.success, 0.8);
  EXPECT_LT(truth_before, 0.2) << "clamped onto the edge, it lands 3 cm short of the strip";
  const auto [after, played_after, truth_after] = plan(PlanCommands::kPlayed);
  std::cout << "on the keyboard: T " << after.movement_time_s << ", command x " << after.command.x() << ", estimate "
            << after.success << ", played " << truth_after << "\n";
  EXPECT_EQ(after.command, played_after) << "the command is the one played";
  EXPECT_EQ(after.movement_time_s, kSlowS) << "the slow reach, which lands on the strip from the keyboard";
  EXPECT_GT(truth_after, truth_before + 0.3);
  EXPECT_NEAR(after.success, truth_after, 0.1) << "the estimate is that of the command played";
  // Chosen as before, estimated as played: the same command, its true chance reported.
  const auto [same, played_same, truth_same] = plan(PlanCommands::kEstimatePlayed);
  EXPECT_EQ(same.command, before.command);
  EXPECT_EQ(same.movement_time_s, before.movement_time_s);
  EXPECT_NEAR(same.success, truth_before, 0.1);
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
