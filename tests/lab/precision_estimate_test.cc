// The estimated precision (§IV-D) on a keyboard whose keys are rectangles (issue 12, seventh round):
// the mixture's Gaussians spill over a key's border, and the estimate that weighs them at x
// (kExpected) falls behind the real precision; the sound heard at the nearest touch
// (kNearestPluck, the default) follows the border.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "notereach/lab/instrument.h"

namespace notereach::lab {
namespace {

// A 3 × 3 block of keys 2.4 cm × 3 cm: the middle one, A, is heard as (0, 0.5), the eight around
// it as B, (1, 0.5) (2-D sounds [feature, IOI], with a little noise). A fifth of the touches land
// on A, the rest on its neighbours (the goal is aimed at; its neighbours are what mis-reaches hit).
constexpr double kW = 0.024, kH = 0.03;
const Eigen::Vector2d kA(0.0, 0.5), kB(1.0, 0.5);

bool OnA(const Eigen::Vector2d& x) { return x.x() >= kW && x.x() < 2 * kW && x.y() >= kH && x.y() < 2 * kH; }

InstrumentLearner Keys(PrecisionEstimate estimate, int samples, std::uint64_t seed) {
  InstrumentOptions o;
  o.estimate = estimate;
  o.scale_bof = 0.2;
  InstrumentLearner learner({kA, kB}, sim::Unimodal(), o);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.02);
  for (int i = 0; i < samples; ++i) {
    Eigen::Vector2d x(kW * (1 + u(rng)), kH * (1 + u(rng)));
    if (i % 5 != 0) {
      do x = Eigen::Vector2d(3 * kW * u(rng), 3 * kH * u(rng));
      while (OnA(x));
    }
    learner.AddSample(x, (OnA(x) ? kA : kB) + Eigen::Vector2d(noise(rng), 0.0));
  }
  return learner;
}

// The real precision of goal A: the share of draws of p(X|S=A) on key A (the oracle of this toy).
double RealPrecisionOfA(const InstrumentLearner& learner, int n, std::mt19937_64& rng) {
  int on_a = 0;
  for (const Eigen::Vector2d& x : learner.SampleGoal(0, n, rng)) on_a += OnA(x);
  return static_cast<double>(on_a) / n;
}

// A fifth of the touches on A (twice as dense as each neighbour). Under the mixture the
// neighbours' components take responsibility inside A and the expected estimate falls ~0.2 short
// (0.19–0.21 over 120–480 touches); the nearest pluck is within ~0.03. (Where A is touched four
// times as densely as each neighbour, the nearest pluck over-estimates by 0.04–0.09 and the
// mixture does better: the nearest touch of a draw just off A is more often one on A.)
TEST(PrecisionEstimate, TheNearestPluckFollowsAKeysBorderWhereTheMixtureBlursIt) {
  double nearest_error = 0, expected_error = 0;
  const int worlds = 5;
  for (int w = 0; w < worlds; ++w) {
    const InstrumentLearner nearest = Keys(PrecisionEstimate::kNearestPluck, 240, 11 + w);
    const InstrumentLearner expected = Keys(PrecisionEstimate::kExpected, 240, 11 + w);
    ASSERT_EQ(nearest.model().Fingerprint(), expected.model().Fingerprint());  // one model, two estimates
    std::mt19937_64 real_rng(5), nearest_rng(5), expected_rng(5);
    const double real = RealPrecisionOfA(nearest, 4000, real_rng);
    nearest_error += std::abs(nearest.EstimatedPrecision(0, 4000, nearest_rng) - real);
    expected_error += std::abs(expected.EstimatedPrecision(0, 4000, expected_rng) - real);
  }
  nearest_error /= worlds;
  expected_error /= worlds;
  EXPECT_LT(nearest_error, 0.05) << "expected: " << expected_error;
  EXPECT_GT(expected_error, 0.15) << "nearest: " << nearest_error;
}

TEST(PrecisionEstimate, TheNearestPluckCountsTheDrawsWhoseNearestTouchWasHeardAsTheGoal) {
  // Closed form: four touches at the corners of a square, two heard as A (left), two as B (right);
  // every draw left of the middle is nearest to an A touch.
  InstrumentOptions o;
  o.scale_bof = 0.2;
  InstrumentLearner learner({kA, kB}, sim::Unimodal(), o);
  std::mt19937_64 rng(2);
  EXPECT_EQ(learner.EstimatedPrecision(0, 100, rng), 0.0);  // nothing heard yet
  learner.AddSample({0.01, 0.01}, kA);
  learner.AddSample({0.01, 0.02}, kA);
  learner.AddSample({0.03, 0.01}, kB);
  learner.AddSample({0.03, 0.02}, kB);
  ASSERT_EQ(learner.heard().size(), 4u);
  std::mt19937_64 draws_rng(8), est_rng(8);
  int left = 0;
  const std::vector<Eigen::Vector2d> draws = learner.SampleGoal(0, 500, draws_rng);
  for (const Eigen::Vector2d& x : draws) left += x.x() < 0.02;
  EXPECT_DOUBLE_EQ(learner.EstimatedPrecision(0, 500, est_rng), left / 500.0);
}

TEST(PrecisionEstimate, ARestoredModelWithItsSamplesRememberedEstimatesAsTheLearnerDid) {
  const InstrumentLearner live = Keys(PrecisionEstimate::kNearestPluck, 80, 3);
  InstrumentLearner restored({kA, kB}, sim::Unimodal(), live.options());
  restored.RestoreModel(live.model());
  std::mt19937_64 a(4), b(4), c(4);
  EXPECT_EQ(restored.EstimatedPrecision(0, 300, a), 0.0);  // the model alone remembers no touch
  for (const HeardSample& h : live.heard()) restored.Remember(h.x_K, h.sound);
  EXPECT_EQ(restored.EstimatedPrecision(0, 300, b), live.EstimatedPrecision(0, 300, c));
  InstrumentLearner continued({kB, kA}, sim::Unimodal(), live.options());  // new goals
  continued.ContinueFrom(live);
  EXPECT_EQ(continued.heard().size(), live.heard().size());
  EXPECT_EQ(continued.model().Fingerprint(), live.model().Fingerprint());
  EXPECT_THROW(restored.Remember({0.01, std::nan("")}, kA), std::invalid_argument);
  EXPECT_THROW(restored.Remember({0.01, 0.01}, Eigen::Vector3d(0, 0, 0)), std::invalid_argument);
}

TEST(InstrumentLearnerContinue, ALearnerOfNewGoalsOrOptionsKeepsWhereAimedReachesTouched) {
  InstrumentOptions o;
  o.scale_bof = 0.2;
  o.predict_touch = true;
  InstrumentLearner first({kA, kB}, sim::Unimodal(), o);
  first.AddSample({0.01, 0.01}, kA);
  first.NoteReach({0.01, 0.01}, {0.012, 0.009});
  first.NoteReach({0.03, 0.02}, {0.031, 0.022});
  ASSERT_EQ(first.reaches().size(), 2);
  o.candidates = 40;  // another exploration budget: TeachingRun::Explore makes a new learner
  InstrumentLearner next({kB, kA}, sim::Unimodal(), o);
  next.ContinueFrom(first);
  EXPECT_EQ(next.reaches().size(), 2);
  EXPECT_EQ(next.heard().size(), 1u);
  o.predict_touch = false;  // without touch prediction nothing is kept, as NoteReach keeps nothing
  InstrumentLearner plain({kA, kB}, sim::Unimodal(), o);
  plain.ContinueFrom(first);
  EXPECT_EQ(plain.reaches().size(), 0);
}

}  // namespace
}  // namespace notereach::lab
