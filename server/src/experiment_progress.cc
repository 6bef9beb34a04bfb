// `notereach experiment progress`: paper Fig. 12 (learning progress, real against estimated).
#include <cmath>

#include "experiment_common.h"
#include "notereach/lab/learning_curves.h"

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

constexpr int kDefaultRuns = 3;
constexpr int kMaxWindow = 10000;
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

}  // namespace

int ExperimentProgress(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  std::set<std::string> names = CommonOptionNames();
  names.insert({"strategy", "window", "plateau-window", "threshold", "patience", "min-samples"});
  const Options o(args, 2, names);
  lab::ExperimentOptions e = CommonOptions(o, io);
  if (!o.has("runs")) e.runs = kDefaultRuns;
  e.instrument.strategy = engine::ParseStrategy(o.get("strategy", "prior"));
  lab::ProgressOptions po;
  po.window = static_cast<int>(o.integer("window", po.window, 2, kMaxWindow));
  po.plateau.window = static_cast<int>(o.integer("plateau-window", po.window, 2, kMaxWindow));
  po.plateau.threshold = o.number("threshold", po.plateau.threshold);
  if (!std::isfinite(po.plateau.threshold) || po.plateau.threshold < 0)
    throw UsageError("--threshold must be a number >= 0");
  po.plateau.patience = static_cast<int>(o.integer("patience", po.plateau.patience, 1, 100000));
  po.plateau.min_samples =
      static_cast<int>(o.integer("min-samples", po.plateau.min_samples, 1, 100000));
  const fs::path out = o.get("out", "out/progress-" + std::to_string(e.seed));
  fs::create_directories(out);

  ProgressBar bar(err, "progress");
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<lab::ProgressReport> reports = lab::RunProgressReports(e, po, std::ref(bar));
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::ostringstream curves_csv, runs_csv;
  curves_csv
      << "run,sample,real_precision,estimated_precision,real_derivative,estimated_derivative\n";
  runs_csv << "run,seed,derivative_correlation,precision_correlation,estimated_plateau,real_"
              "plateau,samples_to_target\n";
  json summary;
  summary["experiment"] = "progress";
  summary["config"] = {{"runs", e.runs},
                       {"samples", e.samples},
                       {"seed", e.seed},
                       {"layout", e.layout.name},
                       {"timbre", sim::TimbreName(e.timbre)},
                       {"goals", e.goals},
                       {"strategy", engine::ToString(e.instrument.strategy)},
                       {"budget_candidates", e.instrument.candidates},
                       {"eval_draws", e.eval_draws},
                       {"jobs", e.jobs},
                       {"derivative_window", po.window},
                       {"plateau",
                        {{"window", po.plateau.window},
                         {"threshold", po.plateau.threshold},
                         {"patience", po.plateau.patience},
                         {"min_samples", po.plateau.min_samples}}}};
  summary["wall_s"] = wall_s;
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
  io.Write((out / "curves.csv").string(), curves_csv.str());
  io.Write((out / "runs.csv").string(), runs_csv.str());

  report::Document doc("Learning progress (paper Fig. 12): real against estimated precision");
  doc.Paragraph("Goals " + e.goals + " on the " + e.layout.name + " layout (" +
                sim::TimbreName(e.timbre) + "), strategy " +
                engine::ToString(e.instrument.strategy) + ", " + std::to_string(e.runs) +
                " run(s) of " + std::to_string(e.samples) + " samples, seed " +
                std::to_string(e.seed) + ", " + std::to_string(e.instrument.candidates) +
                " candidates per decision. After every sample: the real precision "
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
  FinishExperiment(doc, args, wall_s, out, summary, "progress", "runs.csv, curves.csv", io, err);
  return 0;
}

}  // namespace notereach::server::cli
