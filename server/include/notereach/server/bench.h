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

struct BenchWorldOptions {
  double audio_s = 120;  ///< Length of the random note sequence perceived.
  int reaches = 40;      ///< Reaches simulated (random goals, random movement times).
  int steps = 40;        ///< Exploration steps simulated end to end.
  std::uint64_t seed = 1;
};

/// Measures the simulated world on one core: perception (MFCC + onsets + BoF) as a multiple of
/// real time, with the bare MFCC front end in the same run as its baseline; arm simulation as a
/// multiple of real time; the wall cost of one whole exploration step (reach, synthesis,
/// perception, BoF, instrument-model update) against the note's duration.
nlohmann::json BenchWorld(const BenchWorldOptions& options, std::ostream* progress);

}  // namespace notereach::server
