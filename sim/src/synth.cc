#include "notereach/sim/synth.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include "internal.h"

namespace notereach::sim {
namespace {

using internal::kPi;
constexpr double kRate = kSynthSampleRateHz;
constexpr double kReferenceHz = 220.0;  // A3, the lowest natural of the octave.
constexpr double kMaxDurationS = 60.0;

/// Uniform in [0, 1) from the generator's 53 high bits: portable, unlike std:: distributions.
double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
double UniformIn(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * Uniform01(rng);
}

// ---------------------------------------------------------------------------------------------
// Biquads (RBJ audio-EQ cookbook), direct form I in double precision.

enum class BiquadKind { kPeak, kLowPass, kHighShelf };

struct BiquadSpec {
  BiquadKind kind;
  double frequency_hz;
  double q;        // For the shelf: the slope-like Q of the cookbook.
  double gain_db;  // Ignored for the low-pass.
};

struct BiquadCoefficients {
  double b0, b1, b2, a1, a2;  // Normalised by a0.
};

BiquadCoefficients Design(const BiquadSpec& spec) {
  const double w0 = 2 * kPi * spec.frequency_hz / kRate;
  const double cw = std::cos(w0);
  const double alpha = std::sin(w0) / (2 * spec.q);
  const double a = std::pow(10.0, spec.gain_db / 40.0);
  double b0 = 1, b1 = 0, b2 = 0, a0 = 1, a1 = 0, a2 = 0;
  switch (spec.kind) {
    case BiquadKind::kPeak:
      b0 = 1 + alpha * a;
      b1 = -2 * cw;
      b2 = 1 - alpha * a;
      a0 = 1 + alpha / a;
      a1 = -2 * cw;
      a2 = 1 - alpha / a;
      break;
    case BiquadKind::kLowPass:
      b0 = (1 - cw) / 2;
      b1 = 1 - cw;
      b2 = (1 - cw) / 2;
      a0 = 1 + alpha;
      a1 = -2 * cw;
      a2 = 1 - alpha;
      break;
    case BiquadKind::kHighShelf: {
      const double sa = 2 * std::sqrt(a) * alpha;
      b0 = a * ((a + 1) + (a - 1) * cw + sa);
      b1 = -2 * a * ((a - 1) + (a + 1) * cw);
      b2 = a * ((a + 1) + (a - 1) * cw - sa);
      a0 = (a + 1) - (a - 1) * cw + sa;
      a1 = 2 * ((a - 1) - (a + 1) * cw);
      a2 = (a + 1) - (a - 1) * cw - sa;
      break;
    }
  }
  return {b0 / a0, b1 / a0, b2 / a0, a1 / a0, a2 / a0};
}

double MagnitudeAt(const BiquadCoefficients& c, double frequency_hz) {
  const std::complex<double> z1 = std::polar(1.0, -2 * kPi * frequency_hz / kRate);
  const std::complex<double> z2 = z1 * z1;
  return std::abs((c.b0 + c.b1 * z1 + c.b2 * z2) / (1.0 + c.a1 * z1 + c.a2 * z2));
}

/// Filters `x` in place through the cascade.
void FilterCascade(const std::vector<BiquadCoefficients>& cascade, std::vector<double>& x) {
  for (const BiquadCoefficients& c : cascade) {
    double x1 = 0, x2 = 0, y1 = 0, y2 = 0;
    for (double& v : x) {
      const double y = c.b0 * v + c.b1 * x1 + c.b2 * x2 - c.a1 * y1 - c.a2 * y2;
      x2 = x1;
      x1 = v;
      y2 = y1;
      y1 = y;
      v = y;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Timbres.

struct TimbreParams {
  double t60_ref_s;       // Decay (−60 dB) of the fundamental at 220 Hz.
  double t60_exponent;    // T60(f0) = t60_ref_s · (220/f0)^t60_exponent.
  double loss_s;          // One-zero loss filter (1−S) + S z⁻¹; 0.5 is darkest.
  double pluck_position;  // β: fraction of the string from the bridge.
  double pick_lowpass;    // One-pole coefficient on the excitation (0 = none).
  double noise_mix;       // Share of fresh noise in the excitation (the rest is the ramp).
  std::vector<BiquadSpec> body;
};

// The timbres' tables are built once and never destroyed (immortal statics): a job the server
// abandoned at shutdown may still be rendering while exit() runs the static destructors.
const TimbreParams& ParamsFor(Timbre timbre) {
  static const TimbreParams& kGuitar = *new TimbreParams{
      .t60_ref_s = 3.0,
      .t60_exponent = 0.8,
      .loss_s = 0.45,
      .pluck_position = 0.18,
      .pick_lowpass = 0.5,
      .noise_mix = 0.2,
      .body = {
          {BiquadKind::kPeak, 102, 6, 8},    // Helmholtz (air) mode.
          {BiquadKind::kPeak, 212, 12, 12},  // Top plate (0,0).
          {BiquadKind::kPeak, 300, 8, -10},  // Anti-resonance between plate modes.
          {BiquadKind::kPeak, 395, 12, 11},  // Top plate (0,1).
          {BiquadKind::kPeak, 540, 10, 7},   // Back plate.
          {BiquadKind::kPeak, 860, 5, -7},
          {BiquadKind::kPeak, 1350, 3, 7},  // Broad formant.
          {BiquadKind::kPeak, 2800, 2, 4},
          {BiquadKind::kLowPass, 5000, 0.707, 0},
      }};
  // The banjo head's (0,1) mode lies among the notes' first partials so that neighbouring notes
  // (B/C, E/F) are coloured differently; the higher modes follow a circular membrane's ratios
  // f_mn / f_01 (zeros of Bessel functions): 1.594, 2.136, 2.296, 2.653, 2.918.
  constexpr double kMembraneHz = 310.0;
  static const TimbreParams& kBanjo = *new TimbreParams{.t60_ref_s = 1.1,
                                   .t60_exponent = 1.0,
                                   .loss_s = 0.22,
                                   .pluck_position = 0.09,
                                   .pick_lowpass = 0.1,
                                   .noise_mix = 0.2,
                                   .body = {
                                       {BiquadKind::kPeak, kMembraneHz, 10, 14},          // (0,1)
                                       {BiquadKind::kPeak, kMembraneHz * 1.594, 10, 10},  // (1,1)
                                       {BiquadKind::kPeak, kMembraneHz * 2.136, 12, 8},   // (2,1)
                                       {BiquadKind::kPeak, kMembraneHz * 2.296, 12, 7},   // (0,2)
                                       {BiquadKind::kPeak, kMembraneHz * 2.653, 12, 6},   // (3,1)
                                       {BiquadKind::kPeak, kMembraneHz * 2.918, 12, 5},   // (1,2)
                                       {BiquadKind::kHighShelf, 1800, 0.8, 8},  // Bright twang.
                                       {BiquadKind::kPeak, 3000, 1.5, 5},
                                       {BiquadKind::kLowPass, 8000, 0.707, 0},
                                   }};
  return timbre == Timbre::kGuitar ? kGuitar : kBanjo;
}

const std::vector<BiquadCoefficients>& BodyFor(Timbre timbre) {
  auto design = [](Timbre t) {
    std::vector<BiquadCoefficients> out;
    for (const BiquadSpec& s : ParamsFor(t).body) out.push_back(Design(s));
    return out;
  };
  static const auto& kGuitar = *new std::vector<BiquadCoefficients>(design(Timbre::kGuitar));
  static const auto& kBanjo = *new std::vector<BiquadCoefficients>(design(Timbre::kBanjo));
  return timbre == Timbre::kGuitar ? kGuitar : kBanjo;
}

/// Phase delay in samples of (1−S) + S z⁻¹ at ω (rad/sample).
double LossPhaseDelay(double s, double w) {
  const std::complex<double> h = (1 - s) + s * std::polar(1.0, -w);
  return -std::arg(h) / w;
}

/// Phase delay in samples of the all-pass (C + z⁻¹)/(1 + C z⁻¹) at ω.
double AllpassPhaseDelay(double c, double w) {
  const std::complex<double> z1 = std::polar(1.0, -w);
  return -std::arg((c + z1) / (1.0 + c * z1)) / w;
}

/// The all-pass coefficient whose phase delay at ω is `delay` ∈ [0.1, 1.1) (Jaffe–Smith tuning;
/// solved exactly at the fundamental by bisection, delay decreases as C grows).
double AllpassForDelay(double delay, double w) {
  double lo = -0.999, hi = 0.999;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (AllpassPhaseDelay(mid, w) > delay) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return 0.5 * (lo + hi);
}

std::int64_t ToSample(double t_s) { return std::llround(t_s * kRate); }

void CheckSound(const Sound& sound) {
  if (!IsValidNote(sound.note)) {
    throw std::invalid_argument("synth: unknown note '" + sound.note +
                                "' (expected A..G with optional # or b)");
  }
  if (!(sound.duration_s > 0) || !(sound.duration_s <= kMaxDurationS)) {
    std::ostringstream msg;
    msg << "synth: duration of note " << sound.note << " must be in (0, " << kMaxDurationS
        << "] s, got " << sound.duration_s;
    throw std::invalid_argument(msg.str());
  }
}

/// Mixes `ev` into `out`, whose first sample is at absolute position `out_start`.
void MixInto(const RenderedEvent& ev, std::int64_t out_start, std::vector<float>& out) {
  const std::int64_t out_end = out_start + static_cast<std::int64_t>(out.size());
  const std::int64_t ev_end = ev.start_sample + static_cast<std::int64_t>(ev.samples.size());
  const std::int64_t lo = std::max(out_start, ev.start_sample);
  const std::int64_t hi = std::min(out_end, ev_end);
  for (std::int64_t i = lo; i < hi; ++i) {
    out[static_cast<std::size_t>(i - out_start)] +=
        ev.samples[static_cast<std::size_t>(i - ev.start_sample)];
  }
}

}  // namespace

Timbre ParseTimbre(std::string_view name) {
  if (name == "guitar") return Timbre::kGuitar;
  if (name == "banjo") return Timbre::kBanjo;
  throw std::invalid_argument("unknown timbre '" + std::string(name) + "' (known: guitar, banjo)");
}

std::string TimbreName(Timbre timbre) { return timbre == Timbre::kGuitar ? "guitar" : "banjo"; }

double NoteFrequencyHz(const std::string& note) {
  if (!IsValidNote(note)) {
    throw std::invalid_argument("unknown note '" + note + "' (expected A..G with optional # or b)");
  }
  // Semitones above A3 of the naturals A B C D E F G (A3 … G4).
  static constexpr std::array<int, 7> kSemitones = {0, 2, 3, 5, 7, 8, 10};
  int semitones = kSemitones[static_cast<std::size_t>(note[0] - 'A')];
  if (note.size() == 2) semitones += note[1] == '#' ? 1 : -1;
  return kReferenceHz * std::pow(2.0, semitones / 12.0);
}

Synth::Synth(Timbre timbre, SynthOptions options) : timbre_(timbre), options_(options) {
  auto bad = [](const char* what, double v) {
    std::ostringstream msg;
    msg << "SynthOptions: " << what << ", got " << v;
    throw std::invalid_argument(msg.str());
  };
  if (!(options_.peak_amplitude > 0 && options_.peak_amplitude <= 1)) {
    bad("peak_amplitude must be in (0, 1]", options_.peak_amplitude);
  }
  if (!(options_.amplitude_jitter_db >= 0 && options_.amplitude_jitter_db <= 6)) {
    bad("amplitude_jitter_db must be in [0, 6]", options_.amplitude_jitter_db);
  }
  if (!(options_.detune_cents >= 0 && options_.detune_cents <= 50)) {
    bad("detune_cents must be in [0, 50]", options_.detune_cents);
  }
  if (!(options_.release_s >= 0 && options_.release_s <= 0.1)) {
    bad("release_s must be in [0, 0.1]", options_.release_s);
  }
  release_samples_ = ToSample(options_.release_s);
}

double Synth::BodyGain(double frequency_hz) const {
  double g = 1;
  for (const BiquadCoefficients& c : BodyFor(timbre_)) g *= MagnitudeAt(c, frequency_hz);
  return g;
}

RenderedEvent Synth::RenderEvent(const Sound& sound, double start_s, std::mt19937_64& rng) const {
  CheckSound(sound);
  if (!(start_s >= 0) || !std::isfinite(start_s)) {
    std::ostringstream msg;
    msg << "synth: event start must be finite and >= 0 s, got " << start_s;
    throw std::invalid_argument(msg.str());
  }
  const TimbreParams& p = ParamsFor(timbre_);

  // Per-pluck variation: amplitude, detuning, then the excitation noise (in this order).
  const double gain_db =
      UniformIn(rng, -options_.amplitude_jitter_db, options_.amplitude_jitter_db);
  const double cents = UniformIn(rng, -options_.detune_cents, options_.detune_cents);

  const double f0 = NoteFrequencyHz(sound.note) * std::pow(2.0, cents / 1200.0);
  const double w0 = 2 * kPi * f0 / kRate;
  const double period = kRate / f0;

  // Loop tuning (Jaffe–Smith): N + all-pass delay + loss-filter delay = period, exactly at f0.
  const double s = p.loss_s;
  const double loss_delay = LossPhaseDelay(s, w0);
  const double n_real = std::floor(period - loss_delay - 0.1);
  const int n_delay = static_cast<int>(n_real);
  const double ap_c = AllpassForDelay(period - loss_delay - n_real, w0);

  // Decay: ρ·|H(ω0)| per period gives T60 at the fundamental.
  const double t60 = p.t60_ref_s * std::pow(kReferenceHz / f0, p.t60_exponent);
  const double h_mag = std::abs((1 - s) + s * std::polar(1.0, -w0));
  const double rho = std::min(0.99999, std::pow(10.0, -3.0 / (f0 * t60)) / h_mag);

  // Excitation, one period long: a zero-mean ramp (harmonics ∝ 1/k, the shape of a plucked
  // string's velocity) mixed with fresh noise (per-pluck variation), low-passed (pick hardness),
  // then the pluck-position comb below.
  const int burst = static_cast<int>(std::lround(period));
  std::vector<double> noise(static_cast<std::size_t>(burst));
  double lp = 0;
  for (int i = 0; i < burst; ++i) {
    const double ramp = 1.0 - 2.0 * (i + 0.5) / burst;
    const double u = (1 - p.noise_mix) * ramp + p.noise_mix * UniformIn(rng, -1, 1);
    lp = (1 - p.pick_lowpass) * u + p.pick_lowpass * lp;
    noise[static_cast<std::size_t>(i)] = lp;
  }
  double mean = 0;
  for (double v : noise) mean += v;
  mean /= burst;
  for (double& v : noise) v -= mean;
  const int comb = std::max(1, static_cast<int>(std::lround(p.pluck_position * period)));
  std::vector<double> excitation(static_cast<std::size_t>(burst + comb), 0.0);
  for (int i = 0; i < burst + comb; ++i) {
    const double a = i < burst ? noise[static_cast<std::size_t>(i)] : 0.0;
    const double b = i >= comb ? noise[static_cast<std::size_t>(i - comb)] : 0.0;
    excitation[static_cast<std::size_t>(i)] = a - b;
  }

  RenderedEvent ev;
  ev.start_sample = ToSample(start_s);
  ev.num_sounding = ToSample(start_s + sound.duration_s) - ev.start_sample;
  const std::int64_t total = ev.num_sounding + release_samples_;
  std::vector<double> y(static_cast<std::size_t>(total));

  // String loop: y[n] = x[n] + ρ · L(A(y[n − N])).
  std::vector<double> line(static_cast<std::size_t>(n_delay), 0.0);  // Circular delay.
  std::size_t head = 0;
  double ap_x1 = 0, ap_y1 = 0, loss_x1 = 0;
  for (std::int64_t n = 0; n < total; ++n) {
    const double delayed = line[head];
    const double ap = ap_c * delayed + ap_x1 - ap_c * ap_y1;
    ap_x1 = delayed;
    ap_y1 = ap;
    const double loss = (1 - s) * ap + s * loss_x1;
    loss_x1 = ap;
    const double x = n < static_cast<std::int64_t>(excitation.size())
                         ? excitation[static_cast<std::size_t>(n)]
                         : 0.0;
    const double out = x + rho * loss;
    line[head] = out;
    head = head + 1 == line.size() ? 0 : head + 1;
    y[static_cast<std::size_t>(n)] = out;
  }

  FilterCascade(BodyFor(timbre_), y);

  double peak = 0;
  for (double v : y) peak = std::max(peak, std::abs(v));
  const double scale =
      peak > 0 ? options_.peak_amplitude * std::pow(10.0, gain_db / 20.0) / peak : 0.0;

  ev.samples.resize(static_cast<std::size_t>(total));
  for (std::int64_t n = 0; n < total; ++n) {
    double g = scale;
    if (n >= ev.num_sounding) {  // Damping ramp (raised cosine) once the next event starts.
      const double k = static_cast<double>(n - ev.num_sounding);
      g *= 0.5 * (1 + std::cos(kPi * k / static_cast<double>(release_samples_)));
    }
    ev.samples[static_cast<std::size_t>(n)] =
        static_cast<float>(g * y[static_cast<std::size_t>(n)]);
  }
  return ev;
}

Rendering Synth::RenderSequence(const std::vector<Sound>& sounds, std::mt19937_64& rng) const {
  for (const Sound& sd : sounds) CheckSound(sd);
  Rendering r;
  std::vector<RenderedEvent> events;
  double t_s = 0;
  for (const Sound& sd : sounds) {
    events.push_back(RenderEvent(sd, t_s, rng));
    r.onset_samples.push_back(events.back().start_sample);
    r.onset_s.push_back(static_cast<double>(events.back().start_sample) / kRate);
    t_s += sd.duration_s;
  }
  std::int64_t length = 0;
  for (const RenderedEvent& ev : events) {
    length = std::max(length, ev.start_sample + static_cast<std::int64_t>(ev.samples.size()));
  }
  r.samples.assign(static_cast<std::size_t>(length), 0.0f);
  for (const RenderedEvent& ev : events) MixInto(ev, 0, r.samples);
  return r;
}

Rendering RenderSequence(const std::vector<Sound>& sounds, Timbre timbre, std::mt19937_64& rng) {
  return Synth(timbre).RenderSequence(sounds, rng);
}

SynthStream::SynthStream(Timbre timbre, SynthOptions options) : synth_(timbre, options) {}

void SynthStream::Play(const Sound& sound, double start_s, std::mt19937_64& rng) {
  if (std::isfinite(start_s) && ToSample(start_s) < position_) {
    std::ostringstream msg;
    msg << "SynthStream::Play: event at " << start_s << " s starts before audio already pulled ("
        << position_s() << " s)";
    throw std::invalid_argument(msg.str());
  }
  pending_.push_back(synth_.RenderEvent(sound, start_s, rng));
}

std::vector<float> SynthStream::Pull(std::int64_t num_samples) {
  if (num_samples < 0) {
    throw std::invalid_argument("SynthStream::Pull: negative sample count " +
                                std::to_string(num_samples));
  }
  std::vector<float> out(static_cast<std::size_t>(num_samples), 0.0f);
  for (const RenderedEvent& ev : pending_) MixInto(ev, position_, out);
  position_ += num_samples;
  std::erase_if(pending_, [&](const RenderedEvent& ev) {
    return ev.start_sample + static_cast<std::int64_t>(ev.samples.size()) <= position_;
  });
  return out;
}

std::vector<float> SynthStream::PullUntil(double t_s) {
  if (!std::isfinite(t_s)) {
    throw std::invalid_argument("SynthStream::PullUntil: time must be finite");
  }
  return Pull(std::max<std::int64_t>(0, ToSample(t_s) - position_));
}

}  // namespace notereach::sim
