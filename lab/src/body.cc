#include "notereach/lab/body.h"

#include <stdexcept>

#include "parallel.h"

namespace notereach::lab {

engine::BodySample ToBodySample(const Reach& r) {
  return engine::BodySample{r.start_K, r.goal_K, r.movement_time_s, r.result.p_KT, r.result.time_to_done_s};
}

engine::BodyModelOptions LabBodyModelOptions() {
  engine::BodyModelOptions o;
  o.inputs = engine::BodyInputs::kApproach;
  o.gmm.initial_scale.segment<2>(engine::BodyModel::kStart).setConstant(kLabApproachScale);
  o.gmm.initial_scale.segment<2>(engine::BodyModel::kGoal).setConstant(kLabGoalScaleM);
  return o;
}

void LearnBody(SimWorld& world, engine::BodyModel& body, int reaches, double min_time_s, double max_time_s,
               const std::function<Eigen::Vector2d(std::mt19937_64&)>& target, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> t(min_time_s, max_time_s);
  for (int i = 0; i < reaches; ++i) {
    const Eigen::Vector2d goal = world.oracle().Clamp(target(rng));
    body.Add(ToBodySample(world.ReachTo(goal, t(rng))));
  }
}

namespace {

BodyRun OneBodyRun(const BodyExperimentOptions& o, int run) {
  const ExperimentOptions& c = o.common;
  RunSetup setup = SetUpRun(c, run, c.instrument.strategy);
  SimWorld& world = *setup.world;
  InstrumentLearner& learner = *setup.learner;
  Explore(world, learner, c.samples, {});
  std::mt19937_64 rng(setup.seed * 31 + 7);
  const auto target = GoalRegionTargets(learner);
  engine::BodyModel body(o.body);
  BodyRun out;
  out.run = run;
  out.seed = setup.seed;
  {
    std::uniform_real_distribution<double> t(o.min_time_s, o.max_time_s), unit(-1.0, 1.0);
    for (int i = 0; i < o.body_reaches; ++i) {
      Eigen::Vector2d offset;
      do offset = Eigen::Vector2d(unit(rng), unit(rng));
      while (offset.squaredNorm() > 1);
      const Eigen::Vector2d goal = world.oracle().Clamp(target(rng) + o.perturbation_m * offset);
      out.training.push_back(ToBodySample(world.ReachTo(goal, t(rng))));
      body.Add(out.training.back());
    }
  }

  std::uniform_real_distribution<double> t(o.min_time_s, o.max_time_s);
  const double comfortable = world.controller_options().comfortable_movement_time_s;
  for (int i = 0; i < o.test_reaches; ++i) {
    const Eigen::Vector2d start = target(rng), goal = target(rng);
    const double time_s = t(rng);
    // Without the body model.
    world.ReachTo(start, comfortable);
    BodyTest d;
    d.start_plain = world.touch_K();
    d.goal = goal;
    d.movement_time_s = time_s;
    d.predicted_error = body.ExpectedPositionError(d.start_plain, goal, time_s);
    const Reach plain = world.ReachTo(goal, time_s);
    d.error_plain = plain.result.p_KT - goal;
    out.error_without_mm.push_back(1e3 * (plain.result.p_KT - goal).norm());
    out.time_error_without_s.push_back(plain.result.time_error_s());
    // With it: the command that the model expects to land on the goal.
    const Reach back = world.ReachTo(start, comfortable);
    const Eigen::Vector2d command = body.CorrectedGoal(back.result.p_KT, goal, time_s);
    const Reach corrected = world.ReachTo(command, time_s);
    d.start_corrected = back.result.p_KT;
    d.command = command;
    d.error_corrected = corrected.result.p_KT - goal;
    out.tests.push_back(d);
    out.error_with_mm.push_back(1e3 * (corrected.result.p_KT - goal).norm());
    out.time_error_with_s.push_back(corrected.result.time_error_s());
  }
  return out;
}

}  // namespace

std::vector<BodyRun> RunBodyExperiment(const BodyExperimentOptions& o, const ProgressFn& progress) {
  if (o.common.runs < 1 || o.body_reaches < 0 || o.test_reaches < 1 || !(o.min_time_s > 0) ||
      !(o.max_time_s >= o.min_time_s) || !(o.perturbation_m >= 0 && o.perturbation_m <= 0.1)) {
    throw std::invalid_argument("body: need runs >= 1, test reaches >= 1, 0 < min time <= max time and a perturbation in [0, 0.1] m");
  }
  std::vector<BodyRun> runs(static_cast<std::size_t>(o.common.runs));
  ParallelFor(o.common.runs, o.common.jobs, progress, [&](int i) { runs[static_cast<std::size_t>(i)] = OneBodyRun(o, i); });
  return runs;
}

}  // namespace notereach::lab
