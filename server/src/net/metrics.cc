#include "net/metrics.h"

#include <cmath>

namespace notereach::server::net {

ServerMetrics::ServerMetrics(std::vector<std::string> route_labels)
    : route_labels_(std::move(route_labels)),
      by_route_(new std::atomic<std::uint64_t>[route_labels_.size() + 1]) {
  for (std::size_t i = 0; i <= route_labels_.size(); ++i) by_route_[i].store(0);
}

void ServerMetrics::CountRequest(int status, int route_index, std::chrono::steady_clock::duration latency) {
  const int cls = status >= 100 && status < 600 ? status / 100 : 0;
  by_class_[static_cast<std::size_t>(cls)].fetch_add(1, std::memory_order_relaxed);
  const std::size_t route = route_index >= 0 && static_cast<std::size_t>(route_index) < route_labels_.size()
                                ? static_cast<std::size_t>(route_index)
                                : route_labels_.size();
  by_route_[route].fetch_add(1, std::memory_order_relaxed);
  const double us = std::chrono::duration<double, std::micro>(latency).count();
  int bucket = 0;
  if (us > kFirstBoundUs) {
    bucket = static_cast<int>(std::ceil(std::log(us / kFirstBoundUs) / std::log(kGrowth) - 1e-9));
    if (bucket > kLatencyBuckets) bucket = kLatencyBuckets;
  }
  latency_[static_cast<std::size_t>(bucket)].fetch_add(1, std::memory_order_relaxed);
}

void ServerMetrics::RaisePeak(std::atomic<std::uint64_t>& peak, std::uint64_t value) {
  std::uint64_t seen = peak.load(std::memory_order_relaxed);
  while (value > seen && !peak.compare_exchange_weak(seen, value, std::memory_order_relaxed)) {
  }
}

double ServerMetrics::BucketBoundMs(int bucket) { return kFirstBoundUs * std::pow(kGrowth, bucket) / 1000.0; }

double ServerMetrics::LatencyQuantileMs(double q) const {
  std::array<std::uint64_t, kLatencyBuckets + 1> counts{};
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    counts[i] = latency_[i].load(std::memory_order_relaxed);
    total += counts[i];
  }
  if (total == 0) return 0.0;
  const auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total)));
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    cumulative += counts[i];
    if (cumulative >= rank && counts[i] > 0) return BucketBoundMs(static_cast<int>(i));
  }
  return BucketBoundMs(kLatencyBuckets);
}

nlohmann::json ServerMetrics::ToJson() const {
  const auto get = [](const auto& a) { return a.load(std::memory_order_relaxed); };
  nlohmann::json by_class = nlohmann::json::object();
  std::uint64_t total = 0;
  static constexpr const char* kClassNames[] = {"other", "1xx", "2xx", "3xx", "4xx", "5xx"};
  for (std::size_t i = 0; i < by_class_.size(); ++i) {
    by_class[kClassNames[i]] = get(by_class_[i]);
    total += get(by_class_[i]);
  }
  nlohmann::json routes = nlohmann::json::object();
  for (std::size_t i = 0; i < route_labels_.size(); ++i) routes[route_labels_[i]] = get(by_route_[i]);
  routes["(static, websocket or unmatched)"] = get(by_route_[route_labels_.size()]);
  std::uint64_t latency_count = 0;
  for (const auto& bucket : latency_) latency_count += get(bucket);
  return {
      {"requests", {{"total", total}, {"by_class", by_class}, {"by_route", routes},
                    {"rate_limited", get(rate_limited)}, {"timeouts", get(timeouts)}}},
      {"latency_ms", {{"p50", LatencyQuantileMs(0.50)}, {"p99", LatencyQuantileMs(0.99)}, {"count", latency_count}}},
      {"connections", {{"open", get(connections_open)}, {"total", get(connections_total)},
                       {"rejected", get(connections_rejected)},
                       {"rejected_per_address", get(connections_rejected_per_address)}}},
      {"guards", {{"refused_host", get(refused_host)}, {"refused_origin", get(refused_origin)}}},
      {"websockets", {{"open", get(ws_open)}, {"total", get(ws_total)}, {"dropped_slow", get(ws_dropped_slow)},
                      {"released_stuck", get(ws_stuck_released)},
                      {"messages_in", get(ws_messages_in)}, {"messages_out", get(ws_messages_out)}}},
      {"ws_queue", {{"messages", get(ws_queue_messages)}, {"bytes", get(ws_queue_bytes)},
                    {"peak_messages", get(ws_queue_peak_messages)}, {"peak_bytes", get(ws_queue_peak_bytes)}}},
  };
}

}  // namespace notereach::server::net
