#pragma once

// Thin RAII wrappers over the sqlite3 C API, private to the store. Every failure throws
// StoreError carrying sqlite's message (sqlite3_errmsg) and extended result code.

#include <sqlite3.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <unordered_map>

#include "store/store_error.h"

namespace notereach::server::store::sqlite {

/// Throws StoreError "`what`: <sqlite3_errmsg(db)>" with the connection's extended error code.
[[noreturn]] void Fail(sqlite3* db, std::string_view what);
/// Throws StoreError "`what`: <sqlite3_errstr(rc)>" when no connection can say more.
[[noreturn]] void FailCode(int rc, std::string_view what);

/// One prepared statement; finalized on destruction. Text and blobs are bound without copying
/// (SQLITE_STATIC): the bound bytes must outlive the last Step() before Reset().
class Statement {
 public:
  /// Prepares `sql` (a single statement) on `db`; throws StoreError on a syntax or schema error.
  Statement(sqlite3* db, std::string_view sql);
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  ~Statement();

  /// Parameters are 1-based, as in sqlite.
  void BindInt64(int index, std::int64_t value);
  void BindText(int index, std::string_view text);
  void BindBlob(int index, std::string_view bytes);
  void BindNull(int index);

  /// Runs one step: true when a row is ready, false when the statement is done.
  bool Step();
  /// Runs a statement that returns no rows to completion; throws if it returns one.
  void Run();
  /// Resets the statement and clears its bindings; never throws.
  void Reset() noexcept;

  int ColumnCount() const;
  /// SQLITE_INTEGER, SQLITE_FLOAT, SQLITE_TEXT, SQLITE_BLOB or SQLITE_NULL.
  int ColumnType(int column) const;
  std::int64_t ColumnInt64(int column) const;
  double ColumnDouble(int column) const;
  /// The column's bytes as text (embedded NULs kept); "" for NULL.
  std::string ColumnText(int column) const;
  /// The column's bytes as a blob; "" for NULL or a zero-length blob.
  std::string ColumnBlob(int column) const;

  sqlite3_stmt* get() const { return stmt_; }

 private:
  [[noreturn]] void FailStep(int rc) const;

  sqlite3* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
};

/// A cached statement borrowed for one use: reset (bindings cleared) when it goes out of scope,
/// so that a cached statement never holds a read transaction open nor points at freed bytes.
class ScopedStatement {
 public:
  explicit ScopedStatement(Statement& statement) : statement_(&statement) {}
  ScopedStatement(const ScopedStatement&) = delete;
  ScopedStatement& operator=(const ScopedStatement&) = delete;
  ~ScopedStatement() { statement_->Reset(); }

  Statement* operator->() const { return statement_; }
  Statement& operator*() const { return *statement_; }

 private:
  Statement* statement_;
};

/// One connection, closed on destruction, with a cache of prepared statements keyed by their SQL.
class Database {
 public:
  /// sqlite3_open_v2(path, flags) with extended result codes; throws StoreError on failure.
  /// Opening touches nothing on disk yet: sqlite reads the file at the first statement.
  static Database Open(const std::filesystem::path& path, int flags);

  Database() = default;
  Database(Database&& other) noexcept;
  Database& operator=(Database&& other) noexcept;
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;
  ~Database();

  sqlite3* get() const { return db_; }

  /// Runs one or more statements that return nothing (sqlite3_exec).
  void Exec(const char* sql);
  /// The first column of the first row of `sql` as an integer (0 if no row).
  std::int64_t QueryInt64(const char* sql);
  /// The first column of the first row of `sql` as text ("" if no row).
  std::string QueryText(const char* sql);

  /// Rows changed by the last INSERT/UPDATE/DELETE (cascaded deletes not counted).
  std::int64_t Changes() const { return sqlite3_changes64(db_); }

  /// The cached prepared statement for `sql` (prepared on first use), reset after this use.
  /// A statement must not be borrowed twice at once.
  ScopedStatement Prepare(const char* sql);
  /// Finalizes every cached statement (before a schema change, or before closing).
  void ClearCache() noexcept { cache_.clear(); }

 private:
  explicit Database(sqlite3* db) : db_(db) {}
  void Close() noexcept;

  sqlite3* db_ = nullptr;
  std::unordered_map<std::string, Statement> cache_;
};

/// BEGIN IMMEDIATE on construction (the write lock is taken up front, so busy_timeout applies
/// and no read-to-write upgrade can fail with SQLITE_BUSY); ROLLBACK on destruction unless
/// Commit() succeeded, so any exception in between leaves the database unchanged.
class WriteTransaction {
 public:
  explicit WriteTransaction(Database& db);
  WriteTransaction(const WriteTransaction&) = delete;
  WriteTransaction& operator=(const WriteTransaction&) = delete;
  ~WriteTransaction();

  void Commit();

 private:
  Database& db_;
  bool done_ = false;
};

/// BEGIN (deferred) on construction, so that several reads see one snapshot; ended on destruction.
class ReadTransaction {
 public:
  explicit ReadTransaction(Database& db);
  ReadTransaction(const ReadTransaction&) = delete;
  ReadTransaction& operator=(const ReadTransaction&) = delete;
  ~ReadTransaction();

 private:
  Database& db_;
};

}  // namespace notereach::server::store::sqlite
