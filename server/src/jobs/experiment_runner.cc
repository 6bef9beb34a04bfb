// ExperimentRunner: a queue of experiment jobs, `max_running` worker threads that each run one
// child process at a time, and one notifier thread that delivers updates in order, holding no
// runner lock.
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "jobs/child_process.h"
#include "jobs/experiment_jobs.h"
#include "jobs/progress_lines.h"
#include "jobs/slurm_backend.h"

namespace notereach::server::jobs {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

/// How long a child has between SIGTERM and SIGKILL.
constexpr auto kKillGrace = std::chrono::seconds(2);
/// How often a worker looks at its child (stop requests, exit) while no stderr arrives.
constexpr int kPollIntervalMs = 50;
/// A Slurm job whose controller does not answer for this long is cancelled (if it can be) and
/// failed.
constexpr auto kSlurmUnreachableLimit = std::chrono::minutes(5);
/// At most one progress update per job per this interval (the last one is never dropped).
constexpr auto kProgressInterval = std::chrono::milliseconds(250);
constexpr std::size_t kMaxIdChars = 64;

bool ValidId(const std::string& id) {
  if (id.empty() || id.size() > kMaxIdChars) return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-';
  });
}

// Reads a whole file of at most kMaxArtifactBytes into *text; returns why not, or "".
std::string ReadArtifact(const fs::path& path, std::string* text) {
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) return "the experiment wrote no " + path.filename().string();
  if (size > kMaxArtifactBytes) {
    return path.filename().string() + " is " + std::to_string(size) + " bytes, over the " +
           std::to_string(kMaxArtifactBytes) + " the server keeps (it stays in " +
           path.parent_path().string() + ")";
  }
  std::ifstream in(path, std::ios::binary);
  std::ostringstream buf;
  buf << in.rdbuf();
  if (!in) return "cannot read " + path.string();
  *text = buf.str();
  return "";
}

}  // namespace

// Named, not anonymous: ExperimentRunner::Impl (external linkage) holds them.
namespace runner_internal {

enum class Stop : int { kNone, kCancel, kShutdown };

struct Job {
  std::string id;
  ExperimentSpec spec;
  std::atomic<Stop> stop{Stop::kNone};
};

}  // namespace runner_internal

using runner_internal::Job;
using runner_internal::Stop;

struct ExperimentRunner::Impl {
  Options options;
  std::function<void(const JobUpdate&)> on_update;

  mutable std::mutex mutex;  // queue, running, stopping
  std::condition_variable work_cv;
  std::deque<std::shared_ptr<Job>> queue;
  std::map<std::string, std::shared_ptr<Job>> running;
  bool stopping = false;
  std::vector<std::thread> workers;

  std::mutex updates_mutex;  // updates, updates_closed; taken after `mutex`, never before
  std::condition_variable updates_cv;
  std::deque<JobUpdate> updates;
  bool updates_closed = false;
  std::thread notifier;
  std::thread::id notifier_id;  // set once, before any other thread can look

  std::mutex shutdown_mutex;
  bool shut_down = false;

  void Post(JobUpdate update) {
    {
      std::lock_guard<std::mutex> lock(updates_mutex);
      updates.push_back(std::move(update));
    }
    updates_cv.notify_one();
  }

  void NotifierLoop() {
    for (;;) {
      std::unique_lock<std::mutex> lock(updates_mutex);
      updates_cv.wait(lock, [&] { return updates_closed || !updates.empty(); });
      if (updates.empty()) return;
      const JobUpdate update = std::move(updates.front());
      updates.pop_front();
      lock.unlock();
      try {
        on_update(update);
      } catch (const std::exception& e) {
        std::cerr << "notereach: experiment job " << update.id
                  << ": update handler threw: " << e.what() << "\n";
      }
    }
  }

  void WorkerLoop() {
    for (;;) {
      std::shared_ptr<Job> job;
      {
        std::unique_lock<std::mutex> lock(mutex);
        work_cv.wait(lock, [&] { return stopping || !queue.empty(); });
        if (stopping) return;
        job = queue.front();
        queue.pop_front();
        running[job->id] = job;
      }
      JobUpdate final_update;
      try {
        final_update = Run(*job);
      } catch (const std::exception& e) {
        final_update.id = job->id;
        final_update.status = "failed";
        final_update.error = std::string("job runner: ") + e.what();
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        running.erase(job->id);
      }
      Post(std::move(final_update));
    }
  }

  // Runs one job to its end; posts "running" and progress updates, returns the final update.
  JobUpdate Run(Job& job) {
    const Clock::time_point t0 = Clock::now();
    const fs::path out = options.work_dir / job.id;
    JobUpdate u;
    u.id = job.id;
    u.out_dir = out.string();
    auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
    auto end = [&](const std::string& status, const std::string& error) {
      u.status = status;
      u.error = error;
      u.elapsed_s = elapsed();
      u.pid = 0;
      return u;
    };
    if (job.stop != Stop::kNone)
      return end(job.stop == Stop::kCancel ? "cancelled" : "interrupted", "");

    std::error_code ec;
    fs::remove_all(out, ec);
    fs::create_directories(out, ec);
    if (ec) return end("failed", "cannot create the out dir " + out.string() + ": " + ec.message());
    if (options.backend == Options::Backend::kSlurm) return RunOnSlurm(job, out, t0);
    std::vector<std::string> argv = {options.binary.string(), "experiment", job.spec.name};
    argv.insert(argv.end(), job.spec.args.begin(), job.spec.args.end());
    argv.insert(argv.end(), {"--out", out.string()});
    std::optional<ChildProcess> child;
    try {
      child.emplace(ChildProcess::Spawn(argv, {{"NOTEREACH_PROGRESS", "json"}}));
    } catch (const std::runtime_error& e) {
      return end("failed", e.what());
    }
    u.status = "running";
    u.pid = child->pid();
    Post(u);

    ProgressLines lines;
    std::optional<Clock::time_point> term_sent;
    bool kill_sent = false;
    Clock::time_point last_progress = Clock::now() - kProgressInterval;
    bool progress_pending = false;
    std::optional<int> status;
    while (!status) {
      if (job.stop != Stop::kNone) {
        if (!term_sent) {
          child->Signal(SIGTERM);
          term_sent = Clock::now();
        } else if (!kill_sent && Clock::now() - *term_sent >= kKillGrace) {
          child->Signal(SIGKILL);
          kill_sent = true;
        }
      }
      if (child->stderr_fd() >= 0) {
        pollfd p{child->stderr_fd(), POLLIN, 0};
        const int r = ::poll(&p, 1, kPollIntervalMs);
        if (r > 0) {
          char buf[4096];
          const ssize_t n = ::read(child->stderr_fd(), buf, sizeof buf);
          if (n > 0) {
            lines.Feed(buf, static_cast<std::size_t>(n));
          } else if (n == 0 || (errno != EINTR && errno != EAGAIN)) {
            lines.EndLine();
            child->CloseStderr();
          }
        }
      } else {
        status = child->TryWait();
        if (!status) std::this_thread::sleep_for(std::chrono::milliseconds(kPollIntervalMs));
      }
      progress_pending = lines.TakeFresh() || progress_pending;
      const bool complete = lines.total() > 0 && lines.done() >= lines.total();
      if (progress_pending && (complete || Clock::now() - last_progress >= kProgressInterval)) {
        u.done = lines.done();
        u.total = lines.total();
        u.eta_s = lines.eta_s();
        u.elapsed_s = elapsed();
        Post(u);
        last_progress = Clock::now();
        progress_pending = false;
      }
    }
    u.done = lines.done();
    u.total = lines.total();
    u.eta_s = -1;
    const Stop stop = job.stop;
    if (stop == Stop::kCancel) return end("cancelled", "");
    if (stop == Stop::kShutdown) return end("interrupted", "");
    if (!WIFEXITED(*status) || WEXITSTATUS(*status) != 0) {
      if (!lines.error_line().empty()) return end("failed", lines.error_line());
      std::string error = DescribeWaitStatus(*status);
      if (!lines.last_line().empty()) error += ": " + lines.last_line();
      return end("failed", error);
    }
    return Finish(job, out, u, elapsed());
  }

  // The final update of a job whose experiment succeeded: its files read back, or "failed".
  static JobUpdate Finish(const Job& job, const fs::path& out, JobUpdate done, double elapsed_s) {
    done.eta_s = -1;
    done.elapsed_s = elapsed_s;
    done.pid = 0;
    for (const auto& [file, text] : {std::pair{std::string("summary.json"), &done.summary_json},
                                     std::pair{ResultsFileName(job.spec.name), &done.results_csv},
                                     std::pair{std::string("report.html"), &done.report_html}}) {
      const std::string why = ReadArtifact(out / file, text);
      if (!why.empty()) {
        done.status = "failed";
        done.error = why;
        return done;
      }
    }
    if (done.total > 0) done.done = done.total;
    done.eta_s = 0;
    done.status = "done";
    return done;
  }

  // Runs one job on Slurm (scripts/slurm/sweep.sh into `out`) and follows it to its end: the
  // shards' and merge job's states from squeue/scontrol, each shard's progress from its stderr
  // file, scancel on a stop request.
  JobUpdate RunOnSlurm(Job& job, const fs::path& out, Clock::time_point t0) {
    const SlurmOptions& so = options.slurm;
    auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
    JobUpdate u;
    u.id = job.id;
    u.out_dir = out.string();
    auto end = [&](const std::string& status, const std::string& error) {
      u.status = status;
      u.error = error;
      u.elapsed_s = elapsed();
      u.eta_s = -1;
      return u;
    };
    int shards = std::max(1, so.shards);
    if (const auto it = job.spec.options.find("runs");
        it != job.spec.options.end() && it->is_number_integer()) {
      shards = std::clamp(it->get<int>(), 1, shards);
    }
    SlurmSubmission sub;
    try {
      sub = SubmitSweep(so, options.binary, job.spec.name, job.spec.args, out, shards);
    } catch (const std::runtime_error& e) {
      return end("failed", e.what());
    }
    u.slurm_array_job = sub.array_job;
    u.slurm_merge_job = sub.merge_job;
    for (int i = 0; i < shards; ++i) u.shards.push_back({i, "PENDING", 0, 0});
    u.status = "running";
    Post(u);

    std::vector<ProgressLines> progress(static_cast<std::size_t>(shards));
    std::vector<std::uintmax_t> offsets(static_cast<std::size_t>(shards), 0);
    SlurmStates final_states;  // only states a job does not leave
    bool cancel_sent = false;
    std::string cancel_error;
    Clock::time_point last_post = Clock::now();
    Clock::time_point unreachable_since{};  // when the controller stopped answering
    bool unreachable = false;
    for (;;) {
      const Stop stop = job.stop;
      if (stop != Stop::kNone && !cancel_sent) {
        cancel_error = CancelSlurm(so, sub);
        cancel_sent = true;
        if (stop == Stop::kShutdown) return end("interrupted", cancel_error);
      }
      // Progress: what each shard appended to its stderr file since the last look.
      bool changed = false;
      for (int i = 0; i < shards; ++i) {
        std::ifstream in(ShardLogPath(out, i), std::ios::binary);
        if (!in) continue;
        in.seekg(static_cast<std::streamoff>(offsets[i]));
        char buf[4096];
        while (in.read(buf, sizeof buf) || in.gcount() > 0) {
          progress[i].Feed(buf, static_cast<std::size_t>(in.gcount()));
          offsets[i] += static_cast<std::uintmax_t>(in.gcount());
        }
        changed = progress[i].TakeFresh() || changed;
      }
      SlurmStates now = QuerySlurm(so, sub, final_states);
      if (!now.error.empty() && now.merge.empty()) {
        if (!unreachable) unreachable_since = Clock::now();
        unreachable = true;
        if (Clock::now() - unreachable_since > kSlurmUnreachableLimit) {
          (void)CancelSlurm(so, sub);
          return end("failed", "lost the Slurm controller: " + now.error);
        }
      } else {
        unreachable = false;
      }
      int done = 0, total = 0;
      bool all_totals = true, shards_ended = true;
      for (JobUpdate::Shard& sh : u.shards) {
        const auto st = now.shards.find(sh.index);
        if (st != now.shards.end() && st->second != sh.state) {
          sh.state = st->second;
          changed = true;
        }
        if (IsFinalState(sh.state)) final_states.shards.emplace(sh.index, sh.state);
        else shards_ended = false;
        sh.done = progress[sh.index].done();
        sh.total = progress[sh.index].total();
        done += sh.done;
        total += sh.total;
        all_totals = all_totals && sh.total > 0;
      }
      if (IsFinalState(now.merge)) final_states.merge = now.merge;
      u.done = std::max(u.done, done);
      u.total = all_totals ? total : 0;
      u.elapsed_s = elapsed();
      if (u.total > 0 && u.done > 0) {
        u.eta_s = u.elapsed_s * (u.total - u.done) / u.done;
      }
      if (!final_states.merge.empty() && shards_ended) break;
      if (changed && Clock::now() - last_post >= kProgressInterval) {
        Post(u);
        last_post = Clock::now();
      }
      // Sleep a poll interval, looking at stop requests in between.
      const Clock::time_point wake = Clock::now() + so.poll_interval;
      while (Clock::now() < wake && (job.stop == Stop::kNone || cancel_sent))
        std::this_thread::sleep_for(std::chrono::milliseconds(kPollIntervalMs));
    }
    if (job.stop == Stop::kCancel) return end("cancelled", cancel_error);
    if (job.stop == Stop::kShutdown) return end("interrupted", cancel_error);
    if (final_states.merge == "COMPLETED" ||
        (final_states.merge == "UNKNOWN" && fs::exists(out / "summary.json"))) {
      return Finish(job, out, u, elapsed());
    }
    // Why: the merge's own error line (the shards disagree, say), else a shard's, else the states.
    ProgressLines merge_lines;
    if (std::ifstream in(MergeLogPath(out), std::ios::binary); in) {
      std::ostringstream text;
      text << in.rdbuf();
      const std::string t = text.str();
      merge_lines.Feed(t.data(), t.size());
      merge_lines.EndLine();
    }
    if (!merge_lines.error_line().empty()) return end("failed", merge_lines.error_line());
    for (int i = 0; i < shards; ++i) {
      progress[i].EndLine();
      if (final_states.shards[i] != "COMPLETED") {
        const std::string& line = !progress[i].error_line().empty() ? progress[i].error_line()
                                                                     : progress[i].last_line();
        return end("failed", "slurm: shard " + std::to_string(i) + " (job " + sub.array_job + "_" +
                                 std::to_string(i) + ") " + final_states.shards[i] +
                                 (line.empty() ? "" : ": " + line));
      }
    }
    return end("failed", "slurm: the merge job " + sub.merge_job + " ended " + final_states.merge +
                             (merge_lines.last_line().empty() ? "" : ": " + merge_lines.last_line()));
  }
};

ExperimentRunner::ExperimentRunner(Options options, std::function<void(const JobUpdate&)> on_update)
    : impl_(std::make_unique<Impl>()) {
  if (options.max_running < 1)
    throw std::invalid_argument("ExperimentRunner: max_running must be >= 1");
  if (options.max_queued < 0)
    throw std::invalid_argument("ExperimentRunner: max_queued must be >= 0");
  if (!on_update) on_update = [](const JobUpdate&) {};
  impl_->options = std::move(options);
  impl_->on_update = std::move(on_update);
  impl_->notifier = std::thread([this] { impl_->NotifierLoop(); });
  impl_->notifier_id = impl_->notifier.get_id();
  try {
    for (int i = 0; i < impl_->options.max_running; ++i)
      impl_->workers.emplace_back([this] { impl_->WorkerLoop(); });
  } catch (...) {
    Shutdown();  // joins the threads that did start
    throw;
  }
}

ExperimentRunner::~ExperimentRunner() { Shutdown(); }

void ExperimentRunner::Submit(const std::string& id, const ExperimentSpec& spec) {
  if (!ValidId(id)) {
    throw std::invalid_argument("experiment job id must be 1 to " + std::to_string(kMaxIdChars) +
                                " characters of A-Z a-z 0-9 _ -");
  }
  (void)ResultsFileName(spec.name);  // throws for an unknown experiment
  Impl& s = *impl_;
  std::lock_guard<std::mutex> lock(s.mutex);
  if (s.stopping) throw std::logic_error("experiment runner is shut down");
  const bool known = s.running.count(id) || std::any_of(s.queue.begin(), s.queue.end(),
                                                        [&](const auto& j) { return j->id == id; });
  if (known)
    throw std::invalid_argument("experiment job '" + id + "' is already queued or running");
  // Jobs that would wait for a worker once this one is added.
  const std::size_t waiting = s.queue.size() + s.running.size() + 1;
  if (waiting > static_cast<std::size_t>(s.options.max_running + s.options.max_queued)) {
    throw std::length_error("experiment queue is full (" + std::to_string(s.options.max_queued) +
                            " waiting)");
  }
  auto job = std::make_shared<Job>();
  job->id = id;
  job->spec = spec;
  s.queue.push_back(job);
  JobUpdate u;
  u.id = id;
  u.status = "queued";
  s.Post(std::move(u));  // under `mutex`, so it precedes the worker's "running"
  s.work_cv.notify_one();
}

bool ExperimentRunner::Cancel(const std::string& id) {
  Impl& s = *impl_;
  std::lock_guard<std::mutex> lock(s.mutex);
  const auto it =
      std::find_if(s.queue.begin(), s.queue.end(), [&](const auto& j) { return j->id == id; });
  if (it != s.queue.end()) {
    s.queue.erase(it);
    JobUpdate u;
    u.id = id;
    u.status = "cancelled";
    s.Post(std::move(u));
    return true;
  }
  const auto r = s.running.find(id);
  if (r == s.running.end()) return false;
  Stop expected = Stop::kNone;
  r->second->stop.compare_exchange_strong(expected, Stop::kCancel);
  return true;
}

int ExperimentRunner::running() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return static_cast<int>(impl_->running.size());
}

std::vector<ExperimentRunner::OutFile> ExperimentRunner::OutFiles(const std::string& id) const {
  std::vector<OutFile> out;
  if (!ValidId(id)) return out;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(impl_->options.work_dir / id, ec)) {
    const std::string name = e.path().filename().string(), ext = e.path().extension().string();
    if (name.empty() || name[0] == '.' || !e.is_regular_file(ec)) continue;
    if (ext != ".csv" && ext != ".json" && ext != ".svg" && ext != ".html") continue;
    out.push_back({name, e.file_size(ec)});
  }
  std::sort(out.begin(), out.end(), [](const OutFile& a, const OutFile& b) { return a.name < b.name; });
  return out;
}

std::string ExperimentRunner::ReadOutFile(const std::string& id, const std::string& name) const {
  const std::vector<OutFile> files = OutFiles(id);
  const auto it = std::find_if(files.begin(), files.end(), [&](const OutFile& f) { return f.name == name; });
  if (it == files.end()) throw std::invalid_argument("the experiment has no file '" + name.substr(0, 64) + "'");
  std::string text;
  if (it->bytes > kMaxArtifactBytes) {
    throw std::length_error(name + " is " + std::to_string(it->bytes) + " bytes, over the " +
                            std::to_string(kMaxArtifactBytes) + " the server serves");
  }
  if (const std::string why = ReadArtifact(impl_->options.work_dir / id / name, &text); !why.empty()) {
    throw std::runtime_error(why);
  }
  return text;
}

int ExperimentRunner::queued() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return static_cast<int>(impl_->queue.size());
}

void ExperimentRunner::Shutdown() {
  Impl& s = *impl_;
  if (std::this_thread::get_id() == s.notifier_id) {
    throw std::logic_error("ExperimentRunner::Shutdown called from on_update");
  }
  std::lock_guard<std::mutex> once(s.shutdown_mutex);
  if (s.shut_down) return;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    s.stopping = true;
    for (const auto& job : s.queue) {
      JobUpdate u;
      u.id = job->id;
      u.status = "interrupted";
      s.Post(std::move(u));
    }
    s.queue.clear();
    for (const auto& [id, job] : s.running) {
      Stop expected = Stop::kNone;
      job->stop.compare_exchange_strong(expected, Stop::kShutdown);
    }
  }
  s.work_cv.notify_all();
  for (std::thread& t : s.workers) t.join();
  {
    std::lock_guard<std::mutex> lock(s.updates_mutex);
    s.updates_closed = true;
  }
  s.updates_cv.notify_all();
  s.notifier.join();
  s.shut_down = true;
}

}  // namespace notereach::server::jobs
