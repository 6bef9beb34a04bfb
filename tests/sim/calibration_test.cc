#include "notereach/sim/calibration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "notereach/sim/reach_world.h"

namespace notereach::sim {
namespace {

struct Pairs {
  std::vector<Eigen::Vector2d> R, K;
};

Pairs MakePairs(const Eigen::Matrix2d& A, const Eigen::Vector2d& b, int n, double noise_m,
                std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-0.2, 0.3);
  std::normal_distribution<double> g(0.0, 1.0);
  Pairs p;
  for (int i = 0; i < n; ++i) {
    const double x = u(rng);
    const double y = u(rng);
    const double nx = g(rng);
    const double ny = g(rng);
    p.R.emplace_back(x, y);
    p.K.push_back(A * Eigen::Vector2d(x, y) + b + noise_m * Eigen::Vector2d(nx, ny));
  }
  return p;
}

const Eigen::Matrix2d kA = (Eigen::Matrix2d() << 0.02, -1.01, 0.98, 0.03).finished();
const Eigen::Vector2d kB(0.14, -0.1);

TEST(CalibrationFit, RecoversAKnownAffineMapFromNoiselessPoints) {
  std::mt19937_64 rng(1);
  const Pairs p = MakePairs(kA, kB, 8, 0.0, rng);
  const AffineCalibration map = FitAffine(p.R, p.K);
  EXPECT_LT((map.A() - kA).norm(), 1e-12);
  EXPECT_LT((map.b() - kB).norm(), 1e-12);
  EXPECT_LT(map.residual_rms_m, 1e-12);
  EXPECT_EQ(map.num_points, 8);
  // Usable both ways.
  const Eigen::Vector2d p_R(0.15, -0.05);
  EXPECT_LT((map.ToRobot(map.ToKeyboard(p_R)) - p_R).norm(), 1e-14);
  EXPECT_LT((map.ToKeyboard(p_R) - (kA * p_R + kB)).norm(), 1e-12);
}

TEST(CalibrationFit, ThreePointsDetermineTheMapExactly) {
  std::mt19937_64 rng(2);
  const Pairs p = MakePairs(kA, kB, 3, 0.0, rng);
  EXPECT_LT((FitAffine(p.R, p.K).A() - kA).norm(), 1e-10);
}

// With Gaussian noise σ per axis, least squares with 3 unknowns per axis leaves
// E[Σ residual²] = 2σ²(n − 3): residual RMS ≈ σ·√(2(n − 3)/n).
TEST(CalibrationFit, LeavesTheExpectedResidualWithNoise) {
  std::mt19937_64 rng(3);
  const double sigma = 0.001;
  const int n = 4000;
  const Pairs p = MakePairs(kA, kB, n, sigma, rng);
  const AffineCalibration map = FitAffine(p.R, p.K);
  EXPECT_NEAR(map.residual_rms_m, sigma * std::sqrt(2.0 * (n - 3) / n), 0.05 * sigma);
  EXPECT_GT(map.residual_max_m, 2.5 * sigma);
  EXPECT_LT((map.A() - kA).norm(), 0.002);
}

TEST(CalibrationFit, RejectsBadInput) {
  const std::vector<Eigen::Vector2d> two = {{0, 0}, {1, 0}};
  EXPECT_THROW(FitAffine(two, two), std::invalid_argument);
  const std::vector<Eigen::Vector2d> line = {{0, 0}, {1, 1}, {2, 2}, {3, 3}};
  EXPECT_THROW(FitAffine(line, line), std::invalid_argument);
  const std::vector<Eigen::Vector2d> three = {{0, 0}, {1, 0}, {0, 1}};
  const std::vector<Eigen::Vector2d> four = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
  EXPECT_THROW(FitAffine(three, four), std::invalid_argument);
  const std::vector<Eigen::Vector2d> nan = {{0, 0}, {1, NAN}, {0, 1}};
  EXPECT_THROW(FitAffine(nan, three), std::invalid_argument);
  EXPECT_THROW(AffineCalibration(Eigen::Matrix2d::Zero(), Eigen::Vector2d::Zero()),
               std::invalid_argument);
}

TEST(CalibrationOnTheArm, PerfectArmCalibratesToTheTablePose) {
  ReachWorldOptions o;
  o.miscalibrated = false;
  o.table.touch_noise_m = 0.0;
  const ReachWorld world(o);
  const AffineCalibration& map = world.calibration().map;
  const PlanarPose X_KR = world.table().X_RK().inverse();
  EXPECT_EQ(map.num_points, 4 + o.calibration.num_random_points);
  EXPECT_LT((map.A() - X_KR.linear()).norm(), 0.01);
  EXPECT_LT((map.b() - X_KR.translation()).norm(), 0.002);
  EXPECT_LT(map.residual_rms_m, 0.0005);
}

// The miscalibrated arm: the affine map absorbs the table pose and the affine part of the
// arm's error, and leaves the non-linear part (the transmission error).
TEST(CalibrationOnTheArm, MiscalibratedArmLeavesAResidual) {
  ReachWorldOptions o;
  o.seed = 1;
  ReachWorld world(o);
  const CalibrationResult& c = world.calibration();
  ASSERT_EQ(c.points_R.size(), c.points_K.size());
  // The targets were reached: every touch is near its inset corner or random target and
  // strictly inside the keyboard (no pair corrupted by clamping at an edge).
  for (const Eigen::Vector2d& k : c.points_K) {
    EXPECT_GT(k.x(), 0.0);
    EXPECT_GT(k.y(), 0.0);
    EXPECT_LT(k.x(), world.table().layout().width_m);
    EXPECT_LT(k.y(), world.table().layout().height_m);
  }
  EXPECT_GT(c.map.residual_rms_m, 0.002);
  EXPECT_LT(c.map.residual_rms_m, 0.02);
  std::cout << "calibration residual rms " << 1e3 * c.map.residual_rms_m << " mm, max "
            << 1e3 * c.map.residual_max_m << " mm over " << c.map.num_points << " points\n";
  // The map stays close to the true frame change (the errors are millimetric, not a
  // different frame).
  const PlanarPose X_KR = world.table().X_RK().inverse();
  EXPECT_LT((c.map.A() - X_KR.linear()).norm(), 0.3);
  // Rejects bad options.
  CalibrationOptions bad;
  bad.num_random_points = -1;
  EXPECT_THROW(Calibrate(world.controller(), world.rng(), bad), std::invalid_argument);
  CalibrationOptions inset;
  inset.corner_inset_m = 0.07;
  EXPECT_THROW(Calibrate(world.controller(), world.rng(), inset), std::invalid_argument);
}

// Commands, unlike goals, may lie a bounded margin outside the keyboard (issue 12 item 5: where
// the arm stops short of the bottom edge, the correction aims past it).
TEST(KeyboardCommand, DistanceOutsideAndClampIntoTheMargin) {
  const Layout l = Unimodal();  // 0.28 × 0.12 m
  EXPECT_EQ(DistanceOutsideKeyboard(l, {0.1, 0.05}), 0.0);
  EXPECT_EQ(DistanceOutsideKeyboard(l, {0.0, 0.12}), 0.0);
  EXPECT_NEAR(DistanceOutsideKeyboard(l, {0.1, -0.01}), 0.01, 1e-15);
  EXPECT_NEAR(DistanceOutsideKeyboard(l, {0.31, 0.05}), 0.03, 1e-15);
  EXPECT_NEAR(DistanceOutsideKeyboard(l, {-0.03, -0.04}), 0.05, 1e-15);
  EXPECT_TRUE(std::isinf(DistanceOutsideKeyboard(l, {NAN, 0.0})));
  EXPECT_EQ(ClampCommand(l, {0.1, -0.01}, 0.03), Eigen::Vector2d(0.1, -0.01));
  EXPECT_TRUE(ClampCommand(l, {0.1, -0.05}, 0.03).isApprox(Eigen::Vector2d(0.1, -0.03)));
  const Eigen::Vector2d corner = ClampCommand(l, {-0.1, -0.1}, 0.03);
  EXPECT_NEAR(DistanceOutsideKeyboard(l, corner), 0.03, 1e-12);
  EXPECT_NEAR(corner.x(), corner.y(), 1e-15);
  EXPECT_EQ(ClampCommand(l, {0.1, -0.05}, 0.0), Eigen::Vector2d(0.1, 0.0));
  EXPECT_THROW(ClampCommand(l, {0.1, NAN}, 0.03), std::invalid_argument);
  EXPECT_THROW(ClampCommand(l, {0.1, 0.0}, -0.01), std::invalid_argument);
}

ReachWorldOptions ExactArmWorld() {
  ReachWorldOptions o;
  o.miscalibrated = false;
  o.table_placement_error = PlanarPose::Identity();
  o.table.touch_noise_m = 0;
  return o;
}

TEST(KeyboardCommand, JustBeyondTheBottomEdgeIsReachedNotRefused) {
  ReachWorld world(ExactArmWorld());
  std::mt19937_64 rng(3);
  const Eigen::Vector2d command(0.14, -0.01);
  // As a goal it is refused (a goal must be on the keyboard)...
  EXPECT_THROW(world.Reach(command, 1.5), std::invalid_argument);
  // ...as a command within the margin it is reached: the fingertip ends beyond the edge, the
  // object (and so the touch) stays on it.
  const ReachResult r = world.Command(command, 1.5, 0.03);
  EXPECT_TRUE(r.p_RG.isApprox(world.calibration().map.ToRobot(command), 1e-12));
  EXPECT_LT(r.p_KF.y(), -0.004) << r.p_KF.transpose();
  EXPECT_NEAR(r.p_KF.x(), 0.14, 0.006);
  EXPECT_NEAR(r.p_KT.y(), 0.0, 1e-8);
  // The same through the free function, with the world's calibration.
  const ReachResult again = ReachKeyboardCommand(world.controller(), world.calibration().map, command, 1.5, 0.03, rng);
  EXPECT_LT(again.p_KF.y(), -0.004);
}

// Why a margin alone is not enough: the controller refuses nominal goals off the table surface
// (6 cm around the keyboard, in truth), and the robot's arm model is centimetres off at the
// keyboard's sides, so in this world a command 3 cm past the right edge maps to a goal 7.4 cm past
// it. ClampCommand with the controller pulls such a command back until it is accepted; every
// clamped command is reached, and an unclamped one is refused with the reason.
TEST(KeyboardCommand, CommandsAreClampedToWhatTheControllerAccepts) {
  ReachWorldOptions o;
  o.seed = 13;
  ReachWorld world(o);
  const Layout& l = world.table().layout();
  const double m = 0.0299, d = m / std::sqrt(2.0);
  const Eigen::Vector2d bottom(0.5 * l.width_m, -m), right(l.width_m + m, 0.5 * l.height_m);
  EXPECT_EQ(world.ClampCommand(bottom, 0.03), bottom);  // accepted as it is
  const Eigen::Vector2d right_clamped = world.ClampCommand(right, 0.03);
  EXPECT_GT(right_clamped.x(), l.width_m + 0.005);
  EXPECT_LT(right_clamped.x(), l.width_m + 0.025);
  EXPECT_NEAR(right_clamped.y(), right.y(), 1e-12);
  try {
    world.Command(right, 1.0, 0.03);
    ADD_FAILURE() << "no exception for the right-edge command";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("which the controller refuses"), std::string::npos) << e.what();
  }
  for (const Eigen::Vector2d& c :
       {bottom, right, Eigen::Vector2d(0.5 * l.width_m, l.height_m + m), Eigen::Vector2d(-m, 0.5 * l.height_m),
        Eigen::Vector2d(-d, -d), Eigen::Vector2d(l.width_m + d, -d), Eigen::Vector2d(-d, l.height_m + d),
        Eigen::Vector2d(l.width_m + d, l.height_m + d), Eigen::Vector2d(0.1, 0.05)}) {
    const Eigen::Vector2d clamped = world.ClampCommand(c, 0.03);
    EXPECT_LE(DistanceOutsideKeyboard(l, clamped), 0.03);
    EXPECT_NO_THROW(world.Command(clamped, 1.0, 0.03)) << c.transpose() << " -> " << clamped.transpose();
  }
  EXPECT_EQ(world.ClampCommand({0.1, 0.05}, 0.03), Eigen::Vector2d(0.1, 0.05));
}

TEST(KeyboardCommand, BeyondTheMarginIsRefusedWithTheDistance) {
  ReachWorld world(ExactArmWorld());
  const double time_before_s = world.arm().time_s();
  auto expect_error = [&](const Eigen::Vector2d& command, double margin_m, const std::string& fragment) {
    try {
      world.Command(command, 1.0, margin_m);
      ADD_FAILURE() << "no exception for command " << command.transpose() << ", margin " << margin_m;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_error({0.14, -0.035}, 0.03, "lies 0.035 m outside the keyboard [0, 0.28] × [0, 0.12] m, beyond the command margin 0.03 m");
  expect_error({0.32, 0.05}, 0.03, "beyond the command margin 0.03 m");
  expect_error({0.14, -0.001}, 0.0, "beyond the command margin 0 m");
  expect_error({0.14, NAN}, 0.03, "outside the keyboard");
  expect_error({0.14, 0.05}, -0.01, "command margin -0.01 m must lie in [0, 0.06] m");
  expect_error({0.14, 0.05}, 0.07, "command margin 0.07 m must lie in [0, 0.06] m");
  expect_error({0.14, 0.05}, NAN, "must lie in");
  // The arm did not move for any of these.
  EXPECT_EQ(world.arm().time_s(), time_before_s);
}

}  // namespace
}  // namespace notereach::sim
