#include "notereach/server/cli.h"

#include "server/cli_test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <random>
#include <sstream>

#include "notereach/engine/incremental_gmm.h"
#include "notereach/server/csv.h"
#include "notereach/server/json_codec.h"

namespace notereach::server {
namespace {

using Result = testing::CliResult;
using testing::ExpectOneErrorLine;
using testing::RunCommand;

std::string ThreeClusterCsv(int rows, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, 0.3);
  std::ostringstream csv;
  csv << std::setprecision(17) << "a,b,c\n";
  for (int i = 0; i < rows; ++i) {
    const double c = 4.0 * (i % 3);
    csv << c + n(rng) << "," << -c + n(rng) << "," << n(rng) << "\n";
  }
  return csv.str();
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("notereach_cli_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    const auto p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }
  std::string FitModel() {
    const Result r = RunCommand({"gmm", "fit", "--in", "-", "--scale-all", "1.0"}, ThreeClusterCsv(300, 1));
    EXPECT_EQ(r.code, 0) << r.err;
    return Write("model.json", r.out);
  }
  std::filesystem::path dir_;
};

TEST_F(CliTest, FitStreamsCsvAndMatchesInProcessLearner) {
  const std::string csv = ThreeClusterCsv(300, 1);
  const Result r = RunCommand({"gmm", "fit", "--in", "-", "--scale-all", "1.0"}, csv);
  ASSERT_EQ(r.code, 0) << r.err;
  const engine::IncrementalGmm decoded = DecodeModel(ParseJson(r.out));
  engine::IncrementalGmmOptions o;
  o.initial_scale = engine::Vector::Constant(3, 1.0);
  engine::IncrementalGmm direct(o);
  std::istringstream in(csv);
  ForEachCsvRow(in, "csv", [&](const engine::Vector& x, int) { direct.Update(x); });
  EXPECT_EQ(decoded.Fingerprint(), direct.Fingerprint());
  EXPECT_GE(decoded.num_components(), 3);  // one per cluster at least; novelty may add a few
  EXPECT_LE(decoded.num_components(), 10);
}

// A researcher's first try, `gmm fit --in data.csv`: the scale comes from the first 200 rows
// (engine::InitialScaleFromData), the model says so, and the fit equals the learner given it.
TEST_F(CliTest, FitWithoutScaleTakesItFromTheData) {
  const std::string csv = ThreeClusterCsv(600, 4);
  const Result r = RunCommand({"gmm", "fit", "--in", "-"}, csv);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("no --scale: initial scale from the first 200 rows"), std::string::npos) << r.err;
  const nlohmann::json out = ParseJson(r.out);
  EXPECT_NE(out["options"].value("initial_scale_from", "").find("first 200 rows"), std::string::npos);
  const engine::IncrementalGmm decoded = DecodeModel(out);
  std::vector<engine::Vector> rows;
  std::istringstream in(csv);
  ForEachCsvRow(in, "csv", [&](const engine::Vector& x, int) { rows.push_back(x); });
  engine::IncrementalGmmOptions o;
  o.initial_scale = engine::InitialScaleFromData({rows.begin(), rows.begin() + 200});
  engine::IncrementalGmm direct(o);
  for (const engine::Vector& x : rows) direct.Update(x);
  EXPECT_EQ(decoded.Fingerprint(), direct.Fingerprint());
  EXPECT_EQ(decoded.num_samples(), 600);
  EXPECT_GE(decoded.num_components(), 3);
  EXPECT_LE(decoded.num_components(), 10);
  // Fewer rows than 200: all of them set the scale.
  const Result few = RunCommand({"gmm", "fit", "--in", "-"}, ThreeClusterCsv(30, 5));
  ASSERT_EQ(few.code, 0) << few.err;
  EXPECT_NE(few.err.find("first 30 rows"), std::string::npos) << few.err;
}

TEST_F(CliTest, FitContinuesAnExistingModel) {
  const std::string model = FitModel();
  const Result r = RunCommand({"gmm", "fit", "--in", "-", "--model", model}, ThreeClusterCsv(30, 2));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(DecodeModel(ParseJson(r.out)).num_samples(), 330);
}

TEST_F(CliTest, ModelJsonRoundTripIsExact) {
  std::mt19937_64 rng(3);
  engine::IncrementalGmmOptions o;
  o.initial_scale = engine::Vector::Constant(4, 0.5);
  engine::IncrementalGmm m(o);
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 400; ++i) m.Update(engine::Vector::NullaryExpr(4, [&] { return 3 * n(rng); }));
  const engine::IncrementalGmm back = DecodeModel(ParseJson(EncodeModel(m).dump()));
  EXPECT_EQ(back.Fingerprint(), m.Fingerprint());
}

TEST_F(CliTest, ConditionScoreSampleEntropyAgreeWithEngine) {
  const std::string model = FitModel();
  std::ifstream model_file(model);
  std::stringstream model_text;
  model_text << model_file.rdbuf();
  const engine::GaussianMixture gmm = DecodeMixture(ParseJson(model_text.str()));
  const Result c = RunCommand({"gmm", "condition", "--model", model, "--given", "2", "--values", "0.1"});
  ASSERT_EQ(c.code, 0) << c.err;
  const engine::GaussianMixture cond = DecodeMixture(ParseJson(c.out));
  const engine::GaussianMixture expect = engine::Condition(gmm, {2}, engine::Vector::Constant(1, 0.1));
  ASSERT_EQ(cond.size(), expect.size());
  for (int k = 0; k < cond.size(); ++k) {
    EXPECT_NEAR(cond.weights[std::size_t(k)], expect.weights[std::size_t(k)], 1e-12);
    EXPECT_LT((cond.components[std::size_t(k)].mean - expect.components[std::size_t(k)].mean).norm(), 1e-12);
  }
  // The experiments' mapping names serve gmm --mapping too (one parser).
  const Result clamped = RunCommand({"gmm", "condition", "--model", model, "--given", "2", "--values", "0.1", "--mapping", "clamped"});
  ASSERT_EQ(clamped.code, 0) << clamped.err;
  const engine::GaussianMixture cc = DecodeMixture(ParseJson(clamped.out));
  const engine::GaussianMixture ce = engine::Condition(gmm, {2}, engine::Vector::Constant(1, 0.1),
                                                       engine::WeightOptions{.mapping = engine::WeightMapping::kClampedRange});
  ASSERT_EQ(cc.size(), ce.size());
  for (int k = 0; k < cc.size(); ++k) EXPECT_NEAR(cc.weights[std::size_t(k)], ce.weights[std::size_t(k)], 1e-12);
  const std::string points = Write("points.csv", "0,0,0\n4,-4,0.2\n");
  const Result s = RunCommand({"gmm", "score", "--model", model, "--in", points});
  ASSERT_EQ(s.code, 0) << s.err;
  std::istringstream lines(s.out);
  std::string header, v1, v2;
  std::getline(lines, header);
  std::getline(lines, v1);
  std::getline(lines, v2);
  EXPECT_EQ(header, "log_density");
  EXPECT_NEAR(std::stod(v1), engine::LogDensity(gmm, engine::Vector::Zero(3)), 1e-9);
  const Result d = RunCommand({"gmm", "sample", "--model", model, "-n", "25", "--seed", "4"});
  ASSERT_EQ(d.code, 0) << d.err;
  EXPECT_EQ(std::count(d.out.begin(), d.out.end(), '\n'), 26);
  EXPECT_EQ(d.out, RunCommand({"gmm", "sample", "--model", model, "-n", "25", "--seed", "4"}).out);
  const Result e = RunCommand({"gmm", "entropy", "--model", model});
  ASSERT_EQ(e.code, 0) << e.err;
  EXPECT_NEAR(ParseJson(e.out)["entropy_upper_bound"].get<double>(), engine::EntropyUpperBound(gmm), 1e-9);
  const std::string goals = Write("goals.csv", "0.0\n0.2\n");
  const Result g = RunCommand({"gmm", "entropy", "--model", model, "--x-dims", "0,1", "--goals", goals});
  ASSERT_EQ(g.code, 0) << g.err;
  EXPECT_TRUE(std::isfinite(ParseJson(g.out)["entropy_upper_bound"].get<double>()));
}

// Every bad input: one error line, a non-zero exit, nothing on stdout.
TEST_F(CliTest, BadInputGivesOneClearErrorLine) {
  const std::string model = FitModel();
  std::string deep(100, '[');
  deep += std::string(100, ']');
  const std::string deep_file = Write("deep.json", deep);
  const std::string broken = Write("broken.json", "{\"format\": \"notereach.igmm\", ");
  const std::string wrong = Write("wrong.json", "{\"format\": \"notereach.igmm\", \"dim\": \"three\"}");
  const std::string nan_model = Write("nan.json", R"({"format":"notereach.gmm","dim":1,"components":[{"weight":1,"mean":[0],"covariance":[[-1]]}]})");
  struct Case {
    std::vector<std::string> args;
    std::string in;
  };
  const std::vector<Case> cases = {
      {{"gmm", "fit", "--in", "-", "--scale-all", "1"}, "1,2\n3,4,5\n"},
      {{"gmm", "fit", "--in", "-", "--scale-all", "1"}, "1,2\n3,x\n"},
      {{"gmm", "fit", "--in", "-", "--scale-all", "1"}, "1,2\nnan,4\n"},
      {{"gmm", "fit", "--in", "-", "--scale-all", "1"}, "1,2\n1e999,4\n"},
      {{"gmm", "fit", "--in", "-", "--scale-all", "1"}, "a,b\n"},
      {{"gmm", "fit", "--in", "-", "--scale", "1,2,3"}, "1,2\n"},
      {{"gmm", "fit", "--in", "-", "--scale-all", "-1"}, "1,2\n"},
      {{"gmm", "fit", "--in", "-"}, "1,2\n3,4,5\n"},  // no --scale: the rows that set it disagree
      {{"gmm", "fit", "--in", "/nonexistent/x.csv", "--scale-all", "1"}, ""},
      {{"gmm", "fit", "--in", "-", "--model", model}, "1,2\n"},
      {{"gmm", "condition", "--model", model, "--given", "5", "--values", "1"}, ""},
      {{"gmm", "condition", "--model", model, "--given", "0,1", "--values", "1"}, ""},
      {{"gmm", "condition", "--model", model, "--given", "0", "--values", "inf"}, ""},
      {{"gmm", "condition", "--model", model, "--given", "0,1,2", "--values", "1,2,3"}, ""},
      {{"gmm", "condition", "--model", deep_file, "--given", "0", "--values", "1"}, ""},
      {{"gmm", "condition", "--model", model, "--given", "2", "--values", "0.1", "--mapping", "bogus"}, ""},
      {{"gmm", "score", "--model", broken, "--in", "-"}, "1,2,3\n"},
      {{"gmm", "score", "--model", wrong, "--in", "-"}, "1,2,3\n"},
      {{"gmm", "score", "--model", nan_model, "--in", "-"}, "1\n"},
      {{"gmm", "score", "--model", model, "--in", "-"}, "1,2\n"},
      {{"gmm", "sample", "--model", model, "-n", "-3"}, ""},
      {{"gmm", "sample", "--model", model, "--bogus", "1"}, ""},
      {{"gmm", "entropy", "--model", model, "--x-dims", "0,1", "--goals", "-"}, "1,2\n"},
      {{"gmm"}, ""},
      {{"gmm", "fly"}, ""},
      {{"launch"}, ""},
      {{"bench", "engine", "--budget-ms", "0"}, ""},
  };
  for (const Case& c : cases) {
    ExpectOneErrorLine(c.args, c.in);
    EXPECT_TRUE(RunCommand(c.args, c.in).out.empty());
  }
}

TEST_F(CliTest, BinaryExitCodes) {
  const std::string bin = NOTEREACH_BINARY;
  EXPECT_EQ(std::system((bin + " --version > /dev/null").c_str()), 0);
  EXPECT_NE(std::system((bin + " gmm fit --in /nonexistent --scale-all 1 2> /dev/null").c_str()), 0);
  EXPECT_NE(std::system(("printf '1,2\\n3,4,5\\n' | " + bin + " gmm fit --in - 2> /dev/null").c_str()), 0);
  EXPECT_EQ(std::system(("echo '1,2' | " + bin + " gmm fit --in - > /dev/null 2>&1").c_str()), 0);  // scale from the data
}

}  // namespace
}  // namespace notereach::server

namespace notereach::server {
namespace {

TEST(BenchCli, EngineBenchReportsBothPathsAndTheirRatio) {
  std::istringstream in;
  std::ostringstream out, err;
  ASSERT_EQ(RunCli({"bench", "engine", "--budget-ms", "5", "--components", "10"}, in, out, err), 0) << err.str();
  const nlohmann::json j = ParseJson(out.str());
  ASSERT_EQ(j["cases"].size(), 2u);
  for (const auto& c : j["cases"]) {
    EXPECT_GT(c["cached"]["candidates_in_budget"].get<long>(), 0);
    EXPECT_GT(c["naive"]["candidates_in_budget"].get<long>(), 0);
    EXPECT_NEAR(c["speedup"].get<double>(),
                c["naive"]["us_per_candidate"].get<double>() / c["cached"]["us_per_candidate"].get<double>(), 1e-9);
    EXPECT_GT(c["select_next_position"]["candidates_scored"].get<long>(), 0);
  }
  EXPECT_GT(j["log_density"]["ns_per_mixture_evaluation"].get<double>(), 0);
}

}  // namespace
}  // namespace notereach::server

namespace notereach::server {
namespace {

class WorldCliTest : public CliTest {};

TEST_F(WorldCliTest, RenderPerceiveAndReach) {
  const std::string wav = (dir_ / "seq.wav").string();
  const Result r = RunCommand({"world", "render", "--sequence", "C:0.5 F:0.5 D:0.5 E:1", "--timbre", "banjo", "--out", wav});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(ParseJson(r.out)["onsets_s"].size(), 4u);
  const Result p = RunCommand({"world", "perceive", wav, "--timbre", "banjo", "--bof-events", "60"});
  ASSERT_EQ(p.code, 0) << p.err;
  const nlohmann::json j = ParseJson(p.out);
  ASSERT_EQ(j["events"].size(), 4u);
  const auto iois = j["iois_s"];
  ASSERT_EQ(iois.size(), 3u);
  EXPECT_NEAR(iois[0].get<double>(), 0.5, 0.015);
  EXPECT_NEAR(iois[2].get<double>(), 0.5, 0.015);
  EXPECT_EQ(j["events"][0]["sound_vector"].size(), j["bof"]["components"].get<std::size_t>() + 1);
  const Result a = RunCommand({"world", "reach", "--from", "0.05,0.05", "--to", "0.2,0.08", "--time", "1.0", "--repeat", "2"});
  ASSERT_EQ(a.code, 0) << a.err;
  const nlohmann::json reach = ParseJson(a.out);
  ASSERT_EQ(reach["reaches"].size(), 2u);
  EXPECT_GT(reach["reaches"][0]["error_mm"].get<double>(), 0.0);
  EXPECT_LT(reach["reaches"][0]["error_mm"].get<double>(), 60.0);
  // Same seed, same reaches, bit for bit.
  EXPECT_EQ(a.out, RunCommand({"world", "reach", "--from", "0.05,0.05", "--to", "0.2,0.08", "--time", "1.0", "--repeat", "2"}).out);
}

TEST_F(WorldCliTest, BadInputGivesOneClearErrorLine) {
  const std::string wav = (dir_ / "x.wav").string();
  const std::string junk = Write("junk.wav", "RIFF\x10\0\0\0WAVEjunk");
  const std::string layout = Write("layout.json", R"({"columns": ["C", "H"], "durations": [0.5], "column_width_m": 0.04, "row_height_m": 0.04})");
  const std::vector<std::vector<std::string>> cases = {
      {"world", "render", "--sequence", "C:0.5 H:0.5", "--out", wav},
      {"world", "render", "--sequence", "C:-0.5", "--out", wav},
      {"world", "render", "--sequence", "", "--out", wav},
      {"world", "render", "--sequence", "C:0.5", "--timbre", "kazoo", "--out", wav},
      {"world", "render", "--sequence", "C:0.5", "--out", "/nonexistent/dir/x.wav"},
      {"world", "perceive", "/nonexistent.wav"},
      {"world", "perceive", junk},
      {"world", "perceive"},
      {"world", "reach", "--from", "0.05,0.05", "--to", "0.5,0.05"},
      {"world", "reach", "--from", "-0.01,0.05", "--to", "0.1,0.05"},
      {"world", "reach", "--from", "0.05", "--to", "0.1,0.05"},
      {"world", "reach", "--from", "0.05,0.05", "--to", "0.1,0.05", "--time", "-1"},
      {"world", "reach", "--from", "0.05,0.05", "--to", "0.1,0.05", "--time", "0.01"},
      {"world", "reach", "--from", "0.05,0.05", "--to", "0.1,nan"},
      {"world", "reach", "--from", "0.05,0.05", "--to", "0.1,0.05", "--layout", layout},
      {"world", "fly"},
  };
  for (const auto& args : cases) ExpectOneErrorLine(args);
}

TEST(BenchCli, WorldBenchReportsEveryPart) {
  std::istringstream in;
  std::ostringstream out, err;
  ASSERT_EQ(RunCli({"bench", "world", "--audio-s", "5", "--reaches", "2", "--steps", "3"}, in, out, err), 0) << err.str();
  const nlohmann::json j = ParseJson(out.str());
  EXPECT_GT(j["perception"]["full_x_realtime"].get<double>(), 0);
  EXPECT_GT(j["arm"]["x_realtime"].get<double>(), 0);
  EXPECT_EQ(j["exploration_step"]["steps"].get<int>(), 3);
}

}  // namespace
}  // namespace notereach::server

namespace notereach::server {
namespace {

class ExperimentCliTest : public CliTest {};

TEST_F(ExperimentCliTest, StrategiesWritesCsvSummaryAndReport) {
  const std::string out = (dir_ / "strat").string();
  const Result r = RunCommand({"experiment", "strategies", "--runs", "2", "--samples", "10", "--eval-draws", "30",
                               "--budget", "10", "--strategies", "random,prior", "--out", out});
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = ParseJson(r.out);
  EXPECT_EQ(j["strategies"].size(), 2u);
  EXPECT_TRUE(j["tests"].contains("prior_vs_random"));
  EXPECT_EQ(j["strategies"]["prior"]["mean_curve"].size(), 10u);
  for (const char* f : {"runs.csv", "curves.csv", "summary.json", "report.html"}) {
    EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(out) / f)) << f;
  }
  std::ifstream runs(std::filesystem::path(out) / "runs.csv");
  std::string line;
  int lines = 0;
  while (std::getline(runs, line)) ++lines;
  EXPECT_EQ(lines, 1 + 4);
  EXPECT_NE(r.err.find("100%"), std::string::npos);  // the progress bar reached the end
}

TEST_F(ExperimentCliTest, AnytimeBudgetScoresWithinWallTime) {
  const std::string out = (dir_ / "anytime").string();
  const Result r = RunCommand({"experiment", "strategies", "--runs", "1", "--samples", "8", "--eval-draws", "20",
                               "--budget-ms", "2", "--strategies", "prior", "--jobs", "1", "--out", out});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(ParseJson(r.out)["strategies"]["prior"]["mean_curve"].size(), 8u);
}

// A set of worlds: each world's own report and the set's summary with the bars per world and
// the pooled reliability diagram.
TEST_F(ExperimentCliTest, CalibrationOnASetOfWorldsReportsEachAndThePool) {
  const std::string worlds = Write("worlds.json", R"({"name": "tiny", "worlds": [
      {"layout": "unimodal", "goals": "C:0.5 E:1", "seed": 5},
      {"layout": "multimodal", "goals": "G:1 D:0.5 A:2", "seed": 6, "runs": 1}]})");
  const std::string out = (dir_ / "set").string();
  const Result r = RunCommand({"experiment", "calibration", "--worlds", worlds, "--runs", "1", "--samples", "30",
                               "--body-reaches", "20", "--attempts", "8", "--self-draws", "4", "--candidates", "4",
                               "--jobs", "1", "--out", out});
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = ParseJson(r.out);
  EXPECT_EQ(j["set"], "tiny");
  ASSERT_EQ(j["worlds"].size(), 2u);
  EXPECT_EQ(j["worlds"][1]["goals"], "G:1 D:0.5 A:2");
  EXPECT_EQ(j["worlds"][1]["pairs"], 3);
  for (const nlohmann::json& w : j["worlds"]) {
    EXPECT_TRUE(w["passes"].contains("pairwise_ece"));
    EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(out) / w["report"].get<std::string>()));  // relative to OUT
  }
  for (const char* f : {"summary.json", "report.html", "reliability.svg", "world-1/attempts.csv", "world-2/summary.json"}) {
    EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(out) / f)) << f;
  }
  EXPECT_NE(r.err.find("world 2/2"), std::string::npos);
}

TEST_F(ExperimentCliTest, BadWorldSetsGiveOneClearErrorLine) {
  const std::string ok = Write("ok.json", R"({"worlds": [{"goals": "C:0.5", "seed": 1}]})");
  for (const std::string& text : {std::string("not json"), std::string("[1]"), std::string(R"({"worlds": []})"),
                                  std::string(R"({"worlds": [{"goals": "C:0.5"}]})"),
                                  std::string(R"({"worlds": [{"goals": "C:0.5", "seed": -1}]})"),
                                  std::string(R"({"worlds": [{"goals": "", "seed": 1}]})"),
                                  std::string(R"({"worlds": [{"goals": "C:0.5", "seed": 1, "colour": "red"}]})"),
                                  std::string(R"({"worlds": [{"goals": "C:0.5", "seed": 1, "runs": 0}]})"),
                                  std::string(R"({"worlds": [{"goals": "C:0.5", "seed": 1}], "extra": 1})")}) {
    ExpectOneErrorLine({"experiment", "calibration", "--worlds", Write("bad.json", text)});
  }
  ExpectOneErrorLine({"experiment", "calibration", "--worlds", "/nonexistent/worlds.json"});
  ExpectOneErrorLine({"experiment", "calibration", "--worlds", ok, "--layout", "unimodal"});
  ExpectOneErrorLine({"experiment", "calibration", "--worlds", ok, "--seed", "3"});
  ExpectOneErrorLine({"experiment", "calibration", "--worlds"});
}

TEST_F(ExperimentCliTest, BadOptionsGiveOneClearErrorLine) {
  const std::vector<std::vector<std::string>> cases = {
      {"experiment"},
      {"experiment", "dance"},
      {"experiment", "strategies", "--runs", "0"},
      {"experiment", "strategies", "--goals", "C:0.5 H:1"},
      {"experiment", "strategies", "--strategies", "greedy"},
      {"experiment", "strategies", "--layout", "pentatonic"},
      {"experiment", "strategies", "--timbre", "kazoo"},
      {"experiment", "strategies", "--jobs", "-1"},
      {"experiment", "strategies", "--samples", "2.5"},
      {"experiment", "strategies", "--budget-ms", "0"},
      {"experiment", "strategies", "--budget-ms", "5", "--budget", "10"},
      {"experiment", "calibration", "--residual-prior", "-1"},
      {"experiment", "calibration", "--residual-prior", "nan"},
      {"experiment", "calibration", "--residual-half-life", "-0.5"},
      {"experiment", "calibration", "--residual-half-life", "nan"},
      {"experiment", "calibration", "--residual-bandwidth", "0"},
      {"experiment", "calibration", "--residual-bandwidth", "wide"},
      {"experiment", "calibration", "--residual-errors", "latest"},
      {"experiment", "imitation", "--residual-prior", "1", "2"},
      {"experiment", "calibration", "--rehearsal", "1.5"},
      {"experiment", "calibration", "--rehearsal", "-0.1"},
      {"experiment", "imitation", "--recalibrate", "2"},
      {"experiment", "strategies", "--budget-ms", "soon"},
      {"experiment", "progress", "--budget-ms", "auto", "--budget", "10"},
      {"experiment", "imitation", "--time-filter", "maybe"},
      {"experiment", "calibration", "--time-filter", ""},
      {"experiment", "calibration", "--think", "hard"},
      {"experiment", "calibration", "--recalibrate-on", "some"},
      {"experiment", "imitation", "--think", "measured", "fixed"},
      {"experiment", "strategies", "--reach-ahead", "sometimes"},
      {"experiment", "progress", "--reach-ahead", ""},
      {"experiment", "strategies", "--touch-prediction", "maybe"},
      {"experiment", "strategies", "--goal-search", "wide"},
      {"experiment", "calibration", "--variants", "maybe"},
      {"experiment", "calibration", "--plan-commands", "clamped"},
      {"experiment", "calibration", "--recalibration-prior-sd", "0"},
      {"experiment", "calibration", "--recalibration-prior-sd", "nan"},
      {"experiment", "calibration", "--recalibration-progress", "maybe"},
      {"experiment", "calibration", "--recalibration-slack", "late"},
      {"experiment", "calibration", "--recalibration-slack", ""},
      {"experiment", "calibration", "--recalibration-relevance", "believe"},
      {"experiment", "calibration", "--recalibration-relevance", ""},
      {"experiment", "calibration", "--recalibration-near", "-0.01"},
      {"experiment", "calibration", "--recalibration-near", "nan"},
      {"experiment", "calibration", "--recalibration-near", "2"},
      {"experiment", "calibration", "--recalibration-near-prior", "goals"},
      {"experiment", "calibration", "--recalibration-near-prior", ""},
      {"experiment", "calibration", "--residual-trend", "1"},
      {"experiment", "calibration", "--residual-centred", "yes"},
      {"experiment", "calibration", "--residual-time-scale", "-0.05"},
      {"experiment", "calibration", "--residual-time-scale", "11"},
      {"experiment", "calibration", "--residual-time-scale", "fast"},
      {"experiment", "calibration", "--deadline-time-scale", "0.01"},
      {"experiment", "calibration", "--deadline-time-scale", "inf"},
      {"experiment", "progress", "--near-components", "near"},
      {"experiment", "body", "--event-frames", "centered"},
      {"experiment", "calibration", "--pooling", "mean"},
      {"experiment", "progress", "--estimate", "nearest-3"},
      {"experiment", "strategies", "--sound-scale", "data"},
      {"experiment", "progress", "--weights", "equal"},
      {"experiment", "strategies", "--landing-novelty", "maybe"},
      {"experiment", "strategies", "--search-share", "0"},
      {"experiment", "strategies", "--search-share", "1.5"},
      {"experiment", "calibration", "--self-starts", "practice"},
      {"experiment", "strategies", "--self-starts", "rehearsed"},  // not an option of strategies
  };
  for (const auto& args : cases) ExpectOneErrorLine(args);
}

}  // namespace
}  // namespace notereach::server

namespace notereach::server {
namespace {

TEST(CliHelp, HelpAfterACommandDescribesThatCommand) {
  const Result calibration = RunCommand({"experiment", "calibration", "--help"});
  EXPECT_EQ(calibration.code, 0);
  EXPECT_EQ(calibration.err, "");
  EXPECT_EQ(calibration.out.rfind("usage: notereach experiment calibration", 0), 0u) << calibration.out;
  EXPECT_NE(calibration.out.find("predicted vs observed success"), std::string::npos);
  EXPECT_EQ(calibration.out.find("experiment strategies"), std::string::npos) << calibration.out;

  const Result serve = RunCommand({"serve", "--port", "1", "-h"});
  EXPECT_EQ(serve.code, 0);
  EXPECT_NE(serve.out.find("--max-sessions"), std::string::npos) << serve.out;  // a continuation line
  EXPECT_EQ(serve.out.find("healthcheck"), std::string::npos) << serve.out;

  const Result gmm = RunCommand({"gmm", "--help"});
  EXPECT_NE(gmm.out.find("gmm fit"), std::string::npos);
  EXPECT_NE(gmm.out.find("gmm entropy"), std::string::npos);
  EXPECT_EQ(gmm.out.find("world render"), std::string::npos) << gmm.out;

  // An unknown command's help is the whole usage.
  const Result unknown = RunCommand({"frobnicate", "--help"});
  EXPECT_EQ(unknown.code, 0);
  EXPECT_NE(unknown.out.find("Experiments"), std::string::npos);
}

TEST(LayoutJson, BuiltinGridAndExplicitKeysRoundTrip) {
  EXPECT_EQ(DecodeLayout(ParseJson("\"multimodal\"")).keys.size(), 42u);
  const sim::Layout grid = DecodeLayout(ParseJson(
      R"({"name": "sharps", "columns": ["C", "C#", "D"], "durations": [0.25, 0.5], "column_width_m": 0.03, "row_height_m": 0.05})"));
  EXPECT_EQ(grid.keys.size(), 6u);
  EXPECT_NEAR(grid.width_m, 0.09, 1e-12);
  const sim::Layout back = DecodeLayout(ParseJson(EncodeLayout(grid).dump()));
  ASSERT_EQ(back.keys.size(), grid.keys.size());
  for (std::size_t i = 0; i < back.keys.size(); ++i) {
    EXPECT_EQ(back.keys[i].sound, grid.keys[i].sound);
    EXPECT_DOUBLE_EQ(back.keys[i].x1_m, grid.keys[i].x1_m);
  }
  const sim::Oracle oracle(back);
  EXPECT_TRUE(oracle.Produces({0.045, 0.07}, sim::Sound{"C#", 0.5}));
  for (const char* bad : {R"("pentatonic")", R"({"columns": ["C"], "durations": [0.5]})",
                          R"({"columns": ["C"], "durations": [-1], "column_width_m": 0.03, "row_height_m": 0.03})",
                          R"({"keys": [], "width_m": 0.1, "height_m": 0.1})",
                          R"({"keys": [{"note": "C", "duration_s": 0.5, "x0_m": 0, "y0_m": 0, "x1_m": 0.2, "y1_m": 0.05}], "width_m": 0.1, "height_m": 0.1})",
                          R"([1, 2])"}) {
    EXPECT_THROW(DecodeLayout(ParseJson(bad)), std::invalid_argument) << bad;
  }
}

TEST_F(WorldCliTest, ReachOnAUserLayoutFromJson) {
  const std::string layout = Write("grid.json", R"({"name": "wide", "columns": ["A","B","C","D","E","F","G"], "durations": [0.5, 1], "column_width_m": 0.035, "row_height_m": 0.05})");
  const Result r = RunCommand({"world", "reach", "--from", "0.05,0.02", "--to", "0.2,0.08", "--layout", layout});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(ParseJson(r.out)["layout"], "wide");
}

}  // namespace
}  // namespace notereach::server
