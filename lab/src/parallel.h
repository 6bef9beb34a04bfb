#pragma once
// Independent runs on a few threads, for the experiments (private to lab/).

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "notereach/lab/experiments.h"

namespace notereach::lab {

// Runs body(i) for i in [0, n) on `jobs` threads (the caller's included); results go into slots the
// body owns, so the outcome does not depend on the thread count. The first failure is rethrown.
template <typename Body>
inline void ParallelFor(int n, int jobs, const ProgressFn& progress, const Body& body) {
  std::atomic<int> next{0}, done{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto worker = [&] {
    for (int i = next++; i < n; i = next++) {
      try {
        body(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        next = n;
      }
      const int d = ++done;
      if (progress) progress(d, n);
    }
  };
  std::vector<std::thread> threads;
  for (int j = 1; j < std::min(jobs, n); ++j) threads.emplace_back(worker);
  worker();
  for (std::thread& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace notereach::lab
