// The per-run result codecs of shards (server/src/codec/run_results.h): every double comes back
// with the same bits, NaN and ±∞ included, through the text a shard writes.
#include "codec/run_results.h"

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <limits>
#include <vector>

#include "codec/json_fields.h"

namespace notereach::server::run_results_test {
namespace {

using nlohmann::json;

// Awkward doubles: not short in decimal, signed zero, subnormal, the extremes, NaN, ±∞.
const std::vector<double> kAwkward{0.1,
                                   1.0 / 3.0,
                                   -0.0,
                                   0.0,
                                   5e-324,
                                   2.2250738585072014e-308,
                                   std::numeric_limits<double>::max(),
                                   -std::numeric_limits<double>::max(),
                                   std::numeric_limits<double>::quiet_NaN(),
                                   std::numeric_limits<double>::infinity(),
                                   -std::numeric_limits<double>::infinity(),
                                   0.6000000000000001};

template <typename Run>
Run ThroughText(const Run& run) {
  Run back;
  DecodeRun(json::parse(EncodeRun(run).dump()), back);  // as a shard writes it and a merge reads it
  return back;
}

void ExpectSameBits(const std::vector<double>& a, const std::vector<double>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    EXPECT_EQ(std::bit_cast<std::uint64_t>(a[i]), std::bit_cast<std::uint64_t>(b[i])) << i << ": " << a[i];
}

TEST(RunResultsCodec, DoublesRoundTripBitForBitNanAndInfinityIncluded) {
  lab::PrecisionRun run;
  run.strategy = "prior";
  run.run = 7;
  run.seed = std::numeric_limits<std::uint64_t>::max();
  run.real_precision = kAwkward;
  run.estimated_precision = kAwkward;
  run.real_by_goal = {kAwkward, {}};
  run.samples_to_target = -1;
  run.mean_candidates_scored = std::numeric_limits<double>::quiet_NaN();
  run.mean_think_s = 1e-300;
  const lab::PrecisionRun back = ThroughText(run);
  EXPECT_EQ(back.strategy, "prior");
  EXPECT_EQ(back.run, 7);
  EXPECT_EQ(back.seed, run.seed);
  EXPECT_EQ(back.samples_to_target, -1);
  ExpectSameBits(back.real_precision, kAwkward);
  ExpectSameBits(back.estimated_precision, kAwkward);
  ASSERT_EQ(back.real_by_goal.size(), 2u);
  ExpectSameBits(back.real_by_goal[0], kAwkward);
  EXPECT_TRUE(back.real_by_goal[1].empty());
  ExpectSameBits({back.mean_candidates_scored, back.mean_think_s}, {run.mean_candidates_scored, run.mean_think_s});
}

TEST(RunResultsCodec, ProgressReportKeepsUndefinedCorrelationsAndMissingPlateaus) {
  lab::ProgressReport r;
  r.run = 1;
  r.real_derivative = kAwkward;
  r.derivative_correlation = std::numeric_limits<double>::quiet_NaN();
  r.precision_correlation = -std::numeric_limits<double>::infinity();
  r.estimated_plateau = 41;
  r.diagnosis.push_back(lab::ModelDiagnosis{.components = 3, .mixed_share = 0.1, .goal_spread_mm = kAwkward});
  const lab::ProgressReport back = ThroughText(r);
  EXPECT_TRUE(std::isnan(back.derivative_correlation));
  EXPECT_EQ(back.precision_correlation, -std::numeric_limits<double>::infinity());
  EXPECT_EQ(back.estimated_plateau, 41);
  EXPECT_FALSE(back.real_plateau.has_value());
  ExpectSameBits(back.real_derivative, kAwkward);
  ASSERT_EQ(back.diagnosis.size(), 1u);
  EXPECT_EQ(back.diagnosis[0].components, 3);
  ExpectSameBits(back.diagnosis[0].goal_spread_mm, kAwkward);
}

TEST(RunResultsCodec, BadFieldsAreFieldErrorsNamingThem) {
  lab::PrecisionRun run;
  json j = EncodeRun(run);
  j.erase("real_precision");
  try {
    DecodeRun(j, run);
    FAIL() << "decoded without real_precision";
  } catch (const FieldError& e) {
    EXPECT_NE(std::string(e.what()).find("real_precision"), std::string::npos) << e.what();
  }
  j = EncodeRun(run);
  j["real_precision"] = json::array({"NaN"});  // only "nan", "inf", "-inf" name numbers
  EXPECT_THROW(DecodeRun(j, run), FieldError);
  j = EncodeRun(run);
  j["seed"] = -1;
  EXPECT_THROW(DecodeRun(j, run), FieldError);
  EXPECT_THROW(DecodeRun(json::array(), run), FieldError);
}

// Shards and a session's journal share one forecast codec: the state a forecast was made in (the
// self-evaluation replays rehearsals from it) survives a shard, bit for bit.
TEST(RunResultsCodec, AnImitationRunKeepsItsForecastsStates) {
  lab::ImitationRun run;
  for (const double v : kAwkward) {
    lab::SuccessForecast f{1, v, true, true, true};
    f.after_rehearsal = true;
    f.start_K = Eigen::Vector2d(v, v);
    f.deadline_s = v;
    f.movement_time_s = 0.4;
    f.target_K = Eigen::Vector2d(v, 0.02);
    f.command_K = Eigen::Vector2d(0.03, v);
    f.played_oracle = sim::Sound{"E", 1.0};
    run.practice_forecasts.push_back(f);
  }
  const lab::ImitationRun back = ThroughText(run);
  ASSERT_EQ(back.practice_forecasts.size(), kAwkward.size());
  std::vector<double> estimated, x, y, deadline, target, command;
  for (const lab::SuccessForecast& b : back.practice_forecasts) {
    estimated.push_back(b.estimated);
    target.push_back(b.target_K.x());
    command.push_back(b.command_K.y());
    EXPECT_EQ(b.target_K.y(), 0.02);
    EXPECT_EQ(b.command_K.x(), 0.03);
    x.push_back(b.start_K.x());
    y.push_back(b.start_K.y());
    deadline.push_back(b.deadline_s);
    EXPECT_EQ(b.movement_time_s, 0.4);
    EXPECT_TRUE(b.after_rehearsal && b.from_previous_goal && b.rehearsal && b.heard_goal);
    EXPECT_EQ(b.played_oracle, (sim::Sound{"E", 1.0}));
  }
  ExpectSameBits(estimated, kAwkward);
  ExpectSameBits(x, kAwkward);
  ExpectSameBits(y, kAwkward);
  ExpectSameBits(deadline, kAwkward);
  ExpectSameBits(target, kAwkward);
  ExpectSameBits(command, kAwkward);
  // A record written before the target and command were kept reads as not recorded (zero).
  json old = EncodeForecast(run.practice_forecasts[0]);
  old.erase("target");
  old.erase("command");
  EXPECT_TRUE(DecodeForecast(old).target_K.isZero());
  EXPECT_TRUE(DecodeForecast(old).command_K.isZero());
  json j = EncodeForecast(run.practice_forecasts[0]);
  for (const char* key : {"start", "target", "command"}) {
    json bad = j;
    bad[key] = json::array({0.1});
    try {
      DecodeForecast(bad);
      FAIL() << "decoded a " << key << " of one coordinate";
    } catch (const FieldError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace notereach::server::run_results_test
