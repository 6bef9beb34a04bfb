// Google Benchmark counterparts of `notereach bench engine`: per-candidate cost of the cached
// simulated update against the naive baseline, in one run, plus a mixture log-density.
#include <benchmark/benchmark.h>

#include "notereach/engine/active_learning.h"
#include "notereach/engine/reference.h"
#include "notereach/engine/synthetic.h"

namespace notereach::engine {
namespace {

Vector UniformIn(const Box& box, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Vector x(box.lower.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = box.lower[i] + u(rng) * (box.upper[i] - box.lower[i]);
  return x;
}

void BM_ScoreCached(benchmark::State& state) {
  std::mt19937_64 rng(1);
  const auto s = MakeSyntheticInstrument({.components = static_cast<int>(state.range(0)),
                                          .goals = static_cast<int>(state.range(1))}, rng);
  EntropyScorer scorer(s.model, s.x_dims, s.goals);
  for (auto _ : state) benchmark::DoNotOptimize(scorer.Score(UniformIn(s.workspace, rng)));
}
BENCHMARK(BM_ScoreCached)->Args({50, 4})->Args({50, 1})->Args({20, 4});

// The instrument's default scorer: goal search with radius ε (half the nearest two keys' distance
// here), p(X|S=g) over the components within it (arg 1) or over every component (arg 0).
void BM_ScoreGoalSearch(benchmark::State& state) {
  std::mt19937_64 rng(1);
  const auto s = MakeSyntheticInstrument({.components = 50, .goals = 4}, rng);
  const GoalSearch search{.radius = 0.5 * NearestPrototypeDistance(s), .concentration = 1, .near_only = state.range(0) != 0};
  EntropyScorer scorer(s.model, s.x_dims, s.goals, {}, SoundPrediction::kMostResponsible, search, &s.workspace);
  for (auto _ : state) benchmark::DoNotOptimize(scorer.Score(UniformIn(s.workspace, rng)));
}
BENCHMARK(BM_ScoreGoalSearch)->Arg(0)->Arg(1);

void BM_ScoreNaive(benchmark::State& state) {
  std::mt19937_64 rng(1);
  const auto s = MakeSyntheticInstrument({.components = static_cast<int>(state.range(0)),
                                          .goals = static_cast<int>(state.range(1))}, rng);
  const GaussianMixture mix = s.model.Mixture();
  for (auto _ : state) {
    const Vector x = UniformIn(s.workspace, rng);
    Vector z(s.model.dim());
    z << x, reference::PredictSound(mix, s.x_dims, x);
    benchmark::DoNotOptimize(reference::EntropyAfterUpdate(s.model, s.x_dims, s.goals, z));
  }
}
BENCHMARK(BM_ScoreNaive)->Args({50, 4})->Args({50, 1})->Unit(benchmark::kMicrosecond);

void BM_MixtureLogDensity(benchmark::State& state) {
  std::mt19937_64 rng(2);
  const auto s = MakeSyntheticInstrument({}, rng);
  const GaussianMixture mix = s.model.Mixture();
  const Vector x = UniformIn(s.workspace, rng);
  Vector z(mix.dim());
  z << x, SyntheticSound(s, x, rng);
  for (auto _ : state) benchmark::DoNotOptimize(LogDensity(mix, z));
}
BENCHMARK(BM_MixtureLogDensity);

void BM_IncrementalUpdate(benchmark::State& state) {
  std::mt19937_64 rng(3);
  auto s = MakeSyntheticInstrument({}, rng);
  for (auto _ : state) {
    const Vector x = UniformIn(s.workspace, rng);
    Vector z(s.model.dim());
    z << x, SyntheticSound(s, x, rng);
    s.model.Update(z);
  }
}
BENCHMARK(BM_IncrementalUpdate);

}  // namespace
}  // namespace notereach::engine
