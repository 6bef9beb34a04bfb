#pragma once

#include <random>
#include <vector>

#include "notereach/engine/active_learning.h"
#include "notereach/engine/incremental_gmm.h"

namespace notereach::engine {

/// A stand-in for a learnt instrument model of the paper's size, for benchmarks and tests that
/// must not depend on the simulated world: positions X on a keyboard-sized box, sounds S near one
/// of a set of key prototypes (BoF-like vectors in [0, 1] plus an IOI-like last entry).
struct SyntheticInstrumentOptions {
  int components = 50;   ///< N
  int dim_x = 2;         ///< |X|
  int dim_s = 39;        ///< |S| (38 BoF + IOI in the paper)
  int keys = 21;         ///< Distinct sound prototypes (7 notes × 3 durations).
  int goals = 4;         ///< |G|
  double width_m = 0.28, height_m = 0.12;
};

struct SyntheticInstrument {
  IncrementalGmm model;
  Indices x_dims;                    ///< {0, …, dim_x−1}
  std::vector<Vector> prototypes;    ///< One sound per key.
  std::vector<Vector> goals;         ///< The first `goals` prototypes.
  Box workspace;
};

/// Builds the model directly (not by learning) with exactly `components` components whose
/// X-blocks overlap like an early instrument model's (σ 1–3 cm) and whose S-blocks are narrow.
SyntheticInstrument MakeSyntheticInstrument(const SyntheticInstrumentOptions& options,
                                            std::mt19937_64& rng);

/// The sound a synthetic key makes at x (prototype of the grid cell under x plus noise).
Vector SyntheticSound(const SyntheticInstrument& instrument, const Vector& x, std::mt19937_64& rng);

/// The smallest distance between two keys' prototype sounds (twice a natural ε for its goals).
double NearestPrototypeDistance(const SyntheticInstrument& instrument);

}  // namespace notereach::engine
