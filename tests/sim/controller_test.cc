#include "notereach/sim/controller.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "notereach/sim/calibration.h"
#include "notereach/sim/reach_world.h"

namespace notereach::sim {
namespace {

TEST(ControllerMinimumJerk, BoundaryConditions) {
  EXPECT_EQ(MinimumJerk(0.0), 0.0);
  EXPECT_EQ(MinimumJerk(1.0), 1.0);
  EXPECT_EQ(MinimumJerkVelocity(0.0), 0.0);
  EXPECT_EQ(MinimumJerkVelocity(1.0), 0.0);
  EXPECT_EQ(MinimumJerkAcceleration(0.0), 0.0);
  EXPECT_EQ(MinimumJerkAcceleration(1.0), 0.0);
  EXPECT_EQ(MinimumJerk(-0.5), 0.0);  // clamped
  EXPECT_EQ(MinimumJerk(1.5), 1.0);
  EXPECT_DOUBLE_EQ(MinimumJerkVelocity(0.5), 1.875);  // peak velocity of the profile
}

TEST(ControllerMinimumJerk, SymmetricMonotoneAndConsistentDerivatives) {
  double previous = 0;
  for (int i = 1; i <= 1000; ++i) {
    const double tau = i / 1000.0;
    const double s = MinimumJerk(tau);
    EXPECT_GT(s, previous);
    previous = s;
    EXPECT_NEAR(s + MinimumJerk(1.0 - tau), 1.0, 1e-12);  // point symmetric about (½, ½)
    EXPECT_NEAR(MinimumJerkVelocity(tau), MinimumJerkVelocity(1.0 - tau), 1e-12);
    if (i < 1000) {
      const double h = 1e-6;
      EXPECT_NEAR(MinimumJerkVelocity(tau), (MinimumJerk(tau + h) - MinimumJerk(tau - h)) / (2 * h),
                  1e-6);
      EXPECT_NEAR(MinimumJerkAcceleration(tau),
                  (MinimumJerkVelocity(tau + h) - MinimumJerkVelocity(tau - h)) / (2 * h), 1e-6);
    }
  }
}

// A perfect arm on a perfectly placed, noiseless table.
std::unique_ptr<ReachWorld> PerfectWorld() {
  ReachWorldOptions o;
  o.miscalibrated = false;
  o.table_placement_error = PlanarPose::Identity();
  o.table.touch_noise_m = 0;
  o.calibration.num_random_points = 0;
  o.calibration.max_guidance_reaches = 1;
  return std::make_unique<ReachWorld>(o);
}

TEST(ControllerReach, PerfectArmLandsWithinTheToleranceAtComfortableSpeed) {
  auto world = PerfectWorld();
  Controller& c = world->controller();
  std::mt19937_64 rng(3);
  const double T = c.options().comfortable_movement_time_s;
  for (const Eigen::Vector2d& goal_K : {Eigen::Vector2d(0.03, 0.03), Eigen::Vector2d(0.25, 0.1),
                                        Eigen::Vector2d(0.14, 0.06)}) {
    const Eigen::Vector2d goal_R = world->table().ToRobot(goal_K);
    const ReachResult r = c.Reach(goal_R, T, rng);
    EXPECT_FALSE(r.timed_out);
    EXPECT_LT((r.p_RF - goal_R).norm(), c.options().done_tolerance_m + 0.0015);
    EXPECT_LT((r.p_KT - goal_K).norm(), c.options().done_tolerance_m + 0.0015);
    EXPECT_LT((r.p_RF_estimate - r.p_RF).norm(), 1e-4);  // the model is right
    EXPECT_GT(r.time_to_done_s, 0.5 * T);
    EXPECT_LT(r.time_to_done_s, T + 0.2);
    EXPECT_EQ(r.movement_time_s, T);
    EXPECT_EQ(r.p_RG, goal_R);
  }
}

TEST(ControllerReach, ObjectCannotLeaveTheKeyboard) {
  auto world = PerfectWorld();
  std::mt19937_64 rng(4);
  // On the table surface but 2 cm left of the keyboard.
  const Eigen::Vector2d goal_R = world->table().ToRobot({-0.02, 0.06});
  const ReachResult r = world->controller().Reach(goal_R, 1.5, rng);
  EXPECT_LT(r.p_KF.x(), -0.01);
  EXPECT_TRUE(world->table().oracle().OnKeyboard(r.p_KO));
  EXPECT_NEAR(r.p_KO.x(), 0.0, 1e-6);
  EXPECT_TRUE(world->table().oracle().OnKeyboard(r.p_KT));
}

TEST(ControllerReach, RejectsBadInputWithTheValues) {
  auto world = PerfectWorld();
  Controller& c = world->controller();
  const double time_before_s = world->arm().time_s();
  std::mt19937_64 rng(5);
  const Eigen::Vector2d ok = world->table().ToRobot({0.1, 0.05});
  auto expect_error = [&](const Eigen::Vector2d& goal, double T, const std::string& fragment) {
    try {
      c.Reach(goal, T, rng);
      ADD_FAILURE() << "no exception for goal " << goal.transpose() << ", T " << T;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_error(Eigen::Vector2d(NAN, 0.0), 1.0, "nan");
  expect_error(Eigen::Vector2d(0.1, INFINITY), 1.0, "inf");
  expect_error(ok, 0.0, "movement time 0 s");
  expect_error(ok, -1.0, "movement time -1 s");
  expect_error(ok, NAN, "movement time nan");
  expect_error(ok, 0.5 * c.options().min_movement_time_s, "outside the allowed");
  expect_error(ok, 2.0 * c.options().max_movement_time_s, "outside the allowed");
  expect_error(world->table().ToRobot({0.5, 0.05}), 1.0, "off the table");
  expect_error(Eigen::Vector2d(0.6, 0.0), 1.0, "off the table");
  EXPECT_THROW(c.Wait(-1.0), std::invalid_argument);
  // Goals in K must be on the keyboard.
  const AffineCalibration& map = world->calibration().map;
  EXPECT_THROW(ReachKeyboard(c, map, {0.29, 0.05}, 1.0, rng), std::invalid_argument);
  EXPECT_THROW(ReachKeyboard(c, map, {0.1, NAN}, 1.0, rng), std::invalid_argument);
  // The arm did not move for any of these.
  EXPECT_EQ(world->arm().time_s(), time_before_s);
}

TEST(ControllerReach, SameSeedGivesBitIdenticalResults) {
  auto run = [] {
    ReachWorldOptions o;
    o.seed = 11;
    o.calibration.num_random_points = 4;
    ReachWorld world(o);
    std::vector<ReachResult> out;
    for (const Eigen::Vector2d& g : {Eigen::Vector2d(0.05, 0.1), Eigen::Vector2d(0.22, 0.02)}) {
      out.push_back(world.Reach(g, world.controller().options().min_movement_time_s));
    }
    return out;
  };
  const auto a = run();
  const auto b = run();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].p_RF, b[i].p_RF);
    EXPECT_EQ(a[i].p_KT, b[i].p_KT);
    EXPECT_EQ(a[i].p_RF_estimate, b[i].p_RF_estimate);
    EXPECT_EQ(a[i].time_to_done_s, b[i].time_to_done_s);
    EXPECT_EQ(a[i].timed_out, b[i].timed_out);
  }
}

TEST(ControllerOptionsCheck, RejectsInconsistentOptions) {
  Arm arm;
  const Table table(Unimodal(), DesignTablePose());
  ControllerOptions o;
  o.min_movement_time_s = 2.0;  // above comfortable
  EXPECT_THROW(Controller(arm, table, o), std::invalid_argument);
  ControllerOptions tol;
  tol.done_tolerance_m = 0;
  EXPECT_THROW(Controller(arm, table, tol), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Issue 3 acceptance ("Arm"): the behaviour of the simulated world the later issues rely on.

struct ReachSample {
  Eigen::Vector2d goal_K, start_K, error_K;
  double T, overrun_s;
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// k-NN (k = 5, Euclidean on [goal, start, T/10] in metres and seconds) predicting the 2-D error,
// fitted on the first `n_train` samples; R² pooled over both axes on the rest.
double KnnR2(const std::vector<ReachSample>& s, std::size_t n_train) {
  auto feature = [](const ReachSample& a) {
    Eigen::Matrix<double, 5, 1> f;
    f << a.goal_K, a.start_K, 0.1 * a.T;
    return f;
  };
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (std::size_t i = n_train; i < s.size(); ++i) mean += s[i].error_K;
  mean /= static_cast<double>(s.size() - n_train);
  double ss_res = 0;
  double ss_tot = 0;
  for (std::size_t i = n_train; i < s.size(); ++i) {
    std::vector<std::pair<double, std::size_t>> d;
    for (std::size_t j = 0; j < n_train; ++j) {
      d.emplace_back((feature(s[i]) - feature(s[j])).squaredNorm(), j);
    }
    const std::size_t k = 5;
    std::partial_sort(d.begin(), d.begin() + k, d.end());
    Eigen::Vector2d prediction = Eigen::Vector2d::Zero();
    for (std::size_t m = 0; m < k; ++m) prediction += s[d[m].second].error_K;
    prediction /= static_cast<double>(k);
    ss_res += (s[i].error_K - prediction).squaredNorm();
    ss_tot += (s[i].error_K - mean).squaredNorm();
  }
  return 1.0 - ss_res / ss_tot;
}

struct SpeedStats {
  double median_error_mm, share_above_1cm, mean_overrun_s, knn_r2;
  int timeouts;
};

SpeedStats Measure(ReachWorld& world, double T, int n, std::mt19937_64& goals) {
  std::uniform_real_distribution<double> ux(0.0, world.table().layout().width_m);
  std::uniform_real_distribution<double> uy(0.0, world.table().layout().height_m);
  std::vector<ReachSample> samples;
  std::vector<double> errors_mm;
  double overrun = 0;
  int above = 0;
  int timeouts = 0;
  for (int i = 0; i < n; ++i) {
    // Random start: a comfortable reach to a random point, then the measured reach.
    const double sx = ux(goals);
    const double sy = uy(goals);
    const ReachResult start = world.Reach({sx, sy}, world.controller().options().comfortable_movement_time_s);
    const double gx = ux(goals);
    const double gy = uy(goals);
    const Eigen::Vector2d goal(gx, gy);
    const ReachResult r = world.Reach(goal, T);
    const Eigen::Vector2d error = r.p_KT - goal;
    samples.push_back({goal, start.p_KT, error, T, r.time_error_s()});
    errors_mm.push_back(1e3 * error.norm());
    overrun += r.time_error_s();
    above += error.norm() > 0.01 ? 1 : 0;
    timeouts += r.timed_out ? 1 : 0;
  }
  return {Median(errors_mm), static_cast<double>(above) / n, overrun / n,
          KnnR2(samples, static_cast<std::size_t>(n) * 3 / 4), timeouts};
}

TEST(ControllerAcceptance, ReachErrorsAreCentimetricSystematicAndGrowWithSpeed) {
  const auto wall0 = std::chrono::steady_clock::now();
  ReachWorldOptions options;  // the defaults, seed 1
  ReachWorld world(options);
  std::mt19937_64 goals(2024);
  const int n = 200;
  const ControllerOptions& co = world.controller().options();
  const SpeedStats slow = Measure(world, co.comfortable_movement_time_s, n, goals);
  const SpeedStats fast = Measure(world, co.min_movement_time_s, n, goals);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const double sim_s = world.arm().time_s();

  std::cout << "calibration: " << world.calibration().map.num_points << " points, residual rms "
            << 1e3 * world.calibration().map.residual_rms_m << " mm, max "
            << 1e3 * world.calibration().map.residual_max_m << " mm\n";
  for (const auto& [name, T, s] : {std::tuple{"comfortable", co.comfortable_movement_time_s, slow},
                                  std::tuple{"fastest", co.min_movement_time_s, fast}}) {
    std::cout << name << " T=" << T << " s: median error " << s.median_error_mm << " mm, "
              << 100 * s.share_above_1cm << " % > 1 cm, mean overrun " << s.mean_overrun_s
              << " s, kNN R² " << s.knn_r2 << ", timeouts " << s.timeouts << "\n";
  }
  std::cout << "arm simulation: " << sim_s << " s simulated in " << wall_s << " s wall = "
            << sim_s / wall_s << "× real time (one core, includes the controller)\n";
  ::testing::Test::RecordProperty("arm_realtime_factor", std::to_string(sim_s / wall_s));

  EXPECT_GE(slow.median_error_mm, 5.0);
  EXPECT_LE(slow.median_error_mm, 15.0);
  EXPECT_GE(slow.share_above_1cm, 0.30);
  EXPECT_GE(fast.median_error_mm, 1.5 * slow.median_error_mm);
  EXPECT_GT(fast.mean_overrun_s, 0.0);
  EXPECT_GE(slow.knn_r2, 0.60);
}

}  // namespace
}  // namespace notereach::sim
