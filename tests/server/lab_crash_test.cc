// Crash safety of the lab server: kill -9 at random moments during exploration, restart, and check
// that nothing a client saw acknowledged is lost and the resumed model is the stored one.
#include <gtest/gtest.h>

#include <cstdlib>
#include <set>

#include "lab_demo_util.h"
#include "lab_test_util.h"

namespace notereach::server {
namespace {

using namespace testing;
using namespace std::chrono_literals;

int Cycles() {
  const char* env = std::getenv("NOTEREACH_CRASH_CYCLES");
  return env ? std::max(1, std::atoi(env)) : 20;
}

std::set<std::int64_t> StoredSeqs(HttpClient& c, const std::string& id, const std::string& token) {
  std::set<std::int64_t> out;
  for (std::int64_t cursor = 0;;) {
    const json page = Body(c.Request("GET", "/api/v1/sessions/" + id + "/samples?limit=1000&cursor=" + std::to_string(cursor), "",
                                     Auth(token, false)));
    for (const json& s : page["samples"]) out.insert(s["seq"].get<std::int64_t>());
    if (page["next_cursor"].is_null()) break;
    cursor = page["next_cursor"];
  }
  return out;
}

TEST(LabCrash, KillNineDuringExplorationLosesNoAcknowledgedSample) {
  const auto dir = TempDir("crash");
  const auto db = dir / "crash.db";
  std::mt19937_64 rng(20261212);
  std::string id, token;
  std::set<std::int64_t> acknowledged;
  const int cycles = Cycles();
  int killed_mid_job = 0;
  for (int cycle = 0; cycle <= cycles; ++cycle) {
    ServerProcess server(db);
    HttpClient c(server.port(), 30s);
    if (cycle == 0) {
      const json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 11}, {"realtime", false}});
      id = s["id"];
      token = s["token"];
      ASSERT_EQ(Demonstrate(c, id, token, "C:0.5 F:0.5 D:0.5 E:1").status, 200);
    } else {
      // Restarted: every acknowledged sample is there, dense, and the resumed model is the stored one.
      const json session = Body(c.Request("GET", "/api/v1/sessions/" + id, "", Auth(token, false)));
      ASSERT_TRUE(session.is_object()) << "cycle " << cycle;
      const std::set<std::int64_t> stored = StoredSeqs(c, id, token);
      for (std::int64_t seq : acknowledged) ASSERT_TRUE(stored.count(seq)) << "cycle " << cycle << " lost sample " << seq;
      if (!stored.empty()) {
        EXPECT_EQ(*stored.rbegin(), static_cast<std::int64_t>(stored.size())) << "seqs are dense";
      }
      EXPECT_EQ(session["counts"]["instrument_samples"].get<std::int64_t>(), static_cast<std::int64_t>(stored.size()));
      auto store = store::Store::Open(db);  // a second connection, as any reader
      EXPECT_TRUE(store->IntegrityCheck()) << "cycle " << cycle;
      EXPECT_EQ(session["fingerprint"]["instrument"], RebuiltInstrumentFingerprint(*store, id, sim::Unimodal()))
          << "cycle " << cycle;
    }
    if (cycle == cycles) {
      server.Kill(SIGTERM);
      break;
    }
    WsClient ws(30s);
    ASSERT_FALSE(ws.Connect(server.port(), "/api/v1/sessions/" + id + "/stream?token=" + token));
    ASSERT_TRUE(ws.Read().ok);  // hello
    ASSERT_EQ(c.Request("POST", "/api/v1/sessions/" + id + "/explore", json{{"samples", 5000}, {"candidates", 30}}.dump(),
                        Auth(token)).status, 202);
    // Follow until the first sample, then a random while longer, then kill -9.
    const auto extra = std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 700)(rng));
    std::optional<std::chrono::steady_clock::time_point> kill_at;
    while (!kill_at || std::chrono::steady_clock::now() < *kill_at) {
      const auto r = ws.Read(kill_at ? std::chrono::duration_cast<std::chrono::milliseconds>(*kill_at - std::chrono::steady_clock::now()) + 1ms
                                     : 30000ms);
      if (!r.ok) break;
      const json m = json::parse(r.text);
      if (m["type"] == "sample") {
        acknowledged.insert(m["seq"].get<std::int64_t>());
        if (!kill_at) kill_at = std::chrono::steady_clock::now() + extra;
      }
    }
    ASSERT_TRUE(kill_at) << "no sample arrived in cycle " << cycle;
    const int status = server.Kill(SIGKILL);
    killed_mid_job += WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
  }
  EXPECT_EQ(killed_mid_job, cycles);
  EXPECT_GT(acknowledged.size(), static_cast<std::size_t>(cycles));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace notereach::server
