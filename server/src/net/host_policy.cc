#include "net/host_policy.h"

#include <algorithm>
#include <cctype>
#include <stdexcept>

namespace notereach::server::net {
namespace {

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

bool NameChar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '-' || c == '.' || c == '_' || c == '~';
}

bool Ipv6Char(char c) { return std::isxdigit(static_cast<unsigned char>(c)) != 0 || c == ':' || c == '.'; }

/// The port an origin's scheme implies when none is given.
std::string_view DefaultPort(std::string_view scheme) { return scheme == "https" ? "443" : "80"; }

struct ParsedOrigin {
  std::string scheme;
  Authority authority;
};

std::optional<ParsedOrigin> ParseOrigin(std::string_view text, bool allow_path) {
  std::string s = Lower(text);
  const std::size_t sep = s.find("://");
  if (sep == std::string::npos) return std::nullopt;
  ParsedOrigin out;
  out.scheme = s.substr(0, sep);
  if (out.scheme != "http" && out.scheme != "https") return std::nullopt;
  std::string rest = s.substr(sep + 3);
  const std::size_t slash = rest.find('/');
  if (slash != std::string::npos) {
    if (!allow_path && rest.find_first_not_of('/', slash) != std::string::npos) return std::nullopt;
    rest.resize(slash);
  }
  auto authority = ParseAuthority(rest);
  if (!authority || authority->host.empty()) return std::nullopt;
  out.authority = std::move(*authority);
  return out;
}

/// "scheme://host:port" with the default port filled in: the form origins are compared in.
std::string Normalized(const ParsedOrigin& o) {
  return o.scheme + "://" + o.authority.host + ":" +
         (o.authority.port.empty() ? std::string(DefaultPort(o.scheme)) : o.authority.port);
}

bool IsWildcard(std::string_view bind) { return bind.empty() || bind == "0.0.0.0" || bind == "::" || bind == "[::]"; }

}  // namespace

std::optional<Authority> ParseAuthority(std::string_view text) {
  if (text.empty()) return std::nullopt;
  Authority out;
  std::string_view port;
  if (text.front() == '[') {
    const std::size_t close = text.find(']');
    if (close == std::string_view::npos || close < 3) return std::nullopt;
    const std::string_view inside = text.substr(1, close - 1);
    if (!std::all_of(inside.begin(), inside.end(), Ipv6Char) || inside.find(':') == std::string_view::npos) {
      return std::nullopt;
    }
    out.host = Lower(text.substr(0, close + 1));
    const std::string_view rest = text.substr(close + 1);
    if (!rest.empty()) {
      if (rest.front() != ':') return std::nullopt;
      port = rest.substr(1);
    }
  } else {
    const std::size_t colon = text.find(':');
    const std::string_view name = text.substr(0, colon);
    if (name.empty() || !std::all_of(name.begin(), name.end(), NameChar)) return std::nullopt;
    out.host = Lower(name);
    if (colon != std::string_view::npos) port = text.substr(colon + 1);
    if (out.host.size() > 1 && out.host.back() == '.') out.host.pop_back();
    if (out.host == "." ) return std::nullopt;
  }
  // RFC 3986 allows an empty port after ':'; treat it as none.
  if (port.size() > 5 || !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return std::nullopt;
  }
  out.port = std::string(port);
  if (!out.port.empty() && std::stoi(out.port) > 65535) return std::nullopt;
  return out;
}

std::optional<std::string> OriginOf(std::string_view url) {
  const auto parsed = ParseOrigin(url, /*allow_path=*/true);
  if (!parsed) return std::nullopt;
  return parsed->scheme + "://" + parsed->authority.host + (parsed->authority.port.empty() ? "" : ":" + parsed->authority.port);
}

HostPolicy::HostPolicy(bool check_hosts, std::string_view bind, const std::vector<std::string>& allowed_hosts,
                       std::string_view public_url, const std::vector<std::string>& allowed_origins)
    : check_hosts_(check_hosts), any_port_{"localhost", "127.0.0.1", "[::1]"}, only_listed_origins_(!allowed_origins.empty()) {
  if (!IsWildcard(bind)) {
    const std::string b(bind);
    any_port_.push_back(Lower(b.find(':') != std::string::npos && b.front() != '[' ? "[" + b + "]" : b));
  }
  for (const std::string& entry : allowed_hosts) {
    const auto a = ParseAuthority(entry);
    if (!a) throw std::invalid_argument("allowed host \"" + entry + "\" is not host or host:port");
    if (a->port.empty()) {
      any_port_.push_back(a->host);
    } else {
      exact_.push_back(*a);
    }
  }
  if (!public_url.empty()) {
    const auto o = ParseOrigin(public_url, /*allow_path=*/true);
    if (!o) throw std::invalid_argument("public URL \"" + std::string(public_url) + "\" is not an http(s) URL");
    any_port_.push_back(o->authority.host);
    origins_.push_back(Normalized(*o));
  }
  for (const std::string& entry : allowed_origins) {
    const auto o = ParseOrigin(entry, /*allow_path=*/false);
    if (!o) throw std::invalid_argument("allowed origin \"" + entry + "\" is not scheme://host[:port]");
    origins_.push_back(Normalized(*o));
  }
}

bool HostPolicy::OnAllowlist(const Authority& a) const {
  if (std::find(any_port_.begin(), any_port_.end(), a.host) != any_port_.end()) return true;
  return std::any_of(exact_.begin(), exact_.end(), [&](const Authority& e) { return e.host == a.host && e.port == a.port; });
}

bool HostPolicy::HostAllowed(const Authority& host) const { return !check_hosts_ || OnAllowlist(host); }

bool HostPolicy::OriginAllowed(std::string_view origin, std::string_view host) const {
  if (origin.empty()) return true;  // not a browser
  const auto o = ParseOrigin(origin, /*allow_path=*/false);
  if (!o) return false;  // includes "null" (sandboxed frames, file: pages)
  const std::string normalized = Normalized(*o);
  if (std::find(origins_.begin(), origins_.end(), normalized) != origins_.end()) return true;
  if (only_listed_origins_) return false;
  // Same origin: the page was served by the host:port this request went to.
  const auto h = ParseAuthority(host);
  if (!h || (check_hosts_ && !OnAllowlist(*h))) return false;
  const std::string_view default_port = DefaultPort(o->scheme);
  const std::string_view host_port = h->port.empty() ? default_port : std::string_view(h->port);
  const std::string_view origin_port = o->authority.port.empty() ? default_port : std::string_view(o->authority.port);
  return h->host == o->authority.host && host_port == origin_port;
}

}  // namespace notereach::server::net
