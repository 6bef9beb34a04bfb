#include "net/router.h"

#include <exception>
#include <set>
#include <stdexcept>

#include "log/log.h"

namespace notereach::server::net {
namespace {

std::vector<std::string_view> SplitPath(std::string_view path) {
  // "/a/b" → {"a", "b"}; "/" → {""}; "/a/" → {"a", ""}.
  std::vector<std::string_view> segments;
  if (path.empty() || path.front() != '/') return segments;
  path.remove_prefix(1);
  while (true) {
    const std::size_t slash = path.find('/');
    segments.push_back(path.substr(0, slash));
    if (slash == std::string_view::npos) break;
    path.remove_prefix(slash + 1);
  }
  return segments;
}

bool IsParam(std::string_view segment) {
  return segment.size() >= 2 && segment.front() == '{' && segment.back() == '}';
}

}  // namespace

void Router::Add(std::string method, std::string pattern, Handler handler) {
  if (pattern.empty() || pattern.front() != '/') {
    throw std::invalid_argument("route pattern must start with '/': \"" + pattern + "\"");
  }
  if (method.empty()) throw std::invalid_argument("route method is empty for \"" + pattern + "\"");
  if (!handler) throw std::invalid_argument("route handler is empty for " + method + " " + pattern);
  Route route{std::move(method), std::move(pattern), {}, std::move(handler)};
  std::set<std::string_view> names;
  for (const std::string_view segment : SplitPath(route.pattern)) {
    if (IsParam(segment)) {
      const std::string_view name = segment.substr(1, segment.size() - 2);
      if (name.empty() || !names.insert(name).second) {
        throw std::invalid_argument("route pattern has an empty or repeated parameter: \"" + route.pattern + "\"");
      }
    } else if (segment.find_first_of("{}") != std::string_view::npos) {
      throw std::invalid_argument("route pattern has a malformed parameter: \"" + route.pattern + "\"");
    }
    route.segments.emplace_back(segment);
  }
  for (const Route& existing : routes_) {
    if (existing.method == route.method && existing.segments == route.segments) {
      throw std::invalid_argument("route added twice: " + route.method + " " + route.pattern);
    }
  }
  routes_.push_back(std::move(route));
}

bool Router::Match(const Route& route, const std::vector<std::string_view>& segments,
                   std::map<std::string, std::string>* params) {
  if (route.segments.size() != segments.size()) return false;
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const std::string& want = route.segments[i];
    if (IsParam(want)) {
      if (segments[i].empty()) return false;
    } else if (want != segments[i]) {
      return false;
    }
  }
  if (params != nullptr) {
    for (std::size_t i = 0; i < segments.size(); ++i) {
      const std::string& want = route.segments[i];
      if (IsParam(want)) (*params)[want.substr(1, want.size() - 2)] = std::string(segments[i]);
    }
  }
  return true;
}

Response Router::Handle(Request& request) const { return Handle(request, nullptr); }

Response Router::Handle(Request& request, int* route_index) const {
  if (route_index != nullptr) *route_index = -1;
  try {
    const std::vector<std::string_view> segments = SplitPath(request.path);
    const Route* found = nullptr;
    const Route* get_for_head = nullptr;
    std::set<std::string> allowed;
    for (const Route& route : routes_) {
      if (!Match(route, segments, nullptr)) continue;
      allowed.insert(route.method);
      if (route.method == request.method) {
        found = &route;
        break;
      }
      if (request.method == "HEAD" && route.method == "GET") get_for_head = &route;
    }
    if (found == nullptr) found = get_for_head;
    if (found == nullptr) {
      if (allowed.empty()) return Problem(404, "Not Found", "no resource at " + request.path);
      if (allowed.count("GET") != 0) allowed.insert("HEAD");
      std::string allow;
      for (const std::string& method : allowed) allow += (allow.empty() ? "" : ", ") + method;
      Response response = Problem(405, "Method Not Allowed", request.method + " is not allowed on " + request.path);
      response.headers.emplace_back("Allow", allow);
      return response;
    }
    if (route_index != nullptr) *route_index = static_cast<int>(found - routes_.data());
    request.params.clear();
    Match(*found, segments, &request.params);
    try {
      return found->handler(request);
    } catch (const HttpError& e) {
      return Problem(e.status, e.title, e.what());
    } catch (const std::exception& e) {
      log::Write(log::Level::kError, "handler failed", {{"route", found->method + " " + found->pattern}, {"error", e.what()}});
    } catch (...) {
      log::Write(log::Level::kError, "handler failed", {{"route", found->method + " " + found->pattern}});
    }
    return Problem(500, "Internal Server Error", "the server failed to handle the request");
  } catch (...) {
    // Allocation failure while building a problem: still never throw.
    Response response;
    response.status = 500;
    response.content_type = "application/problem+json";
    response.body = R"({"type":"about:blank","title":"Internal Server Error","status":500,"detail":""})";
    return response;
  }
}

bool Router::Routes(const Request& request) const {
  const std::vector<std::string_view> segments = SplitPath(request.path);
  for (const Route& route : routes_) {
    if ((route.method == request.method || (request.method == "HEAD" && route.method == "GET")) &&
        Match(route, segments, nullptr)) {
      return true;
    }
  }
  return false;
}

std::vector<std::pair<std::string, std::string>> Router::routes() const {
  std::vector<std::pair<std::string, std::string>> out;
  out.reserve(routes_.size());
  for (const Route& route : routes_) out.emplace_back(route.method, route.pattern);
  return out;
}

}  // namespace notereach::server::net
