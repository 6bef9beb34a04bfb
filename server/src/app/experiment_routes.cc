// The experiments' routes (/api/v1/experiments...) and what the runner reports of each job.
#include "app/lab_server.h"
#include "app/request_fields.h"
#include "codec/json_fields.h"
#include "log/log.h"
#include "store/tokens.h"

namespace notereach::server::app {

using json = nlohmann::json;

namespace {

constexpr int kDefaultListLimit = 50;
constexpr int kMaxListLimit = 500;

json ExperimentOptionsEcho(const store::ExperimentRow& row) {
  try {
    return json::parse(row.options_json);
  } catch (const std::exception&) {
    return json::object();
  }
}

}  // namespace

using net::HttpError;
using net::Request;
using net::Response;

json LabServer::DescribeExperiment(const store::ExperimentRow& row) const {
  json j = {{"id", row.id},
            {"name", row.name},
            {"status", row.status},
            {"options", ExperimentOptionsEcho(row)},
            {"progress", {{"done", row.done}, {"total", row.total}}},
            {"created_at", row.created_at_ms},
            {"finished_at", row.finished_at_ms ? json(row.finished_at_ms) : json(nullptr)},
            {"error", row.error.empty() ? json(nullptr) : json(row.error)}};
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = experiment_eta_.find(row.id);
    j["eta_s"] = it == experiment_eta_.end() || it->second < 0 ? json(nullptr) : json(it->second);
    if (const auto c = experiment_cluster_.find(row.id); c != experiment_cluster_.end()) j.update(c->second);
  }
  json summary = nullptr;
  if (!row.summary_json.empty()) {
    try {
      summary = json::parse(row.summary_json);
    } catch (const std::exception&) {
    }
  }
  j["summary"] = std::move(summary);
  j["links"] = {{"csv", "/api/v1/experiments/" + row.id + "/results.csv"},
                {"summary", "/api/v1/experiments/" + row.id + "/summary.json"},
                {"report", "/api/v1/experiments/" + row.id + "/report.html"},
                {"files", "/api/v1/experiments/" + row.id + "/files"}};
  return j;
}

void LabServer::OnExperimentUpdate(const jobs::JobUpdate& u) {
  if (!store_) return;
  auto row = store_->GetExperiment(u.id);
  if (!row) return;
  row->status = u.status;
  row->done = u.done;
  row->total = u.total;
  if (!u.error.empty()) row->error = u.error;
  if (u.status == "done") {
    row->summary_json = u.summary_json;
    row->results_csv = u.results_csv;
    row->report_html = u.report_html;
  }
  if (u.status == "done" || u.status == "failed" || u.status == "cancelled" || u.status == "interrupted") {
    row->finished_at_ms = store::NowMs();
  }
  try {
    store_->UpdateExperiment(*row);
  } catch (const std::exception& e) {
    log::Write(log::Level::kError, "cannot store an experiment's update", {{"experiment", u.id}, {"error", e.what()}});
  }
  std::lock_guard<std::mutex> lock(mutex_);
  experiment_eta_[u.id] = u.eta_s;
  if (!u.slurm_array_job.empty()) {
    json shards = json::array();
    for (const jobs::JobUpdate::Shard& sh : u.shards) {
      shards.push_back({{"index", sh.index}, {"state", sh.state}, {"done", sh.done}, {"total", sh.total}});
    }
    experiment_cluster_[u.id] = {{"backend", "slurm"},
                                 {"slurm", {{"array_job", u.slurm_array_job}, {"merge_job", u.slurm_merge_job}}},
                                 {"shards", std::move(shards)}};
  }
}

void LabServer::AddExperimentRoutes(RouteTable& router) {
  const int depth = options_.http.limits.max_json_depth;

  router.Add("POST", "/api/v1/experiments", [this, depth](Request& r) {
    RequireAdmin(r, "to start experiments");
    const json body = BodyObject(r, depth);
    RequireWritable();
    jobs::ExperimentSpec spec;
    try {
      spec = jobs::ParseExperimentRequest(body);
    } catch (const std::invalid_argument& e) {
      throw HttpError(400, "Bad experiment", e.what());
    }
    store::ExperimentRow row;
    row.id = store::NewId();
    row.name = spec.name;
    row.options_json = spec.options.dump();
    row.status = "queued";
    row.created_at_ms = store::NowMs();
    store_->CreateExperiment(row);
    try {
      runner_->Submit(row.id, spec);
    } catch (const std::length_error& e) {
      row.status = "failed";
      row.error = e.what();
      row.finished_at_ms = store::NowMs();
      store_->UpdateExperiment(row);
      throw HttpError(429, "Too many experiments", e.what());
    }
    Response resp = JsonResponse(202, DescribeExperiment(*store_->GetExperiment(row.id)));
    resp.headers.emplace_back("Location", "/api/v1/experiments/" + row.id);
    return resp;
  });
  router.Add("GET", "/api/v1/experiments", [this](Request& r) {
    // Experiments are the operator's: with --admin-token, reading them needs it too.
    RequireAdmin(r, "to read experiments");
    const int limit = static_cast<int>(QueryInt(r, "limit", kDefaultListLimit, 1, kMaxListLimit));
    json list = json::array();
    for (const auto& row : store_->ListExperiments(limit)) list.push_back(DescribeExperiment(row));
    return JsonResponse(200, {{"experiments", std::move(list)}});
  });
  auto experiment = [this](Request& r) {
    RequireAdmin(r, "to read experiments");
    auto row = store_->GetExperiment(r.params.at("id"));
    if (!row) throw HttpError(404, "Not Found", "no such experiment");
    return *row;
  };
  router.Add("GET", "/api/v1/experiments/{id}", [this, experiment](Request& r) {
    return JsonResponse(200, DescribeExperiment(experiment(r)));
  });
  router.Add("POST", "/api/v1/experiments/{id}/cancel", [this, experiment, depth](Request& r) {
    RequireAdmin(r, "to cancel experiments");
    const json body = BodyObject(r, depth);
    JsonFields(body).OnlyKnown({});
    const auto row = experiment(r);
    if (!runner_->Cancel(row.id)) throw HttpError(409, "Conflict", "the experiment is " + row.status + ", not running or queued");
    return JsonResponse(200, DescribeExperiment(experiment(r)));
  });
  auto artefact = [experiment](const char* type, std::string store::ExperimentRow::*field) {
    return [experiment, type, field](Request& r) {
      const auto row = experiment(r);
      if (row.status != "done") throw HttpError(409, "Conflict", "the experiment is " + row.status + ", not done");
      Response resp;
      resp.content_type = type;
      resp.body = row.*field;
      // The report is self-contained HTML/SVG with inline styles and no script.
      resp.headers.emplace_back("Content-Security-Policy",
                                "default-src 'none'; style-src 'unsafe-inline'; img-src data:; frame-ancestors 'self'");
      return resp;
    };
  };
  // Every file the experiment wrote (per-sample curves.csv, per-run CSVs, SVG figures), by name.
  router.Add("GET", "/api/v1/experiments/{id}/files", [this, experiment](Request& r) {
    const auto row = experiment(r);
    json files = json::array();
    for (const auto& f : runner_->OutFiles(row.id)) {
      files.push_back({{"name", f.name}, {"bytes", f.bytes}, {"href", "/api/v1/experiments/" + row.id + "/files/" + f.name}});
    }
    return JsonResponse(200, {{"files", std::move(files)}});
  });
  router.Add("GET", "/api/v1/experiments/{id}/files/{name}", [this, experiment](Request& r) {
    const auto row = experiment(r);
    const std::string& name = r.params.at("name");
    Response resp;
    try {
      resp.body = runner_->ReadOutFile(row.id, name);
    } catch (const std::invalid_argument& e) {
      throw HttpError(404, "Not Found", e.what());
    } catch (const std::length_error& e) {
      throw HttpError(413, "Too large", e.what());
    } catch (const std::runtime_error& e) {
      throw HttpError(500, "Cannot read", e.what());
    }
    const std::string ext = name.substr(name.rfind('.'));
    resp.content_type = ext == ".csv" ? "text/csv" : ext == ".json" ? "application/json"
                        : ext == ".svg" ? "image/svg+xml" : "text/html; charset=utf-8";
    resp.headers.emplace_back("Content-Security-Policy",
                              "default-src 'none'; style-src 'unsafe-inline'; img-src data:; frame-ancestors 'self'");
    return resp;
  });
  router.Add("GET", "/api/v1/experiments/{id}/results.csv", artefact("text/csv", &store::ExperimentRow::results_csv));
  router.Add("GET", "/api/v1/experiments/{id}/summary.json",
             artefact("application/json", &store::ExperimentRow::summary_json));
  router.Add("GET", "/api/v1/experiments/{id}/report.html", artefact("text/html; charset=utf-8", &store::ExperimentRow::report_html));
}

}  // namespace notereach::server::app
