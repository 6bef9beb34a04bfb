#pragma once

#include <stdexcept>
#include <string>

namespace notereach::server::store {

/// SQLITE_CONSTRAINT, named here so that this header need not include sqlite3.h (checked in
/// sqlite.cc).
inline constexpr int kSqliteConstraint = 19;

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

 private:
  int code_ = 0;
};

}  // namespace notereach::server::store
