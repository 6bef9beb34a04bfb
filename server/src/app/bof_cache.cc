#include "app/bof_cache.h"

#include <future>
#include <map>
#include <mutex>

namespace notereach::server::app {

// One BoF model per (layout, timbre, seed, pooling, event frames): learning it is the slowest part
// of building a world (seconds on a layout with long notes), and it is a pure function of those
// (lab::LearnWorldBof; the other BoF and perception options keep their defaults in sessions).
// Sessions that need the same one at once wait for one computation.
std::shared_ptr<const lab::BagOfFeatures> SharedBof(const lab::WorldOptions& o, const std::string& layout_key) {
  using Bof = std::shared_ptr<const lab::BagOfFeatures>;
  static std::mutex mutex;
  static std::map<std::string, std::shared_future<Bof>> cache;
  const std::string key = layout_key + "|" + sim::TimbreName(o.timbre) + "|" + std::to_string(o.seed) + "|" +
                          std::to_string(static_cast<int>(o.bof.pooling)) + "|" +
                          std::to_string(static_cast<int>(o.perception.frames_inside));
  std::promise<Bof> promise;
  std::shared_future<Bof> future;
  bool mine = false;
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = cache.find(key); it != cache.end()) {
      future = it->second;
    } else {
      if (cache.size() > 64) cache.clear();  // bounded; rebuilding is only slow, never wrong
      future = promise.get_future().share();
      cache.emplace(key, future);
      mine = true;
    }
  }
  if (mine) {
    try {
      promise.set_value(lab::LearnWorldBof(o));
    } catch (...) {
      promise.set_exception(std::current_exception());
      std::lock_guard<std::mutex> lock(mutex);
      cache.erase(key);  // a later session tries again
    }
  }
  return future.get();
}

}  // namespace notereach::server::app
