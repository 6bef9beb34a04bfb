#pragma once
// Helpers for the lab server's tests: a JSON-schema check against server/api/openapi.json, an
// in-process server fixture, and a `notereach serve` child process.

#include <fcntl.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "app/lab_server.h"
#include "net_test_client.h"
#include "notereach/lab/instrument.h"
#include "notereach/sim/keyboard.h"
#include "store/store.h"

namespace notereach::server::testing {

using json = nlohmann::json;
using net::testing::Headers;
using net::testing::HttpClient;
using net::testing::HttpResult;
using net::testing::Patient;
using net::testing::WsClient;

/// The demonstration the lab server's tests play (four notes).
inline constexpr const char* kSequence = "C:0.5 F:0.5 D:0.5 E:1";

inline json OpenApi() {
  std::ifstream f(std::string(NOTEREACH_SOURCE_DIR) + "/server/api/openapi.json");
  std::stringstream s;
  s << f.rdbuf();
  return json::parse(s.str());
}

/// Checks `value` against a JSON-schema subset (type, const, enum, required, properties,
/// additionalProperties: false, items, minItems, maxItems, oneOf, $ref into components.schemas).
/// Returns "" if it conforms, else the first mismatch with its path.
inline std::string SchemaMismatch(const json& schema, const json& value, const json& root, const std::string& path = "$") {
  if (schema.contains("$ref")) {
    const std::string ref = schema["$ref"].get<std::string>();
    const std::string name = ref.substr(ref.rfind('/') + 1);
    return SchemaMismatch(root["components"]["schemas"][name], value, root, path);
  }
  if (schema.contains("oneOf")) {
    for (const json& alt : schema["oneOf"]) {
      if (SchemaMismatch(alt, value, root, path).empty()) return "";
    }
    return path + ": matches no alternative";
  }
  if (schema.contains("const") && value != schema["const"]) return path + ": expected " + schema["const"].dump();
  if (schema.contains("enum")) {
    bool found = false;
    for (const json& e : schema["enum"]) found = found || e == value;
    if (!found) return path + ": " + value.dump().substr(0, 60) + " not in " + schema["enum"].dump();
  }
  if (schema.contains("type")) {
    auto is = [&](const std::string& t) {
      if (t == "object") return value.is_object();
      if (t == "array") return value.is_array();
      if (t == "string") return value.is_string();
      if (t == "integer") return value.is_number_integer();
      if (t == "number") return value.is_number();
      if (t == "boolean") return value.is_boolean();
      if (t == "null") return value.is_null();
      return false;
    };
    bool ok = false;
    if (schema["type"].is_array()) {
      for (const json& t : schema["type"]) ok = ok || is(t.get<std::string>());
    } else {
      ok = is(schema["type"].get<std::string>());
    }
    if (!ok) return path + ": " + value.dump().substr(0, 60) + " is not " + schema["type"].dump();
  }
  if (value.is_object()) {
    for (const json& r : schema.value("required", json::array())) {
      if (!value.contains(r.get<std::string>())) return path + ": missing " + r.get<std::string>();
    }
    const json props = schema.value("properties", json::object());
    for (const auto& [k, v] : value.items()) {
      if (props.contains(k)) {
        if (auto m = SchemaMismatch(props[k], v, root, path + "." + k); !m.empty()) return m;
      } else if (schema.contains("additionalProperties") && schema["additionalProperties"] == false) {
        return path + ": unexpected " + k;
      }
    }
  }
  if (value.is_array()) {
    if (schema.contains("minItems") && value.size() < schema["minItems"].get<std::size_t>()) return path + ": too few items";
    if (schema.contains("maxItems") && value.size() > schema["maxItems"].get<std::size_t>()) return path + ": too many items";
    if (schema.contains("items")) {
      for (std::size_t i = 0; i < value.size(); ++i) {
        if (auto m = SchemaMismatch(schema["items"], value[i], root, path + "[" + std::to_string(i) + "]"); !m.empty()) return m;
      }
    }
  }
  return "";
}

inline std::string ComponentMismatch(const std::string& name, const json& value) {
  static const json root = OpenApi();
  return SchemaMismatch(root["components"]["schemas"][name], value, root);
}

inline std::string MessageMismatch(const json& message) {
  static const json root = OpenApi();
  if (!message.is_object() || !message.contains("type") || !message["type"].is_string()) return "no type";
  const std::string type = message["type"].get<std::string>();
  if (!root["x-websocket-messages"].contains(type)) return "undocumented message type " + type;
  return SchemaMismatch(root["x-websocket-messages"][type], message, root);
}

inline Headers Auth(const std::string& token, bool with_json = true) {
  Headers h;
  if (!token.empty()) h.emplace_back("Authorization", "Bearer " + token);
  if (with_json) h.emplace_back("Content-Type", "application/json");
  return h;
}

inline json Body(const HttpResult& r) {
  try {
    return json::parse(r.body);
  } catch (const std::exception&) {
    return json();
  }
}

inline std::filesystem::path TempDir(const std::string& name) {
  std::random_device rd;
  auto dir = std::filesystem::temp_directory_path() / ("notereach-" + name + "-" + std::to_string(::getpid()) + "-" +
                                                       std::to_string(rd()));
  std::filesystem::create_directories(dir);
  return dir;
}

/// A lab server in this process on 127.0.0.1:ephemeral with its own database.
class InProcessServer {
 public:
  explicit InProcessServer(std::filesystem::path dir, app::LabServerOptions options = {}) : dir_(std::move(dir)) {
    options.http.port = 0;
    options.http.bind = "127.0.0.1";
    if (options.http.web_root.empty()) {
      std::filesystem::create_directories(dir_ / "web");
      std::ofstream(dir_ / "web" / "index.html") << "<!doctype html><title>notereach</title>";
      options.http.web_root = dir_ / "web";
    }
    options.http.limits.rate_burst = 100000;
    options.http.limits.rate_per_s = 100000;
    if (options.db == "notereach.db") options.db = dir_ / "lab.db";
    options.experiment_binary = NOTEREACH_BINARY;
    options_ = options;
    server_ = std::make_unique<app::LabServer>(options);
    port_ = server_->Start();
  }
  ~InProcessServer() { Stop(); }
  void Stop() {
    if (server_) server_->Stop();
    server_.reset();
  }
  std::uint16_t port() const { return port_; }
  app::LabServer& server() { return *server_; }
  const app::LabServerOptions& options() const { return options_; }

 private:
  std::filesystem::path dir_;
  app::LabServerOptions options_;
  std::unique_ptr<app::LabServer> server_;
  std::uint16_t port_ = 0;
};

/// `notereach serve` as a child process; the port is read from its "listening" log line.
class ServerProcess {
 public:
  ServerProcess(const std::filesystem::path& db, const std::vector<std::string>& extra = {}) {
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("pipe");
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(fds[1], 2);
      std::vector<std::string> args = {NOTEREACH_BINARY, "serve", "--port", "0", "--bind", "127.0.0.1", "--db", db.string(),
                                       "--rate-burst", "100000", "--rate-per-s", "100000"};
      args.insert(args.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    ::close(fds[1]);
    err_fd_ = fds[0];
    std::string line;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    char c;
    while (std::chrono::steady_clock::now() < deadline && ::read(err_fd_, &c, 1) == 1) {
      if (c != '\n') {
        line += c;
        continue;
      }
      if (line.find("\"listening\"") != std::string::npos) {
        port_ = static_cast<std::uint16_t>(json::parse(line)["port"].get<int>());
        break;
      }
      log_ += line + "\n";
      line.clear();
    }
    if (!port_) throw std::runtime_error("notereach serve did not start: " + log_ + line);
    // Keep draining stderr so the child never blocks on a full pipe.
    drain_ = std::thread([fd = err_fd_] {
      char buf[4096];
      while (::read(fd, buf, sizeof buf) > 0) {
      }
    });
  }
  ~ServerProcess() {
    if (pid_ > 0) Kill(SIGKILL);
  }
  std::uint16_t port() const { return port_; }
  pid_t pid() const { return pid_; }
  /// Sends `sig` and reaps the child; returns its wait status.
  int Kill(int sig) {
    if (pid_ <= 0) return 0;
    ::kill(pid_, sig);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    if (drain_.joinable()) drain_.join();
    ::close(err_fd_);
    return status;
  }

 private:
  pid_t pid_ = -1;
  int err_fd_ = -1;
  std::uint16_t port_ = 0;
  std::string log_;
  std::thread drain_;
};

/// The instrument model's fingerprint rebuilt from the session's stored goals and samples alone
/// (no snapshot), as the server prints it (16 hex digits); "" if there is no demonstration.
inline std::string RebuiltInstrumentFingerprint(store::Store& store, const std::string& id, const sim::Layout& layout) {
  const auto demo = store.GetDemonstration(id);
  if (!demo) return "";
  auto vec = [](const json& a) {
    Eigen::VectorXd v(static_cast<Eigen::Index>(a.size()));
    for (std::size_t i = 0; i < a.size(); ++i) v[static_cast<Eigen::Index>(i)] = a[i].get<double>();
    return v;
  };
  std::vector<Eigen::VectorXd> goals;
  const json stored = json::parse(demo->goals_json);  // (a range-for over a temporary's member would dangle)
  for (const json& g : stored["goals"]) goals.push_back(vec(g));
  lab::InstrumentLearner rebuilt(goals, layout);
  for (std::int64_t cursor = 0;;) {
    const auto rows = store.Samples(id, "instrument", cursor, 1000);
    if (rows.empty()) break;
    for (const auto& row : rows) {
      const json p = json::parse(row.payload_json);
      rebuilt.AddSample({p["x"].get<double>(), p["y"].get<double>()}, vec(p["sound"]));
      cursor = row.seq;
    }
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(rebuilt.model().Fingerprint()));
  return hex;
}

/// Creates a session and returns {id, token, observer_token}.
inline json CreateSession(HttpClient& c, const json& body) {
  const HttpResult r = c.Request("POST", "/api/v1/sessions", body.dump(), Auth(""));
  if (r.status != 201) throw std::runtime_error("create session: " + std::to_string(r.status) + " " + r.body);
  return Body(r);
}

/// Waits until the session's job has finished (phase idle) or the timeout (times kPatience) passes.
inline json WaitIdle(HttpClient& c, const std::string& id, const std::string& token,
                     std::chrono::seconds timeout = std::chrono::seconds(120)) {
  const auto deadline = std::chrono::steady_clock::now() + net::testing::Patient(timeout);
  json s;
  while (std::chrono::steady_clock::now() < deadline) {
    s = Body(c.Request("GET", "/api/v1/sessions/" + id, "", Auth(token, false)));
    if (s.is_object() && s.value("job", json()).is_null() && s.value("phase", "") != "exploring" &&
        s.value("phase", "") != "body" && s.value("phase", "") != "imitating") {
      return s;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return s;
}

}  // namespace notereach::server::testing
