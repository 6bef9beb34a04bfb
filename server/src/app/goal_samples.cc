#include "app/goal_samples.h"

namespace notereach::server::app {

std::optional<ResultCache::Entry> ResultCache::Get(int goal, int n) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = entries_.find({goal, n});
  if (it == entries_.end()) return std::nullopt;
  return it->second.first;
}

bool ResultCache::Begin(int goal, int n) {
  std::lock_guard<std::mutex> lock(mutex_);
  return computing_.emplace(Key{goal, n}, true).second;
}

void ResultCache::End(int goal, int n) {
  std::lock_guard<std::mutex> lock(mutex_);
  computing_.erase({goal, n});
}

void ResultCache::Put(int goal, int n, Entry entry) {
  std::lock_guard<std::mutex> lock(mutex_);
  const Key key{goal, n};
  if (const auto it = entries_.find(key); it != entries_.end()) {
    bytes_ -= it->second.first.body->size();
    entries_.erase(it);
  }
  bytes_ += entry.body->size();
  entries_[key] = {std::move(entry), ++tick_};
  while (bytes_ > kMaxBytes && entries_.size() > 1) {
    auto oldest = entries_.begin();
    for (auto it = entries_.begin(); it != entries_.end(); ++it) {
      if (it->second.second < oldest->second.second) oldest = it;
    }
    bytes_ -= oldest->second.first.body->size();
    entries_.erase(oldest);
  }
}

}  // namespace notereach::server::app
