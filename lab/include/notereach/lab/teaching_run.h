#pragma once
// One teaching run: the world, the robot's instrument learner and body model, and the typed steps
// an instructor's session and the experiments both take (issue 13: one code path, one set of
// defaults). Demonstrate → goals; explore → samples with their real and estimated precision;
// practise → reaches that teach the body model and, by what they sound like, the instrument model
// and the recalibration of the robot's forecasts; imitate; evaluate. No JSON, SQL or threads:
// the server journals what the steps report and restores a run by replaying it (Restore*).

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <vector>

#include "notereach/engine/body_model.h"
#include "notereach/engine/plateau_detector.h"
#include "notereach/lab/body.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/instrument.h"
#include "notereach/lab/self_evaluation.h"
#include "notereach/lab/world.h"

namespace notereach::lab {

/// Everything a teaching run is made of. The defaults are those of `experiment calibration`
/// (ImitationExperimentOptions) and of a teaching session: the README's figures were measured
/// with them.
struct TeachingRunOptions {
  WorldOptions world;  ///< Layout, timbre, the world's seed, command margin.
  InstrumentOptions instrument;
  engine::BodyModelOptions body = LabBodyModelOptions();
  ImitationOptions imitation;
  /// Practice also teaches the instrument model from what it hears (PracticeBodyAndInstrument).
  bool practice_learns_instrument = true;
  /// The self-evaluation and imitation with the body model pass through the SuccessRecalibration
  /// fitted to practice's forecasts.
  bool recalibrate = true;
  /// Draws per pair of the self-evaluation.
  int self_evaluation_draws = 40;
  /// Per sample of Explore, draws of p(X|S=g) per goal for the real (oracle) and the estimated
  /// (§IV-D) precision; 0: not measured.
  int real_draws = 0;
  int estimated_draws = 0;
  engine::PlateauOptions plateau;
};

/// How one exploration job chooses (InstrumentOptions' fields of the same names).
struct ExploreSettings {
  engine::Strategy strategy = engine::Strategy::kPrior;
  int candidates = 300;  ///< 0: think_s of wall time (anytime, not reproducible bit for bit).
  double think_s = 0.05;
  /// Think for the time left in the note (InstrumentOptions::auto_budget); candidates caps the
  /// count if > 0.
  bool auto_budget = false;
};

/// One explored sample and the precision measured right after learning it.
struct ExploredSample {
  ExplorationStep step;
  std::vector<double> real, estimated;  ///< Per goal; empty when not measured.
  double real_mean = -1, estimated_mean = -1;
  /// The plateau detector over the mean estimated precision has fired at this sample.
  bool plateau = false;
};

/// One practice reach learnt by the body model. at_deadline is empty for the reaches made before
/// anything was explored (uniform targets at a comfortable speed: where they end only).
struct PractisedReach {
  engine::BodySample rest;
  std::optional<engine::DeadlineSample> at_deadline;
  double end_s = 0;  ///< Clock time the reach ended (pacing).
};

class TeachingRun {
 public:
  /// Learns (or gets) the world's bag-of-features model; empty: LearnWorldBof.
  using BofSource = std::function<std::shared_ptr<const BagOfFeatures>(const WorldOptions&)>;
  explicit TeachingRun(TeachingRunOptions options, BofSource bof = {});
  TeachingRun(const TeachingRun&) = delete;
  TeachingRun& operator=(const TeachingRun&) = delete;

  /// The world, built on first use (it learns or fetches the BoF model: slow).
  SimWorld& world();
  bool has_world() const { return world_ != nullptr; }
  const TeachingRunOptions& options() const { return options_; }

  /// Hears `notes` in the world and makes them the goals (the instrument model p(X, S) is kept: it
  /// does not depend on them; the forecasts, which do, are cleared). Throws std::runtime_error if
  /// they are not heard as one event per note; nothing changes then.
  std::vector<HeardEvent> Demonstrate(const std::vector<sim::Sound>& notes, sim::Rendering* audio = nullptr);
  /// The first half of Demonstrate: hears `notes` (throws as it does) and changes nothing else, so
  /// that a journal can commit the goals before RestoreDemonstration makes them the run's.
  std::vector<HeardEvent> Hear(const std::vector<sim::Sound>& notes, sim::Rendering* audio = nullptr);
  bool demonstrated() const { return learner_ != nullptr; }
  /// Oracle side: what was demonstrated (for real precision and scoring only).
  const std::vector<sim::Sound>& demonstration() const { return demonstration_; }
  /// Throws std::logic_error before the demonstration.
  const InstrumentLearner& instrument() const;
  const engine::BodyModel& body() const { return body_; }
  /// The goals' perceived durations (IOI of each goal vector); empty before the demonstration.
  std::vector<double> goal_durations_s() const;

  /// Exploration (Algorithm 1 or the random baseline) until `samples` are learnt, `on_sample`
  /// returns false, or, with `stop_on_plateau`, the estimated precision has converged.
  int Explore(int samples, const ExploreSettings& settings, bool stop_on_plateau,
              const std::function<bool(const ExploredSample&)>& on_sample = {});
  /// `reaches` practice reaches of the sequence (PracticeBodyAndInstrument when the instrument
  /// model knows something and practice_learns_instrument; before any exploration, reaches to
  /// uniform targets). `on_reach` returning false stops; `on_heard` sees each instrument sample
  /// and forecast practice heard. The recalibration is refitted at the end.
  int Practise(int reaches, const std::function<bool(const PractisedReach&)>& on_reach = {},
               const PracticeHearingObserver& on_heard = {});
  /// Plays the sequence until `attempts` pairwise attempts (Imitate), with or without the body
  /// model (with: through the recalibration, if recalibrate).
  std::vector<PairAttempt> Imitate(int attempts, bool use_body_model, std::vector<SequenceAttempt>* sequences = nullptr,
                                   const std::function<void(const Beat&)>& on_note = {});
  /// The self-evaluation of the current models (EvaluateTeaching).
  SelfEvaluation Evaluate();

  const std::vector<SuccessForecast>& forecasts() const { return forecasts_; }
  const SuccessRecalibration& recalibration() const { return recalibration_; }

  // Restoring a journaled run: the same models as the steps made, without the world.
  /// The goals as heard when `notes` were demonstrated.
  void RestoreDemonstration(const std::vector<sim::Sound>& notes, std::vector<Eigen::VectorXd> goals);
  void RestoreInstrumentModel(engine::IncrementalGmm model);
  void AddInstrumentSample(const Eigen::Vector2d& x_K, const Eigen::VectorXd& sound);
  /// A sample the restored model already holds: remembered for the estimate, not learnt again.
  void RememberInstrumentSample(const Eigen::Vector2d& x_K, const Eigen::VectorXd& sound);
  /// Practice's forecasts so far (replaces them; refits the recalibration once).
  void RestoreForecasts(std::vector<SuccessForecast> forecasts);
  void RestoreBody(engine::BodyModel body) { body_ = std::move(body); }
  void AddBodySample(const engine::BodySample& rest, const std::optional<engine::DeadlineSample>& at_deadline);
  /// A mean estimated precision measured after an earlier sample (feeds the plateau detector).
  void RestoreEstimatedPrecision(double mean);
  /// Forgets the demonstration and every model (the world stays), before a restore.
  void ResetModels();

 private:
  void Refit();

  TeachingRunOptions options_;
  BofSource bof_;
  std::unique_ptr<SimWorld> world_;
  std::unique_ptr<InstrumentLearner> learner_;
  engine::BodyModel body_;
  std::vector<sim::Sound> demonstration_;
  std::vector<SuccessForecast> forecasts_;
  SuccessRecalibration recalibration_;
  // Streams of their own, seeded from the world's seed (as the experiments always were): acting
  // (practice and imitation), the precision measured after each sample.
  std::mt19937_64 act_rng_, eval_rng_;
  engine::PlateauDetector plateau_;
};

/// The self-evaluation of a teaching run's models (what an instructor is told and what
/// `experiment calibration` scores): EvaluateSelf with the run's planner options and
/// self_evaluation_draws, through `recalibration` if the options recalibrate, from a generator
/// seeded by the world's seed alone (the same models give the same figures), with practice's
/// `forecasts` as the states its pairs start from (ImitationOptions::self_starts). The "unknown"
/// evaluation while the instrument model is empty.
SelfEvaluation EvaluateTeaching(const TeachingRunOptions& options, const InstrumentLearner& instrument,
                                const engine::BodyModel& body, const SuccessRecalibration& recalibration,
                                const sim::ControllerOptions& controller,
                                const std::vector<SuccessForecast>* forecasts = nullptr);

}  // namespace notereach::lab
