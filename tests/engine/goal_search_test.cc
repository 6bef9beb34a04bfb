// Issue 12: goals no component sounds like yet, and the estimated precision where a position
// sounds two ways. Both fail on the learner before it (search off, ŝ(x) all or nothing).
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "notereach/engine/active_learning.h"
#include "notereach/engine/special_functions.h"
#include "notereach/engine/synthetic.h"

namespace notereach::engine {
namespace {

const Indices kX = {0, 1};

Box Keyboard() { return Box{.lower = Vector::Zero(2), .upper = (Vector(2) << 0.3, 0.15).finished()}; }

IncrementalGmm EmptyModel() {
  IncrementalGmmOptions o;
  o.initial_scale = (Vector(4) << 0.015, 0.015, 0.2, 0.2).finished();
  o.min_scale = 0.02 * o.initial_scale;
  o.prune_min_age = 0;
  return IncrementalGmm(o);
}

void Hear(IncrementalGmm& model, double x, double y, double s0, double s1, int times, std::mt19937_64& rng) {
  std::normal_distribution<double> jitter(0.0, 0.003), noise(0.0, 0.02);
  for (int i = 0; i < times; ++i) model.Update((Vector(4) << x + jitter(rng), y + jitter(rng), s0 + noise(rng), s1 + noise(rng)).finished());
}

// Two keys heard: (0, 0) at (0.05, 0.05) and (1, 0) at (0.10, 0.05). Nothing sounded like (0, 3).
IncrementalGmm TwoKeys(std::mt19937_64& rng) {
  IncrementalGmm model = EmptyModel();
  for (int round = 0; round < 5; ++round) {
    Hear(model, 0.05, 0.05, 0, 0, 1, rng);
    Hear(model, 0.10, 0.05, 1, 0, 1, rng);
  }
  return model;
}

double NearestComponentDistance(const IncrementalGmm& model, const Vector& x) {
  double best = 1e9;
  for (const ComponentState& c : model.components()) best = std::min(best, (c.gaussian.mean.head(2) - x).norm());
  return best;
}

bool Uncharted(const IncrementalGmm& model, const Vector& x) {
  const double threshold = ChiSquareQuantile(model.options().novelty_quantile, 2);
  for (const ComponentState& c : model.components()) {
    const Vector e = x - c.gaussian.mean.head(2);
    const Matrix cov = c.gaussian.covariance(kX, kX);
    if (e.dot(cov.ldlt().solve(e)) <= threshold) return false;
  }
  return true;
}

TEST(GoalSearch, DiscoveredGoalsAreThoseSomeComponentSoundsLike) {
  std::mt19937_64 rng(1);
  const IncrementalGmm model = TwoKeys(rng);
  const std::vector<Vector> goals = {Vector::Zero(2), (Vector(2) << 0, 3).finished(), (Vector(2) << 1.3, 0).finished()};
  EXPECT_EQ(DiscoveredGoals(model, kX, goals, 0.5), (std::vector<char>{1, 0, 1}));
  EXPECT_EQ(DiscoveredGoals(model, kX, goals, 0.2), (std::vector<char>{1, 0, 0}));
  EXPECT_EQ(DiscoveredGoals(model, kX, goals, 0), (std::vector<char>{1, 1, 1}));  // search off
}

TEST(GoalSearch, AnUnheardGoalIsLookedForNotPlacedOnTheLeastFarKey) {
  std::mt19937_64 rng(2);
  const IncrementalGmm model = TwoKeys(rng);
  const Vector unheard = (Vector(2) << 0, 3).finished();
  // The paper's conditioning puts p(X|S=unheard) on a key that sounds otherwise...
  const GoalSampler conditioned(model, kX, {unheard}, Keyboard(), WeightOptions{.mapping = WeightMapping::kClampedRange});
  // ... the search gives it the flat prior until something sounds like it.
  const GoalSampler searched(model, kX, {unheard}, Keyboard(), WeightOptions{.mapping = WeightMapping::kClampedRange}, 0.5);
  int on_a_key = 0, away = 0;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    on_a_key += NearestComponentDistance(model, conditioned.Draw(rng)) < 0.03;
    away += NearestComponentDistance(model, searched.Draw(rng)) > 0.05;
  }
  EXPECT_GT(on_a_key, 0.95 * n);
  EXPECT_GT(away, 0.6 * n);  // uniform over 0.3 × 0.15 m: ≈ 87 % lie > 5 cm from both keys

  // Algorithm 1 with the search looks in uncharted ground; without it, it refines the keys it has.
  const std::vector<Vector> goals = {Vector::Zero(2), unheard};
  SelectionOptions s{.strategy = Strategy::kPrior, .max_candidates = 200, .weights = {.mapping = WeightMapping::kClampedRange}};
  int uncharted_off = 0, uncharted_on = 0;
  for (int t = 0; t < 20; ++t) {
    uncharted_off += Uncharted(model, SelectNextPosition(model, kX, goals, Keyboard(), s, rng).position);
    SelectionOptions on = s;
    on.search = {.radius = 0.5, .share = 0.5};
    uncharted_on += Uncharted(model, SelectNextPosition(model, kX, goals, Keyboard(), on, rng).position);
  }
  std::cout << "uncharted choices: " << uncharted_off << " of 20 without the search, " << uncharted_on << " with it\n";
  EXPECT_LE(uncharted_off, 8);
  EXPECT_GE(uncharted_on, 18);
}

TEST(GoalSearch, SimulatedUpdateEqualsRealUpdate) {
  std::mt19937_64 rng(3);
  SyntheticInstrument s = MakeSyntheticInstrument({.components = 1, .dim_s = 6, .keys = 9, .goals = 3}, rng);
  IncrementalGmmOptions o = s.model.options();
  o.prune_min_age = 0;
  IncrementalGmm model(o);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto uniform = [&] {
    Vector x(2);
    for (int i = 0; i < 2; ++i) x[i] = s.workspace.lower[i] + u(rng) * (s.workspace.upper[i] - s.workspace.lower[i]);
    return x;
  };
  // Only the left half of the keyboard heard: goals whose keys lie on the right are undiscovered.
  for (int i = 0; i < 60; ++i) {
    Vector x = uniform();
    x[0] = s.workspace.lower[0] + 0.4 * (x[0] - s.workspace.lower[0]);
    Vector z(2 + s.prototypes[0].size());
    z << x, SyntheticSound(s, x, rng);
    model.Update(z);
  }
  std::vector<Vector> goals = s.goals;
  goals.push_back(s.prototypes.back());  // a key on the right
  const GoalSearch search{.radius = 0.5, .share = 0.5};
  const WeightOptions w{.mapping = WeightMapping::kClampedRange};
  EntropyScorer scorer(model, kX, goals, w, SoundPrediction::kMostResponsible, search, &s.workspace);
  const std::vector<char> found = DiscoveredGoals(model, kX, goals, 0.5);
  ASSERT_GT(std::count(found.begin(), found.end(), 0), 0);
  EXPECT_NEAR(scorer.entropy(), EntropyScorer(model, kX, goals, w, SoundPrediction::kMostResponsible, search, &s.workspace).entropy(), 0);
  int discoveries = 0;
  for (int t = 0; t < 60; ++t) {
    const Vector x = uniform();
    Vector sound = t % 3 == 0 ? goals.back() : (t % 3 == 1 ? scorer.PredictSound(x) : SyntheticSound(s, x, rng));
    Vector z(2 + sound.size());
    z << x, sound;
    IncrementalGmm copy = model;
    copy.Update(z);
    const double fast = scorer.EntropyAfter(x, sound);
    const double real = EntropyScorer(copy, kX, goals, w, SoundPrediction::kMostResponsible, search, &s.workspace).entropy();
    EXPECT_NEAR(fast, real, 1e-8 * std::max(1.0, std::fabs(real))) << "trial " << t;
    const auto before = DiscoveredGoals(model, kX, goals, 0.5), after = DiscoveredGoals(copy, kX, goals, 0.5);
    discoveries += before != after;
  }
  EXPECT_GT(discoveries, 0) << "the test should exercise a discovery";
  EXPECT_THROW(EntropyScorer(model, kX, goals, w, SoundPrediction::kMostResponsible, search, nullptr), std::invalid_argument);
  EXPECT_THROW(EntropyScorer(model, kX, goals, w, SoundPrediction::kMostResponsible, {.radius = 0.5, .share = 0}, &s.workspace),
               std::invalid_argument);
}

// One key that sounds two ways (three plucks in four one variant, else the other), as a note whose
// perceived sound has two variants does.
TEST(EntropyScorer, ProbabilityNearIsTheShareOfTheMatchingVariant) {
  std::mt19937_64 rng(4);
  IncrementalGmm model = EmptyModel();
  for (int round = 0; round < 4; ++round) {
    Hear(model, 0.05, 0.05, 0, 0, 3, rng);
    Hear(model, 0.05, 0.05, 2, 0, 1, rng);
  }
  Hear(model, 0.15, 0.05, 0, 2, 4, rng);  // another key
  ASSERT_GE(model.num_components(), 3);
  const Vector variant = (Vector(2) << 2, 0).finished();
  const Vector x = (Vector(2) << 0.05, 0.05).finished();
  EntropyScorer scorer(model, kX, {variant});
  const double p = scorer.ProbabilityNear(x, variant, 0.5);
  // Independently: p(S|x) by conditioning the joint mixture, its weights are the responsibilities.
  const GaussianMixture c = Condition(model.Mixture(), kX, x, WeightOptions{.mapping = WeightMapping::kPosterior});
  double expected = 0;
  for (std::size_t k = 0; k < c.components.size(); ++k) expected += c.weights[k] * ((c.components[k].mean - variant).norm() < 0.5);
  EXPECT_NEAR(p, expected, 1e-9);
  EXPECT_GT(p, 0.1);
  EXPECT_LT(p, 0.5);
  // The point prediction ŝ(x) is the common variant: the rarer one is never predicted.
  EXPECT_GE(SoundError(scorer.PredictSound(x), variant), 0.5);
  EXPECT_NEAR(scorer.ProbabilityNear(x, Vector::Zero(2), 0.5), 1 - p, 1e-9);
  EXPECT_NEAR(scorer.ProbabilityNear((Vector(2) << 0.15, 0.05).finished(), variant, 0.5), 0, 1e-9);
  EXPECT_TRUE(scorer.WhereHeard(x, variant, 0.5));
  EXPECT_FALSE(scorer.WhereHeard((Vector(2) << 0.25, 0.1).finished(), variant, 0.5));
  EXPECT_THROW(scorer.ProbabilityNear(x, variant, -1), std::invalid_argument);
  EXPECT_THROW(scorer.ProbabilityNear(Vector::Zero(3), variant, 0.5), std::invalid_argument);
}


// ReachMemory: Nadaraya–Watson with prior weight w₀ on "no miss", checked in closed form.
TEST(ReachMemory, PredictsTheKernelWeightedMissShrunkTowardsTheAim) {
  ReachMemory m(0.01);
  const Vector a = (Vector(2) << 0.1, 0.1).finished(), miss = (Vector(2) << -0.02, -0.03).finished();
  EXPECT_TRUE(m.PredictTouch(a).isApprox(a));  // nothing learnt: the touch is the aim
  m.Add(a, a + miss);
  // At the aim the kernel weight is 1: miss / (1 + w₀).
  EXPECT_LT((m.PredictTouch(a) - (a + miss / (1 + ReachMemory::kPriorWeight))).norm(), 1e-12);
  // One scale away the weight is e^{-1/2}.
  const Vector b = a + (Vector(2) << 0.01, 0).finished();
  const double w = std::exp(-0.5);
  EXPECT_LT((m.PredictTouch(b) - (b + w * miss / (w + ReachMemory::kPriorWeight))).norm(), 1e-12);
  // Far away the touch is the aim again.
  const Vector far = (Vector(2) << 0.3, 0.0).finished();
  EXPECT_LT((m.PredictTouch(far) - far).norm(), 1e-9);
  // Two reaches: an independent weighted average.
  const Vector a2 = (Vector(2) << 0.105, 0.1).finished(), miss2 = (Vector(2) << 0.01, 0).finished();
  m.Add(a2, a2 + miss2);
  const Vector x = (Vector(2) << 0.102, 0.101).finished();
  const double w1 = std::exp(-(x - a).squaredNorm() / (2 * 1e-4)), w2 = std::exp(-(x - a2).squaredNorm() / (2 * 1e-4));
  EXPECT_LT((m.PredictTouch(x) - (x + (w1 * miss + w2 * miss2) / (w1 + w2 + ReachMemory::kPriorWeight))).norm(), 1e-12);
  EXPECT_EQ(m.size(), 2);
}

TEST(ReachMemory, RefusesBadInput) {
  EXPECT_THROW(ReachMemory(0), std::invalid_argument);
  EXPECT_THROW(ReachMemory(std::nan("")), std::invalid_argument);
  ReachMemory m(0.01);
  EXPECT_THROW(m.Add(Vector::Zero(2), Vector::Zero(3)), std::invalid_argument);
  EXPECT_THROW(m.Add(Vector::Zero(2), (Vector(2) << 0, std::nan("")).finished()), std::invalid_argument);
  m.Add(Vector::Zero(2), Vector::Zero(2));
  EXPECT_THROW(m.Add(Vector::Zero(3), Vector::Zero(3)), std::invalid_argument);
  EXPECT_THROW(m.PredictTouch(Vector::Zero(3)), std::invalid_argument);
}

// Issue 12, strategies: at a corner the arm cannot reach, every aim lands on a key already heard.
// Algorithm 1 scoring aims as touches kept aiming at the uncharted corner (dev run: 20 reaches in
// a row); scored at the predicted touch, the corner is worth what the key it lands on is worth.
TEST(GoalSearch, AnUnreachableCornerIsNotAimedAtAgainAndAgain) {
  std::mt19937_64 rng(5);
  IncrementalGmm model = EmptyModel();
  // Six columns × three rows of 5 cm keys, each heard all over; the top-right one never reached.
  std::uniform_real_distribution<double> within(-0.025, 0.025);
  for (int round = 0; round < 6; ++round) {
    for (int c = 0; c < 6; ++c) {
      for (int r = 0; r < 3; ++r) {
        if (c == 5 && r == 2) continue;
        const double s0 = c, s1 = r;
        model.Update((Vector(4) << 0.025 + 0.05 * c + within(rng), 0.025 + 0.05 * r + within(rng), s0, s1).finished());
      }
    }
  }
  const std::vector<Vector> goals = {Vector::Zero(2), (Vector(2) << 0, 9).finished()};  // one unheard
  ReachMemory reaches(0.015);
  auto in_corner = [](const Vector& x) { return x[0] > 0.25 && x[1] > 0.1; };
  for (int i = 0; i < 12; ++i) {  // aims in the corner land on the key to its left
    const Vector aim = (Vector(2) << 0.255 + 0.04 * (i % 4) / 3, 0.105 + 0.04 * (i / 4) / 2).finished();
    reaches.Add(aim, (Vector(2) << 0.225, 0.125).finished());
  }
  SelectionOptions s{.strategy = Strategy::kPrior, .max_candidates = 200, .weights = {.mapping = WeightMapping::kClampedRange}};
  s.search = {.radius = 0.5, .share = 0.5};
  int corner_as_aim = 0, corner_predicted = 0;
  for (int t = 0; t < 20; ++t) {
    corner_as_aim += in_corner(SelectNextPosition(model, kX, goals, Keyboard(), s, rng).position);
    SelectionOptions with = s;
    with.reaches = &reaches;
    corner_predicted += in_corner(SelectNextPosition(model, kX, goals, Keyboard(), with, rng).position);
  }
  std::cout << "corner chosen " << corner_as_aim << " of 20 scoring aims, " << corner_predicted
            << " scoring predicted touches\n";
  EXPECT_GE(corner_as_aim, 4);  // its area is 5.6 % of the keyboard: 1.1 of 20 by chance
  EXPECT_LE(corner_predicted, 1);
}


// The rule of succession (GoalSearch::concentration > 0) in closed form: Score(x) = H − [(1 − w)
// H_after(x, ŝ(x)) + w · mean over undiscovered goals of H_after(x, g)], w = share · α / (α + n(x)),
// n(x) = Σₖ spₖ exp(−½ ‖(x − μ_X,k) / σ₀‖²) computed here from the model's components.
TEST(GoalSearch, RuleOfSuccessionMatchesItsClosedForm) {
  std::mt19937_64 rng(6);
  const IncrementalGmm model = TwoKeys(rng);
  const std::vector<Vector> goals = {Vector::Zero(2), (Vector(2) << 0, 3).finished(), (Vector(2) << 4, 4).finished()};
  const double alpha = 1.5, share = 0.5;
  const GoalSearch search{.radius = 0.5, .share = share, .concentration = alpha};
  const WeightOptions w{.mapping = WeightMapping::kClampedRange};
  const Vector sigma0 = model.options().initial_scale.head(2);
  const Box box = Keyboard();
  for (const Vector& x : {(Vector(2) << 0.05, 0.05).finished(), (Vector(2) << 0.07, 0.06).finished(),
                          (Vector(2) << 0.2, 0.1).finished()}) {
    double n = 0;
    for (const ComponentState& c : model.components()) {
      n += c.support * std::exp(-0.5 * ((x - c.gaussian.mean.head(2)).array() / sigma0.array()).square().sum());
    }
    const double weight = share * alpha / (alpha + n);
    EntropyScorer a(model, kX, goals, w, SoundPrediction::kMostResponsible, search, &box);
    const double h = a.entropy();
    const Vector s = a.PredictSound(x);
    const double after_s = a.EntropyAfter(x, s);
    const double after_found = 0.5 * (a.EntropyAfter(x, goals[1]) + a.EntropyAfter(x, goals[2]));
    EntropyScorer b(model, kX, goals, w, SoundPrediction::kMostResponsible, search, &box);
    EXPECT_NEAR(b.Score(x), h - ((1 - weight) * after_s + weight * after_found), 1e-9) << x.transpose();
  }
}


// GoalSearch::landing in closed form: w = share · mean over misses m of α / (α + n(clamp(x + m))),
// the rest as above; a miss that carries the aim onto the heard keys lowers the score of an aim
// in uncharted space, and with no misses the score is the rule of succession at the aim.
TEST(GoalSearch, LandingAveragesTheRuleOfSuccessionOverWhereTheReachMayTouch) {
  std::mt19937_64 rng(6);
  const IncrementalGmm model = TwoKeys(rng);
  const std::vector<Vector> goals = {Vector::Zero(2), (Vector(2) << 0, 3).finished(), (Vector(2) << 4, 4).finished()};
  const double alpha = 1.5, share = 0.5;
  const WeightOptions w{.mapping = WeightMapping::kClampedRange};
  const Vector sigma0 = model.options().initial_scale.head(2);
  const Box box = Keyboard();
  auto n_at = [&](const Vector& x) {
    double n = 0;
    for (const ComponentState& c : model.components()) {
      n += c.support * std::exp(-0.5 * ((x - c.gaussian.mean.head(2)).array() / sigma0.array()).square().sum());
    }
    return n;
  };
  const Vector heard = model.components()[0].gaussian.mean.head(2);
  const Vector x = (Vector(2) << 0.2, 0.1).finished();
  GoalSearch search{.radius = 0.5, .share = share, .concentration = alpha};
  search.landing = {Vector(heard - x), Vector::Zero(2), (Vector(2) << 1.0, 1.0).finished()};  // onto a heard key, none, off the box
  double p_new = 0;
  for (const Vector& m : search.landing) p_new += alpha / (alpha + n_at(box.Clamp(x + m))) / 3;
  const double weight = share * p_new;
  EntropyScorer a(model, kX, goals, w, SoundPrediction::kMostResponsible, search, &box);
  const double expected = a.entropy() - ((1 - weight) * a.EntropyAfter(x, a.PredictSound(x)) +
                                         weight * 0.5 * (a.EntropyAfter(x, goals[1]) + a.EntropyAfter(x, goals[2])));
  EntropyScorer b(model, kX, goals, w, SoundPrediction::kMostResponsible, search, &box);
  EXPECT_NEAR(b.Score(x), expected, 1e-9);
  GoalSearch aim_only = search;
  aim_only.landing.clear();
  EntropyScorer c(model, kX, goals, w, SoundPrediction::kMostResponsible, aim_only, &box);
  EXPECT_LT(b.Score(x), c.Score(x));  // a third of the reaches would touch a heard key
  GoalSearch bad = search;
  bad.landing = {Vector::Zero(3)};
  EXPECT_THROW(EntropyScorer(model, kX, goals, w, SoundPrediction::kMostResponsible, bad, &box), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::engine
