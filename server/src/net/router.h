#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "net/http.h"

namespace notereach::server::net {

using Handler = std::function<Response(Request&)>;

/// Maps (method, path pattern) to handlers. Built once before the server starts; Handle is then
/// const and safe to call from several threads at once.
class Router {
 public:
  /// pattern like "/api/v1/sessions/{id}/explore"; {name} matches one non-empty segment.
  /// Throws std::invalid_argument on a pattern not starting with '/', an empty or duplicated
  /// {name}, or a (method, pattern) already added.
  void Add(std::string method, std::string pattern, Handler handler);
  /// Routes; 404 problem if no pattern matches, 405 (with Allow) if only the method differs; HttpError → its problem;
  /// any other exception → 500 problem (logged, detail generic). Never throws.
  /// HEAD is served by a GET route when no HEAD route matches (the server drops the body).
  Response Handle(Request& request) const;
  /// As Handle; also sets *route_index to the index (in routes()) of the route that handled the
  /// request, or -1 if none did (404/405).
  Response Handle(Request& request, int* route_index) const;
  /// Whether Handle would run a handler for this method and path (not 404 or 405).
  bool Routes(const Request& request) const;
  /// (method, pattern) of every route, for the OpenAPI consistency test.
  std::vector<std::pair<std::string, std::string>> routes() const;

 private:
  struct Route {
    std::string method;
    std::string pattern;
    std::vector<std::string> segments;  // "{name}" or a literal
    Handler handler;
  };
  static bool Match(const Route& route, const std::vector<std::string_view>& segments,
                    std::map<std::string, std::string>* params);

  std::vector<Route> routes_;
};

}  // namespace notereach::server::net
