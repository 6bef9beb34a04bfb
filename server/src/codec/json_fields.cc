#include "codec/json_fields.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <sstream>

namespace notereach::server {
namespace {

using nlohmann::json;

constexpr std::size_t kShownChars = 40;

[[noreturn]] void Fail(const std::string& message) { throw FieldError(message); }

std::string Range(std::int64_t lo, std::int64_t hi) { return "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]"; }

std::string Join(const std::vector<std::string>& items, const char* sep) {
  std::string out;
  for (const std::string& s : items) out += (out.empty() ? "" : sep) + s;
  return out;
}

}  // namespace

std::string Shown(const json& v) {
  std::string s = v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (s.size() > kShownChars) s = s.substr(0, kShownChars) + "...";
  return s;
}

std::string FormatNumber(double v) {
  std::array<char, 64> buf{};
  const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  if (ec != std::errc()) Fail("cannot format number");
  return std::string(buf.data(), end);
}

std::int64_t IntegerValue(const std::string& field, const json& v, std::int64_t lo, std::int64_t hi) {
  const std::string want = field + ": must be an integer in " + Range(lo, hi) + ", got " + Shown(v);
  if (!v.is_number()) Fail(want);
  const double d = v.get<double>();
  if (!std::isfinite(d) || d < static_cast<double>(lo) || d > static_cast<double>(hi)) Fail(want);
  if (v.is_number_float()) {
    if (d != std::floor(d)) Fail(want);
    return static_cast<std::int64_t>(d);
  }
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi)) Fail(want);
    return static_cast<std::int64_t>(u);
  }
  const std::int64_t i = v.get<std::int64_t>();
  if (i < lo || i > hi) Fail(want);
  return i;
}

std::int64_t IntegerText(const std::string& field, const std::string& text, std::int64_t lo, std::int64_t hi) {
  std::int64_t v = 0;
  const char* end = text.data() + text.size();
  const bool plus = text.size() > 1 && text[0] == '+' && text[1] != '-';  // as std::stol reads it
  const auto [ptr, ec] = std::from_chars(text.data() + plus, end, v);
  if (ec != std::errc() || ptr != end || v < lo || v > hi) {
    Fail(field + ": must be an integer in " + Range(lo, hi) + ", got " + Shown(json(text)));
  }
  return v;
}

void JsonFields::OnlyKnown(const std::set<std::string>& known) const {
  for (const auto& [key, value] : object_.items()) {
    if (!known.count(key)) throw UnknownFieldError("unknown field " + Shown(json(key)));
  }
}

std::int64_t JsonFields::Integer(const std::string& key, std::int64_t fallback, std::int64_t lo, std::int64_t hi) const {
  return has(key) ? IntegerValue(key, object_.at(key), lo, hi) : fallback;
}

double JsonFields::Number(const std::string& key, double fallback, double lo, double hi, bool lo_open) const {
  if (!has(key)) return fallback;
  const json& v = object_.at(key);
  const std::string want = key + ": must be a number in " + (lo_open ? "(" : "[") + FormatNumber(lo) + ", " +
                           FormatNumber(hi) + "], got " + Shown(v);
  if (!v.is_number()) Fail(want);
  const double d = v.get<double>();
  if (!std::isfinite(d) || d > hi || d < lo || (lo_open && d == lo)) Fail(want);
  return d;
}

bool JsonFields::Boolean(const std::string& key, bool fallback) const {
  if (!has(key)) return fallback;
  const json& v = object_.at(key);
  if (!v.is_boolean()) Fail(key + ": must be true or false, got " + Shown(v));
  return v.get<bool>();
}

std::string JsonFields::String(const std::string& key, const std::string& fallback, std::size_t max_chars) const {
  if (!has(key)) return fallback;
  const json& v = object_.at(key);
  if (!v.is_string()) Fail(key + ": must be a string, got " + Shown(v));
  const std::string& s = v.get_ref<const std::string&>();
  if (s.size() > max_chars) Fail(key + ": longer than " + std::to_string(max_chars) + " characters");
  return s;
}

std::string JsonFields::Choice(const std::string& key, const std::string& fallback,
                               const std::vector<std::string>& allowed, const char* what) const {
  if (!has(key)) return fallback;
  const json& v = object_.at(key);
  if (!v.is_string() || std::find(allowed.begin(), allowed.end(), v.get<std::string>()) == allowed.end()) {
    Fail(key + ": unknown " + what + " " + Shown(v) + " (known: " + Join(allowed, ", ") + ")");
  }
  return v.get<std::string>();
}

std::vector<json> JsonFields::List(const std::string& key, const char* what) const {
  const json& v = object_.at(key);
  std::vector<json> items;
  if (v.is_array()) {
    if (v.empty()) Fail(key + ": must list at least one " + what);
    items.assign(v.begin(), v.end());
  } else if (v.is_string()) {
    const std::string s = v.get<std::string>();
    std::istringstream parts(s);
    for (std::string part; std::getline(parts, part, ',');) {
      if (part.empty()) Fail(key + ": empty item in " + Shown(v));
      json e = part;
      // Items of a numeric list arrive as text here.
      if (std::isdigit(static_cast<unsigned char>(part[0])) || part[0] == '-') {
        const json parsed = json::parse(part, nullptr, false);
        if (!parsed.is_discarded() && parsed.is_number()) e = parsed;
      }
      items.push_back(std::move(e));
    }
    if (items.empty() || s.back() == ',') Fail(key + ": must list at least one " + what + ", got " + Shown(v));
  } else {
    Fail(key + ": must be an array or a comma-separated string, got " + Shown(v));
  }
  return items;
}

}  // namespace notereach::server
