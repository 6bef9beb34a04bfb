#include "net/listener.h"

#include <stdexcept>

#include "log/log.h"
#include "net/http_session.h"

namespace notereach::server::net {

Listener::Listener(asio::io_context& ioc, const tcp::endpoint& endpoint, std::shared_ptr<ServerState> state)
    : ioc_(ioc), state_(std::move(state)), acceptor_(asio::make_strand(ioc)), retry_timer_(acceptor_.get_executor()) {
  const auto check = [&](beast::error_code ec, const char* what) {
    if (ec) {
      throw std::runtime_error(std::string("cannot ") + what + " " + endpoint.address().to_string() + ":" +
                               std::to_string(endpoint.port()) + ": " + ec.message());
    }
  };
  beast::error_code ec;
  acceptor_.open(endpoint.protocol(), ec);
  check(ec, "open a socket for");
  acceptor_.set_option(asio::socket_base::reuse_address(true), ec);
  check(ec, "set SO_REUSEADDR on");
  acceptor_.bind(endpoint, ec);
  check(ec, "bind");
  acceptor_.listen(asio::socket_base::max_listen_connections, ec);
  check(ec, "listen on");
}

std::uint16_t Listener::port() const {
  beast::error_code ec;
  return acceptor_.local_endpoint(ec).port();
}

void Listener::Run() {
  asio::dispatch(acceptor_.get_executor(), beast::bind_front_handler(&Listener::DoAccept, shared_from_this()));
}

void Listener::Stop() {
  asio::post(acceptor_.get_executor(), [self = shared_from_this()] {
    beast::error_code ec;
    self->acceptor_.close(ec);
    self->retry_timer_.cancel();
  });
}

void Listener::DoAccept() {
  if (!acceptor_.is_open()) return;
  acceptor_.async_accept(asio::make_strand(ioc_), beast::bind_front_handler(&Listener::OnAccept, shared_from_this()));
}

void Listener::OnAccept(beast::error_code ec, tcp::socket socket) {
  if (ec == asio::error::operation_aborted || !acceptor_.is_open()) return;
  if (ec) {
    log::Write(log::Level::kWarn, "accept failed", {{"error", ec.message()}});
    retry_timer_.expires_after(kAcceptRetryDelay);
    retry_timer_.async_wait([self = shared_from_this()](beast::error_code wait_ec) {
      if (!wait_ec) self->DoAccept();
    });
    return;
  }
  ServerMetrics& metrics = state_->metrics;
  const Limits& limits = state_->options.limits;
  metrics.connections_total.fetch_add(1, std::memory_order_relaxed);
  const tcp::endpoint remote = socket.remote_endpoint(ec);
  if (ec) {  // already gone
    socket.close(ec);
    return DoAccept();
  }
  // Only this strand adds connections, so a count read here can only shrink before the add.
  std::string key = AddressKey(remote.address());
  if (metrics.connections_open.load(std::memory_order_relaxed) >= limits.max_connections || state_->stopping.load()) {
    metrics.connections_rejected.fetch_add(1, std::memory_order_relaxed);
    socket.close(ec);
  } else if (!state_->per_address.TryAdd(key, limits.max_connections_per_address)) {
    metrics.connections_rejected.fetch_add(1, std::memory_order_relaxed);
    metrics.connections_rejected_per_address.fetch_add(1, std::memory_order_relaxed);
    socket.close(ec);
  } else {
    metrics.connections_open.fetch_add(1, std::memory_order_relaxed);
    ConnectionSlot slot(&metrics.connections_open, &state_->per_address, std::move(key));
    std::make_shared<HttpSession>(std::move(socket), state_, std::move(slot))->Run();
  }
  DoAccept();
}

}  // namespace notereach::server::net
