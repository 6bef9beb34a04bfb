#include "net/http_server.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "server/net_test_client.h"

namespace notereach::server::net {
namespace {

using namespace std::chrono_literals;
using testing::HttpClient;
using testing::HttpRequest;
using testing::RawConnection;
using testing::RawExchange;
using testing::RawStatus;

Router EchoRouter() {
  Router router;
  router.Add("POST", "/api/v1/echo", [](Request& r) {
    Response response;
    response.content_type = "text/plain";
    response.body = std::to_string(r.body.size());
    return response;
  });
  router.Add("GET", "/api/v1/health", [](Request&) {
    Response response;
    response.body = R"({"status":"ok"})";
    return response;
  });
  return router;
}

std::string ProblemTitle(const std::string& raw) {
  const std::size_t start = raw.find("\r\n\r\n");
  if (start == std::string::npos) return {};
  return nlohmann::json::parse(raw.substr(start + 4), nullptr, false).value("title", "");
}

TEST(NetLimitsTest, BodyAtTheLimitPassesOneByteMoreGets413) {
  auto running = testing::StartServer(ServerOptions{}, EchoRouter());
  const Limits limits;
  const auto ok = HttpRequest(running.port, "POST", "/api/v1/echo", std::string(limits.max_body_bytes, 'x'));
  EXPECT_EQ(ok.status, 200);
  EXPECT_EQ(ok.body, std::to_string(limits.max_body_bytes));
  const auto big = HttpRequest(running.port, "POST", "/api/v1/echo", std::string(limits.max_body_bytes + 1, 'x'));
  EXPECT_EQ(big.status, 413);
  EXPECT_EQ(big.header("content-type"), "application/problem+json");
  EXPECT_FALSE(big.keep_alive);
  // Chunked bodies are capped the same way.
  const std::string chunk(limits.max_body_bytes + 1, 'y');
  std::ostringstream chunked;
  chunked << "POST /api/v1/echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"
          << std::hex << chunk.size() << "\r\n" << chunk << "\r\n0\r\n\r\n";
  EXPECT_EQ(RawStatus(RawExchange(running.port, chunked.str())), 413);
}

TEST(NetLimitsTest, OversizedHeadersGet431) {
  auto running = testing::StartServer(ServerOptions{}, EchoRouter());
  const auto r = HttpRequest(running.port, "GET", "/api/v1/health", "", {{"X-Filler", std::string(9 * 1024, 'h')}});
  EXPECT_EQ(r.status, 431);
  EXPECT_EQ(r.header("content-type"), "application/problem+json");
  // Many small headers add up too.
  std::string raw = "GET /api/v1/health HTTP/1.1\r\nHost: x\r\n";
  for (int i = 0; i < 600; ++i) raw += "X-H" + std::to_string(i) + ": 0123456789\r\n";
  raw += "\r\n";
  EXPECT_EQ(RawStatus(RawExchange(running.port, raw)), 431);
  EXPECT_EQ(HttpRequest(running.port, "GET", "/api/v1/health").status, 200);
}

TEST(NetLimitsTest, SlowDripIsCutOffAfterTheReadTimeout) {
  ServerOptions options;
  options.limits.read_timeout = 1s;
  auto running = testing::StartServer(options, EchoRouter());
  RawConnection connection(running.port);
  ASSERT_TRUE(connection.connected());
  const std::string request = "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: aaaaaaaaaaaaaaaaaaaaaaaa\r\n\r\n";
  const auto start = std::chrono::steady_clock::now();
  bool cut = false;
  for (const char c : request) {
    if (!connection.Send(std::string_view(&c, 1))) {
      cut = true;
      break;
    }
    // Wait 200 ms, noticing a close meanwhile.
    bool closed = false;
    connection.ReadAll(200ms, &closed);
    if (closed) {
      cut = true;
      break;
    }
  }
  const auto elapsed = std::chrono::steady_clock::now() - start;
  EXPECT_TRUE(cut) << "the whole request was accepted one byte per 200 ms";
  EXPECT_LT(elapsed, 2500ms);
  EXPECT_GE(elapsed, 800ms);
  // Counted just after the socket is closed, so possibly after the client noticed.
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (running.server->Metrics()["requests"]["timeouts"].get<int>() < 1 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(5ms);
  }
  EXPECT_GE(running.server->Metrics()["requests"]["timeouts"].get<int>(), 1);
}

TEST(NetLimitsTest, IdleKeepAliveConnectionsAreClosed) {
  ServerOptions options;
  options.limits.idle_timeout = 300ms;
  auto running = testing::StartServer(options, EchoRouter());
  RawConnection connection(running.port);
  ASSERT_TRUE(connection.Send("GET /api/v1/health HTTP/1.1\r\nHost: x\r\n\r\n"));
  bool closed = false;
  const std::string reply = connection.ReadAll(150ms, &closed);
  EXPECT_EQ(RawStatus(reply), 200);
  EXPECT_FALSE(closed);  // kept alive for now
  EXPECT_TRUE(connection.WaitClosed(3s));
  // The test client reconnects when its kept-alive connection was closed meanwhile.
  HttpClient client(running.port);
  ASSERT_EQ(client.Request("GET", "/api/v1/health").status, 200);
  std::this_thread::sleep_for(600ms);
  EXPECT_EQ(client.Request("GET", "/api/v1/health").status, 200);
}

TEST(NetLimitsTest, MutatingRequestsAreRateLimitedAfterTheBurst) {
  ServerOptions options;
  options.limits.rate_per_s = 1;
  options.limits.rate_burst = 5;
  auto running = testing::StartServer(options, EchoRouter());
  HttpClient client(running.port);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(client.Request("POST", "/api/v1/echo", "{}").status, 200) << i;
  const auto limited = client.Request("POST", "/api/v1/echo", "{}");
  EXPECT_EQ(limited.status, 429);
  EXPECT_EQ(limited.header("content-type"), "application/problem+json");
  const int retry_after = std::atoi(limited.header("retry-after").c_str());
  EXPECT_GE(retry_after, 1);
  // Reads are not limited.
  for (int i = 0; i < 20; ++i) EXPECT_EQ(client.Request("GET", "/api/v1/health").status, 200);
  EXPECT_GE(running.server->Metrics()["requests"]["rate_limited"].get<int>(), 1);
}

TEST(NetLimitsTest, MalformedRequestsGet400AndClose) {
  auto running = testing::StartServer(ServerOptions{}, EchoRouter());
  for (const std::string& raw : {std::string("GARBAGE\r\n\r\n"), std::string("GET\r\n\r\n"),
                                std::string("GET / HTTP/9.x\r\nHost: x\r\n\r\n"),
                                std::string("GET / HTTP/1.1\r\nBad Header\r\n\r\n"),
                                std::string("G@T / HTTP/1.1\r\nHost: x\r\n\r\n"),
                                std::string("POST /api/v1/echo HTTP/1.1\r\nHost: x\r\nContent-Length: -5\r\n\r\n"),
                                std::string("POST /api/v1/echo HTTP/1.1\r\nHost: x\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\nab")}) {
    RawConnection connection(running.port);
    ASSERT_TRUE(connection.connected());
    connection.Send(raw);
    bool closed = false;
    const std::string reply = connection.ReadAll(3s, &closed);
    EXPECT_EQ(RawStatus(reply), 400) << raw;
    EXPECT_EQ(ProblemTitle(reply), "Bad Request") << raw;
    EXPECT_TRUE(closed) << raw;
  }
  // A well-formed request with a broken percent-encoding is rejected before routing.
  EXPECT_EQ(HttpRequest(running.port, "GET", "/api/v1/he%zzalth").status, 400);
}

TEST(NetLimitsTest, ConnectionsBeyondTheLimitAreClosed) {
  ServerOptions options;
  options.limits.max_connections = 2;
  auto running = testing::StartServer(options, EchoRouter());
  HttpClient a(running.port), b(running.port);
  ASSERT_EQ(a.Request("GET", "/api/v1/health").status, 200);
  ASSERT_EQ(b.Request("GET", "/api/v1/health").status, 200);
  RawConnection third(running.port);
  third.Send("GET /api/v1/health HTTP/1.1\r\nHost: x\r\n\r\n");
  bool closed = false;
  const std::string reply = third.ReadAll(3s, &closed);
  EXPECT_TRUE(closed);
  EXPECT_EQ(RawStatus(reply), 0);
  EXPECT_GE(running.server->Metrics()["connections"]["rejected"].get<int>(), 1);
  EXPECT_EQ(a.Request("GET", "/api/v1/health").status, 200);  // the admitted ones still work
}

}  // namespace
}  // namespace notereach::server::net
