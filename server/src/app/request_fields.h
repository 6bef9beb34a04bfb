#pragma once
// The lab server's request fields: a request's JSON body, its integer, number and boolean fields
// and query parameters, a demonstration's notes and an exploration's strategy, each checked with
// an HttpError (400/415) that names the field. The routes (lab_server.cc) read requests only
// through these.

#include <nlohmann/json.hpp>
#include <set>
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
/// 400 naming the first field of `j` not in `known`.
void OnlyFields(const nlohmann::json& j, const std::set<std::string>& known);
/// j[key] (fallback if absent): an integer (or an integral number) in [lo, hi], else 400.
long IntField(const nlohmann::json& j, const std::string& key, long fallback, long lo, long hi);
/// j[key] (fallback if absent): a finite number in [lo, hi], else 400.
double NumberField(const nlohmann::json& j, const std::string& key, double fallback, double lo, double hi);
/// j[key] (fallback if absent): true or false, else 400.
bool BoolField(const nlohmann::json& j, const std::string& key, bool fallback);
/// The query parameter `key` (fallback if absent or empty): an integer in [lo, hi], else 400.
long QueryInt(const net::Request& r, const std::string& key, long fallback, long lo, long hi);
/// The notes of a demonstration request ({"sequence"} or {"notes"}), else 400 naming the note.
std::vector<sim::Sound> DemonstrationNotes(const nlohmann::json& body);
/// "strategy" of an explore request ("prior" if absent), else 400.
engine::Strategy ParseStrategy(const nlohmann::json& j);

}  // namespace notereach::server::app
