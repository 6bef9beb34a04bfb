// RenderSvg and NiceTicks (report_chart.cc), and the XML checker the report tests rely on.
#include "notereach/server/report.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <regex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "server/report_test_util.h"

namespace notereach::server::report {
namespace {

using testing::Count;
using testing::EveryStyleChart;
using testing::kInf;
using testing::kNan;
using testing::Lower;
using testing::XmllintAccepts;
using testing::XmlProblems;
using testing::YTickValues;

TEST(ReportXmlChecker, RejectsMalformedInput) {
  EXPECT_EQ(XmlProblems("<svg><g/></svg>"), "");
  EXPECT_NE(XmlProblems("<svg><g></svg>"), "");
  EXPECT_NE(XmlProblems("<svg>a < b</svg>"), "");
  EXPECT_NE(XmlProblems("<svg x=\"1\" x=\"2\"/>"), "");
  EXPECT_NE(XmlProblems("<svg x=1/>"), "");
  EXPECT_NE(XmlProblems("<svg>&nbsp;</svg>"), "");
  EXPECT_NE(XmlProblems("<svg/><svg/>"), "");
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

}  // namespace
}  // namespace notereach::server::report
