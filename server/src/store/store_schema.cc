// The schema: one migration step per version, and the loop that runs them (Store::Open).
#include <cstdio>
#include <iterator>

#include "store/store_internal.h"

namespace notereach::server::store {
namespace {

using sqlite::Database;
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

}  // namespace

namespace internal {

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

}  // namespace internal
}  // namespace notereach::server::store
