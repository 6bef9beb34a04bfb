#pragma once
// What the report's files share privately (report_text.cc, report_draw.cc, report_chart.cc): the
// look both the marks and the frame use, the text measures and formatting, the SVG writer and the
// marks RenderSvg draws. Not part of notereach/server/report.h.

#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "notereach/server/report.h"

namespace notereach::server::report::internal {

// ---------------------------------------------------------------------------------------------
// Look shared by the marks (report_draw.cc) and the frame (report_chart.cc).

/// Rough advance of one character, as a fraction of the font size (for layout estimates).
inline constexpr double kCharWidthEm = 0.6;
inline constexpr int kTickFontPx = 11;
inline constexpr const char* kTextColor = "#1b1f24";
inline constexpr const char* kMutedColor = "#57606a";

inline bool Finite(double v) { return std::isfinite(v); }

// ---------------------------------------------------------------------------------------------
// Text (report_text.cc).

std::size_t Utf8Length(std::string_view s);
// At most `max_chars` code points of s, with "…" if cut.
std::string Ellipsize(std::string_view s, std::size_t max_chars);
double TextWidthPx(std::string_view s, double font_px);
std::size_t CharsThatFit(double width_px, double font_px);
// `requested` if it is a CSS colour we accept verbatim (#hex, a plain name, rgb()/rgba()/hsl()/
// hsla() of numbers), else `fallback`: user text cannot reach another host.
std::string ColorOr(const std::string& requested, const char* fallback);
// A pixel coordinate, clamped and rounded to 0.1 px: "12.3", "40", "-7.5".
void AppendPx(std::string* out, double v);
std::string Px(double v);
// A tick label: fixed decimals from the step where that is readable, scientific otherwise.
std::string FormatTick(double v, double step, double magnitude);

// ---------------------------------------------------------------------------------------------
// SVG output (the writer here, the marks in report_draw.cc).

// Maps data values in [lo, hi] onto [0, px] (flipped for y). Halves avoid overflow of hi − lo.
struct Scale {
  double lo = 0, hi = 1, px = 1;
  bool flip = false;
  double operator()(double v) const {
    const double t = (v * 0.5 - lo * 0.5) / (hi * 0.5 - lo * 0.5);
    return flip ? px * (1 - t) : px * t;
  }
};

inline bool HasBand(const Series& s) { return !s.lo.empty(); }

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

struct LegendEntry {
  const Series* series;
  std::string color;
  std::string label;
  double x = 0;
  int row = 0;
};

void DrawSwatch(Svg* svg, const LegendEntry& e, double x, double y_mid);
void DrawBand(Svg* svg, const Series& s, const Scale& sx, const Scale& sy, int columns,
              const std::string& color);
void DrawLineOrSteps(Svg* svg, const Series& s, const Scale& sx, const Scale& sy, int columns,
                     const std::string& color);
void DrawPoints(Svg* svg, const Series& s, const Scale& sx, const Scale& sy, int columns,
                const std::string& color);
void DrawBars(Svg* svg, const Series& s, const Scale& sx, const Scale& sy, int columns,
              const std::string& color, double spacing, int group_index, int group_size);
void DrawRects(Svg* svg, const std::vector<Rect>& rects, const Scale& sx, const Scale& sy);
void DrawMarkers(Svg* svg, const Chart& chart, const Scale& sx, const Scale& sy);

}  // namespace notereach::server::report::internal
