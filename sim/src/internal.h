#pragma once
// Helpers private to sim/src, defined once (a unity build compiles several of its files as one).

#include <Eigen/Core>
#include <numbers>
#include <sstream>
#include <string>

namespace notereach::sim::internal {

inline constexpr double kPi = std::numbers::pi;

/// "(x, y)" with 6 significant digits, for messages.
inline std::string Fmt(const Eigen::Vector2d& p) {
  std::ostringstream s;
  s.precision(6);
  s << "(" << p.x() << ", " << p.y() << ")";
  return s.str();
}

}  // namespace notereach::sim::internal
