// The test client's Beast code (see net_test_client.h), instantiated once for all server tests.

#include "net_test_client.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

namespace notereach::server::net::testing {
namespace {

namespace test_asio = boost::asio;
namespace test_beast = boost::beast;
namespace test_http = boost::beast::http;
namespace test_ws = boost::beast::websocket;
using test_tcp = boost::asio::ip::tcp;

/// Runs `ioc` until `done` or `timeout`; on timeout closes `socket` (or only cancels its
/// operations if `cancel_only`), completing the operation with an error, and runs the handlers
/// out. Returns false on timeout.
bool RunFor(test_asio::io_context& ioc, test_tcp::socket& socket, const bool& done, std::chrono::milliseconds timeout,
            bool cancel_only = false) {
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

}  // namespace

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

// ---------------------------------------------------------------------------------------------
// HttpClient

struct HttpClient::Impl {
  Impl(std::uint16_t port, std::chrono::milliseconds timeout, std::string source = {})
      : port_(port), timeout_(timeout), source_(std::move(source)), socket_(ioc_) {}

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
    if (!source_.empty()) {
      const test_asio::ip::address source = test_asio::ip::make_address(source_, ec);
      if (!ec) socket_.open(test_tcp::v4(), ec);
      if (!ec) socket_.bind(test_tcp::endpoint(source, 0), ec);
      if (ec) {
        result.error = "bind " + source_ + ": " + ec.message();
        Reset();
        return false;
      }
    }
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
  std::string source_;  // "" : any
  test_asio::io_context ioc_;
  test_tcp::socket socket_;
  test_beast::flat_buffer buffer_;
};

HttpClient::HttpClient(std::uint16_t port, std::chrono::milliseconds timeout)
    : impl_(std::make_unique<Impl>(port, timeout)) {}
HttpClient::HttpClient(std::uint16_t port, std::string source_address, std::chrono::milliseconds timeout)
    : impl_(std::make_unique<Impl>(port, timeout, std::move(source_address))) {}
HttpClient::~HttpClient() = default;

HttpResult HttpClient::Request(const std::string& method, const std::string& target, const std::string& body,
                               const Headers& headers) {
  const bool reused = impl_->socket_.is_open();
  HttpResult result = impl_->RequestOnce(method, target, body, headers);
  if (reused && result.status == 0 && result.error.find("timeout") == std::string::npos) {
    result = impl_->RequestOnce(method, target, body, headers);
  }
  return result;
}

HttpResult HttpRequest(std::uint16_t port, const std::string& method, const std::string& target,
                       const std::string& body, const Headers& headers, std::chrono::milliseconds timeout) {
  HttpClient client(port, timeout);
  return client.Request(method, target, body, headers);
}

// ---------------------------------------------------------------------------------------------
// RawConnection

struct RawConnection::Impl {
  Impl(std::uint16_t port, std::chrono::milliseconds timeout) : timeout_(timeout), socket_(ioc_) {
    bool done = false;
    test_beast::error_code ec;
    socket_.async_connect(test_tcp::endpoint(test_asio::ip::make_address("127.0.0.1"), port),
                          [&](test_beast::error_code e) { ec = e, done = true; });
    connected_ = RunFor(ioc_, socket_, done, timeout_) && !ec;
  }

  std::chrono::milliseconds timeout_;
  test_asio::io_context ioc_;
  test_tcp::socket socket_;
  bool connected_ = false;
};

RawConnection::RawConnection(std::uint16_t port, std::chrono::milliseconds timeout)
    : impl_(std::make_unique<Impl>(port, timeout)) {}
RawConnection::~RawConnection() = default;

bool RawConnection::connected() const { return impl_->connected_; }

bool RawConnection::Send(std::string_view bytes) {
  if (!impl_->socket_.is_open()) return false;
  bool done = false;
  test_beast::error_code ec;
  test_asio::async_write(impl_->socket_, test_asio::buffer(bytes.data(), bytes.size()),
                         [&](test_beast::error_code e, std::size_t) { ec = e, done = true; });
  return RunFor(impl_->ioc_, impl_->socket_, done, impl_->timeout_) && !ec;
}

std::string RawConnection::ReadAll(std::chrono::milliseconds timeout, bool* closed) {
  std::string received;
  bool eof = false;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (impl_->socket_.is_open() && !eof) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left <= 0ms) break;
    char chunk[4096];
    bool done = false;
    test_beast::error_code ec;
    std::size_t n = 0;
    impl_->socket_.async_read_some(test_asio::buffer(chunk), [&](test_beast::error_code e, std::size_t bytes) {
      ec = e, n = bytes, done = true;
    });
    const bool in_time = RunFor(impl_->ioc_, impl_->socket_, done, left, /*cancel_only=*/true);  // timeout: still connected
    received.append(chunk, n);
    if (ec && ec != test_asio::error::operation_aborted) eof = true;  // EOF or reset: the server closed
    if (!in_time) break;
  }
  if (closed != nullptr) *closed = eof;
  return received;
}

bool RawConnection::WaitClosed(std::chrono::milliseconds timeout) {
  bool closed = false;
  ReadAll(timeout, &closed);
  return closed;
}

std::string RawExchange(std::uint16_t port, std::string_view bytes, std::chrono::milliseconds timeout) {
  RawConnection connection(port, timeout);
  if (!connection.connected()) return {};
  connection.Send(bytes);
  return connection.ReadAll(timeout);
}

int RawStatus(std::string_view response) {
  if (response.size() < 12 || response.substr(0, 5) != "HTTP/") return 0;
  const std::size_t space = response.find(' ');
  if (space == std::string_view::npos || space + 4 > response.size()) return 0;
  return std::atoi(std::string(response.substr(space + 1, 3)).c_str());
}

// ---------------------------------------------------------------------------------------------
// WsClient

struct WsClient::Impl {
  explicit Impl(std::chrono::milliseconds timeout) : timeout_(timeout), ws_(ioc_) {}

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

WsClient::WsClient(std::chrono::milliseconds timeout) : impl_(std::make_unique<Impl>(timeout)) {}
WsClient::~WsClient() = default;

std::error_code WsClient::Connect(std::uint16_t port, const std::string& target, const Headers& headers,
                                  int receive_buffer_bytes) {
  test_beast::error_code ec;
  test_tcp::socket& socket = impl_->ws_.next_layer();
  socket.open(test_tcp::v4(), ec);
  if (ec) return ec;
  if (receive_buffer_bytes > 0) socket.set_option(test_asio::socket_base::receive_buffer_size(receive_buffer_bytes), ec);
  bool done = false;
  socket.async_connect(test_tcp::endpoint(test_asio::ip::make_address("127.0.0.1"), port),
                       [&](test_beast::error_code e) { ec = e, done = true; });
  if (!RunFor(impl_->ioc_, socket, done, impl_->timeout_)) return std::make_error_code(std::errc::timed_out);
  if (ec) return ec;
  impl_->ws_.set_option(test_ws::stream_base::decorator([headers](test_ws::request_type& req) {
    req.set(test_http::field::user_agent, "notereach-test");
    for (const auto& [name, value] : headers) req.set(name, value);
  }));
  impl_->ws_.read_message_max(64u << 20);
  done = false;
  impl_->ws_.async_handshake(impl_->handshake_response_, "127.0.0.1:" + std::to_string(port), target,
                             [&](test_beast::error_code e) { ec = e, done = true; });
  if (!RunFor(impl_->ioc_, socket, done, impl_->timeout_)) return std::make_error_code(std::errc::timed_out);
  return ec;
}

int WsClient::refused_status() const { return static_cast<int>(impl_->handshake_response_.result_int()); }

bool WsClient::SendText(std::string_view text) { return impl_->Write(text, false); }
bool WsClient::SendBinary(std::string_view data) { return impl_->Write(data, true); }

WsClient::ReadResult WsClient::Read(std::chrono::milliseconds timeout) {
  ReadResult result;
  test_beast::flat_buffer buffer;
  bool done = false;
  test_beast::error_code ec;
  impl_->ws_.async_read(buffer, [&](test_beast::error_code e, std::size_t) { ec = e, done = true; });
  if (!RunFor(impl_->ioc_, impl_->ws_.next_layer(), done, timeout)) {
    result.ec = std::make_error_code(std::errc::timed_out);
    result.timed_out = true;
    return result;
  }
  result.ec = ec;
  if (!ec) {
    result.ok = true;
    result.text = test_beast::buffers_to_string(buffer.data());
  }
  return result;
}

WsClient::ReadResult WsClient::Read() { return Read(impl_->timeout_); }

std::size_t WsClient::DrainUntilClosed(std::chrono::milliseconds timeout) {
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

int WsClient::close_code() const { return static_cast<int>(impl_->ws_.reason().code); }
std::string WsClient::close_reason() const { return std::string(impl_->ws_.reason().reason.c_str()); }

void WsClient::Close(std::uint16_t code) {
  if (!impl_->ws_.is_open()) return;
  bool done = false;
  impl_->ws_.async_close(test_ws::close_reason(code), [&](test_beast::error_code) { done = true; });
  RunFor(impl_->ioc_, impl_->ws_.next_layer(), done, impl_->timeout_);
}

}  // namespace notereach::server::net::testing
