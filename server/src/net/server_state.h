#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "net/beast.h"
#include "net/host_policy.h"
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

/// Open connections per client address, for Limits::max_connections_per_address. Thread-safe.
class AddressCounts {
 public:
  /// Counts one more connection from `key` unless it already has `cap`; false: refused.
  bool TryAdd(const std::string& key, int cap);
  void Remove(const std::string& key);

 private:
  std::mutex mutex_;
  std::unordered_map<std::string, int> counts_;
};

/// The key a connection from `address` is counted under: the IPv4 address, or the /64 of an IPv6
/// one (one host usually holds a whole /64); IPv4-mapped IPv6 counts as IPv4.
std::string AddressKey(const asio::ip::address& address);

/// Holds one open-connection count (metrics.connections_open, and its address's) until destroyed;
/// moves from the HTTP session to the WebSocket session on upgrade.
class ConnectionSlot {
 public:
  ConnectionSlot() = default;
  ConnectionSlot(std::atomic<std::int64_t>* open, AddressCounts* per_address, std::string key)
      : open_(open), per_address_(per_address), key_(std::move(key)) {}
  ConnectionSlot(ConnectionSlot&& other) noexcept
      : open_(other.open_), per_address_(other.per_address_), key_(std::move(other.key_)) {
    other.open_ = nullptr;
    other.per_address_ = nullptr;
  }
  ConnectionSlot& operator=(ConnectionSlot&& other) noexcept {
    if (this != &other) {
      Release();
      open_ = other.open_;
      per_address_ = other.per_address_;
      key_ = std::move(other.key_);
      other.open_ = nullptr;
      other.per_address_ = nullptr;
    }
    return *this;
  }
  ConnectionSlot(const ConnectionSlot&) = delete;
  ConnectionSlot& operator=(const ConnectionSlot&) = delete;
  ~ConnectionSlot() { Release(); }

 private:
  void Release() {
    if (open_ != nullptr) open_->fetch_sub(1, std::memory_order_relaxed);
    if (per_address_ != nullptr) per_address_->Remove(key_);
    open_ = nullptr;
    per_address_ = nullptr;
  }
  std::atomic<std::int64_t>* open_ = nullptr;
  AddressCounts* per_address_ = nullptr;
  std::string key_;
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
  const HostPolicy hosts;
  ServerMetrics metrics;
  AddressCounts per_address;
  RateLimiter limiter;
  std::atomic<bool> stopping{false};
  std::atomic<std::uint64_t> next_ws_id{1};

 private:
  std::mutex mutex_;
  std::uint64_t next_key_ = 1;
  std::unordered_map<std::uint64_t, std::weak_ptr<Session>> sessions_;
};

}  // namespace notereach::server::net
