// ExperimentRunner (jobs/experiment_runner.cc): experiments as child processes, their progress,
// cancellation, queueing and failures; and the CLI's progress lines the runner reads.
#include "jobs/experiment_jobs.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "experiment_common.h"

namespace notereach::server::jobs {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using namespace std::chrono_literals;

// --- the CLI's machine-readable progress (experiment_common.h) ---------------------------------

TEST(ProgressBar, JsonModeWritesOneParsableLinePerUpdate) {
  std::ostringstream json_err, bar_err;
  ::setenv("NOTEREACH_PROGRESS", "json", 1);
  cli::ProgressBar json_bar(json_err, "strategies");
  ::unsetenv("NOTEREACH_PROGRESS");
  cli::ProgressBar bar(bar_err, "strategies");  // the mode was read when each was made
  json_bar(1, 3);
  json_bar(3, 3);
  bar(1, 3);
  std::istringstream lines(json_err.str());
  std::vector<json> reports;
  for (std::string line; std::getline(lines, line);) reports.push_back(json::parse(line));
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_EQ(reports[0]["progress"]["done"], 1);
  EXPECT_EQ(reports[0]["progress"]["total"], 3);
  EXPECT_EQ(reports[1]["progress"]["done"], 3);
  EXPECT_GE(reports[1]["progress"]["elapsed_s"].get<double>(),
            reports[0]["progress"]["elapsed_s"].get<double>());
  EXPECT_EQ(bar_err.str().rfind("\rstrategies: 1/3 runs [", 0), 0u) << bar_err.str();
}

// --- ExperimentRunner ---------------------------------------------------------------------------

bool IsFinal(const std::string& status) {
  return status == "done" || status == "failed" || status == "cancelled" || status == "interrupted";
}

// Collects every update; waits for conditions on them.
class Recorder {
 public:
  std::function<void(const JobUpdate&)> Callback() {
    return [this](const JobUpdate& u) {
      std::lock_guard<std::mutex> lock(mutex_);
      updates_.push_back(u);
      cv_.notify_all();
    };
  }
  // The first update of `id` with `status` (any final status if status is "final").
  std::optional<JobUpdate> WaitFor(const std::string& id, const std::string& status,
                                   std::chrono::milliseconds timeout = 60s) {
    std::unique_lock<std::mutex> lock(mutex_);
    std::optional<JobUpdate> found;
    cv_.wait_for(lock, timeout, [&] {
      for (const JobUpdate& u : updates_) {
        if (u.id == id && (u.status == status || (status == "final" && IsFinal(u.status)))) {
          found = u;
          return true;
        }
      }
      return false;
    });
    return found;
  }
  std::vector<JobUpdate> Of(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<JobUpdate> out;
    for (const JobUpdate& u : updates_) {
      if (u.id == id) out.push_back(u);
    }
    return out;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<JobUpdate> updates_;
};

// A fresh directory for one test, removed at its end (declare it before the runner).
struct TempDir {
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path = fs::temp_directory_path() /
           ("notereach-jobs-" + std::string(info->name()) + "-" + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  fs::path path;
};

ExperimentRunner::Options RunnerOptions(const fs::path& dir, int max_running = 1,
                                        int max_queued = 16) {
  EXPECT_TRUE(fs::exists(NOTEREACH_BINARY))
      << NOTEREACH_BINARY << " is missing: build the notereach target";
  return {.binary = NOTEREACH_BINARY,
          .work_dir = dir / "work",
          .max_running = max_running,
          .max_queued = max_queued};
}

// A tiny real job: 2 runs × 2 strategies of 10 samples (≈1 s).
ExperimentSpec TinySpec() {
  return ParseExperimentRequest({{"name", "strategies"},
                                 {"runs", 2},
                                 {"samples", 10},
                                 {"eval_draws", 10},
                                 {"strategies", "random,prior"},
                                 {"jobs", 1}});
}

// A job that runs for minutes unless stopped.
ExperimentSpec LongSpec() {
  return ParseExperimentRequest(
      {{"name", "strategies"}, {"runs", 1000}, {"samples", 5000}, {"jobs", 1}});
}

bool ProcessGone(int pid) { return ::kill(pid, 0) == -1 && errno == ESRCH; }

// A shell script standing in for the notereach binary.
fs::path WriteScript(const fs::path& dir, const std::string& body) {
  const fs::path path = dir / "fake-notereach";
  std::ofstream(path) << "#!/bin/sh\n" << body;
  fs::permissions(path, fs::perms::owner_all);
  return path;
}

TEST(ExperimentRunner, RunsATinyJobToDone) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  Recorder rec;
  ExperimentRunner runner(RunnerOptions(dir), rec.Callback());
  runner.Submit("tiny", TinySpec());
  const auto done = rec.WaitFor("tiny", "final");
  ASSERT_TRUE(done);
  EXPECT_EQ(done->status, "done") << done->error;
  const std::vector<JobUpdate> all = rec.Of("tiny");
  ASSERT_GE(all.size(), 3u);
  EXPECT_EQ(all.front().status, "queued");
  EXPECT_EQ(all[1].status, "running");
  EXPECT_GT(all[1].pid, 0);
  int last_done = 0, progress_updates = 0;
  for (std::size_t i = 1; i + 1 < all.size(); ++i) {
    EXPECT_EQ(all[i].status, "running");
    EXPECT_GE(all[i].done, last_done);
    last_done = all[i].done;
    if (all[i].total > 0) {
      ++progress_updates;
      EXPECT_EQ(all[i].total, 4);
      EXPECT_GE(all[i].eta_s, 0);
    }
  }
  EXPECT_GE(progress_updates, 1);
  EXPECT_EQ(done->done, 4);
  EXPECT_EQ(done->total, 4);
  EXPECT_EQ(done->eta_s, 0);
  EXPECT_GT(done->elapsed_s, 0);
  EXPECT_EQ(done->pid, 0);
  const json summary = json::parse(done->summary_json);
  EXPECT_EQ(summary["experiment"], "strategies");
  EXPECT_EQ(summary["config"]["runs"], 2);
  EXPECT_EQ(done->results_csv.rfind("strategy,run,seed,samples_to_target,reached_target,mean_candidates_scored,mean_think_s\n", 0), 0u);
  EXPECT_EQ(std::count(done->results_csv.begin(), done->results_csv.end(), '\n'),
            5);  // header + 2 × 2 runs
  EXPECT_NE(done->report_html.find("<html"), std::string::npos);
  EXPECT_EQ(done->out_dir, (dir / "work" / "tiny").string());
  EXPECT_TRUE(fs::exists(dir / "work" / "tiny" / "curves.csv"));
  // Every file it wrote can be listed and read by name, nothing else (GET …/files); timing.json has its wall time.
  std::vector<std::string> names;
  for (const auto& f : runner.OutFiles("tiny")) {
    names.push_back(f.name);
    EXPECT_EQ(f.bytes, fs::file_size(dir / "work" / "tiny" / f.name)) << f.name;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"curves.csv", "report.html", "runs.csv", "summary.json", "timing.json"}));
  EXPECT_EQ(runner.ReadOutFile("tiny", "runs.csv"), done->results_csv);
  EXPECT_NE(runner.ReadOutFile("tiny", "curves.csv").find("strategy,run,sample,real_precision\n"), std::string::npos);
  for (const char* bad : {"../tiny/runs.csv", "nope.csv", "", ".", "runs.csv/", "/etc/passwd"}) {
    EXPECT_THROW(runner.ReadOutFile("tiny", bad), std::invalid_argument) << bad;
  }
  EXPECT_TRUE(runner.OutFiles("../work").empty());
  EXPECT_TRUE(runner.OutFiles("never-ran").empty());
  EXPECT_TRUE(ProcessGone(all[1].pid));
  EXPECT_EQ(runner.running(), 0);
  EXPECT_EQ(runner.queued(), 0);
  EXPECT_FALSE(runner.Cancel("tiny"));  // finished
}

// Every experiment's arguments as ParseExperimentRequest writes them are accepted by the CLI, and
// its results file exists: catches drift between the two.
TEST(ExperimentRunner, EveryExperimentRunsFromItsRequest) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  Recorder rec;
  ExperimentRunner runner(RunnerOptions(dir, 1, 8), rec.Callback());
  const json small = {{"runs", 1}, {"eval_draws", 10}, {"jobs", 1}};
  std::map<std::string, json> bodies = {
      {"strategies", {{"samples", 5}, {"strategies", {"random"}}}},
      {"snapshots", {{"stages", {3}}, {"draws", 5}}},
      {"progress", {{"samples", 5}}},
      {"body", {{"samples", 10}, {"body_reaches", 5}, {"test_reaches", 2}}},
      {"imitation", {{"samples", 10}, {"body_reaches", 5}, {"attempts", 2}, {"self_draws", 2}}},
      {"calibration", {{"samples", 10}, {"body_reaches", 5}, {"attempts", 2}}},
  };
  for (auto& [name, body] : bodies) {
    body.update(small);
    body["name"] = name;
    runner.Submit(name, ParseExperimentRequest(body));
  }
  for (const auto& [name, body] : bodies) {
    const auto u = rec.WaitFor(name, "final", 120s);
    ASSERT_TRUE(u) << name;
    EXPECT_EQ(u->status, "done") << name << ": " << u->error;
    EXPECT_EQ(json::parse(u->summary_json.empty() ? "{}" : u->summary_json).value("experiment", ""),
              name);
    EXPECT_FALSE(u->results_csv.empty()) << name;
    EXPECT_EQ(u->done, 1) << name;
  }
}

TEST(ExperimentRunner, CancelKillsARunningChild) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  Recorder rec;
  ExperimentRunner runner(RunnerOptions(dir), rec.Callback());
  runner.Submit("long", LongSpec());
  const auto running = rec.WaitFor("long", "running");
  ASSERT_TRUE(running);
  ASSERT_GT(running->pid, 0);
  EXPECT_EQ(::kill(running->pid, 0), 0);
  EXPECT_EQ(runner.running(), 1);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(runner.Cancel("long"));
  const auto final_update = rec.WaitFor("long", "final", 3s);
  ASSERT_TRUE(final_update) << "no final update within 3 s of Cancel";
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s);
  EXPECT_EQ(final_update->status, "cancelled");
  EXPECT_TRUE(ProcessGone(running->pid));
  EXPECT_FALSE(runner.Cancel("long"));
  EXPECT_FALSE(runner.Cancel("never-submitted"));
  EXPECT_EQ(runner.running(), 0);
}

TEST(ExperimentRunner, ACancelledChildIgnoringSigtermIsKilledAfterTheGrace) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  ExperimentRunner::Options o = RunnerOptions(dir);
  o.binary = WriteScript(dir,
                         "trap '' TERM\n"
                         "echo '{\"progress\":{\"done\":0,\"total\":1,\"elapsed_s\":0}}' >&2\n"
                         "while :; do sleep 0.05; done\n");
  Recorder rec;
  ExperimentRunner runner(o, rec.Callback());
  runner.Submit("ignores-sigterm", TinySpec());
  std::optional<JobUpdate> started;
  for (int i = 0; i < 100 && !started; ++i) {  // the trap is set once the progress line came
    for (const JobUpdate& u : rec.Of("ignores-sigterm")) {
      if (u.total == 1) started = u;
    }
    std::this_thread::sleep_for(50ms);
  }
  ASSERT_TRUE(started);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(runner.Cancel("ignores-sigterm"));
  const auto u = rec.WaitFor("ignores-sigterm", "final", 3500ms);
  ASSERT_TRUE(u);
  const auto took = std::chrono::steady_clock::now() - t0;
  EXPECT_GE(took, 1900ms);  // SIGTERM was ignored: SIGKILL after the 2 s grace
  EXPECT_LT(took, 3s);
  EXPECT_EQ(u->status, "cancelled");
  EXPECT_TRUE(ProcessGone(started->pid));
}

// Dead: no such process, or a zombie waiting for a reaper that is not its server any more.
bool Dead(int pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string text;
  if (!std::getline(stat, text)) return true;
  const auto paren = text.rfind(')');
  return paren != std::string::npos && paren + 2 < text.size() && text[paren + 2] == 'Z';
}

TEST(ExperimentRunner, ChildDiesWithTheServer) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  int pids[2];
  ASSERT_EQ(::pipe(pids), 0);
  const pid_t server = ::fork();
  ASSERT_GE(server, 0);
  if (server == 0) {  // a stand-in server: runs a long job, reports the child's pid, then waits
    ::close(pids[0]);
    ExperimentRunner runner(RunnerOptions(dir), [&](const JobUpdate& u) {
      if (u.status == "running" && u.pid > 0 && u.total == 0) {
        const int pid = u.pid;
        (void)!::write(pids[1], &pid, sizeof pid);
      }
    });
    runner.Submit("orphan", LongSpec());
    ::pause();
    ::_exit(0);
  }
  ::close(pids[1]);
  int child = 0;
  ASSERT_EQ(::read(pids[0], &child, sizeof child), static_cast<ssize_t>(sizeof child));
  ::close(pids[0]);
  ASSERT_GT(child, 0);
  EXPECT_FALSE(Dead(child));
  ::kill(server, SIGKILL);  // no Shutdown, no destructor
  int status = 0;
  ASSERT_EQ(::waitpid(server, &status, 0), server);
  bool dead = false;
  for (int i = 0; i < 100 && !dead; ++i) {
    dead = Dead(child);
    if (!dead) std::this_thread::sleep_for(20ms);
  }
  EXPECT_TRUE(dead) << "experiment child " << child << " outlived its server";
  if (!dead) ::kill(child, SIGKILL);
}

TEST(ExperimentRunner, CancelsAQueuedJobBeforeItStarts) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  Recorder rec;
  ExperimentRunner runner(RunnerOptions(dir, 1, 4), rec.Callback());
  runner.Submit("first", LongSpec());
  runner.Submit("second", TinySpec());
  ASSERT_TRUE(rec.WaitFor("first", "running"));
  EXPECT_EQ(runner.queued(), 1);
  EXPECT_TRUE(runner.Cancel("second"));
  const auto second = rec.WaitFor("second", "final");
  ASSERT_TRUE(second);
  EXPECT_EQ(second->status, "cancelled");
  const std::vector<JobUpdate> seconds = rec.Of("second");
  ASSERT_EQ(seconds.size(), 2u);  // queued, cancelled: it never ran
  EXPECT_EQ(seconds[0].status, "queued");
  EXPECT_FALSE(fs::exists(dir / "work" / "second"));
  EXPECT_EQ(runner.queued(), 0);
  EXPECT_TRUE(runner.Cancel("first"));
  const auto first = rec.WaitFor("first", "final", 3s);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->status, "cancelled");
}

TEST(ExperimentRunner, FullQueueThrowsAndShutdownInterruptsEveryJob) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  Recorder rec;
  auto runner = std::make_unique<ExperimentRunner>(RunnerOptions(dir, 1, 2), rec.Callback());
  runner->Submit("a", LongSpec());
  runner->Submit("b", LongSpec());
  runner->Submit("c", TinySpec());
  EXPECT_THROW(runner->Submit("d", TinySpec()), std::length_error);
  EXPECT_THROW(runner->Submit("b", TinySpec()), std::invalid_argument);  // already queued
  EXPECT_THROW(runner->Submit("../x", TinySpec()), std::invalid_argument);
  EXPECT_THROW(runner->Submit("", TinySpec()), std::invalid_argument);
  const auto a = rec.WaitFor("a", "running");
  ASSERT_TRUE(a);
  EXPECT_EQ(runner->running(), 1);
  EXPECT_EQ(runner->queued(), 2);
  const auto t0 = std::chrono::steady_clock::now();
  runner->Shutdown();  // returns once every update is delivered
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s);
  for (const char* id : {"a", "b", "c"}) {
    const std::vector<JobUpdate> u = rec.Of(id);
    ASSERT_FALSE(u.empty()) << id;
    EXPECT_EQ(u.back().status, "interrupted") << id;
    EXPECT_EQ(
        std::count_if(u.begin(), u.end(), [](const JobUpdate& x) { return IsFinal(x.status); }), 1)
        << id;
  }
  EXPECT_TRUE(rec.Of("d").empty());
  EXPECT_TRUE(ProcessGone(a->pid));
  EXPECT_EQ(runner->running(), 0);
  EXPECT_EQ(runner->queued(), 0);
  runner->Shutdown();  // idempotent
  EXPECT_THROW(runner->Submit("e", TinySpec()), std::logic_error);
  EXPECT_FALSE(runner->Cancel("a"));
  const std::size_t delivered = rec.Of("a").size() + rec.Of("b").size() + rec.Of("c").size();
  runner.reset();  // the destructor's Shutdown reports nothing more
  EXPECT_EQ(rec.Of("a").size() + rec.Of("b").size() + rec.Of("c").size(), delivered);
}

TEST(ExperimentRunner, ReportsTheChildsErrorLine) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  Recorder rec;
  ExperimentRunner runner(RunnerOptions(dir), rec.Callback());
  // A spec the request parser would refuse (no key plays C:0.001), given straight to the runner:
  // the child starts, refuses it and says why on stderr.
  ExperimentSpec spec = ParseExperimentRequest({{"name", "progress"}, {"runs", 1}, {"samples", 2}, {"eval_draws", 10}});
  for (std::size_t i = 0; i + 1 < spec.args.size(); ++i) {
    if (spec.args[i] == "--goals") spec.args[i + 1] = "C:0.001";
  }
  runner.Submit("unheard", spec);
  const auto u = rec.WaitFor("unheard", "final");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->status, "failed");
  EXPECT_EQ(u->error, "notereach: error: no key of layout 'unimodal' plays C:0.001");
  EXPECT_TRUE(u->summary_json.empty());
}

TEST(ExperimentRunner, ABinaryThatCannotRunFails) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  Recorder rec;
  ExperimentRunner::Options o = RunnerOptions(dir);
  o.binary = dir / "no-such-notereach";
  ExperimentRunner runner(o, rec.Callback());
  runner.Submit("nobinary", TinySpec());
  const auto u = rec.WaitFor("nobinary", "final");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->status, "failed");
  EXPECT_NE(u->error.find("cannot run " + o.binary.string()), std::string::npos) << u->error;
  EXPECT_NE(u->error.find("No such file"), std::string::npos) << u->error;
  EXPECT_EQ(runner.running(), 0);
}

TEST(ExperimentRunner, ChildGetsTheCommandLineTheEnvironmentAndNoServerDescriptors) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  // A descriptor the server opened without O_CLOEXEC must not reach the child.
  int leaky[2];
  ASSERT_EQ(::pipe(leaky), 0);
  const std::string fd = std::to_string(leaky[0]);
  ExperimentRunner::Options o = RunnerOptions(dir);
  o.binary =
      WriteScript(dir, "if [ -e /proc/$$/fd/" + fd +
                           " ]; then leak=leaked; else leak=closed; fi\n"
                           "echo \"notereach: error: $leak $NOTEREACH_PROGRESS $*\" >&2\nexit 2\n");
  Recorder rec;
  ExperimentRunner runner(o, rec.Callback());
  const ExperimentSpec spec = TinySpec();
  runner.Submit("fake", spec);
  const auto u = rec.WaitFor("fake", "final");
  ::close(leaky[0]);
  ::close(leaky[1]);
  ASSERT_TRUE(u);
  EXPECT_EQ(u->status, "failed");
  std::string args;
  for (const std::string& a : spec.args) args += " " + a;
  EXPECT_EQ(u->error, "notereach: error: closed json experiment strategies" + args + " --out " +
                          (dir / "work" / "fake").string());
}

TEST(ExperimentRunner, ProgressNeverGoesBackAndMissingFilesFail) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  ExperimentRunner::Options o = RunnerOptions(dir);
  // Out-of-order reports (runs finish on several threads), noise, then exit 0 without writing
  // files.
  o.binary =
      WriteScript(dir,
                  "echo '{\"progress\":{\"done\":2,\"total\":3,\"elapsed_s\":1.0}}' >&2\n"
                  "echo '{\"progress\":{\"done\":1,\"total\":3,\"elapsed_s\":1.1}}' >&2\n"
                  "echo 'some other line' >&2\nsleep 0.3\n"
                  "echo '{\"progress\":{\"done\":3,\"total\":3,\"elapsed_s\":1.5}}' >&2\nexit 0\n");
  Recorder rec;
  ExperimentRunner runner(o, rec.Callback());
  runner.Submit("noisy", TinySpec());
  const auto u = rec.WaitFor("noisy", "final");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->status, "failed");
  EXPECT_EQ(u->error, "the experiment wrote no summary.json");
  int last = 0;
  bool saw_two = false;
  for (const JobUpdate& x : rec.Of("noisy")) {
    EXPECT_GE(x.done, last);
    last = x.done;
    saw_two = saw_two || (x.status == "running" && x.done == 2);
    // 1.0 s × (3 − 2) / 2, or with the later report's 1.1 s if both lines came in one read.
    if (x.status == "running" && x.done == 2) {
      EXPECT_GE(x.eta_s, 0.5 - 1e-9);
      EXPECT_LE(x.eta_s, 0.55 + 1e-9);
    }
  }
  EXPECT_TRUE(saw_two);
  EXPECT_EQ(u->done, 3);
  EXPECT_EQ(u->total, 3);
}

TEST(ExperimentRunner, ExitStatusAndLastLineWhenNoErrorLine) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  ExperimentRunner::Options o = RunnerOptions(dir);
  o.binary = WriteScript(dir, "echo 'out of cheese' >&2\nkill -9 $$\n");
  Recorder rec;
  ExperimentRunner runner(o, rec.Callback());
  runner.Submit("killed", TinySpec());
  const auto u = rec.WaitFor("killed", "final");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->status, "failed");
  EXPECT_EQ(u->error.rfind("killed by signal 9", 0), 0u) << u->error;
  EXPECT_NE(u->error.find(": out of cheese"), std::string::npos) << u->error;
}

TEST(ExperimentRunner, RejectsBadOptions) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  EXPECT_THROW(ExperimentRunner(RunnerOptions(dir, 0), {}), std::invalid_argument);
  EXPECT_THROW(ExperimentRunner(RunnerOptions(dir, 1, -1), {}), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::server::jobs