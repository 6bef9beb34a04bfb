// The rows of the experiments (the jobs of the paper's figures).
#include <mutex>

#include "store/store_internal.h"

namespace notereach::server::store {
using internal::OrNow;
using internal::ThrowConstraint;
namespace {

// Row reader, in the column order of the SELECTs below.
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

}  // namespace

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
}  // namespace notereach::server::store
