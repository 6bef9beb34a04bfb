// `notereach experiment body`: paper Fig. 9, reaching errors without and with the body model.
#include "experiment_common.h"
#include "notereach/lab/body.h"

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

json Config(const lab::BodyExperimentOptions& b) {
  json config = {{"runs", b.common.runs}, {"instrument_samples", b.common.samples}, {"seed", b.common.seed},
                 {"layout", b.common.layout.name}, {"body_reaches", b.body_reaches}, {"test_reaches", b.test_reaches},
                 {"movement_time_s", {b.min_time_s, b.max_time_s}}, {"perturbation_mm", 1e3 * b.perturbation_m},
                 {"command_margin_mm", 1e3 * b.command_margin_m}, {"practice", b.practise_corrected ? "corrected" : "target"},
                 {"edge_mm", 1e3 * b.edge_touch_m},
                 {"body_inputs", b.body.inputs == engine::BodyInputs::kApproach ? "approach" : "start"},
                 {"body_initial_scale", std::vector<double>(b.body.gmm.initial_scale.data(),
                                                            b.body.gmm.initial_scale.data() + b.body.gmm.initial_scale.size())}};
  config["learner"] = LearnerConfig(b.common);
  return config;
}

// Every output file from the config and every run's result (a one-process run and a merge of shards).
void WriteBody(const lab::BodyExperimentOptions& b, bool diagnose, const std::vector<lab::BodyRun>& runs,
               const std::vector<std::string>& args, const json& timing, const fs::path& out, Io& io, std::ostream& err);

}  // namespace

int ExperimentBody(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* given) {
  std::set<std::string> names = CommonOptionNames();
  names.insert({"body-reaches", "test-reaches", "min-time", "max-time", "position-scale", "approach-scale", "inputs", "diagnose", "perturbation-mm", "command-margin-mm", "practice", "edge-mm"});
  const Options o(args, 2, names);
  lab::BodyExperimentOptions b;
  b.common = CommonOptions(o, io);
  namespace limits = experiment_limits;
  if (!o.has("runs")) b.common.runs = limits::kBodyRuns;
  if (!o.has("samples")) b.common.samples = limits::kBodySamples;
  b.body_reaches = static_cast<int>(o.integer("body-reaches", b.body_reaches, 0, limits::kMaxReaches));
  b.test_reaches = static_cast<int>(o.integer("test-reaches", b.test_reaches, 1, limits::kMaxReaches));
  b.min_time_s = o.number("min-time", b.min_time_s);
  b.max_time_s = o.number("max-time", b.max_time_s);
  const double perturbation_mm = o.number("perturbation-mm", 1e3 * b.perturbation_m);
  if (!(perturbation_mm >= 0 && perturbation_mm <= 100)) throw UsageError("--perturbation-mm must lie in [0, 100]");
  b.perturbation_m = perturbation_mm / 1e3;
  const double margin_mm = o.number("command-margin-mm", 1e3 * b.command_margin_m);
  if (!(margin_mm >= 0 && margin_mm <= 60)) throw UsageError("--command-margin-mm must lie in [0, 60]");
  b.command_margin_m = margin_mm / 1e3;
  if (o.has("practice")) {
    const std::string practice = o.get("practice");
    if (practice != "corrected" && practice != "target") throw UsageError("--practice must be corrected or target");
    b.practise_corrected = practice == "corrected";
  }
  const double edge_mm = o.number("edge-mm", 1e3 * b.edge_touch_m);
  if (!(edge_mm <= 10)) throw UsageError("--edge-mm must be at most 10 (negative: learn from every reach)");
  b.edge_touch_m = edge_mm / 1e3;
  if (o.has("inputs")) {
    const std::string inputs = o.get("inputs");
    if (inputs == "start") {
      // The paper's eq. (7) inputs, at the lab's position scale.
      b.body.inputs = engine::BodyInputs::kStart;
      b.body.gmm.initial_scale.segment<4>(engine::BodyModel::kStart).setConstant(lab::kLabStartScaleM);
    } else if (inputs != "approach") {
      throw UsageError("--inputs must be start or approach");
    }
  }
  if (o.has("position-scale")) {
    const double scale = o.number("position-scale", 0.04);
    if (!(scale > 0 && scale < 1)) throw UsageError("--position-scale must lie in (0, 1) m");
    b.body.gmm.initial_scale.segment<2>(engine::BodyModel::kGoal).setConstant(scale);
    if (b.body.inputs == engine::BodyInputs::kStart) {
      b.body.gmm.initial_scale.segment<2>(engine::BodyModel::kStart).setConstant(scale);
    }
  }
  if (o.has("approach-scale")) {
    const double scale = o.number("approach-scale", lab::kLabApproachScale);
    if (!(scale > 0 && scale <= 10)) throw UsageError("--approach-scale must lie in (0, 10]");
    if (b.body.inputs != engine::BodyInputs::kApproach) throw UsageError("--approach-scale needs --inputs approach");
    b.body.gmm.initial_scale.segment<2>(engine::BodyModel::kStart).setConstant(scale);
  }
  const RunPlan plan = PlanFor(o, given);
  plan.SetRuns(b.common.runs);
  b.common.run_indices = plan.Indices(b.common.runs);
  const fs::path out = plan.Out(o.get("out", "out/body-" + std::to_string(b.common.seed)));
  json config = Config(b);
  config["diagnose"] = o.has("diagnose");  // not in summary.json: it adds files, not results
  plan.CheckConfig(config);
  fs::create_directories(out);
  ProgressBar bar(err, "body");
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<lab::BodyRun> runs =
      ObtainRuns<lab::BodyRun>(plan, b.common.runs, [&] { return lab::RunBodyExperiment(b, std::ref(bar)); }, 1,
                               [](const lab::BodyRun& r) {
                                 const std::size_t n = r.error_with_mm.size();
                                 if (r.error_without_mm.size() != n || r.time_error_with_s.size() != n ||
                                     r.time_error_without_s.size() != n)
                                   throw FieldError("error_with_mm: the errors must have one value per test reach");
                               });
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (FinishShard(plan, runs, "body", args, config, b.common.seed, b.common.runs, wall_s, b.common.jobs, out, io, err)) return 0;
  WriteBody(b, o.has("diagnose"), runs, args, plan.Timing(wall_s, b.common.jobs), out, io, err);
  return 0;
}

namespace {

void WriteBody(const lab::BodyExperimentOptions& b, bool diagnose, const std::vector<lab::BodyRun>& runs,
               const std::vector<std::string>& args, const json& timing, const fs::path& out, Io& io, std::ostream& err) {

  std::ostringstream csv;
  csv << "run,seed,reach,error_without_mm,error_with_mm,time_error_without_s,time_error_with_s\n";
  std::vector<double> without, with;
  for (const lab::BodyRun& r : runs) {
    for (std::size_t i = 0; i < r.error_with_mm.size(); ++i) {
      csv << r.run << "," << r.seed << "," << i << "," << Fmt(r.error_without_mm[i], 5) << "," << Fmt(r.error_with_mm[i], 5)
          << "," << Fmt(r.time_error_without_s[i], 4) << "," << Fmt(r.time_error_with_s[i], 4) << "\n";
    }
    without.insert(without.end(), r.error_without_mm.begin(), r.error_without_mm.end());
    with.insert(with.end(), r.error_with_mm.begin(), r.error_with_mm.end());
  }
  io.Write((out / "reaches.csv").string(), csv.str());
  if (diagnose) {
    // Diagnosis: every test target with the model's held-out prediction, and every training reach.
    std::ostringstream t, tr;
    t << "run,reach,start_x,start_y,goal_x,goal_y,T,pred_dx,pred_dy,plain_dx,plain_dy,cstart_x,cstart_y,cmd_x,cmd_y,"
         "corr_dx,corr_dy\n";
    tr << "run,i,start_x,start_y,goal_x,goal_y,T,dx,dy,dt,learnt\n";
    for (const lab::BodyRun& r : runs) {
      for (std::size_t i = 0; i < r.tests.size(); ++i) {
        const lab::BodyTest& d = r.tests[i];
        t << r.run << "," << i;
        for (double v : {d.start_plain.x(), d.start_plain.y(), d.goal.x(), d.goal.y(), d.movement_time_s,
                         d.predicted_error.x(), d.predicted_error.y(), d.error_plain.x(), d.error_plain.y(),
                         d.start_corrected.x(), d.start_corrected.y(), d.command.x(), d.command.y(),
                         d.error_corrected.x(), d.error_corrected.y()}) {
          t << "," << Fmt(v, 7);
        }
        t << "\n";
      }
      for (std::size_t i = 0; i < r.training.size(); ++i) {
        const engine::BodySample& s = r.training[i];
        tr << r.run << "," << i;
        for (double v : {s.start.x(), s.start.y(), s.goal.x(), s.goal.y(), s.movement_time_s, s.position_error().x(),
                         s.position_error().y(), s.time_error_s()}) {
          tr << "," << Fmt(v, 7);
        }
        tr << "," << (i < r.learnt.size() && r.learnt[i] ? 1 : 0) << "\n";
      }
    }
    io.Write((out / "diagnose_tests.csv").string(), t.str());
    io.Write((out / "diagnose_training.csv").string(), tr.str());
  }
  auto share = [](const std::vector<double>& v, auto pred) {
    double n = 0;
    for (double x : v) n += pred(x) ? 1 : 0;
    return n / static_cast<double>(v.size());
  };
  json summary;
  summary["experiment"] = "body";
  summary["config"] = Config(b);
  std::vector<std::vector<std::string>> table;
  report::Chart hist{.title = "Reaching error", .x_label = "error (mm)", .y_label = "reaches"};
  const double hi = std::max(30.0, engine::Quantile(without, 0.98));
  for (const auto& [name, v] : {std::pair{std::string("without body model"), &without}, std::pair{std::string("with body model"), &with}}) {
    const engine::Summary s = engine::Summarize(*v);
    const double within5 = share(*v, [](double x) { return x <= 5; });
    const double over10 = share(*v, [](double x) { return x > 10; });
    summary[name == "with body model" ? "with" : "without"] = {{"median_mm", s.median}, {"mean_mm", s.mean}, {"q3_mm", s.q3},
                                                               {"share_within_5mm", within5}, {"share_over_10mm", over10}};
    table.push_back({name, Fmt(s.median), Fmt(s.q3), Fmt(100 * within5) + " %", Fmt(100 * over10) + " %"});
    const engine::Histogram h = engine::MakeHistogram(*v, 0, hi, 30);
    report::Series bars{.name = name, .style = report::Series::Style::kBars};
    const auto edges = h.edges();
    for (std::size_t i = 0; i < h.counts.size(); ++i) {
      bars.x.push_back(0.5 * (edges[i] + edges[i + 1]));
      bars.y.push_back(h.counts[i]);
    }
    hist.series.push_back(std::move(bars));
  }
  hist.vlines = {{5.0, "5 mm"}, {10.0, "1 cm"}};
  report::Document doc("Body model (paper Fig. 9): reaching errors without and with corrections");
  doc.Paragraph(std::to_string(b.common.runs) + " worlds (seed " + std::to_string(b.common.seed) + ", run r: RunSeed(seed, r)), each: " +
                std::to_string(b.common.samples) + " samples of exploration, " + std::to_string(b.body_reaches) +
                " imitative reaches to learn the body model, then " + std::to_string(b.test_reaches) +
                " test targets drawn from p(X|S=g), each reached twice from the same start: as commanded, and corrected by "
                "the body model. Movement times uniform in [" + Fmt(b.min_time_s) + ", " + Fmt(b.max_time_s) + "] s.");
  doc.Table({"", "median (mm)", "3rd quartile (mm)", "within 5 mm", "over 1 cm"}, table);
  doc.Figure(hist, "Distribution of reaching errors (touch reported vs target), all runs");
  FinishExperiment(doc, args, timing, out, summary, "body", "reaches.csv", io, err);
}

}  // namespace

}  // namespace notereach::server::cli
