// Issue 14, item 1: every reach is bounded in simulated and wall time and honours a stop within a
// physics step; layouts whose keys no fingertip can hit are refused.
#include "notereach/sim/controller.h"

#include <gtest/gtest.h>

#include <chrono>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>

#include "notereach/sim/keyboard.h"
#include "notereach/sim/reach_world.h"

namespace notereach::sim {
namespace {

// The layout of the probe: one key 1 µm wide.
Layout TinyKeyLayout() {
  Layout l;
  l.name = "tiny";
  l.width_m = 0.3;
  l.height_m = 0.15;
  l.keys.push_back(Key{Sound{"C", 0.5}, 0.1, 0.05, 0.100001, 0.050001, 0, 0});
  return l;
}

std::string Thrown(const Layout& layout) {
  try {
    ValidateLayout(layout);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(ControllerBounds, ReachStopsWithinAStepOfTheInterrupt) {
  ReachWorld world;
  Controller& c = world.controller();
  long steps = 0, steps_at_interrupt = -1;
  c.set_step_observer([&](double, const Eigen::Vector2d&) { ++steps; });
  c.set_interrupt([&] {
    if (steps >= 200 && steps_at_interrupt < 0) steps_at_interrupt = steps;
    return steps_at_interrupt >= 0;
  });
  const double T = c.options().max_movement_time_s;  // the longest reach there is
  const Eigen::Vector2d goal(0.25, 0.1);
  try {
    world.Reach(goal, T);
    FAIL() << "the reach was not interrupted";
  } catch (const ReachInterrupted& e) {
    // Braked to rest, within the stop ramp and the settling bound, never the rest of the reach.
    const ControllerOptions& o = c.options();
    const double dt = world.arm().time_step_s();
    EXPECT_NEAR(e.result.time_to_tolerance_s, static_cast<double>(steps_at_interrupt) * dt, 1e-9);
    EXPECT_LE(e.result.settle_time_s, o.max_stop_s + o.max_settle_s + dt);
    EXPECT_LT(e.result.time_to_done_s, T);
    EXPECT_TRUE(e.result.p_RF.allFinite());
  }
  // The arm can reach again afterwards.
  c.set_interrupt({});
  const ReachResult r = world.Reach(goal, 1.5);
  EXPECT_FALSE(r.timed_out);
}

TEST(ControllerBounds, WaitHonoursTheInterruptToo) {
  ReachWorld world;
  Controller& c = world.controller();
  long steps = 0;
  c.set_step_observer([&](double, const Eigen::Vector2d&) { ++steps; });
  c.set_interrupt([&] { return steps >= 10; });
  EXPECT_THROW(c.Wait(100.0), ReachInterrupted);
  EXPECT_LT(steps, 10 + 3000);  // the interrupt's step and the bounded stop ramp, not 100 s
}

TEST(ControllerBounds, EveryReachIsBoundedInSimulatedTime) {
  ReachWorld world;
  const ControllerOptions& o = world.controller().options();
  for (const double T : {o.min_movement_time_s, 1.5, o.max_movement_time_s}) {
    const ReachResult r = world.Reach({0.02, 0.02}, T);
    EXPECT_LE(r.time_to_done_s, T + o.timeout_extra_s + o.max_stop_s + o.max_settle_s + 1e-6) << T;
  }
}

TEST(ControllerBounds, AWallTimeBoundEndsAReach) {
  ReachWorld world;
  ControllerOptions o = world.controller().options();
  o.max_wall_s = 1e-9;  // passes at the first check
  Controller c(world.arm(), world.table(), o);
  const Eigen::Vector2d goal = c.EstimateFingertip() + Eigen::Vector2d(0.03, 0.0);
  std::mt19937_64 rng(1);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW(c.Reach(goal, o.max_movement_time_s, rng), ReachOverrun);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
}

TEST(LayoutValidation, AKeyNoFingertipCanHitIsRefused) {
  // Why the job never ended: a 1 µm key is practically never under the fingertip, so
  // exploration never hears a note and never reaches the point where it checked for a stop.
  const std::string e = Thrown(TinyKeyLayout());
  EXPECT_NE(e.find("layout.keys[0]"), std::string::npos) << e;
  EXPECT_NE(e.find("at least 0.01 m"), std::string::npos) << e;
  Layout ok = TinyKeyLayout();
  ok.keys[0].x1_m = ok.keys[0].x0_m + kMinKeySideM;
  ok.keys[0].y1_m = ok.keys[0].y0_m + kMinKeySideM;
  EXPECT_EQ(Thrown(ok), "");
  EXPECT_EQ(Thrown(Unimodal()), "");
  EXPECT_EQ(Thrown(Multimodal()), "");
}

TEST(LayoutValidation, ErrorsNameTheField) {
  Layout outside = Unimodal();
  outside.keys[2].x1_m = 0.5;
  EXPECT_NE(Thrown(outside).find("layout.keys[2]"), std::string::npos) << Thrown(outside);
  EXPECT_NE(Thrown(outside).find("outside the keyboard"), std::string::npos);
  Layout overlap = Unimodal();
  overlap.keys[1].x0_m = 0.02;
  EXPECT_NE(Thrown(overlap).find("overlaps layout.keys[0]"), std::string::npos) << Thrown(overlap);
  Layout negative = Unimodal();
  negative.keys[0].column = -1;
  EXPECT_NE(Thrown(negative).find("layout.keys[0]"), std::string::npos) << Thrown(negative);
  Layout infinite = Unimodal();
  infinite.keys[0].y1_m = std::numeric_limits<double>::infinity();
  EXPECT_NE(Thrown(infinite).find("finite"), std::string::npos) << Thrown(infinite);
}

}  // namespace
}  // namespace notereach::sim
