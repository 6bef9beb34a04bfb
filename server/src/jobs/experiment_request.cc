// ParseExperimentRequest: a POST /api/v1/experiments body → the CLI arguments of the experiment.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <set>
#include <stdexcept>

#include "codec/json_fields.h"
#include "codec/names.h"
#include "jobs/experiment_jobs.h"
#include "jobs/experiment_limits.h"
#include "notereach/lab/body.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/learning_curves.h"
#include "notereach/sim/keyboard.h"

namespace notereach::server::jobs {
namespace {

using nlohmann::json;

namespace cli = experiment_limits;  // the CLI's own limits, kept where no job cap is tighter
constexpr std::size_t kShownChars = 40;

const std::array<std::string, 6> kExperiments = {"strategies", "snapshots", "progress",
                                                 "body",       "imitation", "calibration"};
const std::set<std::string> kCommonFields = {"name",      "runs",       "samples", "seed",
                                             "layout",    "timbre",     "goals",   "budget",
                                             "budget_ms", "eval_draws", "jobs"};
const std::map<std::string, std::set<std::string>> kOwnFields = {
    {"strategies", {"strategies"}},
    {"snapshots", {"stages", "draws", "strategy"}},
    {"progress", {"strategy", "window", "plateau_window", "threshold", "patience", "min_samples"}},
    {"body", {"body_reaches", "test_reaches", "min_time", "max_time", "position_scale"}},
    {"imitation", {"body_reaches", "attempts", "candidates", "self_draws"}},
    {"calibration", {"body_reaches", "attempts", "candidates", "self_draws"}},
};
// Issue 13's ablations of imitation and calibration, as the CLI's flags of the same names
// (underscores for dashes): how plans are scored and what thinking costs, the calibrated draws'
// errors, what the recalibration learns from, how the self-evaluation forecasts a pair and where
// its pairs start (named values), and three switches (JSON booleans, spelt as the CLI spells them).
// One table for the request's keys, its checks, the arguments and GET /limits.
struct Ablation {
  std::string field;
  std::vector<std::string> names;  // a choice's values; empty for a switch
  std::string fallback;            // a choice's default
  bool on = false;                 // a switch's default
  const char* on_word = "1";       // a switch's CLI spelling
  const char* off_word = "0";
};

template <typename E, std::size_t N>
Ablation Choice(const std::string& field, const NameTable<E, N>& table, E fallback) {
  return {field, NamesOf(table), NameOf(table, fallback)};
}

const std::vector<Ablation>& ImitationAblations() {
  static const std::vector<Ablation> table = [] {
    const lab::ImitationExperimentOptions e;
    return std::vector<Ablation>{
        Choice("time_filter", kTimeFilters, e.imitation.time_filter),
        Choice("think", kThinkCharges, e.imitation.think),
        Choice("residual_errors", kResidualErrors, e.body.deadline_residual_current),
        Choice("recalibrate_on", kRecalibrationData, e.imitation.recalibrate_on),
        Choice("recalibration_slack", kRecalibrationSlack, e.imitation.recalibration_slack),
        Choice("recalibration_relevance", kRecalibrationRelevance, e.imitation.recalibration_relevance),
        Choice("recalibration_near_prior", kRecalibrationNearPrior, e.imitation.recalibration_near_prior),
        Choice("self_evaluation", kSelfEvaluationMethods, e.imitation.self_evaluation),
        Choice("self_starts", kSelfStarts, e.imitation.self_starts),
        Choice("busy_arrivals", kBusyArrivals, e.imitation.busy_arrivals),
        Choice("plan_commands", kPlanCommands, e.imitation.plan_commands),
        {"recalibrate", {}, "", e.recalibrate},
        {"variants", {}, "", e.imitation.sound_variants, "on", "off"},
        {"practice_learns", {}, "", e.practice_learns_instrument},
    };
  }();
  return table;
}

bool IsImitationAblation(const std::string& key) {
  for (const Ablation& a : ImitationAblations())
    if (a.field == key) return true;
  return false;
}

[[noreturn]] void Fail(const std::string& message) { throw FieldError(message); }

std::string Join(const std::vector<std::string>& items, const char* sep) {
  std::string out;
  for (const std::string& s : items) out += (out.empty() ? "" : sep) + s;
  return out;
}

void CheckKeys(const JsonFields& f, const json& body, const std::string& name) {
  if (name == "snapshots" && f.has("samples")) {
    Fail("samples: does not apply to snapshots (the last of 'stages' sets the run length)");
  }
  std::set<std::string> known = kCommonFields;
  known.insert(kOwnFields.at(name).begin(), kOwnFields.at(name).end());
  if (name == "imitation" || name == "calibration") {
    for (const Ablation& a : ImitationAblations()) known.insert(a.field);
  }
  for (const auto& [key, value] : body.items()) {
    if (known.count(key)) continue;
    for (const auto& [other, fields] : kOwnFields) {
      if (fields.count(key))
        Fail(key + ": does not apply to experiment " + name + " (it is an option of " + other +
             ")");
    }
    if (IsImitationAblation(key)) {
      Fail(key + ": does not apply to experiment " + name + " (it is an option of imitation and calibration)");
    }
  }
  f.OnlyKnown(known);
}

}  // namespace

json ExperimentLimits() {
  // Imitation's and calibration's ablations: each field's values and its default.
  json ablations = json::object();
  for (const Ablation& a : ImitationAblations()) {
    ablations[a.field] = a.names.empty() ? json{{"values", {true, false}}, {"default", a.on}}
                                         : json{{"values", a.names}, {"default", a.fallback}};
  }
  return {{"max_runs", kMaxRuns},           {"max_samples", kMaxSamples},   {"max_jobs", kMaxJobs},
          {"max_budget", cli::kMaxBudgetCandidates}, {"max_budget_ms", cli::kMaxBudgetMs}, {"max_reaches", kMaxReaches},
          {"max_attempts", kMaxAttempts},   {"max_goals_chars", kMaxGoalsChars},
          {"max_candidates", cli::kMaxImitationCandidates}, {"max_self_draws", kMaxSelfDraws},
          {"ablations", std::move(ablations)}};
}

std::string ResultsFileName(const std::string& experiment) {
  if (experiment == "strategies") return "runs.csv";
  if (experiment == "snapshots") return "precision.csv";
  if (experiment == "progress") return "curves.csv";
  if (experiment == "body") return "reaches.csv";
  if (experiment == "imitation" || experiment == "calibration") return "attempts.csv";
  throw std::invalid_argument("unknown experiment '" + experiment.substr(0, kShownChars) + "'");
}

ExperimentSpec ParseExperimentRequest(const json& body) {
  if (!body.is_object()) Fail("body: must be a JSON object, got " + Shown(body));
  if (!body.contains("name"))
    Fail("name: missing (one of " + Join({kExperiments.begin(), kExperiments.end()}, ", ") + ")");
  const JsonFields f(body);
  const std::string name =
      f.Choice("name", "", {kExperiments.begin(), kExperiments.end()}, "experiment");
  CheckKeys(f, body, name);

  ExperimentSpec spec;
  spec.name = name;
  json& o = spec.options;
  o["name"] = name;
  std::vector<std::string>& args = spec.args;
  auto arg = [&](const std::string& option, const std::string& value) {
    args.push_back("--" + option);
    args.push_back(value);
  };

  const lab::ExperimentOptions common;
  const bool body_exp = name == "body",
             imitation_exp = name == "imitation" || name == "calibration";
  int default_runs = common.runs;
  if (name == "snapshots") default_runs = cli::kSnapshotsRuns;
  if (name == "progress") default_runs = cli::kProgressRuns;
  if (body_exp) default_runs = cli::kBodyRuns;
  if (imitation_exp) default_runs = cli::kImitationRuns;
  const auto runs = f.Integer("runs", default_runs, 1, kMaxRuns);
  o["runs"] = runs;
  arg("runs", std::to_string(runs));
  if (name != "snapshots") {
    const int default_samples =
        body_exp ? cli::kBodySamples : (imitation_exp ? cli::kImitationSamples : common.samples);
    const auto samples = f.Integer("samples", default_samples, 1, kMaxSamples);
    o["samples"] = samples;
    arg("samples", std::to_string(samples));
  }
  const auto seed = f.Integer("seed", cli::kDefaultSeed, 0, cli::kMaxSeed);
  o["seed"] = seed;
  arg("seed", std::to_string(seed));

  if (f.has("layout") && body.at("layout").is_object()) {
    Fail("layout: custom layout objects are not accepted here; use \"unimodal\" or \"multimodal\"");
  }
  const std::string layout = f.Choice("layout", imitation_exp ? "multimodal" : "unimodal",
                                      {"unimodal", "multimodal"}, "layout");
  o["layout"] = layout;
  arg("layout", layout);
  const std::string timbre = f.Choice("timbre", "guitar", {"guitar", "banjo"}, "timbre");
  o["timbre"] = timbre;
  arg("timbre", timbre);

  const std::string goals = f.String("goals", common.goals, kMaxGoalsChars);
  try {
    sim::CheckPlayable(sim::BuiltinLayout(layout), sim::ParseSequence(goals));
  } catch (const std::invalid_argument& e) {
    Fail(std::string("goals: ") + e.what());
  }
  o["goals"] = goals;
  arg("goals", goals);

  if (f.has("budget") && f.has("budget_ms")) Fail("budget, budget_ms: give one of them, not both");
  if (f.has("budget_ms") && body.at("budget_ms") == "auto") {  // Algorithm 1: the time left in the note
    o["budget_ms"] = "auto";
    arg("budget-ms", "auto");
  } else if (f.has("budget_ms")) {
    const double ms = f.Number("budget_ms", 0, 0, cli::kMaxBudgetMs, true);
    o["budget_ms"] = ms;
    arg("budget-ms", FormatNumber(ms));
  } else {
    const auto budget = f.Integer("budget", common.instrument.candidates, 1, cli::kMaxBudgetCandidates);
    o["budget"] = budget;
    arg("budget", std::to_string(budget));
  }
  const auto eval_draws = f.Integer("eval_draws", common.eval_draws, cli::kMinEvalDraws, cli::kMaxEvalDraws);
  o["eval_draws"] = eval_draws;
  arg("eval-draws", std::to_string(eval_draws));
  const auto jobs = f.Integer("jobs", common.jobs, 1, kMaxJobs);
  o["jobs"] = jobs;
  arg("jobs", std::to_string(jobs));

  const std::vector<std::string> strategy_names = {"random", "prior", "posterior"};
  if (name == "strategies") {
    std::vector<std::string> chosen;
    if (f.has("strategies")) {
      for (const json& e : f.List("strategies", "strategy")) {
        if (!e.is_string() || std::find(strategy_names.begin(), strategy_names.end(),
                                        e.get<std::string>()) == strategy_names.end()) {
          Fail("strategies: unknown strategy " + Shown(e) + " (known: random, prior, posterior)");
        }
        const std::string s = e.get<std::string>();
        if (std::find(chosen.begin(), chosen.end(), s) == chosen.end()) chosen.push_back(s);
      }
    } else {
      chosen = strategy_names;
    }
    o["strategies"] = chosen;
    arg("strategies", Join(chosen, ","));
  }

  if (name == "snapshots" || name == "progress") {
    const std::string strategy = f.Choice("strategy", "prior", strategy_names, "strategy");
    o["strategy"] = strategy;
    arg("strategy", strategy);
  }

  if (name == "snapshots") {
    std::vector<int> stages(cli::kDefaultStages.begin(), cli::kDefaultStages.end());
    if (f.has("stages")) {
      stages.clear();
      for (const json& e : f.List("stages", "sample count")) {
        if (static_cast<int>(stages.size()) >= cli::kMaxStages) {
          Fail("stages: at most " + std::to_string(cli::kMaxStages) + " sample counts");
        }
        stages.push_back(static_cast<int>(IntegerValue("stages", e, 1, kMaxSamples)));
      }
    }
    std::sort(stages.begin(), stages.end());
    stages.erase(std::unique(stages.begin(), stages.end()), stages.end());
    std::vector<std::string> text;
    for (int s : stages) text.push_back(std::to_string(s));
    o["stages"] = stages;
    arg("stages", Join(text, ","));
    const auto draws = f.Integer("draws", cli::kSnapshotsDraws, 0, kMaxSnapshotDraws);
    o["draws"] = draws;
    arg("draws", std::to_string(draws));
  }

  if (name == "progress") {
    const lab::ProgressOptions po;
    const auto window = f.Integer("window", po.window, 2, cli::kMaxWindow);
    const auto plateau_window = f.Integer("plateau_window", window, 2, cli::kMaxWindow);
    const double threshold = f.Number("threshold", po.plateau.threshold, 0, cli::kMaxThreshold, false);
    const auto patience = f.Integer("patience", po.plateau.patience, 1, cli::kMaxPatience);
    const auto min_samples = f.Integer("min_samples", po.plateau.min_samples, 1, kMaxSamples);
    o["window"] = window;
    o["plateau_window"] = plateau_window;
    o["threshold"] = threshold;
    o["patience"] = patience;
    o["min_samples"] = min_samples;
    arg("window", std::to_string(window));
    arg("plateau-window", std::to_string(plateau_window));
    arg("threshold", FormatNumber(threshold));
    arg("patience", std::to_string(patience));
    arg("min-samples", std::to_string(min_samples));
  }

  if (body_exp) {
    const lab::BodyExperimentOptions b;
    const auto body_reaches = f.Integer("body_reaches", b.body_reaches, 0, kMaxReaches);
    const auto test_reaches = f.Integer("test_reaches", b.test_reaches, 1, kMaxReaches);
    const double min_time = f.Number("min_time", b.min_time_s, 0, cli::kMaxMovementTime_s, true);
    const double max_time = f.Number("max_time", b.max_time_s, 0, cli::kMaxMovementTime_s, true);
    if (min_time > max_time) {
      Fail("min_time: must not exceed max_time (" + FormatNumber(min_time) + " > " +
           FormatNumber(max_time) + ")");
    }
    o["body_reaches"] = body_reaches;
    o["test_reaches"] = test_reaches;
    o["min_time"] = min_time;
    o["max_time"] = max_time;
    arg("body-reaches", std::to_string(body_reaches));
    arg("test-reaches", std::to_string(test_reaches));
    arg("min-time", FormatNumber(min_time));
    arg("max-time", FormatNumber(max_time));
    if (f.has("position_scale")) {
      const double scale = f.Number("position_scale", 0, 0, 1, true);
      if (scale == 1) Fail("position_scale: must lie in (0, 1) m, got 1");
      o["position_scale"] = scale;
      arg("position-scale", FormatNumber(scale));
    }
  }

  if (imitation_exp) {
    const lab::ImitationExperimentOptions e;
    const auto body_reaches = f.Integer("body_reaches", e.body_reaches, 0, kMaxReaches);
    const auto attempts = f.Integer("attempts", e.imitation.attempts, 1, kMaxAttempts);
    const auto candidates =
        f.Integer("candidates", e.imitation.candidates, 1, cli::kMaxImitationCandidates);
    o["body_reaches"] = body_reaches;
    o["attempts"] = attempts;
    o["candidates"] = candidates;
    arg("body-reaches", std::to_string(body_reaches));
    arg("attempts", std::to_string(attempts));
    arg("candidates", std::to_string(candidates));
    const auto self_draws = f.Integer("self_draws", e.self_evaluation_draws, 1, kMaxSelfDraws);
    o["self_draws"] = self_draws;
    arg("self-draws", std::to_string(self_draws));
    // The ablations: passed on only when asked for, so a request without them runs the defaults.
    for (const Ablation& a : ImitationAblations()) {
      if (!f.has(a.field)) continue;
      std::string flag = a.field;
      std::replace(flag.begin(), flag.end(), '_', '-');
      if (a.names.empty()) {
        const bool on = f.Boolean(a.field, a.on);
        o[a.field] = on;
        arg(flag, on ? a.on_word : a.off_word);
      } else {
        const std::string value = f.Choice(a.field, a.fallback, a.names, a.field.c_str());
        o[a.field] = value;
        arg(flag, value);
      }
    }
  }
  return spec;
}

}  // namespace notereach::server::jobs
