// Documents: the HTML of a report (headings, paragraphs, tables, figures) and its atomic write.
#include "notereach/server/report.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <system_error>
#include <thread>

namespace notereach::server::report {
namespace {

constexpr std::size_t kMaxUniqueNameAttempts = 16;

constexpr std::string_view kCss = R"css(
:root { color-scheme: light; }
* { box-sizing: border-box; }
html { -webkit-text-size-adjust: 100%; text-size-adjust: 100%; }
body { margin: 0; background: #ffffff; color: #1b1f24;
  font-family: system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif;
  font-size: 1.0625rem; line-height: 1.55; }
main { max-width: 64rem; margin: 0 auto; padding: 2rem 1.5rem 4rem; }
h1 { font-size: 2rem; line-height: 1.2; margin: 0 0 1rem; }
h2 { font-size: 1.5rem; line-height: 1.25; margin: 2.5rem 0 0.75rem; padding-bottom: 0.3rem;
  border-bottom: 1px solid #d0d7de; }
h3 { font-size: 1.2rem; margin: 1.75rem 0 0.5rem; }
h4, h5, h6 { font-size: 1.05rem; margin: 1.25rem 0 0.5rem; }
p { margin: 0.5rem 0 1rem; max-width: 80ch; }
nav.toc { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 6px;
  padding: 0.75rem 1.25rem; margin: 1rem 0 2rem; }
nav.toc p { margin: 0 0 0.25rem; font-weight: 600; }
nav.toc ol { margin: 0; padding-left: 1.5rem; }
a { color: #0550ae; }
.table-wrap { overflow-x: auto; margin: 1rem 0 1.5rem; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #d0d7de; padding: 0.35rem 0.75rem; text-align: left; vertical-align: top; }
thead th { background: #eef1f5; font-weight: 600; }
tbody tr:nth-child(even) { background: #f8fafc; }
td.num { text-align: right; white-space: nowrap; }
figure { margin: 1.5rem 0 2.25rem; }
figure svg { display: block; width: 100%; height: auto; }
.cells { display: grid; gap: 0.75rem; }
figure.wide { width: min(96vw, 90rem); margin-left: calc(50% - min(48vw, 45rem)); }
figcaption { margin-top: 0.5rem; color: #3d444d; font-size: 0.95rem; max-width: 80ch; }
figcaption b { color: #1b1f24; }
pre { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 6px; padding: 0.75rem 1rem;
  overflow-x: auto; font-size: 0.875rem; line-height: 1.45;
  font-family: ui-monospace, SFMono-Regular, Menlo, Consolas, "Liberation Mono", monospace; }
footer { margin-top: 3rem; color: #57606a; font-size: 0.85rem; }
@media (min-width: 1800px) {
  body { font-size: 1.3rem; }
  main { max-width: 90rem; }
}
@media (max-width: 40rem) {
  main { padding: 1rem 0.75rem 2rem; }
  .cells { grid-template-columns: minmax(0, 1fr) !important; }
}
@media print {
  body { font-size: 10.5pt; }
  main { max-width: none; padding: 0; }
  figure.wide { width: auto; margin-left: 0; }
  h2, h3 { break-after: avoid; page-break-after: avoid; }
  figure, table, pre, nav.toc { break-inside: avoid; page-break-inside: avoid; }
  thead { display: table-header-group; }
  .table-wrap { overflow: visible; }
  pre { white-space: pre-wrap; overflow: visible; }
  a { color: inherit; text-decoration: none; }
}
)css";

bool IsNumericCell(std::string_view s) {
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  if (!s.empty() && s.back() == '%') s.remove_suffix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  if (!s.empty() && (s.front() == '+')) s.remove_prefix(1);
  if (s.empty()) return false;
  double v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::string FigureCaption(int number, const std::string& caption) {
  std::string out = "<figcaption><b>Figure " + std::to_string(number) + ".</b>";
  if (!caption.empty()) out += " " + EscapeXml(caption);
  return out + "</figcaption>\n";
}

}  // namespace

Document::Document(std::string title) : title_(std::move(title)) {}

void Document::Heading(const std::string& text, int level) {
  level = std::clamp(level, 2, 6);
  const std::string id = "s" + std::to_string(++num_headings_);
  const std::string tag = "h" + std::to_string(level);
  body_ += "<" + tag + " id=\"" + id + "\">" + EscapeXml(text) + "</" + tag + ">\n";
  if (level == 2) sections_.push_back({id, text});
}

void Document::Paragraph(const std::string& text) {
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find("\n\n", start);
    if (end == std::string::npos) end = text.size();
    const std::string_view part = std::string_view(text).substr(start, end - start);
    if (part.find_first_not_of(" \t\r\n") != std::string_view::npos) {
      body_ += "<p>" + EscapeXml(part) + "</p>\n";
    }
    start = end + 2;
  }
}

void Document::Table(const std::vector<std::string>& header,
                     const std::vector<std::vector<std::string>>& rows) {
  for (std::size_t r = 0; r < rows.size(); ++r) {
    if (!header.empty() && rows[r].size() != header.size()) {
      throw std::invalid_argument("report: table row " + std::to_string(r) + " has " +
                                  std::to_string(rows[r].size()) + " cells, header has " +
                                  std::to_string(header.size()));
    }
  }
  body_ += "<div class=\"table-wrap\"><table>\n";
  if (!header.empty()) {
    body_ += "<thead><tr>";
    for (const std::string& h : header) body_ += "<th scope=\"col\">" + EscapeXml(h) + "</th>";
    body_ += "</tr></thead>\n";
  }
  body_ += "<tbody>\n";
  for (const auto& row : rows) {
    body_ += "<tr>";
    for (const std::string& cell : row) {
      body_ += IsNumericCell(cell) ? "<td class=\"num\">" : "<td>";
      body_ += EscapeXml(cell) + "</td>";
    }
    body_ += "</tr>\n";
  }
  body_ += "</tbody></table></div>\n";
}

void Document::Figure(const Chart& chart, const std::string& caption, int width, int height) {
  std::string svg = RenderSvg(chart, width, height);  // Throws before anything is added.
  body_ += "<figure>\n" + svg + FigureCaption(++num_figures_, caption) + "</figure>\n";
}

void Document::FigureGrid(const std::vector<Chart>& charts, int columns, const std::string& caption,
                          int cell_width, int cell_height) {
  columns = std::clamp(columns, 1, kMaxGridColumns);
  std::string cells;
  for (const Chart& c : charts)
    cells += "<div class=\"cell\">\n" + RenderSvg(c, cell_width, cell_height) + "</div>\n";
  body_ += "<figure class=\"wide\">\n<div class=\"cells\" style=\"grid-template-columns: repeat(" +
           std::to_string(columns) + ", minmax(0, 1fr))\">\n" + cells + "</div>\n" +
           FigureCaption(++num_figures_, caption) + "</figure>\n";
}

void Document::Preformatted(const std::string& text) {
  body_ += "<pre>" + EscapeXml(text) + "</pre>\n";
}

std::string Document::Html() const {
  std::string out;
  out.reserve(body_.size() + kCss.size() + 1024);
  out += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n";
  out += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"/>\n";
  out += "<meta name=\"generator\" content=\"notereach report\"/>\n";
  out += "<title>" + EscapeXml(title_) + "</title>\n<style>";
  out += kCss;
  out += "</style>\n</head>\n<body>\n<main>\n<h1>" + EscapeXml(title_) + "</h1>\n";
  if (sections_.size() >= 2) {
    out += "<nav class=\"toc\"><p>Contents</p><ol>\n";
    for (const Section& s : sections_) {
      out += "<li><a href=\"#" + s.id + "\">" + EscapeXml(s.text) + "</a></li>\n";
    }
    out += "</ol></nav>\n";
  }
  out += body_;
  out += "<footer>Generated by notereach. Self-contained: opens offline, no scripts.</footer>\n";
  out += "</main>\n</body>\n</html>\n";
  return out;
}

void Document::Write(const std::string& path) const {
  namespace fs = std::filesystem;
  const auto fail = [&](const std::string& why) {
    throw std::runtime_error("report: cannot write '" + path + "': " + why);
  };
  if (path.empty()) fail("empty path");
  const fs::path target(path);
  if (!target.has_filename()) fail("not a file name");
  const std::string html = Html();

  // A fresh temporary beside the target (same file system, so the rename is atomic).
  static std::atomic<unsigned long long> counter{0};
  const auto stamp =
      static_cast<unsigned long long>(std::chrono::steady_clock::now().time_since_epoch().count());
  const auto thread =
      static_cast<unsigned long long>(std::hash<std::thread::id>{}(std::this_thread::get_id()));
  fs::path tmp;
  std::FILE* file = nullptr;
  int open_errno = 0;
  for (std::size_t attempt = 0; attempt < kMaxUniqueNameAttempts && file == nullptr; ++attempt) {
    std::array<char, 96> suffix{};
    std::snprintf(suffix.data(), suffix.size(), ".tmp-%llx-%llx-%llx", stamp ^ thread,
                  counter.fetch_add(1), static_cast<unsigned long long>(attempt));
    tmp = target;
    tmp += suffix.data();
    errno = 0;
    file = std::fopen(tmp.c_str(), "wbx");  // 'x': fail if it exists (C11 / C++17).
    open_errno = errno;
    if (file == nullptr && open_errno != EEXIST) break;
  }
  if (file == nullptr) fail(std::generic_category().message(open_errno));

  errno = 0;
  const bool written = std::fwrite(html.data(), 1, html.size(), file) == html.size();
  const bool flushed = std::fflush(file) == 0;
  const int write_errno = errno;
  const bool closed = std::fclose(file) == 0;
  std::error_code ec;
  if (!written || !flushed || !closed) {
    fs::remove(tmp, ec);
    fail(std::generic_category().message(write_errno != 0 ? write_errno : EIO));
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    fail(ec.message());
  }
}

}  // namespace notereach::server::report
