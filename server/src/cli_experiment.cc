// `notereach experiment NAME`: the paper's experiments, headless, seeded, with CSV, a JSON
// summary and an offline HTML report. Each experiment lives in experiment_NAME.cc.
#include "experiment_common.h"

namespace notereach::server::cli {

int RunExperiment(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  const std::string name = args.size() > 1 ? args[1] : "";
  if (name == "strategies") return ExperimentStrategies(args, io, err);
  if (name == "snapshots") return ExperimentSnapshots(args, io, err);
  if (name == "progress") return ExperimentProgress(args, io, err);
  if (name == "body") return ExperimentBody(args, io, err);
  if (name == "imitation") return ExperimentImitation(args, io, err);
  if (name == "calibration") return ExperimentCalibration(args, io, err);
  throw UsageError("experiment needs a name: strategies, snapshots, progress, body, imitation, calibration");
}

}  // namespace notereach::server::cli
