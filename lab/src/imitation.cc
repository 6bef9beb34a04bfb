#include "notereach/lab/imitation.h"

#include <algorithm>
#include <stdexcept>

#include "parallel.h"

namespace notereach::lab {
namespace {

const engine::Indices kXDims = {0, 1};

struct Plan {
  Eigen::Vector2d command;
  double movement_time_s = 0;
  double estimated = -1;
};

}  // namespace

std::vector<PairAttempt> Imitate(SimWorld& world, const InstrumentLearner& instrument, const engine::BodyModel& body,
                                 const std::vector<sim::Sound>& truth, const ImitationOptions& o, std::mt19937_64& rng) {
  const auto& goals = instrument.goals();
  const int n = static_cast<int>(goals.size());
  if (static_cast<int>(truth.size()) != n) throw std::invalid_argument("Imitate: one true sound per goal needed");
  if (instrument.model().empty()) throw std::invalid_argument("Imitate: the instrument model is empty");
  engine::EntropyScorer predictor(instrument.model(), kXDims, goals, instrument.options().weights);
  const double t_min = world.controller_options().min_movement_time_s;
  const double eps = instrument.epsilon();
  auto sounds_like = [&](const Eigen::Vector2d& x, int g) {
    return engine::SoundError(predictor.PredictSound(x), goals[static_cast<std::size_t>(g)]) < eps;
  };

  std::vector<PairAttempt> attempts;
  std::optional<PairAttempt> pending;  // an attempt whose outcome the next note tells
  // Start on the first goal.
  const auto first = engine::SampleFilteredPositions(instrument.model(), kXDims, goals[0], 1, eps, 200, rng,
                                                     instrument.options().weights);
  const Eigen::Vector2d first_K = first.positions.empty() ? instrument.SampleGoal(0, 1, rng)[0]
                                                         : Eigen::Vector2d(first.positions[0]);
  world.ReachTo(first_K, world.controller_options().comfortable_movement_time_s);
  const int max_events = 20 * o.attempts + 100;
  for (int event = 0; event < max_events && static_cast<int>(attempts.size()) < o.attempts; ++event) {
    const Beat beat = world.BeginEvent(/*hear=*/false);
    if (pending) {
      pending->success = !beat.event.silent() && beat.event.sound == truth[static_cast<std::size_t>(pending->to)];
      attempts.push_back(*pending);
      pending.reset();
    }
    if (world.arm_free_s() > beat.event.end_s) {  // still moving: nothing to decide this note
      world.WaitUntilEnd();
      continue;
    }
    // Where am I? ŝ at the hand, the nearest goal within ε (§IV-C), else back to the first goal.
    const Eigen::VectorXd s_hat = predictor.PredictSound(beat.touch_K);
    const std::optional<int> here = instrument.IdentifyGoal(s_hat);
    const int next = here ? (*here + 1) % n : 0;
    // The note's predicted length: the identified goal's IOI, else ŝ's.
    const double duration = here ? goals[static_cast<std::size_t>(*here)].tail(1)[0] : s_hat.tail(1)[0];
    world.Think(o.think_s);
    const double start_s = std::max(world.now_s(), world.arm_free_s());
    const double available = beat.event.start_s + std::max(duration, t_min) - start_s;
    const Eigen::Vector2d start_K = world.touch_K();

    const auto cands = engine::SampleFilteredPositions(instrument.model(), kXDims, goals[static_cast<std::size_t>(next)],
                                                       o.use_body_model ? o.candidates : 1, eps, 40 * o.candidates, rng,
                                                       instrument.options().weights);
    std::vector<Eigen::Vector2d> positions(cands.positions.begin(), cands.positions.end());
    if (positions.empty()) positions = instrument.SampleGoal(next, 1, rng);
    Plan plan{positions[0], t_min, -1};
    if (o.use_body_model) {
      plan.estimated = -1;
      for (const Eigen::Vector2d& x : positions) {
        for (double T : o.movement_times) {
          if (T > available && T != o.movement_times.front()) continue;
          // The correction moves the command so that the reach *ends* on the goal; a reach that
          // will probably not end before the next note is judged mid-flight, where shifting the
          // command only makes it lag further behind: then the goal itself is commanded.
          Eigen::Vector2d c = body.CorrectedGoal(start_K, x, T);
          if (body.ProbabilityOnTime(start_K, c, T, available - T) < 0.5) c = x;
          const double p = engine::ProbabilityOfSuccess(
              body, start_K, c, T, available, [&](const Eigen::Vector2d& e) { return sounds_like(e, next); },
              o.end_samples, rng);
          if (p > plan.estimated) plan = Plan{c, T, p};
        }
      }
    }
    const Reach r = world.ReachTo(plan.command, plan.movement_time_s);
    (void)r;
    const bool truly_here = here && !beat.event.silent() && beat.event.sound == truth[static_cast<std::size_t>(*here)];
    if (truly_here) pending = PairAttempt{*here, next, plan.estimated, false, plan.movement_time_s, available};
    world.WaitUntilEnd();
  }
  return attempts;
}

namespace {

ImitationRun OneImitationRun(const ImitationExperimentOptions& o, int run) {
  const ExperimentOptions& c = o.common;
  RunSetup setup = SetUpRun(c, run, c.instrument.strategy);
  SimWorld& world = *setup.world;
  InstrumentLearner& learner = *setup.learner;
  const std::vector<sim::Sound>& sequence = setup.sequence;
  Explore(world, learner, c.samples, {});
  std::mt19937_64 rng(setup.seed * 131 + 3);
  const auto target = GoalRegionTargets(learner);
  engine::BodyModel body(o.body);
  LearnBody(world, body, o.body_reaches, 0.4, 1.5, target, rng);
  ImitationRun out{run, setup.seed, {}, {}};
  ImitationOptions without = o.imitation;
  without.use_body_model = false;
  out.without = Imitate(world, learner, body, sequence, without, rng);
  ImitationOptions with = o.imitation;
  with.use_body_model = true;
  out.with = Imitate(world, learner, body, sequence, with, rng);
  return out;
}

}  // namespace

std::vector<ImitationRun> RunImitationExperiment(const ImitationExperimentOptions& o, const ProgressFn& progress) {
  if (o.common.runs < 1 || o.imitation.attempts < 1) throw std::invalid_argument("imitation: need runs >= 1 and attempts >= 1");
  std::vector<ImitationRun> runs(static_cast<std::size_t>(o.common.runs));
  ParallelFor(o.common.runs, o.common.jobs, progress, [&](int i) { runs[static_cast<std::size_t>(i)] = OneImitationRun(o, i); });
  return runs;
}

}  // namespace notereach::lab
