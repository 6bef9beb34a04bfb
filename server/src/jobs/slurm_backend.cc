#include "jobs/slurm_backend.h"

#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "jobs/child_process.h"

namespace notereach::server::jobs {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

/// Captured output kept per stream of a Slurm client command.
constexpr std::size_t kMaxCommandOutput = 1u << 20;
/// How often RunCommand looks at a command whose pipes are closed but which has not exited.
constexpr auto kReapInterval = std::chrono::milliseconds(10);

std::string FindInPath(const std::string& name) {
  if (name.find('/') != std::string::npos) return name;
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "/usr/local/bin:/usr/bin:/bin");
  for (std::string d; std::getline(dirs, d, ':');) {
    const fs::path candidate = fs::path(d.empty() ? "." : d) / name;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return name;  // Spawn then fails naming it
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty()) out.push_back(line);
  }
  return out;
}

// "KEY=VALUE" out of scontrol's one-line records; "" if absent.
std::string Field(const std::string& record, const std::string& key) {
  const std::string needle = key + "=";
  std::size_t at = 0;
  while ((at = record.find(needle, at)) != std::string::npos) {
    if (at == 0 || record[at - 1] == ' ') {
      const std::size_t start = at + needle.size();
      return record.substr(start, record.find(' ', start) - start);
    }
    at += needle.size();
  }
  return "";
}

std::optional<int> ParseIndex(const std::string& s) {
  if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos)
    return std::nullopt;
  return std::stoi(s);
}

// Records "ARRAY_I" / "MERGE" → state into *states (skipping those already there).
void Record(const SlurmSubmission& sub, const std::string& id, std::string state,
            SlurmStates* states) {
  state = state.substr(0, state.find(' '));  // sacct: "CANCELLED by 0"
  if (state.empty()) return;
  if (id == sub.merge_job) {
    if (states->merge.empty()) states->merge = state;
    return;
  }
  const std::string prefix = sub.array_job + "_";
  if (id.rfind(prefix, 0) != 0) return;
  if (const auto i = ParseIndex(id.substr(prefix.size())); i && *i < sub.shards)
    states->shards.emplace(*i, state);
}

}  // namespace

fs::path ShardOutDir(const fs::path& dir, int shard) { return dir / "shards" / std::to_string(shard); }
fs::path ShardLogPath(const fs::path& dir, int shard) {
  return dir / "logs" / ("shard-" + std::to_string(shard) + ".err");
}
fs::path MergeLogPath(const fs::path& dir) { return dir / "logs" / "merge.err"; }

CommandResult RunCommand(const std::vector<std::string>& argv, std::chrono::milliseconds timeout) {
  CommandResult r;
  if (argv.empty()) throw std::invalid_argument("RunCommand: empty argv");
  std::vector<std::string> resolved = argv;
  resolved[0] = FindInPath(argv[0]);
  std::optional<ChildProcess> child;
  try {
    child.emplace(ChildProcess::Spawn(resolved, {}, /*capture_stdout=*/true));
  } catch (const std::runtime_error& e) {
    r.error = e.what();
    return r;
  }
  const Clock::time_point deadline = Clock::now() + timeout;
  bool timed_out = false;
  for (;;) {
    if (Clock::now() >= deadline) {
      child->Signal(SIGKILL);
      timed_out = true;
    }
    pollfd fds[2];
    int n = 0;
    for (int fd : {child->stdout_fd(), child->stderr_fd()})
      if (fd >= 0) fds[n++] = {fd, POLLIN, 0};
    if (n == 0) break;
    if (::poll(fds, static_cast<nfds_t>(n), 50) <= 0) continue;
    for (int k = 0; k < n; ++k) {
      if (fds[k].revents == 0) continue;
      char buf[4096];
      const ssize_t got = ::read(fds[k].fd, buf, sizeof buf);
      const bool is_out = fds[k].fd == child->stdout_fd();
      if (got > 0) {
        std::string& text = is_out ? r.out : r.err;
        if (text.size() < kMaxCommandOutput) text.append(buf, static_cast<std::size_t>(got));
      } else if (got == 0 || (errno != EINTR && errno != EAGAIN)) {
        if (is_out) child->CloseStdout(); else child->CloseStderr();
      }
    }
  }
  std::optional<int> status;
  while (!(status = child->TryWait())) {
    if (Clock::now() >= deadline) {
      child->Signal(SIGKILL);
      timed_out = true;
    }
    std::this_thread::sleep_for(kReapInterval);
  }
  r.status = *status;
  if (timed_out) {
    r.status = -1;
    r.error = argv[0] + " did not answer within " + std::to_string(timeout.count()) + " ms";
  } else if (!WIFEXITED(r.status) || WEXITSTATUS(r.status) != 0) {
    const std::vector<std::string> err = Lines(r.err);
    r.error = argv[0] + ": " + DescribeWaitStatus(r.status) + (err.empty() ? "" : ": " + err.back());
  }
  return r;
}

SlurmSubmission SubmitSweep(const SlurmOptions& options, const fs::path& binary,
                            const std::string& name, const std::vector<std::string>& args,
                            const fs::path& dir, int shards) {
  std::vector<std::string> argv = {"bash", fs::absolute(options.sweep_script).string(),
                                   "--dir", dir.string(), "--shards", std::to_string(shards),
                                   "--binary", binary.string()};
  if (!options.partition.empty()) argv.insert(argv.end(), {"--partition", options.partition});
  if (!options.time_limit.empty()) argv.insert(argv.end(), {"--time", options.time_limit});
  if (options.cpus_per_task > 0)
    argv.insert(argv.end(), {"--cpus-per-task", std::to_string(options.cpus_per_task)});
  argv.insert(argv.end(), {"--", name});
  argv.insert(argv.end(), args.begin(), args.end());
  const CommandResult r = RunCommand(argv, options.command_timeout);
  if (!r.error.empty()) {
    // sweep.sh's own "sweep.sh: ..." line says what was wrong.
    const std::vector<std::string> err = Lines(r.err);
    throw std::runtime_error("slurm submission failed: " + (err.empty() ? r.error : err.back()));
  }
  // "array_job=ID merge_job=ID dir=DIR shards=N"
  SlurmSubmission sub;
  for (const std::string& line : Lines(r.out)) {
    if (line.rfind("array_job=", 0) != 0) continue;
    std::stringstream words(line);
    for (std::string w; words >> w;) {
      if (w.rfind("array_job=", 0) == 0) sub.array_job = w.substr(10);
      if (w.rfind("merge_job=", 0) == 0) sub.merge_job = w.substr(10);
    }
  }
  if (sub.array_job.empty() || sub.merge_job.empty())
    throw std::runtime_error("slurm submission failed: sweep.sh printed no job ids (" + r.out + ")");
  sub.shards = shards;
  return sub;
}

bool IsFinalState(const std::string& s) {
  for (const char* f : {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "PREEMPTED",
                        "OUT_OF_MEMORY", "BOOT_FAIL", "DEADLINE", "REVOKED", "SPECIAL_EXIT",
                        "UNKNOWN"})
    if (s == f) return true;
  return false;
}

SlurmStates QuerySlurm(const SlurmOptions& options, const SlurmSubmission& sub,
                       const SlurmStates& known_final) {
  SlurmStates states = known_final;
  auto missing = [&] {
    bool any = states.merge.empty();
    for (int i = 0; i < sub.shards; ++i) any = any || !states.shards.count(i);
    return any;
  };
  const std::string ids = sub.array_job + "," + sub.merge_job;
  // Queued, running, completing: squeue, one line per array task (-r).
  const CommandResult q =
      RunCommand({"squeue", "-h", "-r", "-j", ids, "-o", "%i|%T"}, options.command_timeout);
  // "Invalid job id specified": the controller answered, it no longer knows one of them.
  auto answered = [](const CommandResult& r) {
    return r.error.empty() || r.err.find("Invalid job id") != std::string::npos;
  };
  bool controller_answered = answered(q);
  if (!q.error.empty()) states.error = q.error;
  for (const std::string& line : Lines(q.out)) {
    const std::size_t bar = line.find('|');
    if (bar != std::string::npos) Record(sub, line.substr(0, bar), line.substr(bar + 1), &states);
  }
  if (!missing()) return states;
  // Ended: scontrol keeps a job MinJobAge seconds after it ended.
  for (const std::string& job : {sub.array_job, sub.merge_job}) {
    const CommandResult c = RunCommand({"scontrol", "-o", "show", "job", job}, options.command_timeout);
    if (!answered(c)) {
      controller_answered = false;
      states.error = c.error;
    }
    for (const std::string& rec : Lines(c.out)) {
      const std::string task = Field(rec, "ArrayTaskId"), state = Field(rec, "JobState");
      if (Field(rec, "ArrayJobId") == sub.array_job && ParseIndex(task)) {
        Record(sub, sub.array_job + "_" + task, state, &states);
      } else if (Field(rec, "JobId") == sub.merge_job) {
        Record(sub, sub.merge_job, state, &states);
      }
    }
  }
  if (!missing()) return states;
  // Clusters that keep accounting remember longer.
  const CommandResult a =
      RunCommand({"sacct", "-n", "-P", "-X", "-j", ids, "-o", "JobID,State"}, options.command_timeout);
  for (const std::string& line : Lines(a.out)) {
    const std::size_t bar = line.find('|');
    if (bar != std::string::npos) Record(sub, line.substr(0, bar), line.substr(bar + 1), &states);
  }
  // Not reachable (as opposed to: reachable and the jobs are gone): the caller asks again.
  if (!controller_answered) return states;
  if (states.merge.empty()) states.merge = "UNKNOWN";
  for (int i = 0; i < sub.shards; ++i) states.shards.emplace(i, "UNKNOWN");
  return states;
}

std::string CancelSlurm(const SlurmOptions& options, const SlurmSubmission& sub) {
  return RunCommand({"scancel", sub.array_job, sub.merge_job}, options.command_timeout).error;
}

}  // namespace notereach::server::jobs
