#pragma once
// What the robot played in imitation, as a listener hears it: the instructor's page makes the
// robot's playing audible next to the demonstration (GET …/trials.wav).

#include <Eigen/Dense>
#include <cstdint>
#include <optional>
#include <vector>

#include "notereach/sim/keyboard.h"
#include "notereach/sim/synth.h"

namespace notereach::lab {

/// One imitation attempt as played: the reach from a goal ended at `touch_K` when the next note
/// began, `time_available_s` after the previous one (the demonstrated inter-onset interval).
/// `start_K` is where the first attempt of a run began (the first note's touch), if known.
struct PlayedTrial {
  std::optional<Eigen::Vector2d> start_K;
  Eigen::Vector2d touch_K = Eigen::Vector2d::Zero();
  double time_available_s = 0;
};

/// The notes of consecutive attempts: the first trial's start (if given) at 0 s, then trial k's
/// touch at the sum of the times available of trials 0..k. Each touch sounds the key under it for
/// that key's duration (a touch on no key sounds nothing: a silence where the note should be).
/// Oracle rendering for people (the robot never hears this file). Rendered with `timbre` from a
/// generator seeded with `seed` (the same trials and seed give the same samples). Throws
/// std::invalid_argument on a non-finite or negative time available.
sim::Rendering RenderPlayed(const sim::Layout& layout, sim::Timbre timbre, const std::vector<PlayedTrial>& trials,
                            std::uint64_t seed);

}  // namespace notereach::lab
