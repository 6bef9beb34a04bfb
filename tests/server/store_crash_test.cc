#include "store/store.h"

#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace notereach::server::store {
namespace {

namespace fs = std::filesystem;

constexpr int kCycles = 20;
constexpr int kMaxRunMs = 150;  // the child is killed uniformly within [0, kMaxRunMs) of starting
constexpr int kCheckpointEvery = 7;  // the child copies the WAL into the database this often
constexpr const char* kSession = "crash0123456789ab";

// The sample the child writes at `seq`: long enough that the WAL grows and checkpoints happen.
std::string PayloadFor(std::int64_t seq) {
  std::string payload = "{\"seq\":" + std::to_string(seq) + ",\"pad\":\"";
  payload.append(static_cast<std::size_t>(200 + (seq * 37) % 900),
                 static_cast<char>('a' + seq % 26));
  payload += "\"}";
  return payload;
}

// Child: open the store (creating the file and the session if need be), append samples for ever;
// after each commit write its seq to `ack_fd`; checkpoint now and then. Touches only the store and
// the pipe, and leaves with _exit (no atexit handlers, no gtest).
[[noreturn]] void RunChild(const fs::path& path, int ack_fd) {
  try {
    auto store = Store::Open(path);
    if (!store->GetSession(kSession))
      store->CreateSession({kSession, "{}", "h", "o", "exploring", 0, 0});
    std::int64_t seq = store->CountSamples(kSession, "instrument");
    for (;;) {
      ++seq;
      store->AppendSample({kSession, "instrument", seq, PayloadFor(seq), 0});
      if (::write(ack_fd, &seq, sizeof seq) != static_cast<ssize_t>(sizeof seq)) _exit(3);
      if (seq % kCheckpointEvery == 0) store->Checkpoint();  // so that some kills land in one
    }
  } catch (...) {
    _exit(2);
  }
}

// Reads whole seqs from `fd` into `acked` until EOF, or until `deadline` if one is given.
void ReadAcks(int fd, std::vector<std::int64_t>* acked,
              std::optional<std::chrono::steady_clock::time_point> deadline) {
  for (;;) {
    if (deadline) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          *deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return;
      pollfd p{fd, POLLIN, 0};
      const int ready = ::poll(&p, 1, static_cast<int>(left.count()));
      if (ready < 0 && errno == EINTR) continue;
      if (ready <= 0) return;
    }
    std::int64_t seq = 0;
    const ssize_t got = ::read(fd, &seq, sizeof seq);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return;  // EOF: the child is gone
    ASSERT_EQ(got, static_cast<ssize_t>(sizeof seq)) << "pipe writes of 8 bytes are atomic";
    acked->push_back(seq);
  }
}

class StoreCrashTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("notereach-store-crash-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// kill -9 at a random moment, 20 times on the same file: every acknowledged sample survives,
// seqs stay dense, the file stays sound. The first kill may land in Open (creation, migration).
TEST_F(StoreCrashTest, KillNineNeverLosesAnAcknowledgedSample) {
  const fs::path path = dir_ / "crash.db";
  std::mt19937_64 rng(20260612);
  std::uniform_int_distribution<int> run_ms(0, kMaxRunMs - 1);
  std::int64_t acked_total = 0;
  std::int64_t acked_max = 0;  // over all cycles so far

  for (int cycle = 0; cycle < kCycles; ++cycle) {
    SCOPED_TRACE("cycle " + std::to_string(cycle));
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const pid_t pid = ::fork();  // no store is open here, and no thread runs besides this one
    ASSERT_GE(pid, 0) << "fork";
    if (pid == 0) {
      ::close(fds[0]);
      RunChild(path, fds[1]);
    }
    ::close(fds[1]);
    std::vector<std::int64_t> acked;
    const int kill_after_ms = run_ms(rng);
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::milliseconds(kill_after_ms);
    ReadAcks(fds[0], &acked, deadline);
    ::kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ReadAcks(fds[0], &acked, std::nullopt);  // what was written before the kill
    ::close(fds[0]);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
        << "the child stopped by itself (exit " << (WIFEXITED(status) ? WEXITSTATUS(status) : -1)
        << "): a store error in the child";

    auto store = Store::Open(path);
    ASSERT_TRUE(store->IntegrityCheck());
    ASSERT_EQ(store->schema_version(), kSchemaVersion);
    const std::int64_t count = store->CountSamples(kSession, "instrument");
    const auto rows = store->Samples(kSession, "instrument", 0, static_cast<int>(count) + 10);
    ASSERT_EQ(static_cast<std::int64_t>(rows.size()), count);
    for (std::size_t i = 0; i < rows.size(); ++i) {
      ASSERT_EQ(rows[i].seq, static_cast<std::int64_t>(i) + 1) << "seqs must be dense";
      ASSERT_EQ(rows[i].payload_json, PayloadFor(rows[i].seq)) << "seq " << rows[i].seq;
    }
    for (const std::int64_t seq : acked) acked_max = std::max(acked_max, seq);
    ASSERT_GE(count, acked_max) << "an acknowledged sample was lost";
    if (!acked.empty()) {
      // At most one commit can lie between its COMMIT and its acknowledgement when killed.
      EXPECT_LE(count, acked.back() + 1);
    }
    acked_total += static_cast<std::int64_t>(acked.size());
    std::printf("[ cycle %2d ] killed after %3d ms: %3zu acknowledged, %lld stored\n", cycle,
                kill_after_ms, acked.size(), static_cast<long long>(count));
  }
  EXPECT_GT(acked_total, 0) << "the children never got to append: the test tested nothing";
  RecordProperty("acknowledged_samples", static_cast<int>(acked_total));
}

}  // namespace
}  // namespace notereach::server::store
