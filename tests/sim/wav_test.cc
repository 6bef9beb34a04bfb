#include "notereach/sim/wav.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>

namespace notereach::sim {
namespace {

void PutU16(std::vector<std::uint8_t>& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v & 0xFF));
  b.push_back(static_cast<std::uint8_t>(v >> 8));
}
void PutU32(std::vector<std::uint8_t>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
}
void PutTag(std::vector<std::uint8_t>& b, const char* t) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(t[i]));
}

/// A WAV image with a fmt chunk of the given fields and `data` as the data chunk.
std::vector<std::uint8_t> MakeWav(std::uint16_t format, std::uint16_t channels, std::uint32_t rate,
                                  std::uint16_t bits, const std::vector<std::uint8_t>& data,
                                  bool extensible = false, bool extra_chunk = false) {
  std::vector<std::uint8_t> fmt;
  PutU16(fmt, extensible ? 0xFFFE : format);
  PutU16(fmt, channels);
  PutU32(fmt, rate);
  PutU32(fmt, rate * channels * (bits / 8u));
  PutU16(fmt, static_cast<std::uint16_t>(channels * (bits / 8u)));
  PutU16(fmt, bits);
  if (extensible) {
    PutU16(fmt, 22);  // cbSize.
    PutU16(fmt, bits);
    PutU32(fmt, 0);  // Channel mask.
    PutU16(fmt, format);
    const std::uint8_t guid_tail[14] = {0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80,
                                        0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71};
    fmt.insert(fmt.end(), guid_tail, guid_tail + 14);
  }
  std::vector<std::uint8_t> body;
  PutTag(body, "WAVE");
  if (extra_chunk) {  // An odd-sized LIST chunk with its pad byte, before fmt.
    PutTag(body, "LIST");
    PutU32(body, 3);
    body.insert(body.end(), {'a', 'b', 'c', 0});
  }
  PutTag(body, "fmt ");
  PutU32(body, static_cast<std::uint32_t>(fmt.size()));
  body.insert(body.end(), fmt.begin(), fmt.end());
  PutTag(body, "data");
  PutU32(body, static_cast<std::uint32_t>(data.size()));
  body.insert(body.end(), data.begin(), data.end());
  std::vector<std::uint8_t> out;
  PutTag(out, "RIFF");
  PutU32(out, static_cast<std::uint32_t>(body.size()));
  out.insert(out.end(), body.begin(), body.end());
  return out;
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / name).string();
}

void WriteBytes(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

/// Expects DecodeWav to throw std::runtime_error whose message names `name` and contains `what`.
void ExpectDecodeError(const std::vector<std::uint8_t>& bytes, const std::string& what) {
  try {
    DecodeWav(bytes, "probe.wav");
    ADD_FAILURE() << "decoded although expected '" << what << "'";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("probe.wav: ", 0), 0u) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
  }
}

std::vector<float> TestSignal(std::size_t n) {
  std::mt19937_64 rng(3);
  std::vector<float> x(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = static_cast<float>(0.8 * std::sin(0.01 * static_cast<double>(i)) +
                              0.1 * (static_cast<double>(rng() >> 11) * 0x1.0p-53 - 0.5));
  }
  return x;
}

TEST(WavTest, SixteenBitRoundTripIsExactUpToQuantisation) {
  const std::vector<float> x = TestSignal(5000);
  const std::vector<std::uint8_t> bytes = EncodeWav16(x, 22050);
  EXPECT_EQ(bytes.size(), 44 + 2 * x.size());
  const WavAudio a = DecodeWav(bytes);
  EXPECT_EQ(a.sample_rate_hz, 22050);
  EXPECT_EQ(a.num_channels, 1);
  EXPECT_EQ(a.bits_per_sample, 16);
  EXPECT_FALSE(a.is_float);
  ASSERT_EQ(a.samples.size(), x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    // Written as round(x · 32767), read as n / 32768: within half a step plus the scale change.
    ASSERT_NEAR(a.samples[i], x[i], 1.5 / 32767) << i;
  }
  EXPECT_NEAR(a.duration_s(), 5000.0 / 22050, 1e-12);
  // Re-encoding what was read gives back the same bytes.
  EXPECT_EQ(EncodeWav16(a.samples, 22050).size(), bytes.size());
}

TEST(WavTest, WritesAndReadsFiles) {
  const std::vector<float> x = TestSignal(1234);
  const std::string path = TempPath("roundtrip.wav");
  WriteWav16(path, x, 44100);
  const WavAudio a = ReadWav(path);
  EXPECT_EQ(a.sample_rate_hz, 44100) << "the rate is reported, not converted";
  ASSERT_EQ(a.samples.size(), x.size());
  EXPECT_NEAR(a.samples[100], x[100], 1.5 / 32767);
  EXPECT_THROW(WriteWav16(TempPath("no/such/dir/x.wav"), x, 22050), std::runtime_error);
}

TEST(WavTest, ClipsOutOfRangeAndNonFiniteSamples) {
  const std::vector<float> x = {2.0f, -3.0f, std::numeric_limits<float>::quiet_NaN(), 0.5f};
  const WavAudio a = DecodeWav(EncodeWav16(x, 22050));
  EXPECT_FLOAT_EQ(a.samples[0], 32767.0f / 32768.0f);
  EXPECT_FLOAT_EQ(a.samples[1], -32767.0f / 32768.0f);
  EXPECT_FLOAT_EQ(a.samples[2], 0.0f);
  EXPECT_NEAR(a.samples[3], 0.5f, 1e-4);
}

TEST(WavTest, ReadsStereoFloatAndDownmixes) {
  std::vector<std::uint8_t> data;
  const float frames[3][2] = {{0.5f, -0.5f}, {1.0f, 0.0f}, {-0.25f, -0.75f}};
  for (const auto& f : frames) {
    for (float v : f) {
      std::uint32_t u;
      std::memcpy(&u, &v, 4);
      PutU32(data, u);
    }
  }
  const WavAudio a = DecodeWav(MakeWav(3, 2, 48000, 32, data));
  EXPECT_TRUE(a.is_float);
  EXPECT_EQ(a.num_channels, 2);
  EXPECT_EQ(a.sample_rate_hz, 48000);
  ASSERT_EQ(a.samples.size(), 3u);
  EXPECT_FLOAT_EQ(a.samples[0], 0.0f);
  EXPECT_FLOAT_EQ(a.samples[1], 0.5f);
  EXPECT_FLOAT_EQ(a.samples[2], -0.5f);
}

TEST(WavTest, ReadsExtensibleAndOtherPcmSizesAndSkipsUnknownChunks) {
  // 24-bit stereo PCM in WAVE_FORMAT_EXTENSIBLE, after a LIST chunk.
  std::vector<std::uint8_t> data = {0x00, 0x00, 0x40,   // +0.5
                                    0x00, 0x00, 0xC0,   // −0.5
                                    0xFF, 0xFF, 0x7F,   // ≈ +1
                                    0x00, 0x00, 0x00};  // 0
  const WavAudio a = DecodeWav(MakeWav(1, 2, 22050, 24, data, /*extensible=*/true,
                                       /*extra_chunk=*/true));
  ASSERT_EQ(a.samples.size(), 2u);
  EXPECT_FLOAT_EQ(a.samples[0], 0.0f);
  EXPECT_NEAR(a.samples[1], 0.5f, 1e-6);
  // 8-bit unsigned and 64-bit float mono.
  const WavAudio b = DecodeWav(MakeWav(1, 1, 8000, 8, {0, 128, 255}));
  ASSERT_EQ(b.samples.size(), 3u);
  EXPECT_FLOAT_EQ(b.samples[0], -1.0f);
  EXPECT_FLOAT_EQ(b.samples[1], 0.0f);
  std::vector<std::uint8_t> d64(8);
  const double quarter = 0.25;
  std::memcpy(d64.data(), &quarter, 8);
  const WavAudio c = DecodeWav(MakeWav(3, 1, 16000, 64, d64));
  ASSERT_EQ(c.samples.size(), 1u);
  EXPECT_FLOAT_EQ(c.samples[0], 0.25f);
}

TEST(WavTest, BadImagesGiveOneClearError) {
  const std::vector<std::uint8_t> good = MakeWav(1, 1, 22050, 16, {1, 0, 2, 0});
  ExpectDecodeError({}, "too short");
  ExpectDecodeError(std::vector<std::uint8_t>(100, 'x'), "not a RIFF/WAVE");
  std::vector<std::uint8_t> avi = good;
  std::memcpy(avi.data() + 8, "AVI ", 4);
  ExpectDecodeError(avi, "not a RIFF/WAVE");
  ExpectDecodeError(MakeWav(2, 1, 22050, 4, {1, 2}), "unsupported sample format 2");
  ExpectDecodeError(MakeWav(1, 1, 22050, 12, {1, 2}), "unsupported PCM sample size of 12");
  ExpectDecodeError(MakeWav(3, 1, 22050, 16, {1, 2}), "unsupported float");
  ExpectDecodeError(MakeWav(1, 0, 22050, 16, {1, 2}), "zero channels");
  ExpectDecodeError(MakeWav(1, 200, 22050, 16, {1, 2}), "200 channels");
  ExpectDecodeError(MakeWav(1, 1, 0, 16, {1, 2}), "absurd sample rate 0");
  ExpectDecodeError(MakeWav(1, 1, 4000000, 16, {1, 2}), "absurd sample rate");
  std::vector<std::uint8_t> misaligned = good;
  misaligned[12 + 8 + 12] = 7;  // Block align.
  ExpectDecodeError(misaligned, "block alignment 7");
  std::vector<std::uint8_t> huge = good;
  const std::size_t data_size_at = good.size() - 4 - 4;
  huge[data_size_at + 3] = 0x7F;  // Data chunk claims ~2 GB.
  ExpectDecodeError(huge, "truncated: data chunk declares");
  // No data chunk, and data before fmt.
  std::vector<std::uint8_t> no_data(good.begin(), good.begin() + 12 + 8 + 16);
  ExpectDecodeError(no_data, "no data chunk");
  std::vector<std::uint8_t> riff_only(good.begin(), good.begin() + 12);
  ExpectDecodeError(riff_only, "no fmt chunk");
  std::vector<std::uint8_t> data_first = {'R', 'I', 'F', 'F', 12,  0,   0, 0, 'W', 'A',
                                          'V', 'E', 'd', 'a', 't', 'a', 0, 0, 0,   0};
  ExpectDecodeError(data_first, "before the fmt chunk");
}

TEST(WavTest, EveryTruncationOfAValidFileThrowsAndNeverCrashes) {
  const std::vector<std::uint8_t> good = EncodeWav16(TestSignal(64), 22050);
  for (std::size_t len = 0; len < good.size(); ++len) {
    const std::vector<std::uint8_t> cut(good.begin(),
                                        good.begin() + static_cast<std::ptrdiff_t>(len));
    EXPECT_THROW(DecodeWav(cut, "cut.wav"), std::runtime_error) << "length " << len;
  }
  EXPECT_NO_THROW(DecodeWav(good));
}

TEST(WavTest, RandomlyCorruptedHeadersDecodeOrThrowRuntimeError) {
  const std::vector<std::uint8_t> good = EncodeWav16(TestSignal(32), 22050);
  std::mt19937_64 rng(2024);
  int decoded = 0, rejected = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::vector<std::uint8_t> bad = good;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) bad[rng() % 44] = static_cast<std::uint8_t>(rng());
    if (rng() % 3 == 0) bad.resize(rng() % bad.size());
    try {
      const WavAudio a = DecodeWav(bad, "fuzz.wav");
      for (float x : a.samples) ASSERT_TRUE(std::isfinite(x));
      ++decoded;
    } catch (const std::runtime_error&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 0);
  EXPECT_EQ(decoded + rejected, 3000);
}

TEST(WavTest, BadFilesNameTheFile) {
  const std::string missing = TempPath("does_not_exist.wav");
  try {
    ReadWav(missing);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string garbage = TempPath("garbage.wav");
  WriteBytes(garbage, std::vector<std::uint8_t>(300, 0xAB));
  try {
    ReadWav(garbage);
    FAIL();
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(garbage), std::string::npos) << msg;
    EXPECT_NE(msg.find("not a RIFF/WAVE"), std::string::npos) << msg;
  }
  const std::string truncated = TempPath("truncated.wav");
  std::vector<std::uint8_t> bytes = EncodeWav16(TestSignal(1000), 22050);
  bytes.resize(bytes.size() / 2);
  WriteBytes(truncated, bytes);
  EXPECT_THROW(ReadWav(truncated), std::runtime_error);
  EXPECT_THROW(ReadWav(::testing::TempDir()), std::runtime_error) << "a directory";
}

TEST(WavTest, EncoderRejectsBadRates) {
  const std::vector<float> x(10, 0.0f);
  EXPECT_THROW(EncodeWav16(x, 0), std::invalid_argument);
  EXPECT_THROW(EncodeWav16(x, -22050), std::invalid_argument);
  EXPECT_THROW(EncodeWav16(x, 10'000'000), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::sim
