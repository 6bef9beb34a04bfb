#pragma once

#include <memory>

#include "net/beast.h"
#include "net/server_state.h"

namespace notereach::server::net {

/// Accepts connections, each on its own strand, and starts an HttpSession for it (or closes it
/// at once when max_connections are open, or max_connections_per_address from its address).
class Listener : public std::enable_shared_from_this<Listener> {
 public:
  /// Binds and listens. Throws std::runtime_error naming the endpoint on failure.
  Listener(asio::io_context& ioc, const tcp::endpoint& endpoint, std::shared_ptr<ServerState> state);

  std::uint16_t port() const;
  void Run();
  /// Stops accepting (posted to the listener's strand).
  void Stop();

 private:
  void DoAccept();
  void OnAccept(beast::error_code ec, tcp::socket socket);

  /// Pause after a failed accept (e.g. out of file descriptors) instead of spinning.
  static constexpr std::chrono::milliseconds kAcceptRetryDelay{50};

  asio::io_context& ioc_;
  std::shared_ptr<ServerState> state_;
  tcp::acceptor acceptor_;
  asio::steady_timer retry_timer_;
};

}  // namespace notereach::server::net
