#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "net/http_server.h"
#include "net/metrics.h"
#include "net/rate_limiter.h"
#include "net/static_files.h"

namespace notereach::server::net {

/// What HttpServer::Stop needs from every live connection.
class Session {
 public:
  virtual ~Session() = default;
  /// Begins a graceful end (posts to the connection's strand): HTTP closes once idle, WebSocket
  /// closes with 1001.
  virtual void Shutdown() = 0;
  /// Called after the I/O threads have been joined, for connections that did not end in time.
  virtual void Abandon() {}
};

/// Holds one open-connection count (metrics.connections_open) until destroyed; moves from the
/// HTTP session to the WebSocket session on upgrade.
class ConnectionSlot {
 public:
  ConnectionSlot() = default;
  explicit ConnectionSlot(std::atomic<std::int64_t>* open) : open_(open) {}
  ConnectionSlot(ConnectionSlot&& other) noexcept : open_(other.open_) { other.open_ = nullptr; }
  ConnectionSlot& operator=(ConnectionSlot&& other) noexcept {
    if (this != &other) {
      Release();
      open_ = other.open_;
      other.open_ = nullptr;
    }
    return *this;
  }
  ConnectionSlot(const ConnectionSlot&) = delete;
  ConnectionSlot& operator=(const ConnectionSlot&) = delete;
  ~ConnectionSlot() { Release(); }

 private:
  void Release() {
    if (open_ != nullptr) open_->fetch_sub(1, std::memory_order_relaxed);
    open_ = nullptr;
  }
  std::atomic<std::int64_t>* open_ = nullptr;
};

/// Shared by the listener and every session (each holds a shared_ptr).
struct ServerState {
  ServerState(ServerOptions options_in, Router router_in, WsHandlers ws_in);

  /// Registry of live sessions, for Stop. Keys come from NextKey().
  std::uint64_t Register(std::weak_ptr<Session> session);
  void Unregister(std::uint64_t key);
  std::vector<std::shared_ptr<Session>> LiveSessions();

  const ServerOptions options;
  const Router router;
  const WsHandlers ws;
  const StaticFiles statics;
  ServerMetrics metrics;
  RateLimiter limiter;
  std::atomic<bool> stopping{false};
  std::atomic<std::uint64_t> next_ws_id{1};

 private:
  std::mutex mutex_;
  std::uint64_t next_key_ = 1;
  std::unordered_map<std::uint64_t, std::weak_ptr<Session>> sessions_;
};

/// Whether a WebSocket upgrade from `origin` to `host` may proceed (see ServerOptions::allowed_origins).
bool OriginAllowed(std::string_view origin, std::string_view host, const std::vector<std::string>& allowed);

}  // namespace notereach::server::net
