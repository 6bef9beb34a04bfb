#include "notereach/sim/synth.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "notereach/sim/wav.h"

namespace notereach::sim {
namespace {

constexpr double kRateHz = kSynthSampleRateHz;
const std::vector<std::string> kNaturals = {"A", "B", "C", "D", "E", "F", "G"};

/// |DTFT| of a Hann-windowed segment at frequency f.
double MagnitudeAt(const std::vector<float>& x, std::size_t begin, std::size_t length, double f) {
  std::complex<double> acc = 0;
  const std::complex<double> step = std::polar(1.0, -2 * std::numbers::pi * f / kRateHz);
  std::complex<double> phase = 1;
  for (std::size_t n = 0; n < length; ++n) {
    const double w = 0.5 - 0.5 * std::cos(2 * std::numbers::pi * static_cast<double>(n) /
                                          static_cast<double>(length - 1));
    acc += w * static_cast<double>(x[begin + n]) * phase;
    phase *= step;
  }
  return std::abs(acc);
}

/// Frequency of the spectral peak within ±40 cents of `guess_hz`, found on a 0.5-cent grid and
/// refined by a parabola through the log magnitudes.
double PeakFrequencyHz(const std::vector<float>& x, double guess_hz) {
  const std::size_t begin = static_cast<std::size_t>(0.02 * kRateHz);
  const std::size_t length = static_cast<std::size_t>(0.8 * kRateHz);
  constexpr double kStepCents = 0.5;
  std::vector<double> mags;
  for (double c = -40; c <= 40 + 1e-9; c += kStepCents) {
    mags.push_back(std::log(MagnitudeAt(x, begin, length, guess_hz * std::pow(2, c / 1200))));
  }
  const auto best =
      static_cast<std::size_t>(std::max_element(mags.begin(), mags.end()) - mags.begin());
  double offset = 0;
  if (best > 0 && best + 1 < mags.size()) {
    const double a = mags[best - 1], b = mags[best], c = mags[best + 1];
    offset = 0.5 * (a - c) / (a - 2 * b + c);
  }
  const double cents = -40 + (static_cast<double>(best) + offset) * kStepCents;
  return guess_hz * std::pow(2, cents / 1200);
}

double Cents(double f, double reference) { return 1200 * std::log2(f / reference); }

double Rms(const std::vector<float>& x, std::size_t begin, std::size_t end) {
  double s = 0;
  for (std::size_t i = begin; i < end; ++i) s += static_cast<double>(x[i]) * x[i];
  return std::sqrt(s / static_cast<double>(end - begin));
}

/// Spectral centroid of a segment (Hz), from a coarse DFT on 64 bins up to 8 kHz.
double SpectralCentroidHz(const std::vector<float>& x, std::size_t begin, std::size_t length) {
  double num = 0, den = 0;
  for (int k = 1; k <= 64; ++k) {
    const double f = 125.0 * k;
    const double m = MagnitudeAt(x, begin, length, f);
    num += f * m;
    den += m;
  }
  return num / den;
}

TEST(SynthTest, NotesMapToOneOctaveFromA3) {
  EXPECT_DOUBLE_EQ(NoteFrequencyHz("A"), 220.0);
  EXPECT_NEAR(NoteFrequencyHz("B"), 246.94, 0.01);
  EXPECT_NEAR(NoteFrequencyHz("C"), 261.63, 0.01);
  EXPECT_NEAR(NoteFrequencyHz("D"), 293.66, 0.01);
  EXPECT_NEAR(NoteFrequencyHz("E"), 329.63, 0.01);
  EXPECT_NEAR(NoteFrequencyHz("F"), 349.23, 0.01);
  EXPECT_NEAR(NoteFrequencyHz("G"), 392.00, 0.01);
  EXPECT_NEAR(NoteFrequencyHz("G#"), 415.30, 0.01);
  EXPECT_NEAR(NoteFrequencyHz("Ab"), 207.65, 0.01);
  EXPECT_DOUBLE_EQ(NoteFrequencyHz("C#"), NoteFrequencyHz("Db"));
  EXPECT_DOUBLE_EQ(NoteFrequencyHz("E#"), NoteFrequencyHz("F"));
  for (const char* bad : {"", "H", "a", "C##", "Cx", "do"}) {
    EXPECT_THROW(NoteFrequencyHz(bad), std::invalid_argument) << bad;
  }
}

TEST(SynthTest, ParsesTimbreNames) {
  EXPECT_EQ(ParseTimbre("guitar"), Timbre::kGuitar);
  EXPECT_EQ(ParseTimbre("banjo"), Timbre::kBanjo);
  EXPECT_EQ(ParseTimbre(TimbreName(Timbre::kBanjo)), Timbre::kBanjo);
  try {
    ParseTimbre("ukulele");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("ukulele"), std::string::npos) << what;
    EXPECT_NE(what.find("guitar"), std::string::npos) << what;
  }
}

TEST(SynthTest, PitchIsWithinCentsOfTheNote) {
  SynthOptions exact;
  exact.detune_cents = 0;
  for (Timbre timbre : {Timbre::kGuitar, Timbre::kBanjo}) {
    const Synth synth(timbre, exact);
    std::mt19937_64 rng(11);
    for (const std::string note : {"A", "B", "C", "D", "E", "F", "G", "C#"}) {
      const RenderedEvent ev = synth.RenderEvent({note, 1.0}, 0.0, rng);
      const double f0 = NoteFrequencyHz(note);
      const double measured = PeakFrequencyHz(ev.samples, f0);
      EXPECT_LT(std::abs(Cents(measured, f0)), 2.0)
          << TimbreName(timbre) << " " << note << ": " << measured << " Hz vs " << f0;
    }
  }
}

TEST(SynthTest, DetuningStaysWithinItsBound) {
  const Synth synth(Timbre::kBanjo);  // Default: ±3 cents.
  std::mt19937_64 rng(5);
  double max_abs_cents = 0, sum_abs_cents = 0;
  constexpr int kPlucks = 12;
  for (int i = 0; i < kPlucks; ++i) {
    const RenderedEvent ev = synth.RenderEvent({"E", 1.0}, 0.0, rng);
    const double c =
        std::abs(Cents(PeakFrequencyHz(ev.samples, NoteFrequencyHz("E")), NoteFrequencyHz("E")));
    max_abs_cents = std::max(max_abs_cents, c);
    sum_abs_cents += c;
  }
  EXPECT_LT(max_abs_cents, synth.options().detune_cents + 2.0);
  EXPECT_GT(sum_abs_cents / kPlucks, 0.2) << "plucks should not all be perfectly in tune";
}

TEST(SynthTest, SameSeedGivesIdenticalSamplesAndWavBytes) {
  const std::vector<Sound> seq = {{"C", 0.5}, {"F", 0.5}, {"D", 1.0}, {"E", 0.5}};
  for (Timbre timbre : {Timbre::kGuitar, Timbre::kBanjo}) {
    std::mt19937_64 a(42), b(42);
    const Rendering ra = RenderSequence(seq, timbre, a);
    const Rendering rb = RenderSequence(seq, timbre, b);
    EXPECT_EQ(ra.samples, rb.samples);
    EXPECT_EQ(ra.onset_samples, rb.onset_samples);
    EXPECT_EQ(EncodeWav16(ra.samples, kSynthSampleRateHz),
              EncodeWav16(rb.samples, kSynthSampleRateHz));
  }
}

TEST(SynthTest, DifferentSeedsGiveDifferentButCloseSounds) {
  const Synth synth(Timbre::kGuitar);
  std::mt19937_64 r1(1), r2(2), r3(3);
  const RenderedEvent a = synth.RenderEvent({"D", 1.0}, 0.0, r1);
  const RenderedEvent b = synth.RenderEvent({"D", 1.0}, 0.0, r2);
  const RenderedEvent other = synth.RenderEvent({"E", 1.0}, 0.0, r3);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  EXPECT_NE(a.samples, b.samples);
  // Loudness within the amplitude jitter (±1.5 dB) plus the excitation's own variation.
  const std::size_t n = a.samples.size();
  EXPECT_LT(std::abs(20 * std::log10(Rms(a.samples, 0, n) / Rms(b.samples, 0, n))), 4.0);
  // Spectra: two plucks of D are much closer to each other than to an E.
  auto spectrum = [](const std::vector<float>& x) {
    std::vector<double> s;
    for (int k = 1; k <= 48; ++k) s.push_back(std::log(MagnitudeAt(x, 0, 8192, 50.0 * k) + 1e-9));
    return s;
  };
  auto distance = [](const std::vector<double>& u, const std::vector<double>& v) {
    double d = 0;
    for (std::size_t i = 0; i < u.size(); ++i) d += (u[i] - v[i]) * (u[i] - v[i]);
    return std::sqrt(d);
  };
  const auto sa = spectrum(a.samples), sb = spectrum(b.samples), so = spectrum(other.samples);
  EXPECT_LT(distance(sa, sb), 0.5 * distance(sa, so));
}

TEST(SynthTest, PeakAmplitudeVariesWithinTheJitter) {
  const Synth synth(Timbre::kBanjo);
  std::mt19937_64 rng(9);
  const double lo = 0.5 * std::pow(10, -1.5 / 20) - 1e-6, hi = 0.5 * std::pow(10, 1.5 / 20) + 1e-6;
  double min_peak = 1, max_peak = 0;
  for (int i = 0; i < 20; ++i) {
    const RenderedEvent ev = synth.RenderEvent({kNaturals[i % 7], 0.5}, 0.0, rng);
    float peak = 0;
    for (float x : ev.samples) {
      ASSERT_TRUE(std::isfinite(x));
      peak = std::max(peak, std::abs(x));
    }
    EXPECT_GE(peak, lo);
    EXPECT_LE(peak, hi);
    min_peak = std::min(min_peak, static_cast<double>(peak));
    max_peak = std::max(max_peak, static_cast<double>(peak));
  }
  EXPECT_GT(max_peak - min_peak, 0.02) << "amplitude should vary from pluck to pluck";
}

TEST(SynthTest, SequenceOnsetsAreSampleExactAndNotesAreDampedAtTheNextOnset) {
  const Synth synth(Timbre::kGuitar);
  const std::vector<Sound> seq = {{"A", 0.5}, {"G", 1.0}, {"C", 2.0}, {"C", 0.5}};
  std::mt19937_64 rng(3);
  const Rendering r = synth.RenderSequence(seq, rng);
  ASSERT_EQ(r.onset_samples.size(), seq.size());
  const std::vector<std::int64_t> expected = {0, 11025, 33075, 77175};
  EXPECT_EQ(r.onset_samples, expected);
  for (std::size_t i = 0; i < seq.size(); ++i) {
    EXPECT_DOUBLE_EQ(r.onset_s[i], static_cast<double>(expected[i]) / kRateHz);
  }
  EXPECT_EQ(static_cast<std::int64_t>(r.samples.size()), 77175 + 11025 + synth.release_samples());
  EXPECT_EQ(synth.release_samples(), 110) << "5 ms";

  // An event ends with its release ramp: nothing of it sounds after end + release.
  std::mt19937_64 rng2(4);
  const RenderedEvent ev = synth.RenderEvent({"A", 0.5}, 1.25, rng2);
  EXPECT_EQ(ev.start_sample, 27563);
  EXPECT_EQ(ev.num_sounding, 11025);
  ASSERT_EQ(static_cast<std::int64_t>(ev.samples.size()),
            ev.num_sounding + synth.release_samples());
  const double before = Rms(ev.samples, ev.samples.size() - 2 * 110, ev.samples.size() - 110);
  const double last = Rms(ev.samples, ev.samples.size() - 20, ev.samples.size());
  EXPECT_LT(last, 0.05 * before) << "the ramp damps the note within a few ms";
}

TEST(SynthTest, StreamingGivesTheSameSamplesAsTheWholeSequence) {
  const std::vector<Sound> seq = {{"B", 0.5}, {"B", 0.5}, {"F", 1.0}, {"D", 0.5}, {"A", 2.0}};
  std::mt19937_64 rng_whole(77), rng_stream(77), chunks(1);
  const Rendering whole = RenderSequence(seq, Timbre::kBanjo, rng_whole);
  SynthStream stream(Timbre::kBanjo);
  std::vector<float> heard;
  double t_s = 0;
  for (const Sound& s : seq) {
    stream.Play(s, t_s, rng_stream);
    t_s += s.duration_s;
    // Pull in uneven chunks, as an audio callback would, up to the next event's start.
    const auto next_start = static_cast<std::int64_t>(std::llround(t_s * kRateHz));
    while (stream.position_samples() < next_start) {
      const auto n = std::min(static_cast<std::int64_t>(1 + chunks() % 3000),
                              next_start - stream.position_samples());
      const std::vector<float> c = stream.Pull(n);
      heard.insert(heard.end(), c.begin(), c.end());
    }
  }
  const std::vector<float> rest = stream.Pull(static_cast<std::int64_t>(whole.samples.size()) -
                                              stream.position_samples() + 100);
  heard.insert(heard.end(), rest.begin(), rest.end());
  ASSERT_GE(heard.size(), whole.samples.size());
  EXPECT_TRUE(std::equal(whole.samples.begin(), whole.samples.end(), heard.begin()));
  EXPECT_TRUE(std::all_of(heard.begin() + static_cast<std::ptrdiff_t>(whole.samples.size()),
                          heard.end(), [](float x) { return x == 0.0f; }));
  std::mt19937_64 rng(1);
  EXPECT_THROW(stream.Play({"C", 0.5}, 0.1, rng), std::invalid_argument) << "in the past";
}

TEST(SynthTest, BanjoIsBrighterAndDecaysFasterThanGuitar) {
  for (const std::string& note : kNaturals) {
    std::mt19937_64 rg(21), rb(21);
    const RenderedEvent g = Synth(Timbre::kGuitar).RenderEvent({note, 2.0}, 0.0, rg);
    const RenderedEvent b = Synth(Timbre::kBanjo).RenderEvent({note, 2.0}, 0.0, rb);
    const auto n = static_cast<std::size_t>(0.1 * kRateHz);
    auto decay_db = [&](const std::vector<float>& x) {
      return 20 * std::log10(Rms(x, 0, n) / Rms(x, static_cast<std::size_t>(1.5 * kRateHz),
                                                static_cast<std::size_t>(1.5 * kRateHz) + n));
    };
    EXPECT_GT(decay_db(b.samples), decay_db(g.samples) + 6.0) << note;
    EXPECT_GT(SpectralCentroidHz(b.samples, 0, 2048), SpectralCentroidHz(g.samples, 0, 2048))
        << note;
    // Higher notes die faster (pitch-dependent damping) on both instruments.
  }
  for (Timbre timbre : {Timbre::kGuitar, Timbre::kBanjo}) {
    std::mt19937_64 r1(8), r2(8);
    const RenderedEvent low = Synth(timbre).RenderEvent({"A", 2.0}, 0.0, r1);
    const RenderedEvent high = Synth(timbre).RenderEvent({"G", 2.0}, 0.0, r2);
    const auto n = static_cast<std::size_t>(0.1 * kRateHz);
    const auto late = static_cast<std::size_t>(1.5 * kRateHz);
    EXPECT_GT(Rms(low.samples, late, late + n) / Rms(low.samples, 0, n),
              Rms(high.samples, late, late + n) / Rms(high.samples, 0, n))
        << TimbreName(timbre);
  }
}

TEST(SynthTest, BodyResonanceShapesTheSpectrumDifferentlyAtEachPitch) {
  for (Timbre timbre : {Timbre::kGuitar, Timbre::kBanjo}) {
    const Synth synth(timbre);
    // Body gain at each note's first three harmonics: the fixed body colours every note
    // differently, which a bare string (flat body) would not.
    double min_db = 1e9, max_db = -1e9;
    for (const std::string& note : kNaturals) {
      const double f0 = NoteFrequencyHz(note);
      const double g = 20 * std::log10(synth.BodyGain(f0) / synth.BodyGain(2 * f0));
      min_db = std::min(min_db, g);
      max_db = std::max(max_db, g);
    }
    EXPECT_GT(max_db - min_db, 10.0) << TimbreName(timbre);
  }
}

TEST(SynthTest, RejectsBadArguments) {
  const Synth synth(Timbre::kGuitar);
  std::mt19937_64 rng(1);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(synth.RenderEvent({"H", 1.0}, 0.0, rng), std::invalid_argument);
  EXPECT_THROW(synth.RenderEvent({"C", 0.0}, 0.0, rng), std::invalid_argument);
  EXPECT_THROW(synth.RenderEvent({"C", -1.0}, 0.0, rng), std::invalid_argument);
  EXPECT_THROW(synth.RenderEvent({"C", nan}, 0.0, rng), std::invalid_argument);
  EXPECT_THROW(synth.RenderEvent({"C", 1.0}, -0.5, rng), std::invalid_argument);
  EXPECT_THROW(synth.RenderSequence({{"C", 1.0}, {"X", 1.0}}, rng), std::invalid_argument);
  try {
    synth.RenderEvent({"C", -3.0}, 0.0, rng);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("-3"), std::string::npos) << e.what();
  }
  SynthOptions bad;
  bad.peak_amplitude = 1.5;
  EXPECT_THROW(Synth(Timbre::kBanjo, bad), std::invalid_argument);
  bad = {};
  bad.release_s = -0.001;
  EXPECT_THROW(Synth(Timbre::kBanjo, bad), std::invalid_argument);
  SynthStream stream(Timbre::kGuitar);
  EXPECT_THROW(stream.Pull(-1), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::sim
