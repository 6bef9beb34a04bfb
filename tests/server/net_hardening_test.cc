// The transport's defences against browsers turned against the lab (DNS rebinding, CSRF), slow
// WebSocket consumers, connection floods and tokens in logs (issue 14, items 3, 4, 6, 7 and 8),
// each checked on the lab server as `notereach serve` configures it.
#include "net/http_server.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <future>
#include <sstream>
#include <thread>

#include "cli_test_util.h"
#include "lab_test_util.h"
#include "log/log.h"
#include "net/host_policy.h"

namespace notereach::server {
namespace {

using namespace testing;
using namespace std::chrono_literals;
using net::testing::RawConnection;
using net::testing::RawExchange;
using net::testing::RawStatus;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

class NetHardeningTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = TempDir("hardening");
    server_ = std::make_unique<InProcessServer>(dir_);
  }
  void TearDown() override {
    server_.reset();
    std::filesystem::remove_all(dir_);
  }
  std::uint16_t port() const { return server_->port(); }
  std::string Authority() const { return "127.0.0.1:" + std::to_string(port()); }
  std::size_t SessionCount(HttpClient& c) { return Body(c.Request("GET", "/api/v1/sessions"))["sessions"].size(); }
  json Metrics(HttpClient& c) { return Body(c.Request("GET", "/api/v1/metrics")); }

  std::filesystem::path dir_;
  std::unique_ptr<InProcessServer> server_;
};

// Item 3 -----------------------------------------------------------------------------------------

TEST_F(NetHardeningTest, AHostNotOnTheAllowlistIsRefused) {
  HttpClient c(port());
  const std::string p = std::to_string(port());
  const HttpResult list = c.Request("GET", "/api/v1/sessions", "", {{"Host", "evil.example:" + p}});
  EXPECT_EQ(list.status, 421) << list.body;
  EXPECT_EQ(list.header("content-type"), "application/problem+json");
  const HttpResult create = c.Request("POST", "/api/v1/sessions", "{}", {{"Host", "evil.example:" + p}, {"Content-Type", "application/json"}});
  EXPECT_EQ(create.status, 421);
  EXPECT_EQ(c.Request("GET", "/", "", {{"Host", "evil.example"}}).status, 421);  // static files too
  EXPECT_EQ(SessionCount(c), 0u);
  // Loopback names, with or without the port, in any case.
  for (const std::string& host : std::vector<std::string>{"127.0.0.1:" + p, "127.0.0.1", "localhost:" + p, "localhost", "LocalHost:" + p,
                                 "[::1]:" + p, "[::1]"}) {
    EXPECT_EQ(c.Request("GET", "/api/v1/health", "", {{"Host", host}}).status, 200) << host;
  }
  for (const std::string& host : std::vector<std::string>{"localhost.evil.example:" + p, "127.0.0.1.evil.example", "127.0.0.2:" + p, "[::2]:" + p}) {
    EXPECT_EQ(c.Request("GET", "/api/v1/health", "", {{"Host", host}}).status, 421) << host;
  }
}

TEST_F(NetHardeningTest, NoHostOrTwoHostsIs400) {
  const std::string none = RawExchange(port(), "GET /api/v1/health HTTP/1.1\r\nConnection: close\r\n\r\n", 3s);
  EXPECT_EQ(RawStatus(none), 400) << none;
  const std::string two = RawExchange(
      port(), "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nHost: evil.example\r\nConnection: close\r\n\r\n", 3s);
  EXPECT_EQ(RawStatus(two), 400) << two;
  const std::string empty = RawExchange(port(), "GET /api/v1/health HTTP/1.1\r\nHost:\r\nConnection: close\r\n\r\n", 3s);
  EXPECT_EQ(RawStatus(empty), 400) << empty;
  const std::string junk = RawExchange(port(), "GET /api/v1/health HTTP/1.1\r\nHost: a b@c\r\nConnection: close\r\n\r\n", 3s);
  EXPECT_EQ(RawStatus(junk), 400) << junk;
  // HTTP/1.0 has no Host requirement.
  EXPECT_EQ(RawStatus(RawExchange(port(), "GET /api/v1/health HTTP/1.0\r\n\r\n", 3s)), 200);
}

TEST_F(NetHardeningTest, WebSocketOriginIsCheckedAgainstTheAllowlistNotTheHostHeader) {
  HttpClient c(port());
  const json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 1}, {"realtime", false}});
  const std::string target = "/api/v1/sessions/" + s["id"].get<std::string>() + "/stream?token=" + s["token"].get<std::string>();
  const std::string evil = "evil.example:" + std::to_string(port());
  WsClient rebound;  // a rebinding page: its Host and Origin agree, both the attacker's
  EXPECT_TRUE(rebound.Connect(port(), target, {{"Host", evil}, {"Origin", "http://" + evil}}));
  EXPECT_TRUE(rebound.refused_status() == 421 || rebound.refused_status() == 403) << rebound.refused_status();
  WsClient cross;  // a cross-site page
  EXPECT_TRUE(cross.Connect(port(), target, {{"Origin", "http://" + evil}}));
  EXPECT_EQ(cross.refused_status(), 403);
  WsClient same;
  EXPECT_FALSE(same.Connect(port(), target, {{"Origin", "http://" + Authority()}}));
  EXPECT_TRUE(same.Read().ok);  // hello
  WsClient by_name;
  const std::string local = "localhost:" + std::to_string(port());
  EXPECT_FALSE(by_name.Connect(port(), target, {{"Host", local}, {"Origin", "http://" + local}}));
}

TEST(NetHostPolicyTest, AllowlistAndOrigins) {
  const net::HostPolicy policy(true, "10.0.0.5", {"lab.example.org", "other.example:9"}, "https://proxy.example/lab/", {});
  const auto allowed = [&](const char* host) { return policy.HostAllowed(*net::ParseAuthority(host)); };
  for (const char* host : {"localhost", "LOCALHOST:1", "localhost.", "127.0.0.1:8080", "[::1]:80", "10.0.0.5:8080",
                           "lab.example.org", "lab.example.org:443", "other.example:9", "proxy.example"}) {
    EXPECT_TRUE(allowed(host)) << host;
  }
  for (const char* host : {"other.example", "other.example:10", "evil.example", "10.0.0.6", "[::2]", "localhost.evil.example"}) {
    EXPECT_FALSE(allowed(host)) << host;
  }
  for (const char* bad : {"", ":80", "a b", "a@b", "[::1", "[zz]", "host:99999", "host:8o", "a/b"}) {
    EXPECT_FALSE(net::ParseAuthority(bad)) << bad;
  }
  EXPECT_TRUE(policy.OriginAllowed("", "evil.example"));  // not a browser
  EXPECT_TRUE(policy.OriginAllowed("https://proxy.example", "127.0.0.1:8080"));  // the public URL, through the proxy
  EXPECT_TRUE(policy.OriginAllowed("https://PROXY.example:443", "127.0.0.1:8080"));
  EXPECT_TRUE(policy.OriginAllowed("http://localhost:8080", "localhost:8080"));
  EXPECT_TRUE(policy.OriginAllowed("http://lab.example.org", "lab.example.org:80"));
  EXPECT_FALSE(policy.OriginAllowed("http://localhost:3000", "localhost:8080"));  // another local site
  EXPECT_FALSE(policy.OriginAllowed("http://evil.example:8080", "evil.example:8080"));  // rebinding: Host is not allowed
  EXPECT_FALSE(policy.OriginAllowed("null", "127.0.0.1:8080"));
  EXPECT_FALSE(policy.OriginAllowed("http://proxy.example", "127.0.0.1:8080"));  // not the public URL's scheme
  EXPECT_THROW(net::HostPolicy(true, "127.0.0.1", {"a b"}, "", {}), std::invalid_argument);
  EXPECT_THROW(net::HostPolicy(true, "127.0.0.1", {}, "ftp://x", {}), std::invalid_argument);
  const net::HostPolicy listed(true, "0.0.0.0", {}, "", {"https://lab.example.org"});
  EXPECT_TRUE(listed.OriginAllowed("https://lab.example.org", "127.0.0.1:8080"));
  EXPECT_FALSE(listed.OriginAllowed("http://127.0.0.1:8080", "127.0.0.1:8080"));  // a list replaces same-origin
}

TEST(NetHostPolicyTest, ServeOptionsExtendTheAllowlist) {
  const auto dir = TempDir("serve-hosts");
  ServerProcess server(dir / "lab.db", {"--allowed-host", "lab.example.org", "--allowed-host=other.example:9",
                                        "--public-url", "https://proxy.example/"});
  HttpClient c(server.port());
  EXPECT_EQ(c.Request("GET", "/api/v1/health", "", {{"Host", "lab.example.org"}}).status, 200);
  EXPECT_EQ(c.Request("GET", "/api/v1/health", "", {{"Host", "other.example:9"}}).status, 200);
  EXPECT_EQ(c.Request("GET", "/api/v1/health", "", {{"Host", "other.example:10"}}).status, 421);
  EXPECT_EQ(c.Request("GET", "/api/v1/health", "", {{"Host", "proxy.example"}}).status, 200);
  EXPECT_EQ(c.Request("GET", "/api/v1/health", "", {{"Host", "evil.example"}}).status, 421);
  const Headers from_proxy = {{"Origin", "https://proxy.example"}, {"Content-Type", "application/json"}};
  EXPECT_EQ(c.Request("POST", "/api/v1/sessions", R"({"realtime":false})", from_proxy).status, 201);
  server.Kill(SIGTERM);
  std::filesystem::remove_all(dir);
  testing::ExpectOneErrorLine({"serve", "--port", "0", "--allowed-host", "a b"});
  testing::ExpectOneErrorLine({"serve", "--port", "0", "--public-url", "lab.example.org"});
}

// Item 4 -----------------------------------------------------------------------------------------

TEST_F(NetHardeningTest, ACrossSiteFormPostIsRefusedAndChangesNothing) {
  HttpClient c(port());
  const Headers form = {{"Origin", "http://evil.example"}, {"Content-Type", "application/x-www-form-urlencoded"}};
  const HttpResult create = c.Request("POST", "/api/v1/sessions", "", form);
  EXPECT_EQ(create.status, 403) << create.body;
  EXPECT_EQ(create.header("content-type"), "application/problem+json");
  EXPECT_EQ(c.Request("POST", "/api/v1/sessions", "", {{"Origin", "http://evil.example"}, {"Content-Type", "text/plain"}}).status, 403);
  // Without an Origin (or with a trusted one) an empty body still needs the JSON media type.
  EXPECT_EQ(c.Request("POST", "/api/v1/sessions", "", {{"Content-Type", "application/x-www-form-urlencoded"}}).status, 415);
  EXPECT_EQ(c.Request("POST", "/api/v1/sessions", "").status, 415);
  EXPECT_EQ(c.Request("POST", "/api/v1/sessions", "", {{"Origin", "http://" + Authority()}}).status, 415);
  EXPECT_EQ(SessionCount(c), 0u);
  // Even a JSON body from a cross-site page (a fetch with no-cors cannot send one, but a
  // misconfigured proxy might forward it).
  EXPECT_EQ(c.Request("POST", "/api/v1/sessions", "{}", {{"Origin", "http://evil.example"}, {"Content-Type", "application/json"}}).status, 403);
  EXPECT_EQ(SessionCount(c), 0u);

  // The same on routes that take no body: stop and cancel.
  const json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 1}, {"realtime", false}});
  const std::string stop = "/api/v1/sessions/" + s["id"].get<std::string>() + "/stop";
  Headers owner_form = form;
  owner_form.emplace_back("Authorization", "Bearer " + s["token"].get<std::string>());
  EXPECT_EQ(c.Request("POST", stop, "", owner_form).status, 403);
  EXPECT_EQ(c.Request("POST", stop, "", Auth(s["token"], false)).status, 415);
  EXPECT_EQ(c.Request("POST", stop, "", Auth(s["token"])).status, 200);
  EXPECT_EQ(c.Request("POST", "/api/v1/experiments/0123456789abcdef/cancel", "", form).status, 403);
  EXPECT_EQ(c.Request("DELETE", "/api/v1/sessions/" + s["id"].get<std::string>(), "", owner_form).status, 403);
  EXPECT_EQ(SessionCount(c), 1u);
}

TEST_F(NetHardeningTest, TheJsonMediaTypeIsCaseInsensitiveAndMayHaveParameters) {
  HttpClient c(port());
  for (const char* type : {"Application/JSON; charset=utf-8", "application/json;charset=UTF-8", "APPLICATION/JSON",
                           "application/json ; charset=\"utf-8\""}) {
    const HttpResult r = c.Request("POST", "/api/v1/sessions", R"({"seed":1,"realtime":false})", {{"Content-Type", type}});
    EXPECT_EQ(r.status, 201) << type << " → " << r.body;
  }
  for (const char* type : {"application/jsonx", "application/json-patch+json", "text/json", "application", ""}) {
    EXPECT_EQ(c.Request("POST", "/api/v1/sessions", R"({"seed":1})", {{"Content-Type", type}}).status, 415) << type;
  }
}

TEST_F(NetHardeningTest, TheBearerSchemeIsCaseInsensitive) {
  HttpClient c(port());
  const json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 1}, {"realtime", false}});
  const std::string base = "/api/v1/sessions/" + s["id"].get<std::string>();
  const std::string token = s["token"];
  for (const std::string scheme : {"Bearer ", "bearer ", "BEARER ", "bEaReR  "}) {
    EXPECT_EQ(c.Request("GET", base, "", {{"Authorization", scheme + token}}).status, 200) << scheme;
  }
  EXPECT_EQ(c.Request("POST", base + "/stop", "", {{"Authorization", "bearer " + token}, {"Content-Type", "application/json"}}).status, 200);
  for (const std::string& bad : std::vector<std::string>{"Bearer" + token, "Bearerx " + token, "Basic " + token, "bearer"}) {
    EXPECT_EQ(c.Request("GET", base, "", {{"Authorization", bad}}).status, 401) << bad;
  }
}

// Item 6 -----------------------------------------------------------------------------------------

TEST_F(NetHardeningTest, ANonReadingFollowerIsDroppedWhileAReaderKeepsItsRate) {
  HttpClient c(port());
  const json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 2}, {"realtime", false}});
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  const int demonstrated = c.Request("POST", base + "/demonstration", json{{"sequence", kSequence}}.dump(), Auth(token)).status;
  ASSERT_TRUE(demonstrated == 200 || demonstrated == 202) << demonstrated;  // 202: heard off the I/O threads
  WaitIdle(c, id, token);
  const std::string stream = base + "/stream?token=" + token;
  WsClient stalled(30s);  // never reads while the session streams; a small receive buffer
  ASSERT_FALSE(stalled.Connect(port(), stream, {}, /*receive_buffer_bytes=*/4096));
  WsClient reader(30s);
  ASSERT_FALSE(reader.Connect(port(), stream));
  ASSERT_TRUE(reader.Read().ok);  // hello

  std::atomic<bool> stop_reading{false};
  auto reader_times = std::async(std::launch::async, [&] {
    std::vector<Clock::time_point> times;
    while (!stop_reading.load()) {
      const auto r = reader.Read(2s);
      if (!r.ok) break;
      times.push_back(Clock::now());
    }
    return times;
  });
  const Clock::time_point start = Clock::now();
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 5000}, {"candidates", 30}}.dump(), Auth(token)).status, 202);
  std::optional<Clock::time_point> dropped_at;
  while (Clock::now() - start < 10s) {
    if (Metrics(c)["websockets"]["dropped_slow"].get<int>() >= 1) {
      dropped_at = Clock::now();
      break;
    }
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(dropped_at) << "a follower that reads nothing is still served after 10 s";
  // It finally reads: what was in flight, then the close frame.
  stalled.DrainUntilClosed(10s);
  const Clock::time_point closed_at = Clock::now();
  EXPECT_EQ(stalled.close_code(), 1013);
  std::this_thread::sleep_for(1s);  // the reader's rate after the drop
  stop_reading = true;
  const std::vector<Clock::time_point> times = reader_times.get();
  const double drop_s = Seconds(*dropped_at - start);
  std::cout << "non-reading follower dropped (1013) " << drop_s << " s after the job started; its socket gone "
            << Seconds(closed_at - start) << " s\n";
  RecordProperty("drop_ms", static_cast<int>(drop_s * 1000));
  EXPECT_LE(drop_s, 5.0);
  // The reader kept receiving throughout, also in the second before the drop and after it.
  const auto count_in = [&](Clock::time_point from, Clock::time_point to) {
    return std::count_if(times.begin(), times.end(), [&](Clock::time_point t) { return t >= from && t < to; });
  };
  const auto before = count_in(*dropped_at - 1s, *dropped_at);
  const auto after = count_in(*dropped_at, *dropped_at + 1s);
  std::cout << "reader: " << times.size() << " messages, " << before << " in the second before the drop, " << after
            << " in the second after\n";
  EXPECT_GT(before, 0);
  EXPECT_GT(after, 0);
  EXPECT_EQ(c.Request("POST", base + "/stop", "", Auth(token)).status, 200);
  WaitIdle(c, id, token);
}

// Item 7 -----------------------------------------------------------------------------------------

/// Opens `n` TCP connections to 127.0.0.1:port that send nothing.
std::vector<int> IdleConnections(std::uint16_t port, int n) {
  std::vector<int> fds;
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  for (int i = 0; i < n; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) break;
    if (::connect(fd, reinterpret_cast<const sockaddr*>(&to), sizeof to) != 0) {
      ::close(fd);
      break;
    }
    fds.push_back(fd);
  }
  return fds;
}

TEST_F(NetHardeningTest, AnotherAddressIsServedDuringAOneAddressFlood) {
  const std::vector<int> flood = IdleConnections(port(), 1100);
  ASSERT_EQ(flood.size(), 1100u);
  std::this_thread::sleep_for(200ms);  // the server has accepted (and refused) them
  int served = 0;
  for (int i = 0; i < 10; ++i) {
    HttpClient other(port(), "127.0.0.2", 5s);
    const HttpResult r = other.Request("GET", "/api/v1/health");
    served += r.status == 200;
  }
  std::cout << "during a flood of 1100 idle connections from 127.0.0.1: " << served << "/10 requests from 127.0.0.2 served\n";
  RecordProperty("served_of_10", served);
  EXPECT_EQ(served, 10);
  HttpClient other(port(), "127.0.0.3");
  const json m = Metrics(other);
  EXPECT_LE(m["connections"]["open"].get<int>(), net::Limits{}.max_connections_per_address + 11);  // the flood's share, closing clients, this one
  // (Most of) the rest were refused at once: a few may have found a flood slot freed by the
  // first-byte timeout on a slow (sanitizer) build.
  EXPECT_GE(m["connections"]["rejected_per_address"].get<int>(), 900);
  for (const int fd : flood) ::close(fd);
}

TEST_F(NetHardeningTest, ConnectionsThatSendNothingAreFreedAfterTheFirstByteTimeout) {
  RawConnection idle(port());
  ASSERT_TRUE(idle.connected());
  const Clock::time_point start = Clock::now();
  EXPECT_TRUE(idle.WaitClosed(5s)) << "an idle new connection was kept 5 s";
  const double held_s = Seconds(Clock::now() - start);
  std::cout << "a connection that sent nothing was closed after " << held_s << " s\n";
  EXPECT_GE(held_s, 1.0);
  // One that started a request has the whole read timeout for it.
  RawConnection slow(port());
  ASSERT_TRUE(slow.Send("GET /api/v1/health HTTP/1.1\r\n"));
  std::this_thread::sleep_for(3s);
  ASSERT_TRUE(slow.Send("Host: " + Authority() + "\r\nConnection: close\r\n\r\n"));
  EXPECT_EQ(RawStatus(slow.ReadAll(3s)), 200);
}

// Item 8 -----------------------------------------------------------------------------------------

TEST_F(NetHardeningTest, TokensAreRedactedFromEveryLoggedTarget) {
  std::ostringstream captured;
  log::SetSink(&captured);
  log::SetLevel(log::Level::kDebug);
  HttpClient c(port());
  EXPECT_EQ(c.Request("GET", "/api/v1/sessions/0123456789abcdef?token=SECRET1").status, 401);  // REST takes no query token
  EXPECT_EQ(c.Request("GET", "/api/v1/health?a=1&token=SECRET2&b=2").status, 200);
  WsClient refused;
  EXPECT_TRUE(refused.Connect(port(), "/api/v1/sessions/0123456789abcdef/stream?x=1&token=SECRET3"));
  WsClient refused_origin;
  EXPECT_TRUE(refused_origin.Connect(port(), "/api/v1/sessions/0123456789abcdef/stream?Token=SECRET4",
                                     {{"Origin", "http://evil.example"}}));
  log::Write(log::Level::kError, "something", {{"url", "/x?admin_token=SECRET5#f"}, {"n", 1}});
  server_->Stop();
  log::SetLevel(log::Level::kInfo);
  log::SetSink(nullptr);
  const std::string text = captured.str();
  EXPECT_NE(text.find("\"request\""), std::string::npos) << text;
  EXPECT_NE(text.find("b=2"), std::string::npos) << text;  // the rest of the target stays
  for (const char* secret : {"SECRET1", "SECRET2", "SECRET3", "SECRET4", "SECRET5"}) {
    EXPECT_EQ(text.find(secret), std::string::npos) << secret << " in\n" << text;
  }
}

}  // namespace
}  // namespace notereach::server
