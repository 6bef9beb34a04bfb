#include "app/lab_server.h"

#include <gtest/gtest.h>

#include <set>

#include "lab_demo_util.h"
#include "lab_test_util.h"
#include "notereach/lab/instrument.h"
#include "notereach/server/json_codec.h"
#include "notereach/sim/keyboard.h"
#include "store/store.h"

namespace notereach::server {
namespace {

using namespace testing;
using namespace std::chrono_literals;

class LabServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = TempDir("lab");
    server_ = std::make_unique<InProcessServer>(dir_);
  }
  void TearDown() override {
    server_.reset();
    std::filesystem::remove_all(dir_);
  }
  std::uint16_t port() const { return server_->port(); }
  json NewSession(HttpClient& c, bool demonstrate = true) {
    json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 3}, {"realtime", false}});
    if (demonstrate) {
      const HttpResult d = Demonstrate(c, s["id"], s["token"], kSequence);
      EXPECT_EQ(d.status, 200) << d.body;
    }
    return s;
  }
  std::filesystem::path dir_;
  std::unique_ptr<InProcessServer> server_;
};

// Reads WebSocket messages until `until` returns true for one (or the timeout); checks each
// against the documented schema.
std::vector<json> Follow(WsClient& ws, const std::function<bool(const json&)>& until, std::chrono::seconds timeout) {
  std::vector<json> out;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const auto r = ws.Read(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
    if (!r.ok) break;
    json m = json::parse(r.text);
    EXPECT_EQ(MessageMismatch(m), "") << r.text.substr(0, 300);
    out.push_back(m);
    if (until(m)) break;
  }
  return out;
}

bool JobFinished(const json& m) { return m["type"] == "progress" && m.value("finished", false); }

TEST_F(LabServerTest, FullTeachingFlowOverRestAndWebSocket) {
  HttpClient c(port());
  const json health = Body(c.Request("GET", "/api/v1/health"));
  EXPECT_EQ(ComponentMismatch("Health", health), "");

  const json s = CreateSession(c, {{"layout", "unimodal"}, {"timbre", "guitar"}, {"seed", 5}, {"realtime", false}});
  EXPECT_EQ(ComponentMismatch("SessionCreated", s), "");
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  EXPECT_GE(token.size(), 22u);  // ≥ 128 bits in base64url

  WsClient ws(30s);
  ASSERT_FALSE(ws.Connect(port(), base + "/stream?token=" + token));
  const auto hello = ws.Read();
  ASSERT_TRUE(hello.ok);
  const json h = json::parse(hello.text);
  EXPECT_EQ(h["type"], "hello");
  EXPECT_EQ(MessageMismatch(h), "");
  EXPECT_EQ(h["instance"], health["instance"]);

  const HttpResult demo = Demonstrate(c, id, token, kSequence);
  ASSERT_EQ(demo.status, 200) << demo.body;
  const auto heard = Follow(ws, JobFinished, Patient(60s));  // the demonstrate job's messages
  ASSERT_FALSE(heard.empty());
  EXPECT_EQ(heard.back()["job"], "demonstrate");
  EXPECT_EQ(heard.back()["phase"], "demonstrated");
  const json d = Body(demo);
  EXPECT_EQ(ComponentMismatch("Demonstration", d), "");
  ASSERT_EQ(d["goals"].size(), 4u);
  EXPECT_EQ(d["pairs"].back(), json::array({3, 0}));
  const HttpResult wav = c.Request("GET", base + "/demonstration.wav", "", Auth(token, false));
  EXPECT_EQ(wav.status, 200);
  EXPECT_EQ(wav.header("content-type"), "audio/wav");
  EXPECT_EQ(wav.body.substr(0, 4), "RIFF");

  // Explore 60 samples (with 30 and the clamped weights of issue 12 the robot of this world did not
  // yet know a goal under its hand, and imitation rightly had no attempt); every sample message
  // arrives after it is stored.
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"strategy", "prior"}, {"samples", 60}, {"candidates", 60}}.dump(),
                      Auth(token)).status, 202);
  auto messages = Follow(ws, JobFinished, Patient(120s));
  std::set<std::string> types;
  std::vector<std::int64_t> seqs;
  for (const json& m : messages) {
    types.insert(m["type"]);
    if (m["type"] == "sample") seqs.push_back(m["seq"]);
  }
  for (const char* t : {"event", "sample", "candidates", "metrics", "progress", "state"}) EXPECT_TRUE(types.count(t)) << t;
  ASSERT_EQ(seqs.size(), 60u);
  for (std::size_t i = 0; i < seqs.size(); ++i) EXPECT_EQ(seqs[i], static_cast<std::int64_t>(i + 1));
  json session = WaitIdle(c, id, token);
  EXPECT_EQ(ComponentMismatch("Session", session), "");
  EXPECT_EQ(session["counts"]["instrument_samples"], 60);

  const json page = Body(c.Request("GET", base + "/samples?cursor=10&limit=5", "", Auth(token, false)));
  ASSERT_EQ(page["samples"].size(), 5u);
  EXPECT_EQ(page["samples"][0]["seq"], 11);
  EXPECT_EQ(page["next_cursor"], 15);
  for (const json& smp : page["samples"]) {
    EXPECT_EQ(ComponentMismatch("InstrumentSample", smp), "");
    // A note during which a reach was on its way past the onset made no decision (reach-ahead).
    if (smp.value("chosen", json()).is_null()) continue;
    // The candidates of each decision are kept for replay (60 scored, all shown), with the chosen one.
    ASSERT_TRUE(smp.contains("candidates")) << smp.dump();
    EXPECT_EQ(smp["candidates"].size(), 60u);
    // The chosen one is among them (where the touch landed is not: the reach is imperfect).
    EXPECT_TRUE(std::find(smp["candidates"].begin(), smp["candidates"].end(), smp["chosen"]) != smp["candidates"].end())
        << smp["chosen"];
    EXPECT_EQ(smp["scored"], 60);
    // The arm at this touch, base to fingertip: four points, the last the touch itself.
    ASSERT_EQ(smp["links"].size(), 4u) << smp.dump();
    EXPECT_NEAR(smp["links"][3][0].get<double>(), smp["x"].get<double>(), 1e-4);
    EXPECT_NEAR(smp["links"][3][1].get<double>(), smp["y"].get<double>(), 1e-4);
    // The wrist is a hand's length from the fingertip, as the stream's state says of the live arm.
    const double hand = std::hypot(smp["links"][3][0].get<double>() - smp["links"][2][0].get<double>(),
                                   smp["links"][3][1].get<double>() - smp["links"][2][1].get<double>());
    EXPECT_GT(hand, 0.0);
    EXPECT_LT(hand, 0.3);
  }
  // The job's first touch was where the arm already was: no decision aimed at it.
  const json first = Body(c.Request("GET", base + "/samples?cursor=0&limit=1", "", Auth(token, false)));
  EXPECT_FALSE(first["samples"][0].contains("candidates")) << first.dump();
  EXPECT_FALSE(first["samples"][0].contains("links")) << first.dump();
  const json curves = Body(c.Request("GET", base + "/curves", "", Auth(token, false)));
  EXPECT_EQ(ComponentMismatch("Curves", curves), "");
  EXPECT_EQ(curves["points"].size(), 60u);
  const json draws = CurrentGoalSamples(c, id, token, 1, 50);
  EXPECT_EQ(draws["positions"].size(), 50u);

  // Body learning, 20 reaches.
  ASSERT_EQ(c.Request("POST", base + "/body", json{{"reaches", 20}}.dump(), Auth(token)).status, 202);
  messages = Follow(ws, JobFinished, Patient(120s));
  int body_samples = 0;
  for (const json& m : messages) body_samples += m["type"] == "sample" && m["kind"] == "body";
  EXPECT_EQ(body_samples, 20);
  WaitIdle(c, id, token);
  const json bodies = Body(c.Request("GET", base + "/body-samples?limit=100", "", Auth(token, false)));
  ASSERT_EQ(bodies["samples"].size(), 20u);
  EXPECT_EQ(ComponentMismatch("BodySample", bodies["samples"][0]), "");

  // Imitation, 2 repetitions of the 4 pairs.
  ASSERT_EQ(c.Request("POST", base + "/imitate", json{{"repetitions", 2}, {"use_body_model", true}}.dump(), Auth(token)).status, 202);
  messages = Follow(ws, JobFinished, Patient(120s));
  int trials = 0;
  for (const json& m : messages) trials += m["type"] == "sample" && m["kind"] == "trial";
  EXPECT_EQ(trials, 8);
  WaitIdle(c, id, token);
  // What the robot played, audible: the latest repetition's trials rendered off the I/O threads.
  HttpResult played;
  for (int i = 0; i < 100; ++i) {
    played = c.Request("GET", base + "/trials.wav", "", Auth(token, false));
    if (played.status != 202) break;
    EXPECT_EQ(played.header("retry-after"), "1");
    std::this_thread::sleep_for(50ms);
  }
  ASSERT_EQ(played.status, 200) << played.body.substr(0, 300);
  EXPECT_EQ(played.header("content-type"), "audio/wav");
  EXPECT_EQ(played.body.substr(0, 4), "RIFF");
  const json all_trials = Body(c.Request("GET", base + "/trials?limit=100", "", Auth(token, false)));
  for (const json& t : all_trials["trials"]) EXPECT_EQ(ComponentMismatch("Trial", t), "");
  // One trial from the start: its first note and its reached one, at least time_available_s long.
  for (int i = 0; i < 100; ++i) {
    played = c.Request("GET", base + "/trials.wav?from=1&count=1", "", Auth(token, false));
    if (played.status != 202) break;
    std::this_thread::sleep_for(50ms);
  }
  ASSERT_EQ(played.status, 200);
  const double seconds = static_cast<double>(played.body.size() - 44) / 2 / 44100;
  EXPECT_GE(seconds, all_trials["trials"][0]["time_available_s"].get<double>());
  EXPECT_EQ(c.Request("GET", base + "/trials.wav?from=9", "", Auth(token, false)).status, 400);
  EXPECT_EQ(c.Request("GET", base + "/trials.wav?count=65", "", Auth(token, false)).status, 400);

  const HttpResult ev = c.Request("GET", base + "/evaluation", "", Auth(token, false));
  ASSERT_EQ(ev.status, 200) << ev.body;
  const json e = Body(ev);
  EXPECT_EQ(ComponentMismatch("Evaluation", e), "");
  ASSERT_EQ(e["pairs"].size(), 4u);
  int attempts = 0;
  for (const json& p : e["pairs"]) {
    EXPECT_GE(p["estimated_success"].get<double>(), 0.0);
    EXPECT_LE(p["estimated_success"].get<double>(), 1.0);
    attempts += p["attempts"].get<int>();  // a robot lost on the keyboard goes back to goal 1, so pairs vary
    EXPECT_FALSE(p["text"].get<std::string>().empty());
  }
  EXPECT_EQ(attempts, 8);
  // Repetitions as the experiments count them: from goal 1, each pair in turn until one fails
  // (two jobs of 4 attempts: at least one began, at most one per attempt).
  EXPECT_GE(e["sequence"]["repetitions"].get<int>(), 1);
  EXPECT_LE(e["sequence"]["repetitions"].get<int>(), 8);
  // 60 explored, and what the body job's practice heard (it teaches the instrument model too).
  const json now = Body(c.Request("GET", base, "", Auth(token, false)));
  EXPECT_GT(e["samples"].get<int>(), 60);
  EXPECT_EQ(e["samples"], now["counts"]["instrument_samples"]);
  EXPECT_EQ(Body(c.Request("GET", base + "/curves", "", Auth(token, false)))["points"].size(), 60u);
}

// GET /limits publishes what the validators apply, and a page that checks against it can say what
// the server would: the same numbers, the same words (issue 15: the page and the server disagreed).
TEST_F(LabServerTest, LimitsArePublishedAsTheValidatorsApplyThem) {
  HttpClient c(port());
  const json limits = Body(c.Request("GET", "/api/v1/limits"));
  const json& demo = limits["sessions"]["demonstration"];
  const int max_notes = demo["max_notes"], max_samples = limits["sessions"]["explore"]["max_samples"];
  EXPECT_EQ(max_notes, app::SessionLimits{}.max_demonstration_notes);
  EXPECT_EQ(limits["experiments"]["max_samples"], jobs::kMaxSamples);
  EXPECT_EQ(limits["layouts"]["unimodal"]["playable"].size(), 21u);
  EXPECT_EQ(limits["layouts"]["multimodal"]["playable"].size(), 21u);  // two keys per sound
  const json& playable = limits["layouts"]["unimodal"]["playable"];
  EXPECT_NE(std::find(playable.begin(), playable.end(), json{{"note", "C"}, {"duration_s", 0.5}}), playable.end());

  const json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 3}, {"realtime", false}});
  const std::string base = "/api/v1/sessions/" + s["id"].get<std::string>(), token = s["token"];
  const auto detail = [&](const std::string& path, const json& body) {
    const HttpResult r = c.Request("POST", base + path, body.dump(), Auth(token));
    EXPECT_EQ(r.status, 400) << r.body;
    return Body(r).value("detail", std::string());
  };
  std::string many;
  for (int i = 0; i <= max_notes; ++i) many += "C:0.5 ";
  EXPECT_EQ(detail("/demonstration", {{"sequence", many}}), "at most " + std::to_string(max_notes) + " notes");
  EXPECT_EQ(detail("/demonstration", {{"sequence", "C:0.5 C:0.7"}}), "no key of layout 'unimodal' plays C:0.7");
  EXPECT_EQ(detail("/demonstration", {{"sequence", "C#:1"}}), "no key of layout 'unimodal' plays C#:1");
  ASSERT_EQ(demo["max_seconds"], 30);
  EXPECT_EQ(detail("/demonstration", {{"sequence", "C:2 D:2 E:2 F:2 G:2 A:2 B:2 C:2 D:2 E:2 F:2 G:2 A:2 B:2 C:2 D:1"}}),
            "the demonstration lasts 31 s; at most 30 s");
  ASSERT_EQ(Demonstrate(c, s["id"], token, kSequence).status, 200);
  EXPECT_EQ(detail("/explore", {{"samples", max_samples + 1}}),
            "samples: must be an integer in [1, " + std::to_string(max_samples) + "], got " + std::to_string(max_samples + 1));
  EXPECT_EQ(Body(c.Request("POST", "/api/v1/experiments", json{{"name", "strategies"}, {"goals", "C:0.7"}}.dump(),
                           Auth("")))["detail"],
            "goals: no key of layout 'unimodal' plays C:0.7");
}

TEST_F(LabServerTest, OpenApiDescribesEveryRouteAndNothingElse) {
  HttpClient c(port());
  const HttpResult r = c.Request("GET", "/api/v1/openapi.json");
  ASSERT_EQ(r.status, 200);
  const json served = Body(r);
  EXPECT_EQ(served, OpenApi());
  std::set<std::pair<std::string, std::string>> documented, routed;
  for (const auto& [path, ops] : served["paths"].items()) {
    for (const auto& [method, op] : ops.items()) {
      std::string m = method;
      std::transform(m.begin(), m.end(), m.begin(), ::toupper);
      documented.insert({m, path});
      EXPECT_TRUE(op.contains("responses")) << path;
    }
  }
  for (const auto& route : server_->server().routes()) routed.insert(route);
  EXPECT_EQ(documented, routed);
}

TEST_F(LabServerTest, AuthorizationMatrixOfEveryMutatingRoute) {
  HttpClient c(port());
  const json mine = NewSession(c);
  const json other = NewSession(c, false);
  const std::string base = "/api/v1/sessions/" + mine["id"].get<std::string>();
  const std::vector<std::pair<std::string, std::string>> routes = {
      {"POST", base + "/demonstration"}, {"POST", base + "/explore"}, {"POST", base + "/body"},
      {"POST", base + "/imitate"},       {"POST", base + "/stop"},    {"DELETE", base}};
  const std::vector<std::pair<std::string, json>> bodies = {
      {"/demonstration", {{"sequence", kSequence}}}, {"/explore", {{"samples", 1}, {"candidates", 5}}}};
  for (const auto& [method, path] : routes) {
    std::string body = "{}";
    for (const auto& [suffix, b] : bodies) {
      if (path.size() >= suffix.size() && path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0) body = b.dump();
    }
    const HttpResult none = c.Request(method, path, body, Auth(""));
    EXPECT_EQ(none.status, 401) << method << " " << path;
    EXPECT_EQ(none.header("content-type"), "application/problem+json");
    EXPECT_EQ(c.Request(method, path, body, Auth("not-a-token")).status, 401) << path;
    EXPECT_EQ(c.Request(method, path, body, Auth(mine["observer_token"])).status, 403) << path;
    EXPECT_EQ(c.Request(method, path, body, Auth(other["token"])).status, 404) << path;
    EXPECT_EQ(c.Request(method, path, body, Auth(other["observer_token"])).status, 404) << path;
  }
  // The owner may do each (in an order that leaves the session deletable last).
  EXPECT_EQ(Demonstrate(c, mine["id"], mine["token"], kSequence).status, 200);
  EXPECT_EQ(c.Request("POST", base + "/explore", json{{"samples", 3}, {"candidates", 5}}.dump(), Auth(mine["token"])).status, 202);
  WaitIdle(c, mine["id"], mine["token"]);
  EXPECT_EQ(c.Request("POST", base + "/body", json{{"reaches", 2}}.dump(), Auth(mine["token"])).status, 202);
  EXPECT_EQ(c.Request("POST", base + "/stop", "", Auth(mine["token"])).status, 200);
  WaitIdle(c, mine["id"], mine["token"]);
  EXPECT_EQ(c.Request("POST", base + "/imitate", json{{"repetitions", 1}}.dump(), Auth(mine["token"])).status, 202);
  WaitIdle(c, mine["id"], mine["token"]);
  // Observers read.
  EXPECT_EQ(c.Request("GET", base, "", Auth(mine["observer_token"], false)).status, 200);
  EXPECT_EQ(Body(c.Request("GET", base, "", Auth(mine["observer_token"], false)))["role"], "observer");
  EXPECT_EQ(c.Request("GET", base + "/evaluation", "", Auth(mine["observer_token"], false)).status, 200);
  EXPECT_EQ(c.Request("DELETE", base, "", Auth(mine["token"], false)).status, 204);
  EXPECT_EQ(c.Request("GET", base, "", Auth(mine["token"], false)).status, 401);  // its tokens are gone
}

TEST_F(LabServerTest, WebSocketAuthenticationAndObserverIsReadOnly) {
  HttpClient c(port());
  const json s = NewSession(c);
  const std::string stream = "/api/v1/sessions/" + s["id"].get<std::string>() + "/stream";
  {
    WsClient ws(5s);
    EXPECT_TRUE(ws.Connect(port(), stream + "?token=wrong"));
    EXPECT_EQ(ws.refused_status(), 401);
  }
  {
    WsClient ws(5s);
    EXPECT_TRUE(ws.Connect(port(), "/api/v1/sessions/0000000000000000/stream"));
    EXPECT_EQ(ws.refused_status(), 404);
  }
  {  // token in the first message
    WsClient ws(5s);
    ASSERT_FALSE(ws.Connect(port(), stream));
    ASSERT_TRUE(ws.SendText(json{{"type", "auth"}, {"token", s["observer_token"]}}.dump()));
    const auto r = ws.Read();
    ASSERT_TRUE(r.ok);
    EXPECT_EQ(json::parse(r.text)["session"]["role"], "observer");
    ASSERT_TRUE(ws.SendText(R"({"type":"ping"})"));
    EXPECT_EQ(json::parse(ws.Read().text)["type"], "pong");
  }
  {  // a bad first message closes with 1008
    WsClient ws(5s);
    ASSERT_FALSE(ws.Connect(port(), stream));
    ASSERT_TRUE(ws.SendText(R"({"type":"auth","token":"nope"})"));
    const auto r = ws.Read();
    EXPECT_FALSE(r.ok);
  }
}

TEST_F(LabServerTest, RestartRestoresEveryModelFromSnapshotAndReplay) {
  app::LabServerOptions options;
  options.session_limits.snapshot_every = 10;  // snapshots at 10, 20, ...; later samples replayed
  server_.reset();
  server_ = std::make_unique<InProcessServer>(dir_, options);
  HttpClient c(port());
  const json s = NewSession(c);
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 27}, {"candidates", 40}}.dump(), Auth(token)).status, 202);
  WaitIdle(c, id, token);
  ASSERT_EQ(c.Request("POST", base + "/body", json{{"reaches", 13}}.dump(), Auth(token)).status, 202);
  const json before = WaitIdle(c, id, token);
  // 27 explored and those practice heard (it learns the instrument model from them).
  const int instrument_samples = before["counts"]["instrument_samples"].get<int>();
  ASSERT_GT(instrument_samples, 27);
  ASSERT_EQ(before["counts"]["body_samples"], 13);
  const HttpResult evaluation_before = c.Request("GET", base + "/evaluation", "", Auth(token, false));
  ASSERT_EQ(evaluation_before.status, 200) << evaluation_before.body;
  EXPECT_EQ(Body(evaluation_before)["trials"], 0);

  server_->Stop();
  server_ = std::make_unique<InProcessServer>(dir_, options);  // same database
  HttpClient c2(server_->port());
  const json after = Body(c2.Request("GET", base, "", Auth(token, false)));
  EXPECT_EQ(after["fingerprint"], before["fingerprint"]);
  EXPECT_EQ(after["counts"], before["counts"]);
  EXPECT_EQ(Body(c2.Request("GET", base + "/curves", "", Auth(token, false)))["points"].size(), 27u);
  // The evaluation stored at the body job's end is served again (the models are the same).
  EXPECT_EQ(Body(c2.Request("GET", base + "/evaluation", "", Auth(token, false))), Body(evaluation_before));

  // The same fingerprint from the stored samples alone, without any snapshot.
  auto store = store::Store::Open(dir_ / "lab.db");
  EXPECT_EQ(after["fingerprint"]["instrument"], RebuiltInstrumentFingerprint(*store, id, sim::Unimodal()));
  ASSERT_TRUE(store->LatestSnapshot(id, "instrument"));
  EXPECT_EQ(store->LatestSnapshot(id, "instrument")->at_seq, instrument_samples / 10 * 10);
  ASSERT_TRUE(store->LatestSnapshot(id, "body"));
  EXPECT_EQ(store->LatestSnapshot(id, "body")->at_seq, 10);
}

// A restart in the middle of an exploration: the session says how far the job got and gives the
// request that does the rest (issue 15: an interrupted job vanished, the page showed "idle").
TEST_F(LabServerTest, ARestartDuringAJobReportsHowFarItGotAndHowToResume) {
  HttpClient c(port());
  json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 3}, {"realtime", true}});
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  ASSERT_EQ(Demonstrate(c, id, token, kSequence).status, 200);
  const json request = {{"strategy", "random"}, {"samples", 300}, {"candidates", 20}};
  ASSERT_EQ(c.Request("POST", base + "/explore", request.dump(), Auth(token)).status, 202);
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (Body(c.Request("GET", base, "", Auth(token, false)))["counts"]["instrument_samples"].get<int>() < 3 &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(100ms);
  }
  server_->Stop();
  server_ = std::make_unique<InProcessServer>(dir_);  // same database
  HttpClient c2(server_->port());
  const json after = Body(c2.Request("GET", base, "", Auth(token, false)));
  EXPECT_EQ(ComponentMismatch("Session", after), "");
  EXPECT_EQ(after["phase"], "idle");
  EXPECT_EQ(after["interrupted"], true);
  const json& job = after["interrupted_job"];
  const int done = after["counts"]["instrument_samples"];
  ASSERT_GE(done, 3);
  ASSERT_LT(done, 300);
  EXPECT_EQ(job["kind"], "explore") << after.dump();
  EXPECT_EQ(job["done"], done);
  EXPECT_EQ(job["total"], 300);
  EXPECT_EQ(job["resume"]["path"], "explore");
  EXPECT_EQ(job["resume"]["request"],
            (json{{"strategy", "random"}, {"samples", 300 - done}, {"candidates", 20}, {"stop_on_plateau", false}}));
  // The resume request is what it says: the rest of the job.
  json rest = job["resume"]["request"];
  rest["samples"] = 2;  // not the whole rest: this test does not need 300 samples
  const HttpResult resumed = c2.Request("POST", base + "/" + job["resume"]["path"].get<std::string>(), rest.dump(), Auth(token));
  EXPECT_EQ(resumed.status, 202) << resumed.body;
  const json idle = WaitIdle(c2, id, token);
  EXPECT_EQ(idle["counts"]["instrument_samples"], done + 2);
  EXPECT_EQ(idle["interrupted"], false);
  EXPECT_TRUE(idle["interrupted_job"].is_null());
  EXPECT_EQ(idle["last_job"]["done"], 2);
  EXPECT_EQ(idle["last_job"]["total"], 2);
}

// ≥ 100 malformed requests: each gets the right 4xx as problem+json, the server stays healthy and
// the database is unchanged.
TEST_F(LabServerTest, MalformedRequestCorpusIsRefusedAndChangesNothing) {
  HttpClient c(port());
  const json s = NewSession(c);
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  auto store = store::Store::Open(dir_ / "lab.db");
  const std::string digest = store->ContentDigest();

  struct Case {
    std::string method, target, body;
    int status;
    Headers headers;
  };
  std::vector<Case> cases;
  const Headers owner = Auth(token);
  auto add = [&](std::string method, std::string target, std::string body, int status, Headers h) {
    cases.push_back({std::move(method), std::move(target), std::move(body), status, std::move(h)});
  };
  // Session creation: bad JSON, wrong types, unknown values.
  for (const char* b : {"{", "[]", "null", "42", "\"x\"", "{\"layout\":", "{} trailing", "{\"layout\":\"unimodal\",}",
                        "{\"layout\":\"piano\"}", "{\"layout\":3}", "{\"layout\":{}}", "{\"layout\":{\"keys\":[]}}",
                        "{\"timbre\":\"kazoo\"}", "{\"timbre\":1}", "{\"seed\":-1}", "{\"seed\":1.5}", "{\"seed\":\"1\"}",
                        "{\"seed\":1e300}", "{\"seed\":99999999999999999999999}", "{\"realtime\":\"yes\"}", "{\"colour\":1}",
                        "{\"layout\":\"\\ud800\"}", "\xff\xfe{}", "{\"layout\":\"uni\xc3\x28modal\"}", "{\"a\":\"\xed\xa0\x80\"}"}) {
    add("POST", "/api/v1/sessions", b, 400, Auth(""));
  }
  add("POST", "/api/v1/sessions", std::string(70, '[') + std::string(70, ']'), 400, Auth(""));
  add("POST", "/api/v1/sessions", std::string(100000, '['), 413, Auth(""));
  add("POST", "/api/v1/sessions", "{\"seed\":1}", 415, {{"Content-Type", "text/plain"}});
  add("POST", "/api/v1/sessions", "seed=1", 415, {{"Content-Type", "application/x-www-form-urlencoded"}});
  // Demonstrations.
  for (const char* b : {"{}", "{\"sequence\":1}", "{\"sequence\":\"\"}", "{\"sequence\":\"H:0.5\"}", "{\"sequence\":\"C:-1\"}",
                        "{\"sequence\":\"C:0\"}", "{\"sequence\":\"C:nan\"}", "{\"sequence\":\"C:inf\"}", "{\"sequence\":\"C:0.5 X\"}",
                        "{\"sequence\":\"C:0.5\",\"notes\":[]}", "{\"notes\":[]}", "{\"notes\":{}}", "{\"notes\":[1]}",
                        "{\"notes\":[{\"note\":\"C\"}]}", "{\"notes\":[{\"note\":\"C\",\"duration\":\"1\"}]}",
                        "{\"notes\":[{\"note\":\"Q\",\"duration\":0.5}]}", "{\"notes\":[{\"note\":\"C\",\"duration\":-0.5}]}",
                        "{\"notes\":[{\"note\":\"C\",\"duration\":1e308}]}", "{\"notes\":[{\"note\":\"C\",\"duration\":0.5,\"x\":1}]}",
                        "{\"sequence\":\"C:0.7\"}", "{\"sequence\":\"C#:0.5\"}", "{\"tempo\":1}", "{\"sequence\":[\"C:0.5\"]}"}) {
    add("POST", base + "/demonstration", b, 400, owner);
  }
  add("POST", base + "/demonstration", "{\"sequence\":\"" + std::string(5000, 'C') + "\"}", 400, owner);
  // Jobs.
  for (const char* b : {"{\"samples\":0}", "{\"samples\":-5}", "{\"samples\":1e9}", "{\"samples\":\"10\"}", "{\"samples\":2.5}",
                        "{\"strategy\":\"greedy\"}", "{\"strategy\":1}", "{\"budget_ms\":0}", "{\"budget_ms\":-1}",
                        "{\"budget_ms\":1e12}", "{\"budget_ms\":\"fast\"}", "{\"candidates\":0}", "{\"candidates\":10,\"budget_ms\":5}",
                        "{\"stop_on_plateau\":1}", "{\"speed\":2}", "[1,2]", "{\"samples\":null}"}) {
    add("POST", base + "/explore", b, 400, owner);
  }
  for (const char* b : {"{\"reaches\":0}", "{\"reaches\":100000}", "{\"reaches\":\"a\"}", "{\"reach\":1}", "{\"reaches\":1.5}"}) {
    add("POST", base + "/body", b, 400, owner);
  }
  for (const char* b : {"{\"repetitions\":0}", "{\"repetitions\":-1}", "{\"use_body_model\":\"yes\"}", "{\"repeat\":2}"}) {
    add("POST", base + "/imitate", b, 400, owner);
  }
  add("POST", base + "/stop", "{\"now\":true}", 400, owner);
  // Queries.
  for (const char* q : {"?goal=-1", "?goal=abc", "?goal=99", "?n=0", "?n=100000", "?n=1e3", "?goal=1&n=-3", "?goal=%zz"}) {
    add("GET", base + "/model/instrument/samples" + std::string(q), "", 400, Auth(token, false));
  }
  for (const char* q : {"?cursor=-1", "?limit=0", "?limit=100000", "?cursor=x", "?limit=5.5"}) {
    add("GET", base + "/samples" + std::string(q), "", 400, Auth(token, false));
  }
  // Unknown things and methods.
  add("GET", "/api/v1/nothing", "", 404, {});
  add("GET", "/api/v1/sessions/ffffffffffffffff", "", 401, {});
  add("GET", "/api/v1/sessions/ffffffffffffffff", "", 404, Auth(token, false));
  add("PUT", base, "{}", 405, owner);
  add("PATCH", "/api/v1/health", "{}", 405, {});
  add("GET", "/api/v1/experiments/0123456789abcdef", "", 404, {});
  add("GET", "/api/v1/experiments/x/results.csv", "", 404, {});
  // Bad tokens.
  add("POST", base + "/explore", "{}", 400, {{"Authorization", "Bearer \x01\x02"}});  // not HTTP: bad header value
  for (const char* t : {"Bearer", "Bearer ", "Basic dXNlcjpwYXNz", "bearer " , "Token abc"}) {
    add("POST", base + "/explore", "{}", 401, {{"Authorization", t}, {"Content-Type", "application/json"}});
  }
  add("POST", base + "/explore", "{}", 401, Auth(std::string(4000, 'a')));
  // Experiments.
  for (const char* b : {"{}", "{\"name\":\"dance\"}", "{\"name\":1}", "{\"name\":\"strategies\",\"runs\":0}",
                        "{\"name\":\"strategies\",\"runs\":1e9}", "{\"name\":\"strategies\",\"layout\":\"piano\"}",
                        "{\"name\":\"body\",\"goals\":\"Z:1\"}", "{\"name\":\"body\",\"colour\":1}"}) {
    add("POST", "/api/v1/experiments", b, 400, Auth(""));
  }
  // Static files: no escape from the web root.
  for (const char* t : {"/../etc/passwd", "/%2e%2e/etc/passwd", "/..%2fetc%2fpasswd", "/%2e%2e%2f%2e%2e%2fetc/passwd",
                        "/web/..%5c..%5cetc%5cpasswd", "/%00index.html", "/nonexistent.js", "/%c0%ae%c0%ae/etc/passwd"}) {
    cases.push_back({"GET", t, "", 0, {}});  // 400 or 404
  }
  ASSERT_GE(cases.size(), 100u);
  std::cout << cases.size() << " malformed requests\n";
  for (const Case& k : cases) {
    HttpClient fresh(port());
    const HttpResult r = fresh.Request(k.method, k.target, k.body, k.headers);
    if (k.status == 0) {
      EXPECT_TRUE(r.status == 400 || r.status == 404) << k.target << " → " << r.status;
    } else {
      EXPECT_EQ(r.status, k.status) << k.method << " " << k.target << " " << k.body.substr(0, 80) << " → " << r.body.substr(0, 200);
    }
    EXPECT_EQ(r.header("content-type"), "application/problem+json") << k.target << " " << k.body.substr(0, 60);
    const json p = Body(r);
    EXPECT_EQ(ComponentMismatch("Problem", p), "") << r.body.substr(0, 200);
    EXPECT_EQ(r.body.find("root:"), std::string::npos);
  }
  EXPECT_EQ(c.Request("GET", "/api/v1/health").status, 200);
  EXPECT_EQ(store->ContentDigest(), digest);
  EXPECT_TRUE(store->IntegrityCheck());
}

TEST_F(LabServerTest, ConflictsAreReportedNotQueued) {
  HttpClient c(port());
  const json s = NewSession(c, false);
  const std::string base = "/api/v1/sessions/" + s["id"].get<std::string>();
  EXPECT_EQ(c.Request("POST", base + "/explore", "{}", Auth(s["token"])).status, 409);  // no demonstration
  EXPECT_EQ(c.Request("GET", base + "/evaluation", "", Auth(s["token"], false)).status, 409);
  ASSERT_EQ(Demonstrate(c, s["id"], s["token"], kSequence).status, 200);
  EXPECT_EQ(c.Request("POST", base + "/imitate", "{}", Auth(s["token"])).status, 409);  // nothing explored
  ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 500}, {"candidates", 20}}.dump(), Auth(s["token"])).status, 202);
  EXPECT_EQ(c.Request("POST", base + "/body", "{}", Auth(s["token"])).status, 409);
  EXPECT_EQ(c.Request("POST", base + "/demonstration", json{{"sequence", kSequence}}.dump(), Auth(s["token"])).status, 409);
  EXPECT_EQ(c.Request("POST", base + "/stop", "", Auth(s["token"])).status, 200);
  const json idle = WaitIdle(c, s["id"], s["token"], 30s);
  EXPECT_EQ(idle["phase"], "idle");
  EXPECT_LT(idle["counts"]["instrument_samples"].get<int>(), 500);
}

}  // namespace
}  // namespace notereach::server
