// A chart as SVG (RenderSvg): the data's extent, ranges and ticks, the layout of title, legend and
// axes, and the order in which the marks (report_draw.cc) are drawn.
#include "notereach/server/report.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "report_internal.h"

namespace notereach::server::report {
using namespace internal;
namespace {

// ---------------------------------------------------------------------------------------------
// Limits and look.

constexpr double kInf = std::numeric_limits<double>::infinity();
/// A range narrower than this fraction of its magnitude is treated as a single value.
constexpr double kDegenerateRelativeSpan = 1e-12;
/// A range narrower than this (absolute) is treated as a single value (avoids subnormal steps).
constexpr double kDegenerateAbsoluteSpan = 1e-295;
/// A degenerate range around a value smaller than this is widened to ±1 instead of ±10%.
constexpr double kMinWidenedMagnitude = 1e-280;
constexpr int kLabelFontPx = 12;
constexpr int kTitleFontPx = 14;
constexpr int kLegendFontPx = 11;
constexpr int kMaxLegendRows = 4;
constexpr double kTickLengthPx = 4;
constexpr double kMinPlotPx = 24;
/// Approximate pixels between ticks on each axis.
constexpr double kXTickSpacingPx = 80;
constexpr double kYTickSpacingPx = 48;
/// Automatic ranges of charts with points or bars leave this fraction of the span free beyond
/// the data (never below a bar's baseline at 0).
constexpr double kAutoRangePadding = 0.03;

// Okabe–Ito colour-blind-safe palette (yellow last: weak on white).
constexpr std::array<const char*, 8> kPalette = {"#0072b2", "#d55e00", "#009e73", "#cc79a7",
                                                 "#e69f00", "#56b4e9", "#000000", "#f0e442"};
constexpr const char* kGridColor = "#e6e9ed";
constexpr const char* kAxisColor = "#6e7781";
constexpr const char* kFontFamily =
    "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', Arial, sans-serif";

// ---------------------------------------------------------------------------------------------
// Axes.

struct Bounds {
  double lo = kInf, hi = -kInf;
  void Add(double v) {
    if (!Finite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return lo > hi; }
};

int TickTarget(double length_px, double spacing_px) {
  return std::clamp(static_cast<int>(std::lround(length_px / spacing_px)) + 1, 2, kMaxTicks);
}

// The data's extent widened to nice ticks. `pad_lo`/`pad_hi` first add kAutoRangePadding of the
// span on that side (for marks with a size, which would otherwise touch the frame).
std::pair<double, double> AutoRange(const Bounds& b, int target, bool pad_lo, bool pad_hi) {
  if (b.empty()) return {0, 1};
  const double pad = (b.hi * 0.5 - b.lo * 0.5) * 2 * kAutoRangePadding;
  const double lo = pad_lo && Finite(b.lo - pad) ? b.lo - pad : b.lo;
  const double hi = pad_hi && Finite(b.hi + pad) ? b.hi + pad : b.hi;
  const std::vector<double> ticks = NiceTicks(lo, hi, target);
  return {ticks.front(), ticks.back()};
}

void CheckRange(const std::optional<std::pair<double, double>>& r, const char* which) {
  if (!r) return;
  if (!Finite(r->first) || !Finite(r->second) || !(r->first < r->second)) {
    throw std::invalid_argument(
        std::string("report: ") + which + " must be finite and increasing, got [" +
        FormatNumber(r->first, 6) + ", " + FormatNumber(r->second, 6) + "]");
  }
}

// Widens the range [lo, hi] about its centre to `span` (if larger).
void WidenTo(double* lo, double* hi, double span) {
  const double mid = *lo * 0.5 + *hi * 0.5;
  if (!(span > *hi - *lo) || !Finite(span)) return;
  *lo = mid - span * 0.5;
  *hi = mid + span * 0.5;
}

struct Tick {
  double value;
  std::string label;
};

std::vector<Tick> MakeTicks(double lo, double hi, int target) {
  std::vector<double> values = NiceTicks(lo, hi, target);
  const double step = values.size() >= 2 ? values[1] - values[0] : 0;
  const double magnitude = std::max(std::abs(lo), std::abs(hi));
  const double eps = (hi * 0.5 - lo * 0.5) * 2e-9;
  std::vector<Tick> ticks;
  for (const double v : values) {
    if (v < lo - eps || v > hi + eps) continue;
    ticks.push_back({v, FormatTick(v, step, magnitude)});
  }
  return ticks;
}

void ValidateSeries(const Series& s) {
  if (s.x.size() != s.y.size()) {
    throw std::invalid_argument("report: series '" + s.name + "' has " +
                                std::to_string(s.x.size()) + " x values but " +
                                std::to_string(s.y.size()) + " y values");
  }
  if (s.lo.size() != s.hi.size() || (!s.lo.empty() && s.lo.size() != s.x.size())) {
    throw std::invalid_argument(
        "report: series '" + s.name + "' band has " + std::to_string(s.lo.size()) + " lo and " +
        std::to_string(s.hi.size()) + " hi values for " + std::to_string(s.x.size()) + " points");
  }
}

// Spacing of neighbouring distinct x values of all bar series (data units).
double BarSpacing(const Chart& chart) {
  std::vector<double> xs;
  for (const Series& s : chart.series) {
    if (s.style != Series::Style::kBars) continue;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (Finite(s.x[i]) && Finite(s.y[i])) xs.push_back(s.x[i]);
    }
  }
  std::sort(xs.begin(), xs.end());
  xs.erase(std::unique(xs.begin(), xs.end()), xs.end());
  double spacing = kInf;
  for (std::size_t i = 1; i < xs.size(); ++i) spacing = std::min(spacing, xs[i] - xs[i - 1]);
  if (!Finite(spacing) || !(spacing > 0)) spacing = 1;
  return spacing;
}

struct Layout {
  double width = 0, height = 0;
  double left = 0, right = 0, top = 0, bottom = 0;
};

}  // namespace

// ---------------------------------------------------------------------------------------------
// Ticks.

std::vector<double> NiceTicks(double lo, double hi, int target_count) {
  if (!Finite(lo) || !Finite(hi)) return {};
  if (lo > hi) std::swap(lo, hi);
  const int target = std::clamp(target_count, 2, kMaxTicks);
  const double mid = lo * 0.5 + hi * 0.5;
  const double magnitude = std::max(std::abs(lo), std::abs(hi));
  if (hi - lo <= magnitude * kDegenerateRelativeSpan || hi - lo < kDegenerateAbsoluteSpan) {
    const double half = std::abs(mid) >= kMinWidenedMagnitude ? std::abs(mid) * 0.1 : 1.0;
    lo = mid - half;
    hi = mid + half;
  }
  // hi − lo may overflow; halves do not.
  const double raw_step = (hi * 0.5 - lo * 0.5) / (target - 1) * 2;
  const double exp10 = std::floor(std::log10(raw_step));
  std::vector<double> best;
  double best_error = kInf;
  for (const double e : {exp10 - 1, exp10, exp10 + 1}) {
    for (const double mantissa : {1.0, 2.0, 5.0}) {
      const double step = mantissa * std::pow(10.0, e);
      if (!Finite(step) || !(step > 0)) continue;
      double first = std::floor(lo / step), last = std::ceil(hi / step);
      // Snap away rounding noise: a tick within 1e-9 steps of lo (hi) is lo (hi).
      if ((first + 1) * step - lo <= step * 1e-9) first += 1;
      if (hi - (last - 1) * step <= step * 1e-9) last -= 1;
      const double count = last - first + 1;
      if (!(count >= 2) || count > kMaxTicks + 1) continue;
      const double front = first * step, back = last * step;
      if (!Finite(front) || !Finite(back)) continue;
      const double error = std::abs(count - target);
      if (error >= best_error) continue;
      best_error = error;
      best.clear();
      const int n = static_cast<int>(count);
      for (int k = 0; k < n; ++k) {
        double v = (first + k) * step;
        if (std::abs(v) < step * 1e-9) v = 0;
        best.push_back(v);
      }
      best.front() = std::min(best.front(), lo);
      best.back() = std::max(best.back(), hi);
    }
  }
  if (best.empty()) return {lo, hi};
  return best;
}

// ---------------------------------------------------------------------------------------------
// Charts.

std::string RenderSvg(const Chart& chart, int width_px, int height_px) {
  for (const Series& s : chart.series) ValidateSeries(s);
  CheckRange(chart.x_range, "x_range");
  CheckRange(chart.y_range, "y_range");

  Layout L;
  L.width = std::clamp(width_px, kMinChartPx, kMaxChartPx);
  L.height = std::clamp(height_px, kMinChartPx, kMaxChartPx);

  // Data extent.
  const double bar_spacing = BarSpacing(chart);
  int num_bar_series = 0;
  Bounds bx, by;
  bool has_data = false;
  for (const Series& s : chart.series) {
    const bool bars = s.style == Series::Style::kBars;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!Finite(s.x[i])) continue;
      const bool y_ok = Finite(s.y[i]);
      const bool band_ok = HasBand(s) && (Finite(s.lo[i]) || Finite(s.hi[i]));
      if (!y_ok && !band_ok) continue;
      has_data = true;
      if (bars) {
        bx.Add(s.x[i] - bar_spacing * 0.5);
        bx.Add(s.x[i] + bar_spacing * 0.5);
        by.Add(0);
      } else {
        bx.Add(s.x[i]);
      }
      if (y_ok) by.Add(s.y[i]);
      if (HasBand(s)) {
        by.Add(s.lo[i]);
        by.Add(s.hi[i]);
      }
    }
    if (bars) ++num_bar_series;
  }
  for (const Rect& r : chart.rects) {
    if (!Finite(r.x0) || !Finite(r.x1) || !Finite(r.y0) || !Finite(r.y1)) continue;
    has_data = true;
    bx.Add(r.x0);
    bx.Add(r.x1);
    by.Add(r.y0);
    by.Add(r.y1);
  }
  for (const auto& v : chart.vlines) bx.Add(v.first);
  for (const auto& h : chart.hlines) by.Add(h.first);
  for (const auto& t : chart.x_tick_labels) bx.Add(t.first);

  // Legend rows, laid out over the full width so they do not depend on the plot's margins.
  const double pad = 8;
  std::vector<LegendEntry> legend;
  {
    std::size_t palette_index = 0;
    double x = pad;
    int row = 0;
    // At most a quarter of the height goes to the legend.
    const int max_rows = std::clamp(static_cast<int>(L.height * 0.25 / 16), 1, kMaxLegendRows);
    for (const Series& s : chart.series) {
      const std::string color = ColorOr(s.color, kPalette[palette_index % kPalette.size()]);
      ++palette_index;
      if (s.name.empty() || !has_data) continue;
      const std::string label =
          Ellipsize(s.name, CharsThatFit(L.width - 2 * pad - 24, kLegendFontPx));
      const double w = 24 + TextWidthPx(label, kLegendFontPx) + 14;
      if (x > pad && x + w > L.width - pad) {
        ++row;
        x = pad;
      }
      if (row >= max_rows) break;
      legend.push_back({&s, color, label, x, row});
      x += w;
    }
  }
  const int legend_rows = legend.empty() ? 0 : legend.back().row + 1;
  const double title_h = chart.title.empty() ? 0 : kTitleFontPx + 8;
  L.top = pad + title_h + legend_rows * 16.0 + (legend_rows > 0 ? 4 : 0) + 4;
  L.bottom = kTickLengthPx + 4 + kTickFontPx + 6 + (chart.x_label.empty() ? 0 : kLabelFontPx + 8);
  L.right = 16;
  const double plot_h = std::max(kMinPlotPx, L.height - L.top - L.bottom);

  // Ranges, ticks and the left margin (which depends on the y tick labels).
  const auto x_target_for = [](double px) { return TickTarget(px, kXTickSpacingPx); };
  const int y_target = TickTarget(plot_h, kYTickSpacingPx);
  bool has_points = false;
  for (const Series& s : chart.series) has_points = has_points || s.style == Series::Style::kPoints;
  const bool pad_y = has_points || num_bar_series > 0;
  const bool bars_from_zero = num_bar_series > 0 && !by.empty();
  const auto [y_lo0, y_hi0] =
      chart.y_range ? *chart.y_range
                    : AutoRange(by, y_target, pad_y && !(bars_from_zero && by.lo == 0),
                                pad_y && !(bars_from_zero && by.hi == 0));
  double y_lo = y_lo0, y_hi = y_hi0;
  std::vector<Tick> y_ticks;
  const auto left_margin = [&]() {
    double widest = 0;
    for (const Tick& t : y_ticks) widest = std::max(widest, TextWidthPx(t.label, kTickFontPx));
    return pad + (chart.y_label.empty() ? 0 : kLabelFontPx + 8) + widest + kTickLengthPx + 4;
  };
  y_ticks = MakeTicks(y_lo, y_hi, y_target);
  L.left = left_margin();
  double plot_w = std::max(kMinPlotPx, L.width - L.left - L.right);
  const auto [x_lo0, x_hi0] =
      chart.x_range ? *chart.x_range : AutoRange(bx, x_target_for(plot_w), has_points, has_points);
  double x_lo = x_lo0, x_hi = x_hi0;
  if (chart.equal_aspect) {
    for (int pass = 0; pass < 2; ++pass) {
      x_lo = x_lo0, x_hi = x_hi0, y_lo = y_lo0, y_hi = y_hi0;
      const double per_x = plot_w / (x_hi * 0.5 - x_lo * 0.5) * 0.5;
      const double per_y = plot_h / (y_hi * 0.5 - y_lo * 0.5) * 0.5;
      if (per_x > per_y) {
        WidenTo(&x_lo, &x_hi, plot_w / per_y);
      } else {
        WidenTo(&y_lo, &y_hi, plot_h / per_x);
      }
      y_ticks = MakeTicks(y_lo, y_hi, y_target);
      if (pass == 0) {
        L.left = left_margin();
        plot_w = std::max(kMinPlotPx, L.width - L.left - L.right);
      }
    }
  }
  L.right = L.width - L.left - plot_w;
  const Scale sx{x_lo, x_hi, plot_w, false};
  const Scale sy{y_lo, y_hi, plot_h, true};
  const int columns = std::max(1, static_cast<int>(plot_w));

  std::vector<Tick> x_ticks;
  if (chart.x_tick_labels.empty()) {
    x_ticks = MakeTicks(x_lo, x_hi, x_target_for(plot_w));
  } else {
    for (const auto& [v, label] : chart.x_tick_labels) {
      if (Finite(v) && v >= x_lo && v <= x_hi) x_ticks.push_back({v, label});
    }
  }

  Svg svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\"";
  svg.Attr("width", L.width).Attr("height", L.height);
  svg << " viewBox=\"0 0 " << Px(L.width) << " " << Px(L.height) << "\"";
  svg.Attr("font-family", kFontFamily).Attr("fill", kTextColor).Attr("role", "img");
  svg.Attr("aria-label", chart.title.empty() ? std::string("chart") : chart.title);
  svg << ">\n";
  if (!chart.title.empty()) svg << "<title>" << EscapeXml(chart.title) << "</title>\n";
  svg << "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  if (!chart.title.empty()) {
    const std::string title = Ellipsize(chart.title, CharsThatFit(L.width - 2 * pad, kTitleFontPx));
    svg.Text(pad, pad + kTitleFontPx, title, kTitleFontPx, "start", " font-weight=\"600\"");
  }
  for (const LegendEntry& e : legend) {
    const double y_mid = pad + title_h + e.row * 16.0 + 8;
    DrawSwatch(&svg, e, e.x, y_mid);
    svg.Text(e.x + 24, y_mid + kLegendFontPx * 0.35, e.label, kLegendFontPx, "start");
  }

  // Plot area: a nested viewport, which clips whatever lies outside the ranges.
  svg << "<svg";
  svg.Attr("x", L.left).Attr("y", L.top).Attr("width", plot_w).Attr("height", plot_h);
  svg << " viewBox=\"0 0 " << Px(plot_w) << " " << Px(plot_h) << "\" overflow=\"hidden\">\n";
  if (has_data) {
    svg << "<g>\n";
    for (const Tick& t : y_ticks) svg.Line(0, sy(t.value), plot_w, sy(t.value), kGridColor, 1);
    for (const Tick& t : x_ticks) svg.Line(sx(t.value), 0, sx(t.value), plot_h, kGridColor, 1);
    svg << "</g>\n";
    DrawRects(&svg, chart.rects, sx, sy);
    std::vector<std::string> colors;
    for (std::size_t k = 0; k < chart.series.size(); ++k) {
      colors.push_back(ColorOr(chart.series[k].color, kPalette[k % kPalette.size()]));
    }
    // Bands first, so no series hides under another's band.
    for (std::size_t k = 0; k < chart.series.size(); ++k) {
      const Series& s = chart.series[k];
      if (HasBand(s) && (s.style == Series::Style::kLine || s.style == Series::Style::kSteps)) {
        DrawBand(&svg, s, sx, sy, columns, colors[k]);
      }
    }
    int bar_index = 0;
    for (std::size_t k = 0; k < chart.series.size(); ++k) {
      const Series& s = chart.series[k];
      if (s.style != Series::Style::kBars) continue;
      DrawBars(&svg, s, sx, sy, columns, colors[k], bar_spacing, bar_index++, num_bar_series);
    }
    for (std::size_t k = 0; k < chart.series.size(); ++k) {
      const Series& s = chart.series[k];
      if (s.style == Series::Style::kLine || s.style == Series::Style::kSteps) {
        DrawLineOrSteps(&svg, s, sx, sy, columns, colors[k]);
      }
    }
    for (std::size_t k = 0; k < chart.series.size(); ++k) {
      const Series& s = chart.series[k];
      if (s.style == Series::Style::kPoints) DrawPoints(&svg, s, sx, sy, columns, colors[k]);
    }
    DrawMarkers(&svg, chart, sx, sy);
  } else {
    svg.Text(plot_w * 0.5, plot_h * 0.5, "no data", kLabelFontPx, "middle",
             std::string(" fill=\"") + kMutedColor + "\" font-style=\"italic\"");
  }
  svg << "</svg>\n";

  // Frame, ticks and labels.
  svg << "<rect";
  svg.Attr("x", L.left).Attr("y", L.top).Attr("width", plot_w).Attr("height", plot_h);
  svg << " fill=\"none\" stroke=\"" << kAxisColor << "\" stroke-width=\"1\"/>\n";
  if (has_data) {
    const double x_axis_y = L.top + plot_h;
    double widest_x = 0;
    for (const Tick& t : x_ticks) widest_x = std::max(widest_x, TextWidthPx(t.label, kTickFontPx));
    const double spacing =
        x_ticks.size() >= 2 ? std::abs(sx(x_ticks[1].value) - sx(x_ticks[0].value)) : plot_w;
    const std::size_t every =
        spacing > 0 ? std::max<std::size_t>(
                          1, static_cast<std::size_t>(std::ceil((widest_x + 6) / spacing)))
                    : 1;
    for (std::size_t k = 0; k < x_ticks.size(); ++k) {
      const double x = L.left + sx(x_ticks[k].value);
      svg.Line(x, x_axis_y, x, x_axis_y + kTickLengthPx, kAxisColor, 1);
      if (k % every == 0) {
        svg.Text(x, x_axis_y + kTickLengthPx + 2 + kTickFontPx, x_ticks[k].label, kTickFontPx,
                 "middle");
      }
    }
    for (const Tick& t : y_ticks) {
      const double y = L.top + sy(t.value);
      svg.Line(L.left - kTickLengthPx, y, L.left, y, kAxisColor, 1);
      svg.Text(L.left - kTickLengthPx - 3, y + kTickFontPx * 0.35, t.label, kTickFontPx, "end");
    }
  }
  if (!chart.x_label.empty()) {
    const std::string label = Ellipsize(chart.x_label, CharsThatFit(plot_w, kLabelFontPx));
    svg.Text(L.left + plot_w * 0.5, L.height - 6, label, kLabelFontPx, "middle");
  }
  if (!chart.y_label.empty()) {
    const std::string label = Ellipsize(chart.y_label, CharsThatFit(plot_h, kLabelFontPx));
    const double x = pad + kLabelFontPx - 2, y = L.top + plot_h * 0.5;
    svg.Text(x, y, label, kLabelFontPx, "middle",
             " transform=\"rotate(-90 " + Px(x) + " " + Px(y) + ")\"");
  }
  svg << "</svg>\n";
  return std::move(svg.out);
}

}  // namespace notereach::server::report
