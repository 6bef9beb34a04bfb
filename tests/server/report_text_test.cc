// Numbers and escaping (report_text.cc): FormatNumber, EscapeXml, and that no text or colour
// given to a chart or a document becomes markup.
#include "notereach/server/report.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "server/report_test_util.h"

namespace notereach::server::report {
namespace {

using testing::Count;
using testing::EveryStyleChart;
using testing::kEvil;
using testing::kInf;
using testing::kNan;
using testing::XmllintAccepts;
using testing::XmlProblems;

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

}  // namespace
}  // namespace notereach::server::report
