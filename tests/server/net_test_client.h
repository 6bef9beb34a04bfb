#pragma once

// A small synchronous client for tests of the HTTP/WebSocket server: every call takes a timeout
// and never hangs. HTTP request → (status, headers, body); raw TCP bytes; WebSocket
// connect/send/read; and StartServer (an HttpServer on an ephemeral port).
// Requires BOOST_BEAST_USE_STD_STRING_VIEW (server_tests defines it).

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <memory>

#include "net/http_server.h"

namespace notereach::server::net::testing {

namespace test_asio = boost::asio;
namespace test_beast = boost::beast;
namespace test_http = boost::beast::http;
namespace test_ws = boost::beast::websocket;
using test_tcp = boost::asio::ip::tcp;
using namespace std::chrono_literals;

inline constexpr std::chrono::milliseconds kClientTimeout{5'000};

/// Runs `ioc` until `done` or `timeout`; on timeout closes `socket` (or only cancels its
/// operations if `cancel_only`), completing the operation with an error, and runs the handlers
/// out. Returns false on timeout.
inline bool RunFor(test_asio::io_context& ioc, test_tcp::socket& socket, const bool& done,
                   std::chrono::milliseconds timeout, bool cancel_only = false) {
  ioc.restart();
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!done && std::chrono::steady_clock::now() < deadline) {
    ioc.run_one_until(deadline);
  }
  if (done) return true;
  test_beast::error_code ignored;
  if (cancel_only) {
    socket.cancel(ignored);
  } else {
    socket.close(ignored);
  }
  ioc.restart();
  ioc.run();
  return false;
}

inline std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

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
  explicit HttpClient(std::uint16_t port, std::chrono::milliseconds timeout = kClientTimeout)
      : port_(port), timeout_(timeout), socket_(ioc_) {}

  /// Sends one request and reads its response. If a reused keep-alive connection turns out to
  /// have been closed by the server (idle timeout) before any response, reconnects and retries once.
  HttpResult Request(const std::string& method, const std::string& target, const std::string& body = "",
                     const Headers& headers = {}) {
    const bool reused = socket_.is_open();
    HttpResult result = RequestOnce(method, target, body, headers);
    if (reused && result.status == 0) result = RequestOnce(method, target, body, headers);
    return result;
  }

 private:
  HttpResult RequestOnce(const std::string& method, const std::string& target, const std::string& body,
                         const Headers& headers) {
    HttpResult result;
    if (!socket_.is_open() && !Connect(result)) return result;
    test_http::request<test_http::string_body> req;
    req.method_string(method);
    req.target(target);
    req.version(11);
    req.set(test_http::field::host, "127.0.0.1:" + std::to_string(port_));
    req.set(test_http::field::user_agent, "notereach-test");
    for (const auto& [name, value] : headers) req.set(name, value);
    req.body() = body;
    if (!body.empty() || method == "POST" || method == "PUT" || method == "PATCH") req.prepare_payload();

    bool done = false;
    test_beast::error_code ec;
    test_http::async_write(socket_, req, [&](test_beast::error_code e, std::size_t) { ec = e, done = true; });
    if (!RunFor(ioc_, socket_, done, timeout_) || ec) {
      result.error = ec ? "write: " + ec.message() : "write: timeout";
      Reset();
      return result;
    }
    test_http::response_parser<test_http::string_body> parser;
    parser.body_limit(64u << 20);
    if (method == "HEAD") parser.skip(true);
    done = false;
    test_http::async_read(socket_, buffer_, parser, [&](test_beast::error_code e, std::size_t) { ec = e, done = true; });
    if (!RunFor(ioc_, socket_, done, timeout_) || ec) {
      result.error = ec ? "read: " + ec.message() : "read: timeout";
      Reset();
      return result;
    }
    auto& res = parser.get();
    result.status = static_cast<int>(res.result_int());
    for (const auto& field : res) {
      std::string& value = result.headers[Lower(field.name_string())];
      value += (value.empty() ? "" : ", ") + std::string(field.value());
    }
    result.body = std::move(res.body());
    result.keep_alive = res.keep_alive();
    if (!result.keep_alive) Reset();
    return result;
  }

  bool Connect(HttpResult& result) {
    bool done = false;
    test_beast::error_code ec;
    socket_.async_connect(test_tcp::endpoint(test_asio::ip::make_address("127.0.0.1"), port_),
                          [&](test_beast::error_code e) { ec = e, done = true; });
    if (!RunFor(ioc_, socket_, done, timeout_) || ec) {
      result.error = ec ? "connect: " + ec.message() : "connect: timeout";
      Reset();
      return false;
    }
    return true;
  }
  void Reset() {
    test_beast::error_code ignored;
    socket_.close(ignored);
    buffer_.clear();
  }

  std::uint16_t port_;
  std::chrono::milliseconds timeout_;
  test_asio::io_context ioc_;
  test_tcp::socket socket_;
  test_beast::flat_buffer buffer_;
};

/// One request on a fresh connection.
inline HttpResult HttpRequest(std::uint16_t port, const std::string& method, const std::string& target,
                              const std::string& body = "", const Headers& headers = {},
                              std::chrono::milliseconds timeout = kClientTimeout) {
  HttpClient client(port, timeout);
  return client.Request(method, target, body, headers);
}

/// A plain TCP connection for sending arbitrary bytes.
class RawConnection {
 public:
  explicit RawConnection(std::uint16_t port, std::chrono::milliseconds timeout = kClientTimeout)
      : timeout_(timeout), socket_(ioc_) {
    bool done = false;
    test_beast::error_code ec;
    socket_.async_connect(test_tcp::endpoint(test_asio::ip::make_address("127.0.0.1"), port),
                          [&](test_beast::error_code e) { ec = e, done = true; });
    connected_ = RunFor(ioc_, socket_, done, timeout_) && !ec;
  }

  bool connected() const { return connected_; }

  /// Writes all of `bytes`; false if the connection failed (closed or reset by the server).
  bool Send(std::string_view bytes) {
    if (!socket_.is_open()) return false;
    bool done = false;
    test_beast::error_code ec;
    test_asio::async_write(socket_, test_asio::buffer(bytes.data(), bytes.size()),
                           [&](test_beast::error_code e, std::size_t) { ec = e, done = true; });
    return RunFor(ioc_, socket_, done, timeout_) && !ec;
  }

  /// Reads until the server closes the connection or `timeout` passes (the connection stays
  /// usable); returns what arrived. *closed (if given) tells which.
  std::string ReadAll(std::chrono::milliseconds timeout, bool* closed = nullptr) {
    std::string received;
    bool eof = false;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (socket_.is_open() && !eof) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left <= 0ms) break;
      char chunk[4096];
      bool done = false;
      test_beast::error_code ec;
      std::size_t n = 0;
      socket_.async_read_some(test_asio::buffer(chunk), [&](test_beast::error_code e, std::size_t bytes) {
        ec = e, n = bytes, done = true;
      });
      const bool in_time = RunFor(ioc_, socket_, done, left, /*cancel_only=*/true);  // timeout: still connected
      received.append(chunk, n);
      if (ec && ec != test_asio::error::operation_aborted) eof = true;  // EOF or reset: the server closed
      if (!in_time) break;
    }
    if (closed != nullptr) *closed = eof;
    return received;
  }

  /// True if the server closes the connection within `timeout` (data received is discarded).
  bool WaitClosed(std::chrono::milliseconds timeout) {
    bool closed = false;
    ReadAll(timeout, &closed);
    return closed;
  }

 private:
  std::chrono::milliseconds timeout_;
  test_asio::io_context ioc_;
  test_tcp::socket socket_;
  bool connected_ = false;
};

/// Sends raw bytes on a fresh connection and returns everything the server sends back until it
/// closes or `timeout` passes.
inline std::string RawExchange(std::uint16_t port, std::string_view bytes,
                               std::chrono::milliseconds timeout = kClientTimeout) {
  RawConnection connection(port, timeout);
  if (!connection.connected()) return {};
  connection.Send(bytes);
  return connection.ReadAll(timeout);
}

/// The status code of the first response line in raw bytes ("HTTP/1.1 404 ..." → 404), or 0.
inline int RawStatus(std::string_view response) {
  if (response.size() < 12 || response.substr(0, 5) != "HTTP/") return 0;
  const std::size_t space = response.find(' ');
  if (space == std::string_view::npos || space + 4 > response.size()) return 0;
  return std::atoi(std::string(response.substr(space + 1, 3)).c_str());
}

/// A WebSocket client. Every operation has a timeout; after a failed or timed-out read the
/// connection is unusable (as with Beast streams in general).
class WsClient {
 public:
  explicit WsClient(std::chrono::milliseconds timeout = kClientTimeout) : timeout_(timeout), ws_(ioc_) {}

  /// Connects and performs the upgrade. receive_buffer_bytes > 0 shrinks SO_RCVBUF (a slow client).
  /// On failure returns the error; if the server answered with HTTP instead, refused_status() has it.
  test_beast::error_code Connect(std::uint16_t port, const std::string& target, const Headers& headers = {},
                                 int receive_buffer_bytes = 0) {
    test_beast::error_code ec;
    test_tcp::socket& socket = ws_.next_layer();
    socket.open(test_tcp::v4(), ec);
    if (ec) return ec;
    if (receive_buffer_bytes > 0) socket.set_option(test_asio::socket_base::receive_buffer_size(receive_buffer_bytes), ec);
    bool done = false;
    socket.async_connect(test_tcp::endpoint(test_asio::ip::make_address("127.0.0.1"), port),
                         [&](test_beast::error_code e) { ec = e, done = true; });
    if (!RunFor(ioc_, socket, done, timeout_)) return test_asio::error::timed_out;
    if (ec) return ec;
    ws_.set_option(test_ws::stream_base::decorator([headers](test_ws::request_type& req) {
      req.set(test_http::field::user_agent, "notereach-test");
      for (const auto& [name, value] : headers) req.set(name, value);
    }));
    ws_.read_message_max(64u << 20);
    done = false;
    ws_.async_handshake(handshake_response_, "127.0.0.1:" + std::to_string(port), target,
                        [&](test_beast::error_code e) { ec = e, done = true; });
    if (!RunFor(ioc_, socket, done, timeout_)) return test_asio::error::timed_out;
    return ec;
  }

  /// The HTTP status the server answered the upgrade with (101 on success).
  int refused_status() const { return static_cast<int>(handshake_response_.result_int()); }

  bool SendText(std::string_view text) { return Write(text, false); }
  bool SendBinary(std::string_view data) { return Write(data, true); }

  struct ReadResult {
    bool ok = false;          // a message arrived
    std::string text;
    test_beast::error_code ec;  // on failure: websocket::error::closed after a close frame, or timed_out
  };
  ReadResult Read(std::chrono::milliseconds timeout) {
    ReadResult result;
    test_beast::flat_buffer buffer;
    bool done = false;
    ws_.async_read(buffer, [&](test_beast::error_code e, std::size_t) { result.ec = e, done = true; });
    if (!RunFor(ioc_, ws_.next_layer(), done, timeout)) {
      result.ec = test_asio::error::timed_out;
      return result;
    }
    if (!result.ec) {
      result.ok = true;
      result.text = test_beast::buffers_to_string(buffer.data());
    }
    return result;
  }
  ReadResult Read() { return Read(timeout_); }

  /// Reads and discards messages until the connection ends (or timeout). Returns the messages
  /// read; close_code() then tells how it ended.
  std::size_t DrainUntilClosed(std::chrono::milliseconds timeout) {
    std::size_t count = 0;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (true) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left <= 0ms) break;
      ReadResult r = Read(left);
      if (!r.ok) break;
      ++count;
    }
    return count;
  }

  /// The close code the server sent (0 if none arrived).
  int close_code() const { return static_cast<int>(ws_.reason().code); }
  std::string close_reason() const { return std::string(ws_.reason().reason.c_str()); }

  void Close(std::uint16_t code = 1000) {
    if (!ws_.is_open()) return;
    bool done = false;
    ws_.async_close(test_ws::close_reason(code), [&](test_beast::error_code) { done = true; });
    RunFor(ioc_, ws_.next_layer(), done, timeout_);
  }

 private:
  bool Write(std::string_view data, bool binary) {
    ws_.binary(binary);
    bool done = false;
    test_beast::error_code ec;
    ws_.async_write(test_asio::buffer(data.data(), data.size()),
                    [&](test_beast::error_code e, std::size_t) { ec = e, done = true; });
    return RunFor(ioc_, ws_.next_layer(), done, timeout_) && !ec;
  }

  std::chrono::milliseconds timeout_;
  test_asio::io_context ioc_;
  test_ws::stream<test_tcp::socket> ws_;
  test_ws::response_type handshake_response_;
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
