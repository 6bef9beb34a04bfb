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
/// The lab's rest-model scales (chosen on the development seeds 11, 12, 13; issue 12 item 5):
/// goals resolved at kLabGoalScaleM (finer than the engine's 4 cm, which the arm's periodic
/// transmission error needs), approaches (BodyInputs::kApproach, dimensionless) at
/// kLabApproachScale. kLabStartScaleM is the scale of Xⁱ and Xᵍ with the paper's inputs (the lab's
/// options before the approach; `experiment body --inputs start`).
inline constexpr double kLabGoalScaleM = 0.02;
inline constexpr double kLabApproachScale = 1.0;
inline constexpr double kLabStartScaleM = 0.03;
/// The residual kernel's bandwidth over T and τ (s; engine::BodyModelOptions::
/// deadline_residual_time_scale_s). Adopted in issue 13's twelfth round by a rule fixed before
/// its runs, on 18 seen worlds: summed pooled ECE 0.395 → 0.335, worlds meeting every bar 5 → 7
/// (0.05 was screened too; README "Calibration on worlds nobody tuned for").
inline constexpr double kLabResidualTimeScaleS = 0.1;
/// The body model options of the lab: DefaultBodyGmmOptions() with the rest model's inputs
/// [approach, xᵍ, T] (BodyInputs::kApproach) at the scales above; the deadline model as the
/// engine's (announced successes on the residual draws, deadline_residual_prior_count 2: issue
/// 13's fourth round tried the GMM's own draws, prior count 0, and on the dev worlds' very same
/// attempts it did no better, README "Calibration on worlds nobody tuned for"), its residual
/// kernel over time at kLabResidualTimeScaleS.
engine::BodyModelOptions LabBodyModelOptions();

/// How far outside the keyboard the lab commands reaches in body learning and corrections
/// (WorldOptions::command_margin_m): where the arm stops short of the bottom edge by 1–2 cm, the
/// correction must aim past it (on the dev seeds 11, 12, 13 the corrections asked for up to 25 mm
/// beyond; the engine caps a correction at 5 cm). Half the table's 6 cm surface margin, so that the
/// command stays on the surface whatever the calibration error.
inline constexpr double kLabCommandMarginM = 0.03;
/// A touch this close to the keyboard's edge may be censored: the object cannot leave the
/// keyboard, so a fingertip that ends beyond the edge reads as the edge (plus ≈1 mm of noise,
/// clamped). Such a reach gives only a bound on its error, not the error: body learning does not
/// learn from it. 2 mm = 2 σ of the touch noise.
inline constexpr double kLabEdgeTouchM = 0.002;

/// True if the touch lies within edge_m of the keyboard's edge (TouchAtEdge(...) → maybe censored).
bool TouchAtEdge(const sim::Layout& layout, const Eigen::Vector2d& touch_K, double edge_m);

/// Body learning of the lab, one reach at a time (what `experiment body` practises).
struct BodyPracticeOptions {
  double min_time_s = 1.0;
  double max_time_s = 1.5;
  /// The command is the aim plus an offset uniform in a disc of this radius (m).
  double perturbation_m = 0.015;
  /// The aim is the body model's correction for the target (CorrectedGoal from where the arm
  /// rests), so the model practises the commands it will give, beyond the edge too; false: the
  /// target itself.
  bool corrected = true;
  /// Reaches whose touch is within this of the edge are not learnt from (TouchAtEdge); < 0: all are.
  double edge_touch_m = kLabEdgeTouchM;
};

/// `reaches` practice reaches to targets drawn by `target` (each clamped onto the keyboard), the
/// commands clamped as the world allows (WorldOptions::command_margin_m). Every reach is appended
/// to `training` (if given) and whether it was learnt from to `learnt` (if given).
void PractiseBody(SimWorld& world, engine::BodyModel& body, int reaches, const BodyPracticeOptions& options,
                  const std::function<Eigen::Vector2d(std::mt19937_64&)>& target, std::mt19937_64& rng,
                  std::vector<engine::BodySample>* training = nullptr, std::vector<bool>* learnt = nullptr);

struct BodyExperimentOptions {
  ExperimentOptions common;
  /// Practice reaches before the tests. 900, from the dev seeds' learning curve (issue 12, eighth
  /// round): share of corrected reaches within 5 mm, mean of seeds 11/12/13, 0.872 / 0.912 / 0.935 /
  /// 0.946 / 0.967 / 0.962 at 150 / 300 / 450 / 600 / 900 / 1200 reaches; 900 is the smallest
  /// count after which more reaches add under a point. At 300 the error field of a badly calibrated
  /// arm was not resolved yet (dev seed 12: 88.6 %). The paper gives no count.
  int body_reaches = 900;
  int test_reaches = 100;
  double min_time_s = 1.0;
  double max_time_s = 1.5;
  /// Each body-learning reach is commanded to its aim (the model's correction for its target,
  /// or the target itself: practise_corrected) plus an offset uniform in a disc of this radius
  /// (m), so that the model has seen the commands around those a correction will give. 0: none.
  /// 15 mm chosen on the development seeds 11, 12, 13 (+1.2 to +2.8 points within 5 mm).
  double perturbation_m = 0.015;
  /// Body learning aims at the model's own correction (BodyPracticeOptions::corrected).
  bool practise_corrected = true;
  /// Touches this close to the edge are not learnt from (BodyPracticeOptions::edge_touch_m).
  double edge_touch_m = kLabEdgeTouchM;
  /// Commands (practice and corrections) may lie this far outside the keyboard
  /// (WorldOptions::command_margin_m; overrides common.command_margin_m). 0: clamped onto it.
  double command_margin_m = kLabCommandMarginM;
  /// The body model's options (its GMM's initial scales set how finely the error field is
  /// resolved).
  engine::BodyModelOptions body = LabBodyModelOptions();
};

/// One test target of Fig. 9 as the diagnosis sees it (BodyRun::tests).
struct BodyTest {
  Eigen::Vector2d start_plain = Eigen::Vector2d::Zero();  ///< xⁱ of the uncorrected reach (touch).
  Eigen::Vector2d goal = Eigen::Vector2d::Zero();         ///< The target.
  double movement_time_s = 0;
  /// E[ΔX | xⁱ, goal, T] before the uncorrected reach: the model's held-out prediction of it.
  Eigen::Vector2d predicted_error = Eigen::Vector2d::Zero();
  Eigen::Vector2d error_plain = Eigen::Vector2d::Zero();   ///< touch − goal, uncorrected.
  Eigen::Vector2d start_corrected = Eigen::Vector2d::Zero();
  Eigen::Vector2d command = Eigen::Vector2d::Zero();       ///< The corrected command.
  Eigen::Vector2d error_corrected = Eigen::Vector2d::Zero();  ///< touch − goal, corrected.
};

struct BodyRun {
  int run = 0;
  std::uint64_t seed = 0;
  std::vector<double> error_without_mm, error_with_mm;  ///< Per test target.
  std::vector<double> time_error_without_s, time_error_with_s;
  /// Per test target, the details (same order as error_with_mm).
  std::vector<BodyTest> tests;
  /// The body-learning reaches, in order, and whether each was learnt from (not at the edge).
  std::vector<engine::BodySample> training;
  std::vector<bool> learnt;
};

std::vector<BodyRun> RunBodyExperiment(const BodyExperimentOptions& options, const ProgressFn& progress = {});

}  // namespace notereach::lab
