#include "log/log.h"

#include <atomic>
#include <cctype>
#include <iostream>
#include <mutex>

namespace notereach::server::log {
namespace {

std::atomic<int> g_level{static_cast<int>(Level::kInfo)};
std::mutex g_mutex;
std::ostream* g_sink = nullptr;  // guarded by g_mutex; nullptr: std::cerr

constexpr std::string_view kRedacted = "REDACTED";

bool EndsValue(char c) { return c == '&' || c == '#' || c == '"' || c == '\'' || c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

/// Redacts every string in `j`, in place.
void RedactAll(nlohmann::json& j) {
  if (j.is_string()) {
    std::string& s = j.get_ref<std::string&>();
    if (s.size() >= 6) s = RedactTokens(s);
  } else if (j.is_structured()) {
    for (auto& element : j) RedactAll(element);
  }
}

}  // namespace

std::string RedactTokens(std::string_view text) {
  constexpr std::string_view kKey = "token=";
  std::string out;
  out.reserve(text.size());
  std::size_t i = 0;
  while (i < text.size()) {
    bool match = i + kKey.size() <= text.size();
    for (std::size_t k = 0; match && k < kKey.size(); ++k) {
      match = std::tolower(static_cast<unsigned char>(text[i + k])) == kKey[k];
    }
    if (!match) {
      out.push_back(text[i++]);
      continue;
    }
    out.append(text.substr(i, kKey.size()));
    i += kKey.size();
    const std::size_t start = i;
    while (i < text.size() && !EndsValue(text[i])) ++i;
    if (i > start) out.append(kRedacted);
  }
  return out;
}

std::optional<Level> ParseLevel(std::string_view name) {
  if (name == "debug") return Level::kDebug;
  if (name == "info") return Level::kInfo;
  if (name == "warn") return Level::kWarn;
  if (name == "error") return Level::kError;
  return std::nullopt;
}

std::string_view LevelName(Level level) {
  switch (level) {
    case Level::kDebug: return "debug";
    case Level::kInfo: return "info";
    case Level::kWarn: return "warn";
    case Level::kError: return "error";
  }
  return "info";
}

void SetLevel(Level level) { g_level.store(static_cast<int>(level), std::memory_order_relaxed); }
Level CurrentLevel() { return static_cast<Level>(g_level.load(std::memory_order_relaxed)); }
bool Enabled(Level level) { return static_cast<int>(level) >= g_level.load(std::memory_order_relaxed); }

void SetSink(std::ostream* sink) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_sink = sink;
}

void Write(Level level, std::string_view msg, const nlohmann::json& fields) {
  if (!Enabled(level)) return;
  nlohmann::json line = nlohmann::json::object();
  line["level"] = LevelName(level);
  line["msg"] = std::string(msg);
  if (fields.is_object()) {
    for (auto it = fields.begin(); it != fields.end(); ++it) {
      if (it.key() != "level" && it.key() != "msg") line[it.key()] = it.value();
    }
  } else if (!fields.is_null()) {
    line["fields"] = fields;
  }
  RedactAll(line);
  const std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  std::lock_guard<std::mutex> lock(g_mutex);
  std::ostream& out = g_sink != nullptr ? *g_sink : std::cerr;
  out << text << '\n';
  out.flush();
}

}  // namespace notereach::server::log
