#include "app/request_fields.h"

#include <cmath>
#include <stdexcept>

#include "codec/json_fields.h"
#include "notereach/server/json_codec.h"

namespace notereach::server::app {

using json = nlohmann::json;
using net::HttpError;
using net::Request;

json BodyObject(const Request& r, int max_depth) {
  if (!(r.body.empty() && r.content_type.empty()) && !net::IsJsonMediaType(r.content_type)) {
    throw HttpError(415, "Unsupported Media Type", "send the body as application/json");
  }
  if (r.body.empty()) return json::object();
  json j;
  try {
    j = ParseJson(r.body, max_depth);
  } catch (const std::exception& e) {
    throw HttpError(400, "Bad JSON", e.what());
  }
  if (!j.is_object()) throw HttpError(400, "Bad JSON", "the body must be a JSON object");
  return j;
}

long QueryInt(const Request& r, const std::string& key, long fallback, long lo, long hi) {
  const auto it = r.query.find(key);
  if (it == r.query.end() || it->second.empty()) return fallback;
  try {
    return static_cast<long>(IntegerText(key, it->second, lo, hi));
  } catch (const FieldError& e) {
    throw HttpError(400, "Bad query", e.what());
  }
}

std::vector<sim::Sound> DemonstrationNotes(const json& body) {
  try {
    JsonFields(body).OnlyKnown({"sequence", "notes"});
  } catch (const UnknownFieldError& e) {
    throw HttpError(400, "Unknown field", e.what());
  }
  if (body.contains("sequence") == body.contains("notes")) {
    throw HttpError(400, "Bad demonstration", "give either \"sequence\" or \"notes\"");
  }
  try {
    if (body.contains("sequence")) {
      if (!body["sequence"].is_string() || body["sequence"].get_ref<const std::string&>().size() > 4096) {
        throw HttpError(400, "Bad demonstration", "sequence must be a string like \"C:0.5 F:0.5 D:0.5 E:1\"");
      }
      return sim::ParseSequence(body["sequence"].get<std::string>());
    }
    const json& notes = body["notes"];
    if (!notes.is_array() || notes.empty() || notes.size() > 256) {
      throw HttpError(400, "Bad demonstration", "notes must be a non-empty array of {\"note\",\"duration\"}");
    }
    std::vector<sim::Sound> out;
    for (std::size_t i = 0; i < notes.size(); ++i) {
      const json& n = notes[i];
      const std::string where = "notes[" + std::to_string(i) + "]";
      if (!n.is_object() || !n.contains("note") || !n["note"].is_string() || !n.contains("duration") ||
          !n["duration"].is_number() || n.size() != 2) {
        throw HttpError(400, "Bad demonstration", where + " must be {\"note\": \"C\", \"duration\": 0.5}");
      }
      const double d = n["duration"].get<double>();
      if (!std::isfinite(d) || d <= 0 || d > 10) throw HttpError(400, "Bad demonstration", where + ".duration must lie in (0, 10] s");
      const std::string note = n["note"].get<std::string>();
      if (!sim::IsValidNote(note)) throw HttpError(400, "Bad demonstration", where + ".note: unknown note (A..G with optional # or b)");
      out.push_back(sim::Sound{note, d});
    }
    return out;
  } catch (const HttpError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    throw HttpError(400, "Bad demonstration", e.what());
  }
}

engine::Strategy ParseStrategy(const json& j) {
  return engine::ParseStrategy(JsonFields(j).Choice("strategy", "prior", {"random", "prior", "posterior"}, "strategy"));
}

}  // namespace notereach::server::app
