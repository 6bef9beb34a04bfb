#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "notereach/sim/keyboard.h"

namespace notereach::sim {

/// Sample rate of everything the synthesizer renders (mono, float in [−1, 1]).
inline constexpr int kSynthSampleRateHz = 22050;

/// A plucked-string instrument.
enum class Timbre {
  kGuitar,  ///< Nylon-like string, long decay, wooden body (plate and air modes, broad formants).
  kBanjo,   ///< Steel string on a membrane: brighter, faster decay, drum-head resonances.
};

/// "guitar" or "banjo". Throws std::invalid_argument naming the bad name and the known ones.
Timbre ParseTimbre(std::string_view name);
/// The name ParseTimbre accepts for `timbre`.
std::string TimbreName(Timbre timbre);

/// Fundamental frequency of a note name. The seven naturals span one octave from A3:
/// A3 = 220 Hz, B3 ≈ 246.94, C4 ≈ 261.63, D4 ≈ 293.66, E4 ≈ 329.63, F4 ≈ 349.23, G4 = 392 Hz
/// (equal temperament, A4 = 440 Hz); '#' raises and 'b' lowers by one semitone (Ab = G#3 ≈
/// 207.65 Hz, G# ≈ 415.30 Hz). Throws std::invalid_argument on anything IsValidNote rejects.
double NoteFrequencyHz(const std::string& note);

/// Knobs of the synthesizer. Defaults are what the keyboard uses; the trade-offs are noted.
struct SynthOptions {
  /// Peak amplitude of a pluck before per-pluck variation. 0.5 leaves 6 dB of headroom for the
  /// overlap of a release with the next attack and for the variation.
  double peak_amplitude = 0.5;
  /// Per-pluck amplitude variation, uniform in ±this many dB.
  double amplitude_jitter_db = 1.5;
  /// Per-pluck detuning, uniform in ±this many cents. Keep it small: pitch is what tells notes
  /// apart.
  double detune_cents = 3.0;
  /// Length of the damping ramp applied when an event ends (the next one starts); a few ms keep
  /// onsets clean without a click.
  double release_s = 0.005;
};

/// One rendered event: samples starting at `start_sample` (= round(start_s · rate)), made of the
/// note's `num_sounding` samples followed by the release ramp.
struct RenderedEvent {
  std::int64_t start_sample = 0;
  std::int64_t num_sounding = 0;  ///< round(end_s · rate) − start_sample.
  std::vector<float> samples;     ///< num_sounding + release samples.
};

/// A whole rendered sequence with its ground truth (for tests and evaluation only: the robot
/// never sees onsets it did not detect itself).
struct Rendering {
  std::vector<float> samples;               ///< Mono, kSynthSampleRateHz.
  std::vector<std::int64_t> onset_samples;  ///< True onset of each event, sample-exact.
  std::vector<double> onset_s;              ///< The same in seconds.
  double sample_rate_hz = kSynthSampleRateHz;
};

/// Plucked-string synthesizer: extended Karplus–Strong (Jaffe & Smith 1983) plus a fixed body.
///
/// Per pluck: a noise burst one period long, low-passed (pick hardness) and comb-filtered at the
/// pluck position (x[n] − x[n − βP]), excites a string loop of period P = rate/f0 made of an
/// integer delay, a first-order all-pass tuning the fractional part exactly at f0, and a
/// one-zero loss filter (1−S) + S z⁻¹ scaled by ρ so that the fundamental decays by 60 dB in
/// T60(f0) = T60(220 Hz) · (220/f0)^α: higher notes die faster and lose their upper partials
/// sooner (pitch-dependent damping). The string drives a FIXED body filter per timbre (a cascade
/// of resonant peaking biquads: plate/air modes and formants for the guitar, the modes of a
/// circular membrane for the banjo), so the spectral envelope that MFCCs see changes with pitch.
///
/// A rendering depends only on (Sound, Timbre, options, rng state): the two halves of the
/// multimodal layout sound the same. Per pluck the rng draws the amplitude, the detuning and the
/// excitation noise, nothing else (no timing jitter: onsets are those of the event clock).
/// Deterministic: the same rng state gives the same samples on every platform with IEEE floats
/// (the rng's bits are turned into numbers without std:: distributions).
class Synth {
 public:
  /// Throws std::invalid_argument on non-finite or out-of-range options (peak amplitude in
  /// (0, 1], jitter in [0, 6] dB, detune in [0, 50] cents, release in [0, 0.1] s).
  explicit Synth(Timbre timbre, SynthOptions options = {});

  Timbre timbre() const { return timbre_; }
  const SynthOptions& options() const { return options_; }
  double sample_rate_hz() const { return kSynthSampleRateHz; }
  std::int64_t release_samples() const { return release_samples_; }

  /// Renders one event that starts at `start_s` ≥ 0 and lasts sound.duration_s, then is damped
  /// over options().release_s. Throws std::invalid_argument on an unknown note, a duration not
  /// in (0, 60] s or a bad start.
  RenderedEvent RenderEvent(const Sound& sound, double start_s, std::mt19937_64& rng) const;

  /// Renders events back to back from t = 0 (each starts when the previous one ends), mixing
  /// each release into the next attack. Throws like RenderEvent.
  Rendering RenderSequence(const std::vector<Sound>& sounds, std::mt19937_64& rng) const;

  /// The body filter's magnitude response at `frequency_hz` (linear gain), for inspection.
  double BodyGain(double frequency_hz) const;

 private:
  Timbre timbre_;
  SynthOptions options_;
  std::int64_t release_samples_;
};

/// Convenience: Synth(timbre).RenderSequence(sounds, rng).
Rendering RenderSequence(const std::vector<Sound>& sounds, Timbre timbre, std::mt19937_64& rng);

/// Streaming mixer for the learning loop: Play() events as the clock begins them, Pull() audio as
/// it is heard. Releases overlap the next attack exactly as in Synth::RenderSequence, so playing
/// back-to-back events and pulling everything gives the same samples as RenderSequence.
class SynthStream {
 public:
  explicit SynthStream(Timbre timbre, SynthOptions options = {});

  /// Schedules an event; `start_s` must not lie before audio already pulled (throws
  /// std::invalid_argument with both times). Throws like Synth::RenderEvent.
  void Play(const Sound& sound, double start_s, std::mt19937_64& rng);

  /// Returns the next `num_samples` samples (silence where nothing plays).
  std::vector<float> Pull(std::int64_t num_samples);
  /// Returns the samples from position_samples() up to round(t_s · rate) (none if already
  /// past).
  std::vector<float> PullUntil(double t_s);

  /// Number of samples pulled so far.
  std::int64_t position_samples() const { return position_; }
  double position_s() const { return static_cast<double>(position_) / kSynthSampleRateHz; }
  const Synth& synth() const { return synth_; }

 private:
  Synth synth_;
  std::int64_t position_ = 0;
  std::vector<RenderedEvent> pending_;  ///< Events not yet fully pulled.
};

}  // namespace notereach::sim
