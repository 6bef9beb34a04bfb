#pragma once

#include <Eigen/Core>
#include <functional>
#include <random>
#include <vector>

#include "notereach/engine/body_model.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/world.h"

namespace notereach::lab {

/// One reach as the body model sees it (keyboard frame through the calibration, as the robot
/// knows it: the commanded goal, the touch reported before and after, the times).
engine::BodySample ToBodySample(const Reach& reach);

/// Body learning (paper §IV-B): `reaches` imitative reaches to targets drawn by `target`, with
/// movement times uniform in [min_time_s, max_time_s]; each reach is one sample of the body model.
void LearnBody(SimWorld& world, engine::BodyModel& body, int reaches, double min_time_s, double max_time_s,
               const std::function<Eigen::Vector2d(std::mt19937_64&)>& target, std::mt19937_64& rng);

/// Fig. 9 options: after `instrument samples` of exploration (targets come from p(X|S=g)),
/// `body_reaches` reaches teach the body model, then `test_reaches` test targets are each reached
/// twice from the same start: once commanded as is, once corrected by the body model.
/// The body model options of the lab: DefaultBodyGmmOptions() with positions resolved at 3 cm,
/// finer than the engine default, which the arm's periodic transmission error needs.
engine::BodyModelOptions LabBodyModelOptions();

struct BodyExperimentOptions {
  ExperimentOptions common;
  int body_reaches = 300;
  int test_reaches = 100;
  double min_time_s = 1.0;
  double max_time_s = 1.5;
  /// The body model's options (its GMM's initial scales set how finely the error field is
  /// resolved).
  engine::BodyModelOptions body = LabBodyModelOptions();
};

struct BodyRun {
  int run = 0;
  std::uint64_t seed = 0;
  std::vector<double> error_without_mm, error_with_mm;  ///< Per test target.
  std::vector<double> time_error_without_s, time_error_with_s;
};

std::vector<BodyRun> RunBodyExperiment(const BodyExperimentOptions& options, const ProgressFn& progress = {});

}  // namespace notereach::lab
