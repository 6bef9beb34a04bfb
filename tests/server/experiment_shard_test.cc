// `--shard I/N` and `notereach experiment merge` (server/src/experiment_shard.h): for every
// experiment, the merge of N shards writes the same files as the one-process run, byte for byte
// (timing.json aside), and bad splits or shard directories give one clear error line, exit code 2.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "notereach/server/cli.h"
#include "notereach/server/json_codec.h"
#include "server/cli_test_util.h"

namespace notereach::server::shard_test {
namespace {

namespace fs = std::filesystem;
using testing::CliResult;
using testing::ExpectOneErrorLine;
using testing::RunCommand;
using Args = std::vector<std::string>;

std::string ReadFile(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

// Every file under `dir` but timing.json files (path relative to dir → content).
std::map<std::string, std::string> Files(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file() || e.path().filename() == "timing.json") continue;
    files[fs::relative(e.path(), dir).generic_string()] = ReadFile(e.path());
  }
  return files;
}

Args With(Args args, const Args& more) {
  args.insert(args.end(), more.begin(), more.end());
  return args;
}

class ExperimentShardTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("notereach_shard_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                                        "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }

  // Shard I/N of `args` into dir_/<tag>-I-of-N, on one thread (the whole run uses two).
  std::string RunShard(const Args& args, const std::string& tag, int i, int n) {
    const std::string out = (dir_ / (tag + "-" + std::to_string(i) + "-of-" + std::to_string(n))).string();
    const CliResult r = RunCommand(With(args, {"--shard", std::to_string(i) + "/" + std::to_string(n), "--jobs", "1", "--out", out}));
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(r.out.empty()) << "a shard has no summary to print: " << r.out;
    return out;
  }

  // The one-process run of `args`, then for N = 1, 3 and 4 its shards merged: the same files. The
  // 1 + 3 + 4 shards run two at a time (like two machines), each on one thread.
  void ExpectMergesEqualOneProcessRun(const Args& args, const std::string& tag) {
    const fs::path whole = dir_ / (tag + "-whole");
    const CliResult w = RunCommand(With(args, {"--jobs", "2", "--out", whole.string()}));
    ASSERT_EQ(w.code, 0) << w.err;
    const std::map<std::string, std::string> expected = Files(whole);
    ASSERT_TRUE(expected.count("summary.json") && expected.count("report.html")) << tag;
    EXPECT_TRUE(fs::exists(whole / "timing.json"));
    EXPECT_EQ(ParseJson(expected.at("summary.json")).count("wall_s"), 0u) << "the wall time is in timing.json";

    std::vector<std::pair<int, int>> shards;  // (I, N)
    for (const int n : {1, 3, 4})
      for (int i = 0; i < n; ++i) shards.emplace_back(i, n);
    std::vector<std::string> dirs(shards.size());
    std::atomic<std::size_t> next{0};
    auto worker = [&] {
      for (std::size_t k = next++; k < shards.size(); k = next++) dirs[k] = RunShard(args, tag, shards[k].first, shards[k].second);
    };
    std::thread other(worker);
    worker();
    other.join();

    for (const int n : {1, 3, 4}) {
      Args merge{"experiment", "merge", (dir_ / (tag + "-merged-" + std::to_string(n))).string()};
      for (std::size_t k = shards.size(); k-- > 0;)  // any order
        if (shards[k].second == n) merge.push_back(dirs[k]);
      const CliResult m = RunCommand(merge);
      ASSERT_EQ(m.code, 0) << m.err;
      EXPECT_EQ(m.out, w.out) << tag << " N=" << n << ": the summary on stdout";
      const std::map<std::string, std::string> got = Files(merge[2]);
      std::vector<std::string> names_expected, names_got;
      for (const auto& [name, text] : expected) names_expected.push_back(name);
      for (const auto& [name, text] : got) names_got.push_back(name);
      ASSERT_EQ(names_got, names_expected) << tag << " N=" << n;
      for (const auto& [name, text] : expected) {
        EXPECT_TRUE(got.at(name) == text) << tag << " N=" << n << ": " << name << " differs from the one-process run's";
      }
      EXPECT_TRUE(ParseJson(ReadFile(fs::path(merge[2]) / "timing.json")).contains("merged_from"));
    }
  }

  fs::path dir_;
};

// Tiny sizes, N = 1, 3, 4: strategies and the world set at 3 runs (N = 4 leaves a shard empty), the
// others at 2 (a run's world costs ~0.5 s to set up, 4 × runs times per test; N = 3 and 4 leave
// shards empty, AShardWrites... and MoreShards... have shards of several runs).
const Args kImitationOptions{"--runs", "2", "--samples", "20", "--body-reaches", "10", "--attempts", "6", "--self-draws", "3",
                             "--candidates", "3", "--eval-draws", "10", "--budget", "5"};

TEST_F(ExperimentShardTest, StrategiesMergeIsByteIdentical) {
  ExpectMergesEqualOneProcessRun({"experiment", "strategies", "--runs", "3", "--samples", "10", "--eval-draws", "10",
                                  "--budget", "5", "--strategies", "random,prior"},
                                 "strategies");
}

TEST_F(ExperimentShardTest, SnapshotsMergeIsByteIdentical) {
  ExpectMergesEqualOneProcessRun({"experiment", "snapshots", "--runs", "2", "--stages", "3,6", "--draws", "5",
                                  "--eval-draws", "10", "--budget", "5", "--layout", "multimodal"},
                                 "snapshots");
}

TEST_F(ExperimentShardTest, ProgressMergeIsByteIdentical) {
  // Short windows so that plateaus and correlations (NaN where undefined) are in the results.
  ExpectMergesEqualOneProcessRun({"experiment", "progress", "--runs", "2", "--samples", "12", "--eval-draws", "10",
                                  "--budget", "5", "--window", "4", "--plateau-window", "4", "--min-samples", "5",
                                  "--patience", "3", "--diagnose", "1"},
                                 "progress");
}

TEST_F(ExperimentShardTest, BodyMergeIsByteIdentical) {
  ExpectMergesEqualOneProcessRun({"experiment", "body", "--runs", "2", "--samples", "10", "--body-reaches", "8",
                                  "--test-reaches", "4", "--eval-draws", "10", "--budget", "5", "--diagnose", "1"},
                                 "body");
}

TEST_F(ExperimentShardTest, ImitationMergeIsByteIdentical) {
  ExpectMergesEqualOneProcessRun(With({"experiment", "imitation"}, kImitationOptions), "imitation");
}

TEST_F(ExperimentShardTest, CalibrationMergeIsByteIdentical) {
  ExpectMergesEqualOneProcessRun(With({"experiment", "calibration"}, kImitationOptions), "calibration");
}

TEST_F(ExperimentShardTest, CalibrationOnWorldsMergeIsByteIdentical) {
  // 2 + 1 runs in the flattened (world, run) index: N = 4 leaves shard 3 empty.
  const std::string worlds = Write("worlds.json", R"({"name": "tiny", "worlds": [
      {"layout": "unimodal", "goals": "C:0.5 E:1", "seed": 5},
      {"layout": "multimodal", "goals": "G:1 D:0.5 A:2", "seed": 6, "runs": 1}]})");
  ExpectMergesEqualOneProcessRun({"experiment", "calibration", "--worlds", worlds, "--runs", "2", "--samples", "20",
                                  "--body-reaches", "10", "--attempts", "6", "--self-draws", "3", "--candidates", "3",
                                  "--eval-draws", "10", "--budget", "5"},
                                 "worlds");
}

// Cheap runs for the error cases.
const Args kSmall{"experiment", "strategies", "--runs", "3", "--samples", "5", "--eval-draws", "10", "--budget", "5",
                  "--strategies", "random"};

TEST_F(ExperimentShardTest, AShardWritesItsRunsAManifestAndJsonProgress) {
  ::setenv("NOTEREACH_PROGRESS", "json", 1);
  const std::string out = (dir_ / "s").string();
  const CliResult r = RunCommand(With(kSmall, {"--shard", "0/2", "--out", out}));
  ::unsetenv("NOTEREACH_PROGRESS");
  ASSERT_EQ(r.code, 0) << r.err;
  // Runs 0 and 2 of 3: the progress is over the shard's own runs.
  EXPECT_NE(r.err.find(R"({"progress":{"done":2,"elapsed_s":)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(R"("total":2)"), std::string::npos) << r.err;
  const nlohmann::json m = ParseJson(ReadFile(fs::path(out) / "shard.json"));
  EXPECT_EQ(m["experiment"], "strategies");
  EXPECT_EQ(m["shard"]["index"], 0);
  EXPECT_EQ(m["shard"]["count"], 2);
  EXPECT_EQ(m["total_runs"], 3);
  EXPECT_EQ(m["run_indices"], nlohmann::json::array({0, 2}));
  EXPECT_EQ(m["seed"], 1);
  EXPECT_TRUE(m.contains("format") && m.contains("config") && m.contains("args"));
  for (const nlohmann::json& a : m["args"]) EXPECT_NE(a, "--shard") << "the manifest's command line has no --shard";
  EXPECT_TRUE(fs::exists(fs::path(out) / "runs" / "run-000000.json"));
  EXPECT_TRUE(fs::exists(fs::path(out) / "runs" / "run-000002.json"));
  EXPECT_FALSE(fs::exists(fs::path(out) / "runs" / "run-000001.json"));
  EXPECT_FALSE(fs::exists(fs::path(out) / "summary.json")) << "a shard writes nothing that depends on the others";
  EXPECT_TRUE(ParseJson(ReadFile(fs::path(out) / "timing.json")).contains("wall_s"));
}

TEST_F(ExperimentShardTest, MoreShardsThanRunsLeaveEmptyShardsThatMerge) {
  const std::string whole = (dir_ / "whole").string();
  ASSERT_EQ(RunCommand(With(kSmall, {"--out", whole})).code, 0);
  Args merge{"experiment", "merge", (dir_ / "merged").string()};
  for (int i = 0; i < 5; ++i) {
    const std::string out = (dir_ / ("s" + std::to_string(i))).string();
    const CliResult r = RunCommand(With(kSmall, {"--shard", std::to_string(i) + "/5", "--out", out}));
    ASSERT_EQ(r.code, 0) << r.err;
    merge.push_back(out);
  }
  EXPECT_EQ(ParseJson(ReadFile(fs::path(merge.back()) / "shard.json"))["run_indices"], nlohmann::json::array());
  const CliResult m = RunCommand(merge);
  ASSERT_EQ(m.code, 0) << m.err;
  EXPECT_EQ(Files(merge[2]), Files(whole));
}

TEST_F(ExperimentShardTest, BadShardsGiveOneErrorLineAndExitCode2) {
  const auto expect_usage_error = [](const Args& args, const std::string& names) {
    ExpectOneErrorLine(args);
    const CliResult r = RunCommand(args);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(names), std::string::npos) << "the error should name " << names << ": " << r.err;
  };
  const std::string out = (dir_ / "x").string();
  for (const std::string bad : {"3/3", "0/0", "x", "1", "-1/2", "1/-2", "a/b", "1/2/3", "2/1", ""}) {
    expect_usage_error(With(kSmall, {"--shard", bad, "--out", out}), "--shard");
  }
  const std::string s0 = RunShard(kSmall, "a", 0, 3), s1 = RunShard(kSmall, "a", 1, 3), s2 = RunShard(kSmall, "a", 2, 3);
  const std::string merged = (dir_ / "merged").string();
  expect_usage_error({"experiment", "merge", merged}, "merge");
  expect_usage_error({"experiment", "merge", merged, s0, s1}, "shard 2/3 is missing");
  expect_usage_error({"experiment", "merge", merged, s0, s1, s1, s2}, s1);
  expect_usage_error({"experiment", "merge", merged, s0, s1, (dir_ / "nothing").string()}, (dir_ / "nothing").string());
  expect_usage_error({"experiment", "merge", s1, s0, s1, s2}, s1);  // OUT is a shard directory
  // Shards of another seed, another config, another experiment, another split.
  const std::string seed2 = RunShard(With(kSmall, {"--seed", "2"}), "seed2", 2, 3);
  expect_usage_error({"experiment", "merge", merged, s0, s1, seed2}, seed2);
  const std::string samples = RunShard(With({"experiment", "strategies", "--runs", "3", "--samples", "6"},
                                            {"--eval-draws", "10", "--budget", "5", "--strategies", "random"}),
                                       "samples", 2, 3);
  expect_usage_error({"experiment", "merge", merged, s0, s1, samples}, samples);
  const std::string other = RunShard({"experiment", "snapshots", "--runs", "2", "--stages", "3", "--draws", "5",
                                      "--eval-draws", "10", "--budget", "5"},
                                     "snap", 2, 3);
  expect_usage_error({"experiment", "merge", merged, s0, s1, other}, other);
  const std::string of4 = RunShard(kSmall, "four", 2, 4);
  expect_usage_error({"experiment", "merge", merged, s0, s1, of4}, of4);
  // A corrupted per-run file: not JSON, a field missing, a run file missing.
  const fs::path run1 = fs::path(s1) / "runs" / "run-000001.json";
  const std::string good = ReadFile(run1);
  std::ofstream(run1) << good.substr(0, good.size() / 2);
  expect_usage_error({"experiment", "merge", merged, s0, s1, s2}, run1.string());
  std::ofstream(run1) << R"([{"run": 1, "strategy": "random"}])";
  expect_usage_error({"experiment", "merge", merged, s0, s1, s2}, run1.string());
  nlohmann::json shorter = ParseJson(good);
  shorter[0]["real_precision"].erase(0);  // the writer indexes by sample: an error, not a crash
  std::ofstream(run1) << shorter.dump();
  expect_usage_error({"experiment", "merge", merged, s0, s1, s2}, run1.string());
  std::ofstream(run1) << nlohmann::json::array({ParseJson(good)[0], ParseJson(good)[0]}).dump();  // 2 results, 1 strategy
  expect_usage_error({"experiment", "merge", merged, s0, s1, s2}, run1.string());
  fs::remove(run1);
  expect_usage_error({"experiment", "merge", merged, s0, s1, s2}, run1.string());
  std::ofstream(run1) << good;
  const CliResult ok = RunCommand({"experiment", "merge", merged, s0, s1, s2});
  EXPECT_EQ(ok.code, 0) << ok.err;
}

}  // namespace
}  // namespace notereach::server::shard_test
