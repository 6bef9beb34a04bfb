#pragma once
// What the report tests share (report_*_test.cc): a small XML well-formedness checker, xmllint,
// text helpers and a chart with every style.

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "notereach/server/report.h"

namespace notereach::server::report::testing {

inline constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr const char* kEvil = "</svg><script>alert(\"x\")</script>&'<b>";

// ----------------------------------------------------------------------------------------------
// A small XML well-formedness checker (test only): balanced tags, quoted attributes without '<',
// no duplicate attributes, only the five XML entities or numeric references, one root element.
// Returns an empty string if `text` is well formed, else what is wrong and where.

inline bool EntityOk(std::string_view s, std::size_t amp) {
  const std::size_t semi = s.find(';', amp);
  if (semi == std::string_view::npos || semi - amp > 12) return false;
  const std::string_view name = s.substr(amp + 1, semi - amp - 1);
  if (name == "amp" || name == "lt" || name == "gt" || name == "quot" || name == "apos")
    return true;
  if (name.size() >= 2 && name[0] == '#') {
    const bool hex = name[1] == 'x';
    const std::string_view digits = name.substr(hex ? 2 : 1);
    return !digits.empty() && std::all_of(digits.begin(), digits.end(), [&](char c) {
      return hex ? std::isxdigit(static_cast<unsigned char>(c)) != 0
                 : std::isdigit(static_cast<unsigned char>(c)) != 0;
    });
  }
  return false;
}

inline std::string CheckText(std::string_view s, std::size_t begin, std::size_t end) {
  for (std::size_t i = begin; i < end; ++i) {
    if (s[i] == '&' && !EntityOk(s, i)) return "bad entity at " + std::to_string(i);
    if (s[i] == '<') return "raw '<' at " + std::to_string(i);
  }
  return "";
}

inline bool IsNameChar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '-' || c == ':' || c == '_' ||
         c == '.';
}

inline std::string XmlProblems(std::string_view s, std::string* root_name = nullptr) {
  std::vector<std::string> stack;
  int roots = 0;
  std::size_t i = 0;
  while (i < s.size()) {
    if (s[i] != '<') {
      const std::size_t next = std::min(s.find('<', i), s.size());
      if (stack.empty() &&
          s.substr(i, next - i).find_first_not_of(" \t\r\n") != std::string_view::npos) {
        return "text outside the root at " + std::to_string(i);
      }
      if (auto p = CheckText(s, i, next); !p.empty()) return p;
      i = next;
      continue;
    }
    const std::string_view rest = s.substr(i);
    if (rest.starts_with("<!--")) {
      const std::size_t end = s.find("-->", i + 4);
      if (end == std::string_view::npos) return "unterminated comment";
      i = end + 3;
      continue;
    }
    if (rest.starts_with("<!DOCTYPE") || rest.starts_with("<?")) {
      if (!stack.empty()) return "declaration inside an element at " + std::to_string(i);
      const std::size_t end = s.find('>', i);
      if (end == std::string_view::npos) return "unterminated declaration";
      i = end + 1;
      continue;
    }
    if (rest.starts_with("</")) {
      std::size_t j = i + 2;
      while (j < s.size() && IsNameChar(s[j])) ++j;
      const std::string name(s.substr(i + 2, j - i - 2));
      while (j < s.size() && std::isspace(static_cast<unsigned char>(s[j])) != 0) ++j;
      if (j >= s.size() || s[j] != '>') return "bad end tag at " + std::to_string(i);
      if (stack.empty() || stack.back() != name) {
        return "end tag </" + name + "> does not match <" + (stack.empty() ? "" : stack.back()) +
               "> at " + std::to_string(i);
      }
      stack.pop_back();
      i = j + 1;
      continue;
    }
    std::size_t j = i + 1;
    while (j < s.size() && IsNameChar(s[j])) ++j;
    const std::string name(s.substr(i + 1, j - i - 1));
    if (name.empty()) return "bad start tag at " + std::to_string(i);
    std::set<std::string> attributes;
    bool self_closing = false;
    for (;;) {
      while (j < s.size() && std::isspace(static_cast<unsigned char>(s[j])) != 0) ++j;
      if (j >= s.size()) return "unterminated tag <" + name + ">";
      if (s[j] == '>') {
        ++j;
        break;
      }
      if (s.substr(j).starts_with("/>")) {
        self_closing = true;
        j += 2;
        break;
      }
      const std::size_t a = j;
      while (j < s.size() && IsNameChar(s[j])) ++j;
      const std::string attribute(s.substr(a, j - a));
      if (attribute.empty() || j >= s.size() || s[j] != '=') {
        return "bad attribute in <" + name + "> at " + std::to_string(a);
      }
      if (!attributes.insert(attribute).second) return "duplicate attribute " + attribute;
      ++j;
      if (j >= s.size() || (s[j] != '"' && s[j] != '\'')) return "unquoted attribute " + attribute;
      const char quote = s[j];
      const std::size_t close = s.find(quote, j + 1);
      if (close == std::string_view::npos) return "unterminated attribute " + attribute;
      if (auto p = CheckText(s, j + 1, close); !p.empty())
        return "in attribute " + attribute + ": " + p;
      j = close + 1;
    }
    if (stack.empty()) {
      if (++roots > 1) return "second root element <" + name + ">";
      if (root_name != nullptr) *root_name = name;
    }
    if (!self_closing) stack.push_back(name);
    i = j;
  }
  if (!stack.empty()) return "unclosed <" + stack.back() + ">";
  if (roots != 1) return "no root element";
  return "";
}

inline bool HaveXmllint() { return std::system("command -v xmllint >/dev/null 2>&1") == 0; }

// Runs `xmllint --noout` on the text; returns true if it parses (or xmllint is absent).
inline bool XmllintAccepts(const std::string& text, const std::string& name) {
  if (!HaveXmllint()) return true;
  const std::filesystem::path file = std::filesystem::path(::testing::TempDir()) / name;
  std::ofstream(file, std::ios::binary) << text;
  const std::string command = "xmllint --noout --nonet '" + file.string() + "' 2>&1";
  return std::system(command.c_str()) == 0;
}

inline std::size_t Count(std::string_view haystack, std::string_view needle) {
  std::size_t n = 0;
  for (std::size_t p = haystack.find(needle); p != std::string_view::npos;
       p = haystack.find(needle, p + 1)) {
    ++n;
  }
  return n;
}

inline std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// The values of the y tick labels (right-aligned texts left of the plot).
inline std::vector<double> YTickValues(const std::string& svg) {
  std::vector<double> out;
  const std::regex label_re("text-anchor=\"end\">([^<]*)<");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), label_re);
       it != std::sregex_iterator(); ++it) {
    std::string text = (*it)[1];
    if (text.starts_with("\u2212")) text.replace(0, std::string("\u2212").size(), "-");
    out.push_back(std::stod(text));
  }
  return out;
}

// ----------------------------------------------------------------------------------------------
// Charts used by several tests.

inline Chart EveryStyleChart() {
  Chart c;
  c.title = "Every style";
  c.x_label = "x (m)";
  c.y_label = "y (m)";
  Series line{.name = "line with band", .style = Series::Style::kLine};
  Series points{.name = "points", .style = Series::Style::kPoints};
  Series bars{.name = "bars", .style = Series::Style::kBars, .color = "#999999"};
  Series steps{.name = "steps", .style = Series::Style::kSteps, .color = "rgb(0, 100, 0)"};
  for (int i = 0; i < 20; ++i) {
    const double x = i * 0.5;
    line.x.push_back(x);
    line.y.push_back(std::sin(x));
    line.lo.push_back(std::sin(x) - 0.2);
    line.hi.push_back(std::sin(x) + 0.3);
    points.x.push_back(x);
    points.y.push_back(std::cos(x));
    points.lo.push_back(std::cos(x) - 0.1);
    points.hi.push_back(std::cos(x) + 0.1);
    bars.x.push_back(x);
    bars.y.push_back(0.1 * (i % 5));
    bars.lo.push_back(0.1 * (i % 5) - 0.05);
    bars.hi.push_back(0.1 * (i % 5) + 0.05);
    steps.x.push_back(x);
    steps.y.push_back(-0.5 + 0.05 * i);
    steps.lo.push_back(-0.6 + 0.05 * i);
    steps.hi.push_back(-0.4 + 0.05 * i);
  }
  c.series = {line, points, bars, steps};
  c.rects = {{0, -1, 2, 1, "C:0.5", "", ""}, {2, -1, 4, 1, "D:1", "#fde2e2", "#c00"}};
  c.vlines = {{3.3, "plateau"}};
  c.hlines = {{0.6, "60 %"}};
  return c;
}

}  // namespace notereach::server::report::testing
