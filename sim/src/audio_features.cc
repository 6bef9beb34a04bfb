#include "notereach/sim/audio_features.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include "internal.h"

namespace notereach::sim {
namespace {

using internal::kPi;
/// History of the onset refinement: longer than the period of any note above 172 Hz.
constexpr double kRefineHistoryS = 0.0058;

/// FFTW's planner is not thread-safe: every plan creation and destruction goes through this.
std::mutex& FftwPlannerMutex() {
  static std::mutex mutex;
  return mutex;
}

double HzToMel(double hz) { return 1127.0 * std::log1p(hz / 700.0); }
double MelToHz(double mel) { return 700.0 * std::expm1(mel / 1127.0); }

template <typename T>
[[noreturn]] void BadOption(const char* what, T value) {
  std::ostringstream msg;
  msg << what << ", got " << value;
  throw std::invalid_argument(msg.str());
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// FeatureExtractor

struct FeatureExtractor::Fft {
  explicit Fft(int n) {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    in = fftw_alloc_real(static_cast<std::size_t>(n));
    out = fftw_alloc_complex(static_cast<std::size_t>(n / 2 + 1));
    plan = fftw_plan_dft_r2c_1d(n, in, out, FFTW_ESTIMATE);
  }
  ~Fft() {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftw_destroy_plan(plan);
    fftw_free(in);
    fftw_free(out);
  }
  Fft(const Fft&) = delete;
  Fft& operator=(const Fft&) = delete;

  double* in = nullptr;
  fftw_complex* out = nullptr;
  fftw_plan plan = nullptr;
};

FeatureExtractor::FeatureExtractor(double sample_rate_hz, const MfccOptions& options)
    : sample_rate_hz_(sample_rate_hz), options_(options) {
  const MfccOptions& o = options_;
  if (!(sample_rate_hz >= 8000 && sample_rate_hz <= 768000)) {
    BadOption("FeatureExtractor: sample rate must be in [8000, 768000] Hz", sample_rate_hz);
  }
  if (o.window_samples < 64 || o.window_samples > 65536 || o.window_samples % 2 != 0) {
    BadOption("MfccOptions: window_samples must be even and in [64, 65536]", o.window_samples);
  }
  if (o.hop_samples < 1 || o.hop_samples > o.window_samples) {
    BadOption("MfccOptions: hop_samples must be in [1, window_samples]", o.hop_samples);
  }
  if (o.num_bands < 2 || o.num_bands > 512) {
    BadOption("MfccOptions: num_bands must be in [2, 512]", o.num_bands);
  }
  if (!(o.min_hz >= 0) || !(o.max_hz > o.min_hz) || !(o.max_hz < sample_rate_hz / 2)) {
    std::ostringstream msg;
    msg << "MfccOptions: need 0 <= min_hz < max_hz < rate/2, got min_hz " << o.min_hz << ", max_hz "
        << o.max_hz << ", rate " << sample_rate_hz;
    throw std::invalid_argument(msg.str());
  }
  const int first_coefficient = o.skip_c0 ? 1 : 0;
  if (o.num_coefficients < 1 || o.num_coefficients + first_coefficient > o.num_bands) {
    std::ostringstream msg;
    msg << "MfccOptions: num_coefficients must be in [1, num_bands" << (o.skip_c0 ? " - 1" : "")
        << "], got " << o.num_coefficients << " with " << o.num_bands << " bands";
    throw std::invalid_argument(msg.str());
  }
  if (!(o.log_floor > 0) || !std::isfinite(o.log_floor)) {
    BadOption("MfccOptions: log_floor must be positive and finite", o.log_floor);
  }
  if (!(o.flux_compression > 0) || !std::isfinite(o.flux_compression)) {
    BadOption("MfccOptions: flux_compression must be positive and finite", o.flux_compression);
  }

  const int w = o.window_samples;
  const int num_bins = w / 2 + 1;
  window_.resize(w);
  for (int n = 0; n < w; ++n) window_[n] = 0.54 - 0.46 * std::cos(2 * kPi * n / (w - 1));

  // Mel filterbank: M + 2 edges equally spaced in mel.
  const int m_bands = o.num_bands;
  std::vector<double> edges_hz(static_cast<std::size_t>(m_bands + 2));
  const double mel_lo = HzToMel(o.min_hz), mel_hi = HzToMel(o.max_hz);
  for (int i = 0; i < m_bands + 2; ++i) {
    edges_hz[static_cast<std::size_t>(i)] = MelToHz(mel_lo + (mel_hi - mel_lo) * i / (m_bands + 1));
  }
  bands_.resize(static_cast<std::size_t>(m_bands));
  for (int m = 0; m < m_bands; ++m) {
    const double lo = edges_hz[static_cast<std::size_t>(m)];
    const double c = edges_hz[static_cast<std::size_t>(m + 1)];
    const double hi = edges_hz[static_cast<std::size_t>(m + 2)];
    Band& band = bands_[static_cast<std::size_t>(m)];
    band.first_bin = -1;
    for (int k = 0; k < num_bins; ++k) {
      const double f = k * sample_rate_hz / w;
      double weight = 0;
      if (f > lo && f <= c) {
        weight = (f - lo) / (c - lo);
      } else if (f > c && f < hi) {
        weight = (hi - f) / (hi - c);
      }
      if (weight > 0) {
        if (band.first_bin < 0) band.first_bin = k;
        band.weights.resize(static_cast<std::size_t>(k - band.first_bin + 1), 0.0);
        band.weights.back() = weight;
      }
    }
    if (band.first_bin < 0) band.first_bin = 0;  // A band narrower than a bin: always zero.
  }

  dct_.resize(o.num_coefficients, m_bands);
  for (int j = 0; j < o.num_coefficients; ++j) {
    const int q = j + first_coefficient;
    const double s = q == 0 ? std::sqrt(1.0 / m_bands) : std::sqrt(2.0 / m_bands);
    for (int m = 0; m < m_bands; ++m) dct_(j, m) = s * std::cos(kPi * q * (m + 0.5) / m_bands);
  }

  fft_ = std::make_unique<Fft>(w);
  magnitude_.resize(num_bins);
  log_compressed_.resize(num_bins);
  previous_log_compressed_.setZero(num_bins);
  log_mel_.resize(m_bands);
}

FeatureExtractor::~FeatureExtractor() = default;
FeatureExtractor::FeatureExtractor(FeatureExtractor&&) noexcept = default;
FeatureExtractor& FeatureExtractor::operator=(FeatureExtractor&&) noexcept = default;

void FeatureExtractor::Reset() {
  previous_log_compressed_.setZero();
  have_previous_ = false;
}

double FeatureExtractor::AnalyzeFrame(std::span<const float> frame,
                                      Eigen::Ref<Eigen::VectorXd> mfcc) {
  const int w = options_.window_samples;
  if (static_cast<std::int64_t>(frame.size()) != w || mfcc.size() != options_.num_coefficients) {
    std::ostringstream msg;
    msg << "FeatureExtractor::AnalyzeFrame: need " << w << " samples and "
        << options_.num_coefficients << " outputs, got " << frame.size() << " and " << mfcc.size();
    throw std::invalid_argument(msg.str());
  }
  for (int n = 0; n < w; ++n) {
    fft_->in[n] = window_[n] * static_cast<double>(frame[static_cast<std::size_t>(n)]);
  }
  fftw_execute(fft_->plan);
  const int num_bins = w / 2 + 1;
  const double gamma = options_.flux_compression;
  double flux = 0;
  for (int k = 0; k < num_bins; ++k) {
    const double re = fft_->out[k][0], im = fft_->out[k][1];
    const double mag = std::sqrt(re * re + im * im);
    magnitude_[k] = mag;
    const double l = std::log1p(gamma * mag);
    log_compressed_[k] = l;
    flux += std::max(0.0, l - previous_log_compressed_[k]);
  }
  flux /= num_bins;
  previous_log_compressed_.swap(log_compressed_);
  have_previous_ = true;

  for (std::size_t m = 0; m < bands_.size(); ++m) {
    const Band& band = bands_[m];
    double e = 0;
    for (std::size_t i = 0; i < band.weights.size(); ++i) {
      e += band.weights[i] * magnitude_[band.first_bin + static_cast<Eigen::Index>(i)];
    }
    log_mel_[static_cast<Eigen::Index>(m)] = std::log(std::max(e, options_.log_floor));
  }
  mfcc.noalias() = dct_ * log_mel_;
  return flux;
}

std::int64_t FeatureExtractor::NumFrames(std::int64_t num_samples) const {
  if (num_samples < options_.window_samples) return 0;
  return 1 + (num_samples - options_.window_samples) / options_.hop_samples;
}

Eigen::MatrixXd FeatureExtractor::Mfcc(std::span<const float> samples) {
  Reset();
  const std::int64_t frames = NumFrames(static_cast<std::int64_t>(samples.size()));
  Eigen::MatrixXd out(options_.num_coefficients, frames);
  for (std::int64_t i = 0; i < frames; ++i) {
    AnalyzeFrame(samples.subspan(static_cast<std::size_t>(i * options_.hop_samples),
                                 static_cast<std::size_t>(options_.window_samples)),
                 out.col(i));
  }
  return out;
}

Eigen::VectorXd FeatureExtractor::OnsetFunction(std::span<const float> samples) {
  Reset();
  const std::int64_t frames = NumFrames(static_cast<std::int64_t>(samples.size()));
  Eigen::VectorXd out(frames);
  Eigen::VectorXd mfcc(options_.num_coefficients);
  for (std::int64_t i = 0; i < frames; ++i) {
    out[i] = AnalyzeFrame(samples.subspan(static_cast<std::size_t>(i * options_.hop_samples),
                                          static_cast<std::size_t>(options_.window_samples)),
                          mfcc);
  }
  return out;
}

double FeatureExtractor::frame_start_s(std::int64_t i) const {
  return static_cast<double>(i * options_.hop_samples) / sample_rate_hz_;
}

Eigen::MatrixXd FeatureExtractor::mel_filterbank() const {
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(options_.num_bands, options_.window_samples / 2 + 1);
  for (std::size_t m = 0; m < bands_.size(); ++m) {
    for (std::size_t i = 0; i < bands_[m].weights.size(); ++i) {
      h(static_cast<Eigen::Index>(m), bands_[m].first_bin + static_cast<Eigen::Index>(i)) =
          bands_[m].weights[i];
    }
  }
  return h;
}

// ---------------------------------------------------------------------------------------------
// PerceptionStream

PerceptionStream::PerceptionStream(double sample_rate_hz, const PerceptionOptions& options)
    : options_(options), extractor_(sample_rate_hz, options.mfcc) {
  const OnsetOptions& o = options_.onset;
  if (o.peak_radius_frames < 1 || o.peak_radius_frames > 64) {
    BadOption("OnsetOptions: peak_radius_frames must be in [1, 64]", o.peak_radius_frames);
  }
  if (o.median_frames < 1 || o.median_frames > 1024) {
    BadOption("OnsetOptions: median_frames must be in [1, 1024]", o.median_frames);
  }
  if (!(o.threshold_ratio >= 0) || !std::isfinite(o.threshold_ratio)) {
    BadOption("OnsetOptions: threshold_ratio must be finite and >= 0", o.threshold_ratio);
  }
  if (!(o.threshold_delta >= 0) || !std::isfinite(o.threshold_delta)) {
    BadOption("OnsetOptions: threshold_delta must be finite and >= 0", o.threshold_delta);
  }
  if (!(o.min_gap_s >= 0) || !(o.min_gap_s <= 10)) {
    BadOption("OnsetOptions: min_gap_s must be in [0, 10]", o.min_gap_s);
  }
  if (o.refine_block_samples < 1 || o.refine_block_samples > options_.mfcc.window_samples) {
    BadOption("OnsetOptions: refine_block_samples must be in [1, window_samples]",
              o.refine_block_samples);
  }
  if (!(options_.end_guard_s >= 0) || !(options_.end_guard_s <= 1)) {
    BadOption("PerceptionOptions: end_guard_s must be in [0, 1]", options_.end_guard_s);
  }
  if (options_.max_event_frames < 1) {
    BadOption("PerceptionOptions: max_event_frames must be >= 1", options_.max_event_frames);
  }
  window_ = options_.mfcc.window_samples;
  hop_ = options_.mfcc.hop_samples;
  scratch_.resize(options_.mfcc.num_coefficients);
}

double PerceptionStream::max_latency_s() const {
  return static_cast<double>((options_.onset.peak_radius_frames + 1) * hop_ + window_) /
         sample_rate_hz();
}

void PerceptionStream::ResetState() {
  extractor_.Reset();
  buffer_.clear();
  buffer_start_ = 0;
  total_samples_ = 0;
  next_frame_ = 0;
  flux_.clear();
  flux_start_ = 0;
  next_candidate_ = 0;
  recent_.clear();
  event_frames_.clear();
  open_onset_.reset();
  last_onset_frame_ = -1;
  num_emitted_ = 0;
  onsets_s_.clear();
}

std::vector<PerceivedEvent> PerceptionStream::Push(std::span<const float> chunk) {
  std::vector<PerceivedEvent> out;
  buffer_.insert(buffer_.end(), chunk.begin(), chunk.end());
  total_samples_ += static_cast<std::int64_t>(chunk.size());
  ProcessFrames(out, /*final=*/false);
  Trim();
  return out;
}

std::vector<PerceivedEvent> PerceptionStream::Finish() {
  std::vector<PerceivedEvent> out;
  ProcessFrames(out, /*final=*/true);
  if (open_onset_) out.push_back(CloseEvent(total_samples_, /*by_onset=*/false));
  ResetState();
  return out;
}

void PerceptionStream::ProcessFrames(std::vector<PerceivedEvent>& out, bool final) {
  const int r = options_.onset.peak_radius_frames;
  while (next_frame_ * hop_ + window_ <= total_samples_) {
    const std::int64_t start = next_frame_ * hop_ - buffer_start_;
    const double flux = extractor_.AnalyzeFrame(
        std::span<const float>(buffer_).subspan(static_cast<std::size_t>(start),
                                                static_cast<std::size_t>(window_)),
        scratch_);
    flux_.push_back(flux);
    recent_.push_back(Frame{next_frame_, scratch_});
    ++next_frame_;
    while (next_candidate_ + r < next_frame_) ConsiderCandidate(next_candidate_++, out);
    RetireFrames();
  }
  if (final) {
    while (next_candidate_ < next_frame_) ConsiderCandidate(next_candidate_++, out);
  }
}

void PerceptionStream::ConsiderCandidate(std::int64_t i, std::vector<PerceivedEvent>& out) {
  const OnsetOptions& o = options_.onset;
  const std::int64_t r = o.peak_radius_frames;
  auto flux_at = [&](std::int64_t j) { return flux_[static_cast<std::size_t>(j - flux_start_)]; };
  const std::int64_t last = next_frame_ - 1;
  const double f = flux_at(i);

  // Local maximum over ±r (ties go to the earliest frame).
  for (std::int64_t j = std::max(flux_start_, i - r); j <= std::min(last, i + r); ++j) {
    if (j < i && flux_at(j) >= f) return;
    if (j > i && flux_at(j) > f) return;
  }
  // Adaptive threshold: ratio · median of [i − M, i + r] + delta.
  median_scratch_.clear();
  for (std::int64_t j = std::max(flux_start_, i - o.median_frames); j <= std::min(last, i + r);
       ++j) {
    median_scratch_.push_back(flux_at(j));
  }
  const auto mid =
      median_scratch_.begin() + static_cast<std::ptrdiff_t>(median_scratch_.size() / 2);
  std::nth_element(median_scratch_.begin(), mid, median_scratch_.end());
  const double threshold = o.threshold_ratio * *mid + o.threshold_delta;
  if (f <= threshold) return;
  // Minimum inter-onset gap.
  if (last_onset_frame_ >= 0 &&
      static_cast<double>((i - last_onset_frame_) * hop_) < o.min_gap_s * sample_rate_hz()) {
    return;
  }
  last_onset_frame_ = i;
  std::int64_t onset = o.refine ? RefineOnset(i) : i * hop_;
  if (open_onset_) onset = std::max(onset, *open_onset_ + 1);
  OnOnset(onset, out);
}

std::int64_t PerceptionStream::RefineOnset(std::int64_t frame) const {
  // Rise of high-pass (first difference) energy, block by block, around the peak frame: the
  // energy of each block against the largest of the blocks just before it. The history spans
  // more than a pitch period (≥ 5.8 ms, periods of notes above 172 Hz) so that the periodic
  // kinks of a sounding note are not mistaken for rises. The onset is the first block whose
  // rise reaches half of the largest one (later periods of a fresh pluck may rise too).
  const std::int64_t b = options_.onset.refine_block_samples;
  const std::int64_t history = std::max<std::int64_t>(
      2, (static_cast<std::int64_t>(kRefineHistoryS * sample_rate_hz()) + b - 1) / b);
  const std::int64_t lo = std::max<std::int64_t>(0, frame * hop_ - window_ / 2);
  const std::int64_t hi = std::min(total_samples_, frame * hop_ + window_);
  const std::int64_t first = lo - history * b;
  const std::int64_t num_blocks = (hi - first) / b;
  if (num_blocks <= history) return frame * hop_;
  auto sample = [&](std::int64_t n) -> double {
    if (n < buffer_start_ || n >= total_samples_) return 0.0;
    return buffer_[static_cast<std::size_t>(n - buffer_start_)];
  };
  std::vector<double> energy(static_cast<std::size_t>(num_blocks), 0.0);
  double max_energy = 0;
  for (std::int64_t k = 0; k < num_blocks; ++k) {
    double e = 0;
    for (std::int64_t n = first + k * b; n < first + (k + 1) * b; ++n) {
      const double d = sample(n) - sample(n - 1);
      e += d * d;
    }
    energy[static_cast<std::size_t>(k)] = e;
    max_energy = std::max(max_energy, e);
  }
  if (max_energy <= 0) return frame * hop_;
  const double eps = 1e-12 + 1e-6 * max_energy;
  std::vector<double> rise(static_cast<std::size_t>(num_blocks), 0.0);
  double max_rise = 0;
  for (std::int64_t k = history; k < num_blocks; ++k) {
    double before = 0;
    for (std::int64_t h = 1; h <= history; ++h) {
      before = std::max(before, energy[static_cast<std::size_t>(k - h)]);
    }
    rise[static_cast<std::size_t>(k)] =
        std::log(energy[static_cast<std::size_t>(k)] + eps) - std::log(before + eps);
    max_rise = std::max(max_rise, rise[static_cast<std::size_t>(k)]);
  }
  if (max_rise <= 0) return frame * hop_;
  for (std::int64_t k = history; k < num_blocks; ++k) {
    if (rise[static_cast<std::size_t>(k)] >= 0.5 * max_rise) return first + k * b;
  }
  return frame * hop_;
}

void PerceptionStream::OnOnset(std::int64_t onset_sample, std::vector<PerceivedEvent>& out) {
  if (open_onset_) out.push_back(CloseEvent(onset_sample, /*by_onset=*/true));
  open_onset_ = onset_sample;
  onsets_s_.push_back(static_cast<double>(onset_sample) / sample_rate_hz());
  event_frames_.clear();
  // Frames centred before the new onset cannot belong to the new event.
  std::erase_if(recent_,
                [&](const Frame& fr) { return fr.index * hop_ + LeadIn() < onset_sample; });
}

PerceivedEvent PerceptionStream::CloseEvent(std::int64_t end_sample, bool by_onset) {
  const std::int64_t a = *open_onset_;
  const auto guard =
      static_cast<std::int64_t>(std::llround(options_.end_guard_s * sample_rate_hz()));
  std::vector<const Eigen::VectorXd*> cols;
  for (const Eigen::VectorXd& c : event_frames_) cols.push_back(&c);
  for (const Frame& fr : recent_) {
    if (static_cast<int>(cols.size()) >= options_.max_event_frames) break;
    const std::int64_t start = fr.index * hop_;
    if (start + LeadIn() < a) continue;
    if ((by_onset || options_.frames_inside) && start + window_ > end_sample - guard) continue;
    cols.push_back(&fr.mfcc);
  }
  PerceivedEvent ev;
  ev.index = num_emitted_++;
  ev.onset_s = static_cast<double>(a) / sample_rate_hz();
  ev.ioi_s = static_cast<double>(end_sample - a) / sample_rate_hz();
  ev.ended_by_onset = by_onset;
  ev.mfcc.resize(options_.mfcc.num_coefficients, static_cast<Eigen::Index>(cols.size()));
  for (std::size_t j = 0; j < cols.size(); ++j)
    ev.mfcc.col(static_cast<Eigen::Index>(j)) = *cols[j];
  return ev;
}

void PerceptionStream::RetireFrames() {
  // A future onset comes from a candidate ≥ next_candidate_, so it lies at or after
  // next_candidate_·hop − window/2. A frame whose window ends at least end_guard before that
  // can only belong to the open event (or to none).
  const auto guard =
      static_cast<std::int64_t>(std::llround(options_.end_guard_s * sample_rate_hz()));
  const std::int64_t earliest_onset = next_candidate_ * hop_ - window_ / 2;
  while (!recent_.empty() && recent_.front().index * hop_ + window_ <= earliest_onset - guard) {
    Frame& fr = recent_.front();
    if (open_onset_ && fr.index * hop_ + LeadIn() >= *open_onset_ &&
        static_cast<int>(event_frames_.size()) < options_.max_event_frames) {
      event_frames_.push_back(std::move(fr.mfcc));
    }
    recent_.pop_front();
  }
  // Onset-function history needed by future candidates: [candidate − M, ...].
  const std::int64_t keep_from = std::max<std::int64_t>(
      0, next_candidate_ - options_.onset.median_frames - options_.onset.peak_radius_frames);
  while (flux_start_ < keep_from && !flux_.empty()) {
    flux_.pop_front();
    ++flux_start_;
  }
}

void PerceptionStream::Trim() {
  // Samples still needed: the next frame, and the refinement window of future candidates.
  const std::int64_t refine_history =
      static_cast<std::int64_t>(kRefineHistoryS * sample_rate_hz()) +
      3 * options_.onset.refine_block_samples + 1;
  const std::int64_t refine_from = next_candidate_ * hop_ - window_ / 2 - refine_history;
  const std::int64_t keep_from =
      std::max<std::int64_t>(0, std::min(next_frame_ * hop_, refine_from));
  constexpr std::int64_t kTrimChunk = 1 << 15;
  if (keep_from - buffer_start_ >= kTrimChunk) {
    buffer_.erase(buffer_.begin(),
                  buffer_.begin() + static_cast<std::ptrdiff_t>(keep_from - buffer_start_));
    buffer_start_ = keep_from;
  }
}

// ---------------------------------------------------------------------------------------------
// Offline helpers

std::vector<PerceivedEvent> Perceive(std::span<const float> samples, double sample_rate_hz,
                                     const PerceptionOptions& options) {
  PerceptionStream stream(sample_rate_hz, options);
  std::vector<PerceivedEvent> events = stream.Push(samples);
  std::vector<PerceivedEvent> tail = stream.Finish();
  for (PerceivedEvent& ev : tail) {
    if (ev.ended_by_onset) events.push_back(std::move(ev));
  }
  return events;
}

std::vector<double> DetectOnsets(std::span<const float> samples, double sample_rate_hz,
                                 const PerceptionOptions& options) {
  PerceptionStream stream(sample_rate_hz, options);
  stream.Push(samples);
  std::vector<double> onsets = stream.onsets_s();
  const std::vector<PerceivedEvent> tail = stream.Finish();
  // Finish() may confirm onsets in the last look-ahead frames: they start events in `tail`.
  for (const PerceivedEvent& ev : tail) {
    if (onsets.empty() || ev.onset_s > onsets.back()) onsets.push_back(ev.onset_s);
  }
  return onsets;
}

std::vector<double> InterOnsetIntervals(const std::vector<double>& onsets_s) {
  std::vector<double> out;
  for (std::size_t i = 1; i < onsets_s.size(); ++i) out.push_back(onsets_s[i] - onsets_s[i - 1]);
  return out;
}

}  // namespace notereach::sim
