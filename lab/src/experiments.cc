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
  RunSetup setup = SetUpRun(o, run, strategy, cache ? cache->Get(WorldOptions{o.layout, o.timbre, o.seed + static_cast<std::uint64_t>(run)}) : nullptr);
  SimWorld& world = *setup.world;
  InstrumentLearner& learner = *setup.learner;
  const std::vector<sim::Sound>& sequence = setup.sequence;
  const std::vector<Eigen::VectorXd>& goals = learner.goals();
  PrecisionRun out;
  out.strategy = engine::ToString(strategy);
  out.run = run;
  out.seed = setup.seed;
  std::mt19937_64 eval(setup.seed * 7919 + 17);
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

RunSetup SetUpRun(const ExperimentOptions& o, int run, engine::Strategy strategy,
                  std::shared_ptr<const BagOfFeatures> bof) {
  RunSetup setup;
  WorldOptions w;
  w.layout = o.layout;
  w.timbre = o.timbre;
  w.seed = setup.seed = o.seed + static_cast<std::uint64_t>(run);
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
