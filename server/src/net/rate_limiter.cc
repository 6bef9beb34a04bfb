#include "net/rate_limiter.h"

#include <algorithm>
#include <cmath>

namespace notereach::server::net {

RateLimiter::RateLimiter(double rate_per_s, double burst, std::size_t max_keys)
    : rate_per_s_(rate_per_s), burst_(std::max(1.0, burst)), max_keys_(std::max<std::size_t>(1, max_keys)) {}

void RateLimiter::Refill(Bucket& bucket, Clock::time_point now) const {
  const double elapsed_s = std::chrono::duration<double>(now - bucket.updated).count();
  if (elapsed_s > 0) {
    bucket.tokens = std::min(burst_, bucket.tokens + elapsed_s * rate_per_s_);
    bucket.updated = now;
  }
}

int RateLimiter::Take(const std::string& key, Clock::time_point now) {
  if (!(rate_per_s_ > 0)) return 0;
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = buckets_.find(key);
  if (it == buckets_.end()) {
    if (buckets_.size() >= max_keys_) {
      for (auto i = buckets_.begin(); i != buckets_.end();) {
        Refill(i->second, now);
        i = i->second.tokens >= burst_ ? buckets_.erase(i) : std::next(i);
      }
      // Every tracked client is mid-burst: forget an arbitrary one rather than grow.
      if (buckets_.size() >= max_keys_) buckets_.erase(buckets_.begin());
    }
    it = buckets_.emplace(key, Bucket{burst_, now}).first;
  }
  Bucket& bucket = it->second;
  Refill(bucket, now);
  if (bucket.tokens >= 1.0) {
    bucket.tokens -= 1.0;
    return 0;
  }
  return std::max(1, static_cast<int>(std::ceil((1.0 - bucket.tokens) / rate_per_s_)));
}

}  // namespace notereach::server::net
