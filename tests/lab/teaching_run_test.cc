// lab::TeachingRun: what its steps report is enough to rebuild the run (the server's journal
// replays it after a restart), and the steps are reproducible from the options alone.

#include "notereach/lab/teaching_run.h"

#include <gtest/gtest.h>

#include "notereach/sim/keyboard.h"

namespace notereach::lab {
namespace {

TeachingRunOptions SmallRun(std::uint64_t seed) {
  TeachingRunOptions o;
  o.world.seed = seed;
  o.instrument.candidates = 40;
  o.self_evaluation_draws = 10;
  o.real_draws = 100;
  o.estimated_draws = 100;
  return o;
}

// Everything a journal keeps, in the order the steps reported it.
struct Journal {
  std::vector<sim::Sound> notes;
  std::vector<Eigen::VectorXd> goals;
  std::vector<std::pair<Eigen::Vector2d, Eigen::VectorXd>> instrument;
  std::vector<SuccessForecast> forecasts;
  std::vector<PractisedReach> body;
  std::vector<double> estimated_means;
};

TEST(TeachingRun, ItsStepsReportEnoughToRebuildItExactly) {
  TeachingRun run(SmallRun(4242));
  Journal j;
  j.notes = sim::ParseSequence("G:1 A:0.5 E:2");
  for (const HeardEvent& h : run.Demonstrate(j.notes)) j.goals.push_back(h.sound);
  const int explored = run.Explore(30, ExploreSettings{engine::Strategy::kPrior, 40, 0.05}, false, [&](const ExploredSample& s) {
    EXPECT_EQ(s.real.size(), 3u);
    EXPECT_EQ(s.estimated.size(), 3u);
    j.instrument.emplace_back(s.step.x_K, s.step.sound);
    j.estimated_means.push_back(s.estimated_mean);
    return true;
  });
  ASSERT_EQ(explored, 30);
  const int reaches = run.Practise(
      30,
      [&](const PractisedReach& r) {
        j.body.push_back(r);
        return true;
      },
      [&](const PracticeHeard& h) {
        if (h.learnt) j.instrument.emplace_back(h.x_K, h.sound);
        if (h.forecast) j.forecasts.push_back(*h.forecast);
      });
  ASSERT_EQ(reaches, 30);
  ASSERT_EQ(j.body.size(), 30u);
  EXPECT_GT(j.instrument.size(), 30u) << "practice taught the instrument model nothing";
  EXPECT_FALSE(j.forecasts.empty());
  EXPECT_EQ(j.forecasts.size(), run.forecasts().size());
  const SelfEvaluation live = run.Evaluate();

  TeachingRun rebuilt(SmallRun(4242));
  rebuilt.RestoreDemonstration(j.notes, j.goals);
  for (const auto& [x, s] : j.instrument) rebuilt.AddInstrumentSample(x, s);
  rebuilt.RestoreForecasts(j.forecasts);
  for (const PractisedReach& r : j.body) rebuilt.AddBodySample(r.rest, r.at_deadline);
  for (double m : j.estimated_means) rebuilt.RestoreEstimatedPrecision(m);
  EXPECT_FALSE(rebuilt.has_world());  // restoring needs no world
  EXPECT_EQ(rebuilt.instrument().model().Fingerprint(), run.instrument().model().Fingerprint());
  EXPECT_EQ(rebuilt.body().Fingerprint(), run.body().Fingerprint());
  for (int g = 0; g < 3; ++g) EXPECT_EQ(rebuilt.recalibration().Map(g), run.recalibration().Map(g)) << g;
  const SelfEvaluation again = rebuilt.Evaluate();
  ASSERT_EQ(again.pairs.size(), live.pairs.size());
  for (std::size_t i = 0; i < live.pairs.size(); ++i) EXPECT_EQ(again.pairs[i].success, live.pairs[i].success) << i;
  EXPECT_EQ(again.sequence_success, live.sequence_success);

  // From a snapshot of the model: the samples it holds are remembered (the nearest-pluck
  // estimate's memory), not learnt again; without them the estimate would have no touch to go by.
  TeachingRun from_snapshot(SmallRun(4242));
  from_snapshot.RestoreDemonstration(j.notes, j.goals);
  from_snapshot.RestoreInstrumentModel(run.instrument().model());
  for (const auto& [x, s] : j.instrument) from_snapshot.RememberInstrumentSample(x, s);
  from_snapshot.RestoreForecasts(j.forecasts);
  for (const PractisedReach& r : j.body) from_snapshot.AddBodySample(r.rest, r.at_deadline);
  EXPECT_EQ(from_snapshot.instrument().model().Fingerprint(), run.instrument().model().Fingerprint());
  EXPECT_EQ(from_snapshot.instrument().heard().size(), run.instrument().heard().size());
  const SelfEvaluation restored = from_snapshot.Evaluate();
  for (std::size_t i = 0; i < live.pairs.size(); ++i) EXPECT_EQ(restored.pairs[i].success, live.pairs[i].success) << i;
  EXPECT_EQ(restored.sequence_success, live.sequence_success);
  EXPECT_EQ(restored.estimated_precision, live.estimated_precision);
  ASSERT_FALSE(live.estimated_precision.empty());

  // Without the forecasts the recalibration is another: the journal must keep them.
  TeachingRun forgetful(SmallRun(4242));
  forgetful.RestoreDemonstration(j.notes, j.goals);
  bool any_map_differs = false;
  for (int g = 0; g < 3; ++g) any_map_differs |= forgetful.recalibration().Map(g) != run.recalibration().Map(g);
  EXPECT_TRUE(any_map_differs);

  // Exploring after practice moves what the instrument model believes, and with it which forecasts
  // the recalibration learns from (RecalibrationRelevance::kBelieved): the live run refits as the
  // restored one does.
  ASSERT_EQ(run.options().imitation.recalibration_relevance, RecalibrationRelevance::kBelieved);
  run.Explore(20, ExploreSettings{engine::Strategy::kPrior, 40, 0.05}, false, [&](const ExploredSample& s) {
    j.instrument.emplace_back(s.step.x_K, s.step.sound);
    return true;
  });
  TeachingRun later(SmallRun(4242));
  later.RestoreDemonstration(j.notes, j.goals);
  for (const auto& [x, s] : j.instrument) later.AddInstrumentSample(x, s);
  later.RestoreForecasts(j.forecasts);
  for (int g = 0; g < 3; ++g) EXPECT_EQ(later.recalibration().Map(g), run.recalibration().Map(g)) << g;
}

TEST(TeachingRun, SameOptionsSameRunAndANewDemonstrationKeepsTheModelButNotTheForecasts) {
  std::uint64_t fingerprint[2] = {0, 0};
  for (int i = 0; i < 2; ++i) {
    TeachingRun run(SmallRun(99));
    run.Demonstrate(sim::ParseSequence("C:0.5 D:1"));
    run.Explore(12, ExploreSettings{engine::Strategy::kRandom, 40, 0.05}, false);
    run.Practise(12);
    fingerprint[i] = run.instrument().model().Fingerprint() ^ run.body().Fingerprint();
    if (i == 1) {
      const std::uint64_t model = run.instrument().model().Fingerprint();
      ASSERT_FALSE(run.forecasts().empty());
      const std::size_t heard = run.instrument().heard().size();
      run.Demonstrate(sim::ParseSequence("E:0.5 F:2 C:0.5"));
      EXPECT_EQ(run.instrument().model().Fingerprint(), model);
      EXPECT_EQ(run.instrument().heard().size(), heard);
      EXPECT_EQ(run.instrument().goals().size(), 3u);
      EXPECT_TRUE(run.forecasts().empty());
      EXPECT_EQ(run.goal_durations_s().size(), 3u);
    }
  }
  EXPECT_EQ(fingerprint[0], fingerprint[1]);
}

TEST(TeachingRun, AnUnheardDemonstrationChangesNothing) {
  TeachingRun run(SmallRun(7));
  run.Demonstrate(sim::ParseSequence("C:0.5 D:1"));
  // A note of 1 ms is not heard as an event.
  EXPECT_THROW(run.Demonstrate(sim::ParseSequence("C:0.001")), std::runtime_error);
  EXPECT_EQ(run.instrument().goals().size(), 2u);
  EXPECT_EQ(run.demonstration().size(), 2u);
}

}  // namespace
}  // namespace notereach::lab
