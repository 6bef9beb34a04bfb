#pragma once

#include <Eigen/Core>
#include <chrono>
#include <optional>

#include "notereach/sim/keyboard.h"

namespace notereach::sim {

/// How an EventClock measures time.
enum class ClockMode {
  /// Time advances only when the caller says so (Begin, WaitUntilEnd, Advance): experiments run
  /// as fast as the machine goes and are reproducible.
  kSimulated,
  /// Time is the wall clock (std::chrono::steady_clock): teaching sessions, where the robot thinks
  /// while the note plays and the music does not wait for it.
  kRealTime,
};

/// One musical event (paper §III-A, Fig. 4): the key under the object when the event starts fixes
/// its note and duration; the next event starts when this one ends.
struct Event {
  int index = 0;       ///< 0 for the first event of the clock, then 1, 2, ...
  double start_s = 0;  ///< Start time on the clock.
  double end_s = 0;    ///< start_s + sound.duration_s: when the next event starts.
  /// Object position used, clamped to the keyboard.
  Eigen::Vector2d p_K = Eigen::Vector2d::Zero();
  /// Index of the key under the object in the layout, or nullopt if the object lay on a gap of a
  /// user layout: then the event is a silent rest (sound.note is empty) of rest_duration_s.
  std::optional<int> key;
  Sound sound;  ///< Note and duration of the key; empty note for a rest.

  bool silent() const { return !key.has_value(); }
  double duration_s() const { return end_s - start_s; }
};

/// The keyboard's event clock (paper §III-A/B, ARCHITECTURE.md §3).
///
/// Driven step by step by a learning loop:
///
///     EventClock clock(Oracle(Unimodal()), ClockMode::kSimulated);
///     for (;;) {
///       Event e = clock.Begin(object_position_K);  // the key under the object now
///       if (auto heard = clock.perceivable()) { ... learn from *heard (event t−1) ... }
///       ... think, move the object while e plays ...
///       clock.WaitUntilEnd();                       // the music does not wait
///     }
///
/// Event t starts exactly when event t−1 ends, whatever the caller did meanwhile; the robot
/// perceives event t−1 only once event t has begun (its inter-onset interval is known only
/// then), which perceivable() expresses. The clock has no randomness: the same calls give the
/// same events.
class EventClock {
 public:
  /// `rest_duration_s` is the length of a silent event when the object lies on no key (only
  /// possible in user layouts with gaps); by default the shortest duration of the layout.
  /// Throws std::invalid_argument if it is given and not in (0, 10] s.
  EventClock(Oracle oracle, ClockMode mode, std::optional<double> rest_duration_s = std::nullopt);

  /// Starts the next event with the object at `p_K` (keyboard frame, clamped to the keyboard).
  /// The first event starts at now_s(); every later one at the end of the previous one. In
  /// real-time mode, if called before the previous event has ended, it first sleeps until then
  /// (the key is read at the event's start instant). In simulated mode now_s() becomes
  /// max(now_s(), start). If the caller is late (now_s() already past the scheduled start), the
  /// event still starts at its scheduled time: the music does not wait. Returns the new event
  /// (the reference stays valid until the next Begin). Throws std::invalid_argument if p_K is
  /// not finite.
  const Event& Begin(const Eigen::Vector2d& p_K);

  /// Blocks (real time) or advances the simulated time until the current event ends; returns
  /// now_s(). Does nothing before the first Begin or if the end has already passed.
  double WaitUntilEnd();

  /// Simulated mode only: charges `dt_s` ≥ 0 seconds of computation to the clock (anytime
  /// inference measured on the wall clock). Throws std::invalid_argument on negative or
  /// non-finite dt_s, std::logic_error in real-time mode.
  void Advance(double dt_s);

  /// Current time: simulated time, or wall time since construction.
  double now_s() const;
  /// Seconds until the current event ends (negative if it has already ended); +∞ before Begin.
  double remaining_s() const;

  /// The event playing now (the last one begun), if any.
  const std::optional<Event>& current() const { return current_; }
  /// The event the robot can perceive now: event t−1 once event t has begun.
  const std::optional<Event>& perceivable() const { return previous_; }
  /// Number of events begun so far.
  int num_events() const { return current_ ? current_->index + 1 : 0; }

  ClockMode mode() const { return mode_; }
  const Oracle& oracle() const { return oracle_; }
  double rest_duration_s() const { return rest_duration_s_; }

 private:
  void SleepUntil(double t_s) const;

  Oracle oracle_;
  ClockMode mode_;
  double rest_duration_s_;
  std::chrono::steady_clock::time_point epoch_;
  double sim_now_s_ = 0;
  std::optional<Event> current_;
  std::optional<Event> previous_;
};

}  // namespace notereach::sim
