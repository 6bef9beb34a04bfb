// The marks of a chart as SVG: legend swatches, bands, lines and steps, points, bars, error bars,
// rects and markers, each decimated to what can be seen.
#include "notereach/server/report.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>

#include "report_internal.h"

namespace notereach::server::report {
using namespace internal;
namespace {

// ---------------------------------------------------------------------------------------------
// Look of the marks.

constexpr double kMinPointRadiusPx = 0.5;
constexpr double kMaxPointRadiusPx = 20;
/// Minimum font size for a rect's label; smaller labels are dropped.
constexpr double kMinRectLabelFontPx = 6;
/// Bars fill this fraction of the spacing between neighbouring x values.
constexpr double kBarGroupFraction = 0.8;
constexpr double kBandOpacity = 0.2;
constexpr double kPointOpacity = 0.75;
constexpr const char* kRectFill = "#eef1f5";
constexpr const char* kRectStroke = "#9aa5b1";
constexpr const char* kMarkerColor = "#444c56";

// ---------------------------------------------------------------------------------------------
// Series preparation.

// bad_prefix[k] = number of indices in [0, k) where `bad` holds.
std::vector<std::size_t> BadPrefix(std::size_t n, const std::function<bool(std::size_t)>& bad) {
  std::vector<std::size_t> prefix(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + (bad(i) ? 1 : 0);
  return prefix;
}

// Splits sorted good indices into runs without a bad index between neighbours.
std::vector<std::vector<std::size_t>> Runs(const std::vector<std::size_t>& keep,
                                           const std::vector<std::size_t>& bad_prefix) {
  std::vector<std::vector<std::size_t>> runs;
  for (const std::size_t i : keep) {
    if (bad_prefix[i + 1] != bad_prefix[i]) continue;  // i itself is bad.
    if (runs.empty() || bad_prefix[i] != bad_prefix[runs.back().back() + 1]) runs.emplace_back();
    runs.back().push_back(i);
  }
  return runs;
}

std::vector<std::size_t> Merge(std::vector<std::size_t> a, const std::vector<std::size_t>& b) {
  a.insert(a.end(), b.begin(), b.end());
  std::sort(a.begin(), a.end());
  a.erase(std::unique(a.begin(), a.end()), a.end());
  return a;
}

// Points to draw for a scatter: per-column extremes plus an even subsample, so both the envelope
// and the density survive.
std::vector<std::size_t> DecimatePoints(const Series& s, const Scale& sx, int columns) {
  std::vector<std::size_t> keep = DecimateMinMax(s.x, s.y, sx.lo, sx.hi, columns);
  std::vector<std::size_t> finite;
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    if (Finite(s.x[i]) && Finite(s.y[i])) finite.push_back(i);
  }
  if (finite.size() <= kMaxDrawnPointsPerSeries) return finite;
  const std::size_t stride =
      (finite.size() + kMaxDrawnPointsPerSeries - 1) / kMaxDrawnPointsPerSeries;
  std::vector<std::size_t> sample;
  for (std::size_t k = 0; k < finite.size(); k += stride) sample.push_back(finite[k]);
  return Merge(std::move(keep), sample);
}

void DrawErrorBars(Svg* svg, const Series& s, const std::vector<std::size_t>& keep,
                   const std::function<double(std::size_t)>& center_px, const Scale& sy,
                   double cap_px, const std::string& color) {
  std::string d;
  for (const std::size_t i : keep) {
    if (!Finite(s.lo[i]) || !Finite(s.hi[i])) continue;
    const double cx = center_px(i);
    const double y_lo = sy(s.lo[i]), y_hi = sy(s.hi[i]);
    d.append("M");
    AppendPx(&d, cx);
    d.append(" ");
    AppendPx(&d, y_lo);
    d.append("V");
    AppendPx(&d, y_hi);
    if (cap_px > 0) {
      for (const double yy : {y_lo, y_hi}) {
        d.append("M");
        AppendPx(&d, cx - cap_px);
        d.append(" ");
        AppendPx(&d, yy);
        d.append("H");
        AppendPx(&d, cx + cap_px);
      }
    }
  }
  if (d.empty()) return;
  *svg << "<path d=\"" << d << "\"";
  svg->Attr("fill", "none").Attr("stroke", color).Attr("stroke-width", 1.2);
  *svg << "/>\n";
}

}  // namespace

namespace internal {

void DrawSwatch(Svg* svg, const LegendEntry& e, double x, double y_mid) {
  const Series& s = *e.series;
  if (HasBand(s) && (s.style == Series::Style::kLine || s.style == Series::Style::kSteps)) {
    *svg << "<rect";
    svg->Attr("x", x)
        .Attr("y", y_mid - 5)
        .Attr("width", 18)
        .Attr("height", 10)
        .Attr("fill", e.color);
    svg->Attr("fill-opacity", kBandOpacity);
    *svg << "/>\n";
  }
  switch (s.style) {
    case Series::Style::kLine:
      svg->Line(x, y_mid, x + 18, y_mid, e.color, 2);
      break;
    case Series::Style::kSteps: {
      *svg << "<path d=\"M";
      AppendPx(&svg->out, x);
      *svg << " ";
      AppendPx(&svg->out, y_mid + 4);
      *svg << "H";
      AppendPx(&svg->out, x + 9);
      *svg << "V";
      AppendPx(&svg->out, y_mid - 4);
      *svg << "H";
      AppendPx(&svg->out, x + 18);
      *svg << "\"";
      svg->Attr("fill", "none").Attr("stroke", e.color).Attr("stroke-width", 2);
      *svg << "/>\n";
      break;
    }
    case Series::Style::kPoints:
      *svg << "<circle";
      svg->Attr("cx", x + 9).Attr("cy", y_mid).Attr("r", 3.5).Attr("fill", e.color);
      *svg << "/>\n";
      break;
    case Series::Style::kBars:
      *svg << "<rect";
      svg->Attr("x", x + 3)
          .Attr("y", y_mid - 6)
          .Attr("width", 12)
          .Attr("height", 12)
          .Attr("fill", e.color);
      *svg << "/>\n";
      break;
  }
}

void DrawBand(Svg* svg, const Series& s, const Scale& sx, const Scale& sy, int columns,
              const std::string& color) {
  const std::vector<std::size_t> keep = Merge(DecimateMinMax(s.x, s.lo, sx.lo, sx.hi, columns),
                                              DecimateMinMax(s.x, s.hi, sx.lo, sx.hi, columns));
  const auto bad = BadPrefix(s.x.size(), [&](std::size_t i) {
    return !Finite(s.x[i]) || !Finite(s.lo[i]) || !Finite(s.hi[i]);
  });
  std::string d;
  for (const auto& run : Runs(keep, bad)) {
    d.append("M");
    for (std::size_t k = 0; k < run.size(); ++k) {
      if (k == 1) d.append("L");
      if (k > 1) d.append(" ");
      AppendPx(&d, sx(s.x[run[k]]));
      d.append(" ");
      AppendPx(&d, sy(s.hi[run[k]]));
    }
    d.append(run.size() == 1 ? "L" : " ");
    for (std::size_t k = run.size(); k-- > 0;) {
      AppendPx(&d, sx(s.x[run[k]]));
      d.append(" ");
      AppendPx(&d, sy(s.lo[run[k]]));
      if (k > 0) d.append(" ");
    }
    d.append("Z");
  }
  if (d.empty()) return;
  *svg << "<path d=\"" << d << "\"";
  svg->Attr("fill", color).Attr("fill-opacity", kBandOpacity).Attr("stroke", "none");
  *svg << "/>\n";
}

void DrawLineOrSteps(Svg* svg, const Series& s, const Scale& sx, const Scale& sy, int columns,
                     const std::string& color) {
  const std::vector<std::size_t> keep = DecimateMinMax(s.x, s.y, sx.lo, sx.hi, columns);
  const auto bad =
      BadPrefix(s.x.size(), [&](std::size_t i) { return !Finite(s.x[i]) || !Finite(s.y[i]); });
  const bool steps = s.style == Series::Style::kSteps;
  std::string d;
  for (const auto& run : Runs(keep, bad)) {
    d.append("M");
    AppendPx(&d, sx(s.x[run[0]]));
    d.append(" ");
    AppendPx(&d, sy(s.y[run[0]]));
    if (run.size() == 1) {  // A lone point between gaps: a dot, so it is not lost.
      d.append("h0.1");
      continue;
    }
    for (std::size_t k = 1; k < run.size(); ++k) {
      if (steps) {
        d.append("H");
        AppendPx(&d, sx(s.x[run[k]]));
        d.append("V");
        AppendPx(&d, sy(s.y[run[k]]));
      } else {
        d.append(k == 1 ? "L" : " ");
        AppendPx(&d, sx(s.x[run[k]]));
        d.append(" ");
        AppendPx(&d, sy(s.y[run[k]]));
      }
    }
  }
  if (d.empty()) return;
  *svg << "<path d=\"" << d << "\"";
  svg->Attr("fill", "none").Attr("stroke", color).Attr("stroke-width", 1.8);
  *svg << " stroke-linejoin=\"round\" stroke-linecap=\"round\"/>\n";
}

void DrawPoints(Svg* svg, const Series& s, const Scale& sx, const Scale& sy, int columns,
                const std::string& color) {
  const double r = std::clamp(Finite(s.point_radius) ? s.point_radius : 2.0, kMinPointRadiusPx,
                              kMaxPointRadiusPx);
  const std::vector<std::size_t> keep = DecimatePoints(s, sx, columns);
  if (HasBand(s))
    DrawErrorBars(
        svg, s, keep, [&](std::size_t i) { return sx(s.x[i]); }, sy, 0, color);
  *svg << "<g";
  svg->Attr("fill", color).Attr("fill-opacity", kPointOpacity);
  *svg << ">\n";
  for (const std::size_t i : keep) {
    const double cx = sx(s.x[i]), cy = sy(s.y[i]);
    if (cx < -r || cx > sx.px + r || cy < -r || cy > sy.px + r) continue;  // Outside: clipped.
    *svg << "<circle";
    svg->Attr("cx", cx).Attr("cy", cy).Attr("r", r);
    *svg << "/>";
  }
  *svg << "\n</g>\n";
}

void DrawBars(Svg* svg, const Series& s, const Scale& sx, const Scale& sy, int columns,
              const std::string& color, double spacing, int group_index, int group_size) {
  const double bar_w = spacing * kBarGroupFraction / group_size;
  const double offset = (group_index - (group_size - 1) * 0.5) * bar_w;
  const double base = sy(std::clamp(0.0, sy.lo, sy.hi));
  const std::vector<std::size_t> keep = DecimateMinMax(s.x, s.y, sx.lo, sx.hi, columns);
  *svg << "<g";
  svg->Attr("fill", color);
  *svg << ">\n";
  for (const std::size_t i : keep) {
    const double x0 = sx(s.x[i] + offset - bar_w * 0.5), x1 = sx(s.x[i] + offset + bar_w * 0.5);
    const double w = std::max(1.0, x1 - x0);
    const double top = sy(s.y[i]);
    *svg << "<rect";
    svg->Attr("x", x0)
        .Attr("y", std::min(top, base))
        .Attr("width", w)
        .Attr("height", std::abs(top - base));
    *svg << "/>";
  }
  *svg << "\n</g>\n";
  if (HasBand(s)) {
    const double cap = std::min(8.0, std::max(0.0, (sx(bar_w) - sx(0)) * 0.25));
    DrawErrorBars(
        svg, s, keep, [&](std::size_t i) { return sx(s.x[i] + offset); }, sy, cap, kTextColor);
  }
}

void DrawRects(Svg* svg, const std::vector<Rect>& rects, const Scale& sx, const Scale& sy) {
  for (const Rect& r : rects) {
    if (!Finite(r.x0) || !Finite(r.x1) || !Finite(r.y0) || !Finite(r.y1)) continue;
    const double xa = sx(std::min(r.x0, r.x1)), xb = sx(std::max(r.x0, r.x1));
    const double ya = sy(std::max(r.y0, r.y1)), yb = sy(std::min(r.y0, r.y1));
    *svg << "<rect";
    svg->Attr("x", xa).Attr("y", ya).Attr("width", xb - xa).Attr("height", yb - ya);
    svg->Attr("fill", ColorOr(r.fill, kRectFill)).Attr("stroke", ColorOr(r.stroke, kRectStroke));
    *svg << " stroke-width=\"1\"/>\n";
    if (r.label.empty()) continue;
    const double w = xb - xa, h = yb - ya;
    const double font =
        std::min({kTickFontPx * 1.0,
                  w * 0.9 / (static_cast<double>(Utf8Length(r.label)) * kCharWidthEm), h * 0.7});
    if (!(font >= kMinRectLabelFontPx)) continue;
    svg->Text((xa + xb) * 0.5, (ya + yb) * 0.5 + font * 0.35, r.label, font, "middle",
              std::string(" fill=\"") + kMutedColor + "\"");
  }
}

void DrawMarkers(Svg* svg, const Chart& chart, const Scale& sx, const Scale& sy) {
  const std::string halo = std::string(" fill=\"") + kMarkerColor +
                           "\" stroke=\"#fff\" stroke-width=\"3\" paint-order=\"stroke\"";
  for (const auto& [value, label] : chart.vlines) {
    if (!Finite(value)) continue;
    const double x = sx(value);
    if (x < 0 || x > sx.px) continue;
    svg->Line(x, 0, x, sy.px, kMarkerColor, 1.2, " stroke-dasharray=\"5 3\"");
    if (label.empty()) continue;
    const bool right_side = x + TextWidthPx(label, kTickFontPx) + 6 <= sx.px;
    svg->Text(right_side ? x + 4 : x - 4, kTickFontPx + 4, label, kTickFontPx,
              right_side ? "start" : "end", halo);
  }
  for (const auto& [value, label] : chart.hlines) {
    if (!Finite(value)) continue;
    const double y = sy(value);
    if (y < 0 || y > sy.px) continue;
    svg->Line(0, y, sx.px, y, kMarkerColor, 1.2, " stroke-dasharray=\"5 3\"");
    if (label.empty()) continue;
    const bool above = y - kTickFontPx - 4 >= 0;
    svg->Text(sx.px - 4, above ? y - 4 : y + kTickFontPx + 2, label, kTickFontPx, "end", halo);
  }
}

}  // namespace internal

// ---------------------------------------------------------------------------------------------
// Decimation.

std::vector<std::size_t> DecimateMinMax(std::span<const double> x, std::span<const double> y,
                                        double x_lo, double x_hi, int columns) {
  if (x.size() != y.size()) {
    throw std::invalid_argument("report: DecimateMinMax needs as many x as y, got " +
                                std::to_string(x.size()) + " and " + std::to_string(y.size()));
  }
  std::vector<std::size_t> finite;
  bool non_decreasing = true;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!Finite(x[i]) || !Finite(y[i])) continue;
    if (!finite.empty() && x[i] < x[finite.back()]) non_decreasing = false;
    finite.push_back(i);
  }
  if (finite.size() <= kMaxDrawnPointsPerSeries) return finite;

  const std::size_t n_columns = static_cast<std::size_t>(std::clamp(columns, 1, kMaxChartPx));
  const bool by_x = non_decreasing && Finite(x_lo) && Finite(x_hi) && x_hi > x_lo;
  constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
  struct Bucket {
    std::size_t first = kNone, last = kNone, min = kNone, max = kNone;
  };
  std::vector<Bucket> buckets(n_columns);
  const double max_column = static_cast<double>(n_columns - 1);
  for (std::size_t rank = 0; rank < finite.size(); ++rank) {
    const std::size_t i = finite[rank];
    std::size_t b = 0;
    if (by_x) {
      const double t = (x[i] * 0.5 - x_lo * 0.5) / (x_hi * 0.5 - x_lo * 0.5);
      b = static_cast<std::size_t>(
          std::clamp(std::floor(t * static_cast<double>(n_columns)), 0.0, max_column));
    } else {
      b = rank * n_columns / finite.size();
    }
    Bucket& k = buckets[b];
    if (k.first == kNone) k.first = k.min = k.max = i;
    k.last = i;
    if (y[i] < y[k.min]) k.min = i;
    if (y[i] > y[k.max]) k.max = i;
  }
  std::vector<std::size_t> keep;
  keep.reserve(4 * n_columns);
  for (const Bucket& k : buckets) {
    if (k.first == kNone) continue;
    keep.insert(keep.end(), {k.first, k.min, k.max, k.last});
  }
  std::sort(keep.begin(), keep.end());
  keep.erase(std::unique(keep.begin(), keep.end()), keep.end());
  return keep;
}

}  // namespace notereach::server::report
