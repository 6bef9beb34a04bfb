// BodyModel on the paper's inputs: the priors, learning a known error field, the calibration of
// P(on time), its state, determinism and errors.
#include "notereach/engine/body_model.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/body_model_test_util.h"
#include "notereach/engine/special_functions.h"

namespace notereach::engine {
namespace {

using testing::kInf;
using testing::kNaN;
using testing::Learn;
using testing::SyntheticArm;
using testing::Trained;
using testing::Trained150;

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// ---------------------------------------------------------------------------------------------
// Before any reach: the documented priors.

TEST(BodyModel, AnswersFromThePriorBeforeAnyReach) {
  const BodyModelOptions o;
  const BodyModel body(o);
  EXPECT_TRUE(body.empty());
  EXPECT_EQ(body.num_samples(), 0);
  const Eigen::Vector2d start(0.0, 0.25), goal(0.05, 0.22);
  const double t = 0.7;

  const GaussianMixture dx = body.PositionError(start, goal, t);
  ASSERT_EQ(dx.size(), 1);
  ASSERT_EQ(dx.dim(), 2);
  EXPECT_EQ(dx.components[0].mean, Vector::Zero(2));
  const double var = o.prior_position_error_stddev_m * o.prior_position_error_stddev_m;
  EXPECT_TRUE(dx.components[0].covariance.isApprox(var * Matrix::Identity(2, 2)));
  EXPECT_EQ(body.ExpectedPositionError(start, goal, t), Eigen::Vector2d::Zero());

  const GaussianMixture dt = body.TimeError(start, goal, t);
  ASSERT_EQ(dt.size(), 1);
  ASSERT_EQ(dt.dim(), 1);
  EXPECT_DOUBLE_EQ(dt.components[0].mean(0), o.prior_time_error_mean_s);
  EXPECT_DOUBLE_EQ(std::sqrt(dt.components[0].covariance(0, 0)), o.prior_time_error_stddev_s);
  EXPECT_DOUBLE_EQ(body.ExpectedTimeError(start, goal, t), o.prior_time_error_mean_s);
  // §III-E's example: T = 0.7 s before an event in 1 s leaves a 0.3 s margin.
  const double z = (0.3 - o.prior_time_error_mean_s) / o.prior_time_error_stddev_s;
  EXPECT_NEAR(body.ProbabilityOnTime(start, goal, t, 0.3), NormalCdf(z), 1e-15);
  EXPECT_NEAR(body.ProbabilityOnTime(start, goal, t, o.prior_time_error_mean_s), 0.5, 1e-15);

  const GoalCorrection c = body.CorrectGoal(start, goal, t);
  EXPECT_EQ(c.command, goal);
  EXPECT_EQ(c.expected_error, Eigen::Vector2d::Zero());
  EXPECT_EQ(body.CorrectedGoal(start, goal, t), goal);

  // End positions: 𝒩(goal, σ² I). Mean within 5 standard errors, σ within 5 %.
  std::mt19937_64 rng(3);
  const int n = 4000;
  const std::vector<Eigen::Vector2d> ends = body.SampleEndPositions(start, goal, t, n, rng);
  ASSERT_EQ(ends.size(), static_cast<std::size_t>(n));
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& e : ends) mean += e;
  mean /= n;
  double ss = 0;
  for (const auto& e : ends) ss += (e - mean).squaredNorm();
  const double sd = std::sqrt(ss / (2.0 * (n - 1)));
  const double se = o.prior_position_error_stddev_m / std::sqrt(double(n));
  EXPECT_LT((mean - goal).cwiseAbs().maxCoeff(), 5 * se);
  EXPECT_NEAR(sd, o.prior_position_error_stddev_m, 0.05 * o.prior_position_error_stddev_m);
}

TEST(BodyModel, JointFollowsEquation7) {
  BodySample s;
  s.start = {0.01, 0.02};
  s.goal = {0.03, 0.04};
  s.movement_time_s = 0.8;
  s.reached = {0.035, 0.038};
  s.time_s = 0.95;
  const Vector z = BodyModel::Joint(s);
  ASSERT_EQ(z.size(), BodyModel::kDim);
  EXPECT_DOUBLE_EQ(z(0), 0.035 - 0.03);
  EXPECT_DOUBLE_EQ(z(1), 0.038 - 0.04);
  EXPECT_DOUBLE_EQ(z(2), 0.95 - 0.8);
  EXPECT_EQ(z.segment<2>(BodyModel::kStart), s.start);
  EXPECT_EQ(z.segment<2>(BodyModel::kGoal), s.goal);
  EXPECT_EQ(z(BodyModel::kMovementTime), 0.8);
}

// ---------------------------------------------------------------------------------------------
// Learning a known error field.

TEST(BodyModel, ExpectedErrorPredictsHeldOutReachingErrors) {
  const Trained& tr = Trained150();
  EXPECT_EQ(tr.body.num_samples(), 150);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const BodySample& s : tr.held_out) mean += s.position_error();
  mean /= static_cast<double>(tr.held_out.size());
  double ss_res = 0, ss_tot = 0;
  for (const BodySample& s : tr.held_out) {
    const Eigen::Vector2d predicted =
        tr.body.ExpectedPositionError(s.start, s.goal, s.movement_time_s);
    ss_res += (s.position_error() - predicted).squaredNorm();
    ss_tot += (s.position_error() - mean).squaredNorm();
  }
  const double r2 = 1 - ss_res / ss_tot;
  RecordProperty("r2_position_error", std::to_string(r2));
  RecordProperty("components", std::to_string(tr.body.model().num_components()));
  std::printf("held-out R² of E[ΔX]: %.3f (%d components)\n", r2, tr.body.model().num_components());
  EXPECT_GE(r2, 0.7);
}

TEST(BodyModel, CorrectedGoalReducesHeldOutLandingError) {
  const Trained& tr = Trained150();
  std::vector<double> direct, corrected;
  int converged = 0;
  for (const BodySample& s : tr.held_out) {
    const Eigen::Vector2d target = s.goal;
    const GoalCorrection c = tr.body.CorrectGoal(s.start, target, s.movement_time_s);
    // The defining property: the expected landing point of the command is the target.
    if (c.converged) {
      ++converged;
      EXPECT_LT(c.residual_m, 1e-4);
    }
    EXPECT_LE((c.command - target).norm(), tr.body.options().max_correction_m + 1e-15);
    EXPECT_EQ(c.command, tr.body.CorrectedGoal(s.start, target, s.movement_time_s));
    EXPECT_NEAR((c.command + c.expected_error - target).norm(), c.residual_m, 1e-15);
    direct.push_back(tr.arm.Error(target).norm());
    corrected.push_back((c.command + tr.arm.Error(c.command) - target).norm());
  }
  const double gain = 1 - Mean(corrected) / Mean(direct);
  RecordProperty("mean_error_direct_mm", std::to_string(1e3 * Mean(direct)));
  RecordProperty("mean_error_corrected_mm", std::to_string(1e3 * Mean(corrected)));
  RecordProperty("correction_gain", std::to_string(gain));
  std::printf("landing error: direct %.2f mm, corrected %.2f mm (gain %.0f %%), %d/%zu converged\n",
              1e3 * Mean(direct), 1e3 * Mean(corrected), 100 * gain, converged, tr.held_out.size());
  EXPECT_GE(gain, 0.6);
  EXPECT_GE(converged, static_cast<int>(0.9 * static_cast<double>(tr.held_out.size())));
}

TEST(BodyModel, CorrectedGoalUndoesAConstantOffset) {
  // With a constant error the fixed point is exactly target − offset.
  SyntheticArm arm;
  arm.rotation_rad = 0;
  arm.sine_amplitude_m = 0;
  arm.offset_m = {0.008, -0.006};
  std::mt19937_64 rng(5);
  const BodyModel body = Learn(arm.Reaches(80, rng));
  const Eigen::Vector2d start(0.02, 0.24), target(-0.05, 0.27);
  const GoalCorrection c = body.CorrectGoal(start, target, 0.8);
  EXPECT_TRUE(c.converged);
  EXPECT_LT((c.command - (target - arm.offset_m)).norm(), 1e-3);
}

TEST(BodyModel, CorrectionIsCappedAtMaxCorrection) {
  SyntheticArm arm;
  arm.rotation_rad = 0;
  arm.sine_amplitude_m = 0;
  arm.offset_m = {0.008, -0.006};
  std::mt19937_64 rng(5);
  BodyModelOptions o;
  o.max_correction_m = 0.002;
  const BodyModel body = Learn(arm.Reaches(80, rng), o);
  const Eigen::Vector2d target(-0.05, 0.27);
  const GoalCorrection c = body.CorrectGoal({0.0, 0.25}, target, 0.8);
  EXPECT_LE((c.command - target).norm(), 0.002 + 1e-15);
  EXPECT_NEAR((c.command - target).norm(), 0.002, 1e-9);  // it wanted to go 1 cm
}

// For margins m across the range of Δt: |mean predicted P(Δt ≤ m) − observed on-time rate|
// over all reaches, and separately over fast (T < 1 s) and slow (T ≥ 1 s) ones (Δt depends on T,
// so a model that ignored T would be calibrated overall but not per band). The worst of each.
struct Calibration {
  double overall = 0;
  double per_band = 0;
};
Calibration CalibrationGaps(const BodyModel& body, const std::vector<BodySample>& held_out) {
  Calibration worst;
  for (double m : {0.05, 0.1, 0.15, 0.2, 0.25}) {
    for (int band = 0; band < 3; ++band) {  // 0: all, 1: T < 1 s, 2: T ≥ 1 s
      double predicted = 0, observed = 0;
      int count = 0;
      for (const BodySample& s : held_out) {
        if (band == 1 && s.movement_time_s >= 1.0) continue;
        if (band == 2 && s.movement_time_s < 1.0) continue;
        predicted += body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, m);
        observed += s.time_error_s() <= m ? 1 : 0;
        ++count;
      }
      EXPECT_GT(count, 300);
      const double gap = std::fabs(predicted - observed) / count;
      double& w = band == 0 ? worst.overall : worst.per_band;
      w = std::max(w, gap);
    }
  }
  return worst;
}

TEST(BodyModel, ProbabilityOnTimeIsMonotoneBoundedAndCalibrated) {
  const Trained& tr = Trained150();
  // Monotone in the margin, ~0 far below and ~1 far above.
  for (int i = 0; i < 20; ++i) {
    const BodySample& s = tr.held_out[static_cast<std::size_t>(i)];
    double last = -1;
    for (double m = -1.0; m <= 2.0; m += 0.01) {
      const double p = tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, m);
      ASSERT_GE(p, last) << "margin " << m;
      ASSERT_GE(p, 0.0);
      ASSERT_LE(p, 1.0);
      last = p;
    }
    EXPECT_LT(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, -1.0), 1e-6);
    EXPECT_GT(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, 2.0), 1 - 1e-6);
    EXPECT_EQ(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, -kInf), 0.0);
    EXPECT_EQ(tr.body.ProbabilityOnTime(s.start, s.goal, s.movement_time_s, kInf), 1.0);
  }
  // Calibration on 1000 fresh held-out reaches (standard error of an on-time rate ≤ 0.016
  // overall, ≤ 0.023 per band).
  std::mt19937_64 test_rng(778);
  const std::vector<BodySample> fresh = tr.arm.Reaches(1000, test_rng);
  const Calibration at150 = CalibrationGaps(tr.body, fresh);
  RecordProperty("on_time_gap_overall", std::to_string(at150.overall));
  RecordProperty("on_time_gap_per_band", std::to_string(at150.per_band));
  std::printf(
      "P(on time) calibration after 150 reaches: worst |predicted − observed| %.3f overall, "
      "%.3f within a band of T\n",
      at150.overall, at150.per_band);
  EXPECT_LE(at150.overall, 0.1);
  // Within fast or slow commands the learnt slope of Δt on T is still a little flat after 150
  // reaches (the sample is split over ~15 local components); the gap shrinks with data.
  EXPECT_LE(at150.per_band, 0.15);
  std::mt19937_64 more_rng(20240602);
  const BodyModel body400 = Learn(tr.arm.Reaches(400, more_rng));
  const Calibration at400 = CalibrationGaps(body400, fresh);
  RecordProperty("on_time_gap_per_band_400", std::to_string(at400.per_band));
  std::printf("P(on time) calibration after 400 reaches: %.3f overall, %.3f within a band\n",
              at400.overall, at400.per_band);
  EXPECT_LE(at400.overall, 0.1);
  EXPECT_LE(at400.per_band, 0.1);
  // And the expected time error follows a − b T.
  double ss_res = 0, ss_tot = 0, mean = 0;
  for (const BodySample& s : tr.held_out) mean += s.time_error_s();
  mean /= static_cast<double>(tr.held_out.size());
  for (const BodySample& s : tr.held_out) {
    const double e = tr.body.ExpectedTimeError(s.start, s.goal, s.movement_time_s);
    ss_res += std::pow(s.time_error_s() - e, 2);
    ss_tot += std::pow(s.time_error_s() - mean, 2);
  }
  RecordProperty("r2_time_error", std::to_string(1 - ss_res / ss_tot));
  EXPECT_GE(1 - ss_res / ss_tot, 0.5);
}

// ---------------------------------------------------------------------------------------------
// State, determinism, errors.

TEST(BodyModel, StateRoundTripContinuesBitForBit) {
  SyntheticArm arm;
  std::mt19937_64 rng(99);
  const std::vector<BodySample> first = arm.Reaches(70, rng);
  const std::vector<BodySample> second = arm.Reaches(50, rng);
  BodyModel original = Learn(first);
  const BodyModelState state = original.State();  // plain and copyable
  BodyModelState copy = state;
  BodyModel restored = BodyModel::FromState(std::move(copy));
  EXPECT_EQ(restored.Fingerprint(), original.Fingerprint());
  EXPECT_EQ(restored.num_samples(), 70);
  for (const BodySample& s : second) {
    original.Add(s);
    restored.Add(s);
  }
  EXPECT_EQ(restored.Fingerprint(), original.Fingerprint());
  EXPECT_EQ(restored.model().Fingerprint(), original.model().Fingerprint());
  const BodySample& q = second.front();
  EXPECT_EQ(restored.CorrectedGoal(q.start, q.goal, 0.9),
            original.CorrectedGoal(q.start, q.goal, 0.9));
  EXPECT_EQ(restored.ProbabilityOnTime(q.start, q.goal, 0.9, 0.1),
            original.ProbabilityOnTime(q.start, q.goal, 0.9, 0.1));
  // The empty model round-trips too.
  const BodyModel empty;
  EXPECT_EQ(BodyModel::FromState(empty.State()).Fingerprint(), empty.Fingerprint());
  // Options are part of the fingerprint.
  BodyModelOptions other;
  other.prior_time_error_mean_s = 0.2;
  EXPECT_NE(BodyModel(other).Fingerprint(), empty.Fingerprint());
}

TEST(BodyModel, FromStateRejectsInconsistentState) {
  SyntheticArm arm;
  std::mt19937_64 rng(1);
  const BodyModel body = Learn(arm.Reaches(10, rng));
  BodyModelState s = body.State();
  s.options.gmm.novelty_quantile = 0.9;
  EXPECT_THROW(BodyModel::FromState(s), std::invalid_argument);
  s = body.State();
  s.gmm.components.front().support = -1;
  EXPECT_THROW(BodyModel::FromState(s), std::invalid_argument);
}

TEST(BodyModel, IsDeterministic) {
  SyntheticArm arm;
  std::mt19937_64 r1(8), r2(8);
  const BodyModel a = Learn(arm.Reaches(60, r1));
  const BodyModel b = Learn(arm.Reaches(60, r2));
  EXPECT_EQ(a.Fingerprint(), b.Fingerprint());
  const Eigen::Vector2d start(0.01, 0.24), goal(0.08, 0.27);
  std::mt19937_64 s1(4), s2(4);
  EXPECT_EQ(a.SampleEndPositions(start, goal, 0.6, 50, s1),
            b.SampleEndPositions(start, goal, 0.6, 50, s2));
  auto right = [](const Eigen::Vector2d& x) { return x.x() > 0.08; };
  EXPECT_EQ(ProbabilityOfSuccess(a, start, goal, 0.6, 1.0, right, 100, s1),
            ProbabilityOfSuccess(b, start, goal, 0.6, 1.0, right, 100, s2));
  // Queries do not change the model.
  const auto before = a.Fingerprint();
  (void)a.CorrectGoal(start, goal, 0.6);
  EXPECT_EQ(a.Fingerprint(), before);
}

void ExpectThrowMentioning(const std::function<void()>& f, const std::vector<std::string>& words) {
  try {
    f();
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    for (const std::string& w : words) {
      EXPECT_NE(what.find(w), std::string::npos) << "'" << what << "' lacks '" << w << "'";
    }
  }
}

TEST(BodyModel, BadSamplesThrowNamingTheValueAndLeaveTheModelUnchanged) {
  SyntheticArm arm;
  std::mt19937_64 rng(2);
  const std::vector<BodySample> good = arm.Reaches(20, rng);
  BodyModel body = Learn(good);
  const auto before = body.Fingerprint();
  const BodySample base = good.back();
  auto bad = [&](auto edit, std::vector<std::string> words) {
    BodySample s = base;
    edit(s);
    ExpectThrowMentioning([&] { body.Add(s); }, words);
    EXPECT_EQ(body.Fingerprint(), before);
    EXPECT_EQ(body.num_samples(), 20);
  };
  bad([](BodySample& s) { s.start.x() = kNaN; }, {"start", "nan"});
  bad([](BodySample& s) { s.goal.y() = kInf; }, {"goal", "inf"});
  bad([](BodySample& s) { s.reached.x() = -kInf; }, {"reached", "-inf"});
  bad([](BodySample& s) { s.movement_time_s = 0; }, {"movement_time_s", "0"});
  bad([](BodySample& s) { s.movement_time_s = -0.5; }, {"movement_time_s", "-0.5"});
  bad([](BodySample& s) { s.movement_time_s = kNaN; }, {"movement_time_s", "nan"});
  bad([](BodySample& s) { s.time_s = kNaN; }, {"time_s", "nan"});
  bad([](BodySample& s) { s.time_s = -1; }, {"time_s", "-1"});
  bad(
      [](BodySample& s) {
        s.reached.x() = 1.7e308;
        s.goal.x() = -1.7e308;
      },
      {"overflow"});

  // Queries reject bad inputs too, on an empty model and on a learnt one.
  const BodyModel empty;
  for (const BodyModel* m : {static_cast<const BodyModel*>(&body), &empty}) {
    const Eigen::Vector2d ok(0.0, 0.25), nan(kNaN, 0.25);
    ExpectThrowMentioning([&] { m->PositionError(nan, ok, 0.5); }, {"start", "nan"});
    ExpectThrowMentioning([&] { m->TimeError(ok, nan, 0.5); }, {"goal", "nan"});
    ExpectThrowMentioning([&] { m->ExpectedPositionError(ok, ok, -1); }, {"movement_time_s", "-1"});
    ExpectThrowMentioning([&] { m->ProbabilityOnTime(ok, ok, 0.5, kNaN); }, {"margin_s"});
    ExpectThrowMentioning([&] { m->CorrectGoal(ok, nan, 0.5); }, {"target", "nan"});
    std::mt19937_64 r(0);
    ExpectThrowMentioning([&] { m->SampleEndPositions(ok, ok, 0.5, -2, r); }, {"n", "-2"});
    EXPECT_TRUE(m->SampleEndPositions(ok, ok, 0.5, 0, r).empty());
  }
}

TEST(BodyModel, BadOptionsThrow) {
  auto with = [](auto edit) {
    BodyModelOptions o;
    edit(o);
    return o;
  };
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.gmm.initial_scale = Vector::Ones(7); })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.gmm.initial_scale(2) = 0; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.prior_time_error_stddev_s = 0; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.prior_time_error_mean_s = kNaN; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.prior_position_error_stddev_m = -1; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.correction_damping = 0; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.correction_damping = 1.5; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.correction_max_iterations = -1; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.correction_tolerance_m = kNaN; })),
               std::invalid_argument);
  EXPECT_THROW(BodyModel(with([](BodyModelOptions& o) { o.max_correction_m = 0; })),
               std::invalid_argument);
  EXPECT_NO_THROW(BodyModel(with([](BodyModelOptions& o) { o.max_correction_m = kInf; })));
}

}  // namespace
}  // namespace notereach::engine
