#include "notereach/lab/instrument.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <iostream>
#include <set>

#include "notereach/lab/experiments.h"
#include "lab/lab_test_util.h"

namespace notereach::lab {
namespace {

using testing::Bof;

// Runs of different experiment seeds must not share worlds: with seed + run, seed 2's run r was
// seed 1's run r + 1.
TEST(RunSeed, NoTwoSeedRunPairsShareAWorld) {
  std::set<std::uint64_t> seen;
  for (std::uint64_t seed = 0; seed < 300; ++seed)
    for (int run = 0; run < 300; ++run) EXPECT_TRUE(seen.insert(RunSeed(seed, run)).second) << seed << "," << run;
  EXPECT_NE(RunSeed(2, 0), RunSeed(1, 1));
  EXPECT_EQ(RunSeed(7, 3), RunSeed(7, 3));
  EXPECT_THROW(RunSeed(1, -1), std::invalid_argument);
  // Neighbouring runs differ in about half their bits (a mix, not an offset).
  int bits = 0;
  for (int run = 0; run < 100; ++run) bits += std::popcount(RunSeed(5, run) ^ RunSeed(5, run + 1));
  EXPECT_NEAR(bits / 100.0, 32, 3);
}

// Issue 12's cause: two keys of one note whose lengths differ (F:0.5 and F:1, one above the
// other) differ in S only by the IOI. With the fixed scales of before (BoF 0.3, IOI 0.15 s) the
// second key's first sample lay at d² ≈ 11 + a few for x from the first key's component, inside
// χ²_D(0.95) ≈ 33–35, and the two keys shared one component for good. At the default scales
// (σ_S from ε) each key has components of its own.
TEST(InstrumentLearner, KeysOfOneNoteWithOtherLengthsDoNotShareAComponent) {
  SimWorld world(WorldOptions{}, Bof());
  const sim::Layout& layout = world.oracle().layout();
  std::vector<Eigen::VectorXd> goals;
  for (const HeardEvent& h : world.Listen(sim::ParseSequence("C:0.5 F:0.5 D:0.5 E:1"))) goals.push_back(h.sound);
  ASSERT_EQ(goals.size(), 4u);
  const sim::Sound a{"F", 0.5}, b{"F", 1.0};
  const int key_a = world.oracle().KeysFor(a).at(0), key_b = world.oracle().KeysFor(b).at(0);
  std::mt19937_64 rng(5);
  std::vector<sim::Sound> sequence;
  std::vector<int> keys;
  for (int i = 0; i < 60; ++i) {
    const bool first = std::bernoulli_distribution(0.5)(rng);
    sequence.push_back(first ? a : b);
    keys.push_back(first ? key_a : key_b);
  }
  const std::vector<HeardEvent> heard = world.Listen(sequence);
  ASSERT_EQ(heard.size(), sequence.size());
  std::vector<Eigen::VectorXd> samples;
  for (std::size_t i = 0; i < heard.size(); ++i) {
    const sim::Key& k = layout.keys[static_cast<std::size_t>(keys[i])];
    const Eigen::Vector2d x(std::uniform_real_distribution<double>(k.x0_m + 0.002, k.x1_m - 0.002)(rng),
                            std::uniform_real_distribution<double>(k.y0_m + 0.002, k.y1_m - 0.002)(rng));
    Eigen::VectorXd z(2 + heard[i].sound.size());
    z << x, heard[i].sound;
    samples.push_back(z);
  }
  auto mixed = [&](SoundScale scale) {
    InstrumentOptions o;
    o.sound_scale = scale;
    InstrumentLearner learner(goals, layout, o);
    for (const Eigen::VectorXd& z : samples) learner.AddSample(z.head<2>(), z.tail(z.size() - 2));
    std::mt19937_64 r(1);
    const ModelDiagnosis d = DiagnoseModel(learner, samples, keys, 10, r);
    std::cout << (scale == SoundScale::kFixed ? "fixed" : "from goals") << " scales: " << d.components
              << " components, " << d.mixed_components << " mixing both keys (" << d.mixed_share
              << " of the samples)\n";
    return d.mixed_components;
  };
  EXPECT_GT(mixed(SoundScale::kFixed), 0);  // the old learner: the cause, reproduced
  EXPECT_EQ(mixed(SoundScale::kFromGoals), 0);
}

// Worlds where reaching the keyboard failed. Run 20 of `experiment strategies --seed 757445`:
// calibration's guidance corrected a command off the table and Reach threw, so the world could not
// be built (stopping the guidance there instead left a calibration so far off that reaching the
// left edge threw). Run 4 of `--seed 972389`: the arm model is centimetres off at the top-right
// corner, and the controller refused the corner's nominal goal as off the table.
TEST(SimWorld, EveryCornerOfTheKeyboardIsReachedInWorldsThatOnceRefusedIt) {
  for (const auto& [seed, run] : {std::pair<std::uint64_t, int>{757445, 20}, {972389, 4}}) {
    WorldOptions w;
    w.seed = RunSeed(seed, run);
    std::unique_ptr<SimWorld> world;
    ASSERT_NO_THROW(world = std::make_unique<SimWorld>(w, LearnWorldBof(w))) << seed;
    const sim::Layout& l = w.layout;
    for (const Eigen::Vector2d& corner : {Eigen::Vector2d(0, 0), Eigen::Vector2d(l.width_m, 0),
                                         Eigen::Vector2d(0, l.height_m), Eigen::Vector2d(l.width_m, l.height_m),
                                         Eigen::Vector2d(0, 0.5 * l.height_m)}) {
      Reach r;
      ASSERT_NO_THROW(r = world->ReachTo(corner, 1.0)) << seed << ": " << corner.transpose();
      EXPECT_LT((r.result.p_KT - corner).norm(), 0.05) << seed << ": " << corner.transpose();
    }
  }
}

TEST(SimWorld, EventsFollowTheObjectAndPerceptionIsOneStepBehind) {
  SimWorld world(WorldOptions{}, Bof());
  const Beat first = world.BeginEvent();
  EXPECT_TRUE(first.heard.empty());  // nothing can be perceived before the second onset
  const Eigen::Vector2d c_key = world.oracle().layout().keys[2].center_K();  // C:0.5
  world.ReachTo(c_key, 1.5);
  // The reach may outlast the note; wait for the arm, then two events: the second one is C.
  while (world.now_s() < world.arm_free_s()) {
    world.WaitUntilEnd();
    world.BeginEvent();
  }
  world.WaitUntilEnd();
  const Beat at_c = world.BeginEvent();
  EXPECT_TRUE(world.oracle().Produces(at_c.touch_K, sim::Sound{"C", 0.5}) ||
              (at_c.touch_K - c_key).norm() < 0.03);
  world.WaitUntilEnd();
  const Beat after = world.BeginEvent();
  ASSERT_EQ(after.heard.size(), 1u);
  EXPECT_EQ(after.heard[0].index, at_c.event.index);
  EXPECT_NEAR(IoiSeconds(after.heard[0].sound), at_c.event.sound.duration_s, 0.015);  // IOI
}

// Hearing what has been perceived by the onset does not wait: the clock stays at the onset, and
// each event is heard one beat later than with waiting, as the same sound vector.
TEST(SimWorld, HearingSoFarDoesNotWaitAndHearsTheSameEventsABeatLater) {
  SimWorld waiting(WorldOptions{}, Bof()), so_far(WorldOptions{}, Bof());
  std::vector<HeardEvent> heard_waiting, heard_so_far;
  for (int event = 0; event < 6; ++event) {
    const Beat w = waiting.BeginEvent(Hearing::kWait);
    const Beat s = so_far.BeginEvent(Hearing::kSoFar);
    EXPECT_DOUBLE_EQ(so_far.now_s(), s.event.start_s);
    EXPECT_NEAR(waiting.now_s(), w.event.start_s + waiting.perception_latency_s(), 1e-9);
    if (event >= 1) {
      ASSERT_EQ(w.heard.size(), 1u);
      EXPECT_EQ(w.heard[0].index, event - 1);
    }
    if (event >= 2) {
      ASSERT_EQ(s.heard.size(), 1u);
      EXPECT_EQ(s.heard[0].index, event - 2);
    } else {
      EXPECT_TRUE(s.heard.empty());
    }
    heard_waiting.insert(heard_waiting.end(), w.heard.begin(), w.heard.end());
    heard_so_far.insert(heard_so_far.end(), s.heard.begin(), s.heard.end());
    waiting.WaitUntilEnd();
    so_far.WaitUntilEnd();
  }
  ASSERT_EQ(heard_so_far.size(), 4u);
  for (std::size_t i = 0; i < heard_so_far.size(); ++i) {
    EXPECT_TRUE(heard_so_far[i].sound.isApprox(heard_waiting[i].sound, 1e-9)) << i;
    EXPECT_DOUBLE_EQ(heard_so_far[i].onset_s, heard_waiting[i].onset_s);
  }
}

// The IOI weighs in S as much as a note does: a key of a goal's note with another length is not
// heard as the goal, the goal's own key is, and IoiSeconds reads the length back.
TEST(SimWorld, AnotherLengthOfTheGoalsNoteIsNotTheGoal) {
  SimWorld world(WorldOptions{}, Bof());
  std::vector<Eigen::VectorXd> goals;
  for (const HeardEvent& h : world.Listen(sim::ParseSequence("C:0.5 F:0.5 D:0.5 E:1"))) goals.push_back(h.sound);
  ASSERT_EQ(goals.size(), 4u);
  const InstrumentLearner learner(goals, world.oracle().layout(), InstrumentOptions{});
  const std::vector<HeardEvent> heard = world.Listen(sim::ParseSequence("F:1 F:0.5 E:0.5 E:1 C:2 C:0.5 G:1"));
  ASSERT_EQ(heard.size(), 7u);
  EXPECT_NE(learner.IdentifyGoal(heard[0].sound), std::optional<int>(1));  // F:1 is not F:0.5
  EXPECT_EQ(learner.IdentifyGoal(heard[1].sound), std::optional<int>(1));
  EXPECT_NE(learner.IdentifyGoal(heard[2].sound), std::optional<int>(3));  // E:0.5 is not E:1
  EXPECT_EQ(learner.IdentifyGoal(heard[3].sound), std::optional<int>(3));
  EXPECT_NE(learner.IdentifyGoal(heard[4].sound), std::optional<int>(0));  // C:2 is not C:0.5
  EXPECT_EQ(learner.IdentifyGoal(heard[5].sound), std::optional<int>(0));
  EXPECT_NEAR(IoiSeconds(heard[0].sound), 1.0, 0.015);
  EXPECT_NEAR(IoiSeconds(goals[3]), 1.0, 0.015);
}

TEST(SimWorld, ANoteStartingMidReachSoundsTheKeyUnderTheFinger) {
  SimWorld world(WorldOptions{}, Bof());
  world.BeginEvent();
  // A long slow reach across the keyboard: the next events start while the arm moves.
  const Eigen::Vector2d start = world.touch_K();
  world.ReachTo({0.27, start.y()}, 4.0);
  world.WaitUntilEnd();
  const Beat mid = world.BeginEvent();
  EXPECT_LT(mid.event.start_s, world.arm_free_s());
  EXPECT_GT(mid.touch_K.x(), start.x() + 0.001);
  EXPECT_LT(mid.touch_K.x(), 0.265);
  EXPECT_EQ(mid.event.key, world.oracle().KeyAt(mid.event.p_K));
}

TEST(Exploration, LearnsOneSamplePerEventAndIsDeterministic) {
  auto run = [] {
    SimWorld world(WorldOptions{.seed = 3}, Bof());
    const auto seq = sim::ParseSequence("C:0.5 F:0.5 D:0.5 E:1");
    std::vector<Eigen::VectorXd> goals;
    for (const HeardEvent& h : world.Listen(seq)) goals.push_back(h.sound);
    EXPECT_EQ(goals.size(), 4u);
    InstrumentLearner learner(goals, world.oracle().layout(), InstrumentOptions{.candidates = 50});
    std::vector<double> xs;
    int truth_matches = 0;
    Explore(world, learner, 25, [&](const ExplorationStep& s) {
      xs.push_back(s.x_K.x());
      truth_matches += world.oracle().Produces(s.x_K, s.truth) ? 1 : 0;
      return true;
    });
    EXPECT_EQ(learner.model().num_samples(), 25);
    EXPECT_GE(truth_matches, 20);  // the touch (1 mm noise) lies in the key that sounded
    return std::pair{xs, learner.model().Fingerprint()};
  };
  const auto a = run(), b = run();
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
}

// Issue 12, fourth round: a reach timed to the next onset after a 0.5 s note gets the
// controller's least time and overruns it, so it is still in the air at the onset (the touch is
// where it began) and the reach after it starts late in turn. With reach_ahead such reaches are
// planned for the onset after, and no reach is sent while one is on its way past an onset: most
// reaches then arrive by the onset they were timed for, where without it most do not.
TEST(Exploration, ReachAheadLandsTheReachesByTheOnsetTheyWereTimedFor) {
  auto on_time_share = [](bool reach_ahead) {
    SimWorld world(WorldOptions{.seed = 5}, Bof());
    std::vector<Eigen::VectorXd> goals;
    for (const HeardEvent& h : world.Listen(sim::ParseSequence("C:0.5 F:0.5 D:0.5 E:1"))) goals.push_back(h.sound);
    InstrumentLearner learner(goals, world.oracle().layout(), InstrumentOptions{.candidates = 50, .reach_ahead = reach_ahead});
    int reaches = 0, on_time = 0, skipped = 0;
    double last_start = -1;
    Explore(world, learner, 60, [&](const ExplorationStep& s) {
      if (s.selection.position.size() == 0) {
        ++skipped;  // a note during which a reach was on its way: no decision
        return true;
      }
      if (s.sample == 1 || s.reach.start_s == last_start) return true;
      last_start = s.reach.start_s;
      ++reaches;
      // The reach had its movement time, plus the margin kept free before the onset.
      on_time += s.reach.result.time_to_done_s <= s.reach.movement_time_s + learner.options().reach_margin_s;
      return true;
    });
    EXPECT_EQ(learner.model().num_samples(), 60);
    if (!reach_ahead) {
      EXPECT_EQ(skipped, 0);
    }
    return std::pair{static_cast<double>(on_time) / reaches, skipped};
  };
  const auto [before, none] = on_time_share(false);
  const auto [after, skipped] = on_time_share(true);
  std::cout << "reaches arriving by their onset: " << before << " timed to the next onset, " << after
            << " with reach-ahead (" << skipped << " notes without a decision)\n";
  EXPECT_LT(before, 0.6);
  EXPECT_GT(after, 0.8);
  EXPECT_GT(skipped, 0);
}

TEST(Exploration, ActiveLearningRaisesPrecisionOverTheRun) {
  ExperimentOptions o;
  o.runs = 1;
  o.samples = 80;
  o.eval_draws = 300;
  o.jobs = 1;
  o.seed = 2;
  o.instrument.candidates = 100;
  const PrecisionRun r = RunProgress(o, 0);
  ASSERT_EQ(r.real_precision.size(), 80u);
  ASSERT_EQ(r.estimated_precision.size(), 80u);
  const double early = r.real_precision[4], late = r.real_precision.back();
  EXPECT_GT(late, early + 0.2) << "early " << early << " late " << late;
  for (double p : r.real_precision) EXPECT_TRUE(p >= 0 && p <= 1);
}

TEST(Experiments, StrategiesRunsAreIndependentOfThreadCount) {
  ExperimentOptions o;
  o.runs = 2;
  o.samples = 12;
  o.eval_draws = 50;
  o.instrument.candidates = 20;
  o.jobs = 1;
  const auto one = RunStrategies(o, {engine::Strategy::kRandom, engine::Strategy::kPrior});
  o.jobs = 2;
  const auto two = RunStrategies(o, {engine::Strategy::kRandom, engine::Strategy::kPrior});
  ASSERT_EQ(one.size(), 4u);
  for (std::size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].strategy, two[i].strategy);
    EXPECT_EQ(one[i].real_precision, two[i].real_precision);
  }
}


// Issue 12, strategies: in these dev worlds (seed 11, runs 0 and 1, the paper's goals) the key of
// one goal lay inside its neighbours' X-novelty regions, so the hard rule counted it as charted,
// never touched it and the goal stayed unheard for 80 samples. The rule of succession (default)
// hears every goal well before. These worlds were found with the third round's timing (every
// reach timed to the next onset) and the perception before the sixth round (frames from their
// centre on, max-pooling), which the test keeps: with either change the samples go elsewhere.
TEST(Experiments, EveryGoalIsHeardWhereTheHardRuleLeftOneUnheard) {
  for (int run : {0, 1}) {
    int heard_all_at[2] = {-1, -1};
    for (int rule = 0; rule < 2; ++rule) {
      ExperimentOptions o;
      o.seed = 11;
      o.instrument.reach_ahead = false;
      o.perception.frames_inside = false;
      o.bof.pooling = Pooling::kMax;
      if (rule == 0) o.instrument.search_concentration = 0;  // the hard rule
      RunSetup setup = SetUpRun(o, run, engine::Strategy::kPrior);
      Explore(*setup.world, *setup.learner, 80, [&](const ExplorationStep& step) {
        const InstrumentLearner& l = *setup.learner;
        const std::vector<char> d = engine::DiscoveredGoals(l.model(), {0, 1}, l.goals(), l.epsilon());
        if (std::count(d.begin(), d.end(), 0) == 0) {
          heard_all_at[rule] = step.sample;
          return false;
        }
        return true;
      });
    }
    std::cout << "run " << run << ": every goal heard at sample " << heard_all_at[0] << " (hard rule), "
              << heard_all_at[1] << " (rule of succession)\n";
    EXPECT_EQ(heard_all_at[0], -1) << run;
    EXPECT_GT(heard_all_at[1], 0) << run;
    EXPECT_LE(heard_all_at[1], 60) << run;
  }
}

}  // namespace
}  // namespace notereach::lab

namespace notereach::lab {
namespace {

// Short version of `experiment strategies` (Fig. 6): checks the direction only. The full
// statistics (30 runs × 200 samples) are in the README and the closing note.
TEST(Experiments, ShortStrategiesPriorLearnsFasterThanRandom) {
  ExperimentOptions o;
  o.runs = 4;
  o.samples = 60;
  o.eval_draws = 200;
  o.instrument.candidates = 100;
  const auto runs = RunStrategies(o, {engine::Strategy::kRandom, engine::Strategy::kPrior});
  double random = 0, prior = 0;
  for (const PrecisionRun& r : runs) {
    double tail = 0;  // mean precision over the last 20 samples
    for (std::size_t i = r.real_precision.size() - 20; i < r.real_precision.size(); ++i) tail += r.real_precision[i] / 20;
    (r.strategy == "prior" ? prior : random) += tail / o.runs;
  }
  std::cout << "short strategies: mean precision over samples 41-60: prior " << prior << ", random " << random << "\n";
  EXPECT_GT(prior, random);
}

}  // namespace
}  // namespace notereach::lab
