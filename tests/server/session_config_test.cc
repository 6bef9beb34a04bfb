// A session's configuration (app/session_records.h): how the robot hears is part of it, so that a
// session stored by an older binary and resumed by this one keeps hearing as its goals and its
// model were heard (issue 12's sixth round changed the defaults).

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "app/session_records.h"
#include "codec/run_results.h"
#include "lab_demo_util.h"
#include "lab_test_util.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/teaching_run.h"
#include "store/store.h"
#include "store/tokens.h"

namespace notereach::server::app {
namespace {

using json = nlohmann::json;
using namespace ::notereach::server::testing;

TEST(SessionConfig, ARequestHearsWithTheLabsDefaults) {
  const SessionConfig c = DecodeConfig(json{{"seed", 4}});
  EXPECT_EQ(c.frames_inside, sim::PerceptionOptions{}.frames_inside);
  EXPECT_EQ(c.pooling, lab::BofOptions{}.pooling);
  EXPECT_TRUE(c.frames_inside);
  EXPECT_EQ(c.pooling, lab::Pooling::kHeld);
}

TEST(SessionConfig, AStoredSessionFromBeforeTheSixthRoundHearsAsItDidThen) {
  // What EncodeConfig wrote before the perception fields existed.
  const SessionConfig c =
      DecodeConfig(json{{"layout", "unimodal"}, {"timbre", "guitar"}, {"seed", 4}, {"realtime", true}, {"run", 0}},
                   /*stored=*/true);
  EXPECT_FALSE(c.frames_inside);
  EXPECT_EQ(c.pooling, lab::Pooling::kMax);
}

// A practice forecast keeps the state the robot decided in (issue 13, fifth round); one stored
// before it reads back without a state, which the self-evaluation then draws from its models.
TEST(SessionRecords, AForecastRoundTripsWithTheStateItWasMadeIn) {
  lab::SuccessForecast f{2, 0.75, true, true, true};
  f.after_rehearsal = true;
  f.start_K = Eigen::Vector2d(0.1234, 0.0567);
  f.deadline_s = 0.42;
  f.movement_time_s = 0.6;
  f.played_oracle = sim::Sound{"F", 0.5};
  const lab::SuccessForecast back = DecodeForecast(EncodeForecast(f));
  EXPECT_EQ(back.goal, 2);
  EXPECT_EQ(back.estimated, 0.75);
  EXPECT_TRUE(back.heard_goal && back.rehearsal && back.from_previous_goal && back.after_rehearsal);
  EXPECT_EQ(back.start_K, f.start_K);
  EXPECT_EQ(back.deadline_s, 0.42);
  EXPECT_EQ(back.movement_time_s, 0.6);
  EXPECT_EQ(back.played_oracle, f.played_oracle);
  const lab::SuccessForecast old =
      DecodeForecast(json{{"goal", 1}, {"estimated", 0.5}, {"heard_goal", false}, {"after_rehearsal", true}});
  EXPECT_EQ(old.deadline_s, 0.0);
  EXPECT_EQ(old.start_K, Eigen::Vector2d::Zero());
  EXPECT_EQ(old.movement_time_s, 0.0);
  EXPECT_TRUE(old.after_rehearsal && !old.rehearsal);
  EXPECT_THROW(DecodeForecast(json{{"goal", 1}, {"estimated", 0.5}, {"heard_goal", false}, {"start", {0.1}}}),
               std::exception);
}

// A stored residual keeps the error observed (BodyModelOptions::deadline_residual_current needs
// it); one stored before it (8 numbers) reads back with the observed error unknown.
TEST(SessionRecords, ADeadlineResidualKeepsItsObservedErrorAndAnOldOneReadsWithout) {
  engine::DeadlineResidual r{{0.1, 0.02}, {0.15, 0.03}, 0.4, 0.45, {0.003, -0.001}};
  r.observed = Eigen::Vector2d(0.012, -0.004);
  const std::vector<engine::DeadlineResidual> back = records::ResidualsFrom(records::ResidualsJson({r}));
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].observed, r.observed);
  EXPECT_EQ(back[0].error, r.error);
  const std::vector<engine::DeadlineResidual> old =
      records::ResidualsFrom(json::array({json::array({0.1, 0.02, 0.15, 0.03, 0.4, 0.45, 0.003, -0.001})}));
  ASSERT_EQ(old.size(), 1u);
  EXPECT_FALSE(old[0].observed.allFinite());
  engine::DeadlineResidual unknown = old[0];
  EXPECT_EQ(records::ResidualsJson({unknown})[0].size(), 8u);  // NaN is never written as a number
  EXPECT_THROW(records::ResidualsFrom(json::array({json::array({0.1, 0.02, 0.15, 0.03, 0.4, 0.45, 0.003, -0.001, 0.2})})),
               std::runtime_error);
}

TEST(SessionConfig, EveryPerceptionRoundTripsThroughTheStore) {
  for (const bool inside : {true, false}) {
    for (const lab::Pooling pooling : {lab::Pooling::kHeld, lab::Pooling::kMax}) {
      SessionConfig c = DecodeConfig(json{{"seed", 9}, {"run", 2}});
      c.frames_inside = inside;
      c.pooling = pooling;
      const json stored = EncodeConfig(c);
      for (const bool as_stored : {true, false}) {
        const SessionConfig back = DecodeConfig(stored, as_stored);
        EXPECT_EQ(back.frames_inside, inside) << stored.dump();
        EXPECT_EQ(back.pooling, pooling) << stored.dump();
        EXPECT_EQ(back.world_seed(), c.world_seed());
        EXPECT_EQ(EncodeConfig(back), stored);
      }
    }
  }
}

TEST(SessionConfig, ARequestMayAskForTheAblationsByName) {
  const SessionConfig c = DecodeConfig(json{{"event_frames", "centred"}, {"pooling", "max"}});
  EXPECT_FALSE(c.frames_inside);
  EXPECT_EQ(c.pooling, lab::Pooling::kMax);
}

TEST(SessionConfig, BadPerceptionFieldsAreRefusedByName) {
  const std::vector<std::pair<json, std::string>> cases = {
      {json{{"event_frames", "middle"}}, "event_frames"},
      {json{{"event_frames", true}}, "event_frames"},
      {json{{"pooling", "mean"}}, "pooling"},
      {json{{"pooling", 1}}, "pooling"},
      {json{{"pooling", nullptr}}, "pooling"},
  };
  for (const auto& [body, field] : cases) {
    try {
      DecodeConfig(body);
      ADD_FAILURE() << body.dump() << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
}

// Through the server: a session row written before the perception fields is served (and would be
// resumed) with the old perception, and a new session says the new one.
TEST(SessionConfig, TheServerSaysHowEachSessionHears) {
  const std::filesystem::path dir = TempDir("session-config");
  const std::string token = "old-session-token-0123456789abcdef";
  {
    auto store = store::Store::Open(dir / "lab.db");
    store::SessionRow row;
    row.id = "00000000000000aa";
    row.config_json = R"({"layout":"unimodal","timbre":"guitar","seed":7,"realtime":false,"run":0})";
    row.token_hash = store::HashToken(token);
    row.observer_hash = store::HashToken(token + "-observer");
    row.phase = "created";
    store->CreateSession(row);
  }
  InProcessServer server(dir);
  HttpClient c(server.port());
  const json old = Body(c.Request("GET", "/api/v1/sessions/00000000000000aa", "", Auth(token, false)));
  EXPECT_EQ(old["event_frames"], "centred") << old.dump();
  EXPECT_EQ(old["pooling"], "max");
  const json created = CreateSession(c, {{"seed", 7}, {"realtime", false}});
  const json now = Body(c.Request("GET", "/api/v1/sessions/" + created["id"].get<std::string>(), "",
                                  Auth(created["token"], false)));
  EXPECT_EQ(now["event_frames"], "inside");
  EXPECT_EQ(now["pooling"], "held");
  EXPECT_EQ(ComponentMismatch("Session", now), "");

  // And it hears that way: the old session's demonstration gives the goals a lab run with the old
  // perception hears, not those of today's.
  const std::string sequence = "C:0.5 F:0.5 D:0.5 E:1";
  ASSERT_EQ(Demonstrate(c, "00000000000000aa", token, sequence).status, 200);
  server.Stop();
  auto store = store::Store::Open(dir / "lab.db");
  const auto demo = store->GetDemonstration("00000000000000aa");
  ASSERT_TRUE(demo);
  const json stored = json::parse(demo->goals_json).at("goals");
  const auto lab_goals = [&](bool frames_inside, lab::Pooling pooling) {
    lab::TeachingRunOptions o;
    o.world.seed = lab::RunSeed(7, 0);
    o.world.perception.frames_inside = frames_inside;
    o.world.bof.pooling = pooling;
    lab::TeachingRun run(o);
    run.Demonstrate(sim::ParseSequence(sequence));
    return run.instrument().goals();
  };
  const auto distance = [&](const std::vector<Eigen::VectorXd>& goals) {
    double d = 0;
    for (std::size_t i = 0; i < goals.size(); ++i) d = std::max(d, (records::ToVec(stored.at(i)) - goals[i]).norm());
    return d;
  };
  ASSERT_EQ(stored.size(), 4u);
  EXPECT_LT(distance(lab_goals(false, lab::Pooling::kMax)), 1e-9);
  EXPECT_GT(distance(lab_goals(true, lab::Pooling::kHeld)), 1e-3);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace notereach::server::app
