#pragma once
// Helpers the lab tests share (one definition: the tests may be compiled as one unity file).

#include <functional>
#include <memory>
#include <random>

#include <Eigen/Core>

#include "notereach/engine/body_model.h"

#include "notereach/lab/bag_of_features.h"
#include "notereach/lab/world.h"

namespace notereach::lab::testing {

/// The default world's bag-of-features model, learnt once per test binary.
inline std::shared_ptr<const BagOfFeatures> Bof() {
  static const auto bof = LearnWorldBof(WorldOptions{});
  return bof;
}

/// Teaches `body` n deadline samples of one reach, start → goal (each jittered by a normal of
/// `jitter_m`), T 0.5 s, deadline 0.6 s, the touch at goal + offset(i) for the i-th.
inline void LearnOneReachAtTheDeadline(engine::BodyModel& body, int n, const Eigen::Vector2d& start,
                                       const Eigen::Vector2d& goal, double jitter_m,
                                       const std::function<Eigen::Vector2d(int)>& offset, std::mt19937_64& rng) {
  std::normal_distribution<double> jitter(0.0, jitter_m);
  for (int i = 0; i < n; ++i) {
    engine::DeadlineSample s;
    s.start = Eigen::Vector2d(start.x() + jitter(rng), start.y() + jitter(rng));
    s.goal = Eigen::Vector2d(goal.x() + jitter(rng), goal.y() + jitter(rng));
    s.movement_time_s = 0.5;
    s.deadline_s = 0.6;
    s.touch = s.goal + offset(i);
    body.AddAtDeadline(s);
  }
}

}  // namespace notereach::lab::testing
