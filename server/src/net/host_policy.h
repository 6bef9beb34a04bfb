#pragma once

// Which Host headers the server answers and which browser Origins it trusts: the defence against
// DNS rebinding (a page on evil.example whose name now resolves to 127.0.0.1) and cross-site
// requests. docs/api.md, "Hosts, origins, content types and limits", is the contract.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace notereach::server::net {

/// host[:port] of a Host header or an origin, lower-cased; host is a name, an IPv4 address or a
/// bracketed IPv6 literal ("[::1]"); port is "" when absent.
struct Authority {
  std::string host;
  std::string port;
};

/// Parses "host[:port]" (RFC 9110 §7.2 / RFC 3986 §3.2.2, without user info or percent-encoding).
/// A trailing dot of a name is dropped ("localhost." is "localhost"). nullopt if malformed.
std::optional<Authority> ParseAuthority(std::string_view text);

/// "scheme://authority" of an http(s) URL ("https://lab.example.org/notereach/" →
/// "https://lab.example.org"), lower-cased; nullopt if it is not one.
std::optional<std::string> OriginOf(std::string_view url);

class HostPolicy {
 public:
  /// `check_hosts`: whether HostAllowed consults the allowlist (else every Host is allowed and
  /// OriginAllowed falls back to same-origin with the Host header). The allowlist: localhost,
  /// 127.0.0.1 and [::1] with any port, `bind` (unless a wildcard address), each of
  /// `allowed_hosts` ("name" any port, "name:port" that port only) and the host of `public_url`.
  /// `allowed_origins`, if not empty, are the only origins trusted besides public_url's.
  /// Throws std::invalid_argument naming a malformed allowed host, origin or public URL.
  HostPolicy(bool check_hosts, std::string_view bind, const std::vector<std::string>& allowed_hosts,
             std::string_view public_url, const std::vector<std::string>& allowed_origins);

  /// Whether a request with this (well-formed) Host header is answered.
  bool HostAllowed(const Authority& host) const;
  /// Whether a request with this Origin header (sent by browsers on cross-origin requests, on
  /// every POST and on WebSocket upgrades) may change things or upgrade; `host` is the request's
  /// Host header value. No Origin (not a browser) is allowed; "null" never is. Otherwise the
  /// origin must be trusted: one of allowed_origins, public_url's origin, or — when allowed_origins
  /// is empty — http(s) on the very host:port the request was sent to, that host being on the
  /// allowlist.
  bool OriginAllowed(std::string_view origin, std::string_view host) const;

 private:
  bool OnAllowlist(const Authority& a) const;

  bool check_hosts_;
  std::vector<std::string> any_port_;  // names allowed with any port (or none)
  std::vector<Authority> exact_;       // name:port pairs
  std::vector<std::string> origins_;   // trusted origins, normalized ("http://h:80" → "http://h")
  bool only_listed_origins_;
};

}  // namespace notereach::server::net
