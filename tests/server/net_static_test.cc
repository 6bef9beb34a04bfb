#include "net/static_files.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "net/http_server.h"
#include "server/net_test_client.h"

namespace notereach::server::net {
namespace {

namespace fs = std::filesystem;
using testing::HttpRequest;
using testing::RawExchange;
using testing::RawStatus;

constexpr const char* kSecret = "TOP-SECRET-OUTSIDE-WEB-ROOT";
constexpr const char* kIndex = "<!doctype html><title>notereach</title>";
constexpr const char* kScript = "export const answer = 42;";

void WriteFile(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

class NetStaticTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    base_ = fs::temp_directory_path() / ("notereach-net-static-" + std::to_string(rd()));
    root_ = base_ / "web";
    WriteFile(root_ / "index.html", kIndex);
    WriteFile(root_ / "js" / "app.js", kScript);
    WriteFile(root_ / "js" / "mod.mjs", kScript);
    WriteFile(root_ / "docs" / "index.html", "<p>docs</p>");
    WriteFile(root_ / "style.css", "body{}");
    WriteFile(root_ / "engine.wasm", std::string("\0asm", 4));
    WriteFile(root_ / ".env", kSecret);
    WriteFile(base_ / "secret.txt", kSecret);            // next to the root, outside it
    WriteFile(base_ / "web2" / "secret.txt", kSecret);   // a sibling whose name extends the root's
    fs::create_directory_symlink(base_, root_ / "escape");          // symlinked directory → outside
    fs::create_symlink(base_ / "secret.txt", root_ / "linked.txt");  // symlinked file → outside
    fs::create_symlink(root_ / "js" / "app.js", root_ / "alias.js");  // symlink inside the root: fine
    ServerOptions options;
    options.web_root = root_;
    server_ = testing::StartServer(options, Router{});
  }
  void TearDown() override {
    server_.server.reset();
    std::error_code ec;
    fs::remove_all(base_, ec);
  }

  fs::path base_, root_;
  testing::RunningServer server_;
};

TEST_F(NetStaticTest, ServesIndexAndAssetsWithTypes) {
  auto r = HttpRequest(server_.port, "GET", "/");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, kIndex);
  EXPECT_EQ(r.header("content-type"), "text/html; charset=utf-8");
  EXPECT_EQ(r.header("x-content-type-options"), "nosniff");
  EXPECT_NE(r.header("content-security-policy").find("default-src 'self'"), std::string::npos);
  EXPECT_FALSE(r.header("cache-control").empty());

  r = HttpRequest(server_.port, "GET", "/js/app.js");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, kScript);
  EXPECT_EQ(r.header("content-type"), "text/javascript; charset=utf-8");
  EXPECT_EQ(HttpRequest(server_.port, "GET", "/js/mod.mjs").header("content-type"), "text/javascript; charset=utf-8");
  EXPECT_EQ(HttpRequest(server_.port, "GET", "/style.css").header("content-type"), "text/css; charset=utf-8");
  EXPECT_EQ(HttpRequest(server_.port, "GET", "/engine.wasm").header("content-type"), "application/wasm");
  EXPECT_EQ(HttpRequest(server_.port, "GET", "/docs/").body, "<p>docs</p>");
  EXPECT_EQ(HttpRequest(server_.port, "GET", "/docs").body, "<p>docs</p>");
  EXPECT_EQ(HttpRequest(server_.port, "GET", "/alias.js").body, kScript);
  EXPECT_EQ(HttpRequest(server_.port, "GET", "/js/app%2Ejs").body, kScript);  // an encoded dot in a name is fine
}

TEST_F(NetStaticTest, HeadHasLengthButNoBody) {
  const auto r = HttpRequest(server_.port, "HEAD", "/js/app.js");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.header("content-length"), std::to_string(std::string(kScript).size()));
  EXPECT_TRUE(r.body.empty());
}

TEST_F(NetStaticTest, OtherMethodsAndMissingFiles) {
  const auto post = HttpRequest(server_.port, "POST", "/index.html", "x");
  EXPECT_EQ(post.status, 405);
  EXPECT_EQ(post.header("allow"), "GET, HEAD");
  const auto missing = HttpRequest(server_.port, "GET", "/nope.js");
  EXPECT_EQ(missing.status, 404);
  EXPECT_EQ(missing.header("content-type"), "application/problem+json");
  EXPECT_EQ(nlohmann::json::parse(missing.body)["status"], 404);
}

TEST_F(NetStaticTest, TraversalAttemptsNeverEscapeTheRoot) {
  const std::string abs = (base_ / "secret.txt").string();
  const std::vector<std::string> attempts = {
      "/../secret.txt",
      "/../../../../etc/passwd",
      "/js/../../secret.txt",
      "/%2e%2e/secret.txt",
      "/%2E%2E/secret.txt",
      "/.%2e/secret.txt",
      "/%2e./secret.txt",
      "/js/%2e%2e/%2e%2e/secret.txt",
      "/..%2fsecret.txt",
      "/%2e%2e%2fsecret.txt",
      "/..%5csecret.txt",
      "/..%5c..%5csecret.txt",
      "/..\\secret.txt",
      "/js\\..\\..\\secret.txt",
      "//etc/passwd",
      "///etc/passwd",
      "/" + abs,
      "//" + abs,
      "/index.html%00.js",
      "/%00/../secret.txt",
      "/%c0%ae%c0%ae/secret.txt",
      "/%c0%ae%c0%ae%c0%afsecret.txt",
      "/%e0%80%ae%e0%80%ae/secret.txt",
      "/escape/secret.txt",
      "/escape/web2/secret.txt",
      "/linked.txt",
      "/.env",
      "/%2eenv",
      "/../web2/secret.txt",
      "/./../secret.txt",
      "/%252e%252e/secret.txt",
  };
  ASSERT_GE(attempts.size(), 20u);
  for (const std::string& target : attempts) {
    // Raw bytes: no client library normalizes the path on the way.
    const std::string reply =
        RawExchange(server_.port, "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
    const int status = RawStatus(reply);
    EXPECT_TRUE(status == 400 || status == 404) << target << " → " << status;
    EXPECT_NE(reply.find("application/problem+json"), std::string::npos) << target;
    EXPECT_EQ(reply.find(kSecret), std::string::npos) << target;
    EXPECT_EQ(reply.find("root:"), std::string::npos) << target;
  }
}

TEST(NetStaticFilesTest, ContentTypes) {
  EXPECT_EQ(StaticFiles::ContentType("a.html"), "text/html; charset=utf-8");
  EXPECT_EQ(StaticFiles::ContentType("a.JS"), "text/javascript; charset=utf-8");
  EXPECT_EQ(StaticFiles::ContentType("a.svg"), "image/svg+xml");
  EXPECT_EQ(StaticFiles::ContentType("a.png"), "image/png");
  EXPECT_EQ(StaticFiles::ContentType("a.json"), "application/json");
  EXPECT_EQ(StaticFiles::ContentType("a.wav"), "audio/wav");
  EXPECT_EQ(StaticFiles::ContentType("a.woff2"), "font/woff2");
  EXPECT_EQ(StaticFiles::ContentType("a.bin"), "application/octet-stream");
}

TEST(NetStaticFilesTest, NoWebRootServesNothingAndAMissingRootFailsStart) {
  auto running = testing::StartServer(ServerOptions{}, Router{});
  EXPECT_EQ(HttpRequest(running.port, "GET", "/").status, 404);
  ServerOptions options;
  options.port = 0;
  options.web_root = "/nonexistent/notereach/web";
  HttpServer server(options, Router{}, WsHandlers{});
  EXPECT_THROW(server.Start(), std::runtime_error);
}

}  // namespace
}  // namespace notereach::server::net
