#include "jobs/slurm_backend.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "jobs/experiment_jobs.h"

// The Slurm backend's reading of squeue/scontrol/sacct, against fake commands on PATH (the real
// cluster is tests/deploy/slurm_sweep_test.sh).
namespace notereach::server::jobs {
namespace slurm_backend_test {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

class SlurmBackendTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("notereach-slurm-fake-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    const char* path = std::getenv("PATH");
    old_path_ = path != nullptr ? path : "";
    ::setenv("PATH", (dir_.string() + ":" + old_path_).c_str(), 1);
  }
  void TearDown() override {
    ::setenv("PATH", old_path_.c_str(), 1);
    fs::remove_all(dir_);
  }
  // A fake command: a shell script with `body`.
  void Fake(const std::string& name, const std::string& body) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << "#!/bin/sh\n" << body << "\n";
    ::chmod(p.c_str(), 0755);
  }
  fs::path dir_;
  std::string old_path_;
};

TEST_F(SlurmBackendTest, LiveJobsFromSqueueEndedOnesFromScontrol) {
  Fake("squeue", "echo '12_0|RUNNING'; echo '12_1|PENDING'");
  Fake("scontrol",
       "case \"$4\" in\n"
       "12) echo 'JobId=14 ArrayJobId=12 ArrayTaskId=2 JobState=COMPLETED Reason=None ExitCode=0:0';\n"
       "    echo 'JobId=15 ArrayJobId=12 ArrayTaskId=3 JobState=FAILED Reason=NonZeroExitCode ExitCode=1:0';\n"
       "    echo 'JobId=12 ArrayJobId=12 ArrayTaskId=0 JobState=RUNNING';;\n"
       "13) echo 'JobId=13 JobName=merge JobState=CANCELLED Reason=Dependency';;\n"
       "esac");
  Fake("sacct", "echo 'Slurm accounting storage is disabled' >&2; exit 1");
  SlurmOptions o;
  const SlurmSubmission sub{"12", "13", 4};
  const SlurmStates s = QuerySlurm(o, sub, {});
  EXPECT_EQ(s.shards.at(0), "RUNNING");  // squeue's, not scontrol's
  EXPECT_EQ(s.shards.at(1), "PENDING");
  EXPECT_EQ(s.shards.at(2), "COMPLETED");
  EXPECT_EQ(s.shards.at(3), "FAILED");
  EXPECT_EQ(s.merge, "CANCELLED");
  EXPECT_TRUE(IsFinalState(s.shards.at(3)));
  EXPECT_FALSE(IsFinalState(s.shards.at(0)));
}

TEST_F(SlurmBackendTest, JobsNobodyKnowsAreUnknownButAnUnreachableControllerIsAskedAgain) {
  Fake("squeue", "echo 'slurm_load_jobs error: Invalid job id specified' >&2; exit 1");
  Fake("scontrol", "echo 'slurm_load_jobs error: Invalid job id specified' >&2; exit 1");
  Fake("sacct", "exit 1");
  const SlurmSubmission sub{"12", "13", 2};
  SlurmStates s = QuerySlurm({}, sub, {});
  EXPECT_EQ(s.merge, "UNKNOWN");
  EXPECT_EQ(s.shards.at(1), "UNKNOWN");

  Fake("squeue", "echo 'squeue: error: Unable to contact slurm controller (connect failure)' >&2; exit 1");
  Fake("scontrol", "echo 'slurm_load_jobs error: Unable to contact slurm controller' >&2; exit 1");
  s = QuerySlurm({}, sub, {});
  EXPECT_TRUE(s.merge.empty());
  EXPECT_TRUE(s.shards.empty());
  EXPECT_NE(s.error.find("Unable to contact"), std::string::npos) << s.error;
}

// Past the controller's MinJobAge neither squeue nor scontrol knows the jobs; a cluster that keeps
// accounting still does. sacct's lines: array tasks as ARRAY_I, "CANCELLED by UID", steps and
// other jobs ignored, a task past the shard count ignored; what sacct does not know is UNKNOWN.
TEST_F(SlurmBackendTest, EndedJobsTheControllerForgotComeFromSacct) {
  Fake("squeue", "echo 'slurm_load_jobs error: Invalid job id specified' >&2; exit 1");
  Fake("scontrol", "echo 'slurm_load_jobs error: Invalid job id specified' >&2; exit 1");
  Fake("sacct", "printf '%s ' \"$@\" > \"" + (dir_ / "sacct-argv").string() + "\"\n"
                "echo '12_0|COMPLETED'; echo '12_1|CANCELLED by 0'; echo '12_1.batch|FAILED';\n"
                "echo '12_7|COMPLETED'; echo '99_2|FAILED'; echo 'garbage'; echo '13|COMPLETED'");
  const SlurmSubmission sub{"12", "13", 3};
  const SlurmStates s = QuerySlurm({}, sub, {});
  EXPECT_EQ(s.shards.at(0), "COMPLETED");
  EXPECT_EQ(s.shards.at(1), "CANCELLED");
  EXPECT_EQ(s.shards.at(2), "UNKNOWN");  // sacct does not know it either; the controller answered
  EXPECT_EQ(s.shards.size(), 3u);
  EXPECT_EQ(s.merge, "COMPLETED");
  std::ifstream argv(dir_ / "sacct-argv");
  std::string line;
  std::getline(argv, line);
  EXPECT_EQ(line, "-n -P -X -j 12,13 -o JobID,State ");
}

TEST_F(SlurmBackendTest, ACommandThatHangsIsKilledAtItsTimeout) {
  Fake("hangs", "sleep 30");
  const auto t0 = std::chrono::steady_clock::now();
  const CommandResult r = RunCommand({"hangs"}, 300ms);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);
  EXPECT_NE(r.error.find("did not answer within 300 ms"), std::string::npos) << r.error;
  const CommandResult ok = RunCommand({"sh", "-c", "echo out; echo err >&2"}, 5s);
  EXPECT_EQ(ok.error, "");
  EXPECT_EQ(ok.out, "out\n");
  EXPECT_EQ(ok.err, "err\n");
}

TEST_F(SlurmBackendTest, ASubmissionThatFailsSaysWhySweepShSaid) {
  Fake("sweep.sh", "echo 'sweep.sh: sbatch not found (Slurm client tools)' >&2; exit 2");
  SlurmOptions o;
  o.sweep_script = dir_ / "sweep.sh";
  try {
    SubmitSweep(o, "/bin/true", "strategies", {"--runs", "4"}, dir_ / "out", 4);
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "slurm submission failed: sweep.sh: sbatch not found (Slurm client tools)");
  }
  Fake("sweep.sh", "echo \"$@\" > \"" + (dir_ / "argv").string() +
                       "\"; echo 'array_job=41 merge_job=42 dir=/x shards=4'");
  const SlurmSubmission sub = SubmitSweep(o, "/bin/true", "strategies", {"--runs", "4"}, dir_ / "out", 4);
  EXPECT_EQ(sub.array_job, "41");
  EXPECT_EQ(sub.merge_job, "42");
  std::ifstream argv(dir_ / "argv");
  std::string line;
  std::getline(argv, line);
  EXPECT_EQ(line, "--dir " + (dir_ / "out").string() + " --shards 4 --binary /bin/true -- strategies --runs 4");
}

TEST_F(SlurmBackendTest, TheRunnerReportsShardsAndAFailedShardsErrorLine) {
  // sweep.sh "submits": shard 0 fails with an error line, shard 1 completes, Slurm cancels the
  // merge (its dependency can never be met).
  Fake("sweep.sh", R"(while [ $# -gt 0 ]; do [ "$1" = --dir ] && d=$2; shift; done
mkdir -p "$d/logs"
printf '{"progress":{"done":1,"total":3,"elapsed_s":1}}\nnotereach: error: boom\n' > "$d/logs/shard-0.err"
printf '{"progress":{"done":3,"total":3,"elapsed_s":2}}\n' > "$d/logs/shard-1.err"
echo "array_job=41 merge_job=42 dir=$d shards=2")");
  Fake("squeue", "true");
  Fake("scontrol", R"(case "$4" in
41) echo 'JobId=43 ArrayJobId=41 ArrayTaskId=0 JobState=FAILED'
    echo 'JobId=41 ArrayJobId=41 ArrayTaskId=1 JobState=COMPLETED';;
42) echo 'JobId=42 JobState=CANCELLED';;
esac)");
  ExperimentRunner::Options o;
  o.binary = "/bin/true";
  o.work_dir = dir_ / "work";
  o.backend = ExperimentRunner::Options::Backend::kSlurm;
  o.slurm.sweep_script = dir_ / "sweep.sh";
  o.slurm.shards = 4;  // 2 runs: 2 shards
  o.slurm.poll_interval = 100ms;
  std::mutex m;
  std::vector<JobUpdate> updates;
  {
    ExperimentRunner runner(o, [&](const JobUpdate& u) {
      std::lock_guard<std::mutex> lock(m);
      updates.push_back(u);
    });
    runner.Submit("j1", ParseExperimentRequest({{"name", "strategies"}, {"runs", 2}, {"samples", 5}}));
    for (int i = 0; i < 100 && runner.running() + runner.queued() > 0; ++i) std::this_thread::sleep_for(50ms);
  }
  std::lock_guard<std::mutex> lock(m);
  ASSERT_FALSE(updates.empty());
  const JobUpdate& last = updates.back();
  EXPECT_EQ(last.status, "failed");
  EXPECT_EQ(last.error, "slurm: shard 0 (job 41_0) FAILED: notereach: error: boom");
  EXPECT_EQ(last.slurm_array_job, "41");
  EXPECT_EQ(last.slurm_merge_job, "42");
  ASSERT_EQ(last.shards.size(), 2u);
  EXPECT_EQ(last.shards[0].state, "FAILED");
  EXPECT_EQ(last.shards[0].done, 1);
  EXPECT_EQ(last.shards[1].state, "COMPLETED");
  EXPECT_EQ(last.shards[1].done, 3);
  EXPECT_EQ(last.done, 4);
  EXPECT_EQ(last.total, 6);
}

}  // namespace slurm_backend_test
}  // namespace notereach::server::jobs
