#include "notereach/lab/body.h"

#include <cmath>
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
  o.deadline_residual_time_scale_s = kLabResidualTimeScaleS;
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

bool TouchAtEdge(const sim::Layout& layout, const Eigen::Vector2d& touch_K, double edge_m) {
  return touch_K.x() <= edge_m || touch_K.y() <= edge_m || touch_K.x() >= layout.width_m - edge_m ||
         touch_K.y() >= layout.height_m - edge_m;
}

void PractiseBody(SimWorld& world, engine::BodyModel& body, int reaches, const BodyPracticeOptions& o,
                  const std::function<Eigen::Vector2d(std::mt19937_64&)>& target, std::mt19937_64& rng,
                  std::vector<engine::BodySample>* training, std::vector<bool>* learnt) {
  std::uniform_real_distribution<double> t(o.min_time_s, o.max_time_s), unit(-1.0, 1.0);
  for (int i = 0; i < reaches; ++i) {
    Eigen::Vector2d offset;
    do offset = Eigen::Vector2d(unit(rng), unit(rng));
    while (offset.squaredNorm() > 1);
    const Eigen::Vector2d goal = world.oracle().Clamp(target(rng));
    const double time_s = t(rng);
    const Eigen::Vector2d aim = o.corrected ? body.CorrectedGoal(world.touch_K(), goal, time_s) : goal;
    // ReachTo clamps the command into the keyboard grown by the world's command margin.
    const engine::BodySample sample = ToBodySample(world.ReachTo(aim + o.perturbation_m * offset, time_s));
    const bool learn = !(o.edge_touch_m >= 0 && TouchAtEdge(world.options().layout, sample.reached, o.edge_touch_m));
    if (learn) body.Add(sample);
    if (training) training->push_back(sample);
    if (learnt) learnt->push_back(learn);
  }
}

namespace {

BodyRun OneBodyRun(const BodyExperimentOptions& o, int run) {
  ExperimentOptions c = o.common;
  c.command_margin_m = o.command_margin_m;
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
  PractiseBody(world, body, o.body_reaches,
               BodyPracticeOptions{.min_time_s = o.min_time_s, .max_time_s = o.max_time_s, .perturbation_m = o.perturbation_m,
                                   .corrected = o.practise_corrected, .edge_touch_m = o.edge_touch_m},
               target, rng, &out.training, &out.learnt);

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
      !(o.max_time_s >= o.min_time_s) || !(o.perturbation_m >= 0 && o.perturbation_m <= 0.1) ||
      !(o.command_margin_m >= 0 && o.command_margin_m <= 0.06) || std::isnan(o.edge_touch_m)) {
    throw std::invalid_argument("body: need runs >= 1, test reaches >= 1, 0 < min time <= max time, a perturbation in [0, 0.1] m, "
                                "a command margin in [0, 0.06] m and an edge distance that is a number");
  }
  const std::vector<int> selected = SelectedRuns(o.common);
  std::vector<BodyRun> runs(selected.size());
  ParallelFor(static_cast<int>(selected.size()), o.common.jobs, progress,
              [&](int i) { runs[static_cast<std::size_t>(i)] = OneBodyRun(o, selected[static_cast<std::size_t>(i)]); });
  return runs;
}

}  // namespace notereach::lab
