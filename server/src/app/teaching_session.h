#pragma once
// One teaching session of the lab server: its simulated world, the robot's models, the job that
// runs (exploration, body learning, imitation) on the session's own worker thread, and its
// persistence. Every sample is committed to the store before it is published to clients.

#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "app/goal_samples.h"
#include "app/session_journal.h"
#include "app/session_records.h"
#include "notereach/engine/body_model.h"
#include "notereach/lab/instrument.h"
#include "notereach/lab/teaching_run.h"
#include "notereach/lab/world.h"
#include "store/store.h"

namespace notereach::server::app {

/// A client request the session cannot honour in its current state (→ 409).
struct Conflict : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ExploreRequest {
  engine::Strategy strategy = engine::Strategy::kPrior;
  int samples = 200;
  /// Candidates per decision (deterministic; the experiments' default) if > 0, else `budget_ms`
  /// of wall time (anytime).
  int candidates = lab::InstrumentOptions{}.candidates;
  double budget_ms = 300;
  /// Anytime, for the time left in the note (Algorithm 1; `"budget_ms": "auto"`).
  bool auto_budget = false;
  bool stop_on_plateau = false;
};

/// Limits of one session's work (named, configurable by the server).
struct SessionLimits {
  int max_samples_per_job = 5000;
  int max_candidates = 100000;   ///< Candidates per exploration decision.
  double max_budget_ms = 10000;  ///< Anytime thinking per exploration decision.
  int max_reaches_per_job = 2000;
  int max_repetitions_per_job = 200;
  int max_demonstration_notes = 32;
  double max_demonstration_s = 30;
  int snapshot_every = 50;       ///< Samples between model snapshots.
  int eval_draws_real = 1000;    ///< Draws of p(X|S=g) for the real precision (paper: 1000).
  int eval_draws_estimated = 200;
  double state_rate_hz = 30;     ///< At most this many `state` messages per second.
};

class TeachingSession {
 public:
  using Emit = std::function<void(const nlohmann::json& message)>;

  /// A new session (nothing stored yet: the caller stores its row first).
  TeachingSession(std::string id, SessionConfig config, store::Store& store, Emit emit, SessionLimits limits = {});
  ~TeachingSession();
  TeachingSession(const TeachingSession&) = delete;
  TeachingSession& operator=(const TeachingSession&) = delete;

  /// Rebuilds the models from the store (latest snapshot + replay of later samples). A job that
  /// was running when the server stopped is not restarted; the phase becomes "idle".
  void Restore();

  const std::string& id() const { return id_; }
  const SessionConfig& config() const { return config_; }

  /// The Session object of docs/api.md (role filled by the caller).
  nlohmann::json Describe() const;
  /// Starts the "demonstrate" job on the worker: renders and perceives the notes (seconds for long
  /// ones), stores the demonstration, makes the goals; the phase is "demonstrating" meanwhile and
  /// "demonstrated" after. Throws Conflict while a job runs, std::invalid_argument on a bad
  /// sequence (checked here, at once). If the notes are not heard as one event per note the job
  /// fails (last_job.error in Describe(), an error message on the stream) and the phase is kept.
  void StartDemonstration(const std::vector<sim::Sound>& notes);
  nlohmann::json DescribeDemonstration() const;  ///< Throws Conflict if there is none.
  std::string DemonstrationWav() const;          ///< The WAV bytes heard; throws Conflict if none.

  void StartExplore(const ExploreRequest& request);
  void StartBody(int reaches);
  void StartImitate(int repetitions, bool use_body_model);
  /// Asks the running job to stop at its next event; returns at once. No-op if idle.
  void Stop();
  /// Stops the job and joins the worker (server shutdown: the state is consistent and stored;
  /// the stored phase stays the job's, so the next start reports the job interrupted).
  void Shutdown();
  /// As Shutdown(), but waits for the worker only until `deadline`: false if it is still running
  /// then (the caller abandons it: it must keep the session and the store alive, or exit).
  bool Shutdown(std::chrono::steady_clock::time_point deadline);

  /// Computes the evaluation of the current models (self-evaluation simulates the planner:
  /// seconds), or returns the one already computed for them. Worker or pool threads only.
  nlohmann::json Evaluation();
  /// The evaluation computed last, if any, and whether it is of the current models (cheap: for
  /// I/O threads). Throws Conflict before the demonstration.
  std::optional<nlohmann::json> LastEvaluation(bool& current) const;
  /// Marks an evaluation as being computed; false if one already is (requests coalesce).
  bool BeginEvaluation();
  /// Evaluation(), then clears the mark; for a pool thread (never throws).
  void ComputeEvaluation() noexcept;
  /// Clears the mark of BeginEvaluation() when the computation could not be queued.
  void ComputeEvaluationDropped();
  nlohmann::json Curves() const;
  /// n draws of p(X|S=g_goal) from the current instrument model (up to thousands: worker or pool
  /// threads only). Throws Conflict before the demonstration, std::invalid_argument for a bad goal.
  nlohmann::json GoalSamples(int goal, int n);
  /// The draws of (goal, n) computed last (a serialized JSON object), if any, and whether they are
  /// of the current instrument model (cheap: for I/O threads). Validates as GoalSamples does.
  std::shared_ptr<const std::string> LastGoalSamples(int goal, int n, bool& current) const;
  /// Marks the draws of (goal, n) as being computed; false if they already are (requests coalesce).
  bool BeginGoalSamples(int goal, int n);
  /// GoalSamples() into the cache LastGoalSamples reads, then clears the mark; for a pool thread.
  void ComputeGoalSamples(int goal, int n) noexcept;
  /// Clears the mark of BeginGoalSamples() when the computation could not be queued.
  void ComputeGoalSamplesDropped(int goal, int n);
  /// What the robot played in trials from..from+count−1 as a WAV (lab::RenderPlayed with the
  /// session's layout and timbre): from 0 is the first trial of the latest repetition, count 0
  /// the trials of `from`'s repetition (at most kMaxPlayedTrials). Worker or pool threads only.
  /// Throws Conflict before any trial, std::invalid_argument for a `from` past the last trial.
  std::vector<std::uint8_t> PlayedWav(std::int64_t from, int count);
  static constexpr int kMaxPlayedTrials = 64;
  /// The WAV of (from, count) computed last, if any, and whether it is of the current trials
  /// (cheap: for I/O threads). Validates as PlayedWav does.
  std::shared_ptr<const std::string> LastPlayedWav(std::int64_t from, int count, bool& current) const;
  bool BeginPlayedWav(std::int64_t from, int count);
  void ComputePlayedWav(std::int64_t from, int count) noexcept;
  void ComputePlayedWavDropped(std::int64_t from, int count);
  std::uint64_t instrument_fingerprint() const;
  std::uint64_t body_fingerprint() const;
  bool busy() const { return running_.load(); }
  /// For DELETE: no job starts any more, and a running one is asked to stop; returns at once.
  /// The session must be kept (not destroyed) until worker_finished(), which is when destroying
  /// it no longer waits for anything.
  void Close();
  bool worker_finished() const;

 private:
  // An immutable view of the models and counts, swapped after each sample: what readers see.
  struct Published {
    std::shared_ptr<const lab::InstrumentLearner> learner;  // null before the demonstration
    std::shared_ptr<const engine::BodyModel> body;
    std::int64_t instrument_samples = 0, body_samples = 0, trials = 0, demonstrations = 0;
    std::vector<sim::Sound> demonstration;
    std::vector<double> goal_durations_s;
    lab::SuccessRecalibration recalibration;
    std::vector<lab::SuccessForecast> forecasts;  // practice's: the self-evaluation's starts
    sim::ControllerOptions controller;

    // What an evaluation is computed from: it stays valid while these are unchanged.
    std::tuple<std::int64_t, std::int64_t, std::int64_t, std::int64_t> evaluation_key() const {
      return {instrument_samples, body_samples, trials, demonstrations};
    }
  };
  void EnsureWorld();  // builds world_ (slow: learns the BoF model); worker or caller thread
  // Starts a job on the worker; `request` is the POST body that starts it (stored with its phase,
  // so a restart can offer to resume it).
  void Launch(std::string kind, int total, nlohmann::json request, std::function<void()> body);
  void RunDemonstrate(const std::vector<sim::Sound>& notes);
  void RestoreLocked();    // Restore() with job_mutex_ held
  void ResyncIfNeeded();   // after a failed write: rebuilds the models from the store
  void RunExplore(const ExploreRequest& request);
  void RunBody(int reaches);
  void RunImitate(int repetitions, bool use_body_model);
  // Commits one instrument sample (the journal snapshots the model as it says); returns its seq.
  std::int64_t StoreInstrumentSample(const nlohmann::json& payload);
  void Publish();  // copies the live models into a new Published (mutex_)
  void Progress(int done, int total, bool finished = false);
  void PaceUntil(double sim_t_s, const Eigen::Vector2d& from_K, const Eigen::Vector2d& to_K, double move_start_s,
                 double move_end_s);
  nlohmann::json StateMessage(double t_s, const Eigen::Vector2d& tip_K);
  void SetPhase(const std::string& phase);

  const std::string id_;
  const SessionConfig config_;
  store::Store& store_;
  const Emit emit_;
  const SessionLimits limits_;
  SessionJournal journal_;

  // Worker-owned while a job runs (the caller thread owns them when idle, under job_mutex_).
  std::mutex job_mutex_;
  // The world and the models: the steps experiments take too (lab::TeachingRun). Rebuilt from the
  // store by RestoreLocked; its world is built by the first job (EnsureWorld).
  std::unique_ptr<lab::TeachingRun> run_;
  bool interrupt_set_ = false;
  std::int64_t instrument_seq_ = 0, body_seq_ = 0, trial_seq_ = 0;
  std::int64_t demonstrations_ = 0;  // this process's count: a new one makes the evaluation stale
  std::mt19937_64 eval_rng_;
  std::thread worker_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_{false};
  std::atomic<bool> shutting_down_{false};
  bool resync_ = false;  // job_mutex_ (set by the worker, which holds it)
  std::condition_variable finished_;  // worker_alive_ became false (mutex_)
  bool worker_alive_ = false;
  std::chrono::steady_clock::time_point pace_origin_wall_;
  double pace_origin_sim_s_ = 0;
  std::chrono::steady_clock::time_point last_state_sent_{};

  // Shared with readers.
  mutable std::mutex mutex_;
  std::shared_ptr<const Published> published_;
  std::string phase_ = "created";
  std::string job_kind_;
  int job_done_ = 0, job_total_ = 0;
  bool interrupted_ = false;
  std::string end_phase_ = "idle";          // the phase a job ends in
  nlohmann::json interrupted_job_;  // records::InterruptedJob of the job a restart cut short, or null
  std::optional<nlohmann::json> last_job_;  // {"kind","error","stopped"} of the last job
  std::vector<nlohmann::json> curve_;  // {"sample","real","estimated"} per instrument sample
  std::optional<int> plateau_at_;
  bool evaluating_ = false;  // an evaluation is queued or being computed (BeginEvaluation)
  bool closed_ = false;      // Close(): no job may start
  GoalSampleCache goal_samples_;
  ResultCache played_wavs_;  // keyed by (from, count); the version is the number of trials
  // The last evaluation and the model counts it was computed at (self-evaluation simulates the
  // planner: costly, so computed once per model state, normally by the worker at a job's end).
  std::optional<nlohmann::json> evaluation_;
  std::tuple<std::int64_t, std::int64_t, std::int64_t, std::int64_t> evaluation_key_{-1, -1, -1, -1};
};

}  // namespace notereach::server::app
