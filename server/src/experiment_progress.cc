// `notereach experiment progress`: paper Fig. 12 (learning progress, real against estimated).
#include <cmath>

#include "experiment_common.h"
#include "notereach/lab/learning_curves.h"

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

using experiment_limits::kMaxWindow;
constexpr const char* kRealColor = "#d55e00";
constexpr const char* kEstimatedColor = "#0072b2";

json NumberOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
json SampleOrNull(const std::optional<int>& s) { return s ? json(*s) : json(nullptr); }
// Empty where undefined, so CSV readers see a missing value rather than "nan".
std::string CsvNumber(double v) { return std::isfinite(v) ? Fmt(v, 4) : ""; }
std::string SampleText(const std::optional<int>& s) { return s ? std::to_string(*s) : "none"; }

report::Series Curve(const std::string& name, const std::vector<double>& y, const char* color) {
  report::Series s{.name = name, .color = color};
  for (std::size_t i = 0; i < y.size(); ++i) {
    s.x.push_back(static_cast<double>(i + 1));
    s.y.push_back(y[i]);
  }
  return s;
}

void AddPlateaus(report::Chart& c, const lab::ProgressReport& r) {
  if (r.estimated_plateau) c.vlines.push_back({*r.estimated_plateau, "est"});
  if (r.real_plateau) c.vlines.push_back({*r.real_plateau, "real"});
}

std::vector<double> MeanCurve(const std::vector<lab::ProgressReport>& reports,
                              std::vector<double> lab::ProgressReport::*curve) {
  std::vector<double> mean;
  for (const lab::ProgressReport& r : reports) {
    const std::vector<double>& c = r.*curve;
    if (mean.size() < c.size()) mean.resize(c.size(), 0.0);
    for (std::size_t i = 0; i < c.size(); ++i) mean[i] += c[i] / static_cast<double>(reports.size());
  }
  return mean;
}

// The mean curves at a few sample counts, their peak and the mean of their last 20 samples.
json CurveSummary(const std::vector<double>& real, const std::vector<double>& est) {
  json j;
  if (real.empty()) return j;
  const std::size_t n = real.size();
  for (std::size_t at : {20, 50, 100, 200, 400, 600, 800, 1000}) {
    if (at <= n) j["at"][std::to_string(at)] = {{"real", real[at - 1]}, {"estimated", est[at - 1]}};
  }
  const auto peak = std::max_element(real.begin(), real.end());
  j["real_peak"] = {{"sample", peak - real.begin() + 1}, {"value", *peak}};
  const std::size_t tail = std::min<std::size_t>(20, n);
  double last = 0, last_est = 0;
  for (std::size_t i = n - tail; i < n; ++i) last += real[i], last_est += est[i];
  last /= static_cast<double>(tail);
  last_est /= static_cast<double>(tail);
  j["real_last20"] = last;
  j["estimated_last20"] = last_est;
  return j;
}

// Mean over runs and goals of |estimated − real| precision after a few sample counts (issue 12:
// ≤ 0.10 after 100 samples), and the mean signed difference (estimated − real).
json EstimateError(const std::vector<lab::ProgressReport>& reports) {
  json j;
  for (std::size_t at : {20, 50, 100, 200, 400, 1000}) {
    double abs_sum = 0, signed_sum = 0;
    int n = 0;
    for (const lab::ProgressReport& r : reports) {
      if (r.real_by_goal.size() < at || r.estimated_by_goal.size() < at) continue;
      for (std::size_t g = 0; g < r.real_by_goal[at - 1].size(); ++g) {
        const double d = r.estimated_by_goal[at - 1][g] - r.real_by_goal[at - 1][g];
        abs_sum += std::abs(d);
        signed_sum += d;
        ++n;
      }
    }
    if (n > 0) j[std::to_string(at)] = {{"mean_abs", abs_sum / n}, {"mean_signed", signed_sum / n}};
  }
  return j;
}

std::string DiagnosisCsv(const std::vector<lab::ProgressReport>& reports) {
  std::ostringstream csv;
  csv << "run,sample,components,mixed_components,mixed_share,max_keys_per_component,goal,goal_spread_mm,estimated_map\n";
  for (const lab::ProgressReport& r : reports) {
    for (std::size_t i = 0; i < r.diagnosis.size(); ++i) {
      const lab::ModelDiagnosis& d = r.diagnosis[i];
      for (std::size_t g = 0; g < d.goal_spread_mm.size(); ++g) {
        csv << r.run << "," << i + 1 << "," << d.components << "," << d.mixed_components << ","
            << Fmt(d.mixed_share, 4) << "," << d.max_keys_per_component << "," << g + 1 << ","
            << Fmt(d.goal_spread_mm[g], 4) << "," << Fmt(d.estimated_map[g], 4) << "\n";
      }
    }
  }
  return csv.str();
}

void AddDiagnosis(report::Document& doc, const std::vector<lab::ProgressReport>& reports) {
  doc.Heading("Diagnosis (oracle-side: uses the keys the samples came from, which the robot never sees)");
  const auto mean_of = [&](auto field) {
    std::vector<double> mean;
    for (const lab::ProgressReport& r : reports) {
      if (mean.size() < r.diagnosis.size()) mean.resize(r.diagnosis.size(), 0.0);
      for (std::size_t i = 0; i < r.diagnosis.size(); ++i)
        mean[i] += field(r.diagnosis[i]) / static_cast<double>(reports.size());
    }
    return mean;
  };
  report::Chart comps{.title = "Components", .x_label = "samples", .y_label = "components"};
  comps.series = {Curve("all", mean_of([](const lab::ModelDiagnosis& d) { return double(d.components); }), kEstimatedColor),
                  Curve("mixing ≥ 2 keys", mean_of([](const lab::ModelDiagnosis& d) { return double(d.mixed_components); }), kRealColor)};
  report::Chart share{.title = "Share of the samples in mixed components", .x_label = "samples", .y_label = "share"};
  share.series = {Curve("mixed share", mean_of([](const lab::ModelDiagnosis& d) { return d.mixed_share; }), kRealColor)};
  share.y_range = std::pair{0.0, 1.0};
  report::Chart spread{.title = "Spread of p(X|S=g), mean over goals", .x_label = "samples", .y_label = "√trace Cov (mm)"};
  const auto over_goals = [](std::vector<double> lab::ModelDiagnosis::*field) {
    return [field](const lab::ModelDiagnosis& d) {
      const std::vector<double>& v = d.*field;
      double s = 0;
      for (double x : v) s += x / static_cast<double>(v.size());
      return s;
    };
  };
  spread.series = {Curve("spread", mean_of(over_goals(&lab::ModelDiagnosis::goal_spread_mm)), kEstimatedColor)};
  report::Chart map{.title = "Estimated precision, ŝ(x) from the most responsible component", .x_label = "samples", .y_label = "precision"};
  map.series = {Curve("most responsible ŝ", mean_of(over_goals(&lab::ModelDiagnosis::estimated_map)), kEstimatedColor)};
  map.y_range = std::pair{0.0, 1.0};
  doc.FigureGrid({comps, share, spread, map}, 2,
                 "Mean over the runs after every sample: components (a component is mixed when at least two keys hold ≥ " +
                     Fmt(lab::kMixedKeyShare * 100, 0) + " % of its responsibility mass), the share of the samples' mass "
                     "they hold, and how spread the robot's belief of where each goal sounds is (diagnosis.csv has each run and goal)",
                 360, 260);
}

json Config(const lab::ExperimentOptions& e, const lab::ProgressOptions& po) {
  json config = {{"runs", e.runs},
                 {"samples", e.samples},
                 {"seed", e.seed},
                 {"layout", e.layout.name},
                 {"timbre", sim::TimbreName(e.timbre)},
                 {"goals", e.goals},
                 {"strategy", engine::ToString(e.instrument.strategy)},
                 {"budget_candidates", e.instrument.candidates},
                 {"eval_draws", e.eval_draws},
                 {"derivative_window", po.window},
                 {"plateau",
                  {{"window", po.plateau.window},
                   {"threshold", po.plateau.threshold},
                   {"patience", po.plateau.patience},
                   {"min_samples", po.plateau.min_samples}}}};
  config["learner"] = LearnerConfig(e);
  return config;
}

// Every output file from the config and every run's report (a one-process run and a merge of shards).
void WriteProgress(const lab::ExperimentOptions& e, const lab::ProgressOptions& po,
                   const std::vector<lab::ProgressReport>& reports, const std::vector<std::string>& args,
                   const json& timing, const fs::path& out, Io& io, std::ostream& err);

}  // namespace

int ExperimentProgress(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* given) {
  std::set<std::string> names = CommonOptionNames();
  names.insert({"strategy", "diagnose", "window", "plateau-window", "threshold", "patience", "min-samples"});
  const Options o(args, 2, names);
  lab::ExperimentOptions e = CommonOptions(o, io);
  if (!o.has("runs")) e.runs = experiment_limits::kProgressRuns;
  e.instrument.strategy = engine::ParseStrategy(o.get("strategy", "prior"));
  e.diagnose = o.integer("diagnose", 0, 0, 1) == 1;
  lab::ProgressOptions po;
  po.window = static_cast<int>(o.integer("window", po.window, 2, kMaxWindow));
  po.plateau.window = static_cast<int>(o.integer("plateau-window", po.window, 2, kMaxWindow));
  po.plateau.threshold = o.number("threshold", po.plateau.threshold);
  if (!std::isfinite(po.plateau.threshold) || po.plateau.threshold < 0)
    throw UsageError("--threshold must be a number >= 0");
  po.plateau.patience = static_cast<int>(o.integer("patience", po.plateau.patience, 1, experiment_limits::kMaxPatience));
  po.plateau.min_samples =
      static_cast<int>(o.integer("min-samples", po.plateau.min_samples, 1, experiment_limits::kMaxSamples));
  const RunPlan plan = PlanFor(o, given);
  plan.SetRuns(e.runs);
  e.run_indices = plan.Indices(e.runs);
  const fs::path out = plan.Out(o.get("out", "out/progress-" + std::to_string(e.seed)));
  const json config = Config(e, po);
  plan.CheckConfig(config);
  fs::create_directories(out);

  ProgressBar bar(err, "progress");
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<lab::ProgressReport> reports = ObtainRuns<lab::ProgressReport>(
      plan, e.runs, [&] { return lab::RunProgressReports(e, po, std::ref(bar)); }, 1, [&](const lab::ProgressReport& r) {
        const auto n = static_cast<std::size_t>(e.samples);
        if (r.real_precision.size() != n || r.estimated_precision.size() != n || r.real_derivative.size() != n ||
            r.estimated_derivative.size() != n)
          throw FieldError("real_precision: the curves must have one value per sample");
        if (e.diagnose && r.diagnosis.size() != n) throw FieldError("diagnosis: must have one per sample");
      });
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (FinishShard(plan, reports, "progress", args, config, e.seed, e.runs, wall_s, e.jobs, out, io, err)) return 0;
  WriteProgress(e, po, reports, args, plan.Timing(wall_s, e.jobs), out, io, err);
  return 0;
}

namespace {

void WriteProgress(const lab::ExperimentOptions& e, const lab::ProgressOptions& po,
                   const std::vector<lab::ProgressReport>& reports, const std::vector<std::string>& args,
                   const json& timing, const fs::path& out, Io& io, std::ostream& err) {

  std::ostringstream curves_csv, runs_csv;
  curves_csv
      << "run,sample,real_precision,estimated_precision,real_derivative,estimated_derivative\n";
  runs_csv << "run,seed,derivative_correlation,precision_correlation,estimated_plateau,real_"
              "plateau,samples_to_target\n";
  json summary;
  summary["experiment"] = "progress";
  summary["config"] = Config(e, po);
  summary["correlation_over"] =
      "samples 2..N (sample 1 has no slope); null where undefined (a constant curve)";
  std::vector<double> correlations, precision_correlations;
  std::vector<std::vector<std::string>> table;
  for (const lab::ProgressReport& r : reports) {
    for (std::size_t i = 0; i < r.real_precision.size(); ++i) {
      curves_csv << r.run << "," << i + 1 << "," << Fmt(r.real_precision[i], 5) << ","
                 << Fmt(r.estimated_precision[i], 5) << "," << Fmt(r.real_derivative[i], 5) << ","
                 << Fmt(r.estimated_derivative[i], 5) << "\n";
    }
    runs_csv << r.run << "," << r.seed << "," << CsvNumber(r.derivative_correlation) << ","
             << CsvNumber(r.precision_correlation) << ","
             << (r.estimated_plateau ? std::to_string(*r.estimated_plateau) : "") << ","
             << (r.real_plateau ? std::to_string(*r.real_plateau) : "") << ","
             << r.samples_to_target << "\n";
    if (std::isfinite(r.derivative_correlation)) correlations.push_back(r.derivative_correlation);
    if (std::isfinite(r.precision_correlation))
      precision_correlations.push_back(r.precision_correlation);
    const double real_at_stop =
        r.estimated_plateau ? r.real_precision[static_cast<std::size_t>(*r.estimated_plateau - 1)]
                            : std::nan("");
    summary["runs"].push_back({{"run", r.run},
                               {"seed", r.seed},
                               {"derivative_correlation", NumberOrNull(r.derivative_correlation)},
                               {"precision_correlation", NumberOrNull(r.precision_correlation)},
                               {"estimated_plateau", SampleOrNull(r.estimated_plateau)},
                               {"real_plateau", SampleOrNull(r.real_plateau)},
                               {"real_precision_at_estimated_plateau", NumberOrNull(real_at_stop)},
                               {"final_real", r.real_precision.back()},
                               {"final_estimated", r.estimated_precision.back()},
                               {"final_real_by_goal", r.real_by_goal.empty() ? json::array() : json(r.real_by_goal.back())},
                               {"final_estimated_by_goal", r.estimated_by_goal.empty() ? json::array() : json(r.estimated_by_goal.back())},
                               {"samples_to_target", r.samples_to_target}});
    table.push_back(
        {std::to_string(r.run), std::to_string(r.seed),
         report::FormatNumber(r.derivative_correlation),
         report::FormatNumber(r.precision_correlation), SampleText(r.estimated_plateau),
         SampleText(r.real_plateau), std::isfinite(real_at_stop) ? Fmt(real_at_stop, 2) : "–",
         Fmt(r.real_precision.back(), 2) + " / " + Fmt(r.estimated_precision.back(), 2)});
  }
  const double mean_corr =
      correlations.empty() ? std::nan("") : engine::Summarize(correlations).mean;
  const double mean_pcorr = precision_correlations.empty()
                                ? std::nan("")
                                : engine::Summarize(precision_correlations).mean;
  summary["mean_derivative_correlation"] = NumberOrNull(mean_corr);
  summary["mean_precision_correlation"] = NumberOrNull(mean_pcorr);
  summary["defined_correlations"] = correlations.size();
  table.push_back({"mean", "", report::FormatNumber(mean_corr), report::FormatNumber(mean_pcorr),
                   "", "", "", ""});
  const std::vector<double> mean_real = MeanCurve(reports, &lab::ProgressReport::real_precision);
  const std::vector<double> mean_est = MeanCurve(reports, &lab::ProgressReport::estimated_precision);
  summary["mean_curve"] = CurveSummary(mean_real, mean_est);
  summary["estimate_error"] = EstimateError(reports);
  io.Write((out / "curves.csv").string(), curves_csv.str());
  io.Write((out / "runs.csv").string(), runs_csv.str());
  if (e.diagnose) io.Write((out / "diagnosis.csv").string(), DiagnosisCsv(reports));

  report::Document doc("Learning progress (paper Fig. 12): real against estimated precision");
  doc.Paragraph("Goals " + e.goals + " on the " + e.layout.name + " layout (" +
                sim::TimbreName(e.timbre) + "), strategy " +
                engine::ToString(e.instrument.strategy) + ", " + std::to_string(e.runs) +
                " run(s) of " + std::to_string(e.samples) + " samples, seed " +
                std::to_string(e.seed) + ", " + BudgetText(e.instrument) +
                " per decision. After every sample: the real precision "
                "(oracle, §IV-A) and the precision the robot estimates from its model alone "
                "(§IV-D), each the mean over the "
                "goals of " +
                std::to_string(e.eval_draws) +
                " draws. Learning progress is their derivative: the "
                "least-squares slope over the trailing " +
                std::to_string(po.window) +
                " samples (precision per sample). "
                "The plateau detector flags the first sample ≥ " +
                std::to_string(po.plateau.min_samples) + " after " +
                std::to_string(po.plateau.patience) + " consecutive samples with |progress| ≤ " +
                Fmt(po.plateau.threshold) + " (window " + std::to_string(po.plateau.window) +
                "); on the estimated curve that is what the robot can detect "
                "alone, on the real one it is for comparison.");
  doc.Heading("Correlation of the derivatives");
  doc.Table({"run", "seed", "r (derivatives)", "r (precisions)", "plateau est", "plateau real",
             "real at est plateau", "final real / est"},
            table);
  doc.Paragraph("Pearson correlation over samples 2.." + std::to_string(e.samples) +
                "; acceptance bar (issue 4): ≥ 0.5.");
  doc.Heading("Mean over the runs");
  {
    report::Chart prec{.title = "Mean precision over runs and goals", .x_label = "samples", .y_label = "precision"};
    prec.series = {Curve("real (oracle)", mean_real, kRealColor), Curve("estimated (model)", mean_est, kEstimatedColor)};
    prec.y_range = std::pair{0.0, 1.0};
    doc.FigureGrid({prec}, 1, "Mean of the " + std::to_string(reports.size()) + " runs' curves", 640, 300);
  }
  if (e.diagnose) AddDiagnosis(doc, reports);
  for (const lab::ProgressReport& r : reports) {
    doc.Heading("Run " + std::to_string(r.run) + " (seed " + std::to_string(r.seed) + ")");
    report::Chart prec{
        .title = "Mean precision over the goals", .x_label = "samples", .y_label = "precision"};
    prec.series = {Curve("real (oracle)", r.real_precision, kRealColor),
                   Curve("estimated (model)", r.estimated_precision, kEstimatedColor)};
    prec.y_range = std::pair{0.0, 1.0};
    AddPlateaus(prec, r);
    report::Chart der{.title = "Derivative (window " + std::to_string(po.window) +
                               "), r = " + Fmt(r.derivative_correlation, 2),
                      .x_label = "samples",
                      .y_label = "precision / sample"};
    der.series = {Curve("real", r.real_derivative, kRealColor),
                  Curve("estimated", r.estimated_derivative, kEstimatedColor)};
    der.hlines.push_back({0.0, ""});
    AddPlateaus(der, r);
    doc.FigureGrid({prec, der}, 2,
                   "Run " + std::to_string(r.run) +
                       ": precision (top of Fig. 12) and its derivative (bottom); dashed: "
                       "plateaus (labelled est / real) detected on the estimated curve (" +
                       SampleText(r.estimated_plateau) + ") and on the real one (" +
                       SampleText(r.real_plateau) + ")",
                   480, 300);
  }
  FinishExperiment(doc, args, timing, out, summary, "progress", "runs.csv, curves.csv", io, err);
}

}  // namespace

}  // namespace notereach::server::cli
