#pragma once
// The one validator of JSON request fields: REST bodies (sessions, explore/body/imitate jobs,
// experiments), a session's configuration, and query parameters. Each read names the field in a
// one-line FieldError, "field: must be ..., got VALUE"; the caller decides what it becomes (the
// app: a 400 problem+json; an experiment request: its own 400).

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace notereach::server {

/// A request field that is missing, of the wrong type or out of range; what() names it.
class FieldError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};
/// A field the request has no use for.
class UnknownFieldError : public FieldError {
 public:
  using FieldError::FieldError;
};

/// A JSON value as shown in a message: its dump (control characters escaped), shortened.
std::string Shown(const nlohmann::json& v);
/// Shortest text that reads back as the same double.
std::string FormatNumber(double v);

/// `v` as an integer in [lo, hi] (an integral float counts), else FieldError naming `field`.
std::int64_t IntegerValue(const std::string& field, const nlohmann::json& v, std::int64_t lo, std::int64_t hi);
/// `text` (a query parameter, say) as a decimal integer in [lo, hi] with nothing after it, else
/// FieldError naming `field`.
std::int64_t IntegerText(const std::string& field, const std::string& text, std::int64_t lo, std::int64_t hi);

/// The fields of one JSON object, read by name with defaults (a field that is absent takes its
/// fallback); every read throws FieldError naming the field.
class JsonFields {
 public:
  /// `object` must be a JSON object and outlive this.
  explicit JsonFields(const nlohmann::json& object) : object_(object) {}

  bool has(const std::string& key) const { return object_.contains(key); }
  /// UnknownFieldError naming the first field not in `known`.
  void OnlyKnown(const std::set<std::string>& known) const;

  std::int64_t Integer(const std::string& key, std::int64_t fallback, std::int64_t lo, std::int64_t hi) const;
  /// A finite number in [lo, hi], or in (lo, hi] if lo_open.
  double Number(const std::string& key, double fallback, double lo, double hi, bool lo_open = false) const;
  bool Boolean(const std::string& key, bool fallback) const;
  /// A string of at most max_chars characters.
  std::string String(const std::string& key, const std::string& fallback, std::size_t max_chars) const;
  /// One of `allowed`; `what` names the kind of value in the message ("layout", "timbre").
  std::string Choice(const std::string& key, const std::string& fallback, const std::vector<std::string>& allowed,
                     const char* what) const;

  /// The items of a list given as a JSON array or as a comma-separated string (whose numeric
  /// items arrive as numbers); at least one. The field must be present.
  std::vector<nlohmann::json> List(const std::string& key, const char* what) const;

 private:
  const nlohmann::json& object_;
};

}  // namespace notereach::server
