#pragma once

#include <cstdint>
#include <iosfwd>
#include <nlohmann/json.hpp>

namespace notereach::server {

struct BenchEngineOptions {
  double budget_ms = 300;  ///< Wall-clock budget per measured loop (the paper's time per note).
  int components = 50;     ///< N
  int dim_s = 39;          ///< |S|; |X| = 2, so D = |S| + 2.
  std::uint64_t seed = 1;
};

/// Measures candidate scoring of Algorithm 1 on one core, for |G| = 4 and |G| = 1: the cached
/// simulated update (EntropyScorer) against the naive baseline (whole-model copy, real update,
/// fresh inversions, reference::EntropyAfterUpdate) in the same run, both within `budget_ms`;
/// the full anytime loop (SelectNextPosition); and the cost of a log-density evaluation.
/// Progress lines go to `progress` if given. Returns the figures as JSON.
nlohmann::json BenchEngine(const BenchEngineOptions& options, std::ostream* progress);

}  // namespace notereach::server
