// Diagnosis driver of issue 12's seventh round (oracle-side, for diagnosis only; not built by
// CMake): on the same draws of p(X|S=g), the estimated precision by the model (the expected
// estimate, the default; eq. 4's predicted sound) and by the robot's own plucks (the share of
// draws whose nearest pluck, or k nearest, was heard within ε of g), against the real precision.
// Build like exploration-aims.cc (see its header), then:
//   estimate-nearest SEED RUNS SAMPLES "GOALS" [multimodal]   (stages 100 and SAMPLES)
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <random>
#include "notereach/engine/active_learning.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/teaching_run.h"
#include "diag_args.h"
using namespace notereach;

namespace {
constexpr int kEstimators = 5;
const char* kNames[kEstimators] = {"expected", "predicted", "nearest-1", "nearest-3", "nearest-5"};
}  // namespace

int main(int argc, char** argv) {
  const diag::Args args = diag::ParseArgs(argc, argv);
  const lab::ExperimentOptions& o = args.experiment;
  const auto notes = sim::ParseSequence(o.goals);
  const int G = static_cast<int>(notes.size());
  const std::vector<int> stages = {100, args.samples};
  // sums[stage][estimator]: |est − real| and est − real over goal-runs
  std::vector<std::array<double, kEstimators>> abs_sum(stages.size()), signed_sum(stages.size());
  for (auto& a : abs_sum) a.fill(0);
  for (auto& a : signed_sum) a.fill(0);
  int goal_runs = 0;
  for (int run = 0; run < args.runs; ++run) {
    const auto run_ptr = diag::DemonstratedRun(o, run, notes, 10, 10);
    lab::TeachingRun& teaching = *run_ptr;
    std::vector<Eigen::Vector2d> xs;
    std::vector<Eigen::VectorXd> heard;
    std::size_t next = 0;
    std::mt19937_64 rng(1000 + run);
    teaching.Explore(args.samples, lab::ExploreSettings{engine::Strategy::kPrior, 300, 0.05, false}, false,
                     [&](const lab::ExploredSample& s) {
      xs.push_back(s.step.x_K);
      heard.push_back(s.step.sound);
      if (next >= stages.size() || s.step.sample != stages[next]) return true;
      const lab::InstrumentLearner& L = teaching.instrument();
      std::printf("run %d at %d:", run, stages[next]);
      for (int g = 0; g < G; ++g) {
        const Eigen::VectorXd& goal = L.goals()[g];
        engine::EntropyScorer scorer(L.model(), engine::Indices{0, 1}, std::vector<Eigen::VectorXd>{goal}, L.options().weights, L.options().sound_prediction);
        const std::vector<Eigen::Vector2d> draws = L.SampleGoal(g, 1000, rng);
        std::array<double, kEstimators> est{};
        double real = 0;
        std::vector<std::pair<double, int>> by_distance(xs.size());
        for (const Eigen::Vector2d& x : draws) {
          real += teaching.world().oracle().Produces(x, notes[g]);
          est[0] += scorer.ProbabilityNear(x, goal, L.epsilon());
          est[1] += engine::SoundError(scorer.PredictSound(x), goal) < L.epsilon();
          for (std::size_t i = 0; i < xs.size(); ++i) by_distance[i] = {(xs[i] - x).squaredNorm(), static_cast<int>(i)};
          std::partial_sort(by_distance.begin(), by_distance.begin() + 5, by_distance.end());
          int near = 0;
          for (int k = 0; k < 5; ++k) {
            near += (heard[by_distance[k].second] - goal).norm() < L.epsilon();
            if (k == 0) est[2] += near;
            if (k == 2) est[3] += near / 3.0;
            if (k == 4) est[4] += near / 5.0;
          }
        }
        real /= draws.size();
        std::printf("  g%d real %.2f", g, real);
        for (int e = 0; e < kEstimators; ++e) {
          est[e] /= draws.size();
          abs_sum[next][e] += std::abs(est[e] - real);
          signed_sum[next][e] += est[e] - real;
          std::printf(" %+.2f", est[e] - real);
        }
      }
      std::printf("\n");
      std::fflush(stdout);
      ++next;
      return next < stages.size();
    });
    goal_runs += G;
  }
  for (std::size_t st = 0; st < stages.size(); ++st) {
    std::printf("at %d, |est - real| (signed) over %d goal-runs:", stages[st], goal_runs);
    for (int e = 0; e < kEstimators; ++e)
      std::printf("  %s %.3f (%+.3f)", kNames[e], abs_sum[st][e] / goal_runs, signed_sum[st][e] / goal_runs);
    std::printf("\n");
  }
}
