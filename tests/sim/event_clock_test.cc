#include "notereach/sim/event_clock.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace notereach::sim {
namespace {

Eigen::Vector2d CenterOf(const Layout& layout, const std::string& note, double duration_s) {
  for (const Key& k : layout.keys) {
    if (k.sound == Sound{note, duration_s}) return k.center_K();
  }
  ADD_FAILURE() << "no key " << note << ":" << duration_s;
  return Eigen::Vector2d::Zero();
}

TEST(EventClockTest, KeyUnderObjectFixesEventAndEventsChainBackToBack) {
  const Layout layout = Unimodal();
  EventClock clock(Oracle(layout), ClockMode::kSimulated);
  EXPECT_EQ(clock.num_events(), 0);
  EXPECT_FALSE(clock.current().has_value());

  const std::vector<Sound> sequence = {{"C", 0.5}, {"F", 1.0}, {"D", 0.5}, {"E", 2.0}};
  double expected_start_s = 0;
  for (std::size_t i = 0; i < sequence.size(); ++i) {
    const Eigen::Vector2d p = CenterOf(layout, sequence[i].note, sequence[i].duration_s);
    const Event e = clock.Begin(p);
    EXPECT_EQ(e.index, static_cast<int>(i));
    EXPECT_EQ(e.sound, sequence[i]);
    ASSERT_TRUE(e.key.has_value());
    EXPECT_EQ(*e.key, *clock.oracle().KeyAt(p));
    EXPECT_DOUBLE_EQ(e.start_s, expected_start_s);
    EXPECT_DOUBLE_EQ(e.end_s, e.start_s + sequence[i].duration_s);
    EXPECT_DOUBLE_EQ(clock.now_s(), e.start_s);
    EXPECT_DOUBLE_EQ(clock.remaining_s(), sequence[i].duration_s);
    EXPECT_DOUBLE_EQ(clock.WaitUntilEnd(), e.end_s);
    expected_start_s = e.end_s;
  }
  EXPECT_EQ(clock.num_events(), 4);
}

TEST(EventClockTest, RobotPerceivesPreviousEventOnlyOnceNextHasBegun) {
  const Layout layout = Unimodal();
  EventClock clock(Oracle(layout), ClockMode::kSimulated);
  EXPECT_FALSE(clock.perceivable().has_value());
  clock.Begin(CenterOf(layout, "A", 1.0));
  EXPECT_FALSE(clock.perceivable().has_value()) << "event 0 cannot be heard whole yet";
  clock.WaitUntilEnd();
  EXPECT_FALSE(clock.perceivable().has_value()) << "its IOI is known only when event 1 starts";
  clock.Begin(CenterOf(layout, "G", 0.5));
  ASSERT_TRUE(clock.perceivable().has_value());
  EXPECT_EQ(clock.perceivable()->index, 0);
  EXPECT_EQ(clock.perceivable()->sound, (Sound{"A", 1.0}));
  EXPECT_EQ(clock.current()->index, 1);
}

TEST(EventClockTest, KeyIsReadAtTheStartInstantNotWhenTheCallerIsReady) {
  const Layout layout = Unimodal();
  EventClock clock(Oracle(layout), ClockMode::kSimulated);
  clock.Begin(CenterOf(layout, "B", 0.5));
  // The robot thinks for 1.7 s: the music does not wait, the next event is still due at 0.5 s.
  clock.Advance(1.7);
  const Event e = clock.Begin(CenterOf(layout, "C", 1.0));
  EXPECT_DOUBLE_EQ(e.start_s, 0.5);
  EXPECT_DOUBLE_EQ(clock.now_s(), 1.7);
  EXPECT_DOUBLE_EQ(clock.remaining_s(), 1.5 - 1.7);
  EXPECT_DOUBLE_EQ(clock.WaitUntilEnd(), 1.7) << "already past the end: nothing to wait for";
}

TEST(EventClockTest, PositionsOffTheKeyboardAreClamped) {
  const Oracle oracle(Unimodal());
  EventClock clock(oracle, ClockMode::kSimulated);
  const Eigen::Vector2d far(-0.3, 5.0);
  const Event e = clock.Begin(far);
  EXPECT_TRUE(oracle.OnKeyboard(e.p_K));
  EXPECT_EQ(e.key, oracle.KeyAt(oracle.Clamp(far)));
  EXPECT_EQ(e.sound, (Sound{"A", 2.0})) << "top-left key";
}

TEST(EventClockTest, MultimodalHalvesGiveTheSameSoundFromDifferentKeys) {
  const Layout layout = Multimodal();
  EventClock clock(Oracle(layout), ClockMode::kSimulated);
  const Event left = clock.Begin({0.03, 0.05});   // Column 1 (B), middle row.
  const Event right = clock.Begin({0.17, 0.05});  // Column 8 (B), middle row.
  EXPECT_EQ(left.sound, right.sound);
  EXPECT_EQ(left.sound, (Sound{"B", 1.0}));
  EXPECT_NE(left.key, right.key);
}

TEST(EventClockTest, GapsInUserLayoutsAreSilentRests) {
  Layout layout;
  layout.name = "gappy";
  layout.width_m = 0.10;
  layout.height_m = 0.04;
  layout.keys.push_back(Key{Sound{"C", 1.0}, 0.0, 0.0, 0.04, 0.04, 0, 0});
  layout.keys.push_back(Key{Sound{"E", 2.0}, 0.06, 0.0, 0.10, 0.04, 1, 0});
  EventClock clock(Oracle(layout), ClockMode::kSimulated);
  EXPECT_DOUBLE_EQ(clock.rest_duration_s(), 1.0) << "shortest duration of the layout";
  const Event rest = clock.Begin({0.05, 0.02});
  EXPECT_TRUE(rest.silent());
  EXPECT_TRUE(rest.sound.note.empty());
  EXPECT_DOUBLE_EQ(rest.duration_s(), 1.0);
  const Event e = clock.Begin({0.08, 0.02});
  EXPECT_FALSE(e.silent());
  EXPECT_DOUBLE_EQ(e.start_s, 1.0);

  EventClock custom(Oracle(layout), ClockMode::kSimulated, 0.25);
  EXPECT_DOUBLE_EQ(custom.Begin({0.05, 0.02}).duration_s(), 0.25);
}

TEST(EventClockTest, SameCallsGiveSameEvents) {
  auto run = [] {
    EventClock clock(Oracle(Multimodal()), ClockMode::kSimulated);
    std::vector<Event> events;
    for (int i = 0; i < 50; ++i) {
      const double x = 0.28 * std::fmod(0.6180339887 * i, 1.0);
      const double y = 0.12 * std::fmod(0.4142135623 * i, 1.0);
      events.push_back(clock.Begin({x, y}));
      clock.Advance(0.01 * (i % 7));
      clock.WaitUntilEnd();
    }
    return events;
  };
  const std::vector<Event> a = run(), b = run();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].start_s, b[i].start_s);
    EXPECT_EQ(a[i].end_s, b[i].end_s);
    EXPECT_EQ(a[i].key, b[i].key);
    EXPECT_EQ(a[i].sound, b[i].sound);
    if (i > 0) {
      EXPECT_EQ(a[i].start_s, a[i - 1].end_s);
    }
  }
}

TEST(EventClockTest, RejectsBadArguments) {
  EventClock sim(Oracle(Unimodal()), ClockMode::kSimulated);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(sim.Begin({nan, 0.0}), std::invalid_argument);
  EXPECT_THROW(sim.Advance(-0.1), std::invalid_argument);
  EXPECT_THROW(sim.Advance(nan), std::invalid_argument);
  EXPECT_THROW(EventClock(Oracle(Unimodal()), ClockMode::kSimulated, 0.0), std::invalid_argument);
  EXPECT_THROW(EventClock(Oracle(Unimodal()), ClockMode::kSimulated, 11.0), std::invalid_argument);
  EventClock real(Oracle(Unimodal()), ClockMode::kRealTime);
  EXPECT_THROW(real.Advance(0.1), std::logic_error);
  try {
    sim.Advance(-2.5);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("-2.5"), std::string::npos) << e.what();
  }
}

TEST(EventClockTest, RealTimeModeFollowsTheWallClock) {
  // Short keys keep the test fast: 40 ms and 60 ms events.
  const Layout layout = MakeGrid("fast", {"C", "D"}, {0.04, 0.06}, 0.04, 0.04);
  EventClock clock(Oracle(layout), ClockMode::kRealTime);
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const Event first = clock.Begin({0.01, 0.01});  // C, 40 ms.
  EXPECT_GE(clock.now_s(), first.start_s);
  EXPECT_LT(clock.now_s() - first.start_s, 0.2);
  // Called at once: Begin sleeps until the first event ends, then reads the key.
  const Event second = clock.Begin({0.05, 0.05});  // D, 60 ms.
  const double after_second = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_DOUBLE_EQ(second.start_s, first.end_s);
  EXPECT_GE(after_second, 0.04 - 1e-3);
  EXPECT_GE(clock.now_s(), second.start_s);
  clock.WaitUntilEnd();
  const double after_wait = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_GE(after_wait, 0.10 - 1e-3);
  EXPECT_LT(after_wait, 0.10 + 0.5) << "slept far too long";
  EXPECT_GE(clock.now_s(), second.end_s);
  EXPECT_LE(clock.remaining_s(), 0.0);
}

}  // namespace
}  // namespace notereach::sim
