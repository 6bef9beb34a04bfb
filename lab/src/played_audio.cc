#include "notereach/lab/played_audio.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace notereach::lab {

sim::Rendering RenderPlayed(const sim::Layout& layout, sim::Timbre timbre, const std::vector<PlayedTrial>& trials,
                            std::uint64_t seed) {
  const sim::Oracle oracle(layout);
  std::mt19937_64 rng(seed);
  sim::SynthStream stream(timbre);
  sim::Rendering out;
  double end_s = 0;
  const auto play = [&](const Eigen::Vector2d& touch, double onset_s) {
    const std::optional<int> key = oracle.KeyAt(touch);
    if (!key) return;
    const sim::Sound& sound = layout.keys[static_cast<std::size_t>(*key)].sound;
    stream.Play(sound, onset_s, rng);
    out.onset_s.push_back(onset_s);
    out.onset_samples.push_back(std::llround(onset_s * sim::kSynthSampleRateHz));
    end_s = std::max(end_s, onset_s + sound.duration_s + stream.synth().options().release_s);
  };
  double t = 0;
  if (!trials.empty() && trials.front().start_K) play(*trials.front().start_K, 0);
  for (const PlayedTrial& trial : trials) {
    if (!std::isfinite(trial.time_available_s) || trial.time_available_s < 0) {
      throw std::invalid_argument("RenderPlayed: time available must be finite and non-negative");
    }
    t += trial.time_available_s;
    play(trial.touch_K, t);
  }
  end_s = std::max(end_s, t);
  out.samples = stream.PullUntil(end_s);
  out.sample_rate_hz = sim::kSynthSampleRateHz;
  return out;
}

}  // namespace notereach::lab
