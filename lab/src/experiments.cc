#include "notereach/lab/experiments.h"

#include "notereach/lab/teaching_run.h"
#include "parallel.h"

#include <atomic>
#include <limits>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace notereach::lab {
namespace {

// BoF models are a function of (layout, timbre, world seed, BoF and perception options), and all but
// the seed are the experiment's: share them between strategies.
class BofCache {
 public:
  std::shared_ptr<const BagOfFeatures> Get(const WorldOptions& w) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& slot = cache_[w.seed];
    if (!slot) slot = LearnWorldBof(w);
    return slot;
  }

 private:
  std::mutex mutex_;
  std::map<std::uint64_t, std::shared_ptr<const BagOfFeatures>> cache_;
};

// The key a sample came from: among the keys producing what sounded, the one nearest the touch
// (the touch is reported with 1 mm noise, so it may lie just over a boundary).
int TrueKey(const sim::Oracle& oracle, const Eigen::Vector2d& x, const sim::Sound& truth) {
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (int k : oracle.KeysFor(truth)) {
    const double d = (oracle.layout().keys[static_cast<std::size_t>(k)].center_K() - x).squaredNorm();
    if (d < best_d) best_d = d, best = k;
  }
  return best;
}

PrecisionRun OneRun(const ExperimentOptions& o, engine::Strategy strategy, int run, bool estimate, BofCache* cache) {
  TeachingRunOptions t;
  t.world = RunWorld(o, run);
  t.instrument = o.instrument;
  t.instrument.strategy = strategy;
  t.real_draws = o.eval_draws;
  t.estimated_draws = estimate ? o.eval_draws : 0;
  TeachingRun teaching(t, cache ? TeachingRun::BofSource([cache](const WorldOptions& w) { return cache->Get(w); })
                                : TeachingRun::BofSource{});
  teaching.Demonstrate(sim::ParseSequence(o.goals));
  PrecisionRun out;
  out.strategy = engine::ToString(strategy);
  out.run = run;
  out.seed = t.world.seed;
  std::mt19937_64 diagnosis_rng(t.world.seed * 104729 + 3);
  std::vector<Eigen::VectorXd> seen;
  std::vector<int> seen_keys;
  int decisions = 0;
  const auto on_sample = [&](const ExploredSample& s) {
    const ExplorationStep& step = s.step;
    if (o.diagnose) {
      Eigen::VectorXd z(2 + step.sound.size());
      z << step.x_K, step.sound;
      seen.push_back(std::move(z));
      seen_keys.push_back(TrueKey(teaching.world().oracle(), step.x_K, step.truth));
      out.diagnosis.push_back(DiagnoseModel(teaching.instrument(), seen, seen_keys, 200, diagnosis_rng));
    }
    out.real_by_goal.push_back(s.real);
    out.real_precision.push_back(s.real_mean);
    if (estimate) {
      out.estimated_by_goal.push_back(s.estimated);
      out.estimated_precision.push_back(s.estimated_mean);
    }
    if (out.samples_to_target < 0 && s.real_mean >= o.target_precision) out.samples_to_target = step.sample;
    // The first sample's decision was made before anything was heard; with reach_ahead a note
    // during which a reach was on its way made none (an empty selection).
    if (step.sample > 1 && step.selection.position.size() > 0) {
      ++decisions;
      out.mean_candidates_scored += step.selection.candidates_scored;
      out.mean_think_s += o.instrument.candidates > 0 && !o.instrument.auto_budget ? o.instrument.think_s
                                                                                     : step.selection.elapsed_s;
    }
    return true;
  };
  teaching.Explore(o.samples, ExploreSettings{strategy, o.instrument.candidates, o.instrument.think_s, o.instrument.auto_budget},
                   /*stop_on_plateau=*/false, on_sample);
  if (decisions > 0) {
    out.mean_candidates_scored /= decisions;
    out.mean_think_s /= decisions;
  }
  return out;
}

std::uint64_t SplitMix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

}  // namespace

ModelDiagnosis DiagnoseModel(const InstrumentLearner& learner, const std::vector<Eigen::VectorXd>& samples,
                             const std::vector<int>& sample_keys, int draws, std::mt19937_64& rng) {
  ModelDiagnosis d;
  const engine::IncrementalGmm& model = learner.model();
  d.components = model.num_components();
  if (model.empty()) return d;
  const engine::GaussianMixture mixture = model.Mixture();
  std::vector<std::map<int, double>> mass(static_cast<std::size_t>(d.components));
  double total = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const std::vector<double> r = engine::Responsibilities(mixture, samples[i]);
    for (std::size_t k = 0; k < r.size(); ++k) mass[k][sample_keys[i]] += r[k];
    total += 1;
  }
  double mixed_mass = 0;
  for (const auto& keys : mass) {
    double sum = 0;
    for (const auto& [key, m] : keys) sum += m;
    int big = 0;
    for (const auto& [key, m] : keys) big += sum > 0 && m >= kMixedKeyShare * sum;
    d.max_keys_per_component = std::max(d.max_keys_per_component, big);
    if (big >= 2) {
      ++d.mixed_components;
      mixed_mass += sum;
    }
  }
  d.mixed_share = total > 0 ? mixed_mass / total : 0;
  for (std::size_t g = 0; g < learner.goals().size(); ++g) {
    const std::vector<Eigen::Vector2d> xs = learner.SampleGoal(static_cast<int>(g), draws, rng);
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& x : xs) mean += x;
    mean /= static_cast<double>(xs.size());
    double trace = 0;
    for (const auto& x : xs) trace += (x - mean).squaredNorm();
    d.goal_spread_mm.push_back(1000.0 * std::sqrt(trace / static_cast<double>(xs.size())));
    int right = 0;
    for (const auto& x : xs) {
      const engine::GaussianMixture c =
          engine::Condition(mixture, {0, 1}, x, engine::WeightOptions{.mapping = engine::WeightMapping::kPosterior});
      const auto k = std::max_element(c.weights.begin(), c.weights.end()) - c.weights.begin();
      right += engine::SoundError(c.components[static_cast<std::size_t>(k)].mean, learner.goals()[g]) < learner.epsilon();
    }
    d.estimated_map.push_back(static_cast<double>(right) / static_cast<double>(xs.size()));
  }
  return d;
}

std::vector<int> SelectedRuns(const ExperimentOptions& o) {
  if (o.run_indices.empty()) {
    std::vector<int> all(static_cast<std::size_t>(std::max(o.runs, 0)));
    for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    return all;
  }
  for (std::size_t i = 0; i < o.run_indices.size(); ++i) {
    const int r = o.run_indices[i];
    if (r < 0 || r >= o.runs || (i > 0 && r <= o.run_indices[i - 1])) {
      throw std::invalid_argument("run_indices: " + std::to_string(r) + " at " + std::to_string(i) +
                                  " is outside [0, " + std::to_string(o.runs) + ") or not ascending");
    }
  }
  return o.run_indices;
}

std::uint64_t RunSeed(std::uint64_t seed, int run) {
  if (run < 0) throw std::invalid_argument("RunSeed: negative run");
  // Two rounds of a bijection: the first spreads the seed over 64 bits, the second mixes in the run.
  // Pairs collide only if SplitMix64(seed) ^ run == SplitMix64(seed') ^ run', which no two seeds
  // below 10^4 with runs below 10^4 do (tests/lab/exploration_test.cc checks a grid of them).
  return SplitMix64(SplitMix64(seed) ^ static_cast<std::uint64_t>(run));
}

WorldOptions RunWorld(const ExperimentOptions& o, int run) {
  WorldOptions w;
  w.layout = o.layout;
  w.timbre = o.timbre;
  w.seed = RunSeed(o.seed, run);
  w.command_margin_m = o.command_margin_m;
  w.perception = o.perception;
  w.bof = o.bof;
  return w;
}

RunSetup SetUpRun(const ExperimentOptions& o, int run, engine::Strategy strategy,
                  std::shared_ptr<const BagOfFeatures> bof) {
  RunSetup setup;
  const WorldOptions w = RunWorld(o, run);
  setup.seed = w.seed;
  setup.world = std::make_unique<SimWorld>(w, bof ? std::move(bof) : LearnWorldBof(w));
  setup.sequence = sim::ParseSequence(o.goals);
  const std::vector<HeardEvent> heard = setup.world->Listen(setup.sequence);
  if (heard.size() != setup.sequence.size()) {
    throw std::runtime_error("the demonstration was heard as " + std::to_string(heard.size()) + " events, not " +
                             std::to_string(setup.sequence.size()));
  }
  std::vector<Eigen::VectorXd> goals;
  for (const HeardEvent& h : heard) goals.push_back(h.sound);
  InstrumentOptions io = o.instrument;
  io.strategy = strategy;
  setup.learner = std::make_unique<InstrumentLearner>(std::move(goals), o.layout, io);
  return setup;
}

std::function<Eigen::Vector2d(std::mt19937_64&)> GoalRegionTargets(const InstrumentLearner& learner) {
  const int n = static_cast<int>(learner.goals().size());
  return [&learner, n](std::mt19937_64& g) {
    std::uniform_int_distribution<int> pick(0, n - 1);
    return learner.SampleGoal(pick(g), 1, g)[0];
  };
}

std::vector<PrecisionRun> RunStrategies(const ExperimentOptions& o, const std::vector<engine::Strategy>& strategies,
                                        const ProgressFn& progress) {
  if (o.runs < 1 || o.samples < 1 || o.jobs < 1 || strategies.empty()) {
    throw std::invalid_argument("strategies: runs, samples and jobs must be >= 1");
  }
  const std::vector<int> selected = SelectedRuns(o);
  const int total = static_cast<int>(selected.size() * strategies.size());
  std::vector<PrecisionRun> results(static_cast<std::size_t>(total));
  BofCache cache;
  // Run-major order so the BoF cache is shared early across strategies.
  ParallelFor(total, o.jobs, progress, [&](int i) {
    const int run = selected[static_cast<std::size_t>(i) / strategies.size()];
    const auto s = strategies[static_cast<std::size_t>(i) % strategies.size()];
    results[static_cast<std::size_t>(i)] = OneRun(o, s, run, false, &cache);
  });
  return results;
}

PrecisionRun RunProgress(const ExperimentOptions& o, int run) {
  return OneRun(o, o.instrument.strategy, run, true, nullptr);
}

}  // namespace notereach::lab
