#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace notereach::sim {

/// Largest WAV file (or buffer) the reader accepts; anything larger is refused as absurd.
inline constexpr std::int64_t kMaxWavBytes = std::int64_t{1} << 30;  // 1 GiB
/// Largest channel count the reader accepts (it downmixes them all).
inline constexpr int kMaxWavChannels = 16;
/// Sample rates outside [kMinWavSampleRateHz, kMaxWavSampleRateHz] are refused.
inline constexpr int kMinWavSampleRateHz = 1000;
inline constexpr int kMaxWavSampleRateHz = 768000;

/// Audio read from a WAV file, downmixed to mono.
struct WavAudio {
  std::vector<float> samples;  ///< Mono: the mean of all channels, full scale ±1.
  int sample_rate_hz = 0;      ///< As stored; the caller resamples or rejects.
  int num_channels = 0;        ///< Channels in the file (before downmixing).
  int bits_per_sample = 0;     ///< 8, 16, 24 or 32 (PCM) or 32, 64 (float).
  bool is_float = false;       ///< IEEE float samples rather than integer PCM.
  double duration_s() const {
    return sample_rate_hz > 0 ? static_cast<double>(samples.size()) / sample_rate_hz : 0.0;
  }
};

/// Encodes mono samples as a 16-bit PCM RIFF/WAVE file image (44-byte header). Samples are
/// clipped to [−1, 1] and rounded to the nearest of round(x · 32767). Deterministic: the same
/// samples give the same bytes. Throws std::invalid_argument if the rate is outside the limits
/// above or the data would exceed kMaxWavBytes.
std::vector<std::uint8_t> EncodeWav16(std::span<const float> samples, int sample_rate_hz);

/// Writes EncodeWav16(samples, sample_rate_hz) to `path`. Throws std::invalid_argument as
/// EncodeWav16, std::runtime_error naming the file if it cannot be written.
void WriteWav16(const std::string& path, std::span<const float> samples, int sample_rate_hz);

/// Decodes a RIFF/WAVE image: integer PCM 8/16/24/32-bit and IEEE float 32/64-bit (also as
/// WAVE_FORMAT_EXTENSIBLE), any number of channels up to kMaxWavChannels (downmixed to mono),
/// unknown chunks skipped. Throws std::runtime_error with a one-line message that starts with
/// `name` and says what is wrong (not RIFF/WAVE, truncated, missing fmt or data chunk,
/// unsupported format, zero channels, bad block alignment, absurd rate or size). Never reads
/// out of bounds.
WavAudio DecodeWav(std::span<const std::uint8_t> bytes, const std::string& name = "WAV data");

/// Reads and decodes the file at `path`. Throws std::runtime_error naming the file if it is
/// missing, unreadable, larger than kMaxWavBytes or malformed (see DecodeWav).
WavAudio ReadWav(const std::string& path);

}  // namespace notereach::sim
