#include "notereach/lab/experiments.h"

#include "parallel.h"

#include <atomic>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace notereach::lab {
namespace {

// BoF models are a function of (layout, timbre, world seed): share them between strategies.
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

PrecisionRun OneRun(const ExperimentOptions& o, engine::Strategy strategy, int run, bool estimate, BofCache* cache) {
  WorldOptions w;
  w.layout = o.layout;
  w.timbre = o.timbre;
  w.seed = o.seed + static_cast<std::uint64_t>(run);
  SimWorld world(w, cache ? cache->Get(w) : LearnWorldBof(w));
  const std::vector<sim::Sound> sequence = sim::ParseSequence(o.goals);
  const std::vector<HeardEvent> heard = world.Listen(sequence);
  if (heard.size() != sequence.size()) {
    throw std::runtime_error("the demonstration was heard as " + std::to_string(heard.size()) + " events, not " +
                             std::to_string(sequence.size()));
  }
  std::vector<Eigen::VectorXd> goals;
  for (const HeardEvent& h : heard) goals.push_back(h.sound);
  InstrumentOptions io = o.instrument;
  io.strategy = strategy;
  InstrumentLearner learner(goals, o.layout, io);
  PrecisionRun out;
  out.strategy = engine::ToString(strategy);
  out.run = run;
  out.seed = w.seed;
  std::mt19937_64 eval(w.seed * 7919 + 17);
  Explore(world, learner, o.samples, [&](const ExplorationStep& step) {
    double real = 0, est = 0;
    for (std::size_t g = 0; g < goals.size(); ++g) {
      real += RealPrecision(learner, static_cast<int>(g), sequence[g], world.oracle(), o.eval_draws, eval);
      if (estimate) est += learner.EstimatedPrecision(static_cast<int>(g), o.eval_draws, eval);
    }
    real /= static_cast<double>(goals.size());
    out.real_precision.push_back(real);
    if (estimate) out.estimated_precision.push_back(est / static_cast<double>(goals.size()));
    if (out.samples_to_target < 0 && real >= o.target_precision) out.samples_to_target = step.sample;
    return true;
  });
  return out;
}

}  // namespace

std::vector<PrecisionRun> RunStrategies(const ExperimentOptions& o, const std::vector<engine::Strategy>& strategies,
                                        const ProgressFn& progress) {
  if (o.runs < 1 || o.samples < 1 || o.jobs < 1 || strategies.empty()) {
    throw std::invalid_argument("strategies: runs, samples and jobs must be >= 1");
  }
  const int total = o.runs * static_cast<int>(strategies.size());
  std::vector<PrecisionRun> results(static_cast<std::size_t>(total));
  BofCache cache;
  // Run-major order so the BoF cache is shared early across strategies.
  ParallelFor(total, o.jobs, progress, [&](int i) {
    const int run = i / static_cast<int>(strategies.size());
    const auto s = strategies[static_cast<std::size_t>(i) % strategies.size()];
    results[static_cast<std::size_t>(i)] = OneRun(o, s, run, false, &cache);
  });
  return results;
}

PrecisionRun RunProgress(const ExperimentOptions& o, int run) {
  return OneRun(o, o.instrument.strategy, run, true, nullptr);
}

}  // namespace notereach::lab
