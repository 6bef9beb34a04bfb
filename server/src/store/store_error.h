#pragma once

#include <stdexcept>
#include <string>

namespace notereach::server::store {

/// SQLITE_CONSTRAINT, named here so that this header need not include sqlite3.h (checked in
/// sqlite.cc).
inline constexpr int kSqliteConstraint = 19;
inline constexpr int kSqliteFull = 13;    ///< SQLITE_FULL
inline constexpr int kSqliteBusy = 5;     ///< SQLITE_BUSY
inline constexpr int kSqliteLocked = 6;   ///< SQLITE_LOCKED
inline constexpr int kSqliteReadonly = 8; ///< SQLITE_READONLY
inline constexpr int kSqliteIoerr = 10;   ///< SQLITE_IOERR

/// A failure of the store: an sqlite error (with sqlite's message and extended result code) or a
/// violated store precondition (a seq gap, an unknown id), reported as a constraint failure.
class StoreError : public std::runtime_error {
 public:
  using runtime_error::runtime_error;
  StoreError(const std::string& what, int sqlite_code)
      : std::runtime_error(what), code_(sqlite_code) {}

  /// sqlite's extended result code (SQLITE_CONSTRAINT_* for precondition failures of the store,
  /// SQLITE_NOTADB, SQLITE_IOERR_*, ...); 0 when none applies.
  int code() const { return code_; }
  /// True for errors caused by the data given (duplicate id, seq gap, unknown session, bad kind):
  /// the request was wrong, the database is fine and unchanged.
  bool is_constraint() const { return (code_ & 0xff) == kSqliteConstraint; }
  /// SQLITE_FULL: the disk (or the database's size limit) is full; writes fail until space
  /// returns. Reported as 507 Insufficient Storage.
  bool is_full() const { return (code_ & 0xff) == kSqliteFull; }
  /// SQLITE_BUSY or SQLITE_LOCKED: another connection held the lock past the busy timeout.
  bool is_busy() const { return (code_ & 0xff) == kSqliteBusy || (code_ & 0xff) == kSqliteLocked; }

 private:
  int code_ = 0;
};

}  // namespace notereach::server::store
