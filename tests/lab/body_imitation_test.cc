#include "notereach/lab/imitation.h"

#include <gtest/gtest.h>

#include <iostream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "notereach/engine/statistics.h"

namespace notereach::lab {
namespace {

// Short version of `experiment body` (Fig. 9): direction only.
TEST(BodyExperiment, CorrectionsShrinkReachingErrors) {
  BodyExperimentOptions o;
  o.common.runs = 1;
  o.common.samples = 60;
  o.common.eval_draws = 50;
  o.common.instrument.candidates = 50;
  o.body_reaches = 120;
  o.test_reaches = 30;
  const std::vector<BodyRun> runs = RunBodyExperiment(o);
  ASSERT_EQ(runs.size(), 1u);
  const double without = engine::Median(runs[0].error_without_mm), with = engine::Median(runs[0].error_with_mm);
  std::cout << "short body: median error without " << without << " mm, with " << with << " mm\n";
  EXPECT_LT(with, 0.7 * without);
  EXPECT_GT(without, 5.0);
  // The diagnosis records every test target and training reach, consistent with the errors.
  ASSERT_EQ(runs[0].tests.size(), 30u);
  ASSERT_EQ(runs[0].training.size(), 120u);
  ASSERT_EQ(runs[0].learnt.size(), 120u);
  for (std::size_t i = 0; i < runs[0].tests.size(); ++i) {
    const BodyTest& d = runs[0].tests[i];
    EXPECT_NEAR(1e3 * d.error_corrected.norm(), runs[0].error_with_mm[i], 1e-9);
    EXPECT_NEAR(1e3 * d.error_plain.norm(), runs[0].error_without_mm[i], 1e-9);
    EXPECT_TRUE(d.predicted_error.allFinite());
  }
}

// Issue 12, eighth round: the body model keeps learning with practice. On dev seed 12 (a badly
// calibrated arm) 150 practice reaches leave the error field unresolved; the default count (900,
// chosen on the dev seeds' learning curve) predicts the held-out uncorrected errors better and
// lands more corrected reaches within 5 mm.
TEST(BodyExperiment, MorePracticeResolvesTheErrorField) {
  BodyExperimentOptions o;
  o.common.seed = 12;
  o.common.runs = 1;
  o.common.samples = 60;
  o.common.eval_draws = 50;
  o.common.instrument.candidates = 50;
  o.test_reaches = 60;
  ASSERT_EQ(o.body_reaches, 900);
  struct Figures {
    double within5, prediction_mm;
  };
  auto figures = [&](int reaches) {
    BodyExperimentOptions r = o;
    r.body_reaches = reaches;
    const BodyRun run = RunBodyExperiment(r).at(0);
    std::vector<double> prediction_mm;
    int within = 0;
    for (std::size_t i = 0; i < run.tests.size(); ++i) {
      prediction_mm.push_back(1e3 * (run.tests[i].predicted_error - run.tests[i].error_plain).norm());
      within += run.error_with_mm[i] <= 5.0;
    }
    return Figures{static_cast<double>(within) / static_cast<double>(run.tests.size()), engine::Median(prediction_mm)};
  };
  const Figures few = figures(150), many = figures(o.body_reaches);
  std::cout << "dev seed 12, 150 -> 900 reaches: within 5 mm " << few.within5 << " -> " << many.within5
            << ", median held-out prediction error " << few.prediction_mm << " -> " << many.prediction_mm << " mm\n";
  EXPECT_GT(many.within5, few.within5);
  EXPECT_LT(many.prediction_mm, 0.85 * few.prediction_mm);
}

// Issue 12 item 5: the lab's rest model learns the error from the approach direction (the
// controller stops short along it), not from the start, at the scales chosen on the dev seeds;
// the deadline model is the engine's.
TEST(Body, LabBodyModelLearnsFromTheApproach) {
  const engine::BodyModelOptions o = LabBodyModelOptions();
  EXPECT_EQ(o.inputs, engine::BodyInputs::kApproach);
  EXPECT_EQ(o.gmm.initial_scale(engine::BodyModel::kStart), kLabApproachScale);
  EXPECT_EQ(o.gmm.initial_scale(engine::BodyModel::kStart + 1), kLabApproachScale);
  EXPECT_EQ(o.gmm.initial_scale(engine::BodyModel::kGoal), kLabGoalScaleM);
  EXPECT_EQ(o.gmm.initial_scale(engine::BodyModel::kGoal + 1), kLabGoalScaleM);
  const engine::IncrementalGmmOptions deadline = engine::DefaultDeadlineGmmOptions();
  EXPECT_TRUE((o.deadline_gmm.initial_scale.array() == deadline.initial_scale.array()).all());
  const engine::BodyModel body(o);  // valid
  EXPECT_TRUE(body.empty());
}

TEST(Body, ReachesBecomeBodySamples) {
  SimWorld world(WorldOptions{});
  const Reach r = world.ReachTo({0.1, 0.05}, 1.0);
  const engine::BodySample s = ToBodySample(r);
  EXPECT_EQ(s.goal, r.goal_K);
  EXPECT_EQ(s.reached, r.result.p_KT);
  EXPECT_DOUBLE_EQ(s.movement_time_s, 1.0);
  EXPECT_DOUBLE_EQ(s.time_error_s(), r.result.time_error_s());
}

// Issue 12 item 5: a command (not a goal) may lie a bounded margin past the keyboard's edge.
TEST(SimWorldCommand, AMarginLetsCommandsPastTheEdgeAndNoFurther) {
  static const auto bof = LearnWorldBof(WorldOptions{});
  SimWorld clamped(WorldOptions{}, bof);
  EXPECT_TRUE(clamped.ReachTo({0.14, -0.01}, 1.5).goal_K.isApprox(Eigen::Vector2d(0.14, 0.0)));  // as before
  WorldOptions w;
  w.command_margin_m = 0.03;
  SimWorld world(w, bof);
  const Reach past = world.ReachTo({0.14, -0.01}, 1.5);
  EXPECT_EQ(past.goal_K, Eigen::Vector2d(0.14, -0.01));
  EXPECT_GE(past.result.p_KT.y(), 0.0);  // the touch stays on the keyboard
  EXPECT_LT(past.result.p_KF.y(), 0.005);
  EXPECT_TRUE(world.ReachTo({0.14, -0.05}, 1.5).goal_K.isApprox(Eigen::Vector2d(0.14, -0.03)));
  EXPECT_EQ(world.ReachTo({0.1, 0.05}, 1.5).goal_K, Eigen::Vector2d(0.1, 0.05));
  w.command_margin_m = 0.1;
  try {
    SimWorld too_far(w, bof);
    ADD_FAILURE() << "a 10 cm command margin was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("command_margin_m"), std::string::npos) << e.what();
  }
}

TEST(Body, TouchesAtTheEdgeMayBeCensored) {
  const sim::Layout l = sim::Unimodal();
  EXPECT_TRUE(TouchAtEdge(l, {0.1, 0.0}, kLabEdgeTouchM));
  EXPECT_TRUE(TouchAtEdge(l, {0.1, 0.0015}, kLabEdgeTouchM));
  EXPECT_TRUE(TouchAtEdge(l, {0.2795, 0.05}, kLabEdgeTouchM));
  EXPECT_FALSE(TouchAtEdge(l, {0.1, 0.0025}, kLabEdgeTouchM));
  EXPECT_FALSE(TouchAtEdge(l, {0.1, 0.0}, -1.0));
}

// Where the arm stops short of the keyboard's bottom edge by 1–2 cm (run 0 of dev seed 13), goals
// along that edge: the lab's body learning (commands past the edge, practice at its own
// corrections, no learning from touches at the edge) lands corrected reaches within 5 mm far more
// often than the previous one (commands clamped onto the keyboard, practice at the targets).
TEST(BodyPractice, CorrectionsAtTheBottomEdgeLandWithin5mmMoreOften) {
  WorldOptions w;
  w.seed = RunSeed(13, 0);
  const auto bof = LearnWorldBof(w);
  auto within5 = [&](double margin_m, const BodyPracticeOptions& practice) {
    WorldOptions wm = w;
    wm.command_margin_m = margin_m;
    SimWorld world(wm, bof);
    engine::BodyModel body(LabBodyModelOptions());
    std::mt19937_64 rng(5);
    const auto edge_goal = [](std::mt19937_64& g) {
      return Eigen::Vector2d(std::uniform_real_distribution<double>(0.06, 0.22)(g),
                             std::uniform_real_distribution<double>(0.0, 0.012)(g));
    };
    PractiseBody(world, body, 150, practice, edge_goal, rng);
    int hits = 0;
    const int n = 40;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d start(std::uniform_real_distribution<double>(0.04, 0.24)(rng),
                                  std::uniform_real_distribution<double>(0.03, 0.11)(rng));
      const Eigen::Vector2d goal = edge_goal(rng);
      const double T = std::uniform_real_distribution<double>(1.0, 1.5)(rng);
      world.ReachTo(start, 1.5);
      const Reach r = world.ReachTo(body.CorrectedGoal(world.touch_K(), goal, T), T);
      hits += (r.result.p_KT - goal).norm() <= 0.005;
    }
    return static_cast<double>(hits) / n;
  };
  const double before = within5(0.0, {.corrected = false, .edge_touch_m = -1});
  const double after = within5(kLabCommandMarginM, {});
  std::cout << "bottom edge, within 5 mm corrected: before " << before << ", after " << after << "\n";
  EXPECT_GE(after, before + 0.2);
  EXPECT_GE(after, 0.7);
}

// Short version of `experiment imitation`: every attempt is a pair of G^PW, outcomes are
// oracle-scored, estimates are probabilities.
TEST(Imitation, AttemptsArePairwiseGoalsWithEstimates) {
  ImitationExperimentOptions o;
  o.common.runs = 1;
  o.common.samples = 80;
  o.common.instrument.candidates = 50;
  o.body_reaches = 60;
  o.imitation.attempts = 12;
  o.imitation.candidates = 6;
  o.self_evaluation_draws = 4;
  const auto runs = RunImitationExperiment(o);
  ASSERT_EQ(runs.size(), 1u);
  for (const auto* attempts : {&runs[0].without, &runs[0].with}) {
    EXPECT_EQ(attempts->size(), 12u);
    for (const PairAttempt& a : *attempts) {
      EXPECT_EQ(a.to, (a.from + 1) % 4);
      EXPECT_GE(a.movement_time_s, 0.4);
      EXPECT_EQ(a.think_s, o.imitation.think_s);  // the fixed charge (default): reproducible
    }
  }
  for (const PairAttempt& a : runs[0].with) {
    EXPECT_GE(a.estimated, 0.0);
    EXPECT_LE(a.estimated, 1.0);
  }
  for (const PairAttempt& a : runs[0].without) EXPECT_LT(a.estimated, 0.0);
  for (const auto& [attempts, sequences] : {std::pair{&runs[0].without, &runs[0].sequences_without},
                                            std::pair{&runs[0].with, &runs[0].sequences_with}}) {
    for (const SequenceAttempt& q : *sequences) {
      EXPECT_LE(q.pairs_succeeded, 4);
      EXPECT_EQ(q.success, q.pairs_succeeded == 4);
    }
    // Each repetition's attempts (what a session journals and Observe counts): consecutive pairs
    // from goal 1, its successes then the failure that ended it (none if the next decision was
    // not an attempt from the goal reached), or all four.
    for (std::size_t k = 0; k < sequences->size(); ++k) {
      std::vector<PairAttempt> mine;
      for (const PairAttempt& a : *attempts)
        if (a.repetition == static_cast<int>(k)) mine.push_back(a);
      const SequenceAttempt& q = (*sequences)[k];
      if (q.success) {
        ASSERT_EQ(mine.size(), 4u) << "repetition " << k;
      } else {
        ASSERT_GE(static_cast<int>(mine.size()), q.pairs_succeeded) << "repetition " << k;
        ASSERT_LE(static_cast<int>(mine.size()), q.pairs_succeeded + 1) << "repetition " << k;
      }
      for (std::size_t i = 0; i < mine.size(); ++i) {
        EXPECT_EQ(mine[i].from, static_cast<int>(i));
        EXPECT_EQ(mine[i].success, i < static_cast<std::size_t>(q.pairs_succeeded));
      }
    }
    for (const PairAttempt& a : *attempts) EXPECT_LT(a.repetition, static_cast<int>(sequences->size()));
  }
  // Practice (which listens) left its forecasts, what the recalibration learns from.
  EXPECT_GE(runs[0].practice_forecasts.size(), 50u);
  for (const SuccessForecast& f : runs[0].practice_forecasts) {
    EXPECT_GE(f.estimated, 0.0);
    EXPECT_LE(f.estimated, 1.0);
  }
  // The self-evaluation, from the models alone, covers every goal and pair.
  EXPECT_EQ(runs[0].self.estimated_precision.size(), 4u);
  ASSERT_EQ(runs[0].self.pairs.size(), 4u);
  for (const PairEstimate& p : runs[0].self.pairs) {
    EXPECT_GE(p.success, 0.0);
    EXPECT_LE(p.success, 1.0);
  }
}

// The short version of `experiment imitation` (Fig. 15), for its direction: four worlds, 300
// samples, 150 practice reaches, 40 attempts per mode. The body model raises the success rate of
// at least two pairwise goals by 15 points or more, and overall. (≈ 2 min; not run under the
// sanitizers, see scripts/test.sh.) Two worlds were too few: one world whose instrument model
// had not heard a goal's sound by then (it has two perceived variants) decided the result alone.
TEST(ImitationShort, TheBodyModelRaisesTheSuccessRate) {
  ImitationExperimentOptions o;
  o.common.layout = sim::Multimodal();
  o.common.runs = 4;
  o.common.jobs = 2;
  o.common.seed = 3;
  o.common.samples = 300;
  o.body_reaches = 150;
  o.imitation.attempts = 40;
  const std::vector<ImitationRun> runs = RunImitationExperiment(o);
  std::vector<int> tried(4), done(4), tried_with(4), done_with(4);
  for (const ImitationRun& r : runs) {
    for (const PairAttempt& a : r.without) {
      ++tried[static_cast<std::size_t>(a.from)];
      done[static_cast<std::size_t>(a.from)] += a.success;
    }
    for (const PairAttempt& a : r.with) {
      ++tried_with[static_cast<std::size_t>(a.from)];
      done_with[static_cast<std::size_t>(a.from)] += a.success;
    }
  }
  auto rate = [](int k, int n) { return n ? static_cast<double>(k) / n : 0.0; };
  int improved = 0, all = 0, all_with = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    const double without = rate(done[i], tried[i]), with = rate(done_with[i], tried_with[i]);
    std::cout << "pair " << i + 1 << ": " << without << " -> " << with << "\n";
    improved += with - without >= 0.15;
    all += done[i];
    all_with += done_with[i];
  }
  EXPECT_GE(improved, 2);
  EXPECT_GT(rate(all_with, 160), rate(all, 160) + 0.15);
}

// A world whose instrument model has explored `samples` samples (short budgets).
RunSetup ExploredRun(int samples) {
  ExperimentOptions c;
  c.samples = samples;
  c.instrument.candidates = 30;
  RunSetup setup = SetUpRun(c, 0, c.instrument.strategy);
  Explore(*setup.world, *setup.learner, c.samples, {});
  return setup;
}

// Body learning by practice teaches both parts of the body model, one sample per reach, and
// leaves the instrument model alone.
TEST(Body, PracticeTeachesWhereReachesEndAndWhereTheyAreAtTheNextNote) {
  RunSetup setup = ExploredRun(40);
  engine::BodyModel body(LabBodyModelOptions());
  std::mt19937_64 rng(5);
  PracticeBody(*setup.world, *setup.learner, body, 25, ImitationOptions{}, rng);
  EXPECT_EQ(body.num_samples(), 25);
  EXPECT_EQ(body.num_deadline_samples(), 25);
  EXPECT_EQ(setup.learner->model().num_samples(), 40);
}

// Practice that also learns the instrument model: every event heard becomes an instrument
// sample (the touch at its onset, its sound), the body model learns as before, and the same seed
// gives the same models.
TEST(Body, PracticeThatListensAlsoTeachesTheInstrumentModel) {
  auto practise = [] {
    RunSetup setup = ExploredRun(40);
    engine::BodyModel body(LabBodyModelOptions());
    std::mt19937_64 rng(5);
    int reaches = 0;
    std::vector<SuccessForecast> forecasts;
    PracticeBodyAndInstrument(
        *setup.world, *setup.learner, body, 25, ImitationOptions{}, rng, kPracticePerturbationM,
        [&](const engine::BodySample&, const engine::DeadlineSample&) { return ++reaches < 25; }, &forecasts);
    EXPECT_EQ(reaches, 25);
    EXPECT_EQ(body.num_samples(), 25);
    // One forecast per reach whose next note was heard (the last ones are still unheard).
    EXPECT_GE(forecasts.size(), 20u);
    EXPECT_LE(forecasts.size(), 25u);
    int heard = 0;
    for (const SuccessForecast& f : forecasts) {
      EXPECT_GE(f.goal, 0);
      EXPECT_LT(f.goal, 4);
      EXPECT_GE(f.estimated, 0);
      EXPECT_LE(f.estimated, 1);
      heard += f.heard_goal;
    }
    // Practice aims at the goals (perturbed by up to 2.5 cm): some notes are the goal, not all.
    EXPECT_GT(heard, 0);
    EXPECT_LT(heard, static_cast<int>(forecasts.size()));
    // Every event is heard, also those during which the arm was still moving (no reach decided):
    // at least one per reach, at most the practice's event cap.
    const std::int64_t learnt = setup.learner->model().num_samples() - 40;
    EXPECT_GE(learnt, 25);
    EXPECT_LE(learnt, 4 * 25 + 100);
    return std::pair{setup.learner->model().Mixture().components.front().mean, learnt};
  };
  const auto a = practise(), b = practise();
  EXPECT_EQ(a.second, b.second);
  EXPECT_EQ(a.first, b.first);
}

// Practice in blocks (ImitationOptions::rehearsal_block): one draw decides a whole block of
// consecutive reaches, so a rehearsal mostly follows a rehearsal (imitation's regime); one
// reach per draw leaves that to chance (about the rehearsal share).
TEST(Body, PracticeRehearsesInBlocks) {
  auto after_rehearsal_share = [](int block) {
    RunSetup setup = ExploredRun(40);
    engine::BodyModel body(LabBodyModelOptions());
    std::mt19937_64 rng(11);
    ImitationOptions o;
    o.rehearse_after = 10;
    o.rehearsal_block = block;
    o.candidates = 4;
    std::vector<SuccessForecast> forecasts;
    PracticeBodyAndInstrument(*setup.world, *setup.learner, body, 120, o, rng, kPracticePerturbationM, {}, &forecasts);
    int rehearsals = 0, after = 0, changes = 0;
    for (std::size_t i = 0; i < forecasts.size(); ++i) {
      rehearsals += forecasts[i].rehearsal;
      after += forecasts[i].rehearsal && forecasts[i].after_rehearsal;
      if (i > 0) changes += forecasts[i].rehearsal != forecasts[i - 1].rehearsal;
    }
    EXPECT_GT(rehearsals, 20) << "block " << block;
    EXPECT_LT(rehearsals, static_cast<int>(forecasts.size()) - 20) << "block " << block;
    return std::pair{static_cast<double>(after) / rehearsals, changes};
  };
  const auto [single, single_changes] = after_rehearsal_share(1);
  const auto [blocks, block_changes] = after_rehearsal_share(8);
  EXPECT_LT(single, 0.7);
  EXPECT_GT(blocks, 0.8);
  // At most one change of regime per block of 8 (120 reaches: 15 blocks).
  EXPECT_LE(block_changes, 16);
  EXPECT_GT(single_changes, 30);
}

}  // namespace
}  // namespace notereach::lab
