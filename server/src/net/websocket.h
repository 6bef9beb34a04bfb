#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "net/http.h"

namespace notereach::server::net {

/// One open WebSocket, as the application sees it. Handed out by WsHandlers::open; the
/// application must drop its references when WsHandlers::close reports the id (close always
/// comes, at the latest before HttpServer::Stop returns). Calls after that return false / do
/// nothing.
class WsConnection {
 public:
  virtual ~WsConnection() = default;
  virtual std::uint64_t id() const = 0;
  /// Queues one text frame; never blocks; thread-safe (callable from any thread). If the queue is over its limits
  /// the connection is closed with 1013 and this returns false. Also false once the connection is closing.
  virtual bool Send(std::shared_ptr<const std::string> text) = 0;
  /// Starts the closing handshake (reason truncated to 123 bytes); thread-safe; later calls are ignored.
  virtual void Close(std::uint16_t code, std::string reason) = 0;  // thread-safe
};

/// All run on an I/O thread; keep them short (post long work elsewhere).
struct WsHandlers {
  /// Called for a WebSocket upgrade request (after the Origin check): a Response refuses it (sent as HTTP), nullopt accepts.
  /// Unset: every upgrade is refused with 404.
  std::function<std::optional<Response>(const Request&)> accept;
  std::function<void(const std::shared_ptr<WsConnection>&, const Request& upgrade)> open;
  std::function<void(const std::shared_ptr<WsConnection>&, std::string_view text)> message;  // text frames only; binary → close 1003
  std::function<void(std::uint64_t id)> close;   // exactly once per opened connection
};

}  // namespace notereach::server::net
