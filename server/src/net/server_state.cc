#include "net/server_state.h"

#include <algorithm>
#include <cctype>

namespace notereach::server::net {
namespace {

std::vector<std::string> RouteLabels(const Router& router) {
  std::vector<std::string> labels;
  for (const auto& [method, pattern] : router.routes()) labels.push_back(method + " " + pattern);
  return labels;
}

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

/// "host" → "host:port" with the scheme's default port; "[::1]:8080" stays as it is.
std::string WithPort(std::string authority, std::string_view scheme) {
  const std::size_t bracket = authority.rfind(']');
  const std::size_t colon = authority.rfind(':');
  const bool has_port = colon != std::string::npos && (bracket == std::string::npos || colon > bracket);
  if (!has_port) authority += (scheme == "https" || scheme == "wss") ? ":443" : ":80";
  return authority;
}

}  // namespace

ServerState::ServerState(ServerOptions options_in, Router router_in, WsHandlers ws_in)
    : options(std::move(options_in)),
      router(std::move(router_in)),
      ws(std::move(ws_in)),
      statics(options.web_root),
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

bool OriginAllowed(std::string_view origin, std::string_view host, const std::vector<std::string>& allowed) {
  if (origin.empty()) return true;  // not a browser
  std::string o = Lower(origin);
  while (!o.empty() && o.back() == '/') o.pop_back();
  if (!allowed.empty()) {
    return std::any_of(allowed.begin(), allowed.end(), [&](const std::string& a) {
      std::string x = Lower(a);
      while (!x.empty() && x.back() == '/') x.pop_back();
      return x == o;
    });
  }
  const std::size_t sep = o.find("://");
  if (sep == std::string::npos || host.empty()) return false;  // includes Origin: null
  const std::string scheme = o.substr(0, sep);
  const std::string authority = o.substr(sep + 3);
  if (authority.empty() || authority.find('/') != std::string::npos) return false;
  return WithPort(authority, scheme) == WithPort(Lower(host), scheme);
}

}  // namespace notereach::server::net
