// `notereach experiment snapshots`: paper Figs. 7 (unimodal) and 8 (multimodal).
#include "experiment_common.h"
#include "notereach/lab/learning_curves.h"

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

using experiment_limits::kMaxSnapshotDraws;
using experiment_limits::kMaxStage;
using experiment_limits::kMaxStages;
constexpr const char* kInKeyColor = "#0072b2";
constexpr const char* kOutOfKeyColor = "#d55e00";
constexpr const char* kGoalKeyFill = "#d9f0d3";
constexpr const char* kOtherKeyFill = "#f4f4f4";

std::vector<int> ParseStages(const Options& o) {
  if (!o.has("stages")) return {20, 80, 200};
  std::vector<int> stages;
  try {
    stages = ParseIndexList(o.get("stages"), "--stages");
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  if (stages.empty() || static_cast<int>(stages.size()) > kMaxStages) {
    throw UsageError("--stages takes 1 to " + std::to_string(kMaxStages) +
                     " sample counts, e.g. 20,80,200");
  }
  for (int s : stages) {
    if (s < 1 || s > kMaxStage)
      throw UsageError("--stages: each sample count must be in [1, " + std::to_string(kMaxStage) +
                       "]");
  }
  std::sort(stages.begin(), stages.end());
  stages.erase(std::unique(stages.begin(), stages.end()), stages.end());
  return stages;
}

std::string SoundLabel(const sim::Sound& s) { return sim::FormatSequence({s}); }

// One scatter of p(X|S=g) over the keyboard, keys producing g highlighted.
report::Chart GoalChart(const lab::GoalSnapshot& g, const sim::Oracle& oracle) {
  report::Chart c;
  c.title = SoundLabel(g.goal) + ": est " + Fmt(g.estimated_precision, 2) + " / real " +
            Fmt(g.real_precision, 2);
  c.x_label = "x (m)";
  c.y_label = "y (m)";
  const sim::Layout& layout = oracle.layout();
  for (const sim::Key& k : layout.keys) {
    c.rects.push_back(report::Rect{.x0 = k.x0_m,
                                   .y0 = k.y0_m,
                                   .x1 = k.x1_m,
                                   .y1 = k.y1_m,
                                   .label = SoundLabel(k.sound),
                                   .fill = k.sound == g.goal ? kGoalKeyFill : kOtherKeyFill,
                                   .stroke = ""});
  }
  report::Series in{.name = "in a " + SoundLabel(g.goal) + " key",
                    .style = report::Series::Style::kPoints,
                    .color = kInKeyColor,
                    .point_radius = 1.6};
  report::Series out{.name = "elsewhere",
                     .style = report::Series::Style::kPoints,
                     .color = kOutOfKeyColor,
                     .point_radius = 1.6};
  for (const Eigen::Vector2d& p : g.positions) {
    report::Series& s = oracle.Produces(p, g.goal) ? in : out;
    s.x.push_back(p.x());
    s.y.push_back(p.y());
  }
  c.series = {in, out};
  c.x_range = std::pair{0.0, layout.width_m};
  c.y_range = std::pair{0.0, layout.height_m};
  c.equal_aspect = true;
  return c;
}

json Config(const lab::ExperimentOptions& e, const std::vector<int>& stages, int draws) {
  json config = {{"runs", e.runs},
                 {"stages", stages},
                 {"draws_per_goal", draws},
                 {"seed", e.seed},
                 {"layout", e.layout.name},
                 {"timbre", sim::TimbreName(e.timbre)},
                 {"goals", e.goals},
                 {"strategy", engine::ToString(e.instrument.strategy)},
                 {"budget_candidates", e.instrument.candidates},
                 {"eval_draws", e.eval_draws}};
  config["learner"] = LearnerConfig(e);
  return config;
}

// Every output file from the config and every run's result (a one-process run and a merge of shards).
void WriteSnapshots(const lab::ExperimentOptions& e, const std::vector<int>& stages, int draws,
                    const std::vector<lab::SnapshotRun>& runs, const std::vector<std::string>& args, const json& timing,
                    const fs::path& out, Io& io, std::ostream& err);

}  // namespace

int ExperimentSnapshots(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* given) {
  std::set<std::string> names = CommonOptionNames();
  names.erase("samples");  // the last stage sets the length of a run
  names.insert({"stages", "draws", "strategy"});
  const Options o(args, 2, names);
  lab::ExperimentOptions e = CommonOptions(o, io);
  if (!o.has("runs")) e.runs = experiment_limits::kSnapshotsRuns;
  e.instrument.strategy = engine::ParseStrategy(o.get("strategy", "prior"));
  const std::vector<int> stages = ParseStages(o);
  const int draws = static_cast<int>(o.integer("draws", experiment_limits::kSnapshotsDraws, 0, kMaxSnapshotDraws));
  e.samples = stages.back();
  const RunPlan plan = PlanFor(o, given);
  plan.SetRuns(e.runs);
  e.run_indices = plan.Indices(e.runs);
  const fs::path out =
      plan.Out(o.get("out", "out/snapshots-" + e.layout.name + "-" + std::to_string(e.seed)));
  const json config = Config(e, stages, draws);
  plan.CheckConfig(config);
  fs::create_directories(out);

  ProgressBar bar(err, "snapshots");
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<lab::SnapshotRun> runs = ObtainRuns<lab::SnapshotRun>(
      plan, e.runs, [&] { return lab::RunSnapshots(e, stages, draws, std::ref(bar)); }, 1, [&](const lab::SnapshotRun& r) {
        const std::size_t goals = sim::ParseSequence(e.goals).size();
        if (r.stages.size() != stages.size()) throw FieldError("stages: must have one snapshot per stage");
        for (const lab::Snapshot& st : r.stages)
          if (st.goals.size() != goals) throw FieldError("stages: must have one goal snapshot per goal");
      });
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (FinishShard(plan, runs, "snapshots", args, config, e.seed, e.runs, wall_s, e.jobs, out, io, err)) return 0;
  WriteSnapshots(e, stages, draws, runs, args, plan.Timing(wall_s, e.jobs), out, io, err);
  return 0;
}

namespace {

void WriteSnapshots(const lab::ExperimentOptions& e, const std::vector<int>& stages, int draws,
                    const std::vector<lab::SnapshotRun>& runs, const std::vector<std::string>& args, const json& timing,
                    const fs::path& out, Io& io, std::ostream& err) {
  const sim::Oracle oracle(e.layout);

  std::ostringstream points_csv, precision_csv;
  points_csv << "run,stage,goal_index,goal,x_m,y_m,in_goal_key\n";
  precision_csv << "run,seed,stage,goal_index,goal,estimated_precision,real_precision,components\n";
  json per_run = json::array();
  for (const lab::SnapshotRun& r : runs) {
    json jr = {{"run", r.run}, {"seed", r.seed}, {"stages", json::array()}};
    for (const lab::Snapshot& s : r.stages) {
      json js = {{"samples", s.samples},
                 {"components", s.num_components},
                 {"mean_estimated", s.mean_estimated()},
                 {"mean_real", s.mean_real()},
                 {"goals", json::array()}};
      for (std::size_t g = 0; g < s.goals.size(); ++g) {
        const lab::GoalSnapshot& gs = s.goals[g];
        const std::string label = SoundLabel(gs.goal);
        precision_csv << r.run << "," << r.seed << "," << s.samples << "," << g << "," << label
                      << "," << Fmt(gs.estimated_precision, 4) << "," << Fmt(gs.real_precision, 4)
                      << "," << s.num_components << "\n";
        for (const Eigen::Vector2d& p : gs.positions) {
          points_csv << r.run << "," << s.samples << "," << g << "," << label << ","
                     << Fmt(p.x(), 6) << "," << Fmt(p.y(), 6) << ","
                     << (oracle.Produces(p, gs.goal) ? 1 : 0) << "\n";
        }
        js["goals"].push_back(
            {{"goal", label}, {"estimated", gs.estimated_precision}, {"real", gs.real_precision}});
      }
      jr["stages"].push_back(std::move(js));
    }
    per_run.push_back(std::move(jr));
  }
  io.Write((out / "points.csv").string(), points_csv.str());
  io.Write((out / "precision.csv").string(), precision_csv.str());

  // Means over runs, per stage and per goal.
  const std::vector<sim::Sound> sequence = sim::ParseSequence(e.goals);
  json summary;
  summary["experiment"] = "snapshots";
  summary["config"] = Config(e, stages, draws);
  std::vector<std::vector<std::string>> stage_table;
  for (std::size_t si = 0; si < stages.size(); ++si) {
    std::vector<double> est, real, comps;
    json goals = json::array();
    std::vector<std::string> row = {std::to_string(stages[si])};
    for (std::size_t g = 0; g < sequence.size(); ++g) {
      std::vector<double> ge, gr;
      for (const lab::SnapshotRun& r : runs) {
        ge.push_back(r.stages[si].goals[g].estimated_precision);
        gr.push_back(r.stages[si].goals[g].real_precision);
      }
      const double me = engine::Summarize(ge).mean, mr = engine::Summarize(gr).mean;
      goals.push_back({{"goal", SoundLabel(sequence[g])}, {"estimated", me}, {"real", mr}});
      row.push_back(Fmt(me, 2) + " / " + Fmt(mr, 2));
    }
    for (const lab::SnapshotRun& r : runs) {
      est.push_back(r.stages[si].mean_estimated());
      real.push_back(r.stages[si].mean_real());
      comps.push_back(r.stages[si].num_components);
    }
    const engine::Summary se = engine::Summarize(est), sr = engine::Summarize(real);
    summary["stages"].push_back({{"samples", stages[si]},
                                 {"mean_estimated", se.mean},
                                 {"mean_real", sr.mean},
                                 {"mean_components", engine::Summarize(comps).mean},
                                 {"goals", goals}});
    row.push_back(Fmt(se.mean, 2) + " / " + Fmt(sr.mean, 2));
    row.push_back(Fmt(engine::Summarize(comps).mean, 3));
    stage_table.push_back(std::move(row));
  }
  summary["runs"] = per_run;

  std::string stage_list;
  for (int s : stages) stage_list += (stage_list.empty() ? "" : ", ") + std::to_string(s);
  const std::string fig = e.layout.name == "multimodal" ? "Fig. 8"
                          : e.layout.name == "unimodal" ? "Fig. 7"
                                                        : "Figs. 7/8";
  report::Document doc("Snapshots (paper " + fig + "): p(X|S=g) after " + stage_list +
                       " samples, " + e.layout.name + " layout");
  doc.Paragraph("Goals " + e.goals + " on the " + e.layout.name + " layout (" +
                sim::TimbreName(e.timbre) + "), strategy " +
                engine::ToString(e.instrument.strategy) + ", " +
                BudgetText(e.instrument) + " per decision, seed " +
                std::to_string(e.seed) + ", " + std::to_string(e.runs) +
                " run(s). At each stage the model draws " + std::to_string(draws) +
                " positions from p(X|S=g) per goal (blue: inside a key that produces g, orange: "
                "elsewhere; keys producing g "
                "are shaded green). Titles give the precision the robot estimates from its model "
                "alone (§IV-D: share of "
                "draws whose predicted sound is within ε of g) and the real one (§IV-A: share "
                "inside a right key), each "
                "from " +
                std::to_string(e.eval_draws) + " draws.");
  doc.Heading("Precision per stage");
  std::vector<std::string> header = {"samples"};
  for (const sim::Sound& s : sequence) header.push_back(SoundLabel(s) + " est / real");
  header.push_back("mean est / real");
  header.push_back("components");
  doc.Table(header, stage_table);
  if (e.runs > 1)
    doc.Paragraph("Means over the " + std::to_string(e.runs) +
                  " runs; the scatters below show run 0.");
  const lab::SnapshotRun& shown = runs.front();
  for (const lab::Snapshot& s : shown.stages) {
    doc.Heading("After " + std::to_string(s.samples) + " samples");
    std::vector<report::Chart> charts;
    for (const lab::GoalSnapshot& g : s.goals) charts.push_back(GoalChart(g, oracle));
    doc.FigureGrid(charts, static_cast<int>(charts.size()),
                   "Run 0 (seed " + std::to_string(shown.seed) + ") after " +
                       std::to_string(s.samples) + " samples: " + std::to_string(draws) +
                       " draws of p(X|S=g) per goal; model of " + std::to_string(s.num_components) +
                       " components; mean est " + Fmt(s.mean_estimated(), 2) + " / real " +
                       Fmt(s.mean_real(), 2),
                   360, 220);
  }
  FinishExperiment(doc, args, timing, out, summary, "snapshots", "points.csv, precision.csv", io, err);
}

}  // namespace

}  // namespace notereach::server::cli
