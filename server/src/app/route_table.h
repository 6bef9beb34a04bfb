#pragma once
// What the lab server's routes share: the table they are added to, which answers what any route
// may throw in one place, and the shapes of their answers.

#include <optional>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "app/teaching_session.h"
#include "net/http.h"
#include "net/router.h"

namespace notereach::server::app {

/// The routes of one net::Router. Every route answers the same way for:
///   a storage failure (store::StoreError, but a constraint) → 507 when the disk is full, else
///   503, each with a Retry-After;
///   a bad field of the request (FieldError) → 400 "Bad field", an unknown one "Unknown field".
class RouteTable {
 public:
  explicit RouteTable(net::Router& router) : router_(router) {}
  void Add(std::string method, std::string pattern, net::Handler handler);

 private:
  net::Router& router_;
};

net::Response JsonResponse(int status, const nlohmann::json& body);

/// The answer while a result computed on a pool is not current: nullopt when an older one can be
/// served; else 503 if the pool refused the work, 202 if it is being computed (Retry-After both).
std::optional<net::Response> NotReady(bool refused, bool have_last, int retry_after_s, const std::string& what);

/// Runs a session call, its errors as problems: Conflict → 409, std::invalid_argument → 400,
/// std::length_error (too many jobs) → 429.
template <typename F>
auto Guard(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const net::HttpError&) {
    throw;
  } catch (const Conflict& e) {
    throw net::HttpError(409, "Conflict", e.what());
  } catch (const std::invalid_argument& e) {
    throw net::HttpError(400, "Bad request", e.what());
  } catch (const std::length_error& e) {
    throw net::HttpError(429, "Too many jobs", e.what());
  }
}

}  // namespace notereach::server::app
