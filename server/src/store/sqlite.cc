#include "store/sqlite.h"

#include <limits>
#include <utility>

namespace notereach::server::store::sqlite {

static_assert(kSqliteConstraint == SQLITE_CONSTRAINT);
static_assert(kSqliteFull == SQLITE_FULL && kSqliteBusy == SQLITE_BUSY && kSqliteLocked == SQLITE_LOCKED);
static_assert(kSqliteReadonly == SQLITE_READONLY && kSqliteIoerr == SQLITE_IOERR);

namespace {

// SQLITE_STATIC, spelt without the C-style cast of the macro.
constexpr sqlite3_destructor_type kStatic = nullptr;

// A non-null pointer for empty text or blobs: sqlite binds NULL for a null pointer.
const char* NonNull(std::string_view bytes) { return bytes.data() != nullptr ? bytes.data() : ""; }

}  // namespace

void Fail(sqlite3* db, std::string_view what) {
  std::string message(what);
  message += ": ";
  message += db != nullptr ? sqlite3_errmsg(db) : "out of memory";
  throw StoreError(message, db != nullptr ? sqlite3_extended_errcode(db) : SQLITE_NOMEM);
}

void FailCode(int rc, std::string_view what) {
  std::string message(what);
  message += ": ";
  message += sqlite3_errstr(rc);
  throw StoreError(message, rc);
}

// ---- Statement ----

Statement::Statement(sqlite3* db, std::string_view sql) : db_(db) {
  if (sql.size() > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    FailCode(SQLITE_TOOBIG, "prepare");
  }
  const int rc = sqlite3_prepare_v2(db, sql.data(), static_cast<int>(sql.size()), &stmt_, nullptr);
  if (rc != SQLITE_OK) {
    std::string what = "prepare \"";
    what += sql;
    what += '"';
    sqlite3_finalize(stmt_);
    stmt_ = nullptr;
    Fail(db, what);
  }
}

Statement::Statement(Statement&& other) noexcept
    : db_(std::exchange(other.db_, nullptr)), stmt_(std::exchange(other.stmt_, nullptr)) {}

Statement& Statement::operator=(Statement&& other) noexcept {
  if (this != &other) {
    sqlite3_finalize(stmt_);
    db_ = std::exchange(other.db_, nullptr);
    stmt_ = std::exchange(other.stmt_, nullptr);
  }
  return *this;
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

void Statement::BindInt64(int index, std::int64_t value) {
  if (sqlite3_bind_int64(stmt_, index, value) != SQLITE_OK) Fail(db_, "bind");
}

void Statement::BindText(int index, std::string_view text) {
  if (sqlite3_bind_text64(stmt_, index, NonNull(text), text.size(), kStatic, SQLITE_UTF8) !=
      SQLITE_OK) {
    Fail(db_, "bind text");
  }
}

void Statement::BindBlob(int index, std::string_view bytes) {
  if (sqlite3_bind_blob64(stmt_, index, NonNull(bytes), bytes.size(), kStatic) != SQLITE_OK) {
    Fail(db_, "bind blob");
  }
}

void Statement::BindNull(int index) {
  if (sqlite3_bind_null(stmt_, index) != SQLITE_OK) Fail(db_, "bind null");
}

bool Statement::Step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  FailStep(rc);
}

void Statement::Run() {
  if (Step()) {
    std::string what = "statement returned a row: ";
    what += sqlite3_sql(stmt_);
    throw StoreError(what, SQLITE_MISUSE);
  }
}

void Statement::FailStep(int rc) const {
  // With sqlite3_prepare_v2 the step's own code is the error; errmsg explains it.
  std::string message = "step \"";
  message += sqlite3_sql(stmt_);
  message += "\": ";
  message += sqlite3_errmsg(db_);
  const int extended = sqlite3_extended_errcode(db_);
  throw StoreError(message, (extended & 0xff) == (rc & 0xff) ? extended : rc);
}

void Statement::Reset() noexcept {
  if (stmt_ == nullptr) return;
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

int Statement::ColumnCount() const { return sqlite3_column_count(stmt_); }
int Statement::ColumnType(int column) const { return sqlite3_column_type(stmt_, column); }
std::int64_t Statement::ColumnInt64(int column) const {
  return sqlite3_column_int64(stmt_, column);
}
double Statement::ColumnDouble(int column) const { return sqlite3_column_double(stmt_, column); }

std::string Statement::ColumnText(int column) const {
  const unsigned char* text = sqlite3_column_text(stmt_, column);
  const int n = sqlite3_column_bytes(stmt_, column);  // after the conversion, as sqlite requires
  if (text == nullptr || n <= 0) return {};
  return std::string(reinterpret_cast<const char*>(text), static_cast<std::size_t>(n));
}

std::string Statement::ColumnBlob(int column) const {
  const void* blob = sqlite3_column_blob(stmt_, column);
  const int n = sqlite3_column_bytes(stmt_, column);
  if (blob == nullptr || n <= 0) return {};
  return std::string(static_cast<const char*>(blob), static_cast<std::size_t>(n));
}

// ---- Database ----

Database Database::Open(const std::filesystem::path& path, int flags) {
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &db, flags, nullptr);
  if (rc != SQLITE_OK) {
    const std::string what = "open " + path.string();
    if (db == nullptr) FailCode(rc, what);
    std::string message = what + ": " + sqlite3_errmsg(db);
    const int code = sqlite3_extended_errcode(db);
    sqlite3_close_v2(db);
    throw StoreError(message, code);
  }
  sqlite3_extended_result_codes(db, 1);
  return Database(db);
}

Database::Database(Database&& other) noexcept
    : db_(std::exchange(other.db_, nullptr)), cache_(std::move(other.cache_)) {}

Database& Database::operator=(Database&& other) noexcept {
  if (this != &other) {
    Close();
    db_ = std::exchange(other.db_, nullptr);
    cache_ = std::move(other.cache_);
  }
  return *this;
}

Database::~Database() { Close(); }

void Database::Close() noexcept {
  cache_.clear();  // finalize before closing, so the close really closes
  if (db_ != nullptr) sqlite3_close_v2(db_);
  db_ = nullptr;
}

void Database::Exec(const char* sql) {
  char* error = nullptr;
  const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &error);
  if (rc != SQLITE_OK) {
    std::string message = "exec: ";
    message += error != nullptr ? error : sqlite3_errstr(rc);
    sqlite3_free(error);
    throw StoreError(message, sqlite3_extended_errcode(db_));
  }
}

std::int64_t Database::QueryInt64(const char* sql) {
  Statement statement(db_, sql);
  return statement.Step() ? statement.ColumnInt64(0) : 0;
}

std::string Database::QueryText(const char* sql) {
  Statement statement(db_, sql);
  return statement.Step() ? statement.ColumnText(0) : std::string();
}

ScopedStatement Database::Prepare(const char* sql) {
  auto it = cache_.find(sql);
  if (it == cache_.end()) it = cache_.emplace(sql, Statement(db_, sql)).first;
  return ScopedStatement(it->second);
}

// ---- WriteTransaction ----

WriteTransaction::WriteTransaction(Database& db) : db_(db) {
  db_.Prepare("BEGIN IMMEDIATE")->Run();
}

WriteTransaction::~WriteTransaction() {
  if (done_ || sqlite3_get_autocommit(db_.get()) != 0) return;  // committed, or sqlite rolled back
  try {
    db_.Prepare("ROLLBACK")->Run();
  } catch (const StoreError&) {
    // Nothing more can be done here: sqlite rolls back a hot journal/WAL on the next open.
  }
}

void WriteTransaction::Commit() {
  db_.Prepare("COMMIT")->Run();
  done_ = true;
}

// ---- ReadTransaction ----

ReadTransaction::ReadTransaction(Database& db) : db_(db) { db_.Prepare("BEGIN")->Run(); }

ReadTransaction::~ReadTransaction() {
  if (sqlite3_get_autocommit(db_.get()) != 0) return;
  try {
    db_.Prepare("ROLLBACK")->Run();  // nothing was written; ends the read snapshot
  } catch (const StoreError&) {
  }
}

}  // namespace notereach::server::store::sqlite
