#pragma once
// The lab server: owns the sqlite store, the teaching sessions and their tokens, the experiment
// runner, the work pools and the stream hub, and wires them to net::HttpServer: the REST routes of
// docs/api.md, one file per resource (service_routes.cc: health, OpenAPI, metrics, layouts;
// session_routes.cc; experiment_routes.cc), and the WebSocket streams (stream_hub.h).
// `notereach serve` runs one.

#include <atomic>
#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "app/role.h"
#include "app/route_table.h"
#include "app/stream_hub.h"
#include "app/teaching_session.h"
#include "app/work_pool.h"
#include "jobs/experiment_jobs.h"
#include "net/http_server.h"
#include "net/router.h"
#include "store/store.h"

namespace notereach::server::app {

struct LabServerOptions {
  /// The transport; the browser guards (Host allowlist, Origin, JSON-only mutations) are on.
  net::ServerOptions http = [] {
    net::ServerOptions o;
    o.browser_guards = true;
    return o;
  }();
  std::filesystem::path db = "notereach.db";
  /// If set, creating (and listing all) sessions needs `Authorization: Bearer ADMIN`; the admin
  /// may also act as the instructor of any session.
  std::string admin_token;
  int max_sessions = 100;
  /// WebSocket clients following one session.
  int max_followers_per_session = 256;
  /// Experiments: the binary run as a child (default: this process's executable), and its caps.
  std::filesystem::path experiment_binary;
  std::filesystem::path experiment_dir;  ///< Default: next to the database, "<db>.experiments".
  int max_running_experiments = 1;
  int max_queued_experiments = 16;
  /// Where experiments run: child processes here (default) or a Slurm job array per experiment
  /// (`serve --experiments-on slurm`); experiment_dir must then be on a filesystem the cluster's
  /// nodes share, and experiment_binary reachable from them at the same path.
  jobs::ExperimentRunner::Options::Backend experiments_on = jobs::ExperimentRunner::Options::Backend::kLocal;
  jobs::SlurmOptions slurm;
  SessionLimits session_limits;
  /// How long Stop() waits for running jobs before abandoning them. A job stops within a physics
  /// step when asked; only work that cannot be interrupted (rendering and perceiving a long
  /// demonstration, learning a world's BoF model) can take longer. Docker's stop waits 10 s.
  std::chrono::milliseconds shutdown_deadline{5000};
  /// Threads that compute evaluations readers ask for (off the I/O threads), and how many may
  /// wait; past that GET .../evaluation answers 503 with Retry-After (or the last one computed).
  int evaluation_threads = 1;
  int max_queued_evaluations = 64;
  /// Threads that draw p(X|S=g) for GET .../model/instrument/samples (milliseconds each, so not
  /// behind the evaluations' seconds), and how many draws may wait (past that: 503, Retry-After).
  int sampling_threads = 1;
  int max_queued_samplings = 256;
};

/// The OpenAPI description served at /api/v1/openapi.json (server/openapi.json, embedded).
const std::string& OpenApiText();

class LabServer {
 public:
  explicit LabServer(LabServerOptions options);
  ~LabServer();
  LabServer(const LabServer&) = delete;
  LabServer& operator=(const LabServer&) = delete;

  /// Opens the store, restores every session, starts listening; returns the bound port.
  std::uint16_t Start();
  /// Stops jobs at a consistent point (everything acknowledged is stored), closes clients.
  /// Waits for the jobs at most options.shutdown_deadline; returns false if some were abandoned
  /// then (their threads still run: the caller should exit the process soon, e.g. _Exit).
  bool Stop();
  const std::string& instance_id() const { return instance_; }
  /// The store, after Start() (maintenance and tests: its health, a size cap).
  store::Store& store() { return *store_; }
  /// (method, pattern) of every REST route (for the OpenAPI test).
  std::vector<std::pair<std::string, std::string>> routes() const { return router_routes_; }

 private:
  net::Router BuildRouter();
  // The routes, one function (and file) per resource.
  void AddServiceRoutes(RouteTable& routes);
  void AddSessionRoutes(RouteTable& routes);
  void AddExperimentRoutes(RouteTable& routes);
  /// Throws a StoreError (→ 507/503) while the store cannot write.
  void RequireWritable();
  /// 401 unless the admin token is sent, when the server has one; `what` ends the message
  /// ("to create sessions").
  void RequireAdmin(const net::Request& request, const std::string& what) const;
  std::shared_ptr<TeachingSession> Find(const std::string& id);
  /// The session of `request.params["id"]` if the bearer token opens it with at least `need`.
  /// 401 without a valid token, 404 for another session's token or an unknown id, 403 for an
  /// observer on a mutating route.
  std::pair<std::shared_ptr<TeachingSession>, Role> Authorize(const net::Request& request, Role need);
  Role RoleFor(const std::string& session_id, const std::string& token);
  /// Makes the session of a stored row (its config and token hashes), restored from the store if
  /// `restore`, and serves it (takes mutex_).
  std::shared_ptr<TeachingSession> Add(const store::SessionRow& row, const SessionConfig& config, bool restore);
  void OnExperimentUpdate(const jobs::JobUpdate& update);
  /// Drops the retired sessions whose worker has ended (takes mutex_).
  void PruneRetired();
  nlohmann::json DescribeExperiment(const store::ExperimentRow& row) const;

  LabServerOptions options_;
  std::string instance_;
  StreamHub streams_;  // before http_, whose WebSocket handlers use it
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<jobs::ExperimentRunner> runner_;
  std::unique_ptr<WorkPool> pool_;           // evaluations
  std::unique_ptr<WorkPool> sampling_pool_;  // draws of p(X|S=g)
  std::unique_ptr<net::HttpServer> http_;
  std::vector<std::pair<std::string, std::string>> router_routes_;

  mutable std::mutex mutex_;  // sessions_, tokens_, retired_, experiment_eta_, experiment_cluster_
  std::map<std::string, std::shared_ptr<TeachingSession>> sessions_;
  std::map<std::string, std::pair<std::string, Role>> tokens_;  // token hash → (session, role)
  // Deleted sessions whose worker has not ended yet (a job stops within a physics step, a
  // demonstration being heard only when heard): kept here so that no I/O thread waits for one
  // (destroying a session joins its worker); dropped once finished (PruneRetired), or by Stop().
  std::vector<std::shared_ptr<TeachingSession>> retired_;
  std::map<std::string, double> experiment_eta_;  // experiment id → eta (s)
  // Experiment id → {"backend":"slurm","slurm":{array_job,merge_job},"shards":[...]} of its last
  // update (Slurm only; kept in memory, like the eta).
  std::map<std::string, nlohmann::json> experiment_cluster_;
  std::atomic<bool> stopped_{false};
};

}  // namespace notereach::server::app
