// `notereach experiment NAME`: the paper's experiments, headless, seeded, with CSV, a JSON
// summary and an offline HTML report. Each experiment lives in experiment_NAME.cc.
#include "experiment_common.h"

namespace notereach::server::cli {

int RunExperimentPlanned(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan) {
  const std::string name = args.size() > 1 ? args[1] : "";
  if (name == "strategies") return ExperimentStrategies(args, io, err, plan);
  if (name == "snapshots") return ExperimentSnapshots(args, io, err, plan);
  if (name == "progress") return ExperimentProgress(args, io, err, plan);
  if (name == "body") return ExperimentBody(args, io, err, plan);
  if (name == "imitation") return ExperimentImitation(args, io, err, plan);
  if (name == "calibration") return ExperimentCalibration(args, io, err, plan);
  if (name == "merge" && plan == nullptr) return ExperimentMerge(args, io, err);
  throw UsageError("experiment needs a name: strategies, snapshots, progress, body, imitation, calibration, or merge");
}

int RunExperiment(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  return RunExperimentPlanned(args, io, err, nullptr);
}

}  // namespace notereach::server::cli
