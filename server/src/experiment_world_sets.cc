// `notereach experiment calibration --worlds FILE`: the calibration experiment on every world of
// a set (a layout, a goal sequence, a seed and a number of runs each), one report per world and
// one for the set: the issue-13 bars per world and the reliability diagram of the pooled
// forecasts. A development set is worked on; a test set, drawn after the method is frozen, is
// measured once (README, "Calibration on worlds nobody tuned for").
#include "experiment_common.h"
#include "codec/json_fields.h"

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

struct World {
  std::string layout, goals;
  std::uint64_t seed = 0;
  int runs = 0;  // 0: the command's --runs (or its default)
};

struct WorldSet {
  std::string name;
  std::vector<World> worlds;
};

WorldSet ParseWorldSet(const json& doc) {
  JsonFields f(doc);
  if (!doc.is_object()) throw FieldError("worlds file: must be an object {\"name\": ..., \"worlds\": [...]}");
  f.OnlyKnown({"name", "worlds", "about"});
  WorldSet set;
  set.name = f.String("name", "worlds", 80);
  if (!doc.contains("worlds") || !doc["worlds"].is_array() || doc["worlds"].empty()) {
    throw FieldError("worlds: must be a non-empty array");
  }
  if (doc["worlds"].size() > 100) throw FieldError("worlds: at most 100 worlds");
  for (std::size_t i = 0; i < doc["worlds"].size(); ++i) {
    const json& w = doc["worlds"][i];
    const std::string at = "worlds[" + std::to_string(i) + "]";
    if (!w.is_object()) throw FieldError(at + ": must be an object");
    JsonFields wf(w);
    try {
      wf.OnlyKnown({"layout", "goals", "seed", "runs"});
      World world;
      world.layout = wf.String("layout", "unimodal", 4096);
      world.goals = wf.String("goals", "", 400);
      if (world.goals.empty()) throw FieldError("goals: must be a goal sequence such as \"C:0.5 F:1\"");
      if (!w.contains("seed")) throw FieldError("seed: must be given");
      world.seed = static_cast<std::uint64_t>(wf.Integer("seed", 0, 0, std::int64_t{1} << 53));
      world.runs = static_cast<int>(wf.Integer("runs", 0, 1, 1000));
      set.worlds.push_back(std::move(world));
    } catch (const FieldError& e) {
      throw FieldError(at + "." + e.what());
    }
  }
  return set;
}

// The command's options but --worlds, --out and --shard, as (key, value); `out` and `shard` receive
// --out's and --shard's values.
std::vector<std::pair<std::string, std::string>> PassedOptions(const std::vector<std::string>& args, std::string& out,
                                                               std::string& shard) {
  std::vector<std::pair<std::string, std::string>> kept;
  for (std::size_t i = 2; i < args.size(); ++i) {
    std::string key = args[i].rfind("--", 0) == 0 ? args[i].substr(2) : args[i], value;
    if (const auto eq = key.find('='); eq != std::string::npos) {
      value = key.substr(eq + 1);
      key = key.substr(0, eq);
    } else if (i + 1 < args.size()) {
      value = args[++i];
    }
    if (key == "out") out = value;
    if (key == "shard") shard = value;
    if (key == "worlds" || key == "out" || key == "shard") continue;
    if (key == "layout" || key == "goals" || key == "seed") {
      throw UsageError("--" + key + " is set per world by --worlds");
    }
    kept.emplace_back(key, value);
  }
  return kept;
}

// Pools reliability bins (summary.json's) of several worlds: counts add, means weigh by count.
struct Pool {
  std::vector<double> count, estimated, observed;
  void Add(const json& bins) {
    if (count.empty()) {
      count.assign(bins.size(), 0);
      estimated.assign(bins.size(), 0);
      observed.assign(bins.size(), 0);
    }
    for (std::size_t b = 0; b < bins.size() && b < count.size(); ++b) {
      const double n = bins[b]["predictions"].get<double>();
      count[b] += n;
      estimated[b] += n * bins[b]["mean_estimated"].get<double>();
      observed[b] += n * bins[b]["observed"].get<double>();
    }
  }
  double Ece() const {
    double total = 0, gap = 0;
    for (std::size_t b = 0; b < count.size(); ++b) {
      total += count[b];
      if (count[b] > 0) gap += std::abs(estimated[b] - observed[b]);
    }
    return total > 0 ? gap / total : 0;
  }
  report::Series Points(const std::string& name, const std::string& color) const {
    report::Series s{.name = name, .style = report::Series::Style::kPoints, .color = color, .point_radius = 4};
    for (std::size_t b = 0; b < count.size(); ++b) {
      if (count[b] == 0) continue;
      s.x.push_back(estimated[b] / count[b]);
      s.y.push_back(observed[b] / count[b]);
    }
    return s;
  }
};

}  // namespace

// A shard of a world set splits the flattened (world, run) index: world k's run r is index
// (runs of worlds 0..k-1) + r, and shard I/N computes the indices i with i mod N = I.
int ExperimentCalibrationWorlds(const std::vector<std::string>& args, const std::string& worlds_path, Io& io, std::ostream& err,
                                const RunPlan* given,
                                const std::function<int(const std::vector<std::string>&, Io&, const RunPlan*)>& run_one) {
  WorldSet set;
  try {
    set = ParseWorldSet(ParseJson(io.ReadAll(worlds_path)));
  } catch (const FieldError& e) {
    throw UsageError("--worlds " + worlds_path + ": " + e.what());
  } catch (const nlohmann::json::exception& e) {
    throw UsageError("--worlds " + worlds_path + ": not JSON: " + e.what());
  }
  std::string out_flag, shard_flag;
  const std::vector<std::pair<std::string, std::string>> passed = PassedOptions(args, out_flag, shard_flag);
  RunPlan plan;
  if (given != nullptr) {
    if (!shard_flag.empty()) throw UsageError("--shard is not for this command line");
    plan = *given;
  } else if (!shard_flag.empty()) {
    plan.shard = ParseShard(shard_flag);
  }
  json config{{"set", set.name}, {"worlds", json::array()}};
  for (const World& w : set.worlds) {
    config["worlds"].push_back({{"layout", w.layout}, {"goals", w.goals}, {"seed", w.seed}, {"runs", w.runs}});
  }
  plan.CheckConfig(config);
  int jobs = 2;  // as CommonOptions, for timing.json
  for (const auto& [key, value] : passed)
    if (key == "jobs") jobs = std::atoi(value.c_str());
  const fs::path out = plan.Out(out_flag.empty() ? fs::path("out/calibration-" + set.name) : fs::path(out_flag));
  fs::create_directories(out);
  const auto t0 = std::chrono::steady_clock::now();
  int offset = 0;  // runs of the worlds before this one
  std::map<int, json> collected;  // a shard's runs, by flattened index

  json rows = json::array();
  std::vector<std::vector<std::string>> table;
  Pool pairwise, sequence, attempt;
  int passing = 0;
  for (std::size_t k = 0; k < set.worlds.size(); ++k) {
    const World& w = set.worlds[k];
    const fs::path dir = out / ("world-" + std::to_string(k + 1));
    std::vector<std::string> one{args[0], args[1], "--layout", w.layout, "--goals", w.goals, "--seed",
                                 std::to_string(w.seed), "--out", dir.string()};
    for (const auto& [key, value] : passed) {
      if (key == "runs" && w.runs > 0) continue;  // the world's own
      one.push_back("--" + key);
      one.push_back(value);
    }
    if (w.runs > 0) one.insert(one.end(), {"--runs", std::to_string(w.runs)});
    err << "world " << k + 1 << "/" << set.worlds.size() << ": " << w.layout << " \"" << w.goals << "\" seed " << w.seed
        << "\n";
    std::istringstream no_input;
    std::ostringstream summary_text;
    Io world_io(no_input, summary_text);
    RunPlan world_plan;
    int world_runs = 0;
    world_plan.runs_out = &world_runs;
    world_plan.offset = offset;
    world_plan.shard = plan.shard;
    world_plan.collect = &collected;
    world_plan.merged = plan.merged;
    world_plan.merge_out = dir;
    world_plan.merge_timing = plan.merge_timing;
    if (const int rc = run_one(one, world_io, &world_plan); rc != 0) return rc;
    offset += world_runs;
    if (plan.sharding()) continue;  // a shard has its runs' results, nothing to sum up
    const json s = ParseJson(summary_text.str());
    const json& pw = s["calibration_pairwise"];
    const json& sq = s["calibration_sequence"];
    const int pairs = static_cast<int>(s["pairs"].size());
    const int improved = s["pairs_improved_by_15_points"].get<int>();
    auto value = [](const json& c, const char* key) { return c.value(key, -1.0); };
    const bool ok_pairwise = pw.value("predictions", 0) > 0 && value(pw, "brier") < value(pw, "brier_constant_predictor") &&
                             value(pw, "brier") <= 0.2;
    const bool ok_sequence = sq.value("predictions", 0) > 0 && value(sq, "brier") < value(sq, "brier_constant_predictor");
    const bool ok_ece = pw.value("predictions", 0) > 0 && value(pw, "ece") <= 0.08;
    const bool ok_body = improved >= std::min(2, pairs);
    const bool ok = ok_pairwise && ok_sequence && ok_ece && ok_body;
    passing += ok;
    if (pw.value("predictions", 0) > 0) pairwise.Add(pw["reliability"]);
    if (sq.value("predictions", 0) > 0) sequence.Add(sq["reliability"]);
    if (s["calibration_per_attempt"].value("predictions", 0) > 0) attempt.Add(s["calibration_per_attempt"]["reliability"]);
    rows.push_back({{"layout", w.layout},
                    {"goals", w.goals},
                    {"seed", w.seed},
                    {"runs", s["config"]["runs"]},
                    {"pairwise", {{"brier", value(pw, "brier")}, {"constant", value(pw, "brier_constant_predictor")},
                                  {"ece", value(pw, "ece")}, {"observed", value(pw, "observed_mean")}}},
                    {"sequence", {{"brier", value(sq, "brier")}, {"constant", value(sq, "brier_constant_predictor")},
                                  {"ece", value(sq, "ece")}, {"observed", value(sq, "observed_mean")}}},
                    {"pairs", pairs},
                    {"pairs_improved_by_15_points", improved},
                    {"passes", {{"pairwise_brier", ok_pairwise}, {"sequence_brier", ok_sequence}, {"pairwise_ece", ok_ece},
                                {"body_model", ok_body}, {"all", ok}}},
                    {"report", "world-" + std::to_string(k + 1) + "/report.html"}});
    auto mark = [](bool b) { return std::string(b ? "" : " ✗"); };
    table.push_back({std::to_string(k + 1), w.layout, w.goals, std::to_string(w.seed),
                     Fmt(value(pw, "brier"), 3) + " / " + Fmt(value(pw, "brier_constant_predictor"), 3) + mark(ok_pairwise),
                     Fmt(value(pw, "ece"), 3) + mark(ok_ece),
                     Fmt(value(sq, "brier"), 3) + " / " + Fmt(value(sq, "brier_constant_predictor"), 3) + mark(ok_sequence),
                     std::to_string(improved) + "/" + std::to_string(pairs) + mark(ok_body)});
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (plan.sharding()) {
    WriteShard(out, "calibration", args, config, nullptr, *plan.shard, offset, collected, wall_s, jobs, io, err);
    return 0;
  }

  report::Chart reliability{.title = "Reliability of the self-evaluation, " + set.name + " set (pooled)",
                            .x_label = "mean estimated success", .y_label = "observed success"};
  reliability.x_range = reliability.y_range = std::pair{0.0, 1.0};
  reliability.series.push_back({.name = "perfect calibration", .x = {0, 1}, .y = {0, 1}, .color = "#999999"});
  reliability.series.push_back(pairwise.Points("pairwise (ECE " + Fmt(pairwise.Ece(), 3) + ")", "#0072b2"));
  reliability.series.push_back(sequence.Points("whole sequence (ECE " + Fmt(sequence.Ece(), 3) + ")", "#d55e00"));
  reliability.series.push_back(attempt.Points("per attempt (ECE " + Fmt(attempt.Ece(), 3) + ")", "#009e73"));
  io.Write((out / "reliability.svg").string(), report::RenderSvg(reliability, 560, 420));

  json summary{{"experiment", "calibration"},
               {"worlds_file", worlds_path},
               {"set", set.name},
               {"worlds", rows},
               {"worlds_passing", passing},
               {"pooled_ece", {{"pairwise", pairwise.Ece()}, {"sequence", sequence.Ece()}, {"per_attempt", attempt.Ece()}}}};
  report::Document doc("Self-evaluation on the " + set.name + " set of worlds");
  doc.Paragraph("Each world is run by `experiment calibration` with its layout, goals and seed (its own report is linked "
                "in summary.json, relative to this report). Bars (issue 13): pairwise Brier below the constant predictor at the observed rate and at "
                "most 0.20; whole-sequence Brier below its constant; pairwise expected calibration error (10 bins) at most "
                "0.08; the body model raises at least 2 pairs by 15 points or more. ✗ marks a bar missed. " +
                std::to_string(passing) + " of " + std::to_string(set.worlds.size()) + " worlds meet every bar.");
  doc.Table({"world", "layout", "goals", "seed", "pairwise Brier / constant", "pairwise ECE", "sequence Brier / constant",
             "pairs +15"},
            table);
  doc.Figure(reliability, "Observed against estimated success, pooled over the set's worlds, bins of 0.1");
  FinishExperiment(doc, args, plan.Timing(wall_s, jobs), out, summary, "calibration --worlds", "reliability.svg, world-*/", io, err);
  return 0;
}

}  // namespace notereach::server::cli
