#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "net/http.h"

namespace notereach::server::net {

/// Serves files under one directory. Never serves anything outside it: dot segments, dotfiles,
/// and symlinks resolving outside the root are refused; so (earlier, in ParseTarget) are encoded
/// separators, backslashes and NUL.
class StaticFiles {
 public:
  /// Largest file served (web assets; larger → 404).
  static constexpr std::uintmax_t kMaxFileBytes = 64u << 20;

  /// root empty: serves nothing (404). If root is not a directory, error() says so and nothing
  /// is served.
  explicit StaticFiles(const std::filesystem::path& root);

  /// Why the root is unusable ("" if it is fine).
  const std::string& error() const { return error_; }

  /// The file for request.path (GET or HEAD; the caller checks): "/" and directories → their
  /// index.html. 404 problem if absent or refused, 400 problem for dot segments.
  Response Serve(const Request& request) const;

  /// Content-Type for a file name, by extension ("application/octet-stream" if unknown).
  static std::string_view ContentType(const std::filesystem::path& file);

 private:
  bool Inside(const std::filesystem::path& canonical) const;

  std::filesystem::path root_;  // canonical; empty when disabled
  std::string error_;
};

}  // namespace notereach::server::net
