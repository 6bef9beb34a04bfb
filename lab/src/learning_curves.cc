#include "notereach/lab/learning_curves.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <string>
#include <thread>

#include "notereach/engine/statistics.h"
#include "parallel.h"

namespace notereach::lab {
namespace {

void CheckRuns(const ExperimentOptions& o, const char* what) {
  if (o.runs < 1 || o.jobs < 1 || o.eval_draws < 1) {
    throw std::invalid_argument(
        std::string(what) +
        ": runs, jobs and eval_draws must be >= 1 (runs=" + std::to_string(o.runs) +
        ", jobs=" + std::to_string(o.jobs) + ", eval_draws=" + std::to_string(o.eval_draws) + ")");
  }
}

double MeanOf(const std::vector<GoalSnapshot>& goals, double GoalSnapshot::*field) {
  if (goals.empty()) return 0;
  double s = 0;
  for (const GoalSnapshot& g : goals) s += g.*field;
  return s / static_cast<double>(goals.size());
}

// NaN where Pearson's r is undefined (a constant series), instead of throwing mid-report.
double CorrelationOrNaN(std::span<const double> a, std::span<const double> b) {
  if (a.size() < 2) return std::numeric_limits<double>::quiet_NaN();
  const auto constant = [](std::span<const double> v) {
    return std::all_of(v.begin(), v.end(), [&](double x) { return x == v.front(); });
  };
  if (constant(a) || constant(b)) return std::numeric_limits<double>::quiet_NaN();
  return engine::PearsonCorrelation(a, b);
}

SnapshotRun OneSnapshotRun(const ExperimentOptions& o, const std::vector<int>& stages, int draws,
                           int run) {
  RunSetup setup = SetUpRun(o, run, o.instrument.strategy);
  SimWorld& world = *setup.world;
  InstrumentLearner& learner = *setup.learner;
  const std::vector<sim::Sound>& sequence = setup.sequence;
  const std::vector<Eigen::VectorXd>& goals = learner.goals();
  SnapshotRun out;
  out.run = run;
  out.seed = setup.seed;
  // Separate streams: what is drawn for the figure never changes the precision estimates.
  std::mt19937_64 eval(setup.seed * 7919 + 17), scatter(setup.seed * 104729 + 3);
  std::size_t next_stage = 0;
  Explore(world, learner, stages.back(), [&](const ExplorationStep& step) {
    if (step.sample != stages[next_stage]) return true;
    Snapshot snap;
    snap.samples = step.sample;
    snap.num_components = learner.model().num_components();
    for (std::size_t g = 0; g < goals.size(); ++g) {
      GoalSnapshot gs;
      gs.goal = sequence[g];
      const int gi = static_cast<int>(g);
      gs.positions = learner.SampleGoal(gi, draws, scatter);
      gs.estimated_precision = learner.EstimatedPrecision(gi, o.eval_draws, eval);
      gs.real_precision =
          RealPrecision(learner, gi, sequence[g], world.oracle(), o.eval_draws, eval);
      snap.goals.push_back(std::move(gs));
    }
    out.stages.push_back(std::move(snap));
    ++next_stage;
    return next_stage < stages.size();
  });
  if (out.stages.size() != stages.size()) {
    throw std::runtime_error("snapshots: exploration stopped after " +
                             std::to_string(out.stages.size()) + " of " +
                             std::to_string(stages.size()) + " stages");
  }
  return out;
}

}  // namespace

double Snapshot::mean_estimated() const {
  return MeanOf(goals, &GoalSnapshot::estimated_precision);
}
double Snapshot::mean_real() const { return MeanOf(goals, &GoalSnapshot::real_precision); }

std::vector<SnapshotRun> RunSnapshots(const ExperimentOptions& options, std::vector<int> stages,
                                      int draws_per_goal, const ProgressFn& progress) {
  CheckRuns(options, "snapshots");
  if (stages.empty()) throw std::invalid_argument("snapshots: no stages");
  std::sort(stages.begin(), stages.end());
  stages.erase(std::unique(stages.begin(), stages.end()), stages.end());
  if (stages.front() < 1)
    throw std::invalid_argument("snapshots: stages must be >= 1, got " +
                                std::to_string(stages.front()));
  if (draws_per_goal < 0)
    throw std::invalid_argument("snapshots: draws_per_goal must be >= 0, got " +
                                std::to_string(draws_per_goal));
  const std::vector<int> selected = SelectedRuns(options);
  std::vector<SnapshotRun> runs(selected.size());
  ParallelFor(static_cast<int>(selected.size()), options.jobs, progress, [&](int i) {
    runs[static_cast<std::size_t>(i)] =
        OneSnapshotRun(options, stages, draws_per_goal, selected[static_cast<std::size_t>(i)]);
  });
  return runs;
}

void Validate(const ProgressOptions& o) {
  if (o.window < 2)
    throw std::invalid_argument("ProgressOptions: window must be >= 2, got " +
                                std::to_string(o.window));
  engine::Validate(o.plateau);
}

ProgressReport MakeProgressReport(const PrecisionRun& run, const ProgressOptions& options) {
  Validate(options);
  if (run.estimated_precision.size() != run.real_precision.size()) {
    throw std::invalid_argument("MakeProgressReport: " + std::to_string(run.real_precision.size()) +
                                " real and " + std::to_string(run.estimated_precision.size()) +
                                " estimated precision values");
  }
  ProgressReport r;
  r.run = run.run;
  r.seed = run.seed;
  r.samples_to_target = run.samples_to_target;
  r.real_precision = run.real_precision;
  r.estimated_precision = run.estimated_precision;
  r.diagnosis = run.diagnosis;
  r.real_by_goal = run.real_by_goal;
  r.estimated_by_goal = run.estimated_by_goal;
  r.real_derivative = engine::Derivative(r.real_precision, options.window);
  r.estimated_derivative = engine::Derivative(r.estimated_precision, options.window);
  const auto tail = [](const std::vector<double>& v) {
    return v.size() < 2 ? std::span<const double>() : std::span<const double>(v).subspan(1);
  };
  r.derivative_correlation =
      r.real_derivative.size() < 3
          ? std::numeric_limits<double>::quiet_NaN()
          : CorrelationOrNaN(tail(r.real_derivative), tail(r.estimated_derivative));
  r.precision_correlation = CorrelationOrNaN(r.real_precision, r.estimated_precision);
  r.estimated_plateau = engine::DetectPlateau(r.estimated_precision, options.plateau);
  r.real_plateau = engine::DetectPlateau(r.real_precision, options.plateau);
  return r;
}

std::vector<ProgressReport> RunProgressReports(const ExperimentOptions& options,
                                               const ProgressOptions& progress_options,
                                               const ProgressFn& progress) {
  CheckRuns(options, "progress");
  if (options.samples < 1) throw std::invalid_argument("progress: samples must be >= 1");
  Validate(progress_options);
  const std::vector<int> selected = SelectedRuns(options);
  std::vector<ProgressReport> reports(selected.size());
  ParallelFor(static_cast<int>(selected.size()), options.jobs, progress, [&](int i) {
    reports[static_cast<std::size_t>(i)] =
        MakeProgressReport(RunProgress(options, selected[static_cast<std::size_t>(i)]), progress_options);
  });
  return reports;
}

}  // namespace notereach::lab
