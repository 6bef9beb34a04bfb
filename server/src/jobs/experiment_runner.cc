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

namespace notereach::server::jobs {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

/// How long a child has between SIGTERM and SIGKILL.
constexpr auto kKillGrace = std::chrono::seconds(2);
/// How often a worker looks at its child (stop requests, exit) while no stderr arrives.
constexpr int kPollIntervalMs = 50;
/// At most one progress update per job per this interval (the last one is never dropped).
constexpr auto kProgressInterval = std::chrono::milliseconds(250);
/// Longer stderr lines are cut (the rest up to the newline is dropped).
constexpr std::size_t kMaxLineChars = 2000;
constexpr std::size_t kMaxIdChars = 64;
constexpr const char* kErrorPrefix = "notereach: error: ";
constexpr const char* kProgressPrefix = "{\"progress\"";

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

// The child's stderr, split into lines: progress reports, error lines and the last other line.
class StderrLines {
 public:
  void Feed(const char* data, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      const char c = data[i];
      if (c == '\n' || c == '\r') {
        EndLine();
      } else if (line_.size() < kMaxLineChars) {
        line_.push_back(c);
      }
    }
  }
  void EndLine() {
    if (line_.rfind(kProgressPrefix, 0) == 0) {
      const json j = json::parse(line_, nullptr, false);
      if (!j.is_discarded() && j.contains("progress") && j["progress"].is_object()) {
        const json& p = j["progress"];
        const int d = p.value("done", 0), t = p.value("total", 0);
        done_ = std::max(done_, d);
        total_ = t;
        elapsed_s_ = p.value("elapsed_s", 0.0);
        fresh_ = true;
      }
    } else if (!line_.empty()) {
      if (line_.rfind(kErrorPrefix, 0) == 0) error_line_ = line_;
      last_line_ = line_;
    }
    line_.clear();
  }
  /// True once per new progress report.
  bool TakeFresh() { return std::exchange(fresh_, false); }
  int done() const { return done_; }
  int total() const { return total_; }
  double eta_s() const {
    if (total_ <= 0 || done_ <= 0) return -1;
    return elapsed_s_ * (total_ - done_) / done_;
  }
  const std::string& error_line() const { return error_line_; }
  const std::string& last_line() const { return last_line_; }

 private:
  std::string line_, error_line_, last_line_;
  int done_ = 0, total_ = 0;
  double elapsed_s_ = 0;
  bool fresh_ = false;
};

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

    StderrLines lines;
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
    JobUpdate done = u;
    for (const auto& [file, text] : {std::pair{std::string("summary.json"), &done.summary_json},
                                     std::pair{ResultsFileName(job.spec.name), &done.results_csv},
                                     std::pair{std::string("report.html"), &done.report_html}}) {
      const std::string why = ReadArtifact(out / file, text);
      if (!why.empty()) return end("failed", why);
    }
    if (done.total > 0) done.done = done.total;
    done.eta_s = 0;
    done.status = "done";
    done.elapsed_s = elapsed();
    done.pid = 0;
    return done;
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
