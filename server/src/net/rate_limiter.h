#pragma once

#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>
#include <unordered_map>

namespace notereach::server::net {

/// A token bucket per key (client address): `burst` tokens, refilled at `rate_per_s`.
/// Thread-safe; one short lock per call.
class RateLimiter {
 public:
  using Clock = std::chrono::steady_clock;
  /// rate_per_s ≤ 0 disables limiting. At most `max_keys` buckets are kept; full buckets are
  /// forgotten first when that is reached (a full bucket is the same as no bucket).
  RateLimiter(double rate_per_s, double burst, std::size_t max_keys = kDefaultMaxKeys);

  /// Takes one token for `key`. Returns 0 if it was allowed, else the whole seconds (≥ 1) until
  /// a token will be available, for Retry-After.
  int Take(const std::string& key, Clock::time_point now = Clock::now());

  static constexpr std::size_t kDefaultMaxKeys = 65536;

 private:
  struct Bucket {
    double tokens;
    Clock::time_point updated;
  };
  void Refill(Bucket& bucket, Clock::time_point now) const;

  double rate_per_s_;
  double burst_;
  std::size_t max_keys_;
  std::mutex mutex_;
  std::unordered_map<std::string, Bucket> buckets_;
};

}  // namespace notereach::server::net
