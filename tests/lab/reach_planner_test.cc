// The reach planner's beliefs about where a goal sounds: variants of a goal's sound heard at its
// place count as the goal (ImitationOptions::sound_variants).
#include "notereach/lab/imitation.h"

#include <gtest/gtest.h>

#include <optional>
#include <random>
#include <vector>

#include "notereach/lab/instrument.h"

namespace notereach::lab {
namespace {

// A key perception hears two ways: at (5, 2) cm the robot heard the demonstration's sound (goal
// 1) a third of the time and a variant with the same duration otherwise; at (11, 2) cm goal 2;
// at (8, 2) cm a neighbouring key with goal 1's duration and another sound. Sounds are
// [feature 1, feature 2, 3 · IOI].
// Two goals of 0.5 s, [0, 0] and [2, 0] in the features, nothing heard yet.
InstrumentLearner TwoGoals() {
  InstrumentOptions o;
  o.scale_bof = 0.2;
  return InstrumentLearner({Eigen::Vector3d(0.0, 0.0, 1.5), Eigen::Vector3d(2.0, 0.0, 1.5)}, sim::Unimodal(), o);
}

InstrumentLearner TwoVariantInstrument() {
  InstrumentLearner learner = TwoGoals();
  const auto& goals = learner.goals();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d variant(0.0, 2.0, 1.5), neighbour(-2.0, -2.0, 1.5);
  for (int i = 0; i < 160; ++i) {
    Eigen::Vector2d centre;
    Eigen::Vector3d sound;
    switch (i % 4) {
      case 0:
      case 1: centre = {0.05, 0.02}; sound = (i / 4) % 3 == 0 ? Eigen::Vector3d(goals[0]) : variant; break;
      case 2: centre = {0.11, 0.02}; sound = goals[1]; break;
      default: centre = {0.08, 0.02}; sound = neighbour; break;
    }
    learner.AddSample(centre + 0.004 * Eigen::Vector2d(n(rng), n(rng)), sound + Eigen::Vector3d(0.02 * n(rng), 0.02 * n(rng), 0));
  }
  return learner;
}

TEST(ReachPlanner, VariantsAtAGoalsPlaceCountAsTheGoal) {
  const InstrumentLearner instrument = TwoVariantInstrument();
  const engine::BodyModel body;
  ImitationOptions with, without;
  without.sound_variants = false;
  ReachPlanner a(instrument, body, 0.4, with), b(instrument, body, 0.4, without);
  const Eigen::Vector2d key(0.05, 0.02), other(0.11, 0.02), next_key(0.08, 0.02);
  const Eigen::Vector3d variant(0.0, 2.0, 1.5), neighbour(-2.0, -2.0, 1.5);
  // Without variants the robot mostly hears the key as no goal.
  EXPECT_LT(b.GoalProbability(key, 0), 0.5);
  EXPECT_FALSE(b.HearAs(key, variant).has_value());
  EXPECT_FALSE(b.GoalAt(key).has_value());
  // With them, the key is goal 1's, the variant heard there is goal 1, and nothing else moved.
  EXPECT_GT(a.GoalProbability(key, 0), 0.95);
  EXPECT_EQ(a.HearAs(key, variant), std::optional<int>(0));
  EXPECT_EQ(a.GoalAt(key), std::optional<int>(0));
  EXPECT_FALSE(a.HearAs(other, variant).has_value());  // not at goal 1's place
  EXPECT_FALSE(a.HearAs(next_key, neighbour).has_value());  // the neighbouring key is no variant
  EXPECT_LT(a.GoalProbability(next_key, 0), 0.05);
  EXPECT_EQ(a.HearAs(other, Eigen::Vector3d(2.0, 0.0, 1.5)), std::optional<int>(1));
  EXPECT_GT(a.GoalProbability(other, 1), 0.95);
  int variants = 0;
  for (const int g : a.variant_of()) variants += g == 0;
  EXPECT_GE(variants, 1);
  for (const int g : b.variant_of()) EXPECT_EQ(g, -1);
}

// A component at a goal's place whose duration differs is not a variant of it (the keys of one
// note and other lengths are other goals' keys or none).
TEST(ReachPlanner, AVariantHasTheGoalsDuration) {
  InstrumentLearner learner = TwoGoals();
  const auto& goals = learner.goals();
  std::mt19937_64 rng(4);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d longer(0.0, 2.0, 3.0);  // 1 s instead of 0.5 s
  for (int i = 0; i < 120; ++i) {
    const bool at_goal = i % 3 != 2;
    const Eigen::Vector2d centre = at_goal ? Eigen::Vector2d(0.05, 0.02) : Eigen::Vector2d(0.11, 0.02);
    const Eigen::Vector3d sound = at_goal ? (i % 3 == 0 ? Eigen::Vector3d(goals[0]) : longer) : Eigen::Vector3d(goals[1]);
    learner.AddSample(centre + 0.004 * Eigen::Vector2d(n(rng), n(rng)), sound + Eigen::Vector3d(0.02 * n(rng), 0.02 * n(rng), 0));
  }
  const engine::BodyModel body;
  ReachPlanner planner(learner, body, 0.4, ImitationOptions{});
  for (const int g : planner.variant_of()) EXPECT_EQ(g, -1);
  EXPECT_FALSE(planner.HearAs({0.05, 0.02}, longer).has_value());
}

}  // namespace
}  // namespace notereach::lab
