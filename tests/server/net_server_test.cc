#include "net/http_server.h"

#include <gtest/gtest.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <thread>

#include "server/net_test_client.h"

namespace notereach::server::net {
namespace {

using namespace std::chrono_literals;
using testing::HttpClient;
using testing::HttpRequest;
using testing::RawExchange;

Router HealthRouter(std::atomic<int>* calls = nullptr) {
  Router router;
  router.Add("GET", "/api/v1/health", [calls](Request&) {
    if (calls != nullptr) calls->fetch_add(1);
    Response response;
    response.body = R"({"status":"ok"})";
    return response;
  });
  router.Add("POST", "/api/v1/sessions/{id}/explore", [](Request& r) {
    Response response;
    response.status = 202;
    response.body = nlohmann::json{{"id", r.params.at("id")}, {"body", r.body}, {"query", r.query},
                                   {"auth", r.authorization}, {"type", r.content_type}}
                        .dump();
    response.headers.emplace_back("Location", "/api/v1/jobs/1");
    return response;
  });
  router.Add("GET", "/api/v1/cached", [](Request&) {
    Response response;
    response.headers.emplace_back("Cache-Control", "max-age=60");
    return response;
  });
  return router;
}

/// Metrics are counted when a write completes, which may be just after the client has the reply.
template <class Predicate>
bool Eventually(Predicate predicate) {
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (!predicate()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

TEST(NetServerTest, RoutesApiRequestsWithEverythingTheHandlerNeeds) {
  auto running = testing::StartServer(ServerOptions{}, HealthRouter());
  const auto r = HttpRequest(running.port, "POST", "/api/v1/sessions/s%2042/explore?samples=200&strategy=prior",
                             R"({"budget_ms":300})",
                             {{"Authorization", "Bearer abc"}, {"Content-Type", "application/json"}});
  ASSERT_EQ(r.status, 202) << r.error;
  EXPECT_EQ(r.header("location"), "/api/v1/jobs/1");
  const nlohmann::json body = nlohmann::json::parse(r.body);
  EXPECT_EQ(body["id"], "s 42");
  EXPECT_EQ(body["body"], R"({"budget_ms":300})");
  EXPECT_EQ(body["query"]["samples"], "200");
  EXPECT_EQ(body["query"]["strategy"], "prior");
  EXPECT_EQ(body["auth"], "Bearer abc");
  EXPECT_EQ(body["type"], "application/json");
}

TEST(NetServerTest, SecurityHeadersOnEveryResponse) {
  auto running = testing::StartServer(ServerOptions{}, HealthRouter());
  for (const char* target : {"/api/v1/health", "/api/v1/missing", "/index.html"}) {
    const auto r = HttpRequest(running.port, "GET", target);
    EXPECT_EQ(r.header("x-content-type-options"), "nosniff") << target;
    EXPECT_EQ(r.header("content-security-policy"),
              "default-src 'self'; connect-src 'self' ws: wss:; img-src 'self' data: blob:; media-src 'self' blob:; "
              "frame-ancestors 'self'")
        << target;
    EXPECT_EQ(r.header("cache-control"), "no-store") << target;
  }
  EXPECT_EQ(HttpRequest(running.port, "GET", "/api/v1/cached").header("cache-control"), "max-age=60");
  EXPECT_EQ(HttpRequest(running.port, "GET", "/api/v1/missing").header("content-type"), "application/problem+json");
}

TEST(NetServerTest, HeadOnAnApiRouteHasNoBody) {
  auto running = testing::StartServer(ServerOptions{}, HealthRouter());
  const auto r = HttpRequest(running.port, "HEAD", "/api/v1/health");
  EXPECT_EQ(r.status, 200);
  EXPECT_TRUE(r.body.empty());
  EXPECT_EQ(r.header("content-length"), std::to_string(std::string(R"({"status":"ok"})").size()));
}

TEST(NetServerTest, KeepAliveAndPipelining) {
  auto running = testing::StartServer(ServerOptions{}, HealthRouter());
  HttpClient client(running.port);
  for (int i = 0; i < 10; ++i) ASSERT_EQ(client.Request("GET", "/api/v1/health").status, 200);
  EXPECT_EQ(running.server->Metrics()["connections"]["total"], 1);
  const std::string two = "GET /api/v1/health HTTP/1.1\r\nHost: x\r\n\r\nGET /api/v1/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";
  const std::string replies = RawExchange(running.port, two);
  std::size_t count = 0;
  for (std::size_t at = replies.find("HTTP/1.1 200"); at != std::string::npos; at = replies.find("HTTP/1.1 200", at + 1)) {
    ++count;
  }
  EXPECT_EQ(count, 2u);
  // HTTP/1.0 without keep-alive: answered, then closed.
  const std::string old = RawExchange(running.port, "GET /api/v1/health HTTP/1.0\r\n\r\n", 3s);
  EXPECT_EQ(testing::RawStatus(old), 200);
}

TEST(NetServerTest, MetricsCountRequests) {
  auto running = testing::StartServer(ServerOptions{}, HealthRouter());
  HttpClient client(running.port);
  for (int i = 0; i < 3; ++i) ASSERT_EQ(client.Request("GET", "/api/v1/health").status, 200);
  ASSERT_EQ(client.Request("GET", "/api/v1/nothing").status, 404);
  ASSERT_TRUE(Eventually([&] { return running.server->Metrics()["requests"]["total"] == 4; }));
  const nlohmann::json m = running.server->Metrics();
  EXPECT_EQ(m["requests"]["by_class"]["2xx"], 3);
  EXPECT_EQ(m["requests"]["by_class"]["4xx"], 1);
  EXPECT_EQ(m["requests"]["by_route"]["GET /api/v1/health"], 3);
  EXPECT_EQ(m["requests"]["by_route"]["POST /api/v1/sessions/{id}/explore"], 0);
  EXPECT_EQ(m["latency_ms"]["count"], 4);
  EXPECT_GT(m["latency_ms"]["p50"].get<double>(), 0.0);
  EXPECT_GE(m["latency_ms"]["p99"].get<double>(), m["latency_ms"]["p50"].get<double>());
  EXPECT_EQ(m["connections"]["open"], 1);
  EXPECT_EQ(m["websockets"]["open"], 0);
  EXPECT_TRUE(m["ws_queue"].contains("peak_messages"));
}

TEST(NetServerTest, ConcurrentKeepAliveClients) {
  std::atomic<int> calls{0};
  ServerOptions options;
  options.threads = 2;
  auto running = testing::StartServer(options, HealthRouter(&calls));
  constexpr int kThreads = 8;
  constexpr int kRequests = 200;
  std::atomic<int> ok{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&] {
      HttpClient client(running.port, 10s);
      for (int i = 0; i < kRequests; ++i) {
        if (client.Request("GET", "/api/v1/health").status == 200) ok.fetch_add(1);
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(ok.load(), kThreads * kRequests);
  EXPECT_EQ(calls.load(), kThreads * kRequests);
  ASSERT_TRUE(Eventually([&] {
    return running.server->Metrics()["requests"]["by_route"]["GET /api/v1/health"] == kThreads * kRequests;
  }));
  EXPECT_EQ(running.server->Metrics()["connections"]["total"], kThreads);
}

TEST(NetServerTest, StartAndStopContract) {
  ServerOptions options;
  options.bind = "127.0.0.1";
  options.port = 0;
  HttpServer server(options, HealthRouter(), WsHandlers{});
  const std::uint16_t port = server.Start();
  EXPECT_NE(port, 0);
  EXPECT_THROW(server.Start(), std::logic_error);
  ServerOptions same_port = options;
  same_port.port = port;
  HttpServer clash(same_port, HealthRouter(), WsHandlers{});
  EXPECT_THROW(clash.Start(), std::runtime_error);
  ServerOptions bad_bind = options;
  bad_bind.bind = "not an address";
  HttpServer bad(bad_bind, HealthRouter(), WsHandlers{});
  EXPECT_THROW(bad.Start(), std::runtime_error);
  // An idle keep-alive connection does not hold Stop up.
  HttpClient client(port);
  ASSERT_EQ(client.Request("GET", "/api/v1/health").status, 200);
  const auto before = std::chrono::steady_clock::now();
  server.Stop();
  EXPECT_LT(std::chrono::steady_clock::now() - before, 3s);
  server.Stop();  // idempotent
  EXPECT_NE(HttpRequest(port, "GET", "/api/v1/health", "", {}, 1s).status, 200);
}

}  // namespace
}  // namespace notereach::server::net
