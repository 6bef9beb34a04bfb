#include "net/static_files.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <system_error>

namespace notereach::server::net {
namespace fs = std::filesystem;

StaticFiles::StaticFiles(const fs::path& root) {
  if (root.empty()) return;
  std::error_code ec;
  root_ = fs::canonical(root, ec);
  if (ec || !fs::is_directory(root_)) {
    error_ = "web root is not a directory: " + root.string();
    root_.clear();
  }
}

std::string_view StaticFiles::ContentType(const fs::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  struct Entry {
    std::string_view ext, type;
  };
  static constexpr Entry kTypes[] = {
      {".html", "text/html; charset=utf-8"},  {".htm", "text/html; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"}, {".mjs", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},    {".json", "application/json"},
      {".map", "application/json"},           {".svg", "image/svg+xml"},
      {".png", "image/png"},                  {".jpg", "image/jpeg"},
      {".jpeg", "image/jpeg"},                {".gif", "image/gif"},
      {".webp", "image/webp"},                {".ico", "image/x-icon"},
      {".wasm", "application/wasm"},          {".wav", "audio/wav"},
      {".mp3", "audio/mpeg"},                 {".ogg", "audio/ogg"},
      {".woff2", "font/woff2"},               {".woff", "font/woff"},
      {".ttf", "font/ttf"},                   {".txt", "text/plain; charset=utf-8"},
      {".csv", "text/csv; charset=utf-8"},    {".xml", "application/xml"},
      {".pdf", "application/pdf"},
  };
  for (const Entry& entry : kTypes) {
    if (entry.ext == ext) return entry.type;
  }
  return "application/octet-stream";
}

bool StaticFiles::Inside(const fs::path& canonical) const {
  // Component-wise prefix: "/srv/web2" is not inside "/srv/web".
  auto r = root_.begin();
  auto c = canonical.begin();
  for (; r != root_.end(); ++r, ++c) {
    if (c == canonical.end() || *r != *c) return false;
  }
  return true;
}

Response StaticFiles::Serve(const Request& request) const {
  const auto not_found = [&] { return Problem(404, "Not Found", "no file at " + request.path); };
  if (root_.empty()) return not_found();
  fs::path candidate = root_;
  std::string_view rest = request.path;
  while (!rest.empty()) {
    const std::size_t slash = rest.find('/');
    const std::string_view segment = rest.substr(0, slash);
    rest = slash == std::string_view::npos ? std::string_view{} : rest.substr(slash + 1);
    if (segment.empty()) continue;  // "//etc/passwd" is "etc/passwd" under the root
    if (segment == "." || segment == "..") return Problem(400, "Bad Request", "dot segments are not allowed in paths");
    if (segment.front() == '.') return not_found();  // dotfiles (.git, .env) are never served
    if (segment.find_first_of(std::string_view("\0\\:", 3)) != std::string_view::npos) return not_found();
    candidate /= fs::path(std::string(segment));  // a relative one-segment path: never replaces the root
  }
  std::error_code ec;
  fs::path file = fs::weakly_canonical(candidate, ec);
  if (ec || !Inside(file)) return not_found();
  if (fs::is_directory(file, ec)) {
    file = fs::weakly_canonical(file / "index.html", ec);
    if (ec || !Inside(file)) return not_found();
  }
  // canonical() resolved every symlink; check that the file really exists and is a regular file.
  const fs::file_status status = fs::status(file, ec);
  if (ec || !fs::is_regular_file(status)) return not_found();
  const std::uintmax_t size = fs::file_size(file, ec);
  if (ec || size > kMaxFileBytes) return not_found();
  std::ifstream in(file, std::ios::binary);
  if (!in) return not_found();
  Response response;
  response.content_type = std::string(ContentType(file));
  response.body.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  if (in.bad()) return not_found();
  // Assets are not content-hashed: let browsers cache but revalidate each time.
  response.headers.emplace_back("Cache-Control", "no-cache");
  return response;
}

}  // namespace notereach::server::net
