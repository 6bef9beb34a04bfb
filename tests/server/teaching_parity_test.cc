// Issue 13: a teaching session and `experiment calibration` are one code path (lab::TeachingRun).
// A session created over REST with default settings and the seed of an experiment's run 0, taken
// through the same steps, announces the same self-evaluation as the experiment measured.

#include <gtest/gtest.h>

#include "app/lab_server.h"
#include "lab_demo_util.h"
#include "lab_test_util.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/teaching_run.h"

namespace notereach::server {
namespace {

using namespace testing;

constexpr int kSamples = 25, kReaches = 25;

lab::ImitationExperimentOptions Calibration(std::uint64_t seed, const std::string& goals) {
  lab::ImitationExperimentOptions o;  // `experiment calibration` but for the sizes
  o.common.runs = 1;
  o.common.jobs = 1;
  o.common.seed = seed;
  o.common.layout = sim::Multimodal();
  o.common.goals = goals;
  o.common.samples = kSamples;
  o.body_reaches = kReaches;
  o.imitation.attempts = 1;
  return o;
}

std::string Hex(std::uint64_t v) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(v));
  return hex;
}

// The experiment's run 0 step by step: the model fingerprints after exploring and after practice.
struct Steps {
  std::string explored, practised_instrument, practised_body;
};
Steps ExperimentSteps(std::uint64_t seed, const std::string& goals) {
  const lab::ImitationExperimentOptions o = Calibration(seed, goals);
  lab::TeachingRun run(lab::TeachingOptions(o, 0));
  run.Demonstrate(sim::ParseSequence(goals));
  run.Explore(kSamples, lab::ExploreSettings{}, false);
  Steps s;
  s.explored = Hex(run.instrument().model().Fingerprint());
  run.Practise(kReaches);
  s.practised_instrument = Hex(run.instrument().model().Fingerprint());
  s.practised_body = Hex(run.body().Fingerprint());
  return s;
}

json SessionEvaluation(std::uint16_t port, std::uint64_t seed, const std::string& goals) {
  HttpClient c(port);
  const json s = CreateSession(c, {{"layout", "multimodal"}, {"seed", seed}, {"realtime", false}});
  const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
  EXPECT_EQ(Demonstrate(c, id, token, goals).status, 200);
  EXPECT_EQ(c.Request("POST", base + "/explore", json{{"samples", kSamples}}.dump(), Auth(token)).status, 202);
  const json explored = WaitIdle(c, id, token, std::chrono::seconds(600));
  const Steps steps = ExperimentSteps(seed, goals);
  EXPECT_EQ(explored["fingerprint"]["instrument"], steps.explored);
  EXPECT_EQ(c.Request("POST", base + "/body", json{{"reaches", kReaches}}.dump(), Auth(token)).status, 202);
  const json idle = WaitIdle(c, id, token, std::chrono::seconds(600));
  EXPECT_EQ(idle["counts"]["body_samples"], kReaches);
  EXPECT_EQ(idle["world_seed"], lab::RunSeed(seed, 0));
  EXPECT_EQ(idle["fingerprint"]["instrument"], steps.practised_instrument);
  EXPECT_EQ(idle["fingerprint"]["body"], steps.practised_body);
  // The evaluation of the final models: until the job's own one is stored, the route serves the
  // last (of the exploration) with "current": false.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(10);
  while (std::chrono::steady_clock::now() < deadline) {
    const HttpResult e = c.Request("GET", base + "/evaluation", "", Auth(token, false));
    if (e.status == 200) {
      json b = Body(e);
      if (b.value("current", false)) return b;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ADD_FAILURE() << "no current evaluation";
  return {};
}

TEST(TeachingParity, ASessionAnnouncesWhatTheCalibrationExperimentMeasuredForItsRun0) {
  const std::filesystem::path dir = TempDir("parity");
  {
    InProcessServer server(dir);
    for (const auto& [seed, goals] : {std::pair<std::uint64_t, std::string>{2027, "C:0.5 F:0.5 D:0.5 E:1"},
                                      std::pair<std::uint64_t, std::string>{31337, "G:1 D:0.5 A:2"}}) {
      SCOPED_TRACE(goals);
      const lab::ImitationRun run = lab::RunImitationExperiment(Calibration(seed, goals)).at(0);
      const json evaluation = SessionEvaluation(server.port(), seed, goals);
      ASSERT_EQ(evaluation["pairs"].size(), run.self.pairs.size());
      for (std::size_t i = 0; i < run.self.pairs.size(); ++i) {
        EXPECT_EQ(evaluation["pairs"][i]["estimated_success"].get<double>(), run.self.pairs[i].success) << "pair " << i;
        EXPECT_EQ(evaluation["pairs"][i]["text"], run.self.pairs[i].text);
      }
      EXPECT_EQ(evaluation["sequence"]["estimated_success"].get<double>(), run.self.sequence_success);
      // Not vacuous: practice resolved forecasts, and the announced figures are not all alike.
      EXPECT_GT(run.practice_forecasts.size(), 10u);
      EXPECT_NE(run.self.pairs.front().success, run.self.pairs.back().success);
    }
  }
  std::filesystem::remove_all(dir);
}

// Issue 13 item 4: a new demonstration makes the evaluation stale at once; the next one is of the
// new goals (before, GET /evaluation listed the old pairs until more samples were explored).
TEST(TeachingParity, ANewDemonstrationRefreshesTheEvaluation) {
  const std::filesystem::path dir = TempDir("refresh");
  {
    InProcessServer server(dir);
    HttpClient c(server.port());
    const json s = CreateSession(c, {{"layout", "unimodal"}, {"seed", 5}, {"realtime", false}});
    const std::string id = s["id"], token = s["token"], base = "/api/v1/sessions/" + id;
    const auto current_pairs = [&]() -> std::size_t {
      for (int i = 0; i < 600; ++i) {
        const HttpResult e = c.Request("GET", base + "/evaluation", "", Auth(token, false));
        if (e.status == 200 && Body(e)["current"] == true) return Body(e)["pairs"].size();
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      return 0;
    };
    ASSERT_EQ(Demonstrate(c, id, token, "C:0.5 F:0.5 D:0.5 E:1").status, 200);
    ASSERT_EQ(c.Request("POST", base + "/explore", json{{"samples", 8}, {"candidates", 20}}.dump(), Auth(token)).status, 202);
    WaitIdle(c, id, token);
    EXPECT_EQ(current_pairs(), 4u);
    ASSERT_EQ(Demonstrate(c, id, token, "G:1 A:0.5 B:2").status, 200);
    const HttpResult stale = c.Request("GET", base + "/evaluation", "", Auth(token, false));
    if (stale.status == 200) {
      EXPECT_EQ(Body(stale)["pairs"].size() == 4u, Body(stale)["current"] == false);
    }
    EXPECT_EQ(current_pairs(), 3u);
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace notereach::server
