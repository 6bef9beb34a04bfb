// The approach inputs (BodyInputs::kApproach) of the body model.
#include "notereach/engine/body_model.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <random>
#include <vector>

#include "engine/body_model_test_util.h"

namespace notereach::engine {
namespace {

using testing::kNaN;
using testing::Learn;
using testing::SyntheticArm;

// ---------------------------------------------------------------------------------------------
// The approach inputs (BodyInputs::kApproach): a controller that stops short along the direction
// it came from.

TEST(BodyModel, ApproachIsTheUnitDirectionShrinkingBelowTheSaturation) {
  const Eigen::Vector2d start(0.01, 0.2);
  EXPECT_EQ(BodyModel::Approach(start, start, 0.01), Eigen::Vector2d::Zero());
  const Eigen::Vector2d far = BodyModel::Approach(start, start + Eigen::Vector2d(0.03, -0.04), 0.01);
  EXPECT_NEAR(far.norm(), 1.0, 1e-15);
  EXPECT_NEAR(far.x(), 0.6, 1e-15);
  EXPECT_NEAR(far.y(), -0.8, 1e-15);
  // Below r₀ it shrinks linearly, so that it is continuous in the start.
  const Eigen::Vector2d near = BodyModel::Approach(start, start + Eigen::Vector2d(0.0, 0.004), 0.01);
  EXPECT_NEAR(near.y(), 0.4, 1e-15);
  EXPECT_NEAR(near.x(), 0.0, 1e-15);

  BodySample s;
  s.start = start;
  s.goal = start + Eigen::Vector2d(0.03, -0.04);
  s.movement_time_s = 1.2;
  s.reached = s.goal + Eigen::Vector2d(0.001, 0.002);
  s.time_s = 1.0;
  const BodyModel paper;  // kStart: z is eq. (7)
  EXPECT_EQ(paper.JointOf(s), BodyModel::Joint(s));
  EXPECT_EQ(paper.CommandOf(s.start, s.goal, 1.2), BodyModel::Command(s.start, s.goal, 1.2));
  BodyModelOptions o;
  o.inputs = BodyInputs::kApproach;
  const BodyModel approach(o);
  Vector z = BodyModel::Joint(s);
  z.segment<2>(BodyModel::kStart) = far;
  EXPECT_EQ(approach.JointOf(s), z);
  EXPECT_EQ(approach.CommandOf(s.start, s.goal, 1.2), z.tail<5>());
  o.approach_saturation_m = 0;
  EXPECT_THROW(BodyModel{o}, std::invalid_argument);
  o.approach_saturation_m = kNaN;
  EXPECT_THROW(BodyModel{o}, std::invalid_argument);
}

namespace approach {

// A controller that stops once its estimate is within 5 mm of the goal: it lands 4 mm short of
// the goal along the direction it came from (less for reaches shorter than 1 cm, which barely
// move), besides SyntheticArm's smooth field of the goal and 1 mm of touch noise. Starts and
// goals come from four goal regions (as the lab's imitative reaches), a quarter of the reaches
// within one region, where the direction turns round.
struct StopShortArm {
  SyntheticArm field;
  double stop_short_m = 0.004;
  std::vector<Eigen::Vector2d> regions = {{-0.09, 0.22}, {-0.03, 0.28}, {0.03, 0.23}, {0.1, 0.27}};

  Eigen::Vector2d Error(const Eigen::Vector2d& start, const Eigen::Vector2d& command) const {
    return field.Error(command) - stop_short_m * BodyModel::Approach(start, command, 0.01);
  }
  Eigen::Vector2d Target(std::mt19937_64& rng) const {
    std::normal_distribution<double> n(0.0, 0.01);
    const auto& c = regions[std::uniform_int_distribution<std::size_t>(0, regions.size() - 1)(rng)];
    const double nx = n(rng);
    const double ny = n(rng);
    return c + Eigen::Vector2d(nx, ny);
  }
  BodySample Reach(const Eigen::Vector2d& start, const Eigen::Vector2d& goal, double t, std::mt19937_64& rng) const {
    std::normal_distribution<double> n(0.0, field.position_noise_m);
    BodySample s;
    s.start = start;
    s.goal = goal;
    s.movement_time_s = t;
    const double nx = n(rng);
    const double ny = n(rng);
    s.reached = goal + Error(start, goal) + Eigen::Vector2d(nx, ny);
    s.time_s = t;
    return s;
  }
};

// The share of `tests` held-out (start, target) pairs whose corrected command lands (noise-free)
// within `within_m` of the target, for a model learnt from `reaches` reaches.
double ShareCorrectedWithin(BodyModelOptions options, int reaches, int tests, double within_m) {
  const StopShortArm arm;
  std::mt19937_64 rng(91);
  BodyModel body(std::move(options));
  Eigen::Vector2d start = arm.regions[0];
  for (int i = 0; i < reaches; ++i) {
    const BodySample s = arm.Reach(start, arm.Target(rng), 1.25, rng);
    body.Add(s);
    start = s.reached;
  }
  int hits = 0;
  for (int i = 0; i < tests; ++i) {
    const Eigen::Vector2d from = arm.Target(rng), target = arm.Target(rng);
    const Eigen::Vector2d c = body.CorrectedGoal(from, target, 1.25);
    hits += (c + arm.Error(from, c) - target).norm() <= within_m ? 1 : 0;
  }
  return static_cast<double>(hits) / tests;
}

}  // namespace approach

// The cause of issue 12's item 5: with Xⁱ as input, a locally linear component cannot follow a
// stop-short error whose direction turns with the start; with the approach it can. Fails on the
// paper's inputs at the same scales (and on the approach with a saturation far below the 5 mm
// tolerance, where the direction jumps for the shortest reaches).
TEST(BodyModel, ApproachInputsCorrectAStopShortAlongTheDirectionOfTheReach) {
  BodyModelOptions start;
  start.gmm.initial_scale.segment<4>(BodyModel::kStart).setConstant(0.03);
  BodyModelOptions approach = start;
  approach.inputs = BodyInputs::kApproach;
  approach.gmm.initial_scale.segment<2>(BodyModel::kStart).setConstant(0.5);
  const double with_start = approach::ShareCorrectedWithin(start, 300, 400, 0.002);
  const double with_approach = approach::ShareCorrectedWithin(approach, 300, 400, 0.002);
  RecordProperty("share_within_2mm_start", std::to_string(with_start));
  RecordProperty("share_within_2mm_approach", std::to_string(with_approach));
  std::printf("corrected within 2 mm (noise-free landing): inputs Xⁱ %.3f, approach %.3f\n", with_start,
              with_approach);
  EXPECT_GE(with_approach, with_start + 0.05);  // measured 0.960 vs 0.860
  EXPECT_GE(with_approach, 0.8);
}

TEST(BodyModel, ApproachModelsAreDeterministicAndRoundTrip) {
  BodyModelOptions o;
  o.inputs = BodyInputs::kApproach;
  SyntheticArm arm;
  std::mt19937_64 r1(8), r2(8);
  const BodyModel a = Learn(arm.Reaches(60, r1), o);
  const BodyModel b = Learn(arm.Reaches(60, r2), o);
  EXPECT_EQ(a.Fingerprint(), b.Fingerprint());
  std::mt19937_64 r3(8);
  EXPECT_NE(a.Fingerprint(), Learn(arm.Reaches(60, r3)).Fingerprint());  // kStart learns another z
  const BodyModel c = BodyModel::FromState(a.State());
  EXPECT_EQ(c.Fingerprint(), a.Fingerprint());
  const Eigen::Vector2d start(0.01, 0.24), goal(0.08, 0.27);
  EXPECT_EQ(c.CorrectedGoal(start, goal, 0.9), a.CorrectedGoal(start, goal, 0.9));
}

}  // namespace
}  // namespace notereach::engine
