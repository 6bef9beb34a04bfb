#include "notereach/lab/learning_curves.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <stdexcept>

namespace notereach::lab {
namespace {

ExperimentOptions Short() {
  ExperimentOptions o;
  o.runs = 3;
  o.samples = 60;
  o.eval_draws = 200;
  o.instrument.candidates = 60;
  o.jobs = 2;
  return o;
}

// Short version of `experiment snapshots` (Figs. 7/8): direction only.
TEST(Snapshots, RealPrecisionGrowsFromTheFirstStageToTheLast) {
  const ExperimentOptions o = Short();
  const std::vector<SnapshotRun> runs = RunSnapshots(o, {60, 8, 25, 25}, 40);
  ASSERT_EQ(runs.size(), 3u);
  double first = 0, last = 0;
  for (const SnapshotRun& r : runs) {
    EXPECT_EQ(r.seed, RunSeed(o.seed, r.run));
    ASSERT_EQ(r.stages.size(), 3u);  // sorted, duplicates dropped
    EXPECT_EQ(r.stages[0].samples, 8);
    EXPECT_EQ(r.stages[1].samples, 25);
    EXPECT_EQ(r.stages[2].samples, 60);
    for (const Snapshot& s : r.stages) {
      ASSERT_EQ(s.goals.size(), 4u);
      EXPECT_GT(s.num_components, 0);
      for (const GoalSnapshot& g : s.goals) {
        ASSERT_EQ(g.positions.size(), 40u);
        for (const Eigen::Vector2d& p : g.positions) {
          EXPECT_TRUE(p.allFinite());
          EXPECT_GE(p.x(), -1e-9);
          EXPECT_LE(p.x(), o.layout.width_m + 1e-9);
        }
        EXPECT_GE(g.real_precision, 0);
        EXPECT_LE(g.real_precision, 1);
        EXPECT_GE(g.estimated_precision, 0);
        EXPECT_LE(g.estimated_precision, 1);
      }
    }
    EXPECT_EQ(r.stages[0].goals[1].goal, (sim::Sound{"F", 0.5}));
    first += r.stages.front().mean_real() / 3;
    last += r.stages.back().mean_real() / 3;
  }
  std::cout << "short snapshots: mean real precision after 8 samples " << first << ", after 60 "
            << last << "\n";
  EXPECT_GT(last, first);
}

TEST(Snapshots, AreDeterministicWhateverTheThreadCount) {
  ExperimentOptions o = Short();
  o.runs = 2;
  o.eval_draws = 50;
  o.jobs = 1;
  const auto a = RunSnapshots(o, {5, 15}, 10);
  o.jobs = 2;
  const auto b = RunSnapshots(o, {5, 15}, 10);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t r = 0; r < a.size(); ++r)
    for (std::size_t s = 0; s < a[r].stages.size(); ++s)
      for (std::size_t g = 0; g < a[r].stages[s].goals.size(); ++g) {
        const GoalSnapshot &x = a[r].stages[s].goals[g], &y = b[r].stages[s].goals[g];
        EXPECT_EQ(x.real_precision, y.real_precision);
        EXPECT_EQ(x.estimated_precision, y.estimated_precision);
        ASSERT_EQ(x.positions.size(), y.positions.size());
        for (std::size_t i = 0; i < x.positions.size(); ++i)
          EXPECT_EQ(x.positions[i], y.positions[i]);
      }
}

TEST(Snapshots, RejectsBadArguments) {
  const ExperimentOptions o = Short();
  EXPECT_THROW(RunSnapshots(o, {}, 10), std::invalid_argument);
  EXPECT_THROW(RunSnapshots(o, {0, 10}, 10), std::invalid_argument);
  EXPECT_THROW(RunSnapshots(o, {10}, -1), std::invalid_argument);
  ExperimentOptions none = o;
  none.runs = 0;
  EXPECT_THROW(RunSnapshots(none, {10}, 10), std::invalid_argument);
}

// Short version of `experiment progress` (Fig. 12): lengths, finiteness, determinism.
TEST(Progress, ReportsCurvesDerivativesCorrelationAndIsDeterministic) {
  ExperimentOptions o = Short();
  o.runs = 2;
  const ProgressOptions po{
      .window = 10,
      .plateau = {.window = 10, .threshold = 0.003, .patience = 10, .min_samples = 20}};
  const std::vector<ProgressReport> a = RunProgressReports(o, po);
  ASSERT_EQ(a.size(), 2u);
  for (const ProgressReport& r : a) {
    EXPECT_EQ(r.real_precision.size(), 60u);
    EXPECT_EQ(r.estimated_precision.size(), 60u);
    EXPECT_EQ(r.real_derivative.size(), 60u);
    EXPECT_EQ(r.estimated_derivative.size(), 60u);
    EXPECT_TRUE(std::isfinite(r.derivative_correlation));
    EXPECT_GE(r.derivative_correlation, -1);
    EXPECT_LE(r.derivative_correlation, 1);
    EXPECT_EQ(r.real_derivative, engine::Derivative(r.real_precision, po.window));
    if (r.estimated_plateau) {
      EXPECT_GE(*r.estimated_plateau, po.plateau.min_samples);
    }
    EXPECT_GT(r.real_precision.back(), r.real_precision.front());
    std::cout << "short progress run " << r.run << ": derivative correlation "
              << r.derivative_correlation << ", estimated plateau "
              << (r.estimated_plateau ? std::to_string(*r.estimated_plateau) : "none") << "\n";
  }
  o.jobs = 1;
  const std::vector<ProgressReport> b = RunProgressReports(o, po);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].real_precision, b[i].real_precision);
    EXPECT_EQ(a[i].estimated_precision, b[i].estimated_precision);
    EXPECT_EQ(a[i].derivative_correlation, b[i].derivative_correlation);
  }
}

TEST(Progress, MakeProgressReportFromGivenCurves) {
  PrecisionRun run;
  run.run = 4;
  for (int i = 0; i < 100; ++i) {
    const double p = 1 - std::exp(-i / 20.0);
    run.real_precision.push_back(0.8 * p);
    run.estimated_precision.push_back(std::min(1.0, 0.9 * p + 0.05));  // optimistic, same trend
  }
  const ProgressOptions po{
      .window = 10,
      .plateau = {.window = 10, .threshold = 0.002, .patience = 10, .min_samples = 30}};
  const ProgressReport r = MakeProgressReport(run, po);
  EXPECT_EQ(r.run, 4);
  EXPECT_GT(r.derivative_correlation, 0.99);
  EXPECT_GT(r.precision_correlation, 0.99);
  ASSERT_TRUE(r.estimated_plateau && r.real_plateau);
  EXPECT_EQ(r.estimated_plateau, engine::DetectPlateau(run.estimated_precision, po.plateau));
  // A constant estimate has no defined correlation: NaN, not an exception.
  PrecisionRun flat = run;
  flat.estimated_precision.assign(100, 1.0);
  EXPECT_TRUE(std::isnan(MakeProgressReport(flat, po).derivative_correlation));
  PrecisionRun missing = run;
  missing.estimated_precision.clear();
  EXPECT_THROW(MakeProgressReport(missing, po), std::invalid_argument);
  EXPECT_THROW(MakeProgressReport(run, ProgressOptions{.window = 1}), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::lab
