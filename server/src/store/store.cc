// The store: opening it (two connections, the pragmas, the migration), the write path's health,
// and maintenance. The rows: store_sessions.cc, store_experiments.cc; the schema: store_schema.cc.
#include "store/store.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <utility>

#include "store/sqlite.h"
#include "store/store_internal.h"
#include "store/tokens.h"

namespace notereach::server::store {
namespace {

using internal::Migrate;
using internal::UserVersion;
using sqlite::Database;
using sqlite::ReadTransaction;
using sqlite::WriteTransaction;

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

void Store::Impl::RecordFailure(const StoreError& e) {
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
