// `notereach experiment imitation` (paper Fig. 15) and `experiment calibration` (the robot's
// self-evaluation against what happened): both run explore → body → imitate without and with the
// body model; they differ in what the report shows.
#include "experiment_common.h"
#include "notereach/lab/imitation.h"

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

struct PairStats {
  int attempts = 0, successes = 0;
  double rate() const { return attempts ? static_cast<double>(successes) / attempts : 0.0; }
};

json Calibration(const std::vector<lab::PairAttempt>& attempts, std::vector<std::vector<std::string>>* table) {
  double brier = 0, mean = 0;
  int n = 0;
  for (const auto& a : attempts) {
    if (a.estimated < 0) continue;
    brier += (a.estimated - a.success) * (a.estimated - a.success);
    mean += a.success;
    ++n;
  }
  if (n == 0) return {{"attempts", 0}};
  brier /= n;
  mean /= n;
  double constant = 0;
  for (const auto& a : attempts) {
    if (a.estimated >= 0) constant += (mean - a.success) * (mean - a.success);
  }
  constant /= n;
  json bins = json::array();
  for (int b = 0; b < 5; ++b) {
    const double lo = 0.2 * b, hi = 0.2 * (b + 1);
    int count = 0, ok = 0;
    double est = 0;
    for (const auto& a : attempts) {
      if (a.estimated < 0 || a.estimated < lo || (a.estimated >= hi && b < 4)) continue;
      ++count;
      ok += a.success;
      est += a.estimated;
    }
    bins.push_back({{"estimated_from", lo}, {"estimated_to", hi}, {"attempts", count},
                    {"mean_estimated", count ? est / count : 0.0}, {"observed", count ? static_cast<double>(ok) / count : 0.0}});
    if (table) {
      table->push_back({Fmt(lo, 2) + "–" + Fmt(hi, 2), std::to_string(count), count ? Fmt(est / count) : "–",
                        count ? Fmt(static_cast<double>(ok) / count) : "–"});
    }
  }
  return {{"attempts", n}, {"brier", brier}, {"brier_constant_predictor", constant}, {"observed_mean", mean},
          {"reliability", bins}};
}

int Run(const std::vector<std::string>& args, Io& io, std::ostream& err, bool calibration_view) {
  const std::string name = calibration_view ? "calibration" : "imitation";
  std::set<std::string> names = CommonOptionNames();
  names.insert({"body-reaches", "attempts", "candidates"});
  const Options o(args, 2, names);
  lab::ImitationExperimentOptions e;
  e.common = CommonOptions(o, io);
  if (!o.has("layout")) e.common.layout = sim::Multimodal();
  if (!o.has("runs")) e.common.runs = 4;
  e.body_reaches = static_cast<int>(o.integer("body-reaches", e.body_reaches, 0, 100000));
  e.imitation.attempts = static_cast<int>(o.integer("attempts", e.imitation.attempts, 1, 100000));
  e.imitation.candidates = static_cast<int>(o.integer("candidates", e.imitation.candidates, 1, 1000));
  const fs::path out = o.get("out", "out/" + name + "-" + std::to_string(e.common.seed));
  fs::create_directories(out);
  ProgressBar bar(err, name);
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<lab::ImitationRun> runs = lab::RunImitationExperiment(e, std::ref(bar));
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const int n = static_cast<int>(sim::ParseSequence(e.common.goals).size());
  std::vector<PairStats> without(static_cast<std::size_t>(n)), with(static_cast<std::size_t>(n));
  std::vector<lab::PairAttempt> all_with;
  std::ostringstream csv;
  csv << "run,seed,body_model,from,to,estimated,success,movement_time_s,time_available_s\n";
  for (const lab::ImitationRun& r : runs) {
    for (const auto& [flag, list, stats] : {std::tuple{0, &r.without, &without}, std::tuple{1, &r.with, &with}}) {
      for (const lab::PairAttempt& a : *list) {
        csv << r.run << "," << r.seed << "," << flag << "," << a.from + 1 << "," << a.to + 1 << "," << Fmt(a.estimated, 4)
            << "," << a.success << "," << a.movement_time_s << "," << Fmt(a.time_available_s, 4) << "\n";
        (*stats)[static_cast<std::size_t>(a.from)].attempts++;
        (*stats)[static_cast<std::size_t>(a.from)].successes += a.success;
      }
    }
    all_with.insert(all_with.end(), r.with.begin(), r.with.end());
  }
  io.Write((out / "attempts.csv").string(), csv.str());

  json summary;
  summary["experiment"] = name;
  summary["config"] = {{"runs", e.common.runs}, {"instrument_samples", e.common.samples}, {"seed", e.common.seed},
                       {"layout", e.common.layout.name}, {"goals", e.common.goals}, {"body_reaches", e.body_reaches},
                       {"attempts_per_mode", e.imitation.attempts}};
  summary["wall_s"] = wall_s;
  std::vector<std::vector<std::string>> table;
  report::Series bars_without{.name = "without body model", .style = report::Series::Style::kBars};
  report::Series bars_with{.name = "with body model", .style = report::Series::Style::kBars};
  report::Chart chart{.title = "Success rate per pairwise goal", .x_label = "pair", .y_label = "success rate"};
  chart.y_range = std::pair{0.0, 1.0};
  for (int i = 0; i < n; ++i) {
    const std::string pair = std::to_string(i + 1) + "-" + std::to_string((i + 1) % n + 1);
    const PairStats& a = without[static_cast<std::size_t>(i)];
    const PairStats& b = with[static_cast<std::size_t>(i)];
    summary["pairs"][pair] = {{"without", {{"attempts", a.attempts}, {"successes", a.successes}, {"rate", a.rate()}}},
                              {"with", {{"attempts", b.attempts}, {"successes", b.successes}, {"rate", b.rate()}}},
                              {"improvement_points", 100 * (b.rate() - a.rate())}};
    table.push_back({pair, std::to_string(a.successes) + "/" + std::to_string(a.attempts), Fmt(a.rate()),
                     std::to_string(b.successes) + "/" + std::to_string(b.attempts), Fmt(b.rate()),
                     Fmt(100 * (b.rate() - a.rate()), 2)});
    bars_without.x.push_back(i + 1);
    bars_without.y.push_back(a.rate());
    bars_with.x.push_back(i + 1);
    bars_with.y.push_back(b.rate());
    chart.x_tick_labels.push_back({i + 1, pair});
  }
  chart.series = {bars_without, bars_with};
  std::vector<std::vector<std::string>> reliability;
  summary["calibration_pairwise"] = Calibration(all_with, &reliability);

  report::Document doc(calibration_view ? "Self-evaluation: predicted success against observed success"
                                        : "Imitation (paper Fig. 15): success per pairwise goal without and with the body model");
  doc.Paragraph(std::to_string(e.common.runs) + " worlds on the " + e.common.layout.name + " layout, goals " +
                e.common.goals + ": " + std::to_string(e.common.samples) + " samples of exploration, " +
                std::to_string(e.body_reaches) + " body-learning reaches, then " + std::to_string(e.imitation.attempts) +
                " pairwise attempts without the body model (first position of X(g), fastest reach) and as many with it "
                "(candidates of X(g) corrected by the body model, movement time chosen by the time-error CDF, the most "
                "likely to succeed). An attempt counts when the robot truly stood on the pair's first goal; it succeeds "
                "when the next note is the pair's second goal.");
  if (!calibration_view) {
    doc.Table({"pair", "without", "rate", "with", "rate", "Δ (points)"}, table);
    doc.Figure(chart, "Success rate per pairwise goal (Fig. 15)");
  }
  doc.Heading("Calibration of the estimated success (with the body model)");
  const json& c = summary["calibration_pairwise"];
  if (c.value("attempts", 0) > 0) {
    doc.Paragraph("Brier score " + Fmt(c["brier"].get<double>()) + " over " + std::to_string(c["attempts"].get<int>()) +
                  " attempts; a constant predictor at the observed mean (" + Fmt(c["observed_mean"].get<double>()) +
                  ") scores " + Fmt(c["brier_constant_predictor"].get<double>()) + ".");
    doc.Table({"estimated", "attempts", "mean estimated", "observed"}, reliability);
  }
  if (calibration_view) doc.Table({"pair", "without", "rate", "with", "rate", "Δ (points)"}, table);
  FinishExperiment(doc, args, wall_s, out, summary, name, "attempts.csv", io, err);
  return 0;
}

}  // namespace

int ExperimentImitation(const std::vector<std::string>& args, Io& io, std::ostream& err) { return Run(args, io, err, false); }
int ExperimentCalibration(const std::vector<std::string>& args, Io& io, std::ostream& err) { return Run(args, io, err, true); }

}  // namespace notereach::server::cli
