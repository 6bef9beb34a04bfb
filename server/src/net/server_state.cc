#include "net/server_state.h"

#include <algorithm>

namespace notereach::server::net {
namespace {

std::vector<std::string> RouteLabels(const Router& router) {
  std::vector<std::string> labels;
  for (const auto& [method, pattern] : router.routes()) labels.push_back(method + " " + pattern);
  return labels;
}

}  // namespace

ServerState::ServerState(ServerOptions options_in, Router router_in, WsHandlers ws_in)
    : options(std::move(options_in)),
      router(std::move(router_in)),
      ws(std::move(ws_in)),
      statics(options.web_root),
      hosts(options.browser_guards, options.bind, options.allowed_hosts, options.public_url, options.allowed_origins),
      metrics(RouteLabels(router)),
      limiter(options.limits.rate_per_s, options.limits.rate_burst) {}

std::uint64_t ServerState::Register(std::weak_ptr<Session> session) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::uint64_t key = next_key_++;
  sessions_.emplace(key, std::move(session));
  return key;
}

void ServerState::Unregister(std::uint64_t key) {
  std::lock_guard<std::mutex> lock(mutex_);
  sessions_.erase(key);
}

std::vector<std::shared_ptr<Session>> ServerState::LiveSessions() {
  std::vector<std::shared_ptr<Session>> live;
  std::lock_guard<std::mutex> lock(mutex_);
  live.reserve(sessions_.size());
  for (const auto& [key, weak] : sessions_) {
    if (auto session = weak.lock()) live.push_back(std::move(session));
  }
  return live;
}

bool AddressCounts::TryAdd(const std::string& key, int cap) {
  std::lock_guard<std::mutex> lock(mutex_);
  int& count = counts_[key];
  if (count >= cap) return false;
  ++count;
  return true;
}

void AddressCounts::Remove(const std::string& key) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = counts_.find(key);
  if (it == counts_.end()) return;
  if (--it->second <= 0) counts_.erase(it);
}

std::string AddressKey(const asio::ip::address& address) {
  if (address.is_v4()) return address.to_string();
  const asio::ip::address_v6 v6 = address.to_v6();
  if (v6.is_v4_mapped()) return asio::ip::make_address_v4(asio::ip::v4_mapped, v6).to_string();
  asio::ip::address_v6::bytes_type bytes = v6.to_bytes();
  std::fill(bytes.begin() + 8, bytes.end(), 0);
  return asio::ip::address_v6(bytes).to_string() + "/64";
}

}  // namespace notereach::server::net
