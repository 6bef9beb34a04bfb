#include "notereach/engine/active_learning.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "engine/test_util.h"
#include "notereach/engine/reference.h"
#include "notereach/engine/synthetic.h"

namespace notereach::engine {
namespace {

Vector UniformIn(const Box& box, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Vector x(box.lower.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = box.lower[i] + u(rng) * (box.upper[i] - box.lower[i]);
  return x;
}

// A model learnt from a stream, so that it has novelty-created, updated and skipped components.
SyntheticInstrument LearntInstrument(std::mt19937_64& rng, int samples, std::int64_t prune_age = 100) {
  SyntheticInstrument s = MakeSyntheticInstrument({.components = 1, .dim_s = 12, .keys = 9}, rng);
  IncrementalGmmOptions o = s.model.options();
  o.prune_min_age = prune_age;
  IncrementalGmm model(o);
  for (int i = 0; i < samples; ++i) {
    const Vector x = UniformIn(s.workspace, rng);
    Vector z(x.size() + s.prototypes[0].size());
    z << x, SyntheticSound(s, x, rng);
    model.Update(z);
  }
  s.model = model;
  return s;
}

double Rel(double a, double b) { return std::fabs(a - b) / std::max(1.0, std::fabs(b)); }

// near_radius > 0: GoalSearch::near_only, each goal conditioned on the components within it.
void ExpectScorerMatchesRealUpdates(const SyntheticInstrument& s, std::mt19937_64& rng, int trials,
                                    double near_radius = 0) {
  const GoalSearch search{.radius = near_radius, .near_only = true};
  const Box* box = near_radius > 0 ? &s.workspace : nullptr;
  const double log_volume = (s.workspace.upper - s.workspace.lower).array().log().sum();
  for (WeightMapping mapping : {WeightMapping::kCompressedRange, WeightMapping::kPosterior}) {
    const WeightOptions w{.mapping = mapping};
    EntropyScorer scorer(s.model, s.x_dims, s.goals, w, SoundPrediction::kMostResponsible, search, box);
    EXPECT_LT(Rel(scorer.entropy(), reference::GoalSetEntropy(s.model.Mixture(), s.x_dims, s.goals, w, near_radius, log_volume)),
              1e-9);
    int novel = 0;
    for (int t = 0; t < trials; ++t) {
      const Vector x = UniformIn(s.workspace, rng);
      // Half the time the predicted sound (Algorithm 1), else a sound the model has not heard.
      Vector sound = scorer.PredictSound(x);
      if (t % 2) sound = SyntheticSound(s, x, rng) + testing::RandomVector(int(sound.size()), rng, t % 4 == 1 ? 2.0 : 0.01);
      Vector z(x.size() + sound.size());
      z << x, sound;
      IncrementalGmm copy = s.model;
      novel += copy.Plan(z).creates;
      copy.Update(z);
      const double fast = scorer.EntropyAfter(x, sound);
      const double slow = reference::EntropyAfterUpdate(s.model, s.x_dims, s.goals, z, w, near_radius, log_volume);
      const double real = EntropyScorer(copy, s.x_dims, s.goals, w, SoundPrediction::kMostResponsible, search, box).entropy();
      EXPECT_LT(Rel(fast, real), 1e-8) << "trial " << t;
      EXPECT_LT(Rel(fast, slow), 1e-8) << "trial " << t;
    }
    EXPECT_GT(novel, 0) << "the test should exercise component creation";
  }
}

TEST(EntropyScorer, SimulatedUpdateEqualsRealUpdateOnLearntModel) {
  std::mt19937_64 rng(21);
  ExpectScorerMatchesRealUpdates(LearntInstrument(rng, 120), rng, 60);
}

// Each goal conditioned only on the components that sound like it (issue 12, fifth round): the
// radius is half the distance between the nearest two keys, so each goal keeps its own key's
// components and some goals none.
TEST(EntropyScorer, SimulatedUpdateEqualsRealUpdateWithNearComponentsOnly) {
  std::mt19937_64 rng(23);
  const SyntheticInstrument s = LearntInstrument(rng, 120);
  const double radius = 0.5 * NearestPrototypeDistance(s);
  const std::vector<char> found = DiscoveredGoals(s.model, s.x_dims, s.goals, radius);
  int near = 0, far = 0;
  for (const ComponentState& c : s.model.components()) {
    const Vector mean_s = c.gaussian.mean.tail(c.gaussian.mean.size() - 2);
    ((mean_s - s.goals[0]).norm() < radius ? near : far)++;
  }
  ASSERT_GT(near, 0) << "goal 0 should keep some components";
  ASSERT_GT(far, 0) << "goal 0 should lose some components";
  ASSERT_GT(std::count(found.begin(), found.end(), 1), 0);
  ExpectScorerMatchesRealUpdates(s, rng, 60, radius);
}

TEST(EntropyScorer, SimulatedUpdateEqualsRealUpdateOnPaperSizedModel) {
  std::mt19937_64 rng(22);
  ExpectScorerMatchesRealUpdates(MakeSyntheticInstrument({}, rng), rng, 30);
}

TEST(EntropyScorer, SimulatedUpdateFollowsPruning) {
  std::mt19937_64 rng(23);
  SyntheticInstrument s = LearntInstrument(rng, 60, /*prune_age=*/3);
  // A lone odd sample creates a component that the fourth sample after it will prune.
  Vector odd(14);
  odd << 0.01, 0.01, Vector::Constant(12, 5.0);
  s.model.Update(odd);
  for (int i = 0; i < 3; ++i) {
    Vector z(14);
    const Vector x = UniformIn(s.workspace, rng);
    z << x, SyntheticSound(s, x, rng);
    s.model.Update(z);
  }
  int pruned = 0;
  EntropyScorer scorer(s.model, s.x_dims, s.goals);
  for (int t = 0; t < 80; ++t) {
    const Vector x = UniformIn(s.workspace, rng);
    Vector sound = SyntheticSound(s, x, rng) + testing::RandomVector(12, rng, 3.0);
    Vector z(x.size() + sound.size());
    z << x, sound;
    IncrementalGmm copy = s.model;
    const int created = copy.Plan(z).creates ? 1 : 0;
    copy.Update(z);
    pruned += copy.num_components() < s.model.num_components() + created;
    EXPECT_LT(Rel(scorer.EntropyAfter(x, sound), EntropyScorer(copy, s.x_dims, s.goals).entropy()), 1e-8);
  }
  EXPECT_GT(pruned, 0);
}

TEST(EntropyScorer, PredictedSoundMatchesConditionalMode) {
  std::mt19937_64 rng(24);
  const SyntheticInstrument s = MakeSyntheticInstrument({}, rng);
  EntropyScorer scorer(s.model, s.x_dims, s.goals);
  const GaussianMixture mix = s.model.Mixture();
  for (int t = 0; t < 50; ++t) {
    const Vector x = UniformIn(s.workspace, rng);
    const Vector fast = scorer.PredictSound(x);
    EXPECT_LT((fast - reference::PredictSound(mix, s.x_dims, x)).norm(), 1e-9);
    EXPECT_LT((fast - PredictOutput(mix, s.x_dims, x)).norm(), 1e-9);
  }
  // The literal arg max (highest conditional peak) agrees with its own reference too.
  EntropyScorer peak(s.model, s.x_dims, s.goals, {}, SoundPrediction::kHighestPeak);
  int differ = 0;
  for (int t = 0; t < 50; ++t) {
    const Vector x = UniformIn(s.workspace, rng);
    const Vector fast = peak.PredictSound(x);
    EXPECT_LT((fast - reference::PredictSound(mix, s.x_dims, x, SoundPrediction::kHighestPeak)).norm(), 1e-9);
    EXPECT_LT((fast - PredictOutput(mix, s.x_dims, x, SoundPrediction::kHighestPeak)).norm(), 1e-9);
    differ += (fast - scorer.PredictSound(x)).norm() > 1e-9;
  }
  std::cout << "the two rules of ŝ(x) differ at " << differ << " of 50 positions\n";
}

TEST(EntropyScorer, ScreeningSkipsFarComponents) {
  std::mt19937_64 rng(25);
  const SyntheticInstrument s = MakeSyntheticInstrument({}, rng);
  EntropyScorer scorer(s.model, s.x_dims, s.goals);
  double exact = 0;
  for (int t = 0; t < 200; ++t) {
    scorer.Score(UniformIn(s.workspace, rng));
    exact += scorer.last_exact_evaluations();
  }
  EXPECT_LT(exact / 200, 0.5 * s.model.num_components());
}

TEST(EntropyScorer, RejectsBadInput) {
  std::mt19937_64 rng(26);
  const SyntheticInstrument s = MakeSyntheticInstrument({.components = 3}, rng);
  EXPECT_THROW(EntropyScorer(IncrementalGmm(s.model.options()), s.x_dims, s.goals), std::invalid_argument);
  EXPECT_THROW(EntropyScorer(s.model, {1, 0}, s.goals), std::invalid_argument);
  EXPECT_THROW(EntropyScorer(s.model, s.x_dims, {Vector::Zero(3)}), std::invalid_argument);
  EXPECT_THROW(EntropyScorer(s.model, s.x_dims, {}), std::invalid_argument);
  EntropyScorer scorer(s.model, s.x_dims, s.goals);
  EXPECT_THROW(scorer.Score(Vector::Zero(3)), std::invalid_argument);
  Vector nan = Vector::Zero(2);
  nan[0] = std::nan("");
  EXPECT_THROW(scorer.Score(nan), std::invalid_argument);
}

TEST(SelectNextPosition, CountBudgetIsExactAndDeterministic) {
  std::mt19937_64 rng(27);
  const SyntheticInstrument s = MakeSyntheticInstrument({}, rng);
  for (Strategy strategy : {Strategy::kPrior, Strategy::kPosterior}) {
    SelectionOptions o{.strategy = strategy, .max_candidates = 100, .keep_candidates = 10};
    std::mt19937_64 a(5), b(5);
    const Selection sa = SelectNextPosition(s.model, s.x_dims, s.goals, s.workspace, o, a);
    const Selection sb = SelectNextPosition(s.model, s.x_dims, s.goals, s.workspace, o, b);
    EXPECT_EQ(sa.candidates_scored, 100);
    EXPECT_EQ(sa.position, sb.position);
    EXPECT_TRUE(s.workspace.Contains(sa.position));
    EXPECT_EQ(sa.candidates.size(), 10u);
    EXPECT_GT(sa.entropy, -1e300);
  }
}

TEST(SelectNextPosition, DeadlineStopsScoring) {
  std::mt19937_64 rng(28);
  const SyntheticInstrument s = MakeSyntheticInstrument({}, rng);
  SelectionOptions o{.strategy = Strategy::kPrior};
  o.deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(30);
  const Selection sel = SelectNextPosition(s.model, s.x_dims, s.goals, s.workspace, o, rng);
  // Behaviour, not speed (a sanitizer build on a loaded machine scores few): with no count limit
  // it scores until the deadline, answers with what it scored, and stops there.
  EXPECT_GE(sel.candidates_scored, 1);
  EXPECT_GE(sel.elapsed_s, 0.02);
  EXPECT_LT(sel.elapsed_s, 0.5);
  EXPECT_TRUE(s.workspace.Contains(sel.position));
}

TEST(SelectNextPosition, SoftmaxPrefersHigherScores) {
  // With a tiny temperature the pick is the best candidate; with a huge one it is any of them.
  std::mt19937_64 rng(29);
  const SyntheticInstrument s = MakeSyntheticInstrument({.components = 20}, rng);
  SelectionOptions greedy{.strategy = Strategy::kPrior, .temperature = 1e-9, .max_candidates = 50,
                          .keep_candidates = 50};
  const Selection g = SelectNextPosition(s.model, s.x_dims, s.goals, s.workspace, greedy, rng);
  EXPECT_DOUBLE_EQ(g.score, *std::max_element(g.scores.begin(), g.scores.end()));
  int not_best = 0;
  for (int i = 0; i < 20; ++i) {
    SelectionOptions flat = greedy;
    flat.temperature = 1e9;
    const Selection f = SelectNextPosition(s.model, s.x_dims, s.goals, s.workspace, flat, rng);
    not_best += f.score < *std::max_element(f.scores.begin(), f.scores.end());
  }
  EXPECT_GT(not_best, 10);
}

TEST(SelectNextPosition, RandomStrategyAndEmptyModel) {
  std::mt19937_64 rng(30);
  const SyntheticInstrument s = MakeSyntheticInstrument({}, rng);
  const Selection r = SelectNextPosition(s.model, s.x_dims, s.goals, s.workspace, {.strategy = Strategy::kRandom}, rng);
  EXPECT_EQ(r.candidates_scored, 0);
  EXPECT_TRUE(s.workspace.Contains(r.position));
  const IncrementalGmm empty(s.model.options());
  const Selection e = SelectNextPosition(empty, s.x_dims, s.goals, s.workspace, {.max_candidates = 5}, rng);
  EXPECT_TRUE(s.workspace.Contains(e.position));
  EXPECT_THROW(SelectNextPosition(s.model, s.x_dims, s.goals, s.workspace, {.strategy = Strategy::kPrior}, rng),
               std::invalid_argument);
  EXPECT_THROW(ParseStrategy("greedy"), std::invalid_argument);
  EXPECT_EQ(ParseStrategy(ToString(Strategy::kPosterior)), Strategy::kPosterior);
}

}  // namespace
}  // namespace notereach::engine

namespace notereach::engine {
namespace {

TEST(SampleFilteredPositions, KeepsOnlyPositionsPredictedToSoundRight) {
  std::mt19937_64 rng(31);
  const SyntheticInstrument s = MakeSyntheticInstrument({}, rng);
  const GaussianMixture mix = s.model.Mixture();
  const Vector goal = s.goals[1];
  const FilteredPositions all = SampleFilteredPositions(s.model, s.x_dims, goal, 200, 1e300, 1000, rng);
  EXPECT_EQ(all.positions.size(), 200u);
  EXPECT_EQ(all.draws, 200);
  const double eps = 0.5;
  const FilteredPositions some = SampleFilteredPositions(s.model, s.x_dims, goal, 100, eps, 5000, rng);
  EXPECT_GT(some.positions.size(), 0u);
  int accepted_by_reference = 0;
  for (const Vector& x : some.positions) {
    accepted_by_reference += SoundError(reference::PredictSound(mix, s.x_dims, x), goal) < eps;
  }
  EXPECT_EQ(accepted_by_reference, static_cast<int>(some.positions.size()));
  EXPECT_THROW(SampleFilteredPositions(s.model, s.x_dims, goal, 1, -1, 10, rng), std::invalid_argument);
  EXPECT_THROW(SoundError(Vector::Zero(2), Vector::Zero(3)), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::engine
