#pragma once
// The journal of one teaching session: what it commits to the store (samples with their model
// snapshots, trials, the demonstration, phases, evaluations) and how a lab::TeachingRun is rebuilt
// from it (the latest snapshot, then a replay of the later samples). Every write of a session goes
// through here, and the caller publishes only what was committed (LevelDB's log-then-apply).

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "notereach/lab/played_audio.h"
#include "notereach/lab/teaching_run.h"
#include "store/store.h"

namespace notereach::server::app {

/// What replaying the journal rebuilds besides the run's models.
struct JournalState {
  std::int64_t instrument_samples = 0, body_samples = 0, trials = 0;
  bool demonstrated = false;
  /// {"sample","real","estimated"} per exploration sample (those that carry their precisions).
  std::vector<nlohmann::json> curve;
  std::optional<int> plateau_at;
  /// The stored phase, with a job that was running made "idle" ("created"/"demonstrated" for a
  /// demonstration) and `interrupted` set.
  std::string phase;
  bool interrupted = false;
  /// records::InterruptedJob of the job cut short, if interrupted (null if it was not recorded).
  nlohmann::json interrupted_job;
};

class SessionJournal {
 public:
  SessionJournal(store::Store& store, std::string session_id, int snapshot_every);

  /// Commits instrument sample `seq` (with a snapshot of `model` every snapshot_every samples).
  void AppendInstrument(std::int64_t seq, const nlohmann::json& payload, const engine::IncrementalGmm& model);
  /// Commits body sample `seq` (a snapshot of `body` every snapshot_every samples).
  void AppendBody(std::int64_t seq, const nlohmann::json& payload, const engine::BodyModel& body);
  void AppendTrial(std::int64_t seq, const nlohmann::json& payload);
  void PutDemonstration(const std::vector<sim::Sound>& notes, const std::vector<lab::HeardEvent>& heard,
                        const std::vector<std::uint8_t>& wav);
  /// Stores the phase and the job it belongs to (records::JobRecord; null: none).
  void SetPhase(const std::string& phase, const nlohmann::json& job = nullptr);
  void PutEvaluation(std::int64_t instrument_samples, const nlohmann::json& evaluation);

  /// Rebuilds `run`'s models (it must hold none: a new run or one after ResetModels()) from what
  /// was committed. Throws std::runtime_error if the session is not stored, StoreError if the
  /// store cannot be read.
  JournalState Restore(lab::TeachingRun& run);
  /// The evaluation stored last, if it was computed at these counts.
  std::optional<nlohmann::json> StoredEvaluation(std::int64_t instrument_samples, std::int64_t body_samples,
                                                 std::int64_t trials);
  /// Every stored trial in order, as the evaluation counts them.
  std::vector<lab::TrialOutcome> Trials();
  /// Trials from..from+count−1 (seq) as played, for rendering what the robot played.
  std::vector<lab::PlayedTrial> PlayedTrials(std::int64_t from, int count);

 private:
  store::Store& store_;
  const std::string id_;
  const int snapshot_every_;
};

}  // namespace notereach::server::app
