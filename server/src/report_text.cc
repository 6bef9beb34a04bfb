// Text and numbers of the report: code points, widths, colours, pixel coordinates, escaping,
// numbers and tick labels.
#include "notereach/server/report.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "report_internal.h"

namespace notereach::server::report {
using namespace internal;
namespace {

/// Pixel coordinates are clamped to ±this, so far-off data never prints huge or infinite numbers.
constexpr double kMaxPixelCoordinate = 1e6;
constexpr std::size_t kMaxColorChars = 64;

bool IsContinuation(unsigned char c) { return (c & 0xC0) == 0x80; }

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

}  // namespace

namespace internal {

std::size_t Utf8Length(std::string_view s) {
  std::size_t n = 0;
  for (const char c : s) n += IsContinuation(static_cast<unsigned char>(c)) ? 0 : 1;
  return n;
}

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

}  // namespace internal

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

}  // namespace notereach::server::report
