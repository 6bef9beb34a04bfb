// Load, bounded in time: wrk against GET /api/v1/health, and 100 WebSocket clients following one
// real-time session. Durations: NOTEREACH_LOAD_WRK_S (default 20) and NOTEREACH_LOAD_WS_S (60).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <regex>

#include "lab_demo_util.h"
#include "lab_test_util.h"

namespace notereach::server {
namespace {

using namespace testing;
using namespace std::chrono_literals;

int Seconds(const char* name, int fallback) {
  const char* env = std::getenv(name);
  return env ? std::max(1, std::atoi(env)) : fallback;
}

std::string RunCommandOutput(const std::string& command) {
  std::string out;
  FILE* p = ::popen(command.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  ::pclose(p);
  return out;
}

TEST(LabLoad, WrkOnHealthHasNoErrors) {
  if (std::system("command -v wrk >/dev/null 2>&1") != 0) GTEST_SKIP() << "wrk is not installed (scripts/install-deps.sh brings it)";
  const auto dir = TempDir("wrk");
  InProcessServer server(dir);
  const int seconds = Seconds("NOTEREACH_LOAD_WRK_S", 20);
  const std::string out = RunCommandOutput("wrk -t2 -c50 -d" + std::to_string(seconds) + "s --latency http://127.0.0.1:" +
                              std::to_string(server.port()) + "/api/v1/health 2>&1");
  std::cout << out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, std::regex(R"(([0-9]+) requests in)"))) << out;
  EXPECT_GT(std::stol(m[1]), 1000);
  EXPECT_EQ(out.find("Non-2xx"), std::string::npos) << out;
  EXPECT_EQ(out.find("Socket errors"), std::string::npos) << out;
  HttpClient c(server.port());
  EXPECT_EQ(c.Request("GET", "/api/v1/health").status, 200);
  server.Stop();
  std::filesystem::remove_all(dir);
}

TEST(LabLoad, HundredWebSocketFollowersOfARealTimeSession) {
  const auto dir = TempDir("ws100");
  InProcessServer server(dir);
  HttpClient c(server.port());
  const json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 2}, {"realtime", true}});
  const std::string id = s["id"], token = s["observer_token"], base = "/api/v1/sessions/" + id;
  ASSERT_EQ(Demonstrate(c, id, s["token"], "C:0.5 F:0.5 D:0.5 E:1").status, 200);

  constexpr int kClients = 100;
  const int seconds = Seconds("NOTEREACH_LOAD_WS_S", 60);
  std::vector<std::unique_ptr<WsClient>> clients;
  for (int i = 0; i < kClients; ++i) {
    clients.push_back(std::make_unique<WsClient>(10s));
    ASSERT_FALSE(clients.back()->Connect(server.port(), base + "/stream?token=" + token)) << i;
    ASSERT_TRUE(clients.back()->Read().ok) << "hello " << i;
  }
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 5000}, {"budget_ms", 50}}.dump(), Auth(s["token"])).status, 202);
  const auto start = std::chrono::steady_clock::now();
  const auto end = start + std::chrono::seconds(seconds);
  std::atomic<int> dropped{0};
  std::vector<std::vector<std::pair<double, double>>> samples(kClients);  // (wall s, simulated s) of each sample
  std::vector<int> states(kClients, 0);
  std::vector<std::thread> readers;
  for (int i = 0; i < kClients; ++i) {
    readers.emplace_back([&, i] {
      while (std::chrono::steady_clock::now() < end) {
        const auto r = clients[static_cast<std::size_t>(i)]->Read(std::chrono::duration_cast<std::chrono::milliseconds>(
            end - std::chrono::steady_clock::now() + 3000ms));
        if (!r.ok) {
          if (std::chrono::steady_clock::now() < end) ++dropped;
          return;
        }
        const json m = json::parse(r.text);
        if (m["type"] == "sample") {
          samples[static_cast<std::size_t>(i)].emplace_back(
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), m["t_s"].get<double>());
        }
        states[static_cast<std::size_t>(i)] += m["type"] == "state";
      }
    });
  }
  for (auto& t : readers) t.join();
  ASSERT_EQ(c.Request("POST", base + "/stop", "", Auth(s["token"])).status, 200);
  EXPECT_EQ(dropped.load(), 0);
  // Every client saw the same samples; the simulation kept real time.
  const auto& first = samples[0];
  ASSERT_GE(first.size(), static_cast<std::size_t>(seconds / 2)) << "about one sample per note";
  for (int i = 1; i < kClients; ++i) {
    const std::size_t n = std::min(samples[static_cast<std::size_t>(i)].size(), first.size());
    EXPECT_GE(n + 1, first.size()) << "client " << i << " missed samples";
    EXPECT_GT(states[static_cast<std::size_t>(i)], seconds * 10) << "state stream at a useful rate";
  }
  const double wall = first.back().first - first.front().first, simulated = first.back().second - first.front().second;
  std::cout << "samples " << first.size() << " in " << wall << " s wall, " << simulated << " s simulated; states/client "
            << states[0] / std::max(1.0, wall) << "/s\n";
  EXPECT_NEAR(simulated / wall, 1.0, 0.1) << "the simulation keeps real time";
  const json metrics = Body(c.Request("GET", "/api/v1/metrics"));
  std::cout << metrics.dump().substr(0, 800) << "\n";
  server.Stop();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace notereach::server
