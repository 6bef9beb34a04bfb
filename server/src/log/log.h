#pragma once

// Structured logs: one JSON object per line on stderr (or a sink a test sets), with a level,
// a message and fields. `notereach serve --log-level` sets the threshold; at debug every HTTP
// request gets a line (method, path, status, route, milliseconds). Thread-safe.

#include <iosfwd>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

namespace notereach::server::log {

enum class Level { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3 };

/// "debug", "info", "warn", "error" → the level; nullopt for anything else.
std::optional<Level> ParseLevel(std::string_view name);
std::string_view LevelName(Level level);

/// Lines below `level` are dropped (default info).
void SetLevel(Level level);
Level CurrentLevel();
bool Enabled(Level level);

/// Where lines go (default std::cerr); nullptr restores std::cerr. The stream must outlive its use.
void SetSink(std::ostream* sink);

/// Writes {"level": .., "msg": .., fields...} as one line if `level` is enabled. Strings that
/// are not valid UTF-8 are written with U+FFFD in place of the bad bytes; `fields` that is not an
/// object is written under "fields". Every string (msg and fields, at any depth) goes through
/// RedactTokens, so no token reaches a log at any level.
void Write(Level level, std::string_view msg, const nlohmann::json& fields = nlohmann::json::object());

/// `text` with the value of every "…token=VALUE" (case-insensitive: token=, Token=, admin_token=,
/// a query string or a form) replaced by "REDACTED", up to the next '&', '#', quote or white space.
std::string RedactTokens(std::string_view text);

}  // namespace notereach::server::log
