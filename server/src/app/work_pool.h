#pragma once
// A small bounded pool of worker threads for the lab server's domain work that is not a session's
// job (evaluations requested by readers): I/O threads submit and answer at once; a full queue is
// refused rather than waited for.

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace notereach::server::app {

/// Nice value of the threads that do domain work (session workers, this pool): the I/O threads,
/// at the process's own priority, get the CPU first whenever they have a request to answer, so
/// health and reads stay fast while simulations and evaluations use the rest.
inline constexpr int kDomainWorkNice = 10;

/// Lowers the calling thread's priority to kDomainWorkNice (Linux: nice is per thread).
inline void LowerThisThreadPriority() {
  ::setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)), kDomainWorkNice);
}

class WorkPool {
 public:
  /// `threads` workers (≥ 1) and at most `max_queued` tasks waiting.
  WorkPool(int threads, std::size_t max_queued) : max_queued_(max_queued) {
    for (int i = 0; i < (threads < 1 ? 1 : threads); ++i) threads_.emplace_back([this] { Run(); });
  }
  ~WorkPool() { Shutdown(); }
  WorkPool(const WorkPool&) = delete;
  WorkPool& operator=(const WorkPool&) = delete;

  /// Queues `task`; false (and the task is dropped) if the queue is full or the pool stopped.
  bool TrySubmit(std::function<void()> task) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopped_ || queue_.size() >= max_queued_) return false;
      queue_.push_back(std::move(task));
    }
    cv_.notify_one();
    return true;
  }

  /// Drops the queued tasks, lets the running ones finish and joins the workers.
  void Shutdown() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopped_ && threads_.empty()) return;
      stopped_ = true;
      queue_.clear();
    }
    cv_.notify_all();
    for (std::thread& t : threads_) {
      if (t.joinable()) t.join();
    }
    threads_.clear();
  }

  std::size_t queued() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return queue_.size();
  }

 private:
  void Run() {
    LowerThisThreadPriority();
    for (;;) {
      std::function<void()> task;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [this] { return stopped_ || !queue_.empty(); });
        if (stopped_) return;
        task = std::move(queue_.front());
        queue_.pop_front();
      }
      task();
    }
  }

  const std::size_t max_queued_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> queue_;
  bool stopped_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace notereach::server::app
