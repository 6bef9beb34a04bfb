#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <span>
#include <vector>

namespace notereach::sim {

/// Short-time analysis shared by the MFCCs and the onset function (paper §III-B, after YAAFE).
/// The defaults are for 22 050 Hz audio.
struct MfccOptions {
  /// Analysis window (Hamming) in samples; 512 ≈ 23.2 ms at 22.05 kHz. Must be even, ≥ 64.
  int window_samples = 512;
  /// Hop between frames; 256 gives ≈ 86.1 frames/s at 22.05 kHz. In [1, window_samples].
  int hop_samples = 256;
  /// Triangular mel bands (unit peak), equally spaced on mel = 1127 ln(1 + f/700).
  int num_bands = 40;
  /// Lower and upper edges of the filterbank (YAAFE's 130–6854 Hz); max_hz < rate/2.
  double min_hz = 130.0;
  double max_hz = 6854.0;
  /// Cepstral coefficients kept.
  int num_coefficients = 20;
  /// Drop c0 (overall log level), as YAAFE does by default (CepsIgnoreFirstCoeff = 1): the
  /// coefficients are then c1..c20, which do not change with loudness.
  bool skip_c0 = true;
  /// Floor on mel-band magnitudes before the log; keeps silence finite (log floor ≈ −23).
  double log_floor = 1e-10;
  /// γ of the onset function's compression log(1 + γ|X|); larger is less sensitive to level.
  double flux_compression = 10.0;
};

/// MFCCs and the spectral-flux onset function from one FFT per frame (FFTW r2c, planned once
/// per extractor with FFTW_ESTIMATE, so results are deterministic).
///
/// Frame i covers samples [i·hop, i·hop + window). For each frame, with w the Hamming window
/// wₙ = 0.54 − 0.46 cos(2πn/(W−1)) and X = DFT(w·x) over bins k = 0..W/2:
///   E_m  = Σₖ H_m(k) |X(k)|             (magnitude mel filterbank, YAAFE style)
///   c_j  = s_j Σ_m ln(max(E_m, floor)) cos(π j (m + ½)/M)   (orthonormal DCT-II,
///          s_0 = √(1/M), s_j = √(2/M))
///   flux = (1/(W/2+1)) Σₖ max(0, Lₖ − L'ₖ),  Lₖ = ln(1 + γ|X(k)|)
/// where L' is the previous frame's (zero before the first frame: audio starts from silence).
/// H_m is the triangle rising from f_m to f_{m+1} and falling to f_{m+2}, the f's being M + 2
/// points equally spaced in mel from min_hz to max_hz; bin k lies at k·rate/W Hz.
///
/// Not thread-safe: use one extractor per thread (creating and destroying them from several
/// threads is safe).
class FeatureExtractor {
 public:
  /// Throws std::invalid_argument naming the bad values (rate not in [8 kHz, 768 kHz],
  /// max_hz ≥ rate/2, too many coefficients for the bands, ...).
  explicit FeatureExtractor(double sample_rate_hz, const MfccOptions& options = {});
  ~FeatureExtractor();
  FeatureExtractor(FeatureExtractor&&) noexcept;
  FeatureExtractor& operator=(FeatureExtractor&&) noexcept;
  FeatureExtractor(const FeatureExtractor&) = delete;
  FeatureExtractor& operator=(const FeatureExtractor&) = delete;

  /// Analyses one frame of exactly window_samples samples: writes the MFCCs into `mfcc`
  /// (num_coefficients long) and returns the onset flux of this frame against the previously
  /// analysed one (see Reset). Throws std::invalid_argument on wrong sizes.
  double AnalyzeFrame(std::span<const float> frame, Eigen::Ref<Eigen::VectorXd> mfcc);
  /// Forgets the previous frame: the next frame's flux is measured against silence.
  void Reset();

  /// Number of complete frames in `num_samples` samples.
  std::int64_t NumFrames(std::int64_t num_samples) const;
  /// MFCCs of every complete frame: num_coefficients × NumFrames. Resets first.
  Eigen::MatrixXd Mfcc(std::span<const float> samples);
  /// Onset function of every complete frame (length NumFrames). Resets first.
  Eigen::VectorXd OnsetFunction(std::span<const float> samples);

  /// Start time of frame i (its centre is half a window later).
  double frame_start_s(std::int64_t i) const;
  double sample_rate_hz() const { return sample_rate_hz_; }
  const MfccOptions& options() const { return options_; }
  /// The filterbank H as a dense num_bands × (W/2 + 1) matrix (for inspection and tests).
  Eigen::MatrixXd mel_filterbank() const;
  /// The Hamming window.
  const Eigen::VectorXd& window() const { return window_; }

 private:
  struct Fft;
  struct Band {
    int first_bin;
    std::vector<double> weights;
  };

  double sample_rate_hz_;
  MfccOptions options_;
  Eigen::VectorXd window_;
  std::vector<Band> bands_;
  Eigen::MatrixXd dct_;  ///< num_coefficients × num_bands.
  std::unique_ptr<Fft> fft_;
  Eigen::VectorXd magnitude_, log_compressed_, previous_log_compressed_, log_mel_;
  bool have_previous_ = false;
};

/// Peak picking on the onset function, and the time-domain refinement of each peak.
struct OnsetOptions {
  /// A peak must be the maximum of the onset function over ±radius frames. This is also the
  /// look-ahead: an onset is confirmed radius frames after its peak (latency vs robustness).
  int peak_radius_frames = 3;
  /// Frames before the candidate (plus the look-ahead) whose median sets the adaptive threshold.
  int median_frames = 12;
  /// Threshold = threshold_ratio · median + threshold_delta. delta is in onset-function units
  /// (mean rectified log-magnitude rise per bin); lower finds softer onsets and more false ones.
  double threshold_ratio = 1.5;
  double threshold_delta = 0.25;
  /// Minimum inter-onset gap: a peak closer than this to the previous onset is ignored.
  double min_gap_s = 0.09;
  /// Refine each onset to the sample block of the largest rise of high-pass energy near the
  /// peak frame (sub-frame precision, about a millisecond); false keeps the frame's start.
  bool refine = true;
  /// Block length of the refinement in samples (16 ≈ 0.7 ms at 22.05 kHz).
  int refine_block_samples = 16;
};

/// Perception front end options.
struct PerceptionOptions {
  MfccOptions mfcc;
  OnsetOptions onset;
  /// Frames of an event end at least this long before the next onset (keeps the next attack out
  /// of the event) and, with frames_inside, before the end of the audio.
  double end_guard_s = 0.01;
  /// true (default): an event's frames are the windows wholly inside it, starting at or after
  /// its onset and ending end_guard_s before its end, whatever ends it (the next onset or the end
  /// of the audio), so a note sounds the same to the robot wherever it lies in a sequence.
  /// false: the earlier rule, a frame counts from its centre on (its first half may be the
  /// previous note's ring) and the last event keeps every frame up to the end of the audio (the
  /// note's release). Each of those two frames may carry a bag-of-features component of its own
  /// and, max-pooled, moved a note's sound vector by one component (≈ 0.74 ε) depending on what
  /// came before it and on whether it ended the demonstration (issue 12, sixth round).
  bool frames_inside = true;
  /// Frames kept per event at most (about 10 s at the defaults); later frames are dropped, the
  /// IOI is still measured.
  int max_event_frames = 862;
};

/// What the robot hears of one event (paper §III-B): its onset, its inter-onset interval and its
/// MFCC frames, all from the audio alone.
struct PerceivedEvent {
  int index = 0;         ///< 0 for the first event perceived by the stream.
  double onset_s = 0;    ///< Detected onset, seconds from the start of the stream.
  double ioi_s = 0;      ///< Next detected onset − onset_s (or end of audio if !ended_by_onset).
  Eigen::MatrixXd mfcc;  ///< num_coefficients × frames of the event (may have 0 columns).
  bool ended_by_onset = true;  ///< False only for the last event returned by Finish().
};

/// Streaming perception: push audio chunks as they play; when the onset of event t is detected
/// the stream emits event t−1 (paper §III-B: perception is one step behind). It never sees
/// labels nor the synthesizer's true onsets. Audio before the first onset is ignored.
class PerceptionStream {
 public:
  /// Throws std::invalid_argument on bad options (see FeatureExtractor, and radius ≥ 1,
  /// median_frames ≥ 1, min_gap_s ≥ 0, end_guard_s ≥ 0, max_event_frames ≥ 1).
  explicit PerceptionStream(double sample_rate_hz, const PerceptionOptions& options = {});

  /// Appends audio; returns the events completed by onsets confirmed within this chunk.
  std::vector<PerceivedEvent> Push(std::span<const float> chunk);
  /// Ends the stream: confirms pending onsets and returns the events they complete, then the
  /// last event (ended_by_onset = false, IOI up to the end of the audio). The stream then starts
  /// over as if new.
  std::vector<PerceivedEvent> Finish();

  /// Every onset detected so far (seconds).
  const std::vector<double>& onsets_s() const { return onsets_s_; }
  /// Delay after which an onset is confirmed (and event t−1 emitted), provided the onset
  /// function peaks at the latest in the frame starting one hop after it, as plucks do:
  /// (peak_radius_frames + 1) hops + one window, ≈ 70 ms at the defaults.
  double max_latency_s() const;
  double sample_rate_hz() const { return extractor_.sample_rate_hz(); }
  const PerceptionOptions& options() const { return options_; }
  /// Samples pushed so far.
  std::int64_t num_samples() const { return total_samples_; }

 private:
  struct Frame {
    std::int64_t index;
    Eigen::VectorXd mfcc;
  };

  void ProcessFrames(std::vector<PerceivedEvent>& out, bool final);
  void ConsiderCandidate(std::int64_t frame, std::vector<PerceivedEvent>& out);
  std::int64_t RefineOnset(std::int64_t frame) const;
  void OnOnset(std::int64_t onset_sample, std::vector<PerceivedEvent>& out);
  PerceivedEvent CloseEvent(std::int64_t end_sample, bool by_onset);
  /// A frame starting at sample f can belong to an event with onset a iff f + LeadIn() ≥ a.
  std::int64_t LeadIn() const { return options_.frames_inside ? 0 : window_ / 2; }
  void RetireFrames();
  void Trim();
  void ResetState();

  PerceptionOptions options_;
  FeatureExtractor extractor_;
  int window_ = 0, hop_ = 0;

  std::vector<float> buffer_;  ///< Recent samples; buffer_[0] is sample buffer_start_.
  std::int64_t buffer_start_ = 0;
  std::int64_t total_samples_ = 0;
  std::int64_t next_frame_ = 0;  ///< Index of the next frame to analyse.

  std::deque<double> flux_;  ///< Onset function of frames [flux_start_, next_frame_).
  std::int64_t flux_start_ = 0;
  std::int64_t next_candidate_ = 0;  ///< Next frame to examine as a peak.
  std::vector<double> median_scratch_;

  std::deque<Frame> recent_;                   ///< Frames a future onset may still claim.
  std::vector<Eigen::VectorXd> event_frames_;  ///< Frames that can only be the open event's.
  Eigen::VectorXd scratch_;

  std::optional<std::int64_t> open_onset_;  ///< Onset sample of the event being heard.
  std::int64_t last_onset_frame_ = -1;
  int num_emitted_ = 0;
  std::vector<double> onsets_s_;
};

/// Offline convenience: every event completed by a detected onset in `samples` (the last event,
/// which no onset closes, is left out).
std::vector<PerceivedEvent> Perceive(std::span<const float> samples, double sample_rate_hz,
                                     const PerceptionOptions& options = {});

/// Offline onset detection: every detected onset (seconds), in order.
std::vector<double> DetectOnsets(std::span<const float> samples, double sample_rate_hz,
                                 const PerceptionOptions& options = {});

/// Inter-onset intervals: onsets[i+1] − onsets[i] (one fewer than the onsets).
std::vector<double> InterOnsetIntervals(const std::vector<double>& onsets_s);

}  // namespace notereach::sim
