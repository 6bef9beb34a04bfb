#include "store/store.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <utility>

#include "store/sqlite.h"
#include "store/tokens.h"

namespace notereach::server::store {
namespace {

using sqlite::Database;
using sqlite::ReadTransaction;
using sqlite::WriteTransaction;

// ---- schema ----
// One function per step v → v+1. A step, once released, never changes: databases in the field
// were made by it. New tables, columns and indexes go in a new step.

// 0 → 1: sessions and everything learnt in them.
void MigrateTo1(Database& db) {
  db.Exec(R"sql(
CREATE TABLE sessions (
  id            TEXT PRIMARY KEY NOT NULL,
  config_json   TEXT NOT NULL,
  token_hash    TEXT NOT NULL,
  observer_hash TEXT NOT NULL,
  phase         TEXT NOT NULL,
  created_at_ms INTEGER NOT NULL,
  updated_at_ms INTEGER NOT NULL
) STRICT;
CREATE INDEX sessions_by_created ON sessions (created_at_ms);
CREATE TABLE demonstrations (
  session_id TEXT PRIMARY KEY NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
  sequence   TEXT NOT NULL,
  goals_json TEXT NOT NULL,
  wav        BLOB NOT NULL
) STRICT;
CREATE TABLE samples (
  session_id    TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
  kind          TEXT NOT NULL CHECK (kind IN ('instrument', 'body', 'trial')),
  seq           INTEGER NOT NULL CHECK (seq >= 1),
  payload_json  TEXT NOT NULL,
  created_at_ms INTEGER NOT NULL,
  PRIMARY KEY (session_id, kind, seq)
) STRICT, WITHOUT ROWID;
CREATE TABLE snapshots (
  session_id  TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
  kind        TEXT NOT NULL CHECK (kind IN ('instrument', 'body', 'trial')),
  at_seq      INTEGER NOT NULL CHECK (at_seq >= 0),
  state_json  TEXT NOT NULL,
  fingerprint TEXT NOT NULL,
  UNIQUE (session_id, kind, at_seq)
) STRICT;
CREATE TABLE evaluations (
  session_id    TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
  at_seq        INTEGER NOT NULL,
  json          TEXT NOT NULL,
  created_at_ms INTEGER NOT NULL,
  UNIQUE (session_id, at_seq)
) STRICT;
)sql");
}

// 1 → 2: experiments (the paper's figures, run as jobs).
void MigrateTo2(Database& db) {
  db.Exec(R"sql(
CREATE TABLE experiments (
  id             TEXT PRIMARY KEY NOT NULL,
  name           TEXT NOT NULL,
  options_json   TEXT NOT NULL,
  status         TEXT NOT NULL CHECK (status IN ('queued', 'running', 'done', 'failed',
                                                 'cancelled', 'interrupted')),
  done           INTEGER NOT NULL DEFAULT 0,
  total          INTEGER NOT NULL DEFAULT 0,
  summary_json   TEXT NOT NULL DEFAULT '',
  results_csv    TEXT NOT NULL DEFAULT '',
  report_html    TEXT NOT NULL DEFAULT '',
  error          TEXT NOT NULL DEFAULT '',
  created_at_ms  INTEGER NOT NULL,
  finished_at_ms INTEGER NOT NULL DEFAULT 0
) STRICT;
CREATE INDEX experiments_by_created ON experiments (created_at_ms);
)sql");
}

// 2 → 3: sound vectors weigh the IOI by 3 (S = [BoF, 3 · IOI], lab::kIoiWeight), so that a key of
// the goal's note with another length no longer sounds like the goal. The stored sounds are
// rescaled (the demonstration's goals, every instrument sample), and the instrument snapshots,
// models over the old sounds, are dropped: a session replays its samples instead.
void MigrateTo3(Database& db) {
  db.Exec(R"sql(
UPDATE samples
   SET payload_json = json_set(payload_json, '$.sound[#-1]', json_extract(payload_json, '$.sound[#-1]') * 3.0)
 WHERE kind = 'instrument' AND json_type(payload_json, '$.sound') = 'array';
UPDATE demonstrations
   SET goals_json = json_set(goals_json, '$.goals',
         (SELECT json_group_array(json(json_set(value, '$[#-1]', json_extract(value, '$[#-1]') * 3.0)))
            FROM (SELECT value FROM json_each(goals_json, '$.goals') ORDER BY key)))
 WHERE json_type(goals_json, '$.goals') = 'array';
DELETE FROM snapshots WHERE kind = 'instrument';
)sql");
}

// 3 → 4: the job a session's phase belongs to, so a restart can say "interrupted at 22/300" and
// how to resume it.
void MigrateTo4(Database& db) { db.Exec("ALTER TABLE sessions ADD COLUMN job_json TEXT NOT NULL DEFAULT ''"); }

using MigrationStep = void (*)(Database&);
constexpr MigrationStep kMigrations[] = {&MigrateTo1, &MigrateTo2, &MigrateTo3, &MigrateTo4};
static_assert(std::size(kMigrations) == kSchemaVersion, "one migration step per schema version");

int UserVersion(Database& db) { return static_cast<int>(db.QueryInt64("PRAGMA user_version")); }

void Migrate(Database& db) {
  for (int version = UserVersion(db); version < kSchemaVersion;) {
    WriteTransaction txn(db);
    version = UserVersion(db);  // again under the write lock: another process may have migrated
    if (version >= kSchemaVersion) break;
    kMigrations[version](db);
    char pragma[48];
    std::snprintf(pragma, sizeof pragma, "PRAGMA user_version = %d", version + 1);
    db.Exec(pragma);
    txn.Commit();
    ++version;
  }
  db.ClearCache();  // nothing cached refers to the old schema
}

[[noreturn]] void ThrowConstraint(const std::string& what) {
  throw StoreError(what, kSqliteConstraint);
}

std::int64_t OrNow(std::int64_t ms) { return ms != 0 ? ms : NowMs(); }

// Row readers, in the column order of the SELECTs below.
SessionRow ReadSession(const sqlite::Statement& q) {
  SessionRow row;
  row.id = q.ColumnText(0);
  row.config_json = q.ColumnText(1);
  row.token_hash = q.ColumnText(2);
  row.observer_hash = q.ColumnText(3);
  row.phase = q.ColumnText(4);
  row.created_at_ms = q.ColumnInt64(5);
  row.updated_at_ms = q.ColumnInt64(6);
  row.job_json = q.ColumnText(7);
  return row;
}

ExperimentRow ReadExperimentHead(const sqlite::Statement& q) {
  ExperimentRow row;
  row.id = q.ColumnText(0);
  row.name = q.ColumnText(1);
  row.options_json = q.ColumnText(2);
  row.status = q.ColumnText(3);
  row.done = static_cast<int>(q.ColumnInt64(4));
  row.total = static_cast<int>(q.ColumnInt64(5));
  row.error = q.ColumnText(6);
  row.created_at_ms = q.ColumnInt64(7);
  row.finished_at_ms = q.ColumnInt64(8);
  return row;
}

// One value, self-delimiting, for the content digest.
void AppendValue(const sqlite::Statement& q, int column, std::string* out) {
  const int type = q.ColumnType(column);
  std::string bytes;
  switch (type) {
    case SQLITE_INTEGER:
      bytes = std::to_string(q.ColumnInt64(column));
      break;
    case SQLITE_FLOAT: {
      char buffer[32];
      std::snprintf(buffer, sizeof buffer, "%.17g", q.ColumnDouble(column));
      bytes = buffer;
      break;
    }
    case SQLITE_TEXT:
      bytes = q.ColumnText(column);
      break;
    case SQLITE_BLOB:
      bytes = q.ColumnBlob(column);
      break;
    default:
      break;  // NULL: type tag only
  }
  out->push_back(static_cast<char>('0' + type));
  out->append(std::to_string(bytes.size()));
  out->push_back(':');
  out->append(bytes);
}

}  // namespace

std::int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

struct Store::Impl {
  std::filesystem::path path;
  // Two connections: every write goes through `db` (one writer by construction), every read
  // through `read_db` (query_only). In WAL mode a read sees the last commit and never waits for a
  // commit's fsync, and a stream of reads cannot starve the writer.
  std::mutex mu;  // guards db and every statement cached in it
  Database db;
  std::mutex read_mu;  // guards read_db and every statement cached in it
  Database read_db;

  // The highest seq of (session, kind): its count, since seqs are dense from 1.
  std::int64_t LastSeq(std::string_view session_id, std::string_view kind) {
    auto q =
        db.Prepare("SELECT coalesce(max(seq), 0) FROM samples WHERE session_id = ?1 AND kind = ?2");
    q->BindText(1, session_id);
    q->BindText(2, kind);
    return q->Step() ? q->ColumnInt64(0) : 0;
  }

  void InsertSample(const SampleRow& row) {
    const std::int64_t last = LastSeq(row.session_id, row.kind);
    if (row.seq != last + 1) {
      ThrowConstraint("append sample: seq " + std::to_string(row.seq) + " of kind \"" + row.kind +
                      "\" in session " + row.session_id + ", expected " + std::to_string(last + 1));
    }
    auto q = db.Prepare(
        "INSERT INTO samples (session_id, kind, seq, payload_json, created_at_ms) VALUES (?1, ?2, "
        "?3, ?4, ?5)");
    q->BindText(1, row.session_id);
    q->BindText(2, row.kind);
    q->BindInt64(3, row.seq);
    q->BindText(4, row.payload_json);
    q->BindInt64(5, OrNow(row.created_at_ms));
    q->Run();
  }

  void InsertSnapshot(const SnapshotRow& row) {
    const std::int64_t last = LastSeq(row.session_id, row.kind);
    if (row.at_seq < 0 || row.at_seq > last) {
      ThrowConstraint("snapshot at seq " + std::to_string(row.at_seq) + " of kind \"" + row.kind +
                      "\" in session " + row.session_id + ": only " + std::to_string(last) +
                      " samples");
    }
    auto q = db.Prepare(
        "INSERT OR REPLACE INTO snapshots (session_id, kind, at_seq, state_json, fingerprint) "
        "VALUES (?1, ?2, ?3, ?4, ?5)");
    q->BindText(1, row.session_id);
    q->BindText(2, row.kind);
    q->BindInt64(3, row.at_seq);
    q->BindText(4, row.state_json);
    q->BindText(5, row.fingerprint);
    q->Run();
  }

  // Runs `write` in one BEGIN IMMEDIATE transaction under the mutex; rolled back if it throws.
  // A storage error (anything but a constraint) makes the store not writable until a probe
  // succeeds (CheckWritable).
  template <typename Write>
  void InWriteTransaction(Write&& write) {
    std::lock_guard lock(mu);
    try {
      WriteTransaction txn(db);
      write();
      txn.Commit();
    } catch (const StoreError& e) {
      if (!e.is_constraint()) RecordFailure(e);
      throw;
    }
    // A write that succeeds does not make the store writable again: a small update fits in the
    // pages it has even on a full disk. Only CheckWritable()'s probe, which needs new pages, does.
  }

  void RecordFailure(const StoreError& e) {
    std::lock_guard h(health_mu);
    const int primary = e.code() & 0xff;
    if (primary == kSqliteFull) ++health.full;
    else if (primary == kSqliteIoerr) ++health.io;
    else if (primary == kSqliteReadonly) ++health.readonly;
    else if (e.is_busy()) ++health.busy;
    else ++health.other;
    if (health.writable) health.since_ms = NowMs();
    health.writable = false;
    health.last_code = e.code();
    health.last_error = e.what();
  }

  mutable std::mutex health_mu;  // guards health
  StoreHealth health;
  std::int64_t last_probe_ms = 0;  // under mu
};

Store::Store(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Store::~Store() = default;

std::unique_ptr<Store> Store::Open(const std::filesystem::path& path) {
  try {
    return OpenOrThrow(path);
  } catch (const StoreError& e) {
    const std::string what = e.what();
    if (what.rfind("open ", 0) == 0) throw;  // already names the file
    throw StoreError("open " + path.string() + ": " + what, e.code());
  }
}

std::unique_ptr<Store> Store::OpenOrThrow(const std::filesystem::path& path) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->db = Database::Open(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX);
  Database& db = impl->db;
  sqlite3_busy_timeout(db.get(), kBusyTimeoutMs);

  // Read before anything is written: a file that is not a database, or a database from a newer
  // build, must be left exactly as it is.
  const int version = UserVersion(db);
  if (version > kSchemaVersion || version < 0) {
    throw StoreError("open " + path.string() + ": schema version " + std::to_string(version) +
                         (version > 0 ? " is newer than this build's " : " is not this build's ") +
                         std::to_string(kSchemaVersion),
                     SQLITE_CANTOPEN);
  }

  const std::string mode = db.QueryText("PRAGMA journal_mode = WAL");
  if (mode != "wal") {
    throw StoreError(
        "open " + path.string() + ": journal_mode is \"" + mode + "\", WAL is required",
        SQLITE_CANTOPEN);
  }
  db.Exec("PRAGMA synchronous = FULL");
  db.Exec("PRAGMA foreign_keys = ON");
  Migrate(db);

  impl->read_db = Database::Open(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX);
  sqlite3_busy_timeout(impl->read_db.get(), kBusyTimeoutMs);
  impl->read_db.Exec("PRAGMA query_only = ON");
  return std::unique_ptr<Store>(new Store(std::move(impl)));
}

const std::filesystem::path& Store::path() const { return impl_->path; }

int Store::schema_version() {
  std::lock_guard lock(impl_->read_mu);
  return UserVersion(impl_->read_db);
}

// ---- sessions ----

void Store::CreateSession(const SessionRow& row) {
  impl_->InWriteTransaction([&] {
    auto q = impl_->db.Prepare(
        "INSERT INTO sessions (id, config_json, token_hash, observer_hash, phase, created_at_ms, "
        "updated_at_ms) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)");
    const std::int64_t created = OrNow(row.created_at_ms);
    q->BindText(1, row.id);
    q->BindText(2, row.config_json);
    q->BindText(3, row.token_hash);
    q->BindText(4, row.observer_hash);
    q->BindText(5, row.phase);
    q->BindInt64(6, created);
    q->BindInt64(7, row.updated_at_ms != 0 ? row.updated_at_ms : created);
    q->Run();
  });
}

std::optional<SessionRow> Store::GetSession(std::string_view id) {
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT id, config_json, token_hash, observer_hash, phase, created_at_ms, updated_at_ms, job_json "
      "FROM sessions WHERE id = ?1");
  q->BindText(1, id);
  if (!q->Step()) return std::nullopt;
  return ReadSession(*q);
}

std::vector<SessionRow> Store::ListSessions() {
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT id, config_json, token_hash, observer_hash, phase, created_at_ms, updated_at_ms, job_json "
      "FROM sessions ORDER BY created_at_ms, rowid");
  std::vector<SessionRow> rows;
  while (q->Step()) rows.push_back(ReadSession(*q));
  return rows;
}

void Store::SetPhase(std::string_view id, std::string_view phase, std::string_view job_json) {
  impl_->InWriteTransaction([&] {
    auto q = impl_->db.Prepare("UPDATE sessions SET phase = ?2, updated_at_ms = ?3, job_json = ?4 WHERE id = ?1");
    q->BindText(1, id);
    q->BindText(2, phase);
    q->BindInt64(3, NowMs());
    q->BindText(4, job_json);
    q->Run();
    if (impl_->db.Changes() == 0) ThrowConstraint("set phase: no session " + std::string(id));
  });
}

bool Store::DeleteSession(std::string_view id) {
  bool deleted = false;
  impl_->InWriteTransaction([&] {
    auto q = impl_->db.Prepare("DELETE FROM sessions WHERE id = ?1");
    q->BindText(1, id);
    q->Run();
    deleted = impl_->db.Changes() > 0;
  });
  return deleted;
}

// ---- demonstration ----

void Store::PutDemonstration(const DemonstrationRow& row) {
  impl_->InWriteTransaction([&] {
    auto q = impl_->db.Prepare(
        "INSERT INTO demonstrations (session_id, sequence, goals_json, wav) VALUES (?1, ?2, ?3, "
        "?4) "
        "ON CONFLICT (session_id) DO UPDATE SET sequence = excluded.sequence, goals_json = "
        "excluded.goals_json, "
        "wav = excluded.wav");
    q->BindText(1, row.session_id);
    q->BindText(2, row.sequence);
    q->BindText(3, row.goals_json);
    q->BindBlob(4, row.wav);
    q->Run();
  });
}

std::optional<DemonstrationRow> Store::GetDemonstration(std::string_view session_id) {
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT sequence, goals_json, wav FROM demonstrations WHERE session_id = ?1");
  q->BindText(1, session_id);
  if (!q->Step()) return std::nullopt;
  DemonstrationRow row;
  row.session_id = std::string(session_id);
  row.sequence = q->ColumnText(0);
  row.goals_json = q->ColumnText(1);
  row.wav = q->ColumnBlob(2);
  return row;
}

// ---- samples ----

void Store::AppendSample(const SampleRow& row) {
  impl_->InWriteTransaction([&] { impl_->InsertSample(row); });
}

void Store::AppendSampleWithSnapshot(const SampleRow& row,
                                     const std::optional<SnapshotRow>& snapshot) {
  if (snapshot && snapshot->session_id != row.session_id) {
    ThrowConstraint("append sample with snapshot: the snapshot is of session " +
                    snapshot->session_id + ", the sample of " + row.session_id);
  }
  impl_->InWriteTransaction([&] {
    impl_->InsertSample(row);
    if (snapshot) impl_->InsertSnapshot(*snapshot);
  });
}

std::vector<SampleRow> Store::Samples(std::string_view session_id, std::string_view kind,
                                      std::int64_t after_seq, int limit) {
  std::vector<SampleRow> rows;
  if (limit <= 0) return rows;
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT seq, payload_json, created_at_ms FROM samples "
      "WHERE session_id = ?1 AND kind = ?2 AND seq > ?3 ORDER BY seq LIMIT ?4");
  q->BindText(1, session_id);
  q->BindText(2, kind);
  q->BindInt64(3, after_seq);
  q->BindInt64(4, limit);
  rows.reserve(static_cast<std::size_t>(std::min(limit, 4096)));
  while (q->Step()) {
    SampleRow row;
    row.session_id = std::string(session_id);
    row.kind = std::string(kind);
    row.seq = q->ColumnInt64(0);
    row.payload_json = q->ColumnText(1);
    row.created_at_ms = q->ColumnInt64(2);
    rows.push_back(std::move(row));
  }
  return rows;
}

std::int64_t Store::CountSamples(std::string_view session_id, std::string_view kind) {
  std::lock_guard lock(impl_->read_mu);
  auto q =
      impl_->read_db.Prepare("SELECT count(*) FROM samples WHERE session_id = ?1 AND kind = ?2");
  q->BindText(1, session_id);
  q->BindText(2, kind);
  return q->Step() ? q->ColumnInt64(0) : 0;
}

// ---- snapshots ----

void Store::PutSnapshot(const SnapshotRow& row) {
  impl_->InWriteTransaction([&] { impl_->InsertSnapshot(row); });
}

std::optional<SnapshotRow> Store::LatestSnapshot(std::string_view session_id,
                                                 std::string_view kind) {
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT at_seq, state_json, fingerprint FROM snapshots WHERE session_id = ?1 AND kind = ?2 "
      "ORDER BY at_seq DESC LIMIT 1");
  q->BindText(1, session_id);
  q->BindText(2, kind);
  if (!q->Step()) return std::nullopt;
  SnapshotRow row;
  row.session_id = std::string(session_id);
  row.kind = std::string(kind);
  row.at_seq = q->ColumnInt64(0);
  row.state_json = q->ColumnText(1);
  row.fingerprint = q->ColumnText(2);
  return row;
}

// ---- evaluations ----

void Store::PutEvaluation(const EvaluationRow& row) {
  impl_->InWriteTransaction([&] {
    // REPLACE deletes and re-inserts, so the replaced evaluation gets the highest rowid: the
    // latest.
    auto q = impl_->db.Prepare(
        "INSERT OR REPLACE INTO evaluations (session_id, at_seq, json, created_at_ms) VALUES (?1, "
        "?2, ?3, ?4)");
    q->BindText(1, row.session_id);
    q->BindInt64(2, row.at_seq);
    q->BindText(3, row.json);
    q->BindInt64(4, OrNow(row.created_at_ms));
    q->Run();
  });
}

std::optional<EvaluationRow> Store::LatestEvaluation(std::string_view session_id) {
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT at_seq, json, created_at_ms FROM evaluations WHERE session_id = ?1 ORDER BY rowid "
      "DESC LIMIT 1");
  q->BindText(1, session_id);
  if (!q->Step()) return std::nullopt;
  EvaluationRow row;
  row.session_id = std::string(session_id);
  row.at_seq = q->ColumnInt64(0);
  row.json = q->ColumnText(1);
  row.created_at_ms = q->ColumnInt64(2);
  return row;
}

std::vector<EvaluationRow> Store::Evaluations(std::string_view session_id) {
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT at_seq, json, created_at_ms FROM evaluations WHERE session_id = ?1 ORDER BY at_seq");
  q->BindText(1, session_id);
  std::vector<EvaluationRow> rows;
  while (q->Step()) {
    EvaluationRow row;
    row.session_id = std::string(session_id);
    row.at_seq = q->ColumnInt64(0);
    row.json = q->ColumnText(1);
    row.created_at_ms = q->ColumnInt64(2);
    rows.push_back(std::move(row));
  }
  return rows;
}

// ---- experiments ----

void Store::CreateExperiment(const ExperimentRow& row) {
  impl_->InWriteTransaction([&] {
    auto q = impl_->db.Prepare(
        "INSERT INTO experiments (id, name, options_json, status, done, total, summary_json, "
        "results_csv, "
        "report_html, error, created_at_ms, finished_at_ms) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, "
        "?8, ?9, ?10, ?11, ?12)");
    q->BindText(1, row.id);
    q->BindText(2, row.name);
    q->BindText(3, row.options_json);
    q->BindText(4, row.status);
    q->BindInt64(5, row.done);
    q->BindInt64(6, row.total);
    q->BindText(7, row.summary_json);
    q->BindText(8, row.results_csv);
    q->BindText(9, row.report_html);
    q->BindText(10, row.error);
    q->BindInt64(11, OrNow(row.created_at_ms));
    q->BindInt64(12, row.finished_at_ms);
    q->Run();
  });
}

void Store::UpdateExperiment(const ExperimentRow& row) {
  impl_->InWriteTransaction([&] {
    auto q = impl_->db.Prepare(
        "UPDATE experiments SET name = ?2, options_json = ?3, status = ?4, done = ?5, total = ?6, "
        "summary_json = ?7, "
        "results_csv = ?8, report_html = ?9, error = ?10, finished_at_ms = ?11 WHERE id = ?1");
    q->BindText(1, row.id);
    q->BindText(2, row.name);
    q->BindText(3, row.options_json);
    q->BindText(4, row.status);
    q->BindInt64(5, row.done);
    q->BindInt64(6, row.total);
    q->BindText(7, row.summary_json);
    q->BindText(8, row.results_csv);
    q->BindText(9, row.report_html);
    q->BindText(10, row.error);
    q->BindInt64(11, row.finished_at_ms);
    q->Run();
    if (impl_->db.Changes() == 0) ThrowConstraint("update experiment: no experiment " + row.id);
  });
}

std::optional<ExperimentRow> Store::GetExperiment(std::string_view id) {
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT id, name, options_json, status, done, total, error, created_at_ms, finished_at_ms, "
      "summary_json, results_csv, report_html FROM experiments WHERE id = ?1");
  q->BindText(1, id);
  if (!q->Step()) return std::nullopt;
  ExperimentRow row = ReadExperimentHead(*q);
  row.summary_json = q->ColumnText(9);
  row.results_csv = q->ColumnText(10);
  row.report_html = q->ColumnText(11);
  return row;
}

std::vector<ExperimentRow> Store::ListExperiments(int limit) {
  std::vector<ExperimentRow> rows;
  if (limit <= 0) return rows;
  std::lock_guard lock(impl_->read_mu);
  auto q = impl_->read_db.Prepare(
      "SELECT id, name, options_json, status, done, total, error, created_at_ms, finished_at_ms "
      "FROM experiments ORDER BY created_at_ms DESC, rowid DESC LIMIT ?1");
  q->BindInt64(1, limit);
  while (q->Step()) rows.push_back(ReadExperimentHead(*q));
  return rows;
}

int Store::InterruptUnfinishedExperiments(std::int64_t now_ms) {
  int changed = 0;
  impl_->InWriteTransaction([&] {
    auto q = impl_->db.Prepare(
        "UPDATE experiments SET status = 'interrupted', finished_at_ms = ?1 WHERE status IN "
        "('queued', 'running')");
    q->BindInt64(1, now_ms);
    q->Run();
    changed = static_cast<int>(impl_->db.Changes());
  });
  return changed;
}

// ---- maintenance ----

bool Store::IntegrityCheck() {
  std::lock_guard lock(impl_->read_mu);
  try {
    sqlite::Statement q(impl_->read_db.get(), "PRAGMA integrity_check");
    std::vector<std::string> lines;
    while (q.Step()) lines.push_back(q.ColumnText(0));
    return lines.size() == 1 && lines.front() == "ok";
  } catch (const StoreError&) {
    return false;  // so damaged that the check itself cannot run
  }
}

std::string Store::ContentDigest() {
  std::lock_guard lock(impl_->read_mu);
  Database& db = impl_->read_db;
  ReadTransaction snapshot(db);
  std::string all = "user_version=" + std::to_string(UserVersion(db)) + "\n";
  std::vector<std::string> tables;
  {
    sqlite::Statement q(db.get(),
                        "SELECT name FROM sqlite_schema WHERE type = 'table' AND name NOT LIKE "
                        "'sqlite_%' ORDER BY name");
    while (q.Step()) tables.push_back(q.ColumnText(0));
  }
  for (const std::string& table : tables) {
    std::string quoted = "\"";
    for (const char c : table) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
    quoted += '"';
    sqlite::Statement q(db.get(), "SELECT * FROM " + quoted);
    std::vector<std::string> rows;
    while (q.Step()) {
      std::string row;
      for (int c = 0; c < q.ColumnCount(); ++c) AppendValue(q, c, &row);
      rows.push_back(std::move(row));
    }
    std::sort(rows.begin(), rows.end());
    all += "table " + quoted + " rows " + std::to_string(rows.size()) + "\n";
    for (const std::string& row : rows) {
      all += row;
      all += '\n';
    }
  }
  return Sha256Hex(all);
}

std::string Store::Pragma(std::string_view name) {
  const bool bare = !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || c == '_';
  });
  if (!bare)
    throw StoreError("pragma: not a bare pragma name: " + std::string(name), SQLITE_MISUSE);
  std::lock_guard lock(impl_->mu);
  sqlite::Statement q(impl_->db.get(), "PRAGMA " + std::string(name));
  return q.Step() ? q.ColumnText(0) : std::string();
}

StoreHealth Store::Health() const {
  std::lock_guard h(impl_->health_mu);
  return impl_->health;
}

bool Store::CheckWritable() {
  {
    std::lock_guard h(impl_->health_mu);
    if (impl_->health.writable) return true;
  }
  std::lock_guard lock(impl_->mu);
  const std::int64_t now = NowMs();
  if (now - impl_->last_probe_ms < kProbeIntervalMs) return false;
  impl_->last_probe_ms = now;
  // A session row with 1 MiB of configuration needs new pages (overflow pages) as a sample or a
  // snapshot would; it is deleted in the same transaction, so the content does not change, but
  // the commit still writes the pages.
  constexpr std::size_t kProbeBytes = 1024 * 1024;
  try {
    WriteTransaction txn(impl_->db);
    {
      auto q = impl_->db.Prepare(
          "INSERT INTO sessions (id, config_json, token_hash, observer_hash, phase, created_at_ms, "
          "updated_at_ms) VALUES ('~probe', ?1, '', '', 'probe', 0, 0)");
      const std::string filler(kProbeBytes, 'p');
      q->BindText(1, filler);
      q->Run();
    }
    impl_->db.Exec("DELETE FROM sessions WHERE id = '~probe'");
    txn.Commit();
  } catch (const StoreError& e) {
    if (!e.is_constraint()) impl_->RecordFailure(e);
    return false;
  }
  std::lock_guard h(impl_->health_mu);
  impl_->health.writable = true;
  impl_->health.since_ms = 0;
  return true;
}

void Store::SetMaxPageCount(std::int64_t pages) {
  std::lock_guard lock(impl_->mu);
  // sqlite never lowers the limit below the current size; 0 asks for its default (huge).
  const std::int64_t n = pages > 0 ? pages : std::int64_t{1073741823};
  impl_->db.Exec(("PRAGMA max_page_count = " + std::to_string(n)).c_str());
}

void Store::Checkpoint() {
  std::lock_guard lock(impl_->mu);
  const int rc = sqlite3_wal_checkpoint_v2(impl_->db.get(), nullptr, SQLITE_CHECKPOINT_TRUNCATE,
                                           nullptr, nullptr);
  if (rc != SQLITE_OK) sqlite::Fail(impl_->db.get(), "wal checkpoint");
}

}  // namespace notereach::server::store
