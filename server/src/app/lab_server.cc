#include "app/lab_server.h"

#include <chrono>
#include <stdexcept>
#include <utility>

#include "log/log.h"
#include "store/tokens.h"

namespace notereach::server::app {

using json = nlohmann::json;
using net::HttpError;
using net::Request;

LabServer::LabServer(LabServerOptions options)
    : options_(std::move(options)),
      instance_(store::NewId()),
      streams_({instance_, options_.max_followers_per_session, options_.http.limits.max_json_depth},
               {[this](const std::string& id) { return Find(id); },
                [this](const std::string& id, const std::string& token) { return RoleFor(id, token); }}) {}

LabServer::~LabServer() { Stop(); }

std::shared_ptr<TeachingSession> LabServer::Find(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

Role LabServer::RoleFor(const std::string& session_id, const std::string& token) {
  if (token.empty()) return Role::kNone;
  if (!options_.admin_token.empty() && store::ConstantTimeEqual(token, options_.admin_token)) return Role::kInstructor;
  const std::string hash = store::HashToken(token);
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = tokens_.find(hash);
  if (it == tokens_.end() || it->second.first != session_id) return Role::kNone;
  return it->second.second;
}

std::pair<std::shared_ptr<TeachingSession>, Role> LabServer::Authorize(const Request& r, Role need) {
  const std::string token = net::BearerToken(r.authorization);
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

std::shared_ptr<TeachingSession> LabServer::Add(const store::SessionRow& row, const SessionConfig& config,
                                                bool restore) {
  auto session = std::make_shared<TeachingSession>(row.id, config, *store_, streams_.EmitterFor(row.id),
                                                   options_.session_limits);
  if (restore) session->Restore();
  std::lock_guard<std::mutex> lock(mutex_);
  sessions_[row.id] = session;
  tokens_[row.token_hash] = {row.id, Role::kInstructor};
  tokens_[row.observer_hash] = {row.id, Role::kObserver};
  return session;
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
  throw store::StoreError(h.last_error, h.last_code);  // → 507/503 (the route table)
}

void LabServer::RequireAdmin(const Request& r, const std::string& what) const {
  if (!options_.admin_token.empty() &&
      !store::ConstantTimeEqual(net::BearerToken(r.authorization), options_.admin_token)) {
    throw HttpError(401, "Unauthorized", "this server needs the admin token " + what);
  }
}

net::Router LabServer::BuildRouter() {
  net::Router router;
  RouteTable routes(router);
  AddServiceRoutes(routes);
  AddSessionRoutes(routes);
  AddExperimentRoutes(routes);
  router_routes_ = router.routes();
  router_routes_.emplace_back("GET", "/api/v1/sessions/{id}/stream");
  return router;
}

std::uint16_t LabServer::Start() {
  store_ = store::Store::Open(options_.db);
  // Sessions: restore every one (snapshot + replay).
  for (const store::SessionRow& row : store_->ListSessions()) {
    SessionConfig config;
    try {
      config = DecodeConfig(json::parse(row.config_json), /*stored=*/true);
    } catch (const std::invalid_argument& e) {
      // Stored before the layout rules of issue 14 (a key no fingertip can hit, say): kept in
      // the database, not served.
      log::Write(log::Level::kWarn, "a stored session's configuration is no longer valid; not served",
                 {{"session", row.id}, {"error", e.what()}});
      continue;
    }
    Add(row, config, /*restore=*/true);
  }
  // Experiments that were queued or running when the server stopped will not finish.
  for (store::ExperimentRow row : store_->ListExperiments(100000)) {
    if (row.status == "queued" || row.status == "running") {
      auto full = store_->GetExperiment(row.id);
      if (!full) continue;
      full->status = "interrupted";
      full->error = "the server stopped before the experiment finished";
      full->finished_at_ms = store::NowMs();
      store_->UpdateExperiment(*full);
    }
  }
  jobs::ExperimentRunner::Options jo;
  jo.binary = options_.experiment_binary.empty() ? std::filesystem::read_symlink("/proc/self/exe") : options_.experiment_binary;
  jo.work_dir = options_.experiment_dir.empty() ? std::filesystem::path(options_.db.string() + ".experiments")
                                                : options_.experiment_dir;
  jo.max_running = options_.max_running_experiments;
  jo.max_queued = options_.max_queued_experiments;
  jo.backend = options_.experiments_on;
  jo.slurm = options_.slurm;
  runner_ = std::make_unique<jobs::ExperimentRunner>(jo, [this](const jobs::JobUpdate& u) { OnExperimentUpdate(u); });
  pool_ = std::make_unique<WorkPool>(options_.evaluation_threads, static_cast<std::size_t>(options_.max_queued_evaluations));
  sampling_pool_ = std::make_unique<WorkPool>(options_.sampling_threads, static_cast<std::size_t>(options_.max_queued_samplings));
  http_ = std::make_unique<net::HttpServer>(options_.http, BuildRouter(), streams_.Handlers());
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
  streams_.Close();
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
