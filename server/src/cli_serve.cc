// `notereach serve` (the lab server) and `notereach healthcheck` (for Docker's HEALTHCHECK).
#include <signal.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <thread>

#include "app/lab_server.h"
#include "cli_common.h"
#include "log/log.h"
#include "net/host_policy.h"

namespace notereach::server::cli {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
using tcp = boost::asio::ip::tcp;

std::filesystem::path DefaultWebRoot() {
  // Next to the source tree when run from a build directory, else the installed location.
  for (const char* candidate : {"web/dist", "../web/dist", "../../web/dist", "/opt/notereach/web"}) {
    if (std::filesystem::exists(std::filesystem::path(candidate) / "index.html")) return candidate;
  }
  return "web/dist";
}

std::filesystem::path DefaultSweepScript() {
  // As the web root: next to the source tree when run from a build directory, else installed.
  for (const char* candidate : {"scripts/slurm/sweep.sh", "../scripts/slurm/sweep.sh",
                                "../../scripts/slurm/sweep.sh", "/opt/notereach/slurm/sweep.sh"}) {
    if (std::filesystem::is_regular_file(candidate)) return std::filesystem::absolute(candidate);
  }
  return "scripts/slurm/sweep.sh";
}

/// "a,b,,c" → {"a", "b", "c"}.
std::vector<std::string> SplitList(const std::string& list) {
  std::vector<std::string> out;
  for (std::size_t start = 0; start <= list.size();) {
    const std::size_t comma = std::min(list.find(',', start), list.size());
    if (comma > start) out.push_back(list.substr(start, comma - start));
    start = comma + 1;
  }
  return out;
}

/// Takes every `--NAME V` / `--NAME=V` out of `args` (a repeatable option; Options refuses
/// repeats), splitting each value at commas.
std::vector<std::string> TakeRepeated(std::vector<std::string>& args, const std::string& name) {
  std::vector<std::string> values;
  std::vector<std::string> rest;
  const std::string flag = "--" + name;
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string value;
    if (args[i] == flag) {
      if (i + 1 >= args.size()) throw UsageError("option " + flag + " needs a value");
      value = args[++i];
    } else if (args[i].rfind(flag + "=", 0) == 0) {
      value = args[i].substr(flag.size() + 1);
    } else {
      rest.push_back(args[i]);
      continue;
    }
    for (std::string& v : SplitList(value)) values.push_back(std::move(v));
  }
  args = std::move(rest);
  return values;
}

}  // namespace

int RunServe(const std::vector<std::string>& args, Io&, std::ostream& err) {
  // The server's log lines go to this command's error stream (std::cerr from main).
  struct SinkGuard {
    explicit SinkGuard(std::ostream& s) { log::SetSink(&s); }
    ~SinkGuard() { log::SetSink(nullptr); }
  } sink(err);
  std::vector<std::string> plain = args;
  const std::vector<std::string> allowed_hosts = TakeRepeated(plain, "allowed-host");
  const Options o(plain, 1, {"port", "bind", "db", "web", "log-level", "admin-token", "threads", "max-sessions",
                             "allowed-origins", "public-url", "rate-per-s", "rate-burst", "read-timeout-ms",
                             "idle-timeout-ms", "max-connections", "max-connections-per-address",
                             "experiment-dir", "experiments-on", "slurm-shards", "slurm-partition",
                             "slurm-time", "slurm-cpus-per-task", "slurm-sweep", "slurm-poll-ms"});
  const std::optional<log::Level> level = log::ParseLevel(o.get("log-level", "info"));
  if (!level) throw UsageError("--log-level must be debug, info, warn or error");
  log::SetLevel(*level);
  app::LabServerOptions options;
  // The environment serves Docker (`docker run -e NOTEREACH_PUBLIC_URL=...`) without repeating the CMD.
  options.http.allowed_hosts = allowed_hosts;
  if (const char* env = std::getenv("NOTEREACH_ALLOWED_HOSTS"); env != nullptr && allowed_hosts.empty()) {
    options.http.allowed_hosts = SplitList(env);
  }
  const char* public_url_env = std::getenv("NOTEREACH_PUBLIC_URL");
  options.http.public_url = o.get("public-url", public_url_env != nullptr ? public_url_env : "");
  options.http.limits.max_connections = static_cast<int>(
      o.integer("max-connections", options.http.limits.max_connections, 1, 1'000'000));
  options.http.limits.max_connections_per_address = static_cast<int>(
      o.integer("max-connections-per-address", options.http.limits.max_connections_per_address, 1, 1'000'000));
  options.http.bind = o.get("bind", "127.0.0.1");
  options.http.allowed_origins = SplitList(o.get("allowed-origins", ""));
  try {  // a bad --allowed-host, --public-url or --allowed-origins is a usage error, before anything starts
    net::HostPolicy(true, options.http.bind, options.http.allowed_hosts, options.http.public_url,
                    options.http.allowed_origins);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  options.http.port = static_cast<std::uint16_t>(o.integer("port", 8080, 0, 65535));
  options.http.threads = static_cast<int>(o.integer("threads", 2, 1, 64));
  options.http.web_root = o.has("web") ? std::filesystem::path(o.get("web")) : DefaultWebRoot();
  if (!o.has("web") && !std::filesystem::is_directory(options.http.web_root)) {
    // No browser lab built (scripts/build-web.sh): the API still serves.
    log::Write(log::Level::kWarn, "no web UI: " + options.http.web_root.string() +
                                      " is missing (run scripts/build-web.sh); serving the API only");
    options.http.web_root.clear();
  }
  options.http.limits.rate_per_s = o.number("rate-per-s", options.http.limits.rate_per_s);
  options.http.limits.rate_burst = o.number("rate-burst", options.http.limits.rate_burst);
  options.http.limits.read_timeout = std::chrono::milliseconds(o.integer("read-timeout-ms", options.http.limits.read_timeout.count(), 100, 3600000));
  options.http.limits.idle_timeout = std::chrono::milliseconds(o.integer("idle-timeout-ms", options.http.limits.idle_timeout.count(), 100, 3600000));
  options.db = o.get("db", "notereach.db");
  options.admin_token = o.get("admin-token", "");
  options.max_sessions = static_cast<int>(o.integer("max-sessions", options.max_sessions, 1, 100000));
  if (o.has("experiment-dir")) options.experiment_dir = o.get("experiment-dir");
  const std::string experiments_on = o.get("experiments-on", "local");
  if (experiments_on == "slurm") {
    options.experiments_on = jobs::ExperimentRunner::Options::Backend::kSlurm;
  } else if (experiments_on != "local") {
    throw UsageError("--experiments-on must be local or slurm, got '" + experiments_on + "'");
  }
  options.slurm.shards = static_cast<int>(o.integer("slurm-shards", options.slurm.shards, 1, jobs::kMaxRuns));
  options.slurm.partition = o.get("slurm-partition", "");
  options.slurm.time_limit = o.get("slurm-time", "");
  options.slurm.cpus_per_task = static_cast<int>(o.integer("slurm-cpus-per-task", 0, 0, 1024));
  options.slurm.poll_interval = std::chrono::milliseconds(o.integer("slurm-poll-ms", options.slurm.poll_interval.count(), 100, 600000));
  options.slurm.sweep_script = o.has("slurm-sweep") ? std::filesystem::path(o.get("slurm-sweep")) : DefaultSweepScript();
  if (options.experiments_on == jobs::ExperimentRunner::Options::Backend::kSlurm &&
      !std::filesystem::is_regular_file(options.slurm.sweep_script)) {
    throw UsageError("--experiments-on slurm: no " + options.slurm.sweep_script.string() +
                     " (scripts/slurm/sweep.sh; --slurm-sweep PATH)");
  }

  // SIGINT/SIGTERM: stop at a consistent point. Blocked here (inherited by every thread), waited
  // for below with sigwait, so no handler runs inside the server's threads.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  app::LabServer server(options);
  const std::uint16_t port = server.Start();
  // One structured line for people and scripts (tests read the port from it).
  log::Write(log::Level::kInfo, "listening",
             {{"url", "http://" + options.http.bind + ":" + std::to_string(port) + "/"}, {"port", port},
              {"db", options.db.string()}, {"web", options.http.web_root.string()}, {"instance", server.instance_id()},
              {"log_level", log::LevelName(*level)}});
  int sig = 0;
  sigwait(&signals, &sig);
  log::Write(log::Level::kInfo, "stopping", {{"signal", sig}});
  server.Stop();
  log::Write(log::Level::kInfo, "stopped");
  return 0;
}

int RunHealthcheck(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  const Options o(args, 1, {"port", "host", "timeout-ms"});
  const std::string host = o.get("host", "127.0.0.1");
  const std::string port = std::to_string(o.integer("port", 8080, 1, 65535));
  const auto timeout = std::chrono::milliseconds(o.integer("timeout-ms", 3000, 10, 600000));
  boost::asio::io_context ioc;
  tcp::resolver resolver(ioc);
  beast::tcp_stream stream(ioc);
  stream.expires_after(timeout);
  beast::error_code ec;
  const auto endpoints = resolver.resolve(host, port, ec);
  if (!ec) stream.connect(endpoints, ec);
  http::request<http::empty_body> req{http::verb::get, "/api/v1/health", 11};
  req.set(http::field::host, host);
  if (!ec) http::write(stream, req, ec);
  beast::flat_buffer buffer;
  http::response<http::string_body> res;
  if (!ec) http::read(stream, buffer, res, ec);
  if (ec) throw std::runtime_error("healthcheck: http://" + host + ":" + port + "/api/v1/health: " + ec.message());
  if (res.result_int() != 200) {
    throw std::runtime_error("healthcheck: status " + std::to_string(res.result_int()));
  }
  io.Write("-", res.body() + "\n");
  (void)err;
  return 0;
}

}  // namespace notereach::server::cli
