// libFuzzer harness: sim::DecodeWav on arbitrary bytes.
//
// Documented failure: std::runtime_error (malformed file, sim/include/notereach/sim/wav.h). Any
// other exception, a sanitizer report or a broken invariant below is a crash.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <stdexcept>

#include "notereach/sim/wav.h"

namespace {

// Invariants of a successful decode (wav.h): a supported format, a sane rate and channel count,
// finite samples within full scale, and a 16-bit re-encode that decodes to the same length.
void Check(const notereach::sim::WavAudio& a) {
  using namespace notereach::sim;
  if (a.sample_rate_hz < kMinWavSampleRateHz || a.sample_rate_hz > kMaxWavSampleRateHz) std::abort();
  if (a.num_channels < 1 || a.num_channels > kMaxWavChannels) std::abort();
  if (a.is_float ? (a.bits_per_sample != 32 && a.bits_per_sample != 64)
                 : (a.bits_per_sample != 8 && a.bits_per_sample != 16 && a.bits_per_sample != 24 &&
                    a.bits_per_sample != 32)) {
    std::abort();
  }
  for (const float x : a.samples) {
    // Integer PCM lies in [−1, 1); float data is passed through (finite, any magnitude).
    if (!std::isfinite(x)) std::abort();
    if (!a.is_float && (x < -1.0f || x > 1.0f)) std::abort();
  }
  if (a.samples.size() <= 4096) {
    const auto bytes = EncodeWav16(a.samples, a.sample_rate_hz);
    const WavAudio again = DecodeWav(bytes, "re-encoded");
    if (again.samples.size() != a.samples.size() || again.sample_rate_hz != a.sample_rate_hz) std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    Check(notereach::sim::DecodeWav(std::span<const std::uint8_t>(data, size), "fuzz"));
  } catch (const std::runtime_error&) {
    // Malformed input, reported as documented.
  }
  return 0;
}
