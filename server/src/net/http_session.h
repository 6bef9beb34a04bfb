#pragma once

#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include "net/beast.h"
#include "net/server_state.h"

namespace notereach::server::net {

/// One HTTP/1.1 connection: reads requests one at a time (keep-alive), answers each, and hands the
/// stream to a WebSocketSession on an accepted upgrade.
class HttpSession : public Session, public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket&& socket, std::shared_ptr<ServerState> state, ConnectionSlot slot);
  ~HttpSession() override;

  void Run();
  void Shutdown() override;

 private:
  using Clock = std::chrono::steady_clock;

  void DoWaitForRequest();
  void OnWaitForRequest(beast::error_code ec, std::size_t bytes);
  void DoRead();
  void DoReadHeader();
  void OnReadHeader(beast::error_code ec, std::size_t bytes);
  void OnRead(beast::error_code ec, std::size_t bytes);
  void HandleRequest();
  void HandleUpgrade(Request request);
  /// The browser guards on a mutating /api request: a refusal (403 cross-site origin, 415 not
  /// JSON), or nullopt to serve it.
  std::optional<Response> GuardMutation(const Request& request);
  /// Sends `response`; `close`: the connection ends after it (lingering close).
  void DoWrite(Response response, bool head, bool close);
  void OnWrite(bool close, beast::error_code ec, std::size_t bytes);
  void DoLingeringClose();
  void OnDrain(beast::error_code ec, std::size_t bytes);
  void Fail(beast::error_code ec, const char* what);

  std::shared_ptr<ServerState> state_;
  ConnectionSlot slot_;
  asio::any_io_executor executor_;  // the connection's strand (stream_ may be moved away)
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  http::response<http::string_body> response_;
  std::string remote_address_;
  std::uint64_t registry_key_ = 0;
  // Strand-only state.
  bool first_request_ = true;
  bool reading_ = false;
  bool writing_ = false;
  bool stopping_ = false;
  bool handed_off_ = false;
  int status_ = 0;
  int route_index_ = -1;
  Clock::time_point request_started_{};
  // The access log: whether this request is logged (the level when it arrived) and what it was.
  bool log_request_ = false;
  std::string log_method_, log_target_;
  std::size_t drained_bytes_ = 0;
  std::size_t header_bytes_ = 0;  // consumed by the parser before the header was complete
};

}  // namespace notereach::server::net
