// lab::RenderPlayed: what the robot played, rendered for a listener.
#include "notereach/lab/played_audio.h"

#include <gtest/gtest.h>

#include <random>

namespace notereach::lab {
namespace {

Eigen::Vector2d CenterOf(const sim::Layout& layout, const sim::Sound& sound) {
  for (const sim::Key& k : layout.keys) {
    if (k.sound == sound) return k.center_K();
  }
  ADD_FAILURE() << "no key plays " << sound.note;
  return Eigen::Vector2d::Zero();
}

// Trials whose notes follow each other without a gap sound exactly like the synthesizer's own
// back-to-back rendering of those notes (an independent path: Synth::RenderSequence).
TEST(RenderPlayed, BackToBackTrialsSoundLikeTheSequence) {
  const sim::Layout layout = sim::Unimodal();
  const std::vector<sim::Sound> notes = sim::ParseSequence("C:0.5 F:1 D:0.5 E:2");
  std::vector<PlayedTrial> trials;
  for (std::size_t k = 1; k < notes.size(); ++k) {
    PlayedTrial t;
    if (k == 1) t.start_K = CenterOf(layout, notes[0]);
    t.touch_K = CenterOf(layout, notes[k]);
    t.time_available_s = notes[k - 1].duration_s;
    trials.push_back(t);
  }
  for (const std::uint64_t seed : {1u, 7u, 1234u}) {
    const sim::Rendering played = RenderPlayed(layout, sim::Timbre::kGuitar, trials, seed);
    std::mt19937_64 rng(seed);
    const sim::Rendering expected = sim::Synth(sim::Timbre::kGuitar).RenderSequence(notes, rng);
    ASSERT_EQ(played.onset_samples, expected.onset_samples) << seed;
    ASSERT_GE(played.samples.size(), expected.samples.size() - 1);
    for (std::size_t i = 0; i + 1 < expected.samples.size(); ++i) {
      ASSERT_FLOAT_EQ(played.samples[i], expected.samples[i]) << "sample " << i << ", seed " << seed;
    }
  }
}

// Onsets are the running sums of the times available; a touch on no key sounds nothing; the same
// seed gives the same samples.
TEST(RenderPlayed, OnsetsFollowTheTimesAvailableAndGapsAreSilent) {
  sim::Layout gaps = sim::MakeGrid("gaps", {"C", "D"}, {0.5}, 0.04, 0.04);
  gaps.width_m = 0.2;  // x in [0.08, 0.2) is no key
  PlayedTrial a, b, c;
  a.touch_K = {0.01, 0.01};
  a.time_available_s = 0.25;
  b.touch_K = {0.15, 0.01};  // on no key
  b.time_available_s = 0.5;
  c.touch_K = {0.05, 0.01};
  c.time_available_s = 0.75;
  const sim::Rendering r = RenderPlayed(gaps, sim::Timbre::kBanjo, {a, b, c}, 3);
  ASSERT_EQ(r.onset_s.size(), 2u);
  EXPECT_DOUBLE_EQ(r.onset_s[0], 0.25);
  EXPECT_DOUBLE_EQ(r.onset_s[1], 1.5);
  const auto at = [&](double t) { return static_cast<std::size_t>(t * r.sample_rate_hz); };
  for (std::size_t i = 0; i < at(0.25); ++i) ASSERT_EQ(r.samples[i], 0.0f) << i;
  EXPECT_EQ(r.samples, RenderPlayed(gaps, sim::Timbre::kBanjo, {a, b, c}, 3).samples);
  EXPECT_NE(r.samples, RenderPlayed(gaps, sim::Timbre::kBanjo, {a, b, c}, 4).samples);
  EXPECT_TRUE(RenderPlayed(gaps, sim::Timbre::kBanjo, {}, 3).samples.empty());
  b.time_available_s = -1;
  EXPECT_THROW(RenderPlayed(gaps, sim::Timbre::kBanjo, {a, b}, 3), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::lab
