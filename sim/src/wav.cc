#include "notereach/sim/wav.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace notereach::sim {
namespace {

constexpr std::uint16_t kFormatPcm = 1;
constexpr std::uint16_t kFormatFloat = 3;
constexpr std::uint16_t kFormatExtensible = 0xFFFE;

void PutU16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v & 0xFF));
  out.push_back(static_cast<std::uint8_t>(v >> 8));
}
void PutU32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
}
void PutTag(std::vector<std::uint8_t>& out, const char* tag) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>(tag[i]));
}

std::uint16_t GetU16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t GetU32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
bool TagIs(const std::uint8_t* p, const char* tag) { return std::memcmp(p, tag, 4) == 0; }

std::string TagText(const std::uint8_t* p) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>(p[i]);
    s += (c >= 32 && c < 127) ? c : '?';
  }
  return s;
}

[[noreturn]] void Fail(const std::string& name, const std::string& what) {
  throw std::runtime_error(name + ": " + what);
}

void CheckRate(int sample_rate_hz) {
  if (sample_rate_hz < kMinWavSampleRateHz || sample_rate_hz > kMaxWavSampleRateHz) {
    throw std::invalid_argument(
        "WAV sample rate must be in [" + std::to_string(kMinWavSampleRateHz) + ", " +
        std::to_string(kMaxWavSampleRateHz) + "] Hz, got " + std::to_string(sample_rate_hz));
  }
}

/// One sample of channel data at `p`: integer PCM in [−1, 1); IEEE float as stored, with NaN and
/// ±∞ read as 0 and magnitudes beyond the float range clamped to it (a 64-bit file may hold
/// values no float can, and the mono mix must stay finite).
double DecodeSample(const std::uint8_t* p, int bits, bool is_float) {
  constexpr double kFloatMax = std::numeric_limits<float>::max();
  if (is_float) {
    double d;
    if (bits == 32) {
      float f;
      std::memcpy(&f, p, 4);
      d = f;
    } else {
      std::memcpy(&d, p, 8);
    }
    return std::isfinite(d) ? std::clamp(d, -kFloatMax, kFloatMax) : 0.0;
  }
  switch (bits) {
    case 8:
      return (static_cast<int>(p[0]) - 128) / 128.0;
    case 16:
      return static_cast<std::int16_t>(GetU16(p)) / 32768.0;
    case 24: {
      std::int32_t v = static_cast<std::int32_t>(static_cast<std::uint32_t>(p[0]) |
                                                 (static_cast<std::uint32_t>(p[1]) << 8) |
                                                 (static_cast<std::uint32_t>(p[2]) << 16));
      if (v & 0x800000) v -= 0x1000000;
      return v / 8388608.0;
    }
    default:
      return static_cast<std::int32_t>(GetU32(p)) / 2147483648.0;
  }
}

}  // namespace

std::vector<std::uint8_t> EncodeWav16(std::span<const float> samples, int sample_rate_hz) {
  CheckRate(sample_rate_hz);
  const std::uint64_t data_bytes = 2 * static_cast<std::uint64_t>(samples.size());
  if (data_bytes + 44 > static_cast<std::uint64_t>(kMaxWavBytes)) {
    throw std::invalid_argument("WAV: " + std::to_string(samples.size()) +
                                " samples exceed the maximum file size");
  }
  std::vector<std::uint8_t> out;
  out.reserve(static_cast<std::size_t>(data_bytes + 44));
  PutTag(out, "RIFF");
  PutU32(out, static_cast<std::uint32_t>(36 + data_bytes));
  PutTag(out, "WAVE");
  PutTag(out, "fmt ");
  PutU32(out, 16);
  PutU16(out, kFormatPcm);
  PutU16(out, 1);  // Mono.
  PutU32(out, static_cast<std::uint32_t>(sample_rate_hz));
  PutU32(out, static_cast<std::uint32_t>(sample_rate_hz) * 2);  // Byte rate.
  PutU16(out, 2);                                               // Block align.
  PutU16(out, 16);                                              // Bits per sample.
  PutTag(out, "data");
  PutU32(out, static_cast<std::uint32_t>(data_bytes));
  for (float x : samples) {
    const double c = std::isfinite(x) ? std::clamp(static_cast<double>(x), -1.0, 1.0) : 0.0;
    const auto v = static_cast<std::int16_t>(std::lround(c * 32767.0));
    PutU16(out, static_cast<std::uint16_t>(v));
  }
  return out;
}

void WriteWav16(const std::string& path, std::span<const float> samples, int sample_rate_hz) {
  const std::vector<std::uint8_t> bytes = EncodeWav16(samples, sample_rate_hz);
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::runtime_error(path + ": cannot open for writing");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  f.close();
  if (!f) throw std::runtime_error(path + ": write failed");
}

WavAudio DecodeWav(std::span<const std::uint8_t> bytes, const std::string& name) {
  const std::size_t size = bytes.size();
  if (static_cast<std::uint64_t>(size) > static_cast<std::uint64_t>(kMaxWavBytes)) {
    Fail(name, "larger than the " + std::to_string(kMaxWavBytes) + "-byte limit");
  }
  if (size < 12) Fail(name, "too short to be a WAV file (" + std::to_string(size) + " bytes)");
  const std::uint8_t* b = bytes.data();
  if (!TagIs(b, "RIFF") || !TagIs(b + 8, "WAVE")) {
    Fail(name, "not a RIFF/WAVE file (starts with '" + TagText(b) + "')");
  }

  bool have_fmt = false;
  std::uint16_t format = 0, channels = 0, block_align = 0, bits = 0;
  std::uint32_t rate = 0;
  const std::uint8_t* data = nullptr;
  std::size_t data_size = 0;

  std::size_t pos = 12;
  while (pos + 8 <= size) {
    const std::uint8_t* chunk = b + pos;
    const std::uint64_t chunk_size = GetU32(chunk + 4);
    const std::size_t body = pos + 8;
    const std::uint64_t available = size - body;
    if (TagIs(chunk, "fmt ")) {
      if (chunk_size < 16 || chunk_size > available) {
        Fail(name, "truncated or malformed fmt chunk (" + std::to_string(chunk_size) + " bytes)");
      }
      const std::uint8_t* f = b + body;
      format = GetU16(f);
      channels = GetU16(f + 2);
      rate = GetU32(f + 4);
      block_align = GetU16(f + 12);
      bits = GetU16(f + 14);
      if (format == kFormatExtensible) {
        if (chunk_size < 40) Fail(name, "WAVE_FORMAT_EXTENSIBLE fmt chunk is too short");
        format = GetU16(f + 24);  // First two bytes of the sub-format GUID.
      }
      have_fmt = true;
    } else if (TagIs(chunk, "data")) {
      if (!have_fmt) Fail(name, "data chunk comes before the fmt chunk");
      if (chunk_size > available) {
        Fail(name, "truncated: data chunk declares " + std::to_string(chunk_size) +
                       " bytes but only " + std::to_string(available) + " follow");
      }
      data = b + body;
      data_size = static_cast<std::size_t>(chunk_size);
      break;
    }
    if (chunk_size > available) {
      Fail(name, "truncated: chunk '" + TagText(chunk) + "' declares " +
                     std::to_string(chunk_size) + " bytes but only " + std::to_string(available) +
                     " follow");
    }
    pos = body + static_cast<std::size_t>(chunk_size) + (chunk_size & 1);  // Pad byte.
  }
  if (!have_fmt) Fail(name, "no fmt chunk");
  if (data == nullptr) Fail(name, "no data chunk");

  const bool is_float = format == kFormatFloat;
  if (format != kFormatPcm && format != kFormatFloat) {
    Fail(name, "unsupported sample format " + std::to_string(format) +
                   " (supported: PCM and IEEE float)");
  }
  if (is_float ? (bits != 32 && bits != 64)
               : (bits != 8 && bits != 16 && bits != 24 && bits != 32)) {
    Fail(name, "unsupported " + std::string(is_float ? "float" : "PCM") + " sample size of " +
                   std::to_string(bits) + " bits");
  }
  if (channels == 0) Fail(name, "zero channels");
  if (channels > kMaxWavChannels) {
    Fail(name, std::to_string(channels) + " channels (at most " + std::to_string(kMaxWavChannels) +
                   " supported)");
  }
  if (rate < static_cast<std::uint32_t>(kMinWavSampleRateHz) ||
      rate > static_cast<std::uint32_t>(kMaxWavSampleRateHz)) {
    Fail(name, "absurd sample rate " + std::to_string(rate) + " Hz");
  }
  const std::size_t bytes_per_sample = bits / 8u;
  if (block_align != channels * bytes_per_sample) {
    Fail(name, "block alignment " + std::to_string(block_align) + " does not match " +
                   std::to_string(channels) + " channels of " + std::to_string(bits) + " bits");
  }

  WavAudio audio;
  audio.sample_rate_hz = static_cast<int>(rate);
  audio.num_channels = channels;
  audio.bits_per_sample = bits;
  audio.is_float = is_float;
  const std::size_t frames = data_size / block_align;  // A trailing partial frame is dropped.
  audio.samples.resize(frames);
  for (std::size_t i = 0; i < frames; ++i) {
    const std::uint8_t* frame = data + i * block_align;
    // Summed in double: |sum| ≤ 16 · FLT_MAX cannot overflow, and the mean fits a float.
    double sum = 0;
    for (std::size_t c = 0; c < channels; ++c) {
      sum += DecodeSample(frame + c * bytes_per_sample, bits, is_float);
    }
    audio.samples[i] = static_cast<float>(channels == 1 ? sum : sum / channels);
  }
  return audio;
}

WavAudio ReadWav(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw std::runtime_error(path + ": is a directory, not a WAV file");
  }
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) throw std::runtime_error(path + ": cannot open (missing or unreadable)");
  const std::streamoff size = f.tellg();
  if (size < 0) throw std::runtime_error(path + ": cannot determine the file size");
  if (size > kMaxWavBytes) {
    throw std::runtime_error(path + ": " + std::to_string(size) + " bytes is larger than the " +
                             std::to_string(kMaxWavBytes) + "-byte limit");
  }
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  f.seekg(0);
  f.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  if (!f) throw std::runtime_error(path + ": read failed");
  return DecodeWav(bytes, path);
}

}  // namespace notereach::sim
