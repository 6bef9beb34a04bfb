// Decimation (report_draw.cc): DecimateMinMax and million-point series drawn in bounded size.
#include "notereach/server/report.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "server/report_test_util.h"

namespace notereach::server::report {
namespace {

using testing::kInf;
using testing::kNan;
using testing::XmlProblems;
using testing::YTickValues;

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

}  // namespace
}  // namespace notereach::server::report
