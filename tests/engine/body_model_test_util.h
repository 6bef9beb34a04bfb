#pragma once
// What the body model's tests share (body_model*_test.cc): a synthetic arm with a known error
// field and delay, learning from its reaches, and a model trained on 150 of them.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <utility>
#include <vector>

#include "notereach/engine/body_model.h"

namespace notereach::engine::testing {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kInf = std::numeric_limits<double>::infinity();

// A synthetic arm on a 28 × 12 cm workspace with a known, smooth systematic reaching error
// ΔX = f(xᵍ) + noise (a 3° rotation about the centre, an offset and a sine across the keyboard:
// up to ≈ 2 cm) and a speed-dependent delay Δt = a − b T + noise.
struct SyntheticArm {
  Eigen::Vector2d centre{0.0, 0.25};
  Eigen::Vector2d half_size{0.14, 0.06};
  double rotation_rad = 0.05;
  Eigen::Vector2d offset_m{0.004, -0.003};
  double sine_amplitude_m = 0.006;
  double sine_wavelength_m = 0.28;
  double position_noise_m = 0.001;
  double delay_s = 0.35;          // a
  double delay_per_second = 0.2;  // b
  double time_noise_s = 0.03;
  double min_time_s = 0.4, max_time_s = 1.6;

  Eigen::Vector2d Error(const Eigen::Vector2d& goal) const {
    const Eigen::Vector2d d = goal - centre;
    const double c = std::cos(rotation_rad), s = std::sin(rotation_rad);
    const Eigen::Vector2d rotated(c * d.x() - s * d.y(), s * d.x() + c * d.y());
    const double phase = 2 * std::numbers::pi * d.x() / sine_wavelength_m;
    return rotated - d + offset_m +
           sine_amplitude_m * Eigen::Vector2d(std::sin(phase), 0.5 * std::cos(phase + 1.0));
  }
  double MeanTimeError(double movement_time_s) const {
    return delay_s - delay_per_second * movement_time_s;
  }
  Eigen::Vector2d RandomTarget(std::mt19937_64& rng) const {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const double ux = u(rng);
    const double uy = u(rng);
    return centre + Eigen::Vector2d(half_size.x() * ux, half_size.y() * uy);
  }
  double RandomTime(std::mt19937_64& rng) const {
    return std::uniform_real_distribution<double>(min_time_s, max_time_s)(rng);
  }
  // One reach from `start` to `goal`.
  BodySample Reach(const Eigen::Vector2d& start, const Eigen::Vector2d& goal, double t,
                   std::mt19937_64& rng) const {
    std::normal_distribution<double> n(0.0, 1.0);
    BodySample s;
    s.start = start;
    s.goal = goal;
    s.movement_time_s = t;
    const double nx = n(rng);
    const double ny = n(rng);
    s.reached = goal + Error(goal) + position_noise_m * Eigen::Vector2d(nx, ny);
    s.time_s = t + MeanTimeError(t) + time_noise_s * n(rng);
    return s;
  }
  // A chain of reaches to random targets, each starting where the previous one ended.
  std::vector<BodySample> Reaches(int n, std::mt19937_64& rng) const {
    std::vector<BodySample> out;
    Eigen::Vector2d start = centre;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d goal = RandomTarget(rng);
      const double t = RandomTime(rng);
      out.push_back(Reach(start, goal, t, rng));
      start = out.back().reached;
    }
    return out;
  }
};

inline BodyModel Learn(const std::vector<BodySample>& samples, BodyModelOptions options = {}) {
  BodyModel body(std::move(options));
  for (const BodySample& s : samples) body.Add(s);
  return body;
}

struct Trained {
  SyntheticArm arm;
  BodyModel body;
  std::vector<BodySample> held_out;
};

// 150 training reaches and 300 held-out ones (independent streams), built once.
inline const Trained& Trained150() {
  static const Trained trained = [] {
    SyntheticArm arm;
    std::mt19937_64 train_rng(20240601), test_rng(777);
    BodyModel body = Learn(arm.Reaches(150, train_rng));
    return Trained{arm, std::move(body), arm.Reaches(300, test_rng)};
  }();
  return trained;
}
// The deadline model's synthetic reaches (body_model_deadline_test.cc, residual_kernel_test.cc).
namespace deadline {

// A reach that covers a share min(1, τ / (T + 0.3)) of its way to the goal by the deadline τ
// and lands 8 mm to the right of the goal: ΔX^τ = (share − 1)(xᵍ − xⁱ) + (8 mm, 0) · share.
inline DeadlineSample Reach(const Eigen::Vector2d& start, const Eigen::Vector2d& goal, double t, double tau,
                     std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 0.0005);
  const double share = std::min(1.0, tau / (t + 0.3));
  DeadlineSample s;
  s.start = start;
  s.goal = goal;
  s.movement_time_s = t;
  s.deadline_s = tau;
  const double nx = n(rng);
  const double ny = n(rng);
  s.touch = start + share * (goal - start) + share * Eigen::Vector2d(0.008, 0) + Eigen::Vector2d(nx, ny);
  return s;
}

// Learns n reaches to the right: starts uniform in [x0, x0 + start_width] × [0.02, 0.10],
// distances uniform in [d0, d0 + dd], T in [0.4, 0.6], deadlines in [0.3, 1.2].
inline void LearnReachesToTheRight(BodyModel& body, int n, double x0, double start_width, double d0, double dd,
                            std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d start(x0 + start_width * u(rng), 0.02 + 0.08 * u(rng));
    const Eigen::Vector2d goal = start + Eigen::Vector2d(d0 + dd * u(rng), 0.0);
    const double tau = 0.3 + 0.9 * u(rng);
    const double t = 0.4 + 0.2 * u(rng);
    body.AddAtDeadline(Reach(start, goal, t, tau, rng));
  }
}

// Two models that learn the same n reaches to the right (seed `seed`): one with `options`, one
// with the defaults, for the tests of an option that changes only what the draws add.
inline std::pair<BodyModel, BodyModel> LearntWithAndWithout(const BodyModelOptions& options, int n,
                                                             std::uint64_t seed,
                                                             const BodyModelOptions& defaults = {}) {
  std::pair<BodyModel, BodyModel> models{BodyModel(options), BodyModel(defaults)};
  std::mt19937_64 a(seed), b(seed);
  LearnReachesToTheRight(models.first, n, 0.02, 0.08, 0.05, 0.10, a);
  LearnReachesToTheRight(models.second, n, 0.02, 0.08, 0.05, 0.10, b);
  return models;
}

}  // namespace deadline

}  // namespace notereach::engine::testing
