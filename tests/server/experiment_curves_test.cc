// CLI tests of `notereach experiment snapshots` and `notereach experiment progress`.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "notereach/server/cli.h"
#include "notereach/server/json_codec.h"
#include "server/cli_test_util.h"

namespace notereach::server {
namespace {

namespace fs = std::filesystem;

using Result = testing::CliResult;
inline Result RunNotereach(const std::vector<std::string>& args) { return testing::RunCommand(args); }

int CountLines(const fs::path& p) {
  std::ifstream f(p);
  std::string line;
  int n = 0;
  while (std::getline(f, line)) ++n;
  return n;
}

std::string ReadFile(const fs::path& p) {
  std::ifstream f(p);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

class ExperimentCurvesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() /
        ("notereach_curves_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
         "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ExperimentCurvesTest, SnapshotsWritesPointsPrecisionSummaryAndReport) {
  const fs::path out = dir_ / "snap";
  const Result r =
      RunNotereach({"experiment", "snapshots", "--stages", "12,4", "--draws", "20", "--eval-draws",
                    "30", "--budget", "10", "--layout", "multimodal", "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = ParseJson(r.out);
  EXPECT_EQ(j["experiment"], "snapshots");
  EXPECT_EQ(j["config"]["runs"], 1);  // one example run by default, as in the paper
  EXPECT_EQ(j["config"]["layout"], "multimodal");
  ASSERT_EQ(j["stages"].size(), 2u);
  EXPECT_EQ(j["stages"][0]["samples"], 4);  // sorted
  EXPECT_EQ(j["stages"][1]["samples"], 12);
  EXPECT_EQ(j["stages"][1]["goals"].size(), 4u);
  for (const char* f : {"points.csv", "precision.csv", "summary.json", "report.html"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  EXPECT_EQ(CountLines(out / "points.csv"), 1 + 2 * 4 * 20);
  EXPECT_EQ(CountLines(out / "precision.csv"), 1 + 2 * 4);
  const std::string html = ReadFile(out / "report.html");
  EXPECT_NE(html.find("Fig. 8"), std::string::npos);
  EXPECT_NE(html.find("C:0.5: est "), std::string::npos);  // per-goal titles carry est / real
  EXPECT_NE(html.find(" / real "), std::string::npos);
  EXPECT_NE(html.find("G:2"), std::string::npos);  // keys are labelled
  EXPECT_EQ(ParseJson(ReadFile(out / "summary.json")), j);
}

TEST_F(ExperimentCurvesTest, ProgressWritesCurvesCorrelationsAndReport) {
  const fs::path out = dir_ / "prog";
  const Result r =
      RunNotereach({"experiment",   "progress",  "--runs",        "2",  "--samples",   "30",
                    "--eval-draws", "40",        "--budget",      "10", "--window",    "5",
                    "--patience",   "5",         "--min-samples", "10", "--threshold", "0.01",
                    "--out",        out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = ParseJson(r.out);
  EXPECT_EQ(j["experiment"], "progress");
  ASSERT_EQ(j["runs"].size(), 2u);
  EXPECT_EQ(j["config"]["derivative_window"], 5);
  EXPECT_EQ(j["config"]["plateau"]["window"],
            5);  // follows --window unless --plateau-window is given
  EXPECT_TRUE(j.contains("mean_derivative_correlation"));
  for (const auto& run : j["runs"]) {
    EXPECT_TRUE(run["derivative_correlation"].is_number()) << run.dump();
    if (run["estimated_plateau"].is_number()) {
      EXPECT_GE(run["estimated_plateau"].get<int>(), 10);
    }
  }
  for (const char* f : {"curves.csv", "runs.csv", "summary.json", "report.html"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  EXPECT_EQ(CountLines(out / "curves.csv"), 1 + 2 * 30);
  EXPECT_EQ(CountLines(out / "runs.csv"), 1 + 2);
  const std::string html = ReadFile(out / "report.html");
  EXPECT_NE(html.find("Fig. 12"), std::string::npos);
  EXPECT_NE(html.find("r (derivatives)"), std::string::npos);
  EXPECT_NE(r.err.find("100%"), std::string::npos);  // the progress bar reached the end
}

TEST_F(ExperimentCurvesTest, BadOptionsGiveOneClearErrorLine) {
  const std::vector<std::vector<std::string>> cases = {
      {"experiment", "snapshots", "--samples", "50"},  // the stages set the length
      {"experiment", "snapshots", "--stages", "0,20"},
      {"experiment", "snapshots", "--stages", "20,x"},
      {"experiment", "snapshots", "--stages", ""},
      {"experiment", "snapshots", "--draws", "-1"},
      {"experiment", "snapshots", "--strategy", "greedy"},
      {"experiment", "snapshots", "--layout", "pentatonic"},
      {"experiment", "progress", "--runs", "0"},
      {"experiment", "progress", "--window", "1"},
      {"experiment", "progress", "--threshold", "-0.1"},
      {"experiment", "progress", "--patience", "0"},
      {"experiment", "progress", "--min-samples", "2.5"},
      {"experiment", "progress", "--goals", "C:0.5 H:1"},
      {"experiment", "progress", "--stages", "20"},
  };
  for (const auto& args : cases) testing::ExpectOneErrorLine(args);
}

}  // namespace
}  // namespace notereach::server
