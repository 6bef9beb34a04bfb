#pragma once
// The lab server's requests: a request's JSON body, its query parameters, a demonstration's notes
// and an exploration's strategy, each checked with an HttpError (400/415) that names the field.
// A body's other fields are read with codec/json_fields.h, whose FieldError the routes turn into
// 400 (route_table.h). The routes read requests only through these.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "net/http.h"
#include "notereach/engine/active_learning.h"
#include "notereach/sim/keyboard.h"

namespace notereach::server::app {

/// A request body as a JSON object (an empty body is {}). 415 for another content type (also with
/// an empty body: a form's empty post is not {}), 400 for bad JSON (invalid UTF-8, deeper than
/// max_depth, trailing garbage) or a non-object. The transport refuses a POST without the type
/// before this.
nlohmann::json BodyObject(const net::Request& r, int max_depth);
/// The query parameter `key` (fallback if absent or empty): an integer in [lo, hi], else 400
/// "Bad query".
long QueryInt(const net::Request& r, const std::string& key, long fallback, long lo, long hi);
/// The notes of a demonstration request ({"sequence"} or {"notes"}), else 400 naming the note.
std::vector<sim::Sound> DemonstrationNotes(const nlohmann::json& body);
/// "strategy" of an explore request ("prior" if absent), else FieldError.
engine::Strategy ParseStrategy(const nlohmann::json& j);

}  // namespace notereach::server::app
