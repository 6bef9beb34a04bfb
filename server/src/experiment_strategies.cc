// `notereach experiment strategies`: paper Fig. 6.
#include "experiment_common.h"

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

json Config(const lab::ExperimentOptions& e) {
  json config = {{"runs", e.runs}, {"samples", e.samples}, {"seed", e.seed}, {"layout", e.layout.name},
                 {"timbre", sim::TimbreName(e.timbre)}, {"goals", e.goals}, {"budget_candidates", e.instrument.candidates},
                 {"eval_draws", e.eval_draws}, {"target_precision", e.target_precision}};
  config["learner"] = LearnerConfig(e);
  return config;
}

// Every output file from the config and every run's result (a one-process run and a merge of shards).
void WriteStrategies(const lab::ExperimentOptions& e, const std::vector<engine::Strategy>& strategies,
                     const std::vector<lab::PrecisionRun>& runs, const std::vector<std::string>& args, const json& timing,
                     const fs::path& out, Io& io, std::ostream& err);

}  // namespace

int ExperimentStrategies(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* given) {
  std::set<std::string> names = CommonOptionNames();
  names.insert("strategies");
  const Options o(args, 2, names);
  lab::ExperimentOptions e = CommonOptions(o, io);
  const RunPlan plan = PlanFor(o, given);
  plan.SetRuns(e.runs);
  e.run_indices = plan.Indices(e.runs);
  std::vector<engine::Strategy> strategies;
  if (o.has("strategies")) {
    std::istringstream list(o.get("strategies"));
    for (std::string name; std::getline(list, name, ',');) {
      const engine::Strategy s = engine::ParseStrategy(name);
      if (std::find(strategies.begin(), strategies.end(), s) == strategies.end()) strategies.push_back(s);
    }
  } else {
    strategies = {engine::Strategy::kRandom, engine::Strategy::kPrior, engine::Strategy::kPosterior};
  }
  if (strategies.empty()) throw UsageError("--strategies must list some of random,prior,posterior");
  const fs::path out = plan.Out(o.get("out", "out/strategies-" + std::to_string(e.seed)));
  const json config = Config(e);
  plan.CheckConfig(config);
  fs::create_directories(out);

  ProgressBar bar(err, "strategies");
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<lab::PrecisionRun> runs =
      ObtainRuns<lab::PrecisionRun>(plan, e.runs, [&] { return lab::RunStrategies(e, strategies, std::ref(bar)); },
                                    strategies.size(), [&](const lab::PrecisionRun& r) {
                                      if (r.real_precision.size() != static_cast<std::size_t>(e.samples))
                                        throw FieldError("real_precision: must have one value per sample");
                                      if (std::find_if(strategies.begin(), strategies.end(), [&](engine::Strategy s) {
                                            return engine::ToString(s) == r.strategy;
                                          }) == strategies.end())
                                        throw FieldError("strategy: " + r.strategy + " is not one of --strategies");
                                    });
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (FinishShard(plan, runs, "strategies", args, config, e.seed, e.runs, wall_s, e.jobs, out, io, err)) return 0;
  WriteStrategies(e, strategies, runs, args, plan.Timing(wall_s, e.jobs), out, io, err);
  return 0;
}

namespace {

void WriteStrategies(const lab::ExperimentOptions& e, const std::vector<engine::Strategy>& strategies,
                     const std::vector<lab::PrecisionRun>& runs, const std::vector<std::string>& args, const json& timing,
                     const fs::path& out, Io& io, std::ostream& err) {

  std::ostringstream runs_csv, curves_csv;
  // samples_to_target as the statistics count it: a run that never reached the target is censored at
  // samples + 1 (reached_target 0), as in summary.json and the report.
  runs_csv << "strategy,run,seed,samples_to_target,reached_target,mean_candidates_scored,mean_think_s\n";
  curves_csv << "strategy,run,sample,real_precision\n";
  std::map<std::string, std::vector<double>> to_target;  // never reached counts as samples + 1
  std::map<std::string, std::vector<const lab::PrecisionRun*>> by_strategy;
  for (const lab::PrecisionRun& r : runs) {
    const int counted = r.samples_to_target > 0 ? r.samples_to_target : e.samples + 1;
    runs_csv << r.strategy << "," << r.run << "," << r.seed << "," << counted << "," << (r.samples_to_target > 0) << ","
             << Fmt(r.mean_candidates_scored, 5) << "," << Fmt(r.mean_think_s, 4) << "\n";
    for (std::size_t i = 0; i < r.real_precision.size(); ++i) {
      curves_csv << r.strategy << "," << r.run << "," << i + 1 << "," << Fmt(r.real_precision[i], 4) << "\n";
    }
    to_target[r.strategy].push_back(counted);
    by_strategy[r.strategy].push_back(&r);
  }
  io.Write((out / "runs.csv").string(), runs_csv.str());
  io.Write((out / "curves.csv").string(), curves_csv.str());

  json summary;
  summary["experiment"] = "strategies";
  summary["config"] = Config(e);
  summary["censoring"] = "a run that never reaches the target counts as samples + 1";
  report::Document doc("Strategies (paper Fig. 6): samples needed to reach " + Fmt(100 * e.target_precision) + " % precision");
  doc.Paragraph("Goals " + e.goals + " on the " + e.layout.name + " layout (" + sim::TimbreName(e.timbre) + "), " +
                std::to_string(e.runs) + " runs per strategy of " + std::to_string(e.samples) + " samples, seed " +
                std::to_string(e.seed) + ", " + BudgetText(e.instrument) + " per decision. " +
                "Run r of every strategy shares its world (arm, touch noise stream, BoF model). Runs that never reach the "
                "target count as " + std::to_string(e.samples + 1) + ".");
  std::vector<std::vector<std::string>> table;
  std::vector<report::Chart> hists;
  report::Chart curves{.title = "Mean real precision (band: quartiles over runs)", .x_label = "samples", .y_label = "precision"};
  curves.hlines.push_back({e.target_precision, "target"});
  curves.y_range = std::pair{0.0, 1.0};
  const int bins = 10;
  for (const engine::Strategy s : strategies) {
    const std::string name = engine::ToString(s);
    const std::vector<double>& v = to_target[name];
    const engine::Summary st = engine::Summarize(v);
    int reached = 0;
    for (double x : v) reached += x <= e.samples;
    summary["strategies"][name] = {{"median", st.median}, {"q1", st.q1}, {"q3", st.q3}, {"mean", st.mean},
                                   {"reached", reached}, {"runs", st.n}};
    table.push_back({name, Fmt(st.median), Fmt(st.q1) + "–" + Fmt(st.q3), std::to_string(reached) + "/" + std::to_string(st.n)});
    const engine::Histogram h = engine::MakeHistogram(v, 0, e.samples + 1, bins);
    report::Series bars{.name = name, .style = report::Series::Style::kBars};
    const auto edges = h.edges();
    for (int b = 0; b < bins; ++b) {
      bars.x.push_back(0.5 * (edges[static_cast<std::size_t>(b)] + edges[static_cast<std::size_t>(b) + 1]));
      bars.y.push_back(h.counts[static_cast<std::size_t>(b)]);
    }
    hists.push_back(report::Chart{.title = name, .x_label = "samples to target", .y_label = "runs", .series = {bars}});
    report::Series mean{.name = name};
    for (int i = 0; i < e.samples; ++i) {
      std::vector<double> at;
      for (const lab::PrecisionRun* r : by_strategy[name]) at.push_back(r->real_precision[static_cast<std::size_t>(i)]);
      mean.x.push_back(i + 1);
      mean.y.push_back(engine::Summarize(at).mean);
      mean.lo.push_back(engine::Quantile(at, 0.25));
      mean.hi.push_back(engine::Quantile(at, 0.75));
    }
    summary["strategies"][name]["mean_curve"] = mean.y;
    curves.series.push_back(std::move(mean));
  }
  std::vector<std::vector<std::string>> tests;
  for (std::size_t a = 0; a < strategies.size(); ++a)
    for (std::size_t b = a + 1; b < strategies.size(); ++b) {
      const std::string na = engine::ToString(strategies[a]), nb = engine::ToString(strategies[b]);
      const engine::MannWhitneyResult mw = engine::MannWhitneyU(to_target[na], to_target[nb]);
      const double ratio = engine::Median(to_target[nb]) / engine::Median(to_target[na]);
      summary["tests"][nb + "_vs_" + na] = {{"p_value", mw.p_value}, {"u", mw.u_b}, {"exact", mw.exact},
                                            {"median_ratio", ratio}};
      tests.push_back({nb + " vs " + na, Fmt(mw.p_value), Fmt(ratio), mw.exact ? "exact" : "normal, tie-corrected"});
    }
  doc.Heading("Samples to target");
  doc.Table({"strategy", "median", "quartiles", "reached"}, table);
  doc.FigureGrid(hists, static_cast<int>(hists.size()), "Histograms of samples needed to reach the target (Fig. 6)");
  doc.Heading("Learning curves");
  doc.Figure(curves, "Mean real precision over the four goals against samples learnt");
  doc.Heading("Mann–Whitney U tests (two-sided)");
  doc.Table({"comparison", "p", "median ratio", "method"}, tests);
  FinishExperiment(doc, args, timing, out, summary, "strategies", "runs.csv, curves.csv", io, err);
}

}  // namespace

}  // namespace notereach::server::cli
