#pragma once
// Helpers the lab tests share (one definition: the tests may be compiled as one unity file).

#include <memory>

#include "notereach/lab/bag_of_features.h"
#include "notereach/lab/world.h"

namespace notereach::lab::testing {

/// The default world's bag-of-features model, learnt once per test binary.
inline std::shared_ptr<const BagOfFeatures> Bof() {
  static const auto bof = LearnWorldBof(WorldOptions{});
  return bof;
}

}  // namespace notereach::lab::testing
