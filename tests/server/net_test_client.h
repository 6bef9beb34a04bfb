#pragma once

// A small synchronous client for tests of the HTTP/WebSocket server: every call takes a timeout
// and never hangs. HTTP request → (status, headers, body); raw TCP bytes; WebSocket
// connect/send/read; and StartServer (an HttpServer on an ephemeral port).
// The Beast code lives in net_test_client.cc, compiled once: this header is cheap to include.

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "net/http_server.h"

namespace notereach::server::net::testing {

using namespace std::chrono_literals;

inline constexpr std::chrono::milliseconds kClientTimeout{5'000};
/// A request's reply may take long under the sanitizers (a demonstration renders audio): the
/// HTTP client waits this long by default.
inline constexpr std::chrono::milliseconds kHttpTimeout{30'000};

/// Under the sanitizers the lab runs several times slower, and slower still on a loaded machine
/// (CI's sanitizer stage shares two cores with its own builds): a wait for a job to finish, an
/// upper bound that only catches a hang, is this many times longer there.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr int kPatience = 4;
#else
inline constexpr int kPatience = 1;
#endif
template <class Rep, class Period>
constexpr std::chrono::duration<Rep, Period> Patient(std::chrono::duration<Rep, Period> wait) {
  return wait * kPatience;
}

std::string Lower(std::string_view s);

struct HttpResult {
  int status = 0;                              // 0: no response (see error)
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
  std::string error;                           // transport error, "" if a response arrived
  bool keep_alive = false;

  std::string header(std::string_view name) const {
    const auto it = headers.find(Lower(name));
    return it == headers.end() ? std::string() : it->second;
  }
};

using Headers = std::vector<std::pair<std::string, std::string>>;

/// A keep-alive HTTP/1.1 connection to 127.0.0.1:port; reconnects if the server closed it.
class HttpClient {
 public:
  explicit HttpClient(std::uint16_t port, std::chrono::milliseconds timeout = kHttpTimeout);
  /// Connects from `source_address` (e.g. "127.0.0.2": all of 127.0.0.0/8 is loopback on Linux, so
  /// a test can play a second client address).
  HttpClient(std::uint16_t port, std::string source_address, std::chrono::milliseconds timeout = kHttpTimeout);
  ~HttpClient();
  HttpClient(const HttpClient&) = delete;
  HttpClient& operator=(const HttpClient&) = delete;

  /// Sends one request and reads its response. If a reused keep-alive connection turns out to
  /// have been closed by the server (idle timeout) before any response, reconnects and retries once;
  /// never after a timeout (the server may still be working on a request that is not idempotent).
  HttpResult Request(const std::string& method, const std::string& target, const std::string& body = "",
                     const Headers& headers = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One request on a fresh connection.
HttpResult HttpRequest(std::uint16_t port, const std::string& method, const std::string& target,
                       const std::string& body = "", const Headers& headers = {},
                       std::chrono::milliseconds timeout = kHttpTimeout);

/// A plain TCP connection for sending arbitrary bytes.
class RawConnection {
 public:
  explicit RawConnection(std::uint16_t port, std::chrono::milliseconds timeout = kClientTimeout);
  ~RawConnection();
  RawConnection(const RawConnection&) = delete;
  RawConnection& operator=(const RawConnection&) = delete;

  bool connected() const;

  /// Writes all of `bytes`; false if the connection failed (closed or reset by the server).
  bool Send(std::string_view bytes);

  /// Reads until the server closes the connection or `timeout` passes (the connection stays
  /// usable); returns what arrived. *closed (if given) tells which.
  std::string ReadAll(std::chrono::milliseconds timeout, bool* closed = nullptr);

  /// True if the server closes the connection within `timeout` (data received is discarded).
  bool WaitClosed(std::chrono::milliseconds timeout);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Sends raw bytes on a fresh connection and returns everything the server sends back until it
/// closes or `timeout` passes.
std::string RawExchange(std::uint16_t port, std::string_view bytes, std::chrono::milliseconds timeout = kClientTimeout);

/// The status code of the first response line in raw bytes ("HTTP/1.1 404 ..." → 404), or 0.
int RawStatus(std::string_view response);

/// A WebSocket client. Every operation has a timeout; after a failed or timed-out read the
/// connection is unusable (as with Beast streams in general).
class WsClient {
 public:
  explicit WsClient(std::chrono::milliseconds timeout = kClientTimeout);
  ~WsClient();
  WsClient(const WsClient&) = delete;
  WsClient& operator=(const WsClient&) = delete;

  /// Connects and performs the upgrade. receive_buffer_bytes > 0 shrinks SO_RCVBUF (a slow client).
  /// On failure returns the error (true when converted to bool); if the server answered with
  /// HTTP instead, refused_status() has it.
  std::error_code Connect(std::uint16_t port, const std::string& target, const Headers& headers = {},
                          int receive_buffer_bytes = 0);

  /// The HTTP status the server answered the upgrade with (101 on success).
  int refused_status() const;

  bool SendText(std::string_view text);
  bool SendBinary(std::string_view data);

  struct ReadResult {
    bool ok = false;         // a message arrived
    std::string text;
    std::error_code ec;      // on failure: the error (after a close frame, WebSocket's "closed")
    bool timed_out = false;  // no message within the timeout
  };
  ReadResult Read(std::chrono::milliseconds timeout);
  ReadResult Read();

  /// Reads and discards messages until the connection ends (or timeout). Returns the messages
  /// read; close_code() then tells how it ended.
  std::size_t DrainUntilClosed(std::chrono::milliseconds timeout);

  /// The close code the server sent (0 if none arrived).
  int close_code() const;
  std::string close_reason() const;

  void Close(std::uint16_t code = 1000);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// An HttpServer on 127.0.0.1 with an ephemeral port (options.bind and options.port are overridden).
struct RunningServer {
  std::unique_ptr<HttpServer> server;
  std::uint16_t port = 0;
};

inline RunningServer StartServer(ServerOptions options, Router router, WsHandlers ws = {}) {
  options.bind = "127.0.0.1";
  options.port = 0;
  RunningServer running;
  running.server = std::make_unique<HttpServer>(std::move(options), std::move(router), std::move(ws));
  running.port = running.server->Start();
  return running;
}

}  // namespace notereach::server::net::testing
