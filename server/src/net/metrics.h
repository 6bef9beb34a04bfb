#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace notereach::server::net {

/// Counters and gauges of one server; every update is a relaxed atomic operation.
class ServerMetrics {
 public:
  /// `route_labels[i]` names route i ("GET /api/v1/health").
  explicit ServerMetrics(std::vector<std::string> route_labels);

  /// One finished HTTP exchange: its status, the route that handled it (-1: none) and the time
  /// from the request fully read to the response fully written.
  void CountRequest(int status, int route_index, std::chrono::steady_clock::duration latency);
  /// Raises `peak` to `value` if larger.
  static void RaisePeak(std::atomic<std::uint64_t>& peak, std::uint64_t value);

  nlohmann::json ToJson() const;

  std::atomic<std::int64_t> connections_open{0};
  std::atomic<std::uint64_t> connections_total{0};
  std::atomic<std::uint64_t> connections_rejected{0};  // over max_connections or the per-address cap
  std::atomic<std::uint64_t> connections_rejected_per_address{0};  // of which over max_connections_per_address
  std::atomic<std::uint64_t> refused_host{0};          // 421: Host not on the allowlist
  std::atomic<std::uint64_t> refused_origin{0};        // 403: untrusted Origin on a mutation or upgrade
  std::atomic<std::uint64_t> timeouts{0};              // read / idle / write timeouts on HTTP
  std::atomic<std::uint64_t> rate_limited{0};
  std::atomic<std::int64_t> ws_open{0};
  std::atomic<std::uint64_t> ws_total{0};
  std::atomic<std::uint64_t> ws_dropped_slow{0};       // closed with 1013
  std::atomic<std::uint64_t> ws_stuck_released{0};     // released with operations Beast never completed
  std::atomic<std::uint64_t> ws_messages_in{0};
  std::atomic<std::uint64_t> ws_messages_out{0};
  std::atomic<std::int64_t> ws_queue_messages{0};      // all clients' queues together
  std::atomic<std::int64_t> ws_queue_bytes{0};
  std::atomic<std::uint64_t> ws_queue_peak_messages{0};  // longest single client queue seen
  std::atomic<std::uint64_t> ws_queue_peak_bytes{0};

 private:
  /// Latency buckets: bucket i holds latencies ≤ kFirstBoundUs · kGrowth^i (≤ 25% error).
  static constexpr int kLatencyBuckets = 64;
  static constexpr double kFirstBoundUs = 10.0;
  static constexpr double kGrowth = 1.25;
  static double BucketBoundMs(int bucket);
  double LatencyQuantileMs(double q) const;

  std::vector<std::string> route_labels_;
  std::unique_ptr<std::atomic<std::uint64_t>[]> by_route_;  // one per route, plus one for "none"
  std::array<std::atomic<std::uint64_t>, 6> by_class_{};    // 0: other, 1..5: 1xx..5xx
  std::array<std::atomic<std::uint64_t>, kLatencyBuckets + 1> latency_{};  // last: overflow
};

}  // namespace notereach::server::net
