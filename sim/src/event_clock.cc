#include "notereach/sim/event_clock.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace notereach::sim {
namespace {

double ShortestDuration(const Layout& layout) {
  double shortest = std::numeric_limits<double>::infinity();
  for (const Key& k : layout.keys) shortest = std::min(shortest, k.sound.duration_s);
  return shortest;
}

}  // namespace

EventClock::EventClock(Oracle oracle, ClockMode mode, std::optional<double> rest_duration_s)
    : oracle_(std::move(oracle)),
      mode_(mode),
      rest_duration_s_(rest_duration_s.value_or(ShortestDuration(oracle_.layout()))),
      epoch_(std::chrono::steady_clock::now()) {
  if (!(rest_duration_s_ > 0) || !(rest_duration_s_ <= 10.0)) {
    std::ostringstream msg;
    msg << "EventClock: rest duration must be in (0, 10] s, got " << rest_duration_s_;
    throw std::invalid_argument(msg.str());
  }
}

double EventClock::now_s() const {
  if (mode_ == ClockMode::kSimulated) return sim_now_s_;
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - epoch_).count();
}

double EventClock::remaining_s() const {
  if (!current_) return std::numeric_limits<double>::infinity();
  return current_->end_s - now_s();
}

void EventClock::SleepUntil(double t_s) const {
  const auto deadline = epoch_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                     std::chrono::duration<double>(t_s));
  std::this_thread::sleep_until(deadline);
}

const Event& EventClock::Begin(const Eigen::Vector2d& p_K) {
  if (!p_K.allFinite()) {
    std::ostringstream msg;
    msg << "EventClock::Begin: object position must be finite, got (" << p_K.x() << ", " << p_K.y()
        << ")";
    throw std::invalid_argument(msg.str());
  }
  double start_s = current_ ? current_->end_s : now_s();
  if (current_) {
    if (mode_ == ClockMode::kRealTime) {
      if (now_s() < start_s) SleepUntil(start_s);
    } else {
      sim_now_s_ = std::max(sim_now_s_, start_s);
    }
  }
  Event e;
  e.index = current_ ? current_->index + 1 : 0;
  e.start_s = start_s;
  e.p_K = oracle_.Clamp(p_K);
  e.key = oracle_.KeyAt(e.p_K);
  if (e.key) {
    e.sound = oracle_.layout().keys[static_cast<std::size_t>(*e.key)].sound;
  } else {
    e.sound = Sound{"", rest_duration_s_};
  }
  e.end_s = start_s + e.sound.duration_s;
  previous_ = std::move(current_);
  current_ = std::move(e);
  return *current_;
}

double EventClock::WaitUntilEnd() {
  if (current_) {
    if (mode_ == ClockMode::kRealTime) {
      if (now_s() < current_->end_s) SleepUntil(current_->end_s);
    } else {
      sim_now_s_ = std::max(sim_now_s_, current_->end_s);
    }
  }
  return now_s();
}

void EventClock::Advance(double dt_s) {
  if (mode_ != ClockMode::kSimulated) {
    throw std::logic_error("EventClock::Advance: only a simulated clock can be advanced");
  }
  if (!(dt_s >= 0) || !std::isfinite(dt_s)) {
    std::ostringstream msg;
    msg << "EventClock::Advance: dt_s must be finite and >= 0, got " << dt_s;
    throw std::invalid_argument(msg.str());
  }
  sim_now_s_ += dt_s;
}

}  // namespace notereach::sim
