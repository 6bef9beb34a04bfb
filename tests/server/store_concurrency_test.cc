#include "store/store.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace notereach::server::store {
namespace {

namespace fs = std::filesystem;

constexpr int kReaders = 4;
constexpr int kAppends = 2000;
constexpr int kSnapshotEvery = 50;

class StoreConcurrencyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static std::atomic<int> counter{0};
    dir_ =
        fs::temp_directory_path() / ("notereach-store-concurrency-" + std::to_string(::getpid()) +
                                     "-" + std::to_string(counter++));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Records the first failure seen by any thread (gtest assertions are for the main thread).
  void Fail(const std::string& what) {
    std::lock_guard lock(mu_);
    ++failures_;
    if (first_failure_.empty()) first_failure_ = what;
  }

  fs::path dir_;
  std::mutex mu_;
  int failures_ = 0;
  std::string first_failure_;
};

// One writer appends (with a snapshot every kSnapshotEvery samples) while four readers count,
// page, and read sessions and snapshots. Readers must only ever see committed, dense prefixes.
TEST_F(StoreConcurrencyTest, FourReadersAndOneWriter) {
  auto store = Store::Open(dir_ / "lab.db");
  store->CreateSession({"s", "{}", "h", "o", "exploring", 0, 0});
  std::atomic<bool> writing{true};
  std::atomic<std::int64_t> reads{0};

  std::thread writer([&] {
    try {
      for (int seq = 1; seq <= kAppends; ++seq) {
        const SampleRow row{"s", "instrument", seq, "{\"seq\":" + std::to_string(seq) + "}", 0};
        if (seq % kSnapshotEvery == 0) {
          store->AppendSampleWithSnapshot(
              row, SnapshotRow{"s", "instrument", seq, "{}", std::to_string(seq)});
        } else {
          store->AppendSample(row);
        }
        if (seq % 100 == 0) store->SetPhase("s", seq % 200 == 0 ? "exploring" : "body");
      }
    } catch (const std::exception& e) {
      Fail(std::string("writer: ") + e.what());
    }
    writing = false;
  });

  std::vector<std::thread> readers;
  for (int r = 0; r < kReaders; ++r) {
    readers.emplace_back([&, r] {
      std::mt19937_64 rng(static_cast<std::uint64_t>(r) + 1);
      std::int64_t last_count = 0;
      try {
        while (writing) {
          const std::int64_t count = store->CountSamples("s", "instrument");
          if (count < last_count) Fail("count went down");
          last_count = count;
          const std::int64_t after =
              count > 0 ? static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(count)) : 0;
          const auto page = store->Samples("s", "instrument", after, 50);
          for (std::size_t i = 0; i < page.size(); ++i) {
            if (page[i].seq != after + 1 + static_cast<std::int64_t>(i)) Fail("page not dense");
            if (page[i].payload_json != "{\"seq\":" + std::to_string(page[i].seq) + "}")
              Fail("payload");
          }
          if (const auto snap = store->LatestSnapshot("s", "instrument")) {
            if (snap->at_seq % kSnapshotEvery != 0 ||
                snap->fingerprint != std::to_string(snap->at_seq)) {
              Fail("snapshot");
            }
            if (store->CountSamples("s", "instrument") < snap->at_seq)
              Fail("snapshot ahead of its samples");
          }
          const auto session = store->GetSession("s");
          if (!session || (session->phase != "exploring" && session->phase != "body"))
            Fail("session");
          reads.fetch_add(1, std::memory_order_relaxed);
        }
      } catch (const std::exception& e) {
        Fail(std::string("reader: ") + e.what());
      }
    });
  }
  writer.join();
  for (auto& t : readers) t.join();

  EXPECT_EQ(failures_, 0) << first_failure_;
  EXPECT_EQ(store->CountSamples("s", "instrument"), kAppends);
  EXPECT_EQ(store->LatestSnapshot("s", "instrument")->at_seq, kAppends);
  EXPECT_TRUE(store->IntegrityCheck());
  EXPECT_GT(reads.load(), 0);
}

// Two Store objects (two connections, as a CLI next to the server would have) writing the same
// file at once: BEGIN IMMEDIATE + busy_timeout make them take turns instead of failing BUSY.
TEST_F(StoreConcurrencyTest, TwoConnectionsTakeTurns) {
  constexpr int kEach = 150;
  auto a = Store::Open(dir_ / "lab.db");
  auto b = Store::Open(dir_ / "lab.db");
  a->CreateSession({"a", "{}", "h", "o", "exploring", 0, 0});
  b->CreateSession({"b", "{}", "h", "o", "exploring", 0, 0});
  auto run = [&](Store* store, const char* session) {
    try {
      for (int seq = 1; seq <= kEach; ++seq) {
        // AppendSample reads the last seq, then writes: in a deferred transaction that upgrade
        // would fail with SQLITE_BUSY at once whenever the other connection holds the write lock.
        store->AppendSample({session, "body", seq, "{}", 0});
        if (store->CountSamples(session == std::string("a") ? "b" : "a", "body") < 0) Fail("count");
      }
    } catch (const std::exception& e) {
      Fail(std::string(session) + ": " + e.what());
    }
  };
  std::thread ta(run, a.get(), "a");
  std::thread tb(run, b.get(), "b");
  ta.join();
  tb.join();
  EXPECT_EQ(failures_, 0) << first_failure_;
  EXPECT_EQ(a->CountSamples("b", "body"), kEach);
  EXPECT_EQ(b->CountSamples("a", "body"), kEach);
}

}  // namespace
}  // namespace notereach::server::store
