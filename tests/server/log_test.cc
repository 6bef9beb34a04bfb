#include "log/log.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "server/cli_test_util.h"
#include "server/net_test_client.h"

namespace notereach::server::log {
namespace {

using nlohmann::json;

std::vector<json> Lines(const std::string& text) {
  std::vector<json> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(json::parse(line));  // each line is JSON
  return out;
}

// Captures the log for one test and restores the defaults after it.
class LogTest : public ::testing::Test {
 protected:
  void SetUp() override { SetSink(&captured_); }
  void TearDown() override {
    SetSink(nullptr);
    SetLevel(Level::kInfo);
  }
  std::ostringstream captured_;
};

TEST(LogLevel, NamesRoundTripAndUnknownNamesAreRefused) {
  for (Level l : {Level::kDebug, Level::kInfo, Level::kWarn, Level::kError}) EXPECT_EQ(ParseLevel(LevelName(l)), l);
  for (const char* bad : {"", "INFO", "verbose", "warning", "info "}) EXPECT_FALSE(ParseLevel(bad)) << bad;
}

TEST_F(LogTest, LinesBelowTheLevelAreDroppedOthersAreOneJsonObjectEach) {
  SetLevel(Level::kWarn);
  EXPECT_FALSE(Enabled(Level::kInfo));
  EXPECT_TRUE(Enabled(Level::kError));
  Write(Level::kDebug, "not shown");
  Write(Level::kInfo, "not shown either");
  Write(Level::kWarn, "two\nlines?", {{"port", 8080}, {"level", "forged"}, {"msg", "forged"}});
  Write(Level::kError, "bad bytes", {{"path", std::string("/a\xff\xfe")}});
  Write(Level::kError, "not an object", json::array({1, 2}));
  const std::vector<json> lines = Lines(captured_.str());
  ASSERT_EQ(lines.size(), 3u) << captured_.str();
  EXPECT_EQ(lines[0], (json{{"level", "warn"}, {"msg", "two\nlines?"}, {"port", 8080}}));  // the fields cannot forge them
  EXPECT_EQ(lines[1]["level"], "error");
  EXPECT_EQ(lines[1]["path"], "/a\xEF\xBF\xBD\xEF\xBF\xBD");  // U+FFFD for each bad byte
  EXPECT_EQ(lines[2]["fields"], json::array({1, 2}));
}

TEST_F(LogTest, DebugLevelLogsEveryRequestInfoDoesNot) {
  net::Router router;
  router.Add("GET", "/api/v1/health", [](net::Request&) { return net::Response{}; });
  auto running = net::testing::StartServer(net::ServerOptions{}, std::move(router));
  net::testing::HttpClient client(running.port);
  ASSERT_EQ(client.Request("GET", "/api/v1/health?x=1").status, 200);
  SetLevel(Level::kDebug);
  ASSERT_EQ(client.Request("GET", "/api/v1/health?x=2").status, 200);
  ASSERT_EQ(client.Request("GET", "/api/v1/nothing").status, 404);
  ASSERT_EQ(client.Request("POST", "/api/v1/health", std::string(70 * 1024, 'x')).status, 413);  // refused before routing
  running.server->Stop();
  const std::vector<json> lines = Lines(captured_.str());
  ASSERT_EQ(lines.size(), 3u) << captured_.str();
  EXPECT_EQ(lines[0]["msg"], "request");
  EXPECT_EQ(lines[0]["method"], "GET");
  EXPECT_EQ(lines[0]["target"], "/api/v1/health?x=2");
  EXPECT_EQ(lines[0]["status"], 200);
  EXPECT_EQ(lines[0]["remote"], "127.0.0.1");
  EXPECT_GE(lines[0]["ms"].get<double>(), 0.0);
  EXPECT_EQ(lines[1]["status"], 404);
  EXPECT_EQ(lines[2]["status"], 413);
  EXPECT_EQ(lines[2]["method"], "POST");
}

TEST(ServeCli, BadLogLevelIsOneErrorLine) {
  // Also with no web UI to warn about: the bad option is reported before anything else.
  testing::ExpectOneErrorLine({"serve", "--log-level", "loud", "--port", "0", "--web", "/nonexistent"});
  testing::ExpectOneErrorLine({"serve", "--log-level", "loud", "--port", "0"});
}

}  // namespace
}  // namespace notereach::server::log
