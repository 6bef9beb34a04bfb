#include "notereach/sim/audio_features.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>

#include "notereach/sim/event_clock.h"
#include "notereach/sim/synth.h"

namespace notereach::sim {
namespace {

constexpr double kRate = kSynthSampleRateHz;
const std::vector<std::string> kNotes = {"A", "B", "C", "D", "E", "F", "G"};
const std::vector<double> kDurations = {0.5, 1.0, 2.0};

// ---------------------------------------------------------------------------------------------
// Shared data: random note sequences, rendered and perceived once per (timbre, seed).

struct Dataset {
  std::vector<Sound> sounds;
  std::vector<int> note;  // Index into kNotes of each event.
  Rendering rendering;
  std::vector<double> onsets_s;           // Detected.
  std::vector<PerceivedEvent> perceived;  // Complete events.
};

const Dataset& RandomEvents(Timbre timbre, std::uint64_t seed, int num_events) {
  static std::map<std::tuple<Timbre, std::uint64_t, int>, Dataset> cache;
  const auto key = std::make_tuple(timbre, seed, num_events);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  Dataset d;
  std::mt19937_64 rng(seed);
  for (int i = 0; i < num_events; ++i) {
    const int n = static_cast<int>(rng() % kNotes.size());
    const double dur = kDurations[rng() % kDurations.size()];
    d.sounds.push_back({kNotes[static_cast<std::size_t>(n)], dur});
    d.note.push_back(n);
  }
  d.rendering = RenderSequence(d.sounds, timbre, rng);
  d.onsets_s = DetectOnsets(d.rendering.samples, kRate);
  d.perceived = Perceive(d.rendering.samples, kRate);
  return cache.emplace(key, std::move(d)).first->second;
}

/// Per-event summary: mean and max over frames of each MFCC.
Eigen::VectorXd Summary(const Eigen::MatrixXd& mfcc) {
  Eigen::VectorXd v(2 * mfcc.rows());
  v << mfcc.rowwise().mean(), mfcc.rowwise().maxCoeff();
  return v;
}

/// Nearest-centroid classifier on standardised features.
class NearestCentroid {
 public:
  NearestCentroid(const std::vector<Eigen::VectorXd>& x, const std::vector<int>& label,
                  int num_classes) {
    const auto d = x.front().size();
    mean_ = Eigen::VectorXd::Zero(d);
    for (const auto& v : x) mean_ += v;
    mean_ /= static_cast<double>(x.size());
    scale_ = Eigen::VectorXd::Zero(d);
    for (const auto& v : x) scale_ += (v - mean_).cwiseAbs2();
    scale_ = (scale_ / static_cast<double>(x.size())).cwiseSqrt().cwiseMax(1e-9);
    centroids_ = Eigen::MatrixXd::Zero(d, num_classes);
    counts_ = Eigen::VectorXd::Zero(num_classes);
    for (std::size_t i = 0; i < x.size(); ++i) {
      centroids_.col(label[i]) += Standardise(x[i]);
      counts_[label[i]] += 1;
    }
    for (int k = 0; k < num_classes; ++k) centroids_.col(k) /= std::max(1.0, counts_[k]);
  }
  int Predict(const Eigen::VectorXd& v) const {
    const Eigen::VectorXd z = Standardise(v);
    int best = -1;
    double best_d = 0;
    for (int k = 0; k < centroids_.cols(); ++k) {
      if (counts_[k] == 0) continue;
      const double dist = (centroids_.col(k) - z).squaredNorm();
      if (best < 0 || dist < best_d) {
        best = k;
        best_d = dist;
      }
    }
    return best;
  }

 private:
  Eigen::VectorXd Standardise(const Eigen::VectorXd& v) const {
    return (v - mean_).cwiseQuotient(scale_);
  }
  Eigen::VectorXd mean_, scale_, counts_;
  Eigen::MatrixXd centroids_;
};

// ---------------------------------------------------------------------------------------------
// MFCC against a direct computation.

/// Naive DFT magnitudes of a Hamming-windowed frame, bins 0..W/2.
std::vector<double> DirectMagnitudes(const std::vector<float>& x, std::size_t start, int w) {
  std::vector<double> mags(static_cast<std::size_t>(w / 2 + 1));
  for (int k = 0; k <= w / 2; ++k) {
    std::complex<double> acc = 0;
    for (int n = 0; n < w; ++n) {
      const double win = 0.54 - 0.46 * std::cos(2 * std::numbers::pi * n / (w - 1));
      const double angle = -2 * std::numbers::pi * static_cast<double>((k * n) % w) / w;
      acc += win * static_cast<double>(x[start + static_cast<std::size_t>(n)]) *
             std::polar(1.0, angle);
    }
    mags[static_cast<std::size_t>(k)] = std::abs(acc);
  }
  return mags;
}

/// The documented MFCC formulas, written out independently of the implementation.
Eigen::VectorXd DirectMfcc(const std::vector<double>& mags, double rate, const MfccOptions& o) {
  auto mel = [](double f) { return 1127.0 * std::log(1.0 + f / 700.0); };
  auto hz = [](double m) { return 700.0 * (std::exp(m / 1127.0) - 1.0); };
  const int m_bands = o.num_bands;
  std::vector<double> log_e(static_cast<std::size_t>(m_bands));
  for (int m = 0; m < m_bands; ++m) {
    const double step = (mel(o.max_hz) - mel(o.min_hz)) / (m_bands + 1);
    const double lo = hz(mel(o.min_hz) + m * step), c = hz(mel(o.min_hz) + (m + 1) * step),
                 hi = hz(mel(o.min_hz) + (m + 2) * step);
    double e = 0;
    for (std::size_t k = 0; k < mags.size(); ++k) {
      const double f = static_cast<double>(k) * rate / o.window_samples;
      double weight = 0;
      if (f > lo && f <= c) weight = (f - lo) / (c - lo);
      if (f > c && f < hi) weight = (hi - f) / (hi - c);
      e += weight * mags[k];
    }
    log_e[static_cast<std::size_t>(m)] = std::log(std::max(e, o.log_floor));
  }
  Eigen::VectorXd out(o.num_coefficients);
  for (int j = 0; j < o.num_coefficients; ++j) {
    const int q = j + (o.skip_c0 ? 1 : 0);
    double s = 0;
    for (int m = 0; m < m_bands; ++m) {
      s +=
          log_e[static_cast<std::size_t>(m)] * std::cos(std::numbers::pi * q * (m + 0.5) / m_bands);
    }
    out[j] = s * std::sqrt((q == 0 ? 1.0 : 2.0) / m_bands);
  }
  return out;
}

std::vector<float> TestTone(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<float> x(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / kRate;
    x[i] = static_cast<float>(0.3 * std::sin(2 * std::numbers::pi * 440 * t) +
                              0.2 * std::sin(2 * std::numbers::pi * 1250 * t + 0.3) +
                              0.01 * (static_cast<double>(rng() >> 11) * 0x1.0p-53 - 0.5));
  }
  return x;
}

TEST(AudioFeaturesTest, MfccMatchesADirectComputation) {
  const std::vector<float> x = TestTone(4096, 1);
  for (bool skip_c0 : {true, false}) {
    MfccOptions o;
    o.skip_c0 = skip_c0;
    FeatureExtractor fx(kRate, o);
    const Eigen::MatrixXd mfcc = fx.Mfcc(x);
    ASSERT_EQ(mfcc.rows(), 20);
    ASSERT_EQ(mfcc.cols(), 1 + (4096 - 512) / 256);
    for (Eigen::Index i : {Eigen::Index{0}, Eigen::Index{5}, mfcc.cols() - 1}) {
      const Eigen::VectorXd direct =
          DirectMfcc(DirectMagnitudes(x, static_cast<std::size_t>(i * 256), 512), kRate, o);
      EXPECT_LT((mfcc.col(i) - direct).cwiseAbs().maxCoeff(), 1e-8)
          << "frame " << i << " skip_c0 " << skip_c0 << "\n"
          << mfcc.col(i).transpose() << "\n"
          << direct.transpose();
    }
  }
}

TEST(AudioFeaturesTest, FilterbankIsAChainOfUnitTriangles) {
  FeatureExtractor fx(kRate);
  const Eigen::MatrixXd h = fx.mel_filterbank();
  ASSERT_EQ(h.rows(), 40);
  ASSERT_EQ(h.cols(), 257);
  EXPECT_GE(h.minCoeff(), 0.0);
  EXPECT_LE(h.maxCoeff(), 1.0);
  const double bin_hz = kRate / 512;
  int bins_in_two_bands = 0;
  for (Eigen::Index k = 0; k < h.cols(); ++k) {
    const double f = static_cast<double>(k) * bin_hz;
    std::vector<Eigen::Index> nonzero;
    for (Eigen::Index m = 0; m < h.rows(); ++m) {
      if (h(m, k) > 0) nonzero.push_back(m);
    }
    if (f <= 130 || f >= 6854) {
      EXPECT_TRUE(nonzero.empty()) << f << " Hz is outside the filterbank";
      continue;
    }
    ASSERT_FALSE(nonzero.empty()) << f << " Hz";
    ASSERT_LE(nonzero.size(), 2u) << "at most two triangles overlap at " << f << " Hz";
    if (nonzero.size() == 2) {
      ++bins_in_two_bands;
      EXPECT_EQ(nonzero[1], nonzero[0] + 1);
      // Between two neighbouring centres the falling and the rising edge sum to one.
      EXPECT_NEAR(h.col(k).sum(), 1.0, 1e-12) << f << " Hz";
    }
  }
  EXPECT_GT(bins_in_two_bands, 100);
  for (Eigen::Index m = 0; m < h.rows(); ++m) EXPECT_GT(h.row(m).sum(), 0.0) << "band " << m;
}

TEST(AudioFeaturesTest, FramesAreTwentyThreeMillisecondsAtEightySixHertz) {
  FeatureExtractor fx(kRate);
  EXPECT_EQ(fx.NumFrames(511), 0);
  EXPECT_EQ(fx.NumFrames(512), 1);
  EXPECT_EQ(fx.NumFrames(22050), 1 + (22050 - 512) / 256);
  EXPECT_NEAR(512 / kRate, 0.0232, 1e-4);
  EXPECT_NEAR(1.0 / (fx.frame_start_s(1) - fx.frame_start_s(0)), 86.13, 0.01);
}

TEST(AudioFeaturesTest, SilenceIsFiniteAndLoudnessOnlyMovesC0) {
  FeatureExtractor fx(kRate);
  const std::vector<float> silence(4096, 0.0f);
  const Eigen::MatrixXd s = fx.Mfcc(silence);
  EXPECT_TRUE(s.allFinite());
  EXPECT_LT(s.cwiseAbs().maxCoeff(), 1e-9) << "DCT of a constant log floor has only c0";
  EXPECT_TRUE(fx.OnsetFunction(silence).allFinite());

  const std::vector<float> x = TestTone(4096, 2);
  std::vector<float> louder(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) louder[i] = 4.0f * x[i];  // Exact in binary.
  EXPECT_LT((fx.Mfcc(x) - fx.Mfcc(louder)).cwiseAbs().maxCoeff(), 1e-9);
  MfccOptions with_c0;
  with_c0.skip_c0 = false;
  FeatureExtractor fx0(kRate, with_c0);
  const Eigen::MatrixXd d = fx0.Mfcc(louder) - fx0.Mfcc(x);
  EXPECT_NEAR(d(0, 0), std::log(4.0) * std::sqrt(40.0), 1e-9) << "c0 = √M · mean log energy";
}

TEST(AudioFeaturesTest, RejectsBadOptions) {
  EXPECT_THROW(FeatureExtractor(0.0), std::invalid_argument);
  EXPECT_THROW(FeatureExtractor(std::nan("")), std::invalid_argument);
  EXPECT_THROW(FeatureExtractor(11025.0), std::invalid_argument) << "6854 Hz above Nyquist";
  MfccOptions o;
  o.window_samples = 511;
  EXPECT_THROW(FeatureExtractor(kRate, o), std::invalid_argument);
  o = {};
  o.hop_samples = 0;
  EXPECT_THROW(FeatureExtractor(kRate, o), std::invalid_argument);
  o = {};
  o.num_coefficients = 40;  // 40 bands, c0 skipped: at most 39.
  try {
    FeatureExtractor fx(kRate, o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("40"), std::string::npos) << e.what();
  }
  PerceptionOptions p;
  p.onset.peak_radius_frames = 0;
  EXPECT_THROW(PerceptionStream(kRate, p), std::invalid_argument);
  p = {};
  p.onset.min_gap_s = -1;
  EXPECT_THROW(PerceptionStream(kRate, p), std::invalid_argument);
  FeatureExtractor fx(kRate);
  Eigen::VectorXd out(20);
  const std::vector<float> short_frame(100, 0.0f);
  EXPECT_THROW(fx.AnalyzeFrame(short_frame, out), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Onsets and IOIs.

struct OnsetScore {
  int missed = 0, doubled = 0;
  std::vector<double> abs_ioi_error_s;
};

/// Matches detected onsets to true ones (each true onset to at most one detection within
/// 50 ms); unmatched true onsets are missed, unmatched or extra detections are doubled.
OnsetScore ScoreOnsets(const std::vector<double>& truth, const std::vector<double>& detected) {
  constexpr double kMatchS = 0.05;
  OnsetScore s;
  std::vector<int> match(truth.size(), -1);
  std::size_t j = 0;
  int matched = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    while (j < detected.size() && detected[j] < truth[i] - kMatchS) ++j;
    if (j < detected.size() && std::abs(detected[j] - truth[i]) <= kMatchS) {
      match[i] = static_cast<int>(j++);
      ++matched;
    } else {
      ++s.missed;
    }
  }
  s.doubled = static_cast<int>(detected.size()) - matched;
  for (std::size_t i = 0; i + 1 < truth.size(); ++i) {
    if (match[i] < 0 || match[i + 1] < 0) continue;
    const double ioi = detected[static_cast<std::size_t>(match[i + 1])] -
                       detected[static_cast<std::size_t>(match[i])];
    s.abs_ioi_error_s.push_back(std::abs(ioi - (truth[i + 1] - truth[i])));
  }
  return s;
}

/// Frames (hop 256, window 512) of an event from onset_s to end_s: wholly inside it and ending
/// 10 ms before end_s (the default rule); with inside = false, those whose centre lies at or after
/// the onset and whose window ends 10 ms before end_s (guarded) or by end_s (not guarded).
std::int64_t FramesInside(double onset_s, double end_s, bool inside = true, bool guarded = true) {
  const std::int64_t a = std::llround(onset_s * kRate), e = std::llround(end_s * kRate);
  const std::int64_t guard = guarded ? std::llround(0.01 * kRate) : 0, lead = inside ? 0 : 256;
  std::int64_t n = 0;
  for (std::int64_t f = 0; f * 256 + 512 <= e; ++f) n += f * 256 + lead >= a && f * 256 + 512 <= e - guard;
  return n;
}

double UpperMedian(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? std::nan("") : v[v.size() / 2];
}

TEST(AudioFeaturesTest, OnsetsOfThreeHundredRandomEventsGiveIoisWithinFifteenMs) {
  for (Timbre timbre : {Timbre::kGuitar, Timbre::kBanjo}) {
    const Dataset& d = RandomEvents(timbre, 1001, 300);
    const OnsetScore s = ScoreOnsets(d.rendering.onset_s, d.onsets_s);
    EXPECT_EQ(s.missed, 0) << TimbreName(timbre);
    EXPECT_EQ(s.doubled, 0) << TimbreName(timbre);
    ASSERT_EQ(s.abs_ioi_error_s.size(), 299u);
    const double median_ms = 1e3 * UpperMedian(s.abs_ioi_error_s);
    const double max_ms =
        1e3 * *std::max_element(s.abs_ioi_error_s.begin(), s.abs_ioi_error_s.end());
    EXPECT_LT(median_ms, 15.0) << TimbreName(timbre);
    std::cout << "[ figures  ] " << TimbreName(timbre) << ": 300 events, missed " << s.missed
              << ", doubled " << s.doubled << ", |IOI error| median " << median_ms << " ms, max "
              << max_ms << " ms\n";
    // The perceived events carry the same IOIs, one per complete event.
    ASSERT_EQ(d.perceived.size(), 299u);
    for (std::size_t i = 0; i < d.perceived.size(); ++i) {
      EXPECT_DOUBLE_EQ(d.perceived[i].onset_s, d.onsets_s[i]);
      EXPECT_NEAR(d.perceived[i].ioi_s, d.onsets_s[i + 1] - d.onsets_s[i], 1e-12);
      EXPECT_EQ(d.perceived[i].mfcc.rows(), 20);
      // The frames whose window starts at or after the onset and ends 10 ms before the next.
      EXPECT_EQ(d.perceived[i].mfcc.cols(), FramesInside(d.perceived[i].onset_s, d.onsets_s[i + 1]));
      EXPECT_TRUE(d.perceived[i].mfcc.allFinite());
    }
  }
}

TEST(AudioFeaturesTest, TheLastEventKeepsTheFramesInsideItAsAnEventEndedByAnOnsetDoes) {
  std::mt19937_64 rng(3);
  const Rendering audio = RenderSequence({{"G", 0.5}, {"C", 1.0}, {"G", 0.5}}, Timbre::kGuitar, rng);
  const double end_s = static_cast<double>(audio.samples.size()) / kRate;
  for (bool inside : {true, false}) {
    PerceptionOptions o;
    o.frames_inside = inside;
    PerceptionStream stream(kRate, o);
    std::vector<PerceivedEvent> events = stream.Push(audio.samples);
    for (PerceivedEvent& e : stream.Finish()) events.push_back(std::move(e));
    ASSERT_EQ(events.size(), 3u);
    EXPECT_FALSE(events[2].ended_by_onset);
    for (int i = 0; i < 2; ++i) {
      // Ended by an onset: the next attack stays out under either rule.
      const double next = events[i + 1].onset_s;
      EXPECT_EQ(events[i].mfcc.cols(), FramesInside(events[i].onset_s, next, inside)) << i;
    }
    // Ended by the audio: the release is guarded against like the next attack, unless centred.
    EXPECT_EQ(events[2].mfcc.cols(), FramesInside(events[2].onset_s, end_s, inside, inside)) << inside;
  }
}

TEST(AudioFeaturesTest, StreamingInChunksEqualsOfflinePerception) {
  const Dataset& d = RandomEvents(Timbre::kBanjo, 1001, 300);
  const std::vector<float>& x = d.rendering.samples;
  const std::size_t n = std::min<std::size_t>(x.size(), 60 * kSynthSampleRateHz);
  const std::span<const float> head(x.data(), n);
  const std::vector<PerceivedEvent> offline = Perceive(head, kRate);
  PerceptionStream stream(kRate);
  std::vector<PerceivedEvent> streamed;
  std::mt19937_64 rng(8);
  std::size_t pos = 0;
  while (pos < n) {
    const std::size_t len = std::min<std::size_t>(n - pos, 1 + rng() % 4000);
    for (PerceivedEvent& e : stream.Push(head.subspan(pos, len))) streamed.push_back(std::move(e));
    pos += len;
  }
  const std::vector<PerceivedEvent> tail = stream.Finish();
  for (const PerceivedEvent& e : tail) {
    if (e.ended_by_onset) streamed.push_back(e);
  }
  ASSERT_FALSE(tail.empty());
  EXPECT_FALSE(tail.back().ended_by_onset) << "the last event ends with the audio";
  ASSERT_EQ(streamed.size(), offline.size());
  for (std::size_t i = 0; i < offline.size(); ++i) {
    EXPECT_EQ(streamed[i].index, static_cast<int>(i));
    EXPECT_EQ(streamed[i].onset_s, offline[i].onset_s);
    EXPECT_EQ(streamed[i].ioi_s, offline[i].ioi_s);
    EXPECT_EQ(streamed[i].mfcc, offline[i].mfcc);
  }
}

TEST(AudioFeaturesTest, SilenceAndNoiseFloorGiveNoOnsets) {
  std::vector<float> quiet(5 * kSynthSampleRateHz, 0.0f);
  EXPECT_TRUE(DetectOnsets(quiet, kRate).empty());
  std::mt19937_64 rng(4);
  for (float& v : quiet)
    v = static_cast<float>(1e-4 * (static_cast<double>(rng() >> 11) * 0x1.0p-53 - 0.5));
  EXPECT_TRUE(DetectOnsets(quiet, kRate).empty());
  EXPECT_TRUE(Perceive(quiet, kRate).empty());
}

// ---------------------------------------------------------------------------------------------
// The learning loop's view: clock + synth + perception, one step behind, multimodal halves.

TEST(AudioFeaturesTest, LoopPerceivesEachEventOnceTheNextHasBegunAndHalvesSoundAlike) {
  const Oracle oracle(Multimodal());
  EventClock clock(oracle, ClockMode::kSimulated);
  SynthStream synth(Timbre::kGuitar);
  PerceptionStream ears(kRate);
  std::mt19937_64 rng(31);
  constexpr int kEvents = 400;
  std::vector<Event> played;
  std::vector<PerceivedEvent> heard;
  for (int t = 0; t < kEvents; ++t) {
    const Eigen::Vector2d p(
        oracle.layout().width_m * (static_cast<double>(rng() >> 11) * 0x1.0p-53),
        oracle.layout().height_m * (static_cast<double>(rng() >> 11) * 0x1.0p-53));
    const Event& e = clock.Begin(p);
    played.push_back(e);
    synth.Play(e.sound, e.start_s, rng);
    // Listen up to just past the perception latency after the onset of event t.
    for (PerceivedEvent& h : ears.Push(synth.PullUntil(e.start_s + ears.max_latency_s()))) {
      heard.push_back(std::move(h));
    }
    ASSERT_EQ(static_cast<int>(heard.size()), t) << "event t−1 is heard once event t has begun";
    if (t > 0) {
      EXPECT_NEAR(heard.back().onset_s, played[static_cast<std::size_t>(t - 1)].start_s, 0.005);
      EXPECT_NEAR(heard.back().ioi_s, played[static_cast<std::size_t>(t - 1)].duration_s(), 0.015);
    }
    for (PerceivedEvent& h : ears.Push(synth.PullUntil(e.end_s))) heard.push_back(std::move(h));
    ASSERT_EQ(static_cast<int>(heard.size()), t) << "no event is heard before it is complete";
    clock.WaitUntilEnd();
  }

  // Label each heard event with its (note, half): classes 0..13.
  std::vector<Eigen::VectorXd> x;
  std::vector<int> note_half;
  for (std::size_t i = 0; i < heard.size(); ++i) {
    const Key& key = oracle.layout().keys[static_cast<std::size_t>(*played[i].key)];
    const int note =
        static_cast<int>(std::find(kNotes.begin(), kNotes.end(), key.sound.note) - kNotes.begin());
    x.push_back(Summary(heard[i].mfcc));
    note_half.push_back(2 * note + (key.column >= 7 ? 1 : 0));
  }
  std::vector<Eigen::VectorXd> train_x, test_x;
  std::vector<int> train_y, test_y;
  for (std::size_t i = 0; i < x.size(); ++i) {
    (i % 2 == 0 ? train_x : test_x).push_back(x[i]);
    (i % 2 == 0 ? train_y : test_y).push_back(note_half[i]);
  }
  const NearestCentroid classifier(train_x, train_y, 14);
  int note_right = 0, half_right = 0;
  for (std::size_t i = 0; i < test_x.size(); ++i) {
    const int predicted = classifier.Predict(test_x[i]);
    if (predicted / 2 == test_y[i] / 2) {
      ++note_right;
      if (predicted % 2 == test_y[i] % 2) ++half_right;
    }
  }
  const double note_accuracy = static_cast<double>(note_right) / static_cast<double>(test_x.size());
  const double half_accuracy = static_cast<double>(half_right) / note_right;
  std::cout << "[ figures  ] multimodal guitar: note accuracy " << note_accuracy
            << ", half accuracy given the note " << half_accuracy
            << " (chance 0.5, n = " << note_right << ")\n";
  EXPECT_GE(note_accuracy, 0.95);
  // Identical distributions: the half is guessed at chance (±4.5 σ for n ≈ 200).
  EXPECT_GT(half_accuracy, 0.34);
  EXPECT_LT(half_accuracy, 0.66);
}

// ---------------------------------------------------------------------------------------------
// Separability: what the bag of features will have to work with.

TEST(AudioFeaturesTest, NearestCentroidTellsTheSevenNotesApartForEachTimbre) {
  for (Timbre timbre : {Timbre::kGuitar, Timbre::kBanjo}) {
    const Dataset& train = RandomEvents(timbre, 2002, 300);
    const Dataset& test = RandomEvents(timbre, 1001, 300);  // Fresh: other seed, other plucks.
    ASSERT_EQ(train.perceived.size(), 299u);
    ASSERT_EQ(test.perceived.size(), 299u);
    std::vector<Eigen::VectorXd> x;
    for (const PerceivedEvent& e : train.perceived) x.push_back(Summary(e.mfcc));
    const NearestCentroid classifier(x, train.note, 7);
    Eigen::MatrixXi confusion = Eigen::MatrixXi::Zero(7, 7);
    int right = 0;
    for (std::size_t i = 0; i < test.perceived.size(); ++i) {
      const int predicted = classifier.Predict(Summary(test.perceived[i].mfcc));
      confusion(test.note[i], predicted) += 1;
      right += predicted == test.note[i];
    }
    const double accuracy = static_cast<double>(right) / static_cast<double>(test.perceived.size());
    std::cout << "[ figures  ] " << TimbreName(timbre) << ": note accuracy " << accuracy
              << " (rows true A..G, columns predicted)\n"
              << confusion << "\n";
    EXPECT_GE(accuracy, 0.95) << TimbreName(timbre) << "\n" << confusion;
  }
}

// ---------------------------------------------------------------------------------------------
// Golden file: MFCC frames of one synthesized note.

TEST(AudioFeaturesTest, GoldenMfccOfOneSynthesizedNote) {
  // Tolerance: 1e-3 absolute on coefficients of magnitude ~1–30; enough for libm and compiler
  // differences in the last bits, far too tight for any change to the synth or the features.
  constexpr double kTolerance = 1e-3;
  const std::string path =
      std::string(NOTEREACH_SOURCE_DIR) + "/tests/golden/mfcc_guitar_C_0.5s_seed7.txt";
  std::mt19937_64 rng(7);
  const RenderedEvent ev = Synth(Timbre::kGuitar).RenderEvent({"C", 0.5}, 0.0, rng);
  FeatureExtractor fx(kRate);
  const Eigen::MatrixXd mfcc = fx.Mfcc(ev.samples);

  const char* regen = std::getenv("NOTEREACH_REGEN_GOLDEN");
  if (regen != nullptr && std::string(regen) == "1") {
    std::ofstream f(path, std::ios::trunc);
    ASSERT_TRUE(f) << "cannot write " << path;
    f << "# MFCCs (rows: frames; columns: c1..c20) of\n"
      << "# Synth(guitar).RenderEvent({C, 0.5 s}, 0 s, mt19937_64(7)), FeatureExtractor(22050)\n"
      << "# defaults. Rewrite only on purpose: NOTEREACH_REGEN_GOLDEN=1 sim_tests\n"
      << "# --gtest_filter=AudioFeaturesTest.GoldenMfccOfOneSynthesizedNote\n"
      << mfcc.cols() << " " << mfcc.rows() << "\n";
    f.precision(10);
    for (Eigen::Index j = 0; j < mfcc.cols(); ++j) {
      for (Eigen::Index i = 0; i < mfcc.rows(); ++i) f << (i ? " " : "") << mfcc(i, j);
      f << "\n";
    }
    std::cout << "[ golden   ] rewrote " << path << "\n";
    return;
  }
  std::ifstream f(path);
  ASSERT_TRUE(f) << "missing " << path << " (NOTEREACH_REGEN_GOLDEN=1 writes it)";
  std::string line;
  while (f.peek() == '#') std::getline(f, line);
  Eigen::Index frames = 0, coefficients = 0;
  f >> frames >> coefficients;
  ASSERT_EQ(frames, mfcc.cols());
  ASSERT_EQ(coefficients, mfcc.rows());
  double worst = 0;
  for (Eigen::Index j = 0; j < frames; ++j) {
    for (Eigen::Index i = 0; i < coefficients; ++i) {
      double v = 0;
      ASSERT_TRUE(f >> v) << "golden file ends early";
      worst = std::max(worst, std::abs(v - mfcc(i, j)));
    }
  }
  EXPECT_LT(worst, kTolerance) << "MFCCs drifted from " << path;
}

// ---------------------------------------------------------------------------------------------
// Timing harness (not an assertion): run with
//   sim_tests --gtest_also_run_disabled_tests --gtest_filter='*DISABLED_Speed*'

TEST(AudioFeaturesTest, DISABLED_SpeedAsAMultipleOfRealTime) {
  const Dataset& d = RandomEvents(Timbre::kGuitar, 1001, 300);
  const std::vector<float>& x = d.rendering.samples;
  const double audio_s = static_cast<double>(x.size()) / kRate;
  using Clock = std::chrono::steady_clock;
  auto best_of = [](int reps, auto&& f) {
    double best = 1e300;
    for (int r = 0; r < reps; ++r) {
      const auto t0 = Clock::now();
      f();
      best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
    }
    return best;
  };
  FeatureExtractor fx(kRate);
  const double t_frames = best_of(3, [&] { (void)fx.Mfcc(x); });
  const double t_perceive = best_of(3, [&] { (void)Perceive(x, kRate); });
  std::mt19937_64 rng(1);
  const double t_synth = best_of(1, [&] { (void)RenderSequence(d.sounds, Timbre::kGuitar, rng); });
  std::cout << "[ figures  ] " << audio_s << " s of audio, one core\n"
            << "[ figures  ] MFCC + onset function (one FFT per frame): " << audio_s / t_frames
            << "x real time\n"
            << "[ figures  ] full perception (MFCC + onsets + peak picking + events): "
            << audio_s / t_perceive << "x real time\n"
            << "[ figures  ] synthesis: " << audio_s / t_synth << "x real time\n";
}

}  // namespace
}  // namespace notereach::sim
