#include "notereach/server/bench.h"

#include <sched.h>

#include <chrono>
#include <ostream>
#include <thread>

#include "notereach/engine/active_learning.h"
#include "notereach/engine/reference.h"
#include "notereach/engine/synthetic.h"

namespace notereach::server {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

bool PinToOneCore() {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(0, &set);
  return sched_setaffinity(0, sizeof(set), &set) == 0;
}

engine::Vector UniformIn(const engine::Box& box, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  engine::Vector x(box.lower.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = box.lower[i] + u(rng) * (box.upper[i] - box.lower[i]);
  return x;
}

// Runs `step` until the budget is spent; returns how many steps fit.
template <typename F>
long CountWithin(double budget_ms, F&& step) {
  const auto end = Clock::now() + std::chrono::duration<double, std::milli>(budget_ms);
  long n = 0;
  do {
    step();
    ++n;
  } while (Clock::now() < end);
  return n;
}

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

json BenchCase(const BenchEngineOptions& o, int goals, std::ostream* progress) {
  std::mt19937_64 rng(o.seed);
  const engine::SyntheticInstrument s =
      engine::MakeSyntheticInstrument({.components = o.components, .dim_s = o.dim_s, .goals = goals}, rng);
  std::vector<engine::Vector> g = s.goals;

  const auto t0 = Clock::now();
  engine::EntropyScorer scorer(s.model, s.x_dims, g);
  const double build_ms = Ms(Clock::now() - t0);
  double checksum = 0;
  long exact = 0;
  const long fast = CountWithin(o.budget_ms, [&] {
    checksum += scorer.Score(UniformIn(s.workspace, rng));
    exact += scorer.last_exact_evaluations();
  });
  if (progress) *progress << "bench engine: |G|=" << goals << " cached: " << fast << " candidates\n";

  const engine::GaussianMixture mixture = s.model.Mixture();
  const long naive = CountWithin(o.budget_ms, [&] {
    const engine::Vector x = UniformIn(s.workspace, rng);
    engine::Vector z(s.model.dim());
    z << x, engine::reference::PredictSound(mixture, s.x_dims, x);
    checksum += engine::reference::EntropyAfterUpdate(s.model, s.x_dims, g, z);
  });
  if (progress) *progress << "bench engine: |G|=" << goals << " naive: " << naive << " candidates\n";

  engine::SelectionOptions sel{.strategy = engine::Strategy::kPrior};
  sel.deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double, std::milli>(o.budget_ms));
  const engine::Selection chosen = engine::SelectNextPosition(s.model, s.x_dims, g, s.workspace, sel, rng);

  const double us_fast = o.budget_ms * 1e3 / static_cast<double>(fast);
  const double us_naive = o.budget_ms * 1e3 / static_cast<double>(naive);
  return {{"goals", goals},
          {"cached", {{"candidates_in_budget", fast},
                      {"us_per_candidate", us_fast},
                      {"exact_distances_per_candidate", static_cast<double>(exact) / static_cast<double>(fast)},
                      {"scorer_build_ms", build_ms}}},
          {"naive", {{"candidates_in_budget", naive}, {"us_per_candidate", us_naive}}},
          {"speedup", us_naive / us_fast},
          {"select_next_position", {{"strategy", "prior"},
                                    {"candidates_scored", chosen.candidates_scored},
                                    {"elapsed_ms", chosen.elapsed_s * 1e3}}},
          {"checksum", checksum}};
}

}  // namespace

json BenchEngine(const BenchEngineOptions& o, std::ostream* progress) {
  const bool pinned = PinToOneCore();
  json out;
  out["benchmark"] = "engine";
  out["config"] = {{"budget_ms", o.budget_ms}, {"components", o.components}, {"dim_x", 2},
                   {"dim_s", o.dim_s}, {"dim", o.dim_s + 2}, {"seed", o.seed},
                   {"threads", 1}, {"pinned_to_cpu0", pinned},
                   {"hardware_threads", std::thread::hardware_concurrency()}};
  out["model"] = "synthetic instrument model (engine::MakeSyntheticInstrument): X-blocks overlap (σ 1–3 cm), S-blocks narrow";
  json cases = json::array();
  for (int goals : {4, 1}) cases.push_back(BenchCase(o, goals, progress));
  out["cases"] = std::move(cases);

  std::mt19937_64 rng(o.seed + 1);
  const engine::SyntheticInstrument s =
      engine::MakeSyntheticInstrument({.components = o.components, .dim_s = o.dim_s}, rng);
  const engine::GaussianMixture mixture = s.model.Mixture();
  std::vector<engine::Vector> points;
  for (int i = 0; i < 256; ++i) {
    engine::Vector z(mixture.dim());
    const engine::Vector x = UniformIn(s.workspace, rng);
    z << x, engine::SyntheticSound(s, x, rng);
    points.push_back(z);
  }
  double sink = 0;
  std::size_t i = 0;
  const auto t0 = Clock::now();
  const long evals = CountWithin(o.budget_ms, [&] { sink += engine::LogDensity(mixture, points[i++ % points.size()]); });
  const double ns = Ms(Clock::now() - t0) * 1e6 / static_cast<double>(evals);
  out["log_density"] = {{"ns_per_mixture_evaluation", ns},
                        {"ns_per_component", ns / o.components},
                        {"evaluations", evals},
                        {"checksum", sink}};
  return out;
}

}  // namespace notereach::server
