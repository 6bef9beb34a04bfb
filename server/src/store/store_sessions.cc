// The rows of a session: the session itself, its demonstration, samples, snapshots and
// evaluations.
#include <algorithm>
#include <mutex>
#include <utility>

#include "store/store_internal.h"

namespace notereach::server::store {
using internal::OrNow;
using internal::ThrowConstraint;
namespace {

// Row reader, in the column order of the SELECTs below.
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

}  // namespace

std::int64_t Store::Impl::LastSeq(std::string_view session_id, std::string_view kind) {
  auto q =
      db.Prepare("SELECT coalesce(max(seq), 0) FROM samples WHERE session_id = ?1 AND kind = ?2");
  q->BindText(1, session_id);
  q->BindText(2, kind);
  return q->Step() ? q->ColumnInt64(0) : 0;
}

void Store::Impl::InsertSample(const SampleRow& row) {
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

void Store::Impl::InsertSnapshot(const SnapshotRow& row) {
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
}  // namespace notereach::server::store
