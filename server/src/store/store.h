#pragma once

// The lab server's persistence: one sqlite file in WAL mode holding sessions, their
// demonstrations, every learnt sample and trial, model snapshots, evaluations and experiments.
// A write returns only once it is committed with synchronous=FULL, so whatever a caller reports
// after a call returns survives kill -9 (and power loss, if the disk honours fsync).

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "store/store_error.h"

namespace notereach::server::store {

/// The schema version this build writes (PRAGMA user_version after Open).
inline constexpr int kSchemaVersion = 4;
/// How long a statement waits for another connection's lock before failing with SQLITE_BUSY.
inline constexpr int kBusyTimeoutMs = 5000;
/// While the store cannot write, CheckWritable() probes at most this often.
inline constexpr int kProbeIntervalMs = 1000;

/// Milliseconds since the Unix epoch (std::chrono::system_clock).
std::int64_t NowMs();

/// created_at_ms / updated_at_ms of 0 are set to NowMs() when the row is written.
struct SessionRow {
  std::string id;
  std::string config_json;
  std::string token_hash;
  std::string observer_hash;
  std::string phase;
  std::int64_t created_at_ms = 0;
  std::int64_t updated_at_ms = 0;
  /// The job running when the phase was set (JSON, the session's own format), "" for none: what a
  /// restart reports as interrupted, and how to resume it.
  std::string job_json;
};

struct DemonstrationRow {
  std::string session_id;
  std::string sequence;
  std::string goals_json;
  std::string wav;  // stored as a blob; any bytes
};

/// One learnt sample or trial. kind: "instrument" | "body" | "trial". seq is 1-based and dense per
/// (session, kind). created_at_ms of 0 is set to NowMs().
struct SampleRow {
  std::string session_id;
  std::string kind;
  std::int64_t seq = 0;
  std::string payload_json;
  std::int64_t created_at_ms = 0;
};

/// A model snapshot that includes the samples of `kind` with seq ≤ at_seq.
struct SnapshotRow {
  std::string session_id;
  std::string kind;
  std::int64_t at_seq = 0;
  std::string state_json;
  std::string fingerprint;
};

/// created_at_ms of 0 is set to NowMs().
struct EvaluationRow {
  std::string session_id;
  std::int64_t at_seq = 0;
  std::string json;
  std::int64_t created_at_ms = 0;
};

struct ExperimentRow {
  std::string id;
  std::string name;
  std::string options_json;
  std::string status;  // queued|running|done|failed|cancelled|interrupted
  int done = 0, total = 0;
  std::string summary_json, results_csv, report_html, error;
  std::int64_t created_at_ms = 0, finished_at_ms = 0;  // created_at_ms of 0 is set to NowMs()
};

/// Whether the store can write, and the storage errors it has met (metrics, health).
struct StoreHealth {
  /// False from a failed write (not a constraint: the disk is full, an I/O error, read-only, busy
  /// past the timeout) until a probe (Store::CheckWritable) succeeds.
  bool writable = true;
  int last_code = 0;           ///< sqlite's extended code of the last storage error (0: none).
  std::string last_error;      ///< Its message.
  std::int64_t since_ms = 0;   ///< When the store stopped being writable (0 while writable).
  std::int64_t full = 0, io = 0, readonly = 0, busy = 0, other = 0;  ///< Storage errors by kind.
};

/// The store. Every method is thread-safe. Writes are serialised by one mutex over one connection
/// (one writer by construction); reads are serialised by a second mutex over a second, query-only
/// connection, so that in WAL mode a read sees the last commit without waiting for a commit's
/// fsync and a stream of reads cannot starve the writer. Every write runs in BEGIN IMMEDIATE ...
/// COMMIT and is rolled back on any exception, leaving the database unchanged. A read that
/// follows a write (in any thread) sees it once the write has returned. Failures throw StoreError
/// (is_constraint() for bad data: duplicate id, unknown session, seq gap, unknown kind/status).
class Store {
 public:
  /// Opens or creates the database at `path`; sets journal_mode=WAL, synchronous=FULL,
  /// foreign_keys=ON, busy_timeout=kBusyTimeoutMs; migrates to kSchemaVersion (PRAGMA
  /// user_version, one function per migration step, each in its own transaction). Throws
  /// StoreError if the file is not a database or is from a newer schema (both left untouched).
  static std::unique_ptr<Store> Open(const std::filesystem::path& path);

  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  const std::filesystem::path& path() const;
  int schema_version();

  // ---- sessions ----
  /// Throws StoreError (constraint) if the id exists.
  void CreateSession(const SessionRow& row);
  std::optional<SessionRow> GetSession(std::string_view id);
  std::vector<SessionRow> ListSessions();  // oldest first
  /// Sets phase, job_json and updated_at_ms = NowMs(); throws StoreError (constraint) if there is
  /// no such session.
  void SetPhase(std::string_view id, std::string_view phase, std::string_view job_json = "");
  /// Deletes the session and everything of it (demonstration, samples, snapshots, evaluations).
  /// Returns false if there was no such session.
  bool DeleteSession(std::string_view id);

  // ---- demonstration ----
  /// Replaces the session's demonstration; throws StoreError (constraint) for an unknown session.
  void PutDemonstration(const DemonstrationRow& row);
  std::optional<DemonstrationRow> GetDemonstration(std::string_view session_id);

  // ---- samples ----
  /// Appends in one BEGIN IMMEDIATE transaction; throws StoreError (constraint) if seq is not
  /// (current count of that kind)+1, if the kind is unknown or if the session does not exist.
  void AppendSample(const SampleRow& row);
  /// Appends a sample AND (optionally) a snapshot atomically (one transaction). The snapshot must
  /// be of the same session and have 0 ≤ at_seq ≤ the count of its kind after the append.
  void AppendSampleWithSnapshot(const SampleRow& row, const std::optional<SnapshotRow>& snapshot);
  /// Samples of (session, kind) with seq > after_seq in seq order, at most `limit` (≤ 0: none).
  std::vector<SampleRow> Samples(std::string_view session_id, std::string_view kind,
                                 std::int64_t after_seq, int limit);
  std::int64_t CountSamples(std::string_view session_id, std::string_view kind);

  // ---- snapshots ----
  /// Inserts or replaces the snapshot at (session, kind, at_seq); throws StoreError (constraint)
  /// unless 0 ≤ at_seq ≤ CountSamples(session, kind).
  void PutSnapshot(const SnapshotRow& row);
  /// The snapshot of (session, kind) with the highest at_seq.
  std::optional<SnapshotRow> LatestSnapshot(std::string_view session_id, std::string_view kind);

  // ---- evaluations ----
  /// Inserts, or replaces the one at the same (session, at_seq), which then becomes the latest.
  void PutEvaluation(const EvaluationRow& row);
  /// The evaluation written last.
  std::optional<EvaluationRow> LatestEvaluation(std::string_view session_id);
  /// Every evaluation of the session, in at_seq order (a learning curve).
  std::vector<EvaluationRow> Evaluations(std::string_view session_id);

  // ---- experiments ----
  /// Throws StoreError (constraint) if the id exists or the status is not one of the six.
  void CreateExperiment(const ExperimentRow& row);
  /// Writes every field but id and created_at_ms (which never change) of the experiment `row.id`;
  /// throws StoreError (constraint) if there is no such experiment.
  void UpdateExperiment(const ExperimentRow& row);
  std::optional<ExperimentRow> GetExperiment(std::string_view id);
  /// Newest first (by created_at_ms, then by insertion); summary/csv/report left empty in the list.
  std::vector<ExperimentRow> ListExperiments(int limit);
  /// After a restart: every experiment "queued" or "running" becomes "interrupted" with
  /// finished_at_ms = now_ms. Returns how many.
  int InterruptUnfinishedExperiments(std::int64_t now_ms);

  // ---- maintenance ----
  /// PRAGMA integrity_check == "ok".
  bool IntegrityCheck();
  /// A digest (SHA-256 hex) of the schema version and every row of every table, independent of
  /// row order (for tests: "the database is unchanged").
  std::string ContentDigest();
  /// The value of `PRAGMA name` on the store's connection as text (e.g. "journal_mode" → "wal",
  /// "synchronous" → "2"). `name` must be a bare pragma name ([a-z_]+); throws StoreError
  /// otherwise.
  std::string Pragma(std::string_view name);
  /// Copies the WAL into the database file and truncates it (for a clean shutdown or a backup).
  void Checkpoint();

  // ---- health ----
  StoreHealth Health() const;
  /// True if writes are expected to succeed. While the store is not writable, probes at most once
  /// per kProbeIntervalMs with a write that allocates pages and is undone in the same transaction
  /// (the content is unchanged), and becomes writable again when one succeeds.
  bool CheckWritable();
  /// Caps the database at `pages` pages (PRAGMA max_page_count; 0 restores sqlite's default):
  /// writes that need more fail with SQLITE_FULL, as on a full disk. For tests and operators.
  void SetMaxPageCount(std::int64_t pages);

 private:
  struct Impl;
  explicit Store(std::unique_ptr<Impl> impl);
  static std::unique_ptr<Store> OpenOrThrow(const std::filesystem::path& path);
  std::unique_ptr<Impl> impl_;
};

}  // namespace notereach::server::store
