#pragma once
// The world arguments the diagnosis drivers share: SEED RUNS N "GOALS" [multimodal].
#include <cstdlib>
#include <string>

#include "notereach/lab/experiments.h"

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

}  // namespace notereach::diag
