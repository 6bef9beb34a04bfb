// Issue 12, fifth round: p(X|S=g) conditioned only on the components that sound like g
// (GoalSearch::near_only). The collapse it fixes, in miniature: a goal's key learnt from ten
// plucks gives a tight component whose mean sound is 0.76 ε from the goal; one pluck of another
// key, 1.51 ε from the goal, gives a fresh broad component. In a 20-D sound space the goal is
// likelier under the broad one, so §IV-A's conditioning puts p(X|S=g) on the wrong key.
#include <gtest/gtest.h>

#include <cmath>

#include "notereach/engine/active_learning.h"
#include "notereach/engine/special_functions.h"

namespace notereach::engine {
namespace {

const Indices kX = {0, 1};
constexpr int kDimS = 20;
constexpr double kEpsilon = 1.0;

Box Keyboard() { return Box{.lower = Vector::Zero(2), .upper = (Vector(2) << 0.3, 0.15).finished()}; }

Vector Unit(int i) { return Vector::Unit(kDimS, i); }

// The instrument's defaults for sounds (lab::ModelOptions with sound scale from the goals): a
// fresh component's S scale is ε / √χ²_D(0.95), so a sound ε away is just novel.
IncrementalGmm EmptyModel() {
  IncrementalGmmOptions o;
  o.initial_scale = Vector::Constant(2 + kDimS, kEpsilon / std::sqrt(ChiSquareQuantile(0.95, 2 + kDimS)));
  o.initial_scale.head(2).setConstant(0.015);
  o.min_scale = 0.02 * o.initial_scale;
  o.prune_min_age = 0;
  return IncrementalGmm(o);
}

void Pluck(IncrementalGmm& model, const Vector& x, const Vector& sound, std::mt19937_64& rng) {
  const double sigma_s = 0.3 * model.options().initial_scale[2];
  std::normal_distribution<double> jitter(0.0, 0.002), noise(0.0, sigma_s);
  Vector z(2 + kDimS);
  z << x[0] + jitter(rng), x[1] + jitter(rng), sound;
  for (int i = 0; i < kDimS; ++i) z[2 + i] += noise(rng);
  model.Update(z);
}

const Vector kGoal = Vector::Zero(kDimS);
const Vector kKeyA = (Vector(2) << 0.05, 0.05).finished();  // the goal's key
const Vector kKeyB = (Vector(2) << 0.15, 0.05).finished();  // another key

IncrementalGmm GoalKeyThenOnePluckElsewhere(std::mt19937_64& rng) {
  IncrementalGmm model = EmptyModel();
  for (int i = 0; i < 10; ++i) Pluck(model, kKeyA, kGoal + 0.76 * kEpsilon * Unit(0), rng);
  Pluck(model, kKeyB, kGoal + 1.51 * kEpsilon * Unit(1), rng);
  return model;
}

// Share of the weight of p(X|S=g) on components whose X mean is within 2 cm of `key`.
double WeightOn(const GaussianMixture& conditional, const Vector& key) {
  double w = 0;
  for (std::size_t k = 0; k < conditional.components.size(); ++k) {
    if ((conditional.components[k].mean - key).norm() < 0.02) w += conditional.weights[k];
  }
  return w;
}

TEST(NearComponents, TheGoalKeepsItsKeyWhenAFreshComponentOfAnotherKeyAppears) {
  std::mt19937_64 rng(5);
  const IncrementalGmm model = GoalKeyThenOnePluckElsewhere(rng);
  ASSERT_EQ(model.components().size(), 2u) << "the two keys should be two components";
  // §IV-A's compressed range (the engine's default) and the clamped range (the instrument's).
  for (WeightMapping mapping : {WeightMapping::kCompressedRange, WeightMapping::kClampedRange}) {
    const WeightOptions weights{.mapping = mapping};
    // The paper's conditioning: the one pluck of the other key takes the weight.
    const std::optional<GaussianMixture> every = GoalConditional(model, kX, kGoal, weights, 0);
    ASSERT_TRUE(every.has_value());
    EXPECT_GT(WeightOn(*every, kKeyB), 0.9);
    // Conditioned on the components within ε only, the goal stays on its key.
    const std::optional<GaussianMixture> near = GoalConditional(model, kX, kGoal, weights, kEpsilon);
    ASSERT_TRUE(near.has_value());
    EXPECT_EQ(near->components.size(), 1u);
    EXPECT_DOUBLE_EQ(WeightOn(*near, kKeyA), 1.0);
  }
  const WeightOptions weights{.mapping = WeightMapping::kClampedRange};

  const GoalSampler paper(model, kX, {kGoal}, Keyboard(), weights, kEpsilon, false);
  const GoalSampler near_only(model, kX, {kGoal}, Keyboard(), weights, kEpsilon, true);
  int paper_on_a = 0, near_on_a = 0;
  const int n = 1000;
  for (int i = 0; i < n; ++i) {
    paper_on_a += (paper.Draw(rng) - kKeyA).norm() < 0.02;
    near_on_a += (near_only.Draw(rng) - kKeyA).norm() < 0.02;
  }
  EXPECT_LT(paper_on_a, n / 10);
  EXPECT_GT(near_on_a, 95 * n / 100);
}

TEST(NearComponents, TheScorerNoLongerRewardsPluckingTheOtherKey) {
  std::mt19937_64 rng(6);
  const IncrementalGmm model = GoalKeyThenOnePluckElsewhere(rng);
  const Box box = Keyboard();
  const GoalSearch paper{.radius = kEpsilon, .near_only = false};
  const GoalSearch near{.radius = kEpsilon, .near_only = true};
  EntropyScorer with_paper(model, kX, {kGoal}, {}, SoundPrediction::kMostResponsible, paper, &box);
  EntropyScorer with_near(model, kX, {kGoal}, {}, SoundPrediction::kMostResponsible, near, &box);
  // A second pluck of the other key (its own sound) leaves p(X|S=g) as it is under near_only: the
  // entropy cannot change; under the paper's conditioning it sharpens the wrong belief.
  const Vector other_sound = kGoal + 1.51 * kEpsilon * Unit(1);
  EXPECT_DOUBLE_EQ(with_near.EntropyAfter(kKeyB, other_sound), with_near.entropy());
  EXPECT_LT(with_paper.EntropyAfter(kKeyB, other_sound), with_paper.entropy() - 0.1);
}

TEST(NearComponents, AGoalNothingSoundsLikeHasNoConditional) {
  std::mt19937_64 rng(7);
  const IncrementalGmm model = GoalKeyThenOnePluckElsewhere(rng);
  const Vector unheard = kGoal + 3 * kEpsilon * Unit(2);
  EXPECT_FALSE(GoalConditional(model, kX, unheard, {}, kEpsilon).has_value());
  EXPECT_TRUE(GoalConditional(model, kX, unheard, {}, 0).has_value());
  const FilteredPositions none = SampleFilteredPositions(model, kX, unheard, 5, kEpsilon, 100, rng, {},
                                                         SoundPrediction::kMostResponsible, kEpsilon);
  EXPECT_TRUE(none.positions.empty());
  EXPECT_EQ(none.draws, 0);
  const FilteredPositions some = SampleFilteredPositions(model, kX, kGoal, 5, kEpsilon, 400, rng, {},
                                                         SoundPrediction::kMostResponsible, kEpsilon);
  EXPECT_EQ(some.positions.size(), 5u);
  for (const Vector& x : some.positions) EXPECT_LT((x - kKeyA).norm(), 0.02);
  EXPECT_THROW(GoalConditional(model, kX, Vector::Zero(3), {}, kEpsilon), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::engine
