#include "app/lab_server.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <optional>
#include <stdexcept>

#include "app/request_fields.h"
#include "log/log.h"
#include "notereach/server/json_codec.h"
#include "notereach/sim/keyboard.h"
#include "store/tokens.h"

namespace notereach::server::app {
namespace {

using json = nlohmann::json;
using net::HttpError;
using net::Request;
using net::Response;

constexpr int kMaxGoalDraws = 5000;
constexpr int kMaxPageLimit = 1000;
constexpr int kDefaultPageLimit = 100;
// Retry-After (s) of storage problems: a full disk needs an operator; I/O errors and a busy
// database may pass sooner.
constexpr int kRetryAfterFullS = 30;
constexpr int kRetryAfterStorageS = 5;
constexpr int kRetryAfterBusyS = 1;
// Retry-After (s) of an evaluation, or draws of p(X|S=g), being computed.
constexpr int kRetryAfterEvaluationS = 1;
constexpr int kRetryAfterSamplesS = 1;

std::int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

Response JsonResponse(int status, const json& body) {
  Response r;
  r.status = status;
  r.content_type = "application/json";
  r.body = body.dump(-1, ' ', false, json::error_handler_t::replace);
  return r;
}

std::string Bearer(const std::string& authorization) { return net::BearerToken(authorization); }

// Session errors → problems.
template <typename F>
auto Guard(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const HttpError&) {
    throw;
  } catch (const Conflict& e) {
    throw HttpError(409, "Conflict", e.what());
  } catch (const std::invalid_argument& e) {
    throw HttpError(400, "Bad request", e.what());
  } catch (const std::length_error& e) {
    throw HttpError(429, "Too many jobs", e.what());
  }
}

// A storage failure as one problem: 507 when the disk (or the database's size cap) is full, 503
// for the others (I/O error, read-only, busy past the timeout), each with a Retry-After.
Response StorageProblem(int sqlite_code, const std::string& what) {
  const int primary = sqlite_code & 0xff;
  const bool full = primary == store::kSqliteFull;
  const bool busy = primary == store::kSqliteBusy || primary == store::kSqliteLocked;
  Response r = net::Problem(full ? 507 : 503, full ? "Insufficient Storage" : "Storage Unavailable",
                            std::string(full ? "the database cannot grow (disk full): "
                                             : "the database cannot be written now: ") +
                                what.substr(0, 200) + "; nothing acknowledged was lost, try again later");
  r.headers.emplace_back("Retry-After", std::to_string(full ? kRetryAfterFullS : busy ? kRetryAfterBusyS : kRetryAfterStorageS));
  return r;
}

json ExperimentOptionsEcho(const store::ExperimentRow& row) {
  try {
    return json::parse(row.options_json);
  } catch (const std::exception&) {
    return json::object();
  }
}


// The answer while a result computed on a pool is not current: nullopt when an older one can be
// served; else 503 if the pool refused the work, 202 if it is being computed (Retry-After both).
std::optional<Response> NotReady(bool refused, bool have_last, int retry_after_s, const std::string& what) {
  if (have_last) return std::nullopt;
  Response resp = refused ? net::Problem(503, "Busy", "too many " + what + " are being computed; try again")
                          : JsonResponse(202, {{"status", "computing"}, {"current", false}});
  resp.headers.emplace_back("Retry-After", std::to_string(retry_after_s));
  return resp;
}

}  // namespace

LabServer::LabServer(LabServerOptions options) : options_(std::move(options)), instance_(store::NewId()) {}

LabServer::~LabServer() { Stop(); }

std::shared_ptr<TeachingSession> LabServer::Find(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

LabServer::Role LabServer::RoleFor(const std::string& session_id, const std::string& token) {
  if (token.empty()) return Role::kNone;
  if (!options_.admin_token.empty() && store::ConstantTimeEqual(token, options_.admin_token)) return Role::kInstructor;
  const std::string hash = store::HashToken(token);
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = tokens_.find(hash);
  if (it == tokens_.end() || it->second.first != session_id) return Role::kNone;
  return it->second.second;
}

std::pair<std::shared_ptr<TeachingSession>, LabServer::Role> LabServer::Authorize(const Request& r, Role need) {
  const std::string token = Bearer(r.authorization);
  if (token.empty()) throw HttpError(401, "Unauthorized", "send Authorization: Bearer TOKEN (the session's token)");
  const std::string id = r.params.at("id");
  const Role role = RoleFor(id, token);
  if (role == Role::kNone) {
    bool known = !options_.admin_token.empty() && store::ConstantTimeEqual(token, options_.admin_token);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      known = known || tokens_.count(store::HashToken(token)) > 0;
    }
    if (!known) throw HttpError(401, "Unauthorized", "the token is not valid");
    throw HttpError(404, "Not Found", "no such session for this token");
  }
  auto session = Find(id);
  if (!session) throw HttpError(404, "Not Found", "no such session");
  if (need == Role::kInstructor && role != Role::kInstructor) {
    throw HttpError(403, "Forbidden", "an observer token may only read this session");
  }
  return {session, role};
}

void LabServer::PruneRetired() {
  std::vector<std::shared_ptr<TeachingSession>> finished;  // destroyed outside the lock
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = retired_.begin(); it != retired_.end();) {
    if ((*it)->worker_finished()) {
      finished.push_back(std::move(*it));
      it = retired_.erase(it);
    } else {
      ++it;
    }
  }
}

void LabServer::RequireWritable() {
  // New work is refused while the store cannot write (it would fail on its first sample).
  if (store_->CheckWritable()) return;
  const store::StoreHealth h = store_->Health();
  throw store::StoreError(h.last_error, h.last_code);  // → 507/503 (the route wrapper)
}

void LabServer::RequireAdminToRead(const Request& r) const {
  // Experiments are the operator's: with --admin-token, reading them needs it too.
  if (!options_.admin_token.empty() && !store::ConstantTimeEqual(Bearer(r.authorization), options_.admin_token)) {
    throw HttpError(401, "Unauthorized", "this server needs the admin token to read experiments");
  }
}

TeachingSession::Emit LabServer::EmitterFor(const std::string& id) {
  // Through the gate: a worker abandoned at shutdown may outlive this server.
  return [this, gate = emit_gate_, id](const json& m) {
    std::lock_guard<std::mutex> lock(gate->mutex);
    if (gate->open) Broadcast(id, m);
  };
}

void LabServer::Broadcast(const std::string& session_id, const json& message) {
  auto text = std::make_shared<const std::string>(message.dump(-1, ' ', false, json::error_handler_t::replace));
  std::vector<std::shared_ptr<net::WsConnection>> targets;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, f] : followers_) {
      if (f.authed && f.session == session_id) targets.push_back(f.connection);
    }
  }
  for (const auto& c : targets) c->Send(text);  // never blocks; a client that lags is dropped
}

json LabServer::Hello(const std::shared_ptr<TeachingSession>& session, Role role) const {
  json s = session->Describe();
  s["role"] = role == Role::kInstructor ? "instructor" : "observer";
  return {{"type", "hello"},
          {"instance", instance_},
          {"version", NOTEREACH_VERSION},
          {"capabilities", json::array({"state", "event", "sample", "candidates", "metrics", "progress", "error"})},
          {"session", std::move(s)}};
}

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
                {"report", "/api/v1/experiments/" + row.id + "/report.html"}};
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
    row->finished_at_ms = NowMs();
  }
  try {
    store_->UpdateExperiment(*row);
  } catch (const std::exception& e) {
    log::Write(log::Level::kError, "cannot store an experiment's update", {{"experiment", u.id}, {"error", e.what()}});
  }
  std::lock_guard<std::mutex> lock(mutex_);
  experiment_eta_[u.id] = u.eta_s;
}

net::Router LabServer::BuildRouter() {
  net::Router routes;
  // Every route answers a storage failure the same way (one place): 507 or 503 with Retry-After.
  struct Wrapped {
    net::Router& router;
    void Add(std::string method, std::string pattern, net::Handler handler) {
      router.Add(std::move(method), std::move(pattern), [handler = std::move(handler)](Request& r) -> Response {
        try {
          return handler(r);
        } catch (const store::StoreError& e) {
          if (e.is_constraint()) throw;
          return StorageProblem(e.code(), e.what());
        }
      });
    }
  } router{routes};
  const int depth = options_.http.limits.max_json_depth;

  router.Add("GET", "/api/v1/health", [this](Request&) {
    // While the store cannot write this probes it (at most once a second, Store::CheckWritable),
    // so health turns "ok" again on its own when space returns.
    const bool writable = store_ && store_->CheckWritable();
    json j = {{"status", writable ? "ok" : "degraded"}, {"version", NOTEREACH_VERSION}, {"instance", instance_}};
    if (!writable && store_) {
      const store::StoreHealth h = store_->Health();
      j["storage"] = {{"writable", false}, {"error", h.last_error.substr(0, 200)}, {"since", h.since_ms}};
    }
    return JsonResponse(200, j);
  });
  router.Add("GET", "/api/v1/openapi.json", [](Request&) {
    Response r;
    r.body = OpenApiText();
    return r;
  });
  router.Add("GET", "/api/v1/metrics", [this](Request&) {
    json m = http_ ? http_->Metrics() : json::object();
    std::lock_guard<std::mutex> lock(mutex_);
    int busy = 0;
    for (const auto& [id, s] : sessions_) busy += s->busy();
    m["sessions"] = {{"count", sessions_.size()}, {"busy", busy}, {"followers", followers_.size()}};
    if (runner_) m["experiments"] = {{"running", runner_->running()}, {"queued", runner_->queued()}};
    if (store_) {
      const store::StoreHealth h = store_->Health();
      m["storage"] = {{"writable", h.writable},
                      {"errors", {{"full", h.full}, {"io", h.io}, {"readonly", h.readonly}, {"busy", h.busy}, {"other", h.other}}}};
    }
    if (pool_) m["evaluations"] = {{"queued", pool_->queued()}};
    return JsonResponse(200, m);
  });
  router.Add("GET", "/api/v1/layouts", [](Request&) {
    return JsonResponse(200, {{"unimodal", EncodeLayout(sim::Unimodal())}, {"multimodal", EncodeLayout(sim::Multimodal())}});
  });

  // Sessions ---------------------------------------------------------------------------------
  router.Add("POST", "/api/v1/sessions", [this, depth](Request& r) {
    if (!options_.admin_token.empty() && !store::ConstantTimeEqual(Bearer(r.authorization), options_.admin_token)) {
      throw HttpError(401, "Unauthorized", "this server needs the admin token to create sessions");
    }
    const json body = BodyObject(r, depth);
    RequireWritable();
    PruneRetired();
    SessionConfig config;
    try {
      config = DecodeConfig(body);
    } catch (const std::invalid_argument& e) {
      throw HttpError(400, "Bad session", e.what());
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (static_cast<int>(sessions_.size()) >= options_.max_sessions) {
        throw HttpError(429, "Too many sessions", "at most " + std::to_string(options_.max_sessions) +
                                                      " sessions; DELETE one first");
      }
    }
    const std::string id = store::NewId(), token = store::NewToken(), observer = store::NewToken();
    store::SessionRow row{id, EncodeConfig(config).dump(), store::HashToken(token), store::HashToken(observer), "created", NowMs(), NowMs()};
    store_->CreateSession(row);
    auto session = std::make_shared<TeachingSession>(
        id, config, *store_, EmitterFor(id), options_.session_limits);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      sessions_[id] = session;
      tokens_[row.token_hash] = {id, Role::kInstructor};
      tokens_[row.observer_hash] = {id, Role::kObserver};
    }
    Response resp = JsonResponse(201, {{"id", id}, {"token", token}, {"observer_token", observer},
                                       {"stream", "/api/v1/sessions/" + id + "/stream"}});
    resp.headers.emplace_back("Location", "/api/v1/sessions/" + id);
    return resp;
  });
  router.Add("GET", "/api/v1/sessions", [this](Request& r) {
    const std::string token = Bearer(r.authorization);
    const bool admin = !options_.admin_token.empty() && store::ConstantTimeEqual(token, options_.admin_token);
    const std::string hash = token.empty() ? "" : store::HashToken(token);
    json list = json::array();
    for (const store::SessionRow& row : store_->ListSessions()) {
      if (!options_.admin_token.empty() && !admin && row.token_hash != hash && row.observer_hash != hash) continue;
      list.push_back({{"id", row.id}, {"phase", row.phase}, {"created_at", row.created_at_ms}});
    }
    return JsonResponse(200, {{"sessions", std::move(list)}});
  });
  router.Add("GET", "/api/v1/sessions/{id}", [this](Request& r) {
    auto authorized = Authorize(r, Role::kObserver);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    json j = session->Describe();
    j["role"] = role == Role::kInstructor ? "instructor" : "observer";
    return JsonResponse(200, j);
  });
  router.Add("DELETE", "/api/v1/sessions/{id}", [this](Request& r) {
    auto authorized = Authorize(r, Role::kInstructor);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    // Deleted at once, without waiting for a job: the rows go first (if that fails nothing has
    // changed: 507/503), then the session takes no new job and its job is asked to stop; its
    // writes from then on are refused by the store (no such session) and it ends on its own.
    store_->DeleteSession(session->id());
    session->Close();
    PruneRetired();
    std::vector<std::shared_ptr<net::WsConnection>> closing;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!session->worker_finished()) retired_.push_back(session);
      sessions_.erase(session->id());
      for (auto it = tokens_.begin(); it != tokens_.end();) {
        it = it->second.first == session->id() ? tokens_.erase(it) : std::next(it);
      }
      for (const auto& [id, f] : followers_) {
        if (f.session == session->id()) closing.push_back(f.connection);
      }
    }
    for (const auto& c : closing) c->Close(1000, "session deleted");
    Response resp;
    resp.status = 204;
    resp.content_type.clear();
    return resp;
  });
  router.Add("POST", "/api/v1/sessions/{id}/demonstration", [this, depth](Request& r) {
    auto authorized = Authorize(r, Role::kInstructor);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    const auto notes = DemonstrationNotes(BodyObject(r, depth));
    RequireWritable();
    // Rendering and perceiving take seconds: the session's worker does it (202); the result is
    // GET .../demonstration once the job has finished (the stream's progress message says when).
    Guard([&] {
      session->StartDemonstration(notes);
      return 0;
    });
    Response resp = JsonResponse(202, {{"job", "demonstrate"}, {"phase", "demonstrating"}, {"total", notes.size()}});
    resp.headers.emplace_back("Location", "/api/v1/sessions/" + session->id() + "/demonstration");
    return resp;
  });
  router.Add("GET", "/api/v1/sessions/{id}/demonstration", [this](Request& r) {
    auto authorized = Authorize(r, Role::kObserver);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    return Guard([&] { return JsonResponse(200, session->DescribeDemonstration()); });
  });
  router.Add("GET", "/api/v1/sessions/{id}/demonstration.wav", [this](Request& r) {
    auto authorized = Authorize(r, Role::kObserver);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    Response resp;
    resp.content_type = "audio/wav";
    resp.body = Guard([&] { return session->DemonstrationWav(); });
    return resp;
  });
  router.Add("POST", "/api/v1/sessions/{id}/explore", [this, depth](Request& r) {
    auto authorized = Authorize(r, Role::kInstructor);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    const json body = BodyObject(r, depth);
    OnlyFields(body, {"strategy", "samples", "budget_ms", "candidates", "stop_on_plateau"});
    if (body.contains("budget_ms") && body.contains("candidates")) {
      throw HttpError(400, "Bad field", "give budget_ms (anytime) or candidates (deterministic), not both");
    }
    ExploreRequest e;
    e.strategy = ParseStrategy(body);
    e.samples = static_cast<int>(IntField(body, "samples", 200, 1, options_.session_limits.max_samples_per_job));
    // Deterministic candidates (the experiments' default) unless an anytime budget is asked for.
    e.candidates = body.contains("budget_ms") ? 0 : static_cast<int>(IntField(body, "candidates", e.candidates, 1, 100000));
    e.budget_ms = NumberField(body, "budget_ms", e.budget_ms, 1, 10000);
    e.stop_on_plateau = BoolField(body, "stop_on_plateau", false);
    RequireWritable();
    Guard([&] {
      session->StartExplore(e);
      return 0;
    });
    return JsonResponse(202, {{"job", "explore"}, {"phase", "exploring"}, {"total", e.samples}});
  });
  router.Add("POST", "/api/v1/sessions/{id}/body", [this, depth](Request& r) {
    auto authorized = Authorize(r, Role::kInstructor);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    const json body = BodyObject(r, depth);
    OnlyFields(body, {"reaches"});
    const int reaches = static_cast<int>(IntField(body, "reaches", 100, 1, options_.session_limits.max_reaches_per_job));
    RequireWritable();
    Guard([&] {
      session->StartBody(reaches);
      return 0;
    });
    return JsonResponse(202, {{"job", "body"}, {"phase", "body"}, {"total", reaches}});
  });
  router.Add("POST", "/api/v1/sessions/{id}/imitate", [this, depth](Request& r) {
    auto authorized = Authorize(r, Role::kInstructor);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    const json body = BodyObject(r, depth);
    OnlyFields(body, {"repetitions", "use_body_model"});
    const int reps = static_cast<int>(IntField(body, "repetitions", 10, 1, options_.session_limits.max_repetitions_per_job));
    const bool use_body = BoolField(body, "use_body_model", true);
    RequireWritable();
    Guard([&] {
      session->StartImitate(reps, use_body);
      return 0;
    });
    return JsonResponse(202, {{"job", "imitate"}, {"phase", "imitating"}, {"repetitions", reps}});
  });
  router.Add("POST", "/api/v1/sessions/{id}/stop", [this, depth](Request& r) {
    auto authorized = Authorize(r, Role::kInstructor);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    OnlyFields(BodyObject(r, depth), {});
    session->Stop();
    json j = session->Describe();
    j["role"] = "instructor";
    return JsonResponse(200, j);
  });
  router.Add("GET", "/api/v1/sessions/{id}/evaluation", [this](Request& r) {
    auto authorized = Authorize(r, Role::kObserver);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    // Self-evaluation simulates the planner (seconds): computed on the pool, never here. The last
    // one is served meanwhile ("current": false); before the first, 202 and Retry-After.
    bool current = false;
    const std::optional<json> last = Guard([&] { return session->LastEvaluation(current); });
    bool refused = false;
    if (!current && session->BeginEvaluation() && !pool_->TrySubmit([session] { session->ComputeEvaluation(); })) {
      session->ComputeEvaluationDropped();
      refused = true;
    }
    if (auto wait = NotReady(refused, last.has_value(), kRetryAfterEvaluationS, "evaluations")) return *wait;
    json e = *last;
    e["current"] = current;
    return JsonResponse(200, e);
  });
  router.Add("GET", "/api/v1/sessions/{id}/curves", [this](Request& r) {
    auto authorized = Authorize(r, Role::kObserver);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    return JsonResponse(200, session->Curves());
  });
  router.Add("GET", "/api/v1/sessions/{id}/model/instrument/samples", [this](Request& r) {
    auto authorized = Authorize(r, Role::kObserver);  // not a structured binding: clang 14 cannot capture one
    auto& session = authorized.first;
    [[maybe_unused]] auto& role = authorized.second;
    const int goal = static_cast<int>(QueryInt(r, "goal", 0, 0, 1000));
    const int n = static_cast<int>(QueryInt(r, "n", 1000, 1, kMaxGoalDraws));
    // Up to 5000 draws: made on the sampling pool, never here. As for evaluations: the last draws
    // of (goal, n) are served meanwhile ("current": false); before the first, 202 and Retry-After.
    bool current = false;
    const std::shared_ptr<const std::string> last = Guard([&] { return session->LastGoalSamples(goal, n, current); });
    bool refused = false;
    if (!current && session->BeginGoalSamples(goal, n) &&
        !sampling_pool_->TrySubmit([session, goal, n] { session->ComputeGoalSamples(goal, n); })) {
      session->ComputeGoalSamplesDropped(goal, n);
      refused = true;
    }
    if (auto wait = NotReady(refused, last != nullptr, kRetryAfterSamplesS, "draws")) return *wait;
    Response resp;
    resp.status = 200;
    resp.content_type = "application/json";
    // The stored object, with "current" appended (no re-serialization of thousands of points here).
    resp.body.reserve(last->size() + 20);
    resp.body.append(*last, 0, last->size() - 1).append(current ? R"(,"current":true})" : R"(,"current":false})");
    return resp;
  });
  auto pages = [this](const char* kind, const char* field) {
    return [this, kind, field](Request& r) {
      auto authorized = Authorize(r, Role::kObserver);  // not a structured binding: clang 14 cannot capture one
      auto& session = authorized.first;
      [[maybe_unused]] auto& role = authorized.second;
      const long cursor = QueryInt(r, "cursor", 0, 0, std::numeric_limits<int>::max());
      const int limit = static_cast<int>(QueryInt(r, "limit", kDefaultPageLimit, 1, kMaxPageLimit));
      const auto rows = store_->Samples(session->id(), kind, cursor, limit + 1);
      json items = json::array();
      for (std::size_t i = 0; i < rows.size() && static_cast<int>(i) < limit; ++i) {
        json p = json::parse(rows[i].payload_json);
        p.erase("sound");
        p["seq"] = rows[i].seq;
        items.push_back(std::move(p));
      }
      const bool more = static_cast<int>(rows.size()) > limit;
      return JsonResponse(200, {{field, std::move(items)},
                                {"next_cursor", more ? json(rows[static_cast<std::size_t>(limit - 1)].seq) : json(nullptr)}});
    };
  };
  router.Add("GET", "/api/v1/sessions/{id}/samples", pages("instrument", "samples"));
  router.Add("GET", "/api/v1/sessions/{id}/body-samples", pages("body", "samples"));
  router.Add("GET", "/api/v1/sessions/{id}/trials", pages("trial", "trials"));

  // Experiments ------------------------------------------------------------------------------
  router.Add("POST", "/api/v1/experiments", [this, depth](Request& r) {
    if (!options_.admin_token.empty() && !store::ConstantTimeEqual(Bearer(r.authorization), options_.admin_token)) {
      throw HttpError(401, "Unauthorized", "this server needs the admin token to start experiments");
    }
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
    row.created_at_ms = NowMs();
    store_->CreateExperiment(row);
    try {
      runner_->Submit(row.id, spec);
    } catch (const std::length_error& e) {
      row.status = "failed";
      row.error = e.what();
      row.finished_at_ms = NowMs();
      store_->UpdateExperiment(row);
      throw HttpError(429, "Too many experiments", e.what());
    }
    Response resp = JsonResponse(202, DescribeExperiment(*store_->GetExperiment(row.id)));
    resp.headers.emplace_back("Location", "/api/v1/experiments/" + row.id);
    return resp;
  });
  router.Add("GET", "/api/v1/experiments", [this](Request& r) {
    RequireAdminToRead(r);
    const int limit = static_cast<int>(QueryInt(r, "limit", 50, 1, 500));
    json list = json::array();
    for (const auto& row : store_->ListExperiments(limit)) list.push_back(DescribeExperiment(row));
    return JsonResponse(200, {{"experiments", std::move(list)}});
  });
  auto experiment = [this](Request& r) {
    RequireAdminToRead(r);
    auto row = store_->GetExperiment(r.params.at("id"));
    if (!row) throw HttpError(404, "Not Found", "no such experiment");
    return *row;
  };
  router.Add("GET", "/api/v1/experiments/{id}", [this, experiment](Request& r) {
    return JsonResponse(200, DescribeExperiment(experiment(r)));
  });
  router.Add("POST", "/api/v1/experiments/{id}/cancel", [this, experiment, depth](Request& r) {
    if (!options_.admin_token.empty() && !store::ConstantTimeEqual(Bearer(r.authorization), options_.admin_token)) {
      throw HttpError(401, "Unauthorized", "this server needs the admin token to cancel experiments");
    }
    OnlyFields(BodyObject(r, depth), {});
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
  router.Add("GET", "/api/v1/experiments/{id}/results.csv", artefact("text/csv", &store::ExperimentRow::results_csv));
  router.Add("GET", "/api/v1/experiments/{id}/summary.json",
             artefact("application/json", &store::ExperimentRow::summary_json));
  router.Add("GET", "/api/v1/experiments/{id}/report.html", artefact("text/html; charset=utf-8", &store::ExperimentRow::report_html));
  router_routes_ = routes.routes();
  router_routes_.emplace_back("GET", "/api/v1/sessions/{id}/stream");
  return routes;
}

net::WsHandlers LabServer::BuildWs() {
  net::WsHandlers ws;
  auto session_of = [](const std::string& path) -> std::string {
    constexpr std::string_view kPrefix = "/api/v1/sessions/", kSuffix = "/stream";
    if (path.size() <= kPrefix.size() + kSuffix.size() || path.compare(0, kPrefix.size(), kPrefix) != 0 ||
        path.compare(path.size() - kSuffix.size(), kSuffix.size(), kSuffix) != 0) {
      return {};
    }
    std::string id = path.substr(kPrefix.size(), path.size() - kPrefix.size() - kSuffix.size());
    return id.find('/') == std::string::npos ? id : std::string();
  };
  ws.accept = [this, session_of](const Request& r) -> std::optional<Response> {
    const std::string id = session_of(r.path);
    if (id.empty()) return net::Problem(404, "Not Found", "WebSocket streams live at /api/v1/sessions/{id}/stream");
    if (!Find(id)) return net::Problem(404, "Not Found", "no such session");
    const auto t = r.query.find("token");
    if (t != r.query.end() && RoleFor(id, t->second) == Role::kNone) {
      return net::Problem(401, "Unauthorized", "the token does not open this session");
    }
    std::lock_guard<std::mutex> lock(mutex_);
    int followers = 0;
    for (const auto& [cid, f] : followers_) followers += f.session == id;
    if (followers >= options_.max_followers_per_session) {
      return net::Problem(429, "Too many followers", "this session has too many WebSocket clients");
    }
    return std::nullopt;
  };
  ws.open = [this, session_of](const std::shared_ptr<net::WsConnection>& c, const Request& r) {
    const std::string id = session_of(r.path);
    const auto t = r.query.find("token");
    const Role role = t == r.query.end() ? Role::kNone : RoleFor(id, t->second);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      followers_[c->id()] = Follower{c, id, role != Role::kNone, role};
    }
    if (role != Role::kNone) {
      if (auto s = Find(id)) c->Send(std::make_shared<const std::string>(Hello(s, role).dump()));
    }
  };
  ws.message = [this](const std::shared_ptr<net::WsConnection>& c, std::string_view text) {
    Follower f;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const auto it = followers_.find(c->id());
      if (it == followers_.end()) return;
      f = it->second;
    }
    json m;
    try {
      m = ParseJson(text, options_.http.limits.max_json_depth);
    } catch (const std::exception&) {
      if (!f.authed) {
        c->Close(1008, "the first message must be {\"type\":\"auth\",\"token\":...}");
        return;
      }
      c->Send(std::make_shared<const std::string>(
          json{{"type", "error"}, {"title", "Bad message"}, {"detail", "messages must be JSON objects"}}.dump()));
      return;
    }
    const std::string type = m.is_object() && m.contains("type") && m["type"].is_string() ? m["type"].get<std::string>() : "";
    if (!f.authed) {
      const std::string token = type == "auth" && m.contains("token") && m["token"].is_string() ? m["token"].get<std::string>() : "";
      const Role role = RoleFor(f.session, token);
      if (role == Role::kNone) {
        c->Close(1008, "bad token");
        return;
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        followers_[c->id()].authed = true;
        followers_[c->id()].role = role;
      }
      if (auto s = Find(f.session)) c->Send(std::make_shared<const std::string>(Hello(s, role).dump()));
      return;
    }
    if (type == "ping") {
      c->Send(std::make_shared<const std::string>(json{{"type", "pong"}}.dump()));
      return;
    }
    c->Send(std::make_shared<const std::string>(
        json{{"type", "error"}, {"title", "Unknown message"}, {"detail", "clients may send auth and ping"}}.dump()));
  };
  ws.close = [this](std::uint64_t id) {
    std::lock_guard<std::mutex> lock(mutex_);
    followers_.erase(id);
  };
  return ws;
}

std::uint16_t LabServer::Start() {
  store_ = store::Store::Open(options_.db);
  // Sessions: restore every one (snapshot + replay).
  for (const store::SessionRow& row : store_->ListSessions()) {
    const std::string id = row.id;
    SessionConfig config;
    try {
      config = DecodeConfig(json::parse(row.config_json), /*stored=*/true);
    } catch (const std::invalid_argument& e) {
      // Stored before the layout rules of issue 14 (a key no fingertip can hit, say): kept in
      // the database, not served.
      log::Write(log::Level::kWarn, "a stored session's configuration is no longer valid; not served",
                 {{"session", id}, {"error", e.what()}});
      continue;
    }
    auto session = std::make_shared<TeachingSession>(
        id, config, *store_, EmitterFor(id), options_.session_limits);
    session->Restore();
    std::lock_guard<std::mutex> lock(mutex_);
    sessions_[id] = session;
    tokens_[row.token_hash] = {id, Role::kInstructor};
    tokens_[row.observer_hash] = {id, Role::kObserver};
  }
  // Experiments that were queued or running when the server stopped will not finish.
  for (store::ExperimentRow row : store_->ListExperiments(100000)) {
    if (row.status == "queued" || row.status == "running") {
      auto full = store_->GetExperiment(row.id);
      if (!full) continue;
      full->status = "interrupted";
      full->error = "the server stopped before the experiment finished";
      full->finished_at_ms = NowMs();
      store_->UpdateExperiment(*full);
    }
  }
  jobs::ExperimentRunner::Options jo;
  jo.binary = options_.experiment_binary.empty() ? std::filesystem::read_symlink("/proc/self/exe") : options_.experiment_binary;
  jo.work_dir = options_.experiment_dir.empty() ? std::filesystem::path(options_.db.string() + ".experiments")
                                                : options_.experiment_dir;
  jo.max_running = options_.max_running_experiments;
  jo.max_queued = options_.max_queued_experiments;
  runner_ = std::make_unique<jobs::ExperimentRunner>(jo, [this](const jobs::JobUpdate& u) { OnExperimentUpdate(u); });
  pool_ = std::make_unique<WorkPool>(options_.evaluation_threads, static_cast<std::size_t>(options_.max_queued_evaluations));
  sampling_pool_ = std::make_unique<WorkPool>(options_.sampling_threads, static_cast<std::size_t>(options_.max_queued_samplings));
  http_ = std::make_unique<net::HttpServer>(options_.http, BuildRouter(), BuildWs());
  return http_->Start();
}

bool LabServer::Stop() {
  if (stopped_.exchange(true)) return true;
  std::vector<std::shared_ptr<TeachingSession>> sessions;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, s] : sessions_) sessions.push_back(s);
    sessions.insert(sessions.end(), retired_.begin(), retired_.end());  // deleted, job still ending
    retired_.clear();
  }
  // Each job stops within a physics step or at its next event, everything acknowledged stored;
  // one that does not by the deadline (a long demonstration being rendered, say) is abandoned.
  const auto deadline = std::chrono::steady_clock::now() + options_.shutdown_deadline;
  std::vector<std::string> abandoned;
  for (const auto& s : sessions) {
    if (!s->Shutdown(deadline)) abandoned.push_back(s->id());
  }
  if (pool_) pool_->Shutdown();  // drops queued evaluations, waits for running ones
  if (sampling_pool_) sampling_pool_->Shutdown();
  if (runner_) runner_->Shutdown();
  if (http_) http_->Stop();
  {
    std::lock_guard<std::mutex> lock(emit_gate_->mutex);
    emit_gate_->open = false;
  }
  if (abandoned.empty()) return true;
  // The abandoned workers still use their session and the store: both are kept alive for the
  // rest of the process (never destroyed). The database stays consistent: each sample is one
  // transaction, and the stored phase is still the job's, so the next start reports it
  // interrupted.
  log::Write(log::Level::kWarn, "shutdown deadline passed: abandoning running jobs",
             {{"sessions", abandoned}, {"deadline_ms", options_.shutdown_deadline.count()}});
  struct Abandoned {
    std::vector<std::shared_ptr<TeachingSession>> sessions;
    std::unique_ptr<store::Store> store;
  };
  static auto* kept = new std::vector<Abandoned>();  // never destroyed, by design
  {
    std::lock_guard<std::mutex> lock(mutex_);
    sessions_.clear();
  }
  kept->push_back(Abandoned{std::move(sessions), std::move(store_)});
  return false;
}

}  // namespace notereach::server::app
