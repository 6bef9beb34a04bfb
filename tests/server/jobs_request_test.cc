// ParseExperimentRequest (jobs/experiment_request.cc): a request body checked field by field and
// turned into the experiment's command line, every default filled in explicitly.
#include "jobs/experiment_jobs.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

namespace notereach::server::jobs {
namespace {

using nlohmann::json;

// --- ParseExperimentRequest ---------------------------------------------------------------------

std::string ArgAfter(const std::vector<std::string>& args, const std::string& option) {
  const auto it = std::find(args.begin(), args.end(), option);
  if (it == args.end() || it + 1 == args.end()) return "<absent>";
  return *(it + 1);
}

TEST(ParseExperimentRequest, RejectsBadBodiesNamingTheField) {
  struct Case {
    json body;
    std::string field;
  };
  const std::vector<Case> cases = {
      {json::array(), "body"},
      {json("strategies"), "body"},
      {json::object(), "name"},
      {{{"name", "fig6"}}, "name"},
      {{{"name", 3}}, "name"},
      {{{"name", "strategies"}, {"runs", 0}}, "runs"},
      {{{"name", "strategies"}, {"runs", 1001}}, "runs"},
      {{{"name", "strategies"}, {"runs", 2.5}}, "runs"},
      {{{"name", "strategies"}, {"runs", "30"}}, "runs"},
      {{{"name", "strategies"}, {"runs", true}}, "runs"},
      {{{"name", "strategies"}, {"runs", std::nan("")}}, "runs"},
      {{{"name", "strategies"}, {"samples", 5001}}, "samples"},
      {{{"name", "strategies"}, {"samples", -1}}, "samples"},
      {{{"name", "strategies"}, {"seed", -1}}, "seed"},
      {{{"name", "strategies"}, {"seed", 1e300}}, "seed"},
      {{{"name", "strategies"}, {"jobs", 9}}, "jobs"},
      {{{"name", "strategies"}, {"jobs", 0}}, "jobs"},
      {{{"name", "strategies"}, {"layout", "trimodal"}}, "layout"},
      {{{"name", "strategies"}, {"layout", {{"name", "mine"}, {"keys", json::array()}}}}, "layout"},
      {{{"name", "strategies"}, {"timbre", "piano"}}, "timbre"},
      {{{"name", "strategies"}, {"goals", "C:0.5 H:1"}}, "goals"},
      {{{"name", "strategies"}, {"goals", "C"}}, "goals"},
      {{{"name", "strategies"}, {"goals", ""}}, "goals"},
      {{{"name", "strategies"}, {"goals", 5}}, "goals"},
      {{{"name", "strategies"}, {"goals", std::string(5000, 'C')}}, "goals"},
      {{{"name", "strategies"}, {"budget", 300}, {"budget_ms", 300}}, "budget_ms"},
      {{{"name", "strategies"}, {"budget", 0}}, "budget"},
      {{{"name", "strategies"}, {"budget_ms", 0}}, "budget_ms"},
      {{{"name", "strategies"}, {"budget_ms", "fast"}}, "budget_ms"},
      {{{"name", "strategies"}, {"budget_ms", "AUTO"}}, "budget_ms"},
      {{{"name", "strategies"}, {"budget_ms", 20000}}, "budget_ms"},
      {{{"name", "strategies"}, {"budget_ms", std::numeric_limits<double>::infinity()}},
       "budget_ms"},
      {{{"name", "strategies"}, {"eval_draws", 5}}, "eval_draws"},
      {{{"name", "strategies"}, {"strategies", json::array()}}, "strategies"},
      {{{"name", "strategies"}, {"strategies", {"random", "greedy"}}}, "strategies"},
      {{{"name", "strategies"}, {"strategies", "random,,prior"}}, "strategies"},
      {{{"name", "strategies"}, {"strategies", 1}}, "strategies"},
      {{{"name", "strategies"}, {"colour", "red"}}, "colour"},
      {{{"name", "strategies"}, {"stages", {20}}}, "stages"},  // an option of snapshots
      {{{"name", "snapshots"}, {"samples", 200}}, "samples"},
      {{{"name", "snapshots"}, {"stages", {0, 20}}}, "stages"},
      {{{"name", "snapshots"},
        {"stages", json::array({1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13})}},
       "stages"},
      {{{"name", "snapshots"}, {"stages", "20,x"}}, "stages"},
      {{{"name", "snapshots"}, {"stages", {6000}}}, "stages"},
      {{{"name", "snapshots"}, {"draws", -1}}, "draws"},
      {{{"name", "snapshots"}, {"strategy", "best"}}, "strategy"},
      {{{"name", "progress"}, {"window", 1}}, "window"},
      {{{"name", "progress"}, {"plateau_window", 1}}, "plateau_window"},
      {{{"name", "progress"}, {"threshold", -0.1}}, "threshold"},
      {{{"name", "progress"}, {"patience", 0}}, "patience"},
      {{{"name", "progress"}, {"min_samples", 0}}, "min_samples"},
      {{{"name", "body"}, {"body_reaches", -1}}, "body_reaches"},
      {{{"name", "body"}, {"test_reaches", 0}}, "test_reaches"},
      {{{"name", "body"}, {"min_time", 0}}, "min_time"},
      {{{"name", "body"}, {"max_time", 11}}, "max_time"},
      {{{"name", "body"}, {"min_time", 1.5}, {"max_time", 1.0}}, "min_time"},
      {{{"name", "body"}, {"position_scale", 1}}, "position_scale"},
      {{{"name", "body"}, {"attempts", 10}}, "attempts"},  // an option of imitation
      {{{"name", "imitation"}, {"attempts", 0}}, "attempts"},
      {{{"name", "imitation"}, {"candidates", 1001}}, "candidates"},
      {{{"name", "calibration"}, {"body_reaches", 20000}}, "body_reaches"},
      {{{"name", "imitation"}, {"self_draws", 0}}, "self_draws"},
  };
  ASSERT_GE(cases.size(), 25u);
  for (const Case& c : cases) {
    try {
      ParseExperimentRequest(c.body);
      ADD_FAILURE() << "accepted " << c.body.dump();
    } catch (const std::invalid_argument& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(c.field), std::string::npos) << c.body.dump() << " -> " << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
  }
}

// Goals are checked against the layout as a session's demonstration is (sim::CheckPlayable: one
// check, the same words): `C:0.7` ran to "done" before, finding nothing.
TEST(ParseExperimentRequest, GoalsNoKeyOfTheLayoutPlaysAreRefusedInTheSessionsWords) {
  for (const auto& [body, message] : std::vector<std::pair<json, std::string>>{
           {{{"name", "strategies"}, {"goals", "C:0.5 C:0.7"}}, "goals: no key of layout 'unimodal' plays C:0.7"},
           {{{"name", "imitation"}, {"goals", "C:1 D:3"}}, "goals: no key of layout 'multimodal' plays D:3"},
           {{{"name", "progress"}, {"layout", "multimodal"}, {"goals", "C#:1"}},
            "goals: no key of layout 'multimodal' plays C#:1"}}) {
    try {
      ParseExperimentRequest(body);
      ADD_FAILURE() << "accepted " << body.dump();
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()), message);
    }
  }
  EXPECT_NO_THROW(ParseExperimentRequest({{"name", "strategies"}, {"goals", "B:2 A:0.5"}}));
}

TEST(ParseExperimentRequest, FillsEveryDefaultExplicitly) {
  const ExperimentSpec s = ParseExperimentRequest({{"name", "strategies"}});
  EXPECT_EQ(s.name, "strategies");
  const std::vector<std::string> expected = {
      "--runs",   "30",     "--samples",    "200",
      "--seed",   "1",      "--layout",     "unimodal",
      "--timbre", "guitar", "--goals",      "C:0.5 F:0.5 D:0.5 E:1",
      "--budget", "300",    "--eval-draws", "1000",
      "--jobs",   "2",      "--strategies", "random,prior,posterior"};
  EXPECT_EQ(s.args, expected);
  EXPECT_EQ(s.options["name"], "strategies");
  EXPECT_EQ(s.options["runs"], 30);
  EXPECT_EQ(s.options["budget"], 300);
  EXPECT_FALSE(s.options.contains("budget_ms"));
  EXPECT_EQ(s.options["strategies"], json({"random", "prior", "posterior"}));
  EXPECT_EQ(std::count(s.args.begin(), s.args.end(), "--out"), 0);
}

TEST(ParseExperimentRequest, MapsCommonOptions) {
  const ExperimentSpec s =
      ParseExperimentRequest({{"name", "progress"},
                              {"runs", 2},
                              {"samples", 40.0},  // integral floats are integers
                              {"seed", 7},
                              {"layout", "multimodal"},
                              {"timbre", "banjo"},
                              {"goals", "D:1 E:0.5"},
                              {"budget_ms", 12.5},
                              {"eval_draws", 50},
                              {"jobs", 1}});
  EXPECT_EQ(ArgAfter(s.args, "--runs"), "2");
  EXPECT_EQ(ArgAfter(s.args, "--samples"), "40");
  EXPECT_EQ(ArgAfter(s.args, "--seed"), "7");
  EXPECT_EQ(ArgAfter(s.args, "--layout"), "multimodal");
  EXPECT_EQ(ArgAfter(s.args, "--timbre"), "banjo");
  EXPECT_EQ(ArgAfter(s.args, "--goals"), "D:1 E:0.5");
  EXPECT_EQ(ArgAfter(s.args, "--budget-ms"), "12.5");
  EXPECT_EQ(ArgAfter(s.args, "--budget"), "<absent>");
  EXPECT_EQ(ArgAfter(s.args, "--eval-draws"), "50");
  EXPECT_EQ(ArgAfter(s.args, "--jobs"), "1");
  EXPECT_EQ(s.options["samples"], 40);
  EXPECT_EQ(s.options["budget_ms"], 12.5);
  EXPECT_FALSE(s.options.contains("budget"));
  EXPECT_EQ(s.options["layout"], "multimodal");
}

TEST(ParseExperimentRequest, AnAutoBudgetIsTheTimeLeftInTheNote) {
  const ExperimentSpec s = ParseExperimentRequest({{"name", "strategies"}, {"budget_ms", "auto"}});
  EXPECT_EQ(ArgAfter(s.args, "--budget-ms"), "auto");
  EXPECT_EQ(ArgAfter(s.args, "--budget"), "<absent>");
  EXPECT_EQ(s.options["budget_ms"], "auto");
}

TEST(ParseExperimentRequest, MapsEachExperimentsOwnOptions) {
  const ExperimentSpec st = ParseExperimentRequest(
      {{"name", "strategies"}, {"strategies", "posterior,random,posterior"}});
  EXPECT_EQ(ArgAfter(st.args, "--strategies"), "posterior,random");
  EXPECT_EQ(st.options["strategies"], json({"posterior", "random"}));

  const ExperimentSpec sn = ParseExperimentRequest(
      {{"name", "snapshots"}, {"stages", {80, 20, 80}}, {"draws", 50}, {"strategy", "random"}});
  EXPECT_EQ(ArgAfter(sn.args, "--stages"), "20,80");
  EXPECT_EQ(ArgAfter(sn.args, "--draws"), "50");
  EXPECT_EQ(ArgAfter(sn.args, "--strategy"), "random");
  EXPECT_EQ(ArgAfter(sn.args, "--samples"), "<absent>");
  EXPECT_EQ(ArgAfter(sn.args, "--runs"), "1");  // the CLI's default for snapshots
  EXPECT_EQ(sn.options["stages"], json({20, 80}));
  EXPECT_EQ(ArgAfter(ParseExperimentRequest({{"name", "snapshots"}, {"stages", "10,5"}}).args,
                     "--stages"),
            "5,10");

  const ExperimentSpec pr = ParseExperimentRequest({{"name", "progress"},
                                                    {"window", 10},
                                                    {"threshold", 0.001},
                                                    {"patience", 5},
                                                    {"min_samples", 30}});
  EXPECT_EQ(ArgAfter(pr.args, "--window"), "10");
  EXPECT_EQ(ArgAfter(pr.args, "--plateau-window"), "10");  // follows window unless given
  EXPECT_EQ(ArgAfter(pr.args, "--threshold"), "0.001");
  EXPECT_EQ(ArgAfter(pr.args, "--patience"), "5");
  EXPECT_EQ(ArgAfter(pr.args, "--min-samples"), "30");
  EXPECT_EQ(ArgAfter(pr.args, "--strategy"), "prior");
  EXPECT_EQ(ArgAfter(pr.args, "--runs"), "3");

  const ExperimentSpec bo = ParseExperimentRequest({{"name", "body"},
                                                    {"body_reaches", 0},
                                                    {"test_reaches", 7},
                                                    {"min_time", 0.8},
                                                    {"max_time", 0.8},
                                                    {"position_scale", 0.03}});
  EXPECT_EQ(ArgAfter(bo.args, "--body-reaches"), "0");
  EXPECT_EQ(ArgAfter(bo.args, "--test-reaches"), "7");
  EXPECT_EQ(ArgAfter(bo.args, "--min-time"), "0.8");
  EXPECT_EQ(ArgAfter(bo.args, "--max-time"), "0.8");
  EXPECT_EQ(ArgAfter(bo.args, "--position-scale"), "0.03");
  EXPECT_EQ(ArgAfter(bo.args, "--runs"), "5");
  EXPECT_EQ(ArgAfter(bo.args, "--samples"), "150");
  EXPECT_EQ(ArgAfter(ParseExperimentRequest({{"name", "body"}}).args, "--position-scale"),
            "<absent>");

  for (const char* name : {"imitation", "calibration"}) {
    const ExperimentSpec im =
        ParseExperimentRequest({{"name", name}, {"attempts", 12}, {"candidates", 4}});
    EXPECT_EQ(ArgAfter(im.args, "--attempts"), "12");
    EXPECT_EQ(ArgAfter(im.args, "--candidates"), "4");
    EXPECT_EQ(ArgAfter(im.args, "--body-reaches"), "300");
    EXPECT_EQ(ArgAfter(im.args, "--layout"), "multimodal");  // the CLI's default for Fig. 15
    EXPECT_EQ(ArgAfter(im.args, "--runs"), "4");
    EXPECT_EQ(ArgAfter(im.args, "--samples"), "400");
    EXPECT_EQ(ArgAfter(im.args, "--self-draws"), "40");
  }
  EXPECT_EQ(ArgAfter(ParseExperimentRequest({{"name", "imitation"}, {"layout", "unimodal"}}).args,
                     "--layout"),
            "unimodal");
}

// Issue 13's ablations over REST, as the CLI's flags: passed on only when asked for (a request
// without them runs the defaults), checked by the same name tables, refused for other experiments.
TEST(ParseExperimentRequest, ImitationAblationsAreTheCliFlagsOfTheSameNames) {
  const ExperimentSpec none = ParseExperimentRequest({{"name", "calibration"}});
  for (const char* flag : {"--time-filter", "--think", "--residual-errors", "--recalibrate-on", "--recalibration-slack",
                           "--recalibration-relevance", "--recalibration-near-prior", "--self-evaluation", "--self-starts", "--busy-arrivals", "--recalibrate", "--variants", "--plan-commands", "--practice-learns"}) {
    EXPECT_EQ(ArgAfter(none.args, flag), "<absent>") << flag;
  }
  const ExperimentSpec s = ParseExperimentRequest({{"name", "calibration"},
                                                   {"time_filter", "off"},
                                                   {"think", "measured"},
                                                   {"residual_errors", "current"},
                                                   {"recalibrate_on", "by-start"},
                                                   {"recalibration_slack", "lateness"},
                                                   {"recalibration_relevance", "believed"},
                                                   {"recalibration_near_prior", "goal"},
                                                   {"self_evaluation", "rollout"},
                                                   {"self_starts", "modelled"},
                                                   {"busy_arrivals", "next-note"},
                                                   {"recalibrate", false},
                                                   {"variants", false},
                                                   {"plan_commands", "estimate-played"},
                                                   {"practice_learns", true}});
  EXPECT_EQ(ArgAfter(s.args, "--time-filter"), "off");
  EXPECT_EQ(ArgAfter(s.args, "--think"), "measured");
  EXPECT_EQ(ArgAfter(s.args, "--residual-errors"), "current");
  EXPECT_EQ(ArgAfter(s.args, "--recalibrate-on"), "by-start");
  EXPECT_EQ(ArgAfter(s.args, "--recalibration-slack"), "lateness");
  EXPECT_EQ(ArgAfter(s.args, "--recalibration-relevance"), "believed");
  EXPECT_EQ(ArgAfter(s.args, "--recalibration-near-prior"), "goal");
  EXPECT_EQ(ArgAfter(s.args, "--self-evaluation"), "rollout");
  EXPECT_EQ(ArgAfter(s.args, "--self-starts"), "modelled");
  EXPECT_EQ(ArgAfter(s.args, "--busy-arrivals"), "next-note");
  EXPECT_EQ(ArgAfter(s.args, "--recalibrate"), "0");
  EXPECT_EQ(ArgAfter(s.args, "--variants"), "off");
  EXPECT_EQ(ArgAfter(s.args, "--plan-commands"), "estimate-played");
  EXPECT_EQ(ArgAfter(s.args, "--practice-learns"), "1");
  EXPECT_EQ(s.options["time_filter"], "off");
  EXPECT_EQ(s.options["recalibrate"], false);
  EXPECT_EQ(ArgAfter(ParseExperimentRequest({{"name", "imitation"}, {"time_filter", "rest"}}).args, "--time-filter"),
            "rest");
  const std::vector<std::pair<json, std::string>> bad = {
      {{{"name", "calibration"}, {"time_filter", "sometimes"}}, "time_filter"},
      {{{"name", "calibration"}, {"think", 0.05}}, "think"},
      {{{"name", "calibration"}, {"recalibrate", 1}}, "recalibrate"},
      {{{"name", "calibration"}, {"recalibrate_on", "everything"}}, "recalibrate_on"},
      {{{"name", "calibration"}, {"busy_arrivals", "sometimes"}}, "busy_arrivals"},
      {{{"name", "calibration"}, {"recalibration_slack", true}}, "recalibration_slack"},
      {{{"name", "calibration"}, {"recalibration_relevance", "some"}}, "recalibration_relevance"},
      {{{"name", "calibration"}, {"recalibration_near_prior", "prior"}}, "recalibration_near_prior"},
      {{{"name", "imitation"}, {"variants", "on"}}, "variants"},
      {{{"name", "calibration"}, {"plan_commands", "on"}}, "plan_commands"},
      {{{"name", "strategies"}, {"time_filter", "off"}}, "time_filter"},
      {{{"name", "body"}, {"recalibrate", true}}, "recalibrate"},
  };
  for (const auto& [body, field] : bad) {
    try {
      ParseExperimentRequest(body);
      ADD_FAILURE() << "accepted " << body.dump();
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind(field + ":", 0), 0u) << e.what();
    }
  }
}

TEST(ParseExperimentRequest, ResultsFilePerExperiment) {
  EXPECT_EQ(ResultsFileName("strategies"), "runs.csv");
  EXPECT_EQ(ResultsFileName("snapshots"), "precision.csv");
  EXPECT_EQ(ResultsFileName("progress"), "curves.csv");
  EXPECT_EQ(ResultsFileName("body"), "reaches.csv");
  EXPECT_EQ(ResultsFileName("imitation"), "attempts.csv");
  EXPECT_EQ(ResultsFileName("calibration"), "attempts.csv");
  EXPECT_THROW(ResultsFileName("fig6"), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::server::jobs
