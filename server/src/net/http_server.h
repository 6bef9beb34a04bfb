#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "net/http.h"
#include "net/router.h"
#include "net/websocket.h"

namespace notereach::server::net {

struct ServerOptions {
  std::string bind = "127.0.0.1";
  std::uint16_t port = 8080;        // 0: ephemeral
  int threads = 2;                  // I/O threads
  std::filesystem::path web_root;   // static files (empty: none)
  /// Guards against browsers turned against the server (docs/api.md, "Hosts, origins, content
  /// types and limits"): a Host not on the allowlist → 421 (DNS rebinding); a mutating request or
  /// WebSocket upgrade from an untrusted Origin → 403; a routed POST under /api without
  /// Content-Type application/json, even with an empty body, → 415 (a form cannot send one; PUT,
  /// PATCH and DELETE need it when they carry a body). Off here so that the bare transport serves
  /// any client; app::LabServerOptions, and so `notereach serve`, turns it on.
  bool browser_guards = false;
  /// Host names answered besides localhost, 127.0.0.1, [::1] (any port) and `bind` (unless a
  /// wildcard): "lab.example.org" (any port) or "lab.example.org:8443" (that port only).
  std::vector<std::string> allowed_hosts;
  /// The URL browsers use when a proxy is in front ("https://lab.example.org/"): its host is
  /// answered and its origin trusted. Empty: none.
  std::string public_url;
  /// Origins trusted for WebSocket upgrades and mutating requests besides public_url's; empty: the
  /// same origin only (http(s) on the host:port the request went to, that host being allowed). A
  /// request without Origin (non-browser client) is allowed.
  std::vector<std::string> allowed_origins;
  Limits limits;
  /// Stop() waits this long for connections to finish their closing handshakes, then cuts them.
  std::chrono::milliseconds stop_timeout{5'000};
};

/// The HTTP/1.1 + WebSocket server: "/api/..." → Router (handlers run on the I/O threads), WebSocket
/// upgrades → WsHandlers, anything else → static files under web_root. Every response carries
/// security headers; every limit in Limits is enforced here.
class HttpServer {
 public:
  /// Throws std::invalid_argument for a malformed allowed host, allowed origin or public URL.
  HttpServer(ServerOptions options, Router router, WsHandlers ws);
  ~HttpServer();                 // Stop()
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// bind + listen + start threads; returns the bound port; throws std::runtime_error on failure
  /// (bad address, port in use, web_root missing) and std::logic_error if already started.
  std::uint16_t Start();
  /// stop accepting, close WebSockets with 1001, finish, join threads; idempotent. Every opened WebSocket has had
  /// WsHandlers::close called when this returns.
  void Stop();
  /// requests by status class, by route pattern, latency p50/p99 (ms), open connections, websockets, queue depths,
  /// dropped clients. Cheap (atomics); callable from any thread, also from a handler.
  nlohmann::json Metrics() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace notereach::server::net
