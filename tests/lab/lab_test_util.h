#pragma once
// Helpers the lab tests share (one definition: the tests may be compiled as one unity file).

#include <memory>
#include <random>
#include <vector>

#include "notereach/lab/bag_of_features.h"
#include "notereach/lab/instrument.h"
#include "notereach/sim/keyboard.h"
#include "notereach/lab/world.h"

namespace notereach::lab::testing {

/// The default world's bag-of-features model, learnt once per test binary.
inline std::shared_ptr<const BagOfFeatures> Bof() {
  static const auto bof = LearnWorldBof(WorldOptions{});
  return bof;
}

// A hand-made instrument model: goal 1 sounds around (5, 2) cm, goal 2 around (11, 2) cm, and
// goal 3 was never heard. Sounds are 2-D: [one feature, IOI].
inline InstrumentLearner HandMadeInstrument() {
  std::vector<Eigen::VectorXd> goals = {Eigen::Vector2d(0.0, 0.5), Eigen::Vector2d(1.0, 0.5), Eigen::Vector2d(2.0, 1.0)};
  InstrumentOptions o;
  o.scale_bof = 0.2;
  InstrumentLearner learner(goals, sim::Unimodal(), o);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 60; ++i) {
    const int g = i % 2;
    const Eigen::Vector2d centre = g == 0 ? Eigen::Vector2d(0.05, 0.02) : Eigen::Vector2d(0.11, 0.02);
    const double dx = 0.006 * n(rng), dy = 0.006 * n(rng), ds = 0.02 * n(rng);
    learner.AddSample(centre + Eigen::Vector2d(dx, dy), goals[static_cast<std::size_t>(g)] + Eigen::Vector2d(ds, 0.0));
  }
  return learner;
}

}  // namespace notereach::lab::testing
