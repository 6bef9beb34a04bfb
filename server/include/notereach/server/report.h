#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

/// Self-contained experiment reports: charts as inline SVG and one HTML file that opens offline.
/// Standard library only. Every text given here (titles, labels, cells, captions) is escaped, so
/// it is shown as text and can never become markup; colours are checked against a small grammar
/// (hex, names, rgb()/hsl()) and replaced by the palette otherwise, so no `url(...)` can slip in.
/// The output refers to no other host: no scripts, fonts, images or style sheets; the only
/// URL-like text is the SVG namespace.
namespace notereach::server::report {

/// Above this many finite points a series is decimated for drawing: per pixel column, the first,
/// last, lowest and highest point survive, so extremes and the visual envelope are kept.
inline constexpr std::size_t kMaxDrawnPointsPerSeries = 4000;
/// Width and height of a chart are clamped into [kMinChartPx, kMaxChartPx].
inline constexpr int kMinChartPx = 120;
inline constexpr int kMaxChartPx = 4096;
/// NiceTicks clamps `target_count` into [2, kMaxTicks].
inline constexpr int kMaxTicks = 50;
/// FigureGrid clamps `columns` into [1, kMaxGridColumns].
inline constexpr int kMaxGridColumns = 8;

/// One data series. `x` and `y` have the same length; `lo`/`hi` are either both empty or both of
/// that length. Non-finite values are skipped (a line or band breaks there), never drawn.
struct Series {
  enum class Style {
    kLine,    ///< Polyline; `lo`/`hi` draw a translucent band.
    kPoints,  ///< Scatter of circles of `point_radius`; `lo`/`hi` draw vertical error bars.
    kBars,    ///< Bars from y = 0 centred on x; several bar series are grouped side by side;
              ///< `lo`/`hi` draw error bars.
    kSteps,   ///< Step function: y[i] holds from x[i] to x[i+1]; `lo`/`hi` draw a band.
  };
  std::string name;  ///< Legend entry; empty: not in the legend.
  std::vector<double> x, y;
  std::vector<double> lo, hi;  ///< Optional band / error bars, same length as x.
  Style style = Style::kLine;
  std::string color;        ///< CSS colour ("#0072b2", "teal", "rgb(0,114,178)"); empty: palette.
  double point_radius = 2;  ///< In pixels, for kPoints; clamped into [0.5, 20].
};

/// A background region in data units, drawn under the series (e.g. one key of a keyboard),
/// with an optional centred label ("C:0.5") that shrinks to fit and is dropped if it cannot.
struct Rect {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  std::string label;
  std::string fill;    ///< Empty: light grey.
  std::string stroke;  ///< Empty: mid grey.
};

struct Chart {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  std::vector<Rect> rects;
  /// Axis ranges; unset: the data's extent (including rects, markers and, for bars, y = 0),
  /// widened to nice tick values. Must be finite with first < second.
  std::optional<std::pair<double, double>> x_range, y_range;
  /// Same pixels per unit on both axes; widens one of the ranges (also a given one) to fit.
  bool equal_aspect = false;
  /// Vertical / horizontal dashed markers at a data value, with a label (e.g. "plateau").
  std::vector<std::pair<double, std::string>> vlines;
  std::vector<std::pair<double, std::string>> hlines;
  /// Custom x ticks (e.g. categories "1-2", "2-3" under bars); empty: NiceTicks.
  std::vector<std::pair<double, std::string>> x_tick_labels;
};

/// The chart as a standalone SVG element of `width_px` × `height_px` (clamped into
/// [kMinChartPx, kMaxChartPx]; the viewBox lets it scale). Draws axes with NiceTicks, labels,
/// legend, rects, bands, bars, steps, lines, points and markers; data outside the ranges is
/// clipped. Series above kMaxDrawnPointsPerSeries finite points are decimated (DecimateMinMax;
/// scatters also keep an even subsample, so density shows). Automatic ranges of charts with
/// points or bars get a little headroom. A chart without any finite data and without rects shows
/// a "no data" note. Throws std::invalid_argument if a series' lengths disagree or a range is not
/// finite and increasing.
std::string RenderSvg(const Chart& chart, int width_px, int height_px);

/// An HTML report: headings, paragraphs, tables, figures and preformatted text, rendered as one
/// self-contained file with inline CSS (readable on a laptop and a projector, prints well).
/// Figures are numbered in order of addition.
class Document {
 public:
  explicit Document(std::string title);

  /// A section heading; `level` is clamped into [2, 6] (the title is the only level 1). With two
  /// or more level-2 headings the document starts with a table of contents.
  void Heading(const std::string& text, int level = 2);
  /// A paragraph of plain text; blank lines inside start new paragraphs.
  void Paragraph(const std::string& text);
  /// A table. Every row must have header.size() cells (unless the header is empty); numeric cells
  /// are right-aligned. Throws std::invalid_argument naming the row and the sizes otherwise.
  void Table(const std::vector<std::string>& header,
             const std::vector<std::vector<std::string>>& rows);
  /// One chart with a numbered caption. Throws as RenderSvg.
  void Figure(const Chart& chart, const std::string& caption, int width = 640, int height = 360);
  /// Several charts in a grid of `columns` (clamped into [1, kMaxGridColumns]) under one caption;
  /// on a wide screen the grid may be wider than the text column. Throws as RenderSvg.
  void FigureGrid(const std::vector<Chart>& charts, int columns, const std::string& caption,
                  int cell_width = 320, int cell_height = 240);
  /// Text shown verbatim in a monospace block (a command line, a JSON summary).
  void Preformatted(const std::string& text);

  /// The whole document. It is also well-formed XML (void elements are self-closed).
  std::string Html() const;
  /// Writes Html() to `path` atomically: a temporary file in the same directory, then a rename
  /// over `path`, so a reader sees the old file or the new one, never a part. Throws
  /// std::runtime_error naming `path` and the cause if it cannot; no temporary is left behind.
  void Write(const std::string& path) const;

  const std::string& title() const { return title_; }
  int num_figures() const { return num_figures_; }

 private:
  struct Section {
    std::string id, text;
  };
  std::string title_;
  std::string body_;               // Rendered blocks, in order.
  std::vector<Section> sections_;  // Level-2 headings, for the table of contents.
  int num_figures_ = 0;
  int num_headings_ = 0;
};

/// Tick values with a step of 1, 2 or 5 × 10ᵏ, about `target_count` of them (clamped into
/// [2, kMaxTicks]), with the first ≤ lo and the last ≥ hi. lo and hi may come in either order. A
/// degenerate range (lo == hi, or a span below 10⁻¹² of its magnitude) is widened around its
/// centre by 10% of its magnitude (or by 1 around 0). Returns an empty vector if lo or hi is not
/// finite; if the range is so huge that no covering step is finite, returns {lo, hi}.
std::vector<double> NiceTicks(double lo, double hi, int target_count);

/// Text escaped for XML/HTML content and attributes: & < > " ' become entities; control
/// characters that XML forbids and invalid UTF-8 bytes become U+FFFD.
std::string EscapeXml(std::string_view text);

/// v with at least `significant` (clamped into [1, 17]) significant digits, trailing zeros
/// dropped: "0.125", "3.14", "1234" (integer parts below 10⁶ are never cut), "1.23e6",
/// "4.5e-7". -0 gives "0"; NaN gives "n/a", ±∞ gives "∞" / "−∞".
std::string FormatNumber(double v, int significant = 3);

/// Indices of the points to draw when there are more than can be seen: the finite points
/// (x[i], y[i]) are split into `columns` buckets, by x over [x_lo, x_hi] when x is non-decreasing
/// and by index otherwise, and each bucket keeps its first, last, lowest and highest point.
/// Returns sorted indices, at most 4 × columns of them; every finite point if there are at most
/// kMaxDrawnPointsPerSeries. Requires x.size() == y.size().
std::vector<std::size_t> DecimateMinMax(std::span<const double> x, std::span<const double> y,
                                        double x_lo, double x_hi, int columns);

}  // namespace notereach::server::report
