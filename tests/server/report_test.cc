#include "notereach/server/report.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <regex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace notereach::server::report {
namespace {

namespace fs = std::filesystem;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr const char* kEvil = "</svg><script>alert(\"x\")</script>&'<b>";

// ----------------------------------------------------------------------------------------------
// A small XML well-formedness checker (test only): balanced tags, quoted attributes without '<',
// no duplicate attributes, only the five XML entities or numeric references, one root element.
// Returns an empty string if `text` is well formed, else what is wrong and where.

bool EntityOk(std::string_view s, std::size_t amp) {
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

std::string CheckText(std::string_view s, std::size_t begin, std::size_t end) {
  for (std::size_t i = begin; i < end; ++i) {
    if (s[i] == '&' && !EntityOk(s, i)) return "bad entity at " + std::to_string(i);
    if (s[i] == '<') return "raw '<' at " + std::to_string(i);
  }
  return "";
}

bool IsNameChar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '-' || c == ':' || c == '_' ||
         c == '.';
}

std::string XmlProblems(std::string_view s, std::string* root_name = nullptr) {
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

TEST(ReportXmlChecker, RejectsMalformedInput) {
  EXPECT_EQ(XmlProblems("<svg><g/></svg>"), "");
  EXPECT_NE(XmlProblems("<svg><g></svg>"), "");
  EXPECT_NE(XmlProblems("<svg>a < b</svg>"), "");
  EXPECT_NE(XmlProblems("<svg x=\"1\" x=\"2\"/>"), "");
  EXPECT_NE(XmlProblems("<svg x=1/>"), "");
  EXPECT_NE(XmlProblems("<svg>&nbsp;</svg>"), "");
  EXPECT_NE(XmlProblems("<svg/><svg/>"), "");
}

bool HaveXmllint() { return std::system("command -v xmllint >/dev/null 2>&1") == 0; }

// Runs `xmllint --noout` on the text; returns true if it parses (or xmllint is absent).
bool XmllintAccepts(const std::string& text, const std::string& name) {
  if (!HaveXmllint()) return true;
  const fs::path file = fs::path(::testing::TempDir()) / name;
  std::ofstream(file, std::ios::binary) << text;
  const std::string command = "xmllint --noout --nonet '" + file.string() + "' 2>&1";
  return std::system(command.c_str()) == 0;
}

std::size_t Count(std::string_view haystack, std::string_view needle) {
  std::size_t n = 0;
  for (std::size_t p = haystack.find(needle); p != std::string_view::npos;
       p = haystack.find(needle, p + 1)) {
    ++n;
  }
  return n;
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// The values of the y tick labels (right-aligned texts left of the plot).
std::vector<double> YTickValues(const std::string& svg) {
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

Chart EveryStyleChart() {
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

// ----------------------------------------------------------------------------------------------
// NiceTicks.

struct TickCase {
  double lo, hi;
  int target;
};

void ExpectNiceTicks(const TickCase& t, bool check_count) {
  SCOPED_TRACE(::testing::Message() << "lo=" << t.lo << " hi=" << t.hi << " target=" << t.target);
  const std::vector<double> ticks = NiceTicks(t.lo, t.hi, t.target);
  ASSERT_GE(ticks.size(), 2u);
  ASSERT_LE(ticks.size(), static_cast<std::size_t>(kMaxTicks + 1));
  EXPECT_LE(ticks.front(), std::min(t.lo, t.hi));
  EXPECT_GE(ticks.back(), std::max(t.lo, t.hi));
  for (const double v : ticks) EXPECT_TRUE(std::isfinite(v));
  // Interior steps are one step of 1, 2 or 5 × 10ᵏ (the end ticks may be snapped onto lo/hi).
  std::vector<double> steps;
  for (std::size_t i = 1; i < ticks.size(); ++i)
    steps.push_back(ticks[i] * 0.5 - ticks[i - 1] * 0.5);
  const double median = steps[steps.size() / 2] * 2;
  ASSERT_GT(median, 0);
  for (const double s : steps) EXPECT_NEAR(s * 2 / median, 1.0, 1e-6);
  // Tick values carry rounding of their own magnitude, which is large against tiny steps.
  const double magnitude = std::max(std::abs(ticks.front()), std::abs(ticks.back()));
  const double tolerance = 1e-9 + 8 * std::numeric_limits<double>::epsilon() * magnitude / median;
  const double mantissa = median / std::pow(10.0, std::floor(std::log10(median) + 1e-12));
  EXPECT_TRUE(std::abs(mantissa - 1) < tolerance * 1 || std::abs(mantissa - 2) < tolerance * 2 ||
              std::abs(mantissa - 5) < tolerance * 5)
      << "step " << median << " has mantissa " << mantissa;
  if (check_count) {
    const int n = static_cast<int>(ticks.size());
    EXPECT_LE(std::abs(n - t.target), std::max(2, t.target / 2)) << n << " ticks";
  }
}

TEST(ReportNiceTicks, CoversTheRangeWithOneTwoFiveSteps) {
  const std::vector<TickCase> cases = {
      {0, 1, 5},         {0, 10, 5},         {-3.7, 12.2, 6},   {0.013, 0.0172, 4},
      {-250, -40, 5},    {1e6, 1e6 + 3, 4},  {1e-9, 3.5e-9, 5}, {1e-200, 3e-200, 5},
      {2e300, 7e300, 5}, {0, 1, 2},          {0, 1, 12},        {12.2, -3.7, 6},
      {0.1, 0.3, 3},     {0, 0.3, 4},        {-1, 1, 10},       {99.5, 100.5, 5},
      {0, 1e-300, 3},    {-1e308, 1e308, 5}, {0, 123456789, 7}, {5, 5.0000001, 5},
  };
  for (const TickCase& t : cases) ExpectNiceTicks(t, true);
}

TEST(ReportNiceTicks, CountFollowsTheTarget) {
  for (int target = 2; target <= 20; ++target) {
    const std::vector<double> ticks = NiceTicks(0, 1, target);
    EXPECT_LE(std::abs(static_cast<int>(ticks.size()) - target), std::max(2, target / 2))
        << "target " << target;
  }
  EXPECT_GT(NiceTicks(0, 1, 20).size(), NiceTicks(0, 1, 3).size());
}

TEST(ReportNiceTicks, DegenerateRangesAreWidened) {
  for (const double v : {0.0, 5.0, -3.0, 1e-12, 1e300, -1e-200, 1.0 + 1e-15}) {
    SCOPED_TRACE(v);
    ExpectNiceTicks({v, v, 5}, true);
    const auto ticks = NiceTicks(v, v, 5);
    EXPECT_LT(ticks.front(), v);
    EXPECT_GT(ticks.back(), v);
  }
  ExpectNiceTicks({1, 1 + 1e-14, 5}, true);
  ExpectNiceTicks({-1.7e308, 1.7e308, 5}, false);  // Huge: a covering finite step is kept.
  // No finite 1-2-5 step covers [0, 1.79e308] (1.8e308 overflows): the range itself comes back.
  EXPECT_EQ(NiceTicks(0, 1.79e308, 5), (std::vector<double>{0, 1.79e308}));
  // Clamped targets.
  ExpectNiceTicks({0, 1, -4}, false);
  EXPECT_LE(NiceTicks(0, 1, 100000).size(), static_cast<std::size_t>(kMaxTicks + 1));
}

TEST(ReportNiceTicks, NonFiniteInputGivesNoTicks) {
  EXPECT_TRUE(NiceTicks(kNan, 1, 5).empty());
  EXPECT_TRUE(NiceTicks(0, kInf, 5).empty());
  EXPECT_TRUE(NiceTicks(-kInf, kInf, 5).empty());
}

TEST(ReportNiceTicks, SimpleRangesGiveTheObviousTicks) {
  EXPECT_EQ(NiceTicks(0, 1, 6), (std::vector<double>{0, 0.2, 0.4, 0.6000000000000001, 0.8, 1}));
  EXPECT_EQ(NiceTicks(0, 100, 3), (std::vector<double>{0, 50, 100}));
  EXPECT_EQ(NiceTicks(-10, 10, 5), (std::vector<double>{-10, -5, 0, 5, 10}));
}

// ----------------------------------------------------------------------------------------------
// Formatting and escaping.

TEST(ReportFormatNumber, ReadableAndExact) {
  EXPECT_EQ(FormatNumber(0.125), "0.125");
  EXPECT_EQ(FormatNumber(3.14159), "3.14");
  EXPECT_EQ(FormatNumber(3.14159, 5), "3.1416");
  EXPECT_EQ(FormatNumber(2.0), "2");
  EXPECT_EQ(FormatNumber(1234.4), "1234");
  EXPECT_EQ(FormatNumber(-0.5), "-0.5");
  EXPECT_EQ(FormatNumber(1.234e6), "1.23e6");
  EXPECT_EQ(FormatNumber(4.5e-7), "4.5e-7");
  EXPECT_EQ(FormatNumber(-2e-10, 1), "-2e-10");
  EXPECT_EQ(FormatNumber(0.0001234), "0.000123");
  EXPECT_EQ(FormatNumber(-0.0), "0");
  EXPECT_EQ(FormatNumber(-1e-20 * 0), "0");
  EXPECT_EQ(FormatNumber(0.1 + 0.2, 17), "0.30000000000000004");
  EXPECT_EQ(FormatNumber(kNan), "n/a");
  EXPECT_EQ(FormatNumber(kInf), "\u221E");
  EXPECT_EQ(FormatNumber(-kInf), "\u2212\u221E");
  EXPECT_EQ(FormatNumber(1.5, 0), "2");  // Clamped to one digit.
}

TEST(ReportEscape, EscapesMarkupCharacters) {
  EXPECT_EQ(EscapeXml("<a href=\"x\">&'</a>"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;&lt;/a&gt;");
  EXPECT_EQ(EscapeXml("plain C:0.5"), "plain C:0.5");
  EXPECT_EQ(EscapeXml("\u00e9\u2212\u03c3\U0001F3B9"), "\u00e9\u2212\u03c3\U0001F3B9");
}

TEST(ReportEscape, ReplacesInvalidUtf8AndControlCharacters) {
  EXPECT_EQ(EscapeXml("a\x01"
                      "b"),
            "a\uFFFD"
            "b");
  EXPECT_EQ(EscapeXml("tab\tnl\n"), "tab\tnl\n");
  EXPECT_EQ(EscapeXml("\xff"), "\uFFFD");
  EXPECT_EQ(EscapeXml("\xc3"), "\uFFFD");                      // Truncated sequence.
  EXPECT_EQ(EscapeXml("\xc0\xaf"), "\uFFFD\uFFFD");            // Overlong '/'.
  EXPECT_EQ(EscapeXml("\xed\xa0\x80"), "\uFFFD\uFFFD\uFFFD");  // Surrogate.
  EXPECT_EQ(EscapeXml(std::string_view("a\0b", 3)),
            "a\uFFFD"
            "b");
}

TEST(ReportEscape, ChartTextCannotInjectMarkup) {
  Chart c = EveryStyleChart();
  c.title = c.x_label = c.y_label = kEvil;
  c.series[0].name = kEvil;
  c.rects[0].label = kEvil;
  c.vlines[0].second = kEvil;
  c.hlines[0].second = kEvil;
  c.x_tick_labels = {{1, kEvil}, {2, "ok"}};
  const std::string svg = RenderSvg(c, 800, 500);
  EXPECT_EQ(XmlProblems(svg), "");
  EXPECT_EQ(svg.find("<script"), std::string::npos);
  EXPECT_EQ(svg.find("<b>"), std::string::npos);
  EXPECT_EQ(Count(svg, "<svg"), 2u);  // The root and the plot's viewport, nothing injected.
  EXPECT_EQ(Count(svg, "</svg>"), 2u);
  EXPECT_NE(svg.find("&lt;/svg&gt;&lt;script&gt;alert(&quot;x&quot;)"), std::string::npos);
  EXPECT_NE(svg.find("&amp;&#39;"), std::string::npos);
}

TEST(ReportEscape, DocumentTextCannotInjectMarkup) {
  Document doc(kEvil);
  doc.Heading(kEvil);
  doc.Heading(kEvil, 3);
  doc.Heading("second section");
  doc.Paragraph(kEvil);
  doc.Table({kEvil, "n"}, {{kEvil, "1"}});
  Chart c;
  c.title = kEvil;
  doc.Figure(c, kEvil);
  doc.FigureGrid({c, c}, 2, kEvil);
  doc.Preformatted(kEvil);
  const std::string html = doc.Html();
  EXPECT_EQ(XmlProblems(html), "");
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(html.find("&'<b>"), std::string::npos);
  EXPECT_EQ(html.find("alert(\"x\")"), std::string::npos);
  EXPECT_EQ(Count(html, "</svg>"), 6u);  // Three charts, each a root and a plot viewport.
  EXPECT_GE(Count(html, "&lt;/svg&gt;&lt;script&gt;"), 10u);
  EXPECT_TRUE(XmllintAccepts(html, "inject.html"));
}

TEST(ReportEscape, UnsafeColorsFallBackToThePalette) {
  Chart c;
  c.series.push_back(
      {.name = "a", .x = {0, 1}, .y = {0, 1}, .color = "url(https://evil.example/x)"});
  c.series.push_back({.name = "b", .x = {0, 1}, .y = {1, 0}, .color = "red\" onload=\"alert(1)"});
  c.rects.push_back({0, 0, 1, 1, "k", "var(--x)", "expression(alert(1))"});
  const std::string svg = RenderSvg(c, 400, 300);
  EXPECT_EQ(svg.find("url("), std::string::npos);
  EXPECT_EQ(svg.find("evil"), std::string::npos);
  EXPECT_EQ(svg.find("onload"), std::string::npos);
  EXPECT_EQ(svg.find("var("), std::string::npos);
  EXPECT_EQ(svg.find("expression"), std::string::npos);
  EXPECT_EQ(XmlProblems(svg), "");
  // Safe colours are kept.
  c.series[0].color = "#0a0B0c";
  c.series[1].color = "hsl(120, 50%, 40%)";
  const std::string kept = RenderSvg(c, 400, 300);
  EXPECT_NE(kept.find("#0a0B0c"), std::string::npos);
  EXPECT_NE(kept.find("hsl(120, 50%, 40%)"), std::string::npos);
}

// ----------------------------------------------------------------------------------------------
// Well-formedness and content.

TEST(ReportSvg, EveryStyleIsWellFormedXml) {
  Chart c = EveryStyleChart();
  c.x_tick_labels = {{1, "one"}, {2, "two"}};
  for (const bool equal_aspect : {false, true}) {
    c.equal_aspect = equal_aspect;
    for (const auto& [w, h] :
         std::vector<std::pair<int, int>>{{640, 360}, {320, 240}, {1, 1}, {10000, 9000}}) {
      SCOPED_TRACE(::testing::Message() << w << "x" << h << " equal_aspect=" << equal_aspect);
      const std::string svg = RenderSvg(c, w, h);
      std::string root;
      EXPECT_EQ(XmlProblems(svg, &root), "");
      EXPECT_EQ(root, "svg");
      EXPECT_TRUE(XmllintAccepts(svg, "every_style.svg"));
    }
  }
}

TEST(ReportSvg, DrawsEveryElement) {
  const std::string svg = RenderSvg(EveryStyleChart(), 640, 360);
  EXPECT_NE(svg.find("xmlns=\"http://www.w3.org/2000/svg\""), std::string::npos);
  EXPECT_NE(svg.find("<title>Every style</title>"), std::string::npos);
  for (const char* text : {"line with band", "points", "bars", "steps", "x (m)", "y (m)", "C:0.5",
                           "D:1", "plateau", "60 %"}) {
    EXPECT_NE(svg.find(std::string(">") + text + "<"), std::string::npos) << text;
  }
  EXPECT_NE(svg.find("fill-opacity=\"0.2\""), std::string::npos);  // A band.
  EXPECT_NE(svg.find("<circle"), std::string::npos);
  EXPECT_NE(svg.find("stroke-dasharray"), std::string::npos);
  EXPECT_NE(svg.find("fill=\"#fde2e2\""), std::string::npos);  // The rect's own fill.
  EXPECT_NE(svg.find("rgb(0, 100, 0)"), std::string::npos);
  EXPECT_NE(svg.find("H"), std::string::npos);  // Steps.
  EXPECT_EQ(svg.find("no data"), std::string::npos);
}

TEST(ReportSvg, EmptyChartSaysNoData) {
  for (const Chart& c : {Chart{}, Chart{.title = "t", .series = {Series{.name = "empty"}}},
                         Chart{.series = {Series{.x = {kNan, 1}, .y = {1, kInf}}}}}) {
    const std::string svg = RenderSvg(c, 320, 240);
    EXPECT_NE(svg.find(">no data<"), std::string::npos);
    EXPECT_EQ(XmlProblems(svg), "");
  }
}

TEST(ReportSvg, RejectsInconsistentSeriesAndRanges) {
  Chart c;
  c.series.push_back({.name = "bad", .x = {1, 2, 3}, .y = {1, 2}});
  EXPECT_THROW(RenderSvg(c, 320, 240), std::invalid_argument);
  c.series[0] = {.name = "band", .x = {1, 2}, .y = {1, 2}, .lo = {0}, .hi = {3}};
  EXPECT_THROW(RenderSvg(c, 320, 240), std::invalid_argument);
  c.series[0] = {.name = "ok", .x = {1, 2}, .y = {1, 2}};
  c.x_range = std::pair{2.0, 1.0};
  EXPECT_THROW(RenderSvg(c, 320, 240), std::invalid_argument);
  c.x_range = std::pair{0.0, kInf};
  EXPECT_THROW(RenderSvg(c, 320, 240), std::invalid_argument);
  c.x_range.reset();
  c.y_range = std::pair{1.0, 1.0};
  EXPECT_THROW(RenderSvg(c, 320, 240), std::invalid_argument);
  c.y_range.reset();
  EXPECT_NO_THROW(RenderSvg(c, 320, 240));
}

// The rect drawn for the user fill `fill`: {width, height} in pixels.
std::pair<double, double> RectSize(const std::string& svg, const std::string& fill) {
  const std::regex re(
      "<rect x=\"[^\"]*\" y=\"[^\"]*\" width=\"([^\"]*)\" height=\"([^\"]*)\" fill=\"" + fill +
      "\"");
  std::smatch m;
  if (!std::regex_search(svg, m, re)) return {-1, -1};
  return {std::stod(m[1]), std::stod(m[2])};
}

TEST(ReportSvg, EqualAspectDrawsSquaresAsSquares) {
  Chart c;
  c.rects = {{0, 0, 1, 1, "", "#123456", ""}, {3, 0, 4, 2, "", "#654321", ""}};
  c.equal_aspect = true;
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{640, 360}, {300, 600}, {500, 500}}) {
    const std::string svg = RenderSvg(c, w, h);
    const auto [sw, sh] = RectSize(svg, "#123456");
    ASSERT_GT(sw, 0) << svg;
    EXPECT_NEAR(sw, sh, 0.2) << w << "x" << h;
    const auto [tw, th] = RectSize(svg, "#654321");
    EXPECT_NEAR(2 * tw, th, 0.3);
  }
  c.equal_aspect = false;
  const auto [sw, sh] = RectSize(RenderSvg(c, 640, 240), "#123456");
  EXPECT_GT(std::abs(sw - sh), 5);  // The property above is not an accident of the layout.
}

TEST(ReportSvg, CustomTicksAndAutoRangeIncludeZeroForBars) {
  Chart c;
  c.series.push_back(
      {.name = "success", .x = {0, 1, 2}, .y = {0.7, 0.9, 0.8}, .style = Series::Style::kBars});
  c.x_tick_labels = {{0, "1-2"}, {1, "2-3"}, {2, "3-4"}};
  const std::string svg = RenderSvg(c, 480, 300);
  for (const char* label : {">1-2<", ">2-3<", ">3-4<"}) {
    EXPECT_NE(svg.find(label), std::string::npos) << label;
  }
  const std::vector<double> y = YTickValues(svg);
  ASSERT_FALSE(y.empty());
  EXPECT_EQ(*std::min_element(y.begin(), y.end()), 0);  // Bars start at 0, no padding below.
  EXPECT_GE(*std::max_element(y.begin(), y.end()), 0.9 * 1.03);  // Headroom above the bars.
}

TEST(ReportSvg, LineBreaksAtNonFiniteValues) {
  Chart c;
  c.series.push_back({.name = "gap", .x = {0, 1, 2, 3, 4, 5}, .y = {0, 1, kNan, 3, 4, 5}});
  const std::string svg = RenderSvg(c, 400, 300);
  const std::regex path_re("<path d=\"([^\"]*)\" fill=\"none\"");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(svg, m, path_re));
  EXPECT_EQ(Count(m[1].str(), "M"), 2u) << m[1];
}

TEST(ReportSvg, NonFiniteValuesNeverReachTheOutput) {
  Chart c = EveryStyleChart();
  for (Series& s : c.series) {
    for (std::size_t i = 0; i < s.x.size(); i += 3) s.y[i] = kNan;
    s.x[1] = kInf;
    s.lo[4] = -kInf;
    s.hi[5] = kNan;
    s.x.push_back(kNan);
    s.y.push_back(kNan);
    s.lo.push_back(kInf);
    s.hi.push_back(kInf);
    s.point_radius = kNan;
  }
  c.rects.push_back({kNan, 0, 1, 1, "nan rect", "", ""});
  c.vlines.push_back({kNan, "v"});
  c.hlines.push_back({kInf, "h"});
  c.x_tick_labels = {{kNan, "x"}, {1, "one"}};
  for (const bool equal_aspect : {false, true}) {
    c.equal_aspect = equal_aspect;
    const std::string svg = Lower(RenderSvg(c, 640, 360));
    EXPECT_EQ(svg.find("nan"), std::string::npos);
    EXPECT_EQ(svg.find("inf"), std::string::npos);
    EXPECT_EQ(XmlProblems(svg), "");
  }
  // Data far outside a given range is clamped, not printed as huge numbers.
  Chart far;
  far.series.push_back({.name = "far", .x = {0, 1, 2}, .y = {0, 1e300, -1.7e308}});
  far.series.push_back({.name = "far points",
                        .x = {0, 1, 2},
                        .y = {0, 1e300, -1.7e308},
                        .style = Series::Style::kPoints});
  far.y_range = std::pair{-1.0, 1.0};
  const std::string svg = Lower(RenderSvg(far, 400, 300));
  EXPECT_EQ(svg.find("inf"), std::string::npos);
  EXPECT_EQ(svg.find("e+"), std::string::npos);
  EXPECT_FALSE(std::regex_search(svg, std::regex("[0-9]{8,}")));  // Pixels are clamped to ±1e6.
}

// ----------------------------------------------------------------------------------------------
// Decimation.

constexpr std::size_t kMillion = 1'000'000;
constexpr std::size_t kSpike = 123'457;
constexpr std::size_t kDip = 765'431;

Series MillionPoints(Series::Style style) {
  Series s{.name = "million", .style = style};
  s.x.resize(kMillion);
  s.y.resize(kMillion);
  for (std::size_t i = 0; i < kMillion; ++i) {
    s.x[i] = static_cast<double>(i);
    s.y[i] = 10 * std::sin(static_cast<double>(i) * 1e-3);
  }
  s.y[kSpike] = 50;
  s.y[kDip] = -50;
  return s;
}

TEST(ReportDecimation, KeepsMinAndMaxAndBoundsTheCount) {
  const Series s = MillionPoints(Series::Style::kLine);
  for (const int columns : {1, 37, 600, 2000}) {
    const auto keep = DecimateMinMax(s.x, s.y, 0, static_cast<double>(kMillion), columns);
    EXPECT_LE(keep.size(), 4u * static_cast<std::size_t>(columns));
    EXPECT_TRUE(std::is_sorted(keep.begin(), keep.end()));
    EXPECT_EQ(std::adjacent_find(keep.begin(), keep.end()), keep.end());
    EXPECT_TRUE(std::binary_search(keep.begin(), keep.end(), kSpike)) << columns;
    EXPECT_TRUE(std::binary_search(keep.begin(), keep.end(), kDip)) << columns;
    EXPECT_EQ(keep.front(), 0u);
    EXPECT_EQ(keep.back(), kMillion - 1);
  }
  // Per column the extremes survive: every column's true max is kept.
  const int columns = 100;
  const auto keep = DecimateMinMax(s.x, s.y, 0, static_cast<double>(kMillion), columns);
  const std::set<std::size_t> kept(keep.begin(), keep.end());
  for (int b = 0; b < columns; ++b) {
    const std::size_t begin = static_cast<std::size_t>(b) * kMillion / columns;
    const std::size_t end = static_cast<std::size_t>(b + 1) * kMillion / columns;
    const auto max_it = std::max_element(s.y.begin() + static_cast<std::ptrdiff_t>(begin),
                                         s.y.begin() + static_cast<std::ptrdiff_t>(end));
    const auto min_it = std::min_element(s.y.begin() + static_cast<std::ptrdiff_t>(begin),
                                         s.y.begin() + static_cast<std::ptrdiff_t>(end));
    EXPECT_TRUE(kept.count(static_cast<std::size_t>(max_it - s.y.begin()))) << "column " << b;
    EXPECT_TRUE(kept.count(static_cast<std::size_t>(min_it - s.y.begin()))) << "column " << b;
  }
}

TEST(ReportDecimation, UnsortedXAndNonFiniteValues) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> x(200'000), y(200'000);
  for (std::size_t i = 0; i < x.size(); ++i) {
    x[i] = u(rng);
    y[i] = i % 1000 == 0 ? kNan : u(rng);
  }
  y[4242] = 7;
  y[99'999] = -7;
  const auto keep = DecimateMinMax(x, y, -1, 1, 300);
  EXPECT_LE(keep.size(), 1200u);
  EXPECT_TRUE(std::binary_search(keep.begin(), keep.end(), std::size_t{4242}));
  EXPECT_TRUE(std::binary_search(keep.begin(), keep.end(), std::size_t{99'999}));
  for (const std::size_t i : keep) EXPECT_TRUE(std::isfinite(y[i]));
  // Small series: every finite point, nothing else.
  const std::vector<double> sx = {0, 1, 2, 3}, sy = {1, kNan, 3, kInf};
  EXPECT_EQ(DecimateMinMax(sx, sy, 0, 3, 10), (std::vector<std::size_t>{0, 2}));
  EXPECT_THROW(DecimateMinMax(sx, std::vector<double>{1}, 0, 3, 10), std::invalid_argument);
}

std::vector<double> Numbers(const std::string& text) {
  std::vector<double> out;
  const std::regex number_re("-?[0-9]+(\\.[0-9]+)?");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), number_re);
       it != std::sregex_iterator(); ++it) {
    out.push_back(std::stod(it->str()));
  }
  return out;
}

double PlotHeight(const std::string& svg) {
  std::smatch m;
  const std::regex plot_re("<svg x=\"[^\"]*\" y=\"[^\"]*\" width=\"[^\"]*\" height=\"([^\"]*)\"");
  EXPECT_TRUE(std::regex_search(svg, m, plot_re));
  return std::stod(m[1]);
}

TEST(ReportDecimation, MillionPointSeriesDrawExtremesInBoundedSize) {
  for (const auto style : {Series::Style::kLine, Series::Style::kPoints, Series::Style::kSteps,
                           Series::Style::kBars}) {
    SCOPED_TRACE(static_cast<int>(style));
    Chart c;
    c.series = {MillionPoints(style)};
    const std::string auto_range = RenderSvg(c, 640, 360);
    EXPECT_LT(auto_range.size(), 400'000u);
    const std::vector<double> y_labels = YTickValues(auto_range);  // The extremes set the axis.
    ASSERT_FALSE(y_labels.empty());
    EXPECT_GE(*std::max_element(y_labels.begin(), y_labels.end()), 50);
    EXPECT_LE(*std::min_element(y_labels.begin(), y_labels.end()), -50);
    EXPECT_EQ(XmlProblems(auto_range), "");

    // With y in [−50, 50] the spike is at the plot's top (0) and the dip at its bottom.
    c.y_range = std::pair{-50.0, 50.0};
    const std::string svg = RenderSvg(c, 640, 360);
    const double plot_h = PlotHeight(svg);
    std::vector<double> ys;
    if (style == Series::Style::kPoints) {
      const std::regex cy_re("cy=\"([^\"]*)\"");
      for (auto it = std::sregex_iterator(svg.begin(), svg.end(), cy_re);
           it != std::sregex_iterator(); ++it) {
        ys.push_back(std::stod((*it)[1]));
      }
    } else if (style == Series::Style::kBars) {
      const std::regex bar_re(
          "<rect x=\"[^\"]*\" y=\"([^\"]*)\" width=\"[^\"]*\" height=\"([^\"]*)\"/>");
      for (auto it = std::sregex_iterator(svg.begin(), svg.end(), bar_re);
           it != std::sregex_iterator(); ++it) {
        ys.push_back(std::stod((*it)[1]));
        ys.push_back(std::stod((*it)[1]) + std::stod((*it)[2]));
      }
    } else {
      // The data path (the legend's swatch has no stroke-linejoin). Found without std::regex,
      // whose recursive matcher overflows the stack on a path this long under AddressSanitizer.
      std::string d;
      for (std::size_t at = svg.find("<path d=\""); at != std::string::npos; at = svg.find("<path d=\"", at + 1)) {
        const std::size_t begin = at + 9, end = svg.find('"', begin), close = svg.find('>', end);
        if (svg.substr(end, close - end).find("stroke-linejoin") != std::string::npos) {
          d = svg.substr(begin, end - begin);
          break;
        }
      }
      ASSERT_FALSE(d.empty());
      if (style == Series::Style::kSteps) {
        const std::regex v_re("V(-?[0-9.]+)");
        for (auto it = std::sregex_iterator(d.begin(), d.end(), v_re); it != std::sregex_iterator();
             ++it) {
          ys.push_back(std::stod((*it)[1]));
        }
      } else {
        const std::vector<double> xy = Numbers(d);
        for (std::size_t k = 1; k < xy.size(); k += 2) ys.push_back(xy[k]);
      }
    }
    ASSERT_FALSE(ys.empty());
    EXPECT_NEAR(*std::min_element(ys.begin(), ys.end()), 0, 0.11);
    EXPECT_NEAR(*std::max_element(ys.begin(), ys.end()), plot_h, 0.11);
    EXPECT_LT(svg.size(), 400'000u);
  }
}

// ----------------------------------------------------------------------------------------------
// Documents.

Document ExampleDocument() {
  std::mt19937_64 rng(42);
  Document doc("notereach example report: instrument & body models");
  doc.Paragraph(
      "This example exercises every element of the report writer with synthetic data shaped like "
      "the paper's figures.\n\nAll numbers below are synthetic.");

  doc.Heading("Learning curves (Fig. 6 style)");
  {
    Chart c{.title = "Average precision over 4 goals",
            .x_label = "samples explored",
            .y_label = "precision"};
    for (const auto& [name, rate] : std::vector<std::pair<std::string, double>>{
             {"UNIFORM-SAMPLING", 0.03}, {"COND-SAMPLING", 0.02}, {"NO ACTIVE LEARNING", 0.012}}) {
      Series s{.name = name};
      for (int n = 0; n <= 200; n += 2) {
        const double m = 1 - std::exp(-rate * n);
        s.x.push_back(n);
        s.y.push_back(m);
        s.lo.push_back(std::max(0.0, m - 0.1 * (1 - m) - 0.02));
        s.hi.push_back(std::min(1.0, m + 0.1 * (1 - m) + 0.02));
      }
      c.series.push_back(s);
    }
    c.y_range = std::pair{0.0, 1.0};
    c.hlines = {{0.6, "60 % precision"}};
    c.vlines = {{150, "plateau"}};
    doc.Figure(c, "Mean precision ± one standard deviation over 30 runs, per strategy.");
  }
  {
    std::vector<Chart> histograms;
    for (const auto& [name, mean] : std::vector<std::pair<std::string, double>>{
             {"UNIFORM-SAMPLING", 40}, {"COND-SAMPLING", 60}, {"NO ACTIVE LEARNING", 95}}) {
      std::normal_distribution<double> d(mean, 12);
      std::vector<double> counts(10, 0);
      for (int k = 0; k < 60; ++k) {
        const int bin = std::clamp(static_cast<int>(d(rng) / 20), 0, 9);
        counts[static_cast<std::size_t>(bin)] += 1;
      }
      Series s{.name = "", .style = Series::Style::kBars};
      for (int b = 0; b < 10; ++b) {
        s.x.push_back(10 + 20 * b);
        s.y.push_back(counts[static_cast<std::size_t>(b)]);
      }
      histograms.push_back(
          {.title = name, .x_label = "samples to 60 %", .y_label = "runs", .series = {s}});
    }
    doc.FigureGrid(histograms, 3, "Samples needed to reach 60 % precision (histograms, 60 runs).");
  }

  doc.Heading("Exploration on the keyboard (Fig. 7 style)");
  {
    std::vector<Chart> stages;
    const std::vector<std::string> notes = {"C", "D", "E", "F"};
    const std::vector<std::string> durations = {"0.5", "1"};
    for (const int samples : {20, 80, 200}) {
      Chart c{.title = "after " + std::to_string(samples) + " samples",
              .x_label = "x_K (m)",
              .y_label = "y_K (m)"};
      for (std::size_t col = 0; col < notes.size(); ++col) {
        for (std::size_t row = 0; row < durations.size(); ++row) {
          const double x0 = 0.05 * static_cast<double>(col), y0 = 0.06 * static_cast<double>(row);
          c.rects.push_back({x0, y0, x0 + 0.05, y0 + 0.06, notes[col] + ":" + durations[row],
                             (col + row) % 2 == 0 ? "#f3f5f8" : "#e4e9f0", ""});
        }
      }
      std::normal_distribution<double> spread(0, 0.05 * 20 / samples + 0.004);
      for (int g = 0; g < 4; ++g) {
        Series s{.name = "goal " + std::to_string(g + 1),
                 .style = Series::Style::kPoints,
                 .point_radius = 2.2};
        const double cx = 0.025 + 0.05 * g, cy = g % 2 == 0 ? 0.03 : 0.09;
        for (int k = 0; k < 40; ++k) {
          s.x.push_back(cx + spread(rng));
          s.y.push_back(cy + spread(rng));
        }
        c.series.push_back(s);
      }
      c.x_range = std::pair{0.0, 0.2};
      c.y_range = std::pair{0.0, 0.12};
      c.equal_aspect = true;
      stages.push_back(c);
    }
    doc.FigureGrid(stages, 3,
                   "Positions sampled from the instrument model for each goal, over the keys.", 400,
                   300);
  }

  doc.Heading("Reaching (Figs. 9 and 15 style)");
  {
    Chart c{.title = "Reaching error", .x_label = "error (mm)", .y_label = "reaches"};
    Series without{.name = "no body model", .style = Series::Style::kBars};
    Series with{.name = "with body model", .style = Series::Style::kBars};
    for (int b = 0; b < 12; ++b) {
      const double x = 1 + 2 * b;
      without.x.push_back(x);
      without.y.push_back(std::round(30 * std::exp(-std::pow((x - 11) / 6, 2))));
      with.x.push_back(x);
      with.y.push_back(std::round(60 * std::exp(-std::pow((x - 3) / 2.5, 2))));
    }
    c.series = {without, with};
    c.vlines = {{5, "5 mm controller tolerance"}};
    doc.Figure(c, "Distribution of reaching errors with and without the body model.");

    Chart s{.title = "Success rate per pair", .x_label = "reach A-B", .y_label = "success rate"};
    Series plain{.name = "uncorrected", .style = Series::Style::kBars};
    Series corrected{.name = "corrected", .style = Series::Style::kBars};
    const std::vector<double> p = {0.8, 0.35, 0.4, 0.85}, q = {0.9, 0.85, 0.8, 0.9};
    for (int k = 0; k < 4; ++k) {
      plain.x.push_back(k);
      plain.y.push_back(p[static_cast<std::size_t>(k)]);
      plain.lo.push_back(p[static_cast<std::size_t>(k)] - 0.08);
      plain.hi.push_back(p[static_cast<std::size_t>(k)] + 0.08);
      corrected.x.push_back(k);
      corrected.y.push_back(q[static_cast<std::size_t>(k)]);
      corrected.lo.push_back(q[static_cast<std::size_t>(k)] - 0.05);
      corrected.hi.push_back(std::min(1.0, q[static_cast<std::size_t>(k)] + 0.05));
      s.x_tick_labels.push_back({k, std::to_string(k + 1) + "-" + std::to_string((k + 1) % 4 + 1)});
    }
    s.series = {plain, corrected};
    s.y_range = std::pair{0.0, 1.0};
    doc.Figure(s, "Success rate per pairwise reach with 95 % intervals.", 640, 320);

    Chart t{.title = "Time to choose the next action",
            .x_label = "time (s)",
            .y_label = "candidates scored"};
    Series steps{.name = "anytime loop", .style = Series::Style::kSteps};
    for (int k = 0; k <= 30; ++k) {
      steps.x.push_back(0.01 * k);
      steps.y.push_back(std::floor(40 * std::sqrt(k)));
    }
    t.series = {steps};
    t.vlines = {{0.3, "T_max − t_c"}};
    doc.Figure(t, "Candidates scored as the time to choose elapses (steps).", 640, 280);
  }

  doc.Heading("Summary");
  doc.Table({"strategy", "runs", "median samples to 60 %", "final precision"},
            {{"UNIFORM-SAMPLING", "30", "41", FormatNumber(0.9321)},
             {"COND-SAMPLING", "30", "63", FormatNumber(0.9012)},
             {"NO ACTIVE LEARNING", "30", "97", FormatNumber(0.8377)},
             {"(failed run)", "1", FormatNumber(kNan), FormatNumber(kInf)}});
  doc.Preformatted("{\n  \"experiment\": \"fig6\",\n  \"runs\": 30,\n  \"seed\": 1\n}");
  return doc;
}

TEST(ReportDocument, ExampleIsSelfContained) {
  const std::string html = ExampleDocument().Html();
  EXPECT_EQ(XmlProblems(html), "");
  EXPECT_TRUE(XmllintAccepts(html, "example.html"));
  const std::size_t svgs = Count(html, "<svg xmlns=\"http://www.w3.org/2000/svg\"");
  EXPECT_EQ(svgs, 10u);
  EXPECT_EQ(Count(html, "http://"), svgs);  // Only the SVG namespace.
  EXPECT_EQ(Count(html, "xmlns=\"http://www.w3.org/2000/svg\""), svgs);
  const std::string lower = Lower(html);
  for (const char* forbidden : {"https://", "<script", "@import", "url(", "<link", "<img", "src=",
                                "@font-face", "<iframe", "<object", "javascript:", "//fonts"}) {
    EXPECT_EQ(lower.find(forbidden), std::string::npos) << forbidden;
  }
  EXPECT_EQ(lower.find("nan"), std::string::npos);
  EXPECT_EQ(lower.find("inf"), std::string::npos);
  EXPECT_NE(html.find("<style>"), std::string::npos);
  EXPECT_NE(html.find("@media print"), std::string::npos);
  EXPECT_NE(html.find("<meta charset=\"utf-8\"/>"), std::string::npos);
}

TEST(ReportDocument, StructureNumbersAndTables) {
  Document doc("T");
  doc.Heading("One");
  doc.Heading("Sub", 9);
  doc.Heading("Two", 0);
  doc.Paragraph("first\n\nsecond\n\n\n");
  doc.Table({"name", "value"}, {{"a", "1.5"}, {"b", "-2e-3"}, {"c", "12 %"}, {"d", "x1"}});
  doc.Figure(Chart{}, "first");
  doc.FigureGrid({Chart{}, Chart{}, Chart{}}, 99, "second");
  EXPECT_EQ(doc.num_figures(), 2);
  const std::string html = doc.Html();
  EXPECT_EQ(XmlProblems(html), "");
  EXPECT_NE(html.find("<h6 id=\"s2\">Sub</h6>"), std::string::npos);
  EXPECT_NE(html.find("<h2 id=\"s3\">Two</h2>"), std::string::npos);
  EXPECT_NE(html.find("<nav class=\"toc\">"), std::string::npos);
  EXPECT_NE(html.find("href=\"#s1\""), std::string::npos);
  EXPECT_NE(html.find("<p>first</p>"), std::string::npos);
  EXPECT_NE(html.find("<p>second</p>"), std::string::npos);
  EXPECT_EQ(Count(html, "<p>"), 3u);  // Two paragraphs and the contents' title.
  EXPECT_EQ(Count(html, "<td class=\"num\">"), 3u);
  EXPECT_NE(html.find("<td>x1</td>"), std::string::npos);
  EXPECT_NE(html.find("<b>Figure 1.</b> first"), std::string::npos);
  EXPECT_NE(html.find("<b>Figure 2.</b> second"), std::string::npos);
  EXPECT_NE(html.find("repeat(" + std::to_string(kMaxGridColumns) + ","), std::string::npos);
  EXPECT_THROW(doc.Table({"a", "b"}, {{"1", "2"}, {"3"}}), std::invalid_argument);

  Document single("S");
  single.Heading("Only");
  EXPECT_EQ(single.Html().find("<nav"), std::string::npos);
}

// ----------------------------------------------------------------------------------------------
// Writing.

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("report_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> Listing(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST(ReportWrite, WritesReplacesAndLeavesNoTemporary) {
  const fs::path dir = FreshDir("write");
  const fs::path target = dir / "report.html";
  Document big("big");
  big.Preformatted(std::string(100'000, 'x'));
  big.Write(target.string());
  EXPECT_EQ(ReadAll(target), big.Html());
  Document small("small");
  small.Write(target.string());
  EXPECT_EQ(ReadAll(target), small.Html());  // Replaced whole, not overwritten in place.
  EXPECT_EQ(Listing(dir), std::vector<std::string>{"report.html"});
}

TEST(ReportWrite, ReportsFailuresWithThePath) {
  const fs::path dir = FreshDir("fail");
  Document doc("d");
  const std::string missing = (dir / "no" / "such" / "dir" / "r.html").string();
  try {
    doc.Write(missing);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  // The target is a directory: the rename fails, the directory is untouched, nothing is left.
  const fs::path occupied = dir / "occupied";
  fs::create_directories(occupied / "inside");
  try {
    doc.Write(occupied.string());
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(occupied.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(occupied / "inside"));
  EXPECT_EQ(Listing(dir), std::vector<std::string>{"occupied"});
  EXPECT_THROW(doc.Write(""), std::runtime_error);
  EXPECT_THROW(doc.Write((dir / "").string()), std::runtime_error);
}

TEST(ReportWrite, ReadersNeverSeeAPartialFile) {
  const fs::path dir = FreshDir("atomic");
  const fs::path target = dir / "live.html";
  Document a("a");
  a.Preformatted(std::string(2'000'000, 'a'));
  Document b("b");
  b.Preformatted(std::string(3, 'b'));
  const std::string html_a = a.Html(), html_b = b.Html();
  a.Write(target.string());
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (int k = 0; k < 40; ++k) (k % 2 == 0 ? b : a).Write(target.string());
    done = true;
  });
  int reads = 0, torn = 0;
  while (!done || reads < 20) {
    const std::string seen = ReadAll(target);
    ++reads;
    if (seen != html_a && seen != html_b) ++torn;
    if (done && reads >= 20) break;
  }
  writer.join();
  EXPECT_EQ(torn, 0) << "of " << reads << " reads";
  EXPECT_EQ(Listing(dir), std::vector<std::string>{"live.html"});
}

// Writes the example report for a person to open: to $NOTEREACH_REPORT_EXAMPLE if set (e.g.
// /tmp/report_example.html), else into the test's temporary directory.
TEST(ReportExample, WritesTheExampleDocument) {
  const char* env = std::getenv("NOTEREACH_REPORT_EXAMPLE");
  const fs::path path = env != nullptr && *env != '\0'
                            ? fs::path(env)
                            : fs::path(::testing::TempDir()) / "report_example.html";
  const Document doc = ExampleDocument();
  doc.Write(path.string());
  const std::string html = ReadAll(path);
  EXPECT_EQ(html, doc.Html());
  EXPECT_EQ(XmlProblems(html), "");
  EXPECT_EQ(doc.num_figures(), 6);
}

}  // namespace
}  // namespace notereach::server::report
