#include "app/route_table.h"

#include <utility>

#include "codec/json_fields.h"
#include "store/store_error.h"

namespace notereach::server::app {
namespace {

using json = nlohmann::json;
using net::Response;

// Retry-After (s) of storage problems: a full disk needs an operator; I/O errors and a busy
// database may pass sooner.
constexpr int kRetryAfterFullS = 30;
constexpr int kRetryAfterStorageS = 5;
constexpr int kRetryAfterBusyS = 1;

// A storage failure as one problem: 507 when the disk (or the database's size cap) is full, 503
// for the others (I/O error, read-only, busy past the timeout), each with a Retry-After.
Response StorageProblem(int sqlite_code, const std::string& what) {
  const int primary = sqlite_code & 0xff;
  const bool full = primary == store::kSqliteFull;
  const bool busy = primary == store::kSqliteBusy || primary == store::kSqliteLocked;
  Response r = net::Problem(full ? 507 : 503, full ? "Insufficient Storage" : "Storage Unavailable",
                            std::string(full ? "the database cannot grow (disk full): "
                                             : "the database cannot be written now: ") +
                                what.substr(0, 200) + "; nothing acknowledged was lost, try again later");
  r.headers.emplace_back("Retry-After", std::to_string(full ? kRetryAfterFullS : busy ? kRetryAfterBusyS : kRetryAfterStorageS));
  return r;
}

}  // namespace

void RouteTable::Add(std::string method, std::string pattern, net::Handler handler) {
  router_.Add(std::move(method), std::move(pattern), [handler = std::move(handler)](net::Request& r) -> Response {
    try {
      return handler(r);
    } catch (const store::StoreError& e) {
      if (e.is_constraint()) throw;
      return StorageProblem(e.code(), e.what());
    } catch (const UnknownFieldError& e) {
      throw net::HttpError(400, "Unknown field", e.what());
    } catch (const FieldError& e) {
      throw net::HttpError(400, "Bad field", e.what());
    }
  });
}

Response JsonResponse(int status, const json& body) {
  Response r;
  r.status = status;
  r.content_type = "application/json";
  r.body = body.dump(-1, ' ', false, json::error_handler_t::replace);
  return r;
}

std::optional<Response> NotReady(bool refused, bool have_last, int retry_after_s, const std::string& what) {
  if (have_last) return std::nullopt;
  Response resp = refused ? net::Problem(503, "Busy", "too many " + what + " are being computed; try again")
                          : JsonResponse(202, {{"status", "computing"}, {"current", false}});
  resp.headers.emplace_back("Retry-After", std::to_string(retry_after_s));
  return resp;
}

}  // namespace notereach::server::app
