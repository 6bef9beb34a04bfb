#include "net/websocket.h"

#include <gtest/gtest.h>

#include <condition_variable>
#include <future>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string_view>
#include <thread>
#include <vector>

#include "net/http_server.h"
#include "server/net_test_client.h"

namespace notereach::server::net {
namespace {

using namespace std::chrono_literals;
using testing::WsClient;

/// Records what the server side sees; echoes text messages.
class Recorder {
 public:
  WsHandlers Handlers() {
    WsHandlers ws;
    ws.accept = [](const Request& r) -> std::optional<Response> {
      if (r.path.find("/refuse/") != std::string::npos) return Problem(403, "Forbidden", "not this one");
      if (r.path.rfind("/api/v1/sessions/", 0) != 0) return Problem(404, "Not Found", "no stream here");
      return std::nullopt;
    };
    ws.open = [this](const std::shared_ptr<WsConnection>& c, const Request& upgrade) {
      std::lock_guard<std::mutex> lock(mutex_);
      by_path_[upgrade.path] = c;
      queries_[upgrade.path] = upgrade.query;
      cv_.notify_all();
    };
    ws.message = [](const std::shared_ptr<WsConnection>& c, std::string_view text) {
      c->Send(std::make_shared<const std::string>(text));
    };
    ws.close = [this](std::uint64_t id) {
      std::lock_guard<std::mutex> lock(mutex_);
      ++closed_[id];
      for (auto it = by_path_.begin(); it != by_path_.end();) {
        it = it->second->id() == id ? by_path_.erase(it) : std::next(it);
      }
      cv_.notify_all();
    };
    return ws;
  }

  std::shared_ptr<WsConnection> WaitOpen(const std::string& path) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, 5s, [&] { return by_path_.count(path) != 0; });
    const auto it = by_path_.find(path);
    return it == by_path_.end() ? nullptr : it->second;
  }
  bool WaitClosed(std::uint64_t id) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, 5s, [&] { return closed_.count(id) != 0; });
  }
  int CloseCount(std::uint64_t id) {
    std::lock_guard<std::mutex> lock(mutex_);
    return closed_.count(id) != 0 ? closed_[id] : 0;
  }
  std::map<std::string, std::string> Query(const std::string& path) {
    std::lock_guard<std::mutex> lock(mutex_);
    return queries_[path];
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::map<std::string, std::shared_ptr<WsConnection>> by_path_;
  std::map<std::string, std::map<std::string, std::string>> queries_;
  std::map<std::uint64_t, int> closed_;
};

class NetWebSocketTest : public ::testing::Test {
 protected:
  void Start(ServerOptions options = {}) { running_ = testing::StartServer(std::move(options), Router{}, recorder_.Handlers()); }
  void TearDown() override { running_.server.reset(); }

  Recorder recorder_;
  testing::RunningServer running_;
};

TEST_F(NetWebSocketTest, EchoesTextAndReportsCloseExactlyOnce) {
  Start();
  WsClient client;
  ASSERT_FALSE(client.Connect(running_.port, "/api/v1/sessions/a/stream?token=t0k"));
  const auto connection = recorder_.WaitOpen("/api/v1/sessions/a/stream");
  ASSERT_TRUE(connection);
  EXPECT_EQ(recorder_.Query("/api/v1/sessions/a/stream").at("token"), "t0k");
  ASSERT_TRUE(client.SendText(R"({"type":"ping"})"));
  const auto reply = client.Read();
  ASSERT_TRUE(reply.ok) << reply.ec.message();
  EXPECT_EQ(reply.text, R"({"type":"ping"})");
  const std::uint64_t id = connection->id();
  client.Close(1000);
  ASSERT_TRUE(recorder_.WaitClosed(id));
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(recorder_.CloseCount(id), 1);
  EXPECT_FALSE(connection->Send(std::make_shared<const std::string>("late")));
  running_.server->Stop();
  EXPECT_EQ(recorder_.CloseCount(id), 1);
}

TEST_F(NetWebSocketTest, AcceptHandlerRefusalIsSentAsHttp) {
  Start();
  WsClient refused;
  EXPECT_TRUE(refused.Connect(running_.port, "/api/v1/sessions/refuse/stream"));
  EXPECT_EQ(refused.refused_status(), 403);
  WsClient elsewhere;
  EXPECT_TRUE(elsewhere.Connect(running_.port, "/not-api/stream"));
  EXPECT_EQ(elsewhere.refused_status(), 404);
}

TEST_F(NetWebSocketTest, SameOriginOnlyByDefault) {
  Start();
  const std::string self = "http://127.0.0.1:" + std::to_string(running_.port);
  WsClient evil;
  EXPECT_TRUE(evil.Connect(running_.port, "/api/v1/sessions/o1/stream", {{"Origin", "http://evil.example"}}));
  EXPECT_EQ(evil.refused_status(), 403);
  WsClient null_origin;
  EXPECT_TRUE(null_origin.Connect(running_.port, "/api/v1/sessions/o2/stream", {{"Origin", "null"}}));
  EXPECT_EQ(null_origin.refused_status(), 403);
  WsClient other_port;
  EXPECT_TRUE(other_port.Connect(running_.port, "/api/v1/sessions/o3/stream", {{"Origin", "http://127.0.0.1:1"}}));
  EXPECT_EQ(other_port.refused_status(), 403);
  WsClient same;
  EXPECT_FALSE(same.Connect(running_.port, "/api/v1/sessions/o4/stream", {{"Origin", self}}));
  WsClient no_origin;
  EXPECT_FALSE(no_origin.Connect(running_.port, "/api/v1/sessions/o5/stream"));
}

TEST_F(NetWebSocketTest, AllowedOriginsReplaceSameOrigin) {
  ServerOptions options;
  options.allowed_origins = {"https://lab.example.org"};
  Start(options);
  WsClient listed;
  EXPECT_FALSE(listed.Connect(running_.port, "/api/v1/sessions/l1/stream", {{"Origin", "https://lab.example.org"}}));
  WsClient same;
  EXPECT_TRUE(same.Connect(running_.port, "/api/v1/sessions/l2/stream",
                           {{"Origin", "http://127.0.0.1:" + std::to_string(running_.port)}}));
  EXPECT_EQ(same.refused_status(), 403);
}

TEST_F(NetWebSocketTest, MessageOverTheLimitClosesWith1009) {
  Start();
  const Limits limits;
  WsClient client;
  ASSERT_FALSE(client.Connect(running_.port, "/api/v1/sessions/big/stream"));
  ASSERT_TRUE(client.SendText(std::string(limits.max_ws_message_bytes, 'a')));
  const auto echoed = client.Read();
  ASSERT_TRUE(echoed.ok) << echoed.ec.message();
  EXPECT_EQ(echoed.text.size(), limits.max_ws_message_bytes);
  client.SendText(std::string(limits.max_ws_message_bytes + 1, 'a'));
  const auto after = client.Read();
  EXPECT_FALSE(after.ok);
  EXPECT_EQ(client.close_code(), 1009);
}

TEST_F(NetWebSocketTest, BinaryFrameClosesWith1003) {
  Start();
  WsClient client;
  ASSERT_FALSE(client.Connect(running_.port, "/api/v1/sessions/bin/stream"));
  const auto connection = recorder_.WaitOpen("/api/v1/sessions/bin/stream");
  ASSERT_TRUE(connection);
  ASSERT_TRUE(client.SendBinary(std::string("\x01\x02\x03", 3)));
  const auto after = client.Read();
  EXPECT_FALSE(after.ok);
  EXPECT_EQ(client.close_code(), 1003);
  EXPECT_TRUE(recorder_.WaitClosed(connection->id()));
}

TEST_F(NetWebSocketTest, SlowClientIsDroppedWith1013WhileOthersKeepReceiving) {
  ServerOptions options;
  options.limits.ws_close_timeout = 10s;  // time for the slow client to catch up and see the close frame
  Start(options);
  const Limits& limits = options.limits;
  WsClient slow;
  ASSERT_FALSE(slow.Connect(running_.port, "/api/v1/sessions/slow/stream", {}, /*receive_buffer_bytes=*/16 * 1024));
  WsClient fast;
  ASSERT_FALSE(fast.Connect(running_.port, "/api/v1/sessions/fast/stream"));
  const auto slow_connection = recorder_.WaitOpen("/api/v1/sessions/slow/stream");
  const auto fast_connection = recorder_.WaitOpen("/api/v1/sessions/fast/stream");
  ASSERT_TRUE(slow_connection && fast_connection);

  constexpr int kFastMessages = 200;  // below the queue limit whatever the pace
  auto fast_received = std::async(std::launch::async, [&] {
    int received = 0;
    for (int i = 0; i < kFastMessages; ++i) {
      const auto r = fast.Read(10s);
      if (!r.ok || r.text != "fast " + std::to_string(i)) break;
      ++received;
    }
    return received;
  });

  const auto kilobyte = std::make_shared<const std::string>(1024, 'k');
  int accepted = 0, refused = 0;
  for (int i = 0; i < 10'000; ++i) {
    if (slow_connection->Send(kilobyte)) {
      ++accepted;
    } else {
      ++refused;
    }
    if (i % 50 == 0 && i / 50 < kFastMessages) {
      EXPECT_TRUE(fast_connection->Send(std::make_shared<const std::string>("fast " + std::to_string(i / 50))));
    }
  }
  EXPECT_GT(refused, 0);
  EXPECT_LT(accepted, 10'000);
  RecordProperty("accepted", accepted);
  EXPECT_EQ(fast_received.get(), kFastMessages);

  const nlohmann::json metrics = running_.server->Metrics();
  EXPECT_LE(metrics["ws_queue"]["peak_messages"].get<std::size_t>(), limits.max_ws_queue_messages);
  EXPECT_LE(metrics["ws_queue"]["peak_bytes"].get<std::size_t>(), limits.max_ws_queue_bytes);
  EXPECT_GE(metrics["websockets"]["dropped_slow"].get<int>(), 1);

  // The slow client finally reads: what was queued before the drop, then close 1013.
  const std::size_t drained = slow.DrainUntilClosed(20s);
  EXPECT_LE(drained, static_cast<std::size_t>(accepted));
  RecordProperty("drained", static_cast<int>(drained));
  EXPECT_EQ(slow.close_code(), 1013);
  EXPECT_TRUE(recorder_.WaitClosed(slow_connection->id()));

  // The fast client is untouched.
  ASSERT_TRUE(fast.SendText("still here"));
  const auto echo = fast.Read();
  ASSERT_TRUE(echo.ok);
  EXPECT_EQ(echo.text, "still here");
}

TEST_F(NetWebSocketTest, StopClosesWebSocketsWith1001) {
  Start();
  WsClient client;
  ASSERT_FALSE(client.Connect(running_.port, "/api/v1/sessions/stop/stream"));
  const auto connection = recorder_.WaitOpen("/api/v1/sessions/stop/stream");
  ASSERT_TRUE(connection);
  const std::uint64_t id = connection->id();
  auto stopped = std::async(std::launch::async, [&] { running_.server->Stop(); });
  const auto r = client.Read(10s);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(client.close_code(), 1001);
  stopped.get();
  EXPECT_EQ(recorder_.CloseCount(id), 1);
  EXPECT_FALSE(connection->Send(std::make_shared<const std::string>("after stop")));
}

TEST_F(NetWebSocketTest, PingsKeepAQuietClientAlive) {
  ServerOptions options;
  options.limits.idle_timeout = 300ms;  // the server pings after 150 ms of silence
  Start(options);
  WsClient client;
  ASSERT_FALSE(client.Connect(running_.port, "/api/v1/sessions/quiet/stream"));
  const auto connection = recorder_.WaitOpen("/api/v1/sessions/quiet/stream");
  ASSERT_TRUE(connection);
  // Reading answers the pings; nothing else arrives for several idle periods.
  auto read = std::async(std::launch::async, [&] { return client.Read(1500ms); });
  std::this_thread::sleep_for(1200ms);
  EXPECT_EQ(recorder_.CloseCount(connection->id()), 0);
  EXPECT_EQ(running_.server->Metrics()["websockets"]["open"], 1);
  const auto r = read.get();
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.timed_out);
  EXPECT_EQ(client.close_code(), 0);
}

TEST_F(NetWebSocketTest, ASilentPeerTimesOut) {
  ServerOptions options;
  options.limits.idle_timeout = 300ms;
  Start(options);
  WsClient client;
  ASSERT_FALSE(client.Connect(running_.port, "/api/v1/sessions/silent/stream"));
  const auto connection = recorder_.WaitOpen("/api/v1/sessions/silent/stream");
  ASSERT_TRUE(connection);
  // Not reading: pings go unanswered and the server gives up.
  EXPECT_TRUE(recorder_.WaitClosed(connection->id()));
}

TEST_F(NetWebSocketTest, ApplicationCloseSendsItsCode) {
  Start();
  WsClient client;
  ASSERT_FALSE(client.Connect(running_.port, "/api/v1/sessions/policy/stream"));
  const auto connection = recorder_.WaitOpen("/api/v1/sessions/policy/stream");
  ASSERT_TRUE(connection);
  connection->Close(1008, "bad token");
  EXPECT_FALSE(connection->Send(std::make_shared<const std::string>("x")));
  const auto r = client.Read(5s);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(client.close_code(), 1008);
  EXPECT_EQ(client.close_reason(), "bad token");
  EXPECT_TRUE(recorder_.WaitClosed(connection->id()));
}

// Raw client frames for the protocol-error tests: FIN, the opcode, masked with the zero key
// (valid) unless `masked` is false (a protocol error from a client, RFC 6455 §5.1).
std::string ClientFrame(std::uint8_t opcode, std::string_view payload, bool masked = true, std::size_t announced = 0) {
  const std::size_t length = announced != 0 ? announced : payload.size();
  std::string f(1, static_cast<char>(0x80 | opcode));
  const char mask_bit = masked ? static_cast<char>(0x80) : 0;
  if (length < 126) {
    f.push_back(static_cast<char>(mask_bit | static_cast<char>(length)));
  } else {
    f.push_back(static_cast<char>(mask_bit | 126));
    f.push_back(static_cast<char>(length >> 8));
    f.push_back(static_cast<char>(length & 0xff));
  }
  if (masked) f.append(4, '\0');
  return f.append(payload);
}

// A raw connection upgraded to a WebSocket on `path` (the server's 101 read and discarded).
std::unique_ptr<testing::RawConnection> RawUpgrade(std::uint16_t port, const std::string& path) {
  auto c = std::make_unique<testing::RawConnection>(port, 3s);
  if (!c->connected()) return nullptr;
  c->Send("GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
          "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
          "Sec-WebSocket-Version: 13\r\n\r\n");
  bool closed = false;
  const std::string reply = c->ReadAll(300ms, &closed);
  if (closed || reply.rfind("HTTP/1.1 101", 0) != 0) return nullptr;
  return c;
}

// The fuzz_ws refusals: a connection that ends on a protocol error right after a close the server
// started (a binary frame → 1003, then a frame Beast rejects, in one burst) was never released —
// Beast 1.74's read (failing the frame) and close (waiting for the read) each waited for the
// other — so its per-address slot stayed taken and one address was refused after
// max_connections_per_address such runs. Every one must be released, and a new one accepted.
TEST_F(NetWebSocketTest, ProtocolErrorsAfterACloseReleaseTheirConnection) {
  ServerOptions options;
  options.limits.max_connections_per_address = 4;
  options.limits.ws_close_timeout = 200ms;
  Start(options);
  const std::vector<std::string> second = {
      ClientFrame(0x1, "unmasked", /*masked=*/false),   // protocol error
      ClientFrame(0x1, "bad \xff\xfe utf-8"),           // 1007
      ClientFrame(0x9, std::string(126, 'p')),           // control frame too long
      ClientFrame(0x3, "reserved opcode"),               // protocol error
      ClientFrame(0x8, std::string("\x03\xe8\xff", 3)),  // close with invalid UTF-8 reason
  };
  constexpr int kRuns = 12;  // 3 × the per-address cap
  for (int i = 0; i < kRuns; ++i) {
    const std::string path = "/api/v1/sessions/p" + std::to_string(i) + "/stream";
    auto c = RawUpgrade(running_.port, path);
    ASSERT_TRUE(c) << "run " << i << ": upgrade refused (a connection of an earlier run still counted)";
    const auto connection = recorder_.WaitOpen(path);
    ASSERT_TRUE(connection);
    ASSERT_TRUE(c->Send(ClientFrame(0x2, "\x01\x02") + second[static_cast<std::size_t>(i) % second.size()]));
    EXPECT_TRUE(c->WaitClosed(3s)) << "run " << i;
    EXPECT_TRUE(recorder_.WaitClosed(connection->id())) << "run " << i << ": the end was never reported";
  }
  // Nothing left open.
  for (int i = 0; i < 100 && running_.server->Metrics()["connections"]["open"] != 0; ++i) std::this_thread::sleep_for(20ms);
  EXPECT_EQ(running_.server->Metrics()["connections"]["open"], 0);
  EXPECT_EQ(running_.server->Metrics()["websockets"]["open"], 0);
  WsClient client;
  EXPECT_FALSE(client.Connect(running_.port, "/api/v1/sessions/after/stream"));
}

// The same wait, with the close started by the application while the server reads a text frame's
// payload that turns out not to be UTF-8: the connection is released all the same (its socket
// within the close timeout; the connection, and its slot, a close timeout later).
TEST_F(NetWebSocketTest, AnApplicationCloseDuringABadFrameReleasesTheConnection) {
  ServerOptions options;
  options.limits.ws_close_timeout = 200ms;
  Start(options);
  auto c = RawUpgrade(running_.port, "/api/v1/sessions/mid/stream");
  ASSERT_TRUE(c);
  auto connection = recorder_.WaitOpen("/api/v1/sessions/mid/stream");
  ASSERT_TRUE(connection);
  const std::uint64_t id = connection->id();
  // A text frame of 200 bytes, 10 of them sent: the server waits inside the frame's payload.
  ASSERT_TRUE(c->Send(ClientFrame(0x1, "0123456789", true, 200)));
  std::this_thread::sleep_for(200ms);
  connection->Close(1000, "bye");
  connection.reset();  // the application lets go, as the lab server does once told of the end
  std::this_thread::sleep_for(100ms);
  ASSERT_TRUE(c->Send(std::string(190, '\xff')));  // the rest: not UTF-8
  EXPECT_TRUE(c->WaitClosed(3s));
  EXPECT_TRUE(recorder_.WaitClosed(id));
  for (int i = 0; i < 100 && running_.server->Metrics()["connections"]["open"] != 0; ++i) std::this_thread::sleep_for(20ms);
  EXPECT_EQ(running_.server->Metrics()["connections"]["open"], 0);
  EXPECT_EQ(running_.server->Metrics()["websockets"]["open"], 0);
}

}  // namespace
}  // namespace notereach::server::net
