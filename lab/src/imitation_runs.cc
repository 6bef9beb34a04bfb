#include "notereach/lab/imitation_runs.h"

#include <stdexcept>

#include "notereach/lab/teaching_run.h"
#include "parallel.h"

namespace notereach::lab {

namespace {

// The same steps as imitation.cc's OneImitationRun.
ImitationRun SelectedImitationRun(const ImitationExperimentOptions& o, int run) {
  const ExperimentOptions& c = o.common;
  TeachingRun teaching(TeachingOptions(o, run));
  teaching.Demonstrate(sim::ParseSequence(c.goals));
  teaching.Explore(c.samples, ExploreSettings{c.instrument.strategy, c.instrument.candidates, c.instrument.think_s,
                                                 c.instrument.auto_budget},
                   /*stop_on_plateau=*/false);
  teaching.Practise(o.body_reaches);
  ImitationRun out;
  out.run = run;
  out.seed = teaching.options().world.seed;
  out.practice_forecasts = teaching.forecasts();
  if (o.self_evaluation_draws > 0) out.self = teaching.Evaluate();
  out.without = teaching.Imitate(o.imitation.attempts, /*use_body_model=*/false, &out.sequences_without);
  out.with = teaching.Imitate(o.imitation.attempts, /*use_body_model=*/true, &out.sequences_with);
  return out;
}

}  // namespace

std::vector<ImitationRun> RunImitationRuns(const ImitationExperimentOptions& o, const ProgressFn& progress) {
  if (o.common.runs < 1 || o.imitation.attempts < 1) throw std::invalid_argument("imitation: need runs >= 1 and attempts >= 1");
  const std::vector<int> selected = SelectedRuns(o.common);
  std::vector<ImitationRun> runs(selected.size());
  ParallelFor(static_cast<int>(selected.size()), o.common.jobs, progress, [&](int i) {
    runs[static_cast<std::size_t>(i)] = SelectedImitationRun(o, selected[static_cast<std::size_t>(i)]);
  });
  return runs;
}

}  // namespace notereach::lab
