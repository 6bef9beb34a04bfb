#include "notereach/sim/calibration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "notereach/sim/arm_world.h"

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

}  // namespace
}  // namespace notereach::sim
