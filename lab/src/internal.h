#pragma once
// Constants private to lab/src, defined once (a unity build compiles several of its files as one).

#include "notereach/engine/gaussian_mixture.h"

namespace notereach::lab::internal {

/// The position dimensions X of p(X, S). Never destroyed: evaluations on pool threads may still
/// use it during static destruction at exit.
inline const engine::Indices& kXDims = *new engine::Indices{0, 1};

}  // namespace notereach::lab::internal
