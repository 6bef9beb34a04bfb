#pragma once
// What the store's files share privately (store.cc, store_schema.cc, store_sessions.cc,
// store_experiments.cc): the two connections and the write path (Store::Impl), the migration of
// the schema, and the helpers of the row writers. Not part of store/store.h.

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <string_view>

#include "store/sqlite.h"
#include "store/store.h"

namespace notereach::server::store {
namespace internal {

[[noreturn]] inline void ThrowConstraint(const std::string& what) {
  throw StoreError(what, kSqliteConstraint);
}

inline std::int64_t OrNow(std::int64_t ms) { return ms != 0 ? ms : NowMs(); }

int UserVersion(sqlite::Database& db);
/// Migrates `db` to kSchemaVersion, one step per transaction (store_schema.cc).
void Migrate(sqlite::Database& db);

}  // namespace internal

struct Store::Impl {
  std::filesystem::path path;
  // Two connections: every write goes through `db` (one writer by construction), every read
  // through `read_db` (query_only). In WAL mode a read sees the last commit and never waits for a
  // commit's fsync, and a stream of reads cannot starve the writer.
  std::mutex mu;  // guards db and every statement cached in it
  sqlite::Database db;
  std::mutex read_mu;  // guards read_db and every statement cached in it
  sqlite::Database read_db;

  // The highest seq of (session, kind): its count, since seqs are dense from 1.
  std::int64_t LastSeq(std::string_view session_id, std::string_view kind);
  // Inside a write transaction (store_sessions.cc); throw StoreError (constraint) for a seq that
  // is not the next one, or a snapshot past the samples of its kind.
  void InsertSample(const SampleRow& row);
  void InsertSnapshot(const SnapshotRow& row);

  // Runs `write` in one BEGIN IMMEDIATE transaction under the mutex; rolled back if it throws.
  // A storage error (anything but a constraint) makes the store not writable until a probe
  // succeeds (CheckWritable).
  template <typename Write>
  void InWriteTransaction(Write&& write) {
    std::lock_guard lock(mu);
    try {
      sqlite::WriteTransaction txn(db);
      write();
      txn.Commit();
    } catch (const StoreError& e) {
      if (!e.is_constraint()) RecordFailure(e);
      throw;
    }
    // A write that succeeds does not make the store writable again: a small update fits in the
    // pages it has even on a full disk. Only CheckWritable()'s probe, which needs new pages, does.
  }

  // Counts a storage error and marks the store not writable (store.cc).
  void RecordFailure(const StoreError& e);

  mutable std::mutex health_mu;  // guards health
  StoreHealth health;
  std::int64_t last_probe_ms = 0;  // under mu
};

}  // namespace notereach::server::store
