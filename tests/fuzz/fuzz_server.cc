#include "fuzz_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "app/lab_server.h"

namespace notereach::fuzz {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
namespace app = notereach::server::app;

[[noreturn]] void Die(const std::string& what) {
  std::fprintf(stderr, "fuzz_server: %s\n", what.c_str());
  std::abort();
}

void WriteFile(const fs::path& path, std::string_view text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << text;
  if (!f) Die("cannot write " + path.string());
}

std::string Body(const std::string& raw_response) {
  const auto end = raw_response.find("\r\n\r\n");
  return end == std::string::npos ? std::string() : raw_response.substr(end + 4);
}

std::string Request(std::string_view method, std::string_view target, std::string_view body,
                    std::string_view bearer) {
  std::string r = std::string(method) + " " + std::string(target) + " HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  if (!bearer.empty()) r += "Authorization: Bearer " + std::string(bearer) + "\r\n";
  // Mutating requests need the JSON media type even without a body (CSRF rule, issue 14).
  if (!body.empty() || method != "GET") r += "Content-Type: application/json\r\n";
  r += "Content-Length: " + std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n";
  return r + std::string(body);
}

// The lab's port, set as soon as it listens (the fixture's own set-up requests connect before the
// fixture is complete, so they cannot go through Lab()).
std::uint16_t g_port = 0;
// Connect()'s failures, for Diagnose().
int g_last_connect_errno = 0;
std::uint64_t g_connect_failures = 0;
std::uint64_t g_interrupted_connects = 0;  // by a signal, then waited for

struct Fixture {
  fs::path dir;
  std::unique_ptr<app::LabServer> server;
  FuzzLab lab;

  void CreateSession() {
    const std::string reply = Exchange(Request("POST", "/api/v1/sessions",
                                               R"({"layout":"unimodal","seed":7,"realtime":false})", lab.admin_token));
    json s;
    try {
      s = json::parse(Body(reply));
      lab.session_id = s.at("id").get<std::string>();
      lab.token = s.at("token").get<std::string>();
      lab.observer_token = s.at("observer_token").get<std::string>();
    } catch (const std::exception& e) {
      Die("cannot create the fuzzing session: " + std::string(e.what()) + "\n" + reply);
    }
    const std::string demo = Exchange(Request("POST", "/api/v1/sessions/" + lab.session_id + "/demonstration",
                                              R"({"sequence":"C:0.5 E:0.5"})", lab.token));
    if (demo.rfind("HTTP/1.1 2", 0) != 0) Die("cannot demonstrate to the fuzzing session:\n" + demo);
  }

  Fixture() {
    const char* tmp = std::getenv("TMPDIR");
    std::string tmpl = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/notereach-fuzz-XXXXXX";
    if (mkdtemp(tmpl.data()) == nullptr) Die("mkdtemp failed in " + tmpl);
    dir = tmpl;
    fs::create_directories(dir / "web" / "js");
    WriteFile(dir / "web" / "index.html", "<!doctype html><title>fuzz</title>\n");
    WriteFile(dir / "web" / "js" / "app.js", "export const x = 1;\n");
    WriteFile(dir / "secret.txt", kSecretMarker);

    app::LabServerOptions o;
    o.http.bind = "127.0.0.1";
    o.http.port = 0;
    o.http.threads = 1;
    o.http.web_root = dir / "web";
    o.http.stop_timeout = std::chrono::milliseconds(500);
    // The rate limit would turn most mutating inputs into 429s: the limiter has its own tests.
    o.http.limits.rate_per_s = 1e9;
    o.http.limits.rate_burst = 1e9;
    o.http.limits.read_timeout = std::chrono::milliseconds(5'000);
    o.http.limits.linger_timeout = std::chrono::milliseconds(50);
    // A closing handshake the harness never completes (it drops the connection) ends sooner.
    o.http.limits.ws_close_timeout = std::chrono::milliseconds(200);
    o.db = dir / "fuzz.db";
    o.admin_token = "fuzz-admin-token-0123456789";
    o.max_sessions = 16;
    // Experiments run as child processes: /bin/false fails each one at once.
    o.experiment_binary = "/bin/false";
    o.max_queued_experiments = 4;
    // Small jobs, so that what an input starts ends soon (a fuzzing run does many).
    o.session_limits.max_samples_per_job = 8;
    o.session_limits.max_reaches_per_job = 8;
    o.session_limits.max_repetitions_per_job = 2;
    o.session_limits.max_demonstration_notes = 4;
    o.session_limits.max_demonstration_s = 4;
    o.session_limits.eval_draws_real = 50;
    o.session_limits.eval_draws_estimated = 20;
    lab.admin_token = o.admin_token;
    server = std::make_unique<app::LabServer>(o);
    try {
      lab.port = server->Start();
      g_port = lab.port;
    } catch (const std::exception& e) {
      Die(std::string("LabServer::Start: ") + e.what());
    }
    CreateSession();
    std::fprintf(stderr, "fuzz_server: lab on 127.0.0.1:%u, data in %s, session %s\n", lab.port,
                 dir.c_str(), lab.session_id.c_str());
  }
};

Fixture& TheFixture() {
  // Deliberately leaked: stopping the server at exit would race libFuzzer's own exit path.
  static Fixture* fixture = new Fixture();
  return *fixture;
}

void ReplaceAll(std::string& s, std::string_view from, const std::string& to) {
  for (std::size_t pos = s.find(from); pos != std::string::npos; pos = s.find(from, pos + to.size())) {
    s.replace(pos, from.size(), to);
  }
}

}  // namespace

FuzzLab& Lab() { return TheFixture().lab; }

std::string Substitute(std::string_view text) {
  const FuzzLab& lab = Lab();
  std::string s(text);
  if (s.find('@') == std::string::npos) return s;
  ReplaceAll(s, "@SID@", lab.session_id);
  ReplaceAll(s, "@TOK@", lab.token);
  ReplaceAll(s, "@OBS@", lab.observer_token);
  ReplaceAll(s, "@ADM@", lab.admin_token);
  return s;
}

void Tidy(std::string_view input, std::string_view replies) {
  Fixture& f = TheFixture();
  // Sessions created by the input: each reply names its stream "/api/v1/sessions/ID/stream".
  constexpr std::string_view kStream = "\"stream\":\"/api/v1/sessions/";
  for (std::size_t pos = replies.find(kStream); pos != std::string_view::npos; pos = replies.find(kStream, pos + 1)) {
    const std::size_t start = pos + kStream.size();
    const std::size_t end = replies.find('/', start);
    if (end == std::string_view::npos) break;
    const std::string id(replies.substr(start, end - start));
    if (id == f.lab.session_id || id.size() > 64) continue;
    Exchange(Request("DELETE", "/api/v1/sessions/" + id, "", f.lab.admin_token));
  }
  if (input.find("DELETE") != std::string_view::npos) {
    const std::string check = Exchange(Request("GET", "/api/v1/sessions/" + f.lab.session_id, "", f.lab.token));
    if (check.rfind("HTTP/1.1 404", 0) == 0 || check.rfind("HTTP/1.1 401", 0) == 0) f.CreateSession();
  }
}

namespace {

// libFuzzer's -timeout raises SIGALRM every timeout/2 + 1 s (its watchdog). A blocking connect()
// or recv() it interrupts fails with EINTR — on a socket with SO_RCVTIMEO/SO_SNDTIMEO even under
// SA_RESTART (signal(7)) — and a loaded machine stretches those waits. An interrupted connect
// carries on in the kernel; this waits for its end. True if it connected; else errno says why.
bool AwaitInterruptedConnect(int fd) {
  if (errno != EINTR) return false;
  ++g_interrupted_connects;
  pollfd p{fd, POLLOUT, 0};
  int n = 0;
  do {
    n = ::poll(&p, 1, kReplyTimeoutS * 1000);  // a signal restarts the wait: only late by a signal's worth
  } while (n < 0 && errno == EINTR);
  if (n == 0) errno = ETIMEDOUT;
  if (n <= 0) return false;
  int error = 0;
  socklen_t length = sizeof error;
  if (::getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &length) != 0) return false;
  errno = error;
  return error == 0;
}

}  // namespace

int Connect() {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  timeval tv{kReplyTimeoutS, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(g_port != 0 ? g_port : Lab().port);
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 && !AwaitInterruptedConnect(fd)) {
    const int connect_errno = errno;
    g_last_connect_errno = connect_errno;
    ++g_connect_failures;
    ::close(fd);
    errno = connect_errno;
    return -1;
  }
  return fd;
}

std::string Diagnose() {
  std::ostringstream out;
  out << "connect failures " << g_connect_failures << ", last errno " << g_last_connect_errno << " ("
      << (g_last_connect_errno != 0 ? std::strerror(g_last_connect_errno) : "none") << "), interrupted "
      << g_interrupted_connects;
  std::error_code ec;
  std::size_t fds = 0;
  for (auto it = fs::directory_iterator("/proc/self/fd", ec); !ec && it != fs::directory_iterator(); it.increment(ec)) {
    ++fds;
  }
  out << "; open fds " << fds;
  // /proc/net/tcp: "sl local rem st ...", addresses as HEX_IP:HEX_PORT, st in hex (tcp_states.h).
  static const char* const kStates[] = {"?",         "ESTABLISHED", "SYN_SENT", "SYN_RECV", "FIN_WAIT1", "FIN_WAIT2",
                                        "TIME_WAIT", "CLOSE",       "CLOSE_WAIT", "LAST_ACK", "LISTEN",  "CLOSING",
                                        "NEW_SYN_RECV"};
  const std::uint16_t port = g_port;
  std::map<std::string, int> server_side, client_side;
  std::ifstream tcp("/proc/net/tcp");
  std::string line;
  std::getline(tcp, line);  // header
  while (std::getline(tcp, line)) {
    std::istringstream fields(line);
    std::string sl, local, remote, state;
    fields >> sl >> local >> remote >> state;
    const auto port_of = [](const std::string& address) {
      const auto colon = address.find(':');
      return colon == std::string::npos ? 0UL : std::strtoul(address.c_str() + colon + 1, nullptr, 16);
    };
    const unsigned long st = std::strtoul(state.c_str(), nullptr, 16);
    const std::string name = st < std::size(kStates) ? kStates[st] : state;
    if (port_of(local) == port) ++server_side[name];
    if (port_of(remote) == port) ++client_side[name];
  }
  const auto print = [&](const char* what, const std::map<std::string, int>& counts) {
    out << "; " << what << " sockets:";
    if (counts.empty()) out << " none";
    for (const auto& [name, n] : counts) out << " " << name << "=" << n;
  };
  print("server-side", server_side);
  print("client-side", client_side);
  // The server's own view; a raw connect so that a refused connection cannot abort here.
  const int fd = Connect();
  if (fd < 0) {
    out << "; metrics: cannot connect (" << std::strerror(errno) << ")";
    return out.str();
  }
  SendAll(fd, "GET /api/v1/metrics HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  ::shutdown(fd, SHUT_WR);
  bool timed_out = false;
  const std::string reply = ReadToEnd(fd, &timed_out);
  ::close(fd);
  try {
    const json m = json::parse(Body(reply));
    out << "; server connections " << m.at("connections").dump() << ", websockets " << m.at("websockets").dump();
  } catch (const std::exception&) {
    out << "; metrics: no answer (" << (timed_out ? "timed out" : reply.empty() ? "closed" : reply.substr(0, 80))
        << ")";
  }
  return out.str();
}

void MaybePrintStats() {
  constexpr std::uint64_t kStatsEvery = 10'000;
  static std::uint64_t calls = 0;
  if (++calls % kStatsEvery == 0) std::fprintf(stderr, "fuzz_server: after %llu inputs: %s\n",
                                                static_cast<unsigned long long>(calls), Diagnose().c_str());
}

bool SendAll(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return true;
}

std::string ReadToEnd(int fd, bool* timed_out) {
  std::string out;
  *timed_out = false;
  char chunk[16384];
  for (;;) {
    const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    if (n > 0) {
      out.append(chunk, static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) *timed_out = true;
    return out;  // EOF, reset or timeout
  }
}

void CheckNoSecret(std::string_view replies, std::string_view input) {
  if (replies.find(kSecretMarker) != std::string_view::npos && input.find(kSecretMarker) == std::string_view::npos) {
    Die("a reply contains the secret file outside the web root:\n" + std::string(replies.substr(0, 2000)));
  }
}

std::string Exchange(std::string_view raw_request) {
  const int fd = Connect();
  if (fd < 0) Die("cannot connect to the lab server: " + Diagnose());
  SendAll(fd, raw_request);
  ::shutdown(fd, SHUT_WR);
  bool timed_out = false;
  std::string reply = ReadToEnd(fd, &timed_out);
  ::close(fd);
  if (timed_out) Die("set-up request timed out: " + std::string(raw_request.substr(0, 200)));
  return reply;
}

}  // namespace notereach::fuzz
