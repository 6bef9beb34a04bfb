#pragma once
// The draws of p(X|S=g) readers ask for (GET .../model/instrument/samples), computed off the I/O
// threads and kept per (goal, n) with the model state they were drawn from, so an I/O thread
// answers from here at once: the current draws, the last ones while new ones are being computed,
// or nothing yet (then a pool computes them). Thread-safe.

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>

namespace notereach::server::app {

/// Results computed off the I/O threads, kept per key pair with the state they were computed from.
class ResultCache {
 public:
  /// Bytes of serialized draws kept per session (5000 draws are ≈ 200 kB; the page asks for 300
  /// per goal, ≈ 12 kB). Past it the entries drawn longest ago are forgotten.
  static constexpr std::size_t kMaxBytes = std::size_t{2} << 20;

  struct Entry {
    std::shared_ptr<const std::string> body;  ///< The serialized result (for draws, a JSON object).
    std::int64_t version = -1;                ///< The model state it was drawn from.
  };

  /// The draws of (goal, n) last stored, if any.
  std::optional<Entry> Get(int goal, int n) const;
  /// Marks (goal, n) as being computed; false if it already is (requests coalesce).
  bool Begin(int goal, int n);
  /// Clears the mark of Begin().
  void End(int goal, int n);
  /// Stores draws of (goal, n) (replacing older ones), within kMaxBytes.
  void Put(int goal, int n, Entry entry);

 private:
  using Key = std::pair<int, int>;
  mutable std::mutex mutex_;
  std::map<Key, std::pair<Entry, std::uint64_t>> entries_;  // → (entry, insertion tick)
  std::map<Key, bool> computing_;
  std::size_t bytes_ = 0;
  std::uint64_t tick_ = 0;
};

/// The draws of p(X|S=g) per (goal, n).
using GoalSampleCache = ResultCache;

}  // namespace notereach::server::app
