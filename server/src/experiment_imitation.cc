// `notereach experiment imitation` (paper Fig. 15) and `experiment calibration` (the robot's
// self-evaluation against what happened): both run explore → body → imitate without and with the
// body model; they differ in what the report shows.
#include <array>

#include "experiment_common.h"
#include "notereach/lab/forecast_scores.h"
#include "notereach/lab/imitation.h"

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

struct PairStats {
  int attempts = 0, successes = 0;
  double rate() const { return attempts ? static_cast<double>(successes) / attempts : 0.0; }
};

using Forecast = lab::ScoredForecast;

// The scores of lab::ScoreForecasts (10 bins) as the summary keeps them, and the reliability
// table's non-empty rows.
json Calibration(const std::vector<Forecast>& forecasts, std::vector<std::vector<std::string>>* table) {
  const lab::ForecastScores s = lab::ScoreForecasts(forecasts);
  if (s.forecasts == 0) return {{"predictions", 0}};
  json bins = json::array();
  for (const lab::ReliabilityBin& b : s.reliability) {
    bins.push_back({{"estimated_from", b.from}, {"estimated_to", b.to}, {"predictions", b.forecasts},
                    {"mean_estimated", b.mean_forecast}, {"observed", b.observed}});
    if (table && b.forecasts > 0) {
      table->push_back({Fmt(b.from, 2) + "–" + Fmt(b.to, 2), std::to_string(b.forecasts), Fmt(b.mean_forecast),
                        Fmt(b.observed)});
    }
  }
  return {{"predictions", s.forecasts},
          {"brier", s.brier},
          {"brier_constant_predictor", s.brier_constant},
          {"observed_mean", s.observed_rate},
          {"ece", s.ece},
          {"passes", s.brier <= 0.2 && s.brier < s.brier_constant},
          {"reliability", bins}};
}

std::string Point(const Eigen::Vector2d& v) { return Fmt(v.x(), 4) + "," + Fmt(v.y(), 4); }

json Config(const lab::ImitationExperimentOptions& e) {
  json config = {{"runs", e.common.runs}, {"instrument_samples", e.common.samples}, {"seed", e.common.seed},
                 {"layout", e.common.layout.name}, {"goals", e.common.goals}, {"body_reaches", e.body_reaches},
                 {"attempts_per_mode", e.imitation.attempts}, {"self_evaluation_draws", e.self_evaluation_draws},
                 {"residual_prior_count", e.body.deadline_residual_prior_count},
                 {"residual_half_life", e.body.deadline_residual_half_life},
                 {"residual_bandwidth", e.body.deadline_residual_cross_validate ? json("cv") : json(e.body.deadline_residual_bandwidth)},
                 {"residual_errors", NameOf(kResidualErrors, e.body.deadline_residual_current)},
                 {"residual_trend", e.body.deadline_residual_trend},
                 {"residual_centred", e.body.deadline_residual_centred},
                 {"residual_time_scale_s", e.body.deadline_residual_time_scale_s},
                 {"deadline_time_scale_s", e.body.deadline_gmm.initial_scale.tail<2>().maxCoeff()},
                 {"practice_learns_instrument", e.practice_learns_instrument},
                 {"recalibrate", e.recalibrate},
                 {"sound_variants", e.imitation.sound_variants},
                 {"plan_commands", NameOf(kPlanCommands, e.imitation.plan_commands)},
                 {"recalibrate_on", NameOf(kRecalibrationData, e.imitation.recalibrate_on)},
                 {"recalibration_prior_sd", e.imitation.recalibration_prior_sd},
                 {"recalibration_progress", e.imitation.recalibration_progress},
                 {"recalibration_slack", NameOf(kRecalibrationSlack, e.imitation.recalibration_slack)},
                 {"recalibration_relevance", NameOf(kRecalibrationRelevance, e.imitation.recalibration_relevance)},
                 {"recalibration_near_m", e.imitation.recalibration_near_m},
                 {"recalibration_near_prior", NameOf(kRecalibrationNearPrior, e.imitation.recalibration_near_prior)},
                 {"self_evaluation", NameOf(kSelfEvaluationMethods, e.imitation.self_evaluation)},
                 {"self_starts", NameOf(kSelfStarts, e.imitation.self_starts)},
                 {"busy_arrivals", NameOf(kBusyArrivals, e.imitation.busy_arrivals)},
                 {"rehearsal_share", e.imitation.rehearsal_share},
                 {"rehearsal_block", e.imitation.rehearsal_block},
                 {"time_filter", NameOf(kTimeFilters, e.imitation.time_filter)},
                 {"think", NameOf(kThinkCharges, e.imitation.think)},
                 {"think_s", e.imitation.think_s}};
  config["learner"] = LearnerConfig(e.common);
  return config;
}

// Every output file from the config and every run's result (a one-process run and a merge of shards).
void WriteImitation(const lab::ImitationExperimentOptions& e, bool calibration_view, const std::vector<lab::ImitationRun>& runs,
                    const std::vector<std::string>& args, const json& timing, const fs::path& out, Io& io, std::ostream& err);

int Run(const std::vector<std::string>& args, Io& io, std::ostream& err, bool calibration_view, const RunPlan* given) {
  const std::string name = calibration_view ? "calibration" : "imitation";
  std::set<std::string> names = CommonOptionNames();
  names.insert({"body-reaches", "attempts", "candidates", "self-draws", "practice-learns", "residual-prior", "residual-half-life", "residual-bandwidth", "residual-errors", "recalibrate", "rehearsal",
                "time-filter", "think", "recalibrate-on", "variants", "self-evaluation", "rehearsal-block", "self-starts", "busy-arrivals", "plan-commands", "recalibration-prior-sd",
                "recalibration-progress", "recalibration-slack", "recalibration-relevance", "recalibration-near", "recalibration-near-prior", "residual-trend", "residual-time-scale",
                "residual-centred", "deadline-time-scale"});
  const Options o(args, 2, names);
  lab::ImitationExperimentOptions e;
  e.common = CommonOptions(o, io);
  if (!o.has("layout")) e.common.layout = sim::Multimodal();
  namespace limits = experiment_limits;
  if (!o.has("runs")) e.common.runs = limits::kImitationRuns;
  // §IV-E: imitation is tested once the instrument model has converged; on the multimodal layout
  // 200 samples often leave a goal's region wrong, which no body model can make up for.
  if (!o.has("samples")) e.common.samples = limits::kImitationSamples;
  e.body_reaches = static_cast<int>(o.integer("body-reaches", e.body_reaches, 0, limits::kMaxReaches));
  e.imitation.attempts = static_cast<int>(o.integer("attempts", e.imitation.attempts, 1, limits::kMaxAttempts));
  e.imitation.candidates =
      static_cast<int>(o.integer("candidates", e.imitation.candidates, 1, limits::kMaxImitationCandidates));
  e.self_evaluation_draws = static_cast<int>(o.integer("self-draws", e.self_evaluation_draws, 1, limits::kMaxSelfDraws));
  e.practice_learns_instrument = o.integer("practice-learns", 1, 0, 1) == 1;
  e.recalibrate = o.integer("recalibrate", 1, 0, 1) == 1;
  // What the recalibration learns from: every practice forecast, or those of rehearsals.
  e.imitation.recalibrate_on = Named(o, kRecalibrationData, "recalibrate-on", e.imitation.recalibrate_on);
  // How far the recalibration's coefficients may move from the identity map (its prior's σ).
  e.imitation.recalibration_prior_sd = o.number("recalibration-prior-sd", e.imitation.recalibration_prior_sd);
  if (!(e.imitation.recalibration_prior_sd >= 0.01 && e.imitation.recalibration_prior_sd <= 100)) {
    throw UsageError("--recalibration-prior-sd must lie in [0.01, 100]");
  }
  // Whether it also learns the trend of its forecasts' errors through practice.
  e.imitation.recalibration_progress =
      OnOff(o, "recalibration-progress", e.imitation.recalibration_progress ? "on" : "off");
  // Whether it also learns how its forecasts err with the time a plan had against the time it takes.
  e.imitation.recalibration_slack = Named(o, kRecalibrationSlack, "recalibration-slack", e.imitation.recalibration_slack);
  e.imitation.recalibration_relevance =
      Named(o, kRecalibrationRelevance, "recalibration-relevance", e.imitation.recalibration_relevance);
  e.imitation.recalibration_near_m = o.number("recalibration-near", e.imitation.recalibration_near_m);
  if (!(e.imitation.recalibration_near_m >= 0 && e.imitation.recalibration_near_m <= 1)) {
    throw UsageError("--recalibration-near must be in [0, 1] m");
  }
  // What that refit near a plan's command draws towards: the identity or the goal's own map.
  e.imitation.recalibration_near_prior =
      Named(o, kRecalibrationNearPrior, "recalibration-near-prior", e.imitation.recalibration_near_prior);
  // How the self-evaluation forecasts a pair: imitation played in its models, or each pair alone.
  e.imitation.self_evaluation = Named(o, kSelfEvaluationMethods, "self-evaluation", e.imitation.self_evaluation);
  // Where its pairs start: practice's states after a rehearsal, or drawn from the models.
  e.imitation.self_starts = Named(o, kSelfStarts, "self-starts", e.imitation.self_starts);
  // What a pair's draw counts as when the arm is still busy after the pair's first note.
  e.imitation.busy_arrivals = Named(o, kBusyArrivals, "busy-arrivals", e.imitation.busy_arrivals);
  // The share of practice reaches planned as imitation plans them.
  e.imitation.rehearsal_share = o.number("rehearsal", e.imitation.rehearsal_share);
  // How many consecutive practice reaches share one choice of rehearsal or perturbed reach.
  e.imitation.rehearsal_block = static_cast<int>(o.integer("rehearsal-block", e.imitation.rehearsal_block, 1, 1000));
  e.imitation.sound_variants = OnOff(o, "variants", "on");
  // Which command a plan is scored and estimated on: as corrected, or as played (on the keyboard).
  e.imitation.plan_commands = Named(o, kPlanCommands, "plan-commands", e.imitation.plan_commands);
  if (!(e.imitation.rehearsal_share >= 0 && e.imitation.rehearsal_share <= 1)) {
    throw UsageError("--rehearsal must lie in [0, 1]");
  }
  // Issue 13: how plans are scored (the time filter of eqs. 9–11) and what thinking costs.
  e.imitation.time_filter = Named(o, kTimeFilters, "time-filter", e.imitation.time_filter);
  e.imitation.think = Named(o, kThinkCharges, "think", e.imitation.think);
  // How many GMM draws the calibrated landing draws mix in (0: the GMM's own draws only).
  e.body.deadline_residual_prior_count = o.number("residual-prior", e.body.deadline_residual_prior_count);
  if (!(e.body.deadline_residual_prior_count >= 0 && e.body.deadline_residual_prior_count <= 1e6)) {
    throw UsageError("--residual-prior must lie in [0, 1e6]");
  }
  // How recent a residual must be to count fully (a share of practice; 0: all alike).
  e.body.deadline_residual_half_life = o.number("residual-half-life", e.body.deadline_residual_half_life);
  if (!(e.body.deadline_residual_half_life >= 0 && e.body.deadline_residual_half_life <= 1e6)) {
    throw UsageError("--residual-half-life must lie in [0, 1e6]");
  }
  // The residual kernel's bandwidths: a multiple of the deadline model's scales, or cross-validated.
  if (o.get("residual-bandwidth", "") == "cv") {
    e.body.deadline_residual_cross_validate = true;
  } else if (o.has("residual-bandwidth")) {
    e.body.deadline_residual_cross_validate = false;
    e.body.deadline_residual_bandwidth = o.number("residual-bandwidth", e.body.deadline_residual_bandwidth);
    if (!(e.body.deadline_residual_bandwidth > 0 && e.body.deadline_residual_bandwidth <= 1e3)) {
      throw UsageError("--residual-bandwidth must be cv or lie in (0, 1e3]");
    }
  }
  // Which errors the calibrated draws add: the prequential residuals, or today's model's errors.
  e.body.deadline_residual_current = Named(o, kResidualErrors, "residual-errors", e.body.deadline_residual_current);
  // Whether the draws' errors are brought to the size the trend over practice gives at its end.
  e.body.deadline_residual_trend = OnOff(o, "residual-trend", e.body.deadline_residual_trend ? "on" : "off");
  // Whether they are centred on their weighted mean for the query (the bias today's model learnt).
  e.body.deadline_residual_centred = OnOff(o, "residual-centred", e.body.deadline_residual_centred ? "on" : "off");
  // The kernel's bandwidth over T and τ in seconds (default 0.1; 0: the deadline model's scales, 0.3 s).
  e.body.deadline_residual_time_scale_s = o.number("residual-time-scale", e.body.deadline_residual_time_scale_s);
  if (!(e.body.deadline_residual_time_scale_s >= 0 && e.body.deadline_residual_time_scale_s <= 10)) {
    throw UsageError("--residual-time-scale must lie in [0, 10] (seconds; 0: the deadline model's scales)");
  }
  // The deadline model's own initial scale over T and τ in seconds (its novelty region; default 0.3).
  if (o.has("deadline-time-scale")) {
    const double scale = o.number("deadline-time-scale", 0.3);
    if (!(scale >= 0.02 && scale <= 10)) throw UsageError("--deadline-time-scale must lie in [0.02, 10] (seconds)");
    e.body.deadline_gmm.initial_scale.tail<2>().setConstant(scale);
  }
  const RunPlan plan = PlanFor(o, given);
  plan.SetRuns(e.common.runs);
  e.common.run_indices = plan.Indices(e.common.runs);
  const fs::path out = plan.Out(o.get("out", "out/" + name + "-" + std::to_string(e.common.seed)));
  const json config = Config(e);
  plan.CheckConfig(config);
  fs::create_directories(out);
  ProgressBar bar(err, name);
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<lab::ImitationRun> runs = ObtainRuns<lab::ImitationRun>(plan, e.common.runs, [&] {
    return lab::RunImitationExperiment(e, std::ref(bar));
  }, 1, [&](const lab::ImitationRun& r) {
    const int goals = static_cast<int>(sim::ParseSequence(e.common.goals).size());
    for (const auto* list : {&r.without, &r.with})
      for (const lab::PairAttempt& a : *list)
        if (a.from < 0 || a.from >= goals) throw FieldError("from: must be a goal index");
    if (!r.self.pairs.empty() && r.self.pairs.size() != static_cast<std::size_t>(goals))
      throw FieldError("self.pairs: must have one estimate per pair");
    for (const lab::SuccessForecast& f : r.practice_forecasts)
      if (f.goal < 0 || f.goal >= goals) throw FieldError("practice_forecasts: goal must be a goal index");
  });
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (FinishShard(plan, runs, name, args, config, e.common.seed, e.common.runs, wall_s, e.common.jobs, out, io, err)) return 0;
  WriteImitation(e, calibration_view, runs, args, plan.Timing(wall_s, e.common.jobs), out, io, err);
  return 0;
}

void WriteImitation(const lab::ImitationExperimentOptions& e, bool calibration_view, const std::vector<lab::ImitationRun>& runs,
                    const std::vector<std::string>& args, const json& timing, const fs::path& out, Io& io, std::ostream& err) {
  const std::string name = calibration_view ? "calibration" : "imitation";

  const int n = static_cast<int>(sim::ParseSequence(e.common.goals).size());
  std::vector<PairStats> without(static_cast<std::size_t>(n)), with(static_cast<std::size_t>(n));
  std::vector<Forecast> per_attempt, self_pairwise, self_sequence;
  int sequences_without = 0, sequences_without_ok = 0, sequences_with = 0, sequences_with_ok = 0;
  std::ostringstream csv;
  csv << "run,seed,body_model,from,to,estimated,estimated_on_time,self_estimate,success,movement_time_s,time_available_s,"
         "start_x,start_y,target_x,target_y,command_x,command_y,touch_x,touch_y,think_s\n";
  std::vector<std::vector<std::string>> self_table;
  for (const lab::ImitationRun& r : runs) {
    for (const auto& [flag, list, stats] : {std::tuple{0, &r.without, &without}, std::tuple{1, &r.with, &with}}) {
      for (const lab::PairAttempt& a : *list) {
        const double self = r.self.pairs.empty() ? -1 : r.self.pairs[static_cast<std::size_t>(a.from)].success;
        csv << r.run << "," << r.seed << "," << flag << "," << a.from + 1 << "," << a.to + 1 << "," << Fmt(a.estimated, 4)
            << "," << Fmt(a.on_time, 4) << "," << Fmt(self, 4) << "," << a.success << "," << a.movement_time_s << ","
            << Fmt(a.time_available_s, 4) << "," << Point(a.start_K) << "," << Point(a.target_K) << ","
            << Point(a.command_K) << "," << Point(a.touch_K) << "," << Fmt(a.think_s, 4) << "\n";
        (*stats)[static_cast<std::size_t>(a.from)].attempts++;
        (*stats)[static_cast<std::size_t>(a.from)].successes += a.success;
        if (flag == 1 && a.estimated >= 0) per_attempt.push_back({a.estimated, a.success});
        if (flag == 1 && self >= 0) self_pairwise.push_back({self, a.success});
      }
    }
    for (const lab::SequenceAttempt& q : r.sequences_without) {
      ++sequences_without;
      sequences_without_ok += q.success;
    }
    for (const lab::SequenceAttempt& q : r.sequences_with) {
      ++sequences_with;
      sequences_with_ok += q.success;
      if (!r.self.pairs.empty()) self_sequence.push_back({r.self.sequence_success, q.success});
    }
    int run_ok = 0;
    for (const lab::SequenceAttempt& q : r.sequences_with) run_ok += q.success;
    std::vector<std::string> row{std::to_string(r.run)};
    for (const lab::PairEstimate& p : r.self.pairs) row.push_back(p.text);
    row.push_back(r.self.sequence_text + " — observed " + std::to_string(run_ok) + "/" +
                  std::to_string(r.sequences_with.size()));
    self_table.push_back(std::move(row));
  }
  io.Write((out / "attempts.csv").string(), csv.str());
  // What the recalibration learnt from: practice's forecasts and what the robot heard.
  std::ostringstream practice_csv;
  // oracle_played_goal: the key truly made the goal's sound (oracle, for diagnosis: the robot's own
  // verdict is heard_goal); then the state the robot decided in (where the hand rested, the time to
  // the onset it planned for, the movement time it chose), the target it aimed at, the command it was sent to and the sound
  // the key truly made (oracle; "-" for a rest).
  const std::vector<sim::Sound> truth = sim::ParseSequence(e.common.goals);
  practice_csv << "run,goal,estimated,heard_goal,rehearsal,from_previous_goal,oracle_played_goal,after_rehearsal,"
                  "start_x,start_y,deadline_s,movement_time_s,target_x,target_y,command_x,command_y,oracle_note,"
                  "oracle_duration_s\n";
  std::vector<Forecast> practice;
  for (const lab::ImitationRun& r : runs) {
    for (const lab::SuccessForecast& f : r.practice_forecasts) {
      practice_csv << r.run << "," << f.goal + 1 << "," << Fmt(f.estimated, 4) << "," << f.heard_goal << ","
                   << f.rehearsal << "," << f.from_previous_goal << ","
                   << (f.played_oracle == truth[static_cast<std::size_t>(f.goal)]) << "," << f.after_rehearsal << ","
                   << Fmt(f.start_K.x(), 4) << "," << Fmt(f.start_K.y(), 4) << "," << Fmt(f.deadline_s, 4) << ","
                   << Fmt(f.movement_time_s, 3) << "," << Fmt(f.target_K.x(), 4) << "," << Fmt(f.target_K.y(), 4)
                   << "," << Fmt(f.command_K.x(), 4) << "," << Fmt(f.command_K.y(), 4)
                   << "," << (f.played_oracle.note.empty() ? "-" : f.played_oracle.note) << ","
                   << Fmt(f.played_oracle.duration_s, 3) << "\n";
      practice.push_back({f.estimated, f.heard_goal});
    }
  }
  io.Write((out / "practice_forecasts.csv").string(), practice_csv.str());

  json summary;
  summary["experiment"] = name;
  summary["config"] = Config(e);
  std::vector<std::vector<std::string>> table;
  report::Series bars_without{.name = "without body model", .style = report::Series::Style::kBars};
  report::Series bars_with{.name = "with body model", .style = report::Series::Style::kBars};
  report::Chart chart{.title = "Success rate per pairwise goal", .x_label = "pair", .y_label = "success rate"};
  chart.y_range = std::pair{0.0, 1.0};
  int improved = 0;
  for (int i = 0; i < n; ++i) {
    const std::string pair = std::to_string(i + 1) + "-" + std::to_string((i + 1) % n + 1);
    const PairStats& a = without[static_cast<std::size_t>(i)];
    const PairStats& b = with[static_cast<std::size_t>(i)];
    improved += 100 * (b.rate() - a.rate()) >= 15;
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
  summary["pairs_improved_by_15_points"] = improved;
  summary["sequences"] = {{"without", {{"repetitions", sequences_without}, {"successes", sequences_without_ok}}},
                          {"with", {{"repetitions", sequences_with}, {"successes", sequences_with_ok}}}};
  chart.series = {bars_without, bars_with};
  std::vector<std::vector<std::string>> rel_attempt, rel_pairwise, rel_sequence;
  summary["calibration_per_attempt"] = Calibration(per_attempt, &rel_attempt);
  summary["calibration_pairwise"] = Calibration(self_pairwise, &rel_pairwise);
  summary["calibration_sequence"] = Calibration(self_sequence, &rel_sequence);
  std::vector<std::vector<std::string>> rel_practice;
  summary["practice_forecasts"] = Calibration(practice, &rel_practice);

  report::Document doc(calibration_view ? "Self-evaluation: predicted success against observed success"
                                        : "Imitation (paper Fig. 15): success per pairwise goal without and with the body model");
  doc.Paragraph(std::to_string(e.common.runs) + " worlds on the " + e.common.layout.name + " layout, goals " +
                e.common.goals + ": " + std::to_string(e.common.samples) + " samples of exploration, " +
                std::to_string(e.body_reaches) + " practice reaches of the sequence (body learning: where each reach "
                "ended and where it was when the next note started), then " + std::to_string(e.imitation.attempts) +
                " pairwise attempts without the body model (first position of X(g), fastest reach) and as many with it "
                "(candidates of X(g) corrected so that the touch at the next onset lands on them, each movement time "
                "scored by the probability that this touch produces the goal). An attempt counts when the robot truly "
                "stood on the pair's first goal; it succeeds when the next note is the pair's second goal. A repetition "
                "of the whole sequence starts with an attempt from goal 1 and succeeds when every pair does in turn.");
  if (!calibration_view) {
    doc.Table({"pair", "without", "rate", "with", "rate", "Δ (points)"}, table);
    doc.Figure(chart, "Success rate per pairwise goal (Fig. 15)");
    doc.Paragraph("Whole repetitions: " + std::to_string(sequences_without_ok) + "/" + std::to_string(sequences_without) +
                  " without the body model, " + std::to_string(sequences_with_ok) + "/" + std::to_string(sequences_with) +
                  " with it.");
  }
  doc.Heading("Calibration of the robot's estimated success (with the body model)");
  auto describe = [&](const char* key, const std::string& what, const std::vector<std::vector<std::string>>& rel) {
    const json& c = summary[key];
    if (c.value("predictions", 0) == 0) return;
    doc.Paragraph(what + ": Brier score " + Fmt(c["brier"].get<double>()) + " over " +
                  std::to_string(c["predictions"].get<int>()) + " predictions; a constant predictor at the observed mean (" +
                  Fmt(c["observed_mean"].get<double>()) + ") scores " + Fmt(c["brier_constant_predictor"].get<double>()) +
                  "; expected calibration error " + Fmt(c["ece"].get<double>()) + ".");
    doc.Table({"estimated", "predictions", "mean estimated", "observed"}, rel);
  };
  describe("calibration_sequence", "Whole sequence (the self-evaluation's estimate for one repetition, per run, against each repetition)", rel_sequence);
  describe("calibration_pairwise", "Pairwise (the self-evaluation's estimate for the pair, per run, against each attempt)", rel_pairwise);
  describe("calibration_per_attempt", "Per attempt (the estimate of the plan chosen, at decision time)", rel_attempt);
  // Reliability diagram: observed against mean estimated success per bin of the estimates.
  report::Chart reliability{.title = "Reliability of the estimated success", .x_label = "mean estimated success",
                            .y_label = "observed success"};
  reliability.x_range = reliability.y_range = std::pair{0.0, 1.0};
  reliability.series.push_back({.name = "perfect calibration", .x = {0, 1}, .y = {0, 1}, .color = "#999999"});
  for (const auto& [key, label] : {std::pair{"calibration_pairwise", "pairwise (self-evaluation)"},
                                   std::pair{"calibration_per_attempt", "per attempt (plan)"},
                                   std::pair{"practice_forecasts", "practice (heard)"}}) {
    if (summary[key].value("predictions", 0) == 0) continue;
    report::Series points{.name = label, .style = report::Series::Style::kPoints};
    for (const json& bin : summary[key]["reliability"]) {
      if (bin["predictions"].get<int>() == 0) continue;
      points.x.push_back(bin["mean_estimated"].get<double>());
      points.y.push_back(bin["observed"].get<double>());
    }
    reliability.series.push_back(std::move(points));
  }
  doc.Figure(reliability, "Observed against estimated success, bins of 0.1 (points on the diagonal are calibrated)");
  describe("practice_forecasts",
           "Practice (the success forecast for each practice reach before the robot learnt from it, against whether it "
           "heard the goal; what the recalibration of the estimates above learnt from" +
               std::string(e.recalibrate ? "" : ", not used in this run: --recalibrate 0") + ")",
           rel_practice);
  std::vector<std::string> header{"run"};
  for (int i = 0; i < n; ++i) header.push_back(std::to_string(i + 1) + "→" + std::to_string((i + 1) % n + 1));
  header.push_back("whole sequence");
  doc.Heading("What the robot said before imitating (self-evaluation, models alone)");
  doc.Table(header, self_table);
  if (calibration_view) doc.Table({"pair", "without", "rate", "with", "rate", "Δ (points)"}, table);
  FinishExperiment(doc, args, timing, out, summary, name, "attempts.csv", io, err);
}

}  // namespace

int ExperimentImitation(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan) {
  return Run(args, io, err, false, plan);
}
int ExperimentCalibrationWorlds(const std::vector<std::string>& args, const std::string& worlds_path, Io& io, std::ostream& err,
                                const RunPlan* plan,
                                const std::function<int(const std::vector<std::string>&, Io&, const RunPlan*)>& run_one);

int ExperimentCalibration(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan) {
  for (std::size_t i = 2; i < args.size(); ++i) {
    std::string worlds;
    if (args[i] == "--worlds" && i + 1 < args.size()) worlds = args[i + 1];
    if (args[i].rfind("--worlds=", 0) == 0) worlds = args[i].substr(9);
    if (args[i] == "--worlds" && i + 1 >= args.size()) throw UsageError("option --worlds needs a value");
    if (!worlds.empty()) {
      return ExperimentCalibrationWorlds(args, worlds, io, err, plan,
                                         [&](const std::vector<std::string>& one, Io& world_io, const RunPlan* world_plan) {
                                           return Run(one, world_io, err, true, world_plan);
                                         });
    }
  }
  return Run(args, io, err, true, plan);
}

}  // namespace notereach::server::cli
