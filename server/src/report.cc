#include "notereach/server/report.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <stdexcept>
#include <system_error>
#include <thread>

namespace notereach::server::report {
namespace {

// ---------------------------------------------------------------------------------------------
// Limits and look.

constexpr double kInf = std::numeric_limits<double>::infinity();
/// Pixel coordinates are clamped to ±this, so far-off data never prints huge or infinite numbers.
constexpr double kMaxPixelCoordinate = 1e6;
constexpr double kMinPointRadiusPx = 0.5;
constexpr double kMaxPointRadiusPx = 20;
/// A range narrower than this fraction of its magnitude is treated as a single value.
constexpr double kDegenerateRelativeSpan = 1e-12;
/// A range narrower than this (absolute) is treated as a single value (avoids subnormal steps).
constexpr double kDegenerateAbsoluteSpan = 1e-295;
/// A degenerate range around a value smaller than this is widened to ±1 instead of ±10%.
constexpr double kMinWidenedMagnitude = 1e-280;
/// Rough advance of one character, as a fraction of the font size (for layout estimates).
constexpr double kCharWidthEm = 0.6;
constexpr int kTickFontPx = 11;
constexpr int kLabelFontPx = 12;
constexpr int kTitleFontPx = 14;
constexpr int kLegendFontPx = 11;
constexpr int kMaxLegendRows = 4;
constexpr double kTickLengthPx = 4;
constexpr double kMinPlotPx = 24;
/// Approximate pixels between ticks on each axis.
constexpr double kXTickSpacingPx = 80;
constexpr double kYTickSpacingPx = 48;
/// Minimum font size for a rect's label; smaller labels are dropped.
constexpr double kMinRectLabelFontPx = 6;
/// Bars fill this fraction of the spacing between neighbouring x values.
constexpr double kBarGroupFraction = 0.8;
constexpr double kBandOpacity = 0.2;
/// Automatic ranges of charts with points or bars leave this fraction of the span free beyond
/// the data (never below a bar's baseline at 0).
constexpr double kAutoRangePadding = 0.03;
constexpr double kPointOpacity = 0.75;
constexpr std::size_t kMaxColorChars = 64;
constexpr std::size_t kMaxUniqueNameAttempts = 16;

// Okabe–Ito colour-blind-safe palette (yellow last: weak on white).
constexpr std::array<const char*, 8> kPalette = {"#0072b2", "#d55e00", "#009e73", "#cc79a7",
                                                 "#e69f00", "#56b4e9", "#000000", "#f0e442"};
constexpr const char* kRectFill = "#eef1f5";
constexpr const char* kRectStroke = "#9aa5b1";
constexpr const char* kTextColor = "#1b1f24";
constexpr const char* kMutedColor = "#57606a";
constexpr const char* kGridColor = "#e6e9ed";
constexpr const char* kAxisColor = "#6e7781";
constexpr const char* kMarkerColor = "#444c56";
constexpr const char* kFontFamily =
    "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', Arial, sans-serif";

bool Finite(double v) { return std::isfinite(v); }

// ---------------------------------------------------------------------------------------------
// Text helpers.

bool IsContinuation(unsigned char c) { return (c & 0xC0) == 0x80; }

std::size_t Utf8Length(std::string_view s) {
  std::size_t n = 0;
  for (const char c : s) n += IsContinuation(static_cast<unsigned char>(c)) ? 0 : 1;
  return n;
}

// At most `max_chars` code points of s, with "…" if cut.
std::string Ellipsize(std::string_view s, std::size_t max_chars) {
  if (Utf8Length(s) <= max_chars) return std::string(s);
  if (max_chars == 0) return "";
  std::size_t kept = 0, i = 0;
  while (i < s.size()) {
    if (!IsContinuation(static_cast<unsigned char>(s[i]))) {
      if (kept == max_chars - 1) break;
      ++kept;
    }
    ++i;
  }
  return std::string(s.substr(0, i)) + "\u2026";
}

double TextWidthPx(std::string_view s, double font_px) {
  return static_cast<double>(Utf8Length(s)) * font_px * kCharWidthEm;
}

std::size_t CharsThatFit(double width_px, double font_px) {
  const double n = std::floor(width_px / (font_px * kCharWidthEm));
  return n <= 0 ? 0 : static_cast<std::size_t>(n);
}

// A CSS colour we accept verbatim: #hex, a plain name, or rgb()/rgba()/hsl()/hsla() of numbers.
// Anything else (url(...), var(...), quotes) is refused, so user text cannot reach another host.
bool IsSafeColor(std::string_view c) {
  if (c.empty() || c.size() > kMaxColorChars) return false;
  const auto is_hex = [](char ch) { return std::isxdigit(static_cast<unsigned char>(ch)) != 0; };
  const auto is_alpha = [](char ch) { return std::isalpha(static_cast<unsigned char>(ch)) != 0; };
  if (c[0] == '#') {
    const std::size_t n = c.size() - 1;
    return (n == 3 || n == 4 || n == 6 || n == 8) && std::all_of(c.begin() + 1, c.end(), is_hex);
  }
  if (std::all_of(c.begin(), c.end(), is_alpha)) return true;
  for (const std::string_view fn : {"rgb(", "rgba(", "hsl(", "hsla("}) {
    if (c.substr(0, fn.size()) == fn && c.back() == ')') {
      const std::string_view args = c.substr(fn.size(), c.size() - fn.size() - 1);
      return std::all_of(args.begin(), args.end(), [](char ch) {
        return std::isdigit(static_cast<unsigned char>(ch)) != 0 || ch == '.' || ch == ',' ||
               ch == ' ' || ch == '%' || ch == '/' || ch == '-' || ch == '+';
      });
    }
  }
  return false;
}

std::string ColorOr(const std::string& requested, const char* fallback) {
  return IsSafeColor(requested) ? requested : std::string(fallback);
}

// A pixel coordinate, clamped and rounded to 0.1 px: "12.3", "40", "-7.5".
void AppendPx(std::string* out, double v) {
  v = std::clamp(v, -kMaxPixelCoordinate, kMaxPixelCoordinate);
  double r = std::round(v * 10) / 10;
  if (r == 0) r = 0;  // No "-0".
  std::array<char, 32> buf{};
  const auto res =
      std::to_chars(buf.data(), buf.data() + buf.size(), r, std::chars_format::fixed, 1);
  std::string_view text(buf.data(), static_cast<std::size_t>(res.ptr - buf.data()));
  if (text.size() >= 2 && text.substr(text.size() - 2) == ".0") text.remove_suffix(2);
  out->append(text);
}

std::string Px(double v) {
  std::string s;
  AppendPx(&s, v);
  return s;
}

// "e+06" → "e6", "e-07" → "e-7".
std::string CleanExponent(const std::string& sci, bool strip_mantissa_zeros) {
  const auto e = sci.find('e');
  if (e == std::string::npos) return sci;
  std::string mantissa = sci.substr(0, e);
  if (strip_mantissa_zeros && mantissa.find('.') != std::string::npos) {
    while (mantissa.back() == '0') mantissa.pop_back();
    if (mantissa.back() == '.') mantissa.pop_back();
  }
  std::string exponent = sci.substr(e + 1);
  bool negative = false;
  if (!exponent.empty() && (exponent[0] == '+' || exponent[0] == '-')) {
    negative = exponent[0] == '-';
    exponent.erase(0, 1);
  }
  while (exponent.size() > 1 && exponent[0] == '0') exponent.erase(0, 1);
  return mantissa + "e" + (negative ? "-" : "") + exponent;
}

std::string WithUnicodeMinus(std::string s) {
  if (!s.empty() && s[0] == '-') s.replace(0, 1, "\u2212");
  const auto e = s.find("e-");
  if (e != std::string::npos) s.replace(e + 1, 1, "\u2212");
  return s;
}

// A tick label: fixed decimals from the step where that is readable, scientific otherwise.
std::string FormatTick(double v, double step, double magnitude) {
  if (!(step > 0)) return WithUnicodeMinus(FormatNumber(v, 4));
  if (std::abs(v) < step * 1e-6) v = 0;  // "0.00" beside "0.05", never "-0.00".
  std::array<char, 64> buf{};
  const int step_exp = static_cast<int>(std::floor(std::log10(step) + 1e-9));
  if (!(magnitude > 0)) magnitude = step;
  if (magnitude < 1e6 && step >= 1e-5) {
    const int decimals = std::max(0, -step_exp);
    std::snprintf(buf.data(), buf.size(), "%.*f", decimals, v);
    return WithUnicodeMinus(buf.data());
  }
  const int mag_exp = static_cast<int>(std::floor(std::log10(magnitude)));
  const int decimals = std::clamp(mag_exp - step_exp, 0, 16);
  std::snprintf(buf.data(), buf.size(), "%.*e", decimals, v);
  return WithUnicodeMinus(CleanExponent(buf.data(), false));
}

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

// Maps data values in [lo, hi] onto [0, px] (flipped for y). Halves avoid overflow of hi − lo.
struct Scale {
  double lo = 0, hi = 1, px = 1;
  bool flip = false;
  double operator()(double v) const {
    const double t = (v * 0.5 - lo * 0.5) / (hi * 0.5 - lo * 0.5);
    return flip ? px * (1 - t) : px * t;
  }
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

bool HasBand(const Series& s) { return !s.lo.empty(); }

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

// ---------------------------------------------------------------------------------------------
// SVG output.

struct Svg {
  std::string out;

  Svg& operator<<(std::string_view s) {
    out.append(s);
    return *this;
  }
  // Attribute name="px".
  Svg& Attr(std::string_view name, double px) {
    out.append(" ").append(name).append("=\"");
    AppendPx(&out, px);
    out.append("\"");
    return *this;
  }
  Svg& Attr(std::string_view name, std::string_view value) {
    out.append(" ").append(name).append("=\"").append(EscapeXml(value)).append("\"");
    return *this;
  }
  void Text(double x, double y, std::string_view text, double font_px, std::string_view anchor,
            std::string_view extra = {}) {
    out.append("<text");
    Attr("x", x).Attr("y", y).Attr("font-size", font_px);
    if (anchor != "start") Attr("text-anchor", anchor);
    out.append(extra).append(">").append(EscapeXml(text)).append("</text>\n");
  }
  void Line(double x1, double y1, double x2, double y2, std::string_view stroke, double width,
            std::string_view extra = {}) {
    out.append("<line");
    Attr("x1", x1).Attr("y1", y1).Attr("x2", x2).Attr("y2", y2).Attr("stroke", stroke);
    Attr("stroke-width", width);
    out.append(extra).append("/>\n");
  }
};

struct Layout {
  double width = 0, height = 0;
  double left = 0, right = 0, top = 0, bottom = 0;
};

struct LegendEntry {
  const Series* series;
  std::string color;
  std::string label;
  double x = 0;
  int row = 0;
};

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

}  // namespace

// -----------------------------------------------------------------------------------------------
// Helpers.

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

std::string EscapeXml(std::string_view text) {
  static constexpr std::string_view kReplacement = "\xEF\xBF\xBD";  // U+FFFD
  std::string out;
  out.reserve(text.size() + text.size() / 8);
  std::size_t i = 0;
  while (i < text.size()) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x80) {
      switch (c) {
        case '&':
          out.append("&amp;");
          break;
        case '<':
          out.append("&lt;");
          break;
        case '>':
          out.append("&gt;");
          break;
        case '"':
          out.append("&quot;");
          break;
        case '\'':
          out.append("&#39;");
          break;
        default:
          if (c < 0x20 && c != '\t' && c != '\n' && c != '\r') {
            out.append(kReplacement);
          } else {
            out.push_back(static_cast<char>(c));
          }
      }
      ++i;
      continue;
    }
    // Multi-byte UTF-8: copy if well formed and allowed in XML, else one U+FFFD per bad byte.
    std::size_t len = 0;
    char32_t cp = 0, min_cp = 0;
    if (c >= 0xC2 && c <= 0xDF) {
      len = 2, cp = c & 0x1F, min_cp = 0x80;
    } else if (c >= 0xE0 && c <= 0xEF) {
      len = 3, cp = c & 0x0F, min_cp = 0x800;
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 4, cp = c & 0x07, min_cp = 0x10000;
    }
    bool ok = len > 0 && i + len <= text.size();
    for (std::size_t k = 1; ok && k < len; ++k) {
      const auto cc = static_cast<unsigned char>(text[i + k]);
      ok = IsContinuation(cc);
      cp = (cp << 6) | (cc & 0x3F);
    }
    ok = ok && cp >= min_cp && cp <= 0x10FFFF && !(cp >= 0xD800 && cp <= 0xDFFF) && cp != 0xFFFE &&
         cp != 0xFFFF;
    if (ok) {
      out.append(text.substr(i, len));
      i += len;
    } else {
      out.append(kReplacement);
      ++i;
    }
  }
  return out;
}

std::string FormatNumber(double v, int significant) {
  if (std::isnan(v)) return "n/a";
  if (std::isinf(v)) return v > 0 ? "\u221E" : "\u2212\u221E";
  if (v == 0) return "0";
  const int sig = std::clamp(significant, 1, 17);
  const double a = std::abs(v);
  std::array<char, 64> buf{};
  if (a >= 1e-4 && a < 1e6) {
    const int e = static_cast<int>(std::floor(std::log10(a)));
    std::snprintf(buf.data(), buf.size(), "%.*f", std::max(0, sig - 1 - e), v);
    std::string s = buf.data();
    if (s.find('.') != std::string::npos) {
      while (s.back() == '0') s.pop_back();
      if (s.back() == '.') s.pop_back();
    }
    if (s == "-0") s = "0";
    return s;
  }
  std::snprintf(buf.data(), buf.size(), "%.*e", sig - 1, v);
  return CleanExponent(buf.data(), true);
}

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

// -----------------------------------------------------------------------------------------------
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

// -----------------------------------------------------------------------------------------------
// Documents.

namespace {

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
