#pragma once

// Transport-neutral HTTP types shared by the server's transport (net/) and the application (routes).
// Nothing here includes Boost.

#include <chrono>
#include <cstddef>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace notereach::server::net {

/// Every cap the transport enforces. Defaults suit a lab server on a trusted network with browsers
/// and scripts as clients; raising a cap trades memory (or slow-client tolerance) for leniency.
struct Limits {
  /// Largest request body; larger → 413 problem, then the connection is closed.
  std::size_t max_body_bytes = 64 * 1024;
  /// Largest request line + headers; larger → 431 problem, then the connection is closed.
  std::size_t max_header_bytes = 8 * 1024;
  /// Nesting depth for the application's JSON parsing (json_codec's ParseJson checks it).
  int max_json_depth = 64;
  /// Largest WebSocket message from a client; larger → close 1009.
  std::size_t max_ws_message_bytes = 64 * 1024;
  /// Per-client send queue, in messages and in bytes. Over either: close 1013; Send never blocks
  /// or grows memory past these.
  std::size_t max_ws_queue_messages = 512;
  std::size_t max_ws_queue_bytes = 8 << 20;
  /// A request must fully arrive within this, counted from its first byte (slow drip → closed).
  std::chrono::milliseconds read_timeout{10'000};
  /// Keep-alive idle time between requests; WebSocket idle time (server pings keep it alive).
  std::chrono::milliseconds idle_timeout{60'000};
  /// WebSocket upgrade (and closing handshake) time limit.
  std::chrono::milliseconds handshake_timeout{5'000};
  /// Per client address token bucket for mutating methods (POST/PUT/PATCH/DELETE) only;
  /// empty bucket → 429 with Retry-After.
  double rate_per_s = 50;
  double rate_burst = 100;
  /// Open TCP connections (HTTP and WebSocket); beyond: accepted and closed immediately.
  int max_connections = 1024;
  /// Open connections from one client address (an IPv4 address, an IPv6 /64); beyond: accepted and
  /// closed immediately. One address can so hold at most this share of max_connections and the
  /// others are still served; raise it for many browsers behind one NAT or a proxy on the same host.
  int max_connections_per_address = 128;
  /// A new connection must send the first byte of a request within this (then read_timeout
  /// applies): idle connections opened to exhaust the caps are freed quickly.
  std::chrono::milliseconds first_byte_timeout{2'000};
  /// Writing one HTTP response must finish within this (a client that does not read is dropped).
  std::chrono::milliseconds write_timeout{30'000};
  /// After a WebSocket close is requested (Close, queue overflow, shutdown), the closing handshake
  /// must finish within this, else the socket is closed. Short: a stuck client holds its queue.
  std::chrono::milliseconds ws_close_timeout{2'000};
  /// A WebSocket client whose oldest unsent message has waited this long (a follower that stopped
  /// reading) is closed with 1013, whatever its queue's size. Lower drops slow networks sooner.
  std::chrono::milliseconds ws_max_lag{3'000};
  /// The closing handshake limit for a client dropped for lagging (it has not been reading).
  std::chrono::milliseconds ws_lag_close_timeout{1'000};
  /// SO_SNDBUF of WebSocket connections (0: the system's, which grows to MiBs): bounds what the
  /// kernel absorbs for a client that does not read, so that ws_max_lag sees it stall within a
  /// second. 64 KiB carries a local stream at full rate; raise it for long fat networks.
  int ws_send_buffer_bytes = 64 * 1024;
  /// After an error reply that ends a connection, unread input is drained for at most this long so
  /// the client reliably sees the reply (a lingering close).
  std::chrono::milliseconds linger_timeout{1'000};
};

struct Request {
  std::string method;                         // "GET", "POST", ...
  std::string path;                           // percent-decoded path, no query; bad encoding → 400 before routing
  std::string target;                         // raw target
  std::map<std::string, std::string> query;   // decoded; duplicate keys → last wins
  std::map<std::string, std::string> params;  // {name} segments filled by Router
  std::string body;
  std::string authorization;                  // raw Authorization header value ("" if none)
  std::string content_type, origin, host;
  std::string remote_address;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  // extra headers
};

/// RFC 9457 application/problem+json {"type","title","status","detail"}.
Response Problem(int status, std::string_view title, std::string_view detail,
                 std::string_view type = "about:blank");

/// Thrown by handlers for a client error; the Router turns it into Problem(status, title, detail).
/// what() is the detail.
struct HttpError : std::runtime_error {
  HttpError(int status, std::string title, std::string detail);
  int status;
  std::string title;
};

/// The standard reason phrase of an HTTP status ("Not Found"), or "Unknown".
std::string_view StatusTitle(int status);

/// Percent-decodes `in` into `out`. '+' becomes a space only if `plus_is_space` (query strings).
/// Returns false on a malformed escape ("%", "%4", "%zz"); `out` is then unspecified.
bool PercentDecode(std::string_view in, std::string& out, bool plus_is_space = false);

/// Whether a Content-Type value is application/json: type and subtype compared case-insensitively
/// (RFC 9110 §8.3.1), parameters such as "; charset=utf-8" allowed.
bool IsJsonMediaType(std::string_view content_type);

/// The token of an `Authorization: Bearer TOKEN` value: the scheme is case-insensitive (RFC 9110
/// §11.1), one or more spaces follow it. "" for another scheme or no token.
std::string BearerToken(std::string_view authorization);

/// Splits a raw target into a decoded path and decoded query (duplicate keys: last wins).
/// Returns false on bad percent-encoding, an encoded '/' or '\\' in the path, a NUL or a
/// backslash anywhere in the path, or a path not starting with '/'.
bool ParseTarget(std::string_view target, std::string& path, std::map<std::string, std::string>& query);

}  // namespace notereach::server::net
