#pragma once
// What the diagnosis drivers share: the world arguments SEED RUNS N "GOALS" [multimodal], and a
// demonstrated teaching run.
#include <cstdlib>
#include <string>

#include <memory>

#include "notereach/lab/experiments.h"
#include "notereach/lab/teaching_run.h"

namespace notereach::diag {

struct Args {
  lab::ExperimentOptions experiment;
  int runs = 0;
  int samples = 0;  ///< N: the sample count the driver explores to
};

inline Args ParseArgs(int argc, char** argv) {
  Args a;
  a.experiment.seed = std::stoull(argv[1]);
  a.runs = std::atoi(argv[2]);
  a.samples = std::atoi(argv[3]);
  a.experiment.goals = argv[4];
  if (argc > 5 && std::string(argv[5]) == "multimodal") a.experiment.layout = sim::Multimodal();
  return a;
}

/// Run `run` of the experiment as a teaching run (per sample, `real_draws` and `estimated_draws`
/// draws for the real and the estimated precision) that has heard the demonstration of `notes`.
inline std::unique_ptr<lab::TeachingRun> DemonstratedRun(const lab::ExperimentOptions& o, int run,
                                                         const std::vector<sim::Sound>& notes,
                                                         int real_draws = 300, int estimated_draws = 300) {
  lab::TeachingRunOptions t;
  t.world = lab::RunWorld(o, run);
  t.instrument = o.instrument;
  t.real_draws = real_draws;
  t.estimated_draws = estimated_draws;
  auto teaching = std::make_unique<lab::TeachingRun>(t);
  teaching->Demonstrate(notes);
  return teaching;
}

}  // namespace notereach::diag
