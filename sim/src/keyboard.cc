#include "notereach/sim/keyboard.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace notereach::sim {
namespace {

constexpr double kRowHeightM = 0.04;
const std::vector<double> kPaperDurations = {0.5, 1.0, 2.0};
const std::vector<std::string> kOctave = {"A", "B", "C", "D", "E", "F", "G"};

}  // namespace

bool IsValidNote(const std::string& note) {
  if (note.empty() || note.size() > 2) return false;
  if (note[0] < 'A' || note[0] > 'G') return false;
  return note.size() == 1 || note[1] == '#' || note[1] == 'b';
}

Layout MakeGrid(std::string name, const std::vector<std::string>& columns,
                const std::vector<double>& row_durations_s, double column_width_m,
                double row_height_m) {
  if (columns.empty() || row_durations_s.empty()) {
    throw std::invalid_argument("layout needs at least one column and one row");
  }
  if (!(column_width_m > 0) || !(row_height_m > 0) || !std::isfinite(column_width_m) ||
      !std::isfinite(row_height_m)) {
    throw std::invalid_argument("layout key size must be positive and finite");
  }
  Layout layout;
  layout.name = std::move(name);
  layout.width_m = column_width_m * static_cast<double>(columns.size());
  layout.height_m = row_height_m * static_cast<double>(row_durations_s.size());
  for (std::size_t r = 0; r < row_durations_s.size(); ++r) {
    for (std::size_t c = 0; c < columns.size(); ++c) {
      Key key{Sound{columns[c], row_durations_s[r]},
              column_width_m * static_cast<double>(c),
              row_height_m * static_cast<double>(r),
              column_width_m * static_cast<double>(c + 1),
              row_height_m * static_cast<double>(r + 1),
              static_cast<int>(c),
              static_cast<int>(r)};
      layout.keys.push_back(std::move(key));
    }
  }
  ValidateLayout(layout);
  return layout;
}

Layout Unimodal() { return MakeGrid("unimodal", kOctave, kPaperDurations, 0.04, kRowHeightM); }

Layout Multimodal() {
  std::vector<std::string> columns = kOctave;
  columns.insert(columns.end(), kOctave.begin(), kOctave.end());
  return MakeGrid("multimodal", columns, kPaperDurations, 0.02, kRowHeightM);
}

Layout BuiltinLayout(const std::string& name) {
  if (name == "unimodal") return Unimodal();
  if (name == "multimodal") return Multimodal();
  throw std::invalid_argument("unknown layout '" + name + "' (known: unimodal, multimodal)");
}

void ValidateLayout(const Layout& layout) {
  auto fail = [&](const std::string& what) {
    throw std::invalid_argument("layout '" + layout.name.substr(0, 64) + "': " + what);
  };
  if (!(layout.width_m > 0) || !(layout.height_m > 0) || !std::isfinite(layout.width_m) ||
      !std::isfinite(layout.height_m)) {
    fail("layout.width_m and layout.height_m must be positive and finite");
  }
  if (layout.width_m > kMaxLayoutSideM || layout.height_m > kMaxLayoutSideM) fail("larger than 2 m × 2 m");
  if (layout.keys.empty()) fail("layout.keys is empty: a layout needs at least one key");
  for (std::size_t i = 0; i < layout.keys.size(); ++i) {
    const Key& k = layout.keys[i];
    std::ostringstream where;
    where << "layout.keys[" << i << "] (" << k.sound.note.substr(0, 8) << ":" << k.sound.duration_s << ")";
    if (!IsValidNote(k.sound.note)) fail(where.str() + ".note: unknown note (A..G with optional # or b)");
    if (!(k.sound.duration_s > 0) || !std::isfinite(k.sound.duration_s) ||
        k.sound.duration_s > kMaxNoteDurationS) {
      fail(where.str() + ".duration_s must lie in (0, 10] s");
    }
    if (!std::isfinite(k.x0_m) || !std::isfinite(k.y0_m) || !std::isfinite(k.x1_m) || !std::isfinite(k.y1_m)) {
      fail(where.str() + ": x0_m, y0_m, x1_m and y1_m must be finite");
    }
    if (k.column < 0 || k.row < 0) fail(where.str() + ": column and row must be non-negative integers");
    const double eps = 1e-12;
    if (k.x0_m < -eps || k.y0_m < -eps || k.x1_m > layout.width_m + eps || k.y1_m > layout.height_m + eps) {
      std::ostringstream msg;
      msg << where.str() << " [" << k.x0_m << ", " << k.x1_m << ") × [" << k.y0_m << ", " << k.y1_m
          << ") m lies outside the keyboard [0, " << layout.width_m << "] × [0, " << layout.height_m << "] m";
      fail(msg.str());
    }
    // A key the fingertip can hit: calibrated reaches land within ≈1 cm, the touch sensor reads
    // 1 mm of noise, and the controller stops within 5 mm of its goal, so a smaller key is
    // practically never heard: exploration would reach for it forever (issue 14).
    if (!(k.x1_m - k.x0_m >= kMinKeySideM - eps) || !(k.y1_m - k.y0_m >= kMinKeySideM - eps)) {
      std::ostringstream msg;
      msg << where.str() << " is " << (k.x1_m - k.x0_m) << " m × " << (k.y1_m - k.y0_m)
          << " m (x1_m − x0_m × y1_m − y0_m); a key must be at least " << kMinKeySideM
          << " m on each side, the size a fingertip can hit";
      fail(msg.str());
    }
    for (std::size_t j = 0; j < i; ++j) {
      const Key& o = layout.keys[j];
      const bool overlap =
          k.x0_m < o.x1_m - eps && o.x0_m < k.x1_m - eps && k.y0_m < o.y1_m - eps &&
          o.y0_m < k.y1_m - eps;
      if (overlap) fail(where.str() + " overlaps layout.keys[" + std::to_string(j) + "]");
    }
  }
}

std::vector<Sound> ParseSequence(const std::string& text) {
  std::vector<Sound> out;
  std::string token;
  std::string normalized = text;
  std::replace(normalized.begin(), normalized.end(), ',', ' ');
  std::istringstream words(normalized);
  while (words >> token) {
    if (static_cast<int>(out.size()) >= kMaxSequenceLength) {
      throw std::invalid_argument("sequence longer than " + std::to_string(kMaxSequenceLength) + " notes");
    }
    const auto colon = token.find(':');
    const std::string shown = token.substr(0, 24);
    if (colon == std::string::npos) {
      throw std::invalid_argument("sequence token '" + shown + "' must be NOTE:DURATION, e.g. C:0.5");
    }
    const std::string note = token.substr(0, colon), dur = token.substr(colon + 1);
    if (!IsValidNote(note)) {
      throw std::invalid_argument("sequence token '" + shown + "': unknown note '" + note.substr(0, 8) +
                                  "' (A..G with optional # or b)");
    }
    double d = 0;
    std::size_t used = 0;
    try {
      d = std::stod(dur, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != dur.size()) {
      throw std::invalid_argument("sequence token '" + shown + "': duration '" + dur.substr(0, 12) + "' is not a number");
    }
    if (!(d > 0) || !std::isfinite(d) || d > kMaxNoteDurationS) {
      throw std::invalid_argument("sequence token '" + shown + "': duration must lie in (0, 10] s");
    }
    out.push_back(Sound{note, d});
  }
  if (out.empty()) throw std::invalid_argument("empty sequence: give notes like \"C:0.5 F:0.5 D:0.5 E:1\"");
  return out;
}

std::string FormatSequence(const std::vector<Sound>& sounds) {
  std::ostringstream out;
  for (std::size_t i = 0; i < sounds.size(); ++i) out << (i ? " " : "") << sounds[i].note << ":" << sounds[i].duration_s;
  return out.str();
}

void CheckPlayable(const Layout& layout, const std::vector<Sound>& sounds) {
  for (const Sound& s : sounds) {
    const bool played =
        std::any_of(layout.keys.begin(), layout.keys.end(), [&](const Key& k) { return k.sound == s; });
    if (!played) {
      throw std::invalid_argument("no key of layout '" + layout.name.substr(0, 64) + "' plays " + FormatSequence({s}));
    }
  }
}

Oracle::Oracle(Layout layout) : layout_(std::move(layout)) { ValidateLayout(layout_); }

Eigen::Vector2d Oracle::Clamp(const Eigen::Vector2d& p_K) const {
  // Keep the point strictly inside so that the half-open key rectangles cover it.
  const double kInset = 1e-9;
  return {std::clamp(p_K.x(), 0.0, layout_.width_m - kInset),
          std::clamp(p_K.y(), 0.0, layout_.height_m - kInset)};
}

bool Oracle::OnKeyboard(const Eigen::Vector2d& p_K) const {
  return p_K.allFinite() && p_K.x() >= 0 && p_K.y() >= 0 && p_K.x() <= layout_.width_m &&
         p_K.y() <= layout_.height_m;
}

std::optional<int> Oracle::KeyAt(const Eigen::Vector2d& p_K) const {
  if (!p_K.allFinite()) return std::nullopt;
  const Eigen::Vector2d p = Clamp(p_K);
  for (std::size_t i = 0; i < layout_.keys.size(); ++i) {
    if (layout_.keys[i].Contains(p)) return static_cast<int>(i);
  }
  return std::nullopt;
}

std::vector<int> Oracle::KeysFor(const Sound& sound) const {
  std::vector<int> out;
  for (std::size_t i = 0; i < layout_.keys.size(); ++i) {
    if (layout_.keys[i].sound == sound) out.push_back(static_cast<int>(i));
  }
  return out;
}

bool Oracle::Produces(const Eigen::Vector2d& p_K, const Sound& sound) const {
  const auto key = KeyAt(p_K);
  return key && layout_.keys[static_cast<std::size_t>(*key)].sound == sound;
}

std::vector<Sound> Oracle::DistinctSounds() const {
  std::vector<Sound> out;
  for (const Key& k : layout_.keys) {
    if (std::find(out.begin(), out.end(), k.sound) == out.end()) out.push_back(k.sound);
  }
  return out;
}

}  // namespace notereach::sim
