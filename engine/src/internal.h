#pragma once
// Helpers private to engine/src, defined once (a unity build compiles several of its files as one).

#include <limits>
#include <stdexcept>
#include <string>

namespace notereach::engine::internal {

inline constexpr double kLog2Pi = 1.8378770664093454835606594728112;  // log(2π)
inline constexpr double kNegInf = -std::numeric_limits<double>::infinity();

/// Throws std::invalid_argument(what): bad input, not a bug (NR_DEMAND is for bugs).
[[noreturn]] inline void Fail(const std::string& what) { throw std::invalid_argument(what); }

}  // namespace notereach::engine::internal
