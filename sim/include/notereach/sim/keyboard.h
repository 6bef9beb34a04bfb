#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace notereach::sim {

/// A sound the keyboard can make: a note name and how long it lasts.
struct Sound {
  std::string note;   ///< Note name as written on the key: "A".."G", optionally "#"/"b" ("C#").
  double duration_s;  ///< Event duration in seconds (> 0).
  bool operator==(const Sound&) const = default;
};

/// One key: an axis-aligned rectangle of the keyboard frame K (metres, origin at the lower-left
/// corner of the keyboard) that produces one sound.
struct Key {
  Sound sound;
  double x0_m, y0_m, x1_m, y1_m;  ///< Rectangle [x0, x1) × [y0, y1) in K.
  int column;                     ///< Column index, 0 at the left.
  int row;                        ///< Row index, 0 at the bottom.
  Eigen::Vector2d center_K() const { return {0.5 * (x0_m + x1_m), 0.5 * (y0_m + y1_m)}; }
  bool Contains(const Eigen::Vector2d& p_K) const {
    return p_K.x() >= x0_m && p_K.x() < x1_m && p_K.y() >= y0_m && p_K.y() < y1_m;
  }
};

/// A keyboard layout: a grid of columns (notes) and rows (durations), as data.
/// Built-ins: Unimodal() and Multimodal(); users may define others (MakeGrid or explicit keys).
struct Layout {
  std::string name;
  double width_m = 0;   ///< Extent of the keyboard along x.
  double height_m = 0;  ///< Extent along y.
  std::vector<Key> keys;
};

/// Builds a grid layout: one column per entry of `columns` (left to right), one row per entry of
/// `row_durations_s` (bottom to top). Throws std::invalid_argument on empty or non-positive input
/// or on an unknown note name.
Layout MakeGrid(std::string name, const std::vector<std::string>& columns,
                const std::vector<double>& row_durations_s, double column_width_m,
                double row_height_m);

/// Paper §IV: 7 columns A..G, 4 cm wide; rows 0.5 s, 1 s, 2 s, 4 cm high (28 cm × 12 cm).
Layout Unimodal();
/// Paper §IV-E: 14 columns A..G A..G, 2 cm wide, same rows; both halves sound the same.
Layout Multimodal();
/// The built-in layout with that name ("unimodal", "multimodal"); throws std::invalid_argument.
Layout BuiltinLayout(const std::string& name);

/// True if `note` is a note name the synthesizer knows ("A".."G" with optional '#' or 'b').
bool IsValidNote(const std::string& note);

/// Smallest key side ValidateLayout accepts: 1 cm, about what a fingertip covers and what a
/// calibrated reach misses by (smaller keys are practically never heard).
inline constexpr double kMinKeySideM = 0.01;
/// Largest keyboard side ValidateLayout accepts.
inline constexpr double kMaxLayoutSideM = 2.0;

/// Checks a (possibly user-defined) layout, the one definition of a valid layout's geometry:
/// positive finite size of at most kMaxLayoutSideM, at least one key, every key with a valid
/// note and a duration in (0, 10] s, finite corners, non-negative column and row, inside the
/// keyboard, at least kMinKeySideM on each side, no two keys overlapping. Throws
/// std::invalid_argument naming the field ("layout.keys[3] ... overlaps layout.keys[1]").
void ValidateLayout(const Layout& layout);

/// Parses a note sequence "C:0.5 F:0.5 D:0.5 E:1" (note:duration in seconds, separated by spaces
/// or commas). Throws std::invalid_argument naming the first bad token (unknown note, missing,
/// non-positive, non-finite or over-10-s duration), or if the sequence is empty or has more than
/// kMaxSequenceLength notes.
inline constexpr int kMaxSequenceLength = 1000;
/// Longest note a key or a sequence may have (s).
inline constexpr double kMaxNoteDurationS = 10;
std::vector<Sound> ParseSequence(const std::string& text);
/// The inverse: "C:0.5 F:0.5".
std::string FormatSequence(const std::vector<Sound>& sounds);

/// Checks that some key of `layout` plays every sound, the one check of a sequence against a
/// layout (sessions' demonstrations, experiments' goals, the browser lab's inline check). Throws
/// std::invalid_argument "no key of layout 'unimodal' plays C:0.7" for the first that none does.
void CheckPlayable(const Layout& layout, const std::vector<Sound>& sounds);

/// Answers questions about a layout with the symbolic labels the robot never sees.
class Oracle {
 public:
  explicit Oracle(Layout layout);

  const Layout& layout() const { return layout_; }

  /// The point clamped to the keyboard: the object cannot leave the surface.
  Eigen::Vector2d Clamp(const Eigen::Vector2d& p_K) const;
  /// True if the point lies on the keyboard surface (edges included).
  bool OnKeyboard(const Eigen::Vector2d& p_K) const;
  /// Index of the key under the point (after clamping), or nullopt if no key covers it
  /// (possible only for user layouts with gaps).
  std::optional<int> KeyAt(const Eigen::Vector2d& p_K) const;
  /// Indices of every key producing `sound` (two for the multimodal layout).
  std::vector<int> KeysFor(const Sound& sound) const;
  /// True if the point lies in a key that produces `sound`.
  bool Produces(const Eigen::Vector2d& p_K, const Sound& sound) const;
  /// The distinct sounds of the layout, in key order of first appearance.
  std::vector<Sound> DistinctSounds() const;

 private:
  Layout layout_;
};

}  // namespace notereach::sim
