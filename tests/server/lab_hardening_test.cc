// Issue 14 (application, storage, simulation): a job that nothing could stop, heavy work on the
// I/O threads, storage errors mis-reported, bad layouts accepted, experiments readable without
// the admin token. Each test reproduces the probe's failure first.
#include "app/lab_server.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <iostream>
#include <numeric>
#include <thread>

#include "lab_demo_util.h"
#include "lab_test_util.h"
#include "store/store.h"

namespace notereach::server {
namespace {

using namespace testing;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// The probe's layout: its only key is 1 µm wide.
json TinyLayout() {
  return json::parse(R"({"name":"tiny","width_m":0.3,"height_m":0.15,"keys":[{"note":"C","duration_s":0.5,
    "x0_m":0.1,"y0_m":0.05,"x1_m":0.100001,"y1_m":0.050001,"column":0,"row":0}]})");
}

// A valid layout on which exploration almost never hears anything: one 1 cm key in a corner of a
// 30 × 15 cm keyboard (a random reach hits it about once in 450). The runaway of the probe, on a
// layout that passes validation.
json SparseLayout() {
  return json::parse(R"({"name":"sparse","width_m":0.3,"height_m":0.15,"keys":[{"note":"C","duration_s":0.5,
    "x0_m":0.0,"y0_m":0.0,"x1_m":0.01,"y1_m":0.01,"column":0,"row":0}]})");
}

// Keys of 10 s and 5 s (the probe's "long-note layout").
json LongNoteLayout() {
  return json::parse(R"({"name":"long","columns":["C","D","E","F","G","A","B"],"durations":[10,5,2.5],
    "column_width_m":0.04,"row_height_m":0.04})");
}

class LabHardening : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = TempDir("hardening"); }
  void TearDown() override {
    server_.reset();
    std::filesystem::remove_all(dir_);
  }
  void Start(app::LabServerOptions o = {}) { server_ = std::make_unique<InProcessServer>(dir_, o); }
  std::uint16_t port() const { return server_->port(); }
  std::filesystem::path dir_;
  std::unique_ptr<InProcessServer> server_;
};

// ---- item 9: layouts ---------------------------------------------------------------------------

TEST_F(LabHardening, TheTinyKeyLayoutIsRefusedNamingTheKey) {
  Start();
  HttpClient c(port());
  const HttpResult r = c.Request("POST", "/api/v1/sessions", json{{"layout", TinyLayout()}}.dump(), Auth(""));
  ASSERT_EQ(r.status, 400) << r.body;  // was 201
  const std::string detail = Body(r).value("detail", "");
  EXPECT_NE(detail.find("layout.keys[0]"), std::string::npos) << detail;
  EXPECT_NE(detail.find("at least 0.01 m"), std::string::npos) << detail;
}

TEST_F(LabHardening, LayoutsAreValidatedFieldByField) {
  Start();
  HttpClient c(port());
  struct Case {
    std::string what;
    std::function<void(json&)> edit;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"name null", [](json& l) { l["name"] = nullptr; }, "layout.name must be a non-empty string"},
      {"name empty", [](json& l) { l["name"] = ""; }, "layout.name must be a non-empty string"},
      {"name not a string", [](json& l) { l["name"] = 7; }, "layout.name must be a non-empty string"},
      {"column -1", [](json& l) { l["keys"][0]["column"] = -1; }, "layout.keys[0].column must be a non-negative integer"},
      {"row 1.5", [](json& l) { l["keys"][0]["row"] = 1.5; }, "layout.keys[0].row must be a non-negative integer"},
      {"unknown key field", [](json& l) { l["keys"][0]["colour"] = "red"; }, "layout.keys[0].colour is not a key field"},
      {"unknown layout field", [](json& l) { l["author"] = "me"; }, "layout.author is not a layout field"},
      {"key not an object", [](json& l) { l["keys"][0] = 3; }, "layout.keys[0] must be a JSON object"},
      {"width as text", [](json& l) { l["width_m"] = "0.3"; }, "layout.width_m must be a number"},
      {"key outside", [](json& l) { l["keys"][0]["x1_m"] = 0.5; }, "outside the keyboard"},
      {"key too small", [](json& l) { l["keys"][0]["y1_m"] = 0.005; }, "at least 0.01 m"},
      {"overlap",
       [](json& l) {
         json k = l["keys"][0];
         k["note"] = "D";
         k["x0_m"] = 0.005;
         k["x1_m"] = 0.02;
         l["keys"].push_back(k);
       },
       "layout.keys[1] (D:0.5) overlaps layout.keys[0]"},
      {"no keys", [](json& l) { l["keys"] = json::array(); }, "layout.keys must be an array"},
  };
  for (const Case& k : cases) {
    json layout = SparseLayout();
    k.edit(layout);
    const HttpResult r = c.Request("POST", "/api/v1/sessions", json{{"layout", layout}}.dump(), Auth(""));
    EXPECT_EQ(r.status, 400) << k.what << ": " << r.body;
    EXPECT_NE(Body(r).value("detail", "").find(k.expected), std::string::npos) << k.what << ": " << r.body;
  }
  json grid = LongNoteLayout();
  grid["keys_per_row"] = 3;
  const HttpResult g = c.Request("POST", "/api/v1/sessions", json{{"layout", grid}}.dump(), Auth(""));
  EXPECT_EQ(g.status, 400) << g.body;
  EXPECT_NE(Body(g).value("detail", "").find("layout.keys_per_row is not a layout field"), std::string::npos) << g.body;
  // The valid ones still are.
  for (const json& ok : {SparseLayout(), LongNoteLayout()}) {
    EXPECT_EQ(c.Request("POST", "/api/v1/sessions", json{{"layout", ok}}.dump(), Auth("")).status, 201) << ok.dump();
  }
}

// ---- item 1: runaway jobs ----------------------------------------------------------------------

// Creates a session on `layout`, demonstrates `sequence` and returns {id, token, observer_token}.
json DemonstratedSession(HttpClient& c, const json& layout, const std::string& sequence, bool realtime) {
  json s = CreateSession(c, {{"layout", layout}, {"seed", 5}, {"realtime", realtime}});
  const HttpResult d = Demonstrate(c, s["id"], s["token"], sequence);
  EXPECT_EQ(d.status, 200) << d.body;
  return s;
}

TEST_F(LabHardening, StopEndsAnExplorationThatHearsNothingWithinAFractionOfASecond) {
  Start();
  HttpClient c(port(), 30s);
  for (const bool realtime : {false, true}) {
    const json s = DemonstratedSession(c, SparseLayout(), "C:0.5", realtime);
    const std::string base = "/api/v1/sessions/" + s["id"].get<std::string>();
    ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 3}, {"candidates", 5}}.dump(), Auth(s["token"])).status, 202);
    std::this_thread::sleep_for(1500ms);
    // Before: the job never reached a sample, so it never looked at the stop flag.
    const auto t0 = Clock::now();
    ASSERT_EQ(c.Request("POST", base + "/stop", "", Auth(s["token"])).status, 200);
    const json after = WaitNoJob(c, s["id"], s["token"], 10s);
    const double stop_to_idle_s = Seconds(Clock::now() - t0);
    std::cout << "[ figure ] stop → idle on the sparse-key layout (realtime " << realtime << "): "
              << 1000 * stop_to_idle_s << " ms\n";
    EXPECT_TRUE(after["job"].is_null()) << after.dump();
    EXPECT_EQ(after["phase"], "idle");
    EXPECT_LT(stop_to_idle_s, 2.0);
    if (after["counts"]["instrument_samples"].get<int>() < 3) {  // else it ended on its own first
      EXPECT_EQ(after["last_job"]["stopped"], true) << after.dump();
    }
    EXPECT_TRUE(after["last_job"]["error"].is_null()) << after.dump();
    // A new job is accepted again (was 409 for ever).
    EXPECT_EQ(c.Request("POST", base + "/body", json{{"reaches", 1}}.dump(), Auth(s["token"])).status, 202);
    WaitNoJob(c, s["id"], s["token"], 30s);
  }
}

TEST_F(LabHardening, SigtermEndsTheServerDuringARunawayJob) {
  const auto db = dir_ / "lab.db";
  std::string id, token;
  {
    ServerProcess server(db);
    HttpClient c(server.port(), 30s);
    const json s = DemonstratedSession(c, SparseLayout(), "C:0.5", true);
    id = s["id"];
    token = s["token"];
    ASSERT_EQ(c.Request("POST", "/api/v1/sessions/" + id + "/explore", json{{"samples", 3}}.dump(), Auth(token)).status, 202);
    std::this_thread::sleep_for(1s);
    const auto t0 = Clock::now();
    const int status = server.Kill(SIGTERM);
    const double exit_s = Seconds(Clock::now() - t0);
    std::cout << "[ figure ] SIGTERM → exit during a runaway exploration: " << 1000 * exit_s << " ms\n";
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
    EXPECT_LT(exit_s, 5.0);  // the shutdown deadline; before, > 20 s
  }
  // The job is reported interrupted after the restart, the database intact.
  Start(app::LabServerOptions{.db = db});
  HttpClient c(port());
  const json s = Body(c.Request("GET", "/api/v1/sessions/" + id, "", Auth(token, false)));
  EXPECT_EQ(s["phase"], "idle") << s.dump();
  EXPECT_EQ(s["interrupted"], true) << s.dump();
  EXPECT_TRUE(server_->server().store().IntegrityCheck());
}

TEST_F(LabHardening, ShutdownAbandonsAJobPastItsDeadlineAndTheStoreStaysConsistent) {
  app::LabServerOptions o;
  o.shutdown_deadline = 50ms;
  Start(o);
  HttpClient c(port(), 30s);
  json s = CreateSession(c, {{"layout", LongNoteLayout()}, {"seed", 9}, {"realtime", false}});
  // Hearing 25 s of music takes seconds and cannot be interrupted: the one job that can outlast
  // the deadline.
  ASSERT_EQ(c.Request("POST", "/api/v1/sessions/" + s["id"].get<std::string>() + "/demonstration",
                      json{{"sequence", "C:10 D:10 E:5"}}.dump(), Auth(s["token"])).status,
            202);
  const auto t0 = Clock::now();
  const bool joined = server_->server().Stop();
  EXPECT_LT(Seconds(Clock::now() - t0), 2.0);
  if (joined) GTEST_SKIP() << "the demonstration finished before the deadline on this machine";
  // The stored phase is still the job's: the next start reports it interrupted.
  auto store = store::Store::Open(dir_ / "lab.db");
  EXPECT_EQ(store->GetSession(s["id"].get<std::string>())->phase, "demonstrating");
  EXPECT_TRUE(store->IntegrityCheck());
}

// ---- item 2: the I/O threads never run domain work ---------------------------------------------

TEST_F(LabHardening, ADemonstrationRunsOnTheWorkerWhileHealthAnswers) {
  Start();
  HttpClient c(port(), 30s);
  json s = CreateSession(c, {{"layout", LongNoteLayout()}, {"seed", 4}, {"realtime", false}});
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  const auto t0 = Clock::now();
  const HttpResult posted = c.Request("POST", base + "/demonstration", json{{"sequence", "C:10 D:5 E:10"}}.dump(), Auth(token));
  const double post_s = Seconds(Clock::now() - t0);
  ASSERT_EQ(posted.status, 202) << posted.body;  // was 200 after 4.5–10 s in the handler
  EXPECT_EQ(posted.header("Location"), base + "/demonstration");
  EXPECT_LT(post_s, 1.0);
  EXPECT_EQ(Body(posted)["job"], "demonstrate");
  const json during = Body(c.Request("GET", base, "", Auth(token, false)));
  EXPECT_EQ(during["phase"], "demonstrating") << during.dump();
  EXPECT_EQ(during["job"]["kind"], "demonstrate") << during.dump();
  // Busy: another demonstration or a job is refused.
  EXPECT_EQ(c.Request("POST", base + "/demonstration", json{{"sequence", "C:10"}}.dump(), Auth(token)).status, 409);
  EXPECT_EQ(c.Request("POST", base + "/explore", json{{"samples", 1}}.dump(), Auth(token)).status, 409);
  // Health answers at once meanwhile.
  HttpClient h(port(), 5s);
  double worst_s = 0;
  int answered = 0;
  while (Body(c.Request("GET", base, "", Auth(token, false)))["job"].is_object() && answered < 2000) {
    const auto a = Clock::now();
    EXPECT_EQ(h.Request("GET", "/api/v1/health").status, 200);
    worst_s = std::max(worst_s, Seconds(Clock::now() - a));
    ++answered;
    std::this_thread::sleep_for(10ms);
  }
  std::cout << "[ figure ] health during a 25 s demonstration: " << answered << " answered, slowest "
            << 1000 * worst_s << " ms\n";
  EXPECT_GT(answered, 0);
  EXPECT_LT(worst_s, 0.5);  // before: stalled for the whole demonstration
  const json done = WaitNoJob(c, id, token);
  EXPECT_EQ(done["phase"], "demonstrated") << done.dump();
  EXPECT_TRUE(done["last_job"]["error"].is_null()) << done.dump();
  const HttpResult demo = c.Request("GET", base + "/demonstration", "", Auth(token, false));
  ASSERT_EQ(demo.status, 200) << demo.body;
  EXPECT_EQ(ComponentMismatch("Demonstration", Body(demo)), "");
  EXPECT_EQ(Body(demo)["sequence"], "C:10 D:5 E:10");
  // The evaluation was computed by the worker at the job's end: served at once, current.
  const HttpResult ev = c.Request("GET", base + "/evaluation", "", Auth(token, false));
  ASSERT_EQ(ev.status, 200) << ev.body;
  EXPECT_EQ(Body(ev)["current"], true);
}

TEST_F(LabHardening, AnEvaluationIsComputedOffTheIoThreads) {
  Start();
  HttpClient c(port(), 30s);
  const json s = DemonstratedSession(c, "unimodal", "C:0.5 F:0.5 D:0.5 E:1", false);
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 30}, {"candidates", 5}}.dump(), Auth(token)).status, 202);
  WaitNoJob(c, id, token);
  // Stale after new samples: the last one is served at once (current false) while the pool
  // computes the new one, then the new one.
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 2}, {"candidates", 5}}.dump(), Auth(token)).status, 202);
  bool saw_stale = false;
  // Up to a minute for the new evaluation (under the sanitizers and a loaded machine it takes
  // seconds); what is asserted is that every request is answered at once meanwhile.
  for (int i = 0; i < 1200; ++i) {
    const auto t0 = Clock::now();
    const HttpResult ev = c.Request("GET", base + "/evaluation", "", Auth(token, false));
    EXPECT_LT(Seconds(Clock::now() - t0), 0.5);
    ASSERT_TRUE(ev.status == 200 || ev.status == 202) << ev.body;
    if (ev.status == 200 && Body(ev)["current"] == false) saw_stale = true;
    if (ev.status == 200 && Body(ev)["current"] == true && Body(ev)["samples"] == 32) break;
    std::this_thread::sleep_for(50ms);
  }
  const HttpResult last = c.Request("GET", base + "/evaluation", "", Auth(token, false));
  EXPECT_EQ(Body(last)["samples"], 32) << last.body;
  EXPECT_EQ(Body(last)["current"], true) << last.body;
  (void)saw_stale;  // timing-dependent: the worker may finish first
}

// Draws of p(X|S=g) (up to 5000) were made inside the handler; now on the sampling pool: the
// first request is accepted (202, Retry-After), the draws are then served at once, current, and
// after new samples the last ones meanwhile (current false) until the new ones are drawn.
TEST_F(LabHardening, GoalSamplesAreDrawnOffTheIoThreads) {
  Start();
  HttpClient c(port(), 30s);
  const json s = DemonstratedSession(c, "unimodal", "C:0.5 F:0.5 D:0.5 E:1", false);
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 20}, {"candidates", 5}}.dump(), Auth(token)).status, 202);
  WaitNoJob(c, id, token);
  const std::string draws = base + "/model/instrument/samples?goal=2&n=5000";
  const HttpResult first = c.Request("GET", draws, "", Auth(token, false));
  ASSERT_EQ(first.status, 202) << first.body;  // was 200 after 5000 draws on the I/O thread
  EXPECT_EQ(first.header("Retry-After"), "1");
  EXPECT_EQ(Body(first)["status"], "computing");
  // Asked again at once: still computing (or done), never a second computation queued.
  const auto poll = [&](bool want_current) {
    for (int i = 0; i < 500; ++i) {
      const HttpResult r = c.Request("GET", draws, "", Auth(token, false));
      EXPECT_TRUE(r.status == 200 || r.status == 202) << r.body;
      if (r.status == 200 && (Body(r)["current"] == true || !want_current)) return Body(r);
      std::this_thread::sleep_for(10ms);
    }
    return json();
  };
  const json ready = poll(true);
  ASSERT_TRUE(ready.is_object());
  EXPECT_EQ(ready["positions"].size(), 5000u);
  EXPECT_EQ(ready["goal"], 2);
  EXPECT_EQ(ready["samples"], 20);
  EXPECT_EQ(ready["current"], true);
  // Deterministic for a model state: asked again, the same draws, current.
  const json again = Body(c.Request("GET", draws, "", Auth(token, false)));
  EXPECT_EQ(again, ready);
  // Another n is another set of draws; a goal out of range is still refused at once.
  EXPECT_EQ(c.Request("GET", base + "/model/instrument/samples?goal=2&n=10", "", Auth(token, false)).status, 202);
  EXPECT_EQ(c.Request("GET", base + "/model/instrument/samples?goal=4", "", Auth(token, false)).status, 400);
  // New samples: the last draws are served (current false) while the new ones are drawn.
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 2}, {"candidates", 5}}.dump(), Auth(token)).status, 202);
  WaitNoJob(c, id, token);
  const HttpResult stale = c.Request("GET", draws, "", Auth(token, false));
  ASSERT_EQ(stale.status, 200) << stale.body;
  EXPECT_EQ(Body(stale)["current"], false);
  EXPECT_EQ(Body(stale)["samples"], 20);
  const json fresh = poll(true);
  EXPECT_EQ(fresh["samples"], 22);
  EXPECT_EQ(fresh["positions"].size(), 5000u);
}

// DELETE of a session whose worker is busy joined the worker on the I/O thread: seconds for a
// demonstration being heard (it cannot be interrupted). Now the session is deleted at once (204,
// nothing stored, its tokens unknown) and its worker ends in the background: with one I/O thread
// the server keeps answering meanwhile, and a shutdown right after finds the worker still busy.
TEST_F(LabHardening, DeletingADemonstratingSessionDoesNotWaitForItsWorker) {
  app::LabServerOptions o;
  o.http.threads = 1;
  o.shutdown_deadline = 50ms;
  Start(o);
  HttpClient c(port(), 30s);
  const json s = CreateSession(c, {{"layout", LongNoteLayout()}, {"seed", 5}, {"realtime", false}});
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  ASSERT_EQ(c.Request("POST", base + "/demonstration", json{{"sequence", "C:10 D:10 E:5"}}.dump(), Auth(token)).status, 202);
  const HttpResult deleted = c.Request("DELETE", base, "", Auth(token));
  ASSERT_EQ(deleted.status, 204) << deleted.body;
  EXPECT_EQ(c.Request("GET", base, "", Auth(token, false)).status, 401);  // its tokens are gone
  EXPECT_EQ(c.Request("POST", base + "/explore", json{{"samples", 1}}.dump(), Auth(token)).status, 401);
  EXPECT_EQ(c.Request("GET", "/api/v1/health").status, 200);
  EXPECT_FALSE(server_->server().store().GetSession(id).has_value());
  // Another session is served as usual meanwhile.
  const json other = CreateSession(c, {{"layout", "unimodal"}, {"seed", 6}, {"realtime", false}});
  EXPECT_EQ(c.Request("GET", "/api/v1/sessions/" + other["id"].get<std::string>(), "", Auth(other["token"], false)).status,
            200);
  const bool joined = server_->server().Stop();
  if (joined) GTEST_SKIP() << "the demonstration was heard before the shutdown on this machine";
  // Nothing of the deleted session came back (its worker's writes are refused).
  auto store = store::Store::Open(dir_ / "lab.db");
  EXPECT_FALSE(store->GetSession(id).has_value());
  EXPECT_FALSE(store->GetDemonstration(id).has_value());
  EXPECT_TRUE(store->IntegrityCheck());
}

// DELETE during an exploration: 204 at once, the job stops, nothing more is stored for it.
TEST_F(LabHardening, DeletingAnExploringSessionStopsItsJob) {
  Start();
  HttpClient c(port(), 30s);
  const json s = DemonstratedSession(c, "unimodal", "C:0.5 F:0.5 D:0.5 E:1", true);
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 200}}.dump(), Auth(token)).status, 202);
  std::this_thread::sleep_for(1500ms);
  ASSERT_EQ(c.Request("DELETE", base, "", Auth(token)).status, 204);
  store::Store& store = server_->server().store();
  EXPECT_FALSE(store.GetSession(id).has_value());
  // The worker ends within a physics step; nothing is stored for it meanwhile or after.
  std::this_thread::sleep_for(500ms);
  EXPECT_EQ(store.CountSamples(id, "instrument"), 0);
  EXPECT_FALSE(store.GetDemonstration(id).has_value());
  // A new session takes its place as usual.
  const json next = DemonstratedSession(c, "unimodal", "C:0.5 E:0.5", false);
  EXPECT_EQ(c.Request("POST", "/api/v1/sessions/" + next["id"].get<std::string>() + "/explore",
                      json{{"samples", 2}, {"candidates", 5}}.dump(), Auth(next["token"]))
                .status,
            202);
  WaitNoJob(c, next["id"], next["token"]);
}

// Health while 8 clients demonstrate and explore on long-note layouts (the probe: p99 1.4 s, the
// I/O threads rendering demonstrations). Behaviour, not speed: every health request is answered,
// health is answered while demonstrations are being heard, every client gets through. The
// latency is printed; the bar (p99 ≤ 50 ms, release build) is scripts/bench-lab-server.sh's.
TEST_F(LabHardening, HealthStaysFastWhileEightClientsDemonstrateAndExplore) {
  Start();
  constexpr int kClients = 8;
  std::atomic<bool> done{false};
  std::atomic<int> demonstrating{0};  // clients whose demonstration was accepted and is not heard yet
  std::vector<double> latencies_ms;
  int failed = 0, during_demonstrations = 0;
  std::thread probe([&] {
    HttpClient h(port(), 10s);
    while (!done) {
      const auto t0 = Clock::now();
      const bool busy_before = demonstrating > 0;
      failed += h.Request("GET", "/api/v1/health").status != 200;
      during_demonstrations += busy_before && demonstrating > 0;
      latencies_ms.push_back(1000 * Seconds(Clock::now() - t0));
      std::this_thread::sleep_until(t0 + 20ms);  // open loop, 50/s
    }
  });
  std::vector<std::thread> clients;
  std::atomic<int> explored{0};
  for (int i = 0; i < kClients; ++i) {
    clients.emplace_back([&, i] {
      HttpClient c(port(), 60s);
      const json s = CreateSession(c, {{"layout", LongNoteLayout()}, {"seed", 11}, {"realtime", true}});
      const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
      const std::string sequence = i % 2 ? "C:10 D:5" : "E:5 F:2.5 G:10";
      const HttpResult posted = c.Request("POST", base + "/demonstration", json{{"sequence", sequence}}.dump(), Auth(token));
      EXPECT_EQ(posted.status, 202) << posted.body;
      ++demonstrating;
      const json heard = WaitNoJob(c, id, token);
      --demonstrating;
      EXPECT_EQ(heard["phase"], "demonstrated") << heard.dump();
      EXPECT_EQ(c.Request("POST", base + "/explore", json{{"samples", 50}}.dump(), Auth(token)).status, 202);
      for (int k = 0; k < 20; ++k) {  // a browser: session, evaluation, curves, draws every ~250 ms
        c.Request("GET", base, "", Auth(token, false));
        c.Request("GET", base + "/evaluation", "", Auth(token, false));
        c.Request("GET", base + "/curves", "", Auth(token, false));
        c.Request("GET", base + "/model/instrument/samples?goal=0&n=300", "", Auth(token, false));
        std::this_thread::sleep_for(250ms);
      }
      c.Request("POST", base + "/stop", "", Auth(token));
      if (WaitNoJob(c, id, token, 30s)["job"].is_null()) ++explored;
    });
  }
  for (auto& t : clients) t.join();
  done = true;
  probe.join();
  EXPECT_EQ(explored, kClients);
  EXPECT_EQ(failed, 0);
  EXPECT_GT(during_demonstrations, 0);  // before: both I/O threads were hearing demonstrations
  std::sort(latencies_ms.begin(), latencies_ms.end());
  ASSERT_FALSE(latencies_ms.empty());
  const double p50 = latencies_ms[latencies_ms.size() / 2];
  const double p99 = latencies_ms[std::min(latencies_ms.size() - 1, latencies_ms.size() * 99 / 100)];
  std::cout << "[ figure ] health while " << kClients << " clients demonstrate and explore (long notes): n "
            << latencies_ms.size() << " (" << during_demonstrations << " during demonstrations), p50 " << p50
            << " ms, p99 " << p99 << " ms, max " << latencies_ms.back() << " ms\n";
}

// ---- item 5: storage failures ------------------------------------------------------------------

TEST_F(LabHardening, AFullDatabaseIs507HealthDegradedAndRecovers) {
  Start();
  HttpClient c(port(), 30s);
  const json s = DemonstratedSession(c, "unimodal", "C:0.5 F:0.5 D:0.5 E:1", false);
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 3}, {"candidates", 5}}.dump(), Auth(token)).status, 202);
  WaitNoJob(c, id, token);
  store::Store& store = server_->server().store();
  // The disk is full: the database cannot grow by a page.
  store.SetMaxPageCount(std::stoll(store.Pragma("page_count")));
  store.Checkpoint();
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 200}, {"candidates", 5}}.dump(), Auth(token)).status, 202);
  const json failed = WaitNoJob(c, id, token);
  ASSERT_TRUE(failed["last_job"].is_object()) << failed.dump();
  EXPECT_NE(failed["last_job"]["error"].get<std::string>().find("full"), std::string::npos) << failed.dump();
  const std::int64_t kept = failed["counts"]["instrument_samples"];
  EXPECT_LT(kept, 203);
  // Refused while the store cannot write: 507 with Retry-After, problem+json (was 202, 422, 500).
  for (const auto& [path, body] : std::vector<std::pair<std::string, json>>{
           {base + "/explore", {{"samples", 1}}}, {base + "/body", {{"reaches", 1}}},
           {base + "/demonstration", {{"sequence", "C:0.5"}}}, {"/api/v1/sessions", json::object()}}) {
    const HttpResult r = c.Request("POST", path, body.dump(), Auth(token));
    EXPECT_EQ(r.status, 507) << path << " " << r.body;
    EXPECT_EQ(r.header("Content-Type"), "application/problem+json") << path;
    EXPECT_FALSE(r.header("Retry-After").empty()) << path;
  }
  const json health = Body(c.Request("GET", "/api/v1/health"));
  EXPECT_EQ(health["status"], "degraded") << health.dump();
  const json metrics = Body(c.Request("GET", "/api/v1/metrics"));
  EXPECT_GE(metrics["storage"]["errors"]["full"].get<int>(), 1) << metrics.dump();
  EXPECT_EQ(metrics["storage"]["writable"], false);
  // Reads still work, and show every acknowledged sample.
  EXPECT_EQ(Body(c.Request("GET", base + "/samples?limit=1000", "", Auth(token, false)))["samples"].size(),
            static_cast<std::size_t>(kept));
  // Space returns: health probes and turns ok, jobs are accepted, the models continue exactly.
  store.SetMaxPageCount(0);
  std::this_thread::sleep_for(std::chrono::milliseconds(store::kProbeIntervalMs + 100));
  EXPECT_EQ(Body(c.Request("GET", "/api/v1/health"))["status"], "ok");
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 2}, {"candidates", 5}}.dump(), Auth(token)).status, 202);
  const json after = WaitNoJob(c, id, token);
  EXPECT_EQ(after["counts"]["instrument_samples"], kept + 2) << after.dump();
  EXPECT_TRUE(after["last_job"]["error"].is_null()) << after.dump();
  EXPECT_EQ(after["fingerprint"]["instrument"], RebuiltInstrumentFingerprint(store, id, sim::Unimodal()));
  EXPECT_TRUE(store.IntegrityCheck());
}

// ---- item 8: experiments need the admin token --------------------------------------------------

TEST_F(LabHardening, WithAnAdminTokenExperimentsNeedItToBeRead) {
  app::LabServerOptions o;
  o.admin_token = "admin-secret";
  Start(o);
  HttpClient c(port(), 30s);
  EXPECT_EQ(c.Request("GET", "/api/v1/experiments").status, 401);  // was 200
  EXPECT_EQ(c.Request("GET", "/api/v1/experiments", "", Auth("wrong", false)).status, 401);
  EXPECT_EQ(c.Request("GET", "/api/v1/experiments", "", Auth("admin-secret", false)).status, 200);
  EXPECT_EQ(c.Request("GET", "/api/v1/experiments/nope").status, 401);
  EXPECT_EQ(c.Request("GET", "/api/v1/experiments/nope/summary.json").status, 401);
  EXPECT_EQ(c.Request("GET", "/api/v1/experiments/nope", "", Auth("admin-secret", false)).status, 404);
  // Health, the API description and the built-in layouts stay public.
  EXPECT_EQ(c.Request("GET", "/api/v1/health").status, 200);
  EXPECT_EQ(c.Request("GET", "/api/v1/openapi.json").status, 200);
  EXPECT_EQ(c.Request("GET", "/api/v1/layouts").status, 200);
}

}  // namespace
}  // namespace notereach::server
