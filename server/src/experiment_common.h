#pragma once
// Shared by the experiment commands (experiment_*.cc): progress bar, common options, formatting.

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cli_common.h"
#include "experiment_shard.h"
#include "jobs/experiment_limits.h"
#include "notereach/engine/statistics.h"
#include "notereach/lab/experiments.h"
#include "notereach/server/json_codec.h"
#include "notereach/server/report.h"

namespace notereach::server::cli {

// "strategies: 12/90 runs [######      ] 40% ETA 1m05s" on one refreshed stderr line. With the
// environment variable NOTEREACH_PROGRESS=json (read once, here), one machine-readable line per
// update instead: {"progress":{"done":12,"total":90,"elapsed_s":4.2}} (the lab server's job runner
// reads these from its child's stderr).
class ProgressBar {
 public:
  ProgressBar(std::ostream& err, std::string what)
      : err_(err), what_(std::move(what)), start_(Clock::now()), json_(JsonRequested()) {}
  void operator()(int done, int total) {
    std::lock_guard<std::mutex> lock(mutex_);
    const double frac = total ? static_cast<double>(done) / total : 1;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    if (json_) {
      err_ << nlohmann::json{{"progress", {{"done", done}, {"total", total}, {"elapsed_s", elapsed}}}}.dump() << "\n"
           << std::flush;
      return;
    }
    const double eta = done ? elapsed * (total - done) / done : 0;
    const int width = 24, filled = static_cast<int>(frac * width);
    err_ << "\r" << what_ << ": " << done << "/" << total << " runs [" << std::string(static_cast<std::size_t>(filled), '#')
         << std::string(static_cast<std::size_t>(width - filled), ' ') << "] " << static_cast<int>(100 * frac) << "% ETA "
         << static_cast<int>(eta) / 60 << "m" << std::setw(2) << std::setfill('0') << static_cast<int>(eta) % 60 << "s"
         << std::setfill(' ') << std::flush;
    if (done == total) err_ << "\n";
  }

 private:
  using Clock = std::chrono::steady_clock;
  static bool JsonRequested() {
    const char* mode = std::getenv("NOTEREACH_PROGRESS");
    return mode != nullptr && std::string_view(mode) == "json";
  }
  std::ostream& err_;
  std::string what_;
  Clock::time_point start_;
  bool json_;
  std::mutex mutex_;
};

/// An on|off option (`fallback` when absent); throws UsageError on anything else.
inline bool OnOff(const Options& o, const std::string& name, const std::string& fallback) {
  const std::string value = o.get(name, fallback);
  if (value != "on" && value != "off") throw UsageError("--" + name + " must be on or off");
  return value == "on";
}

/// Options every experiment takes: --runs --samples --seed --layout --timbre --goals --budget
/// (candidates per decision, deterministic) or --budget-ms (wall time per decision, anytime; `auto`:
/// the time left in the note, Algorithm 1 / Fig. 10) --eval-draws --jobs.
inline lab::ExperimentOptions CommonOptions(const Options& o, Io& io) {
  lab::ExperimentOptions e;
  namespace limits = experiment_limits;
  e.runs = static_cast<int>(o.integer("runs", e.runs, 1, limits::kMaxRuns));
  e.samples = static_cast<int>(o.integer("samples", e.samples, 1, limits::kMaxSamples));
  e.seed = static_cast<std::uint64_t>(o.integer("seed", limits::kDefaultSeed, 0, limits::kMaxSeed));
  const std::string layout = o.get("layout", "unimodal");
  e.layout = (layout == "unimodal" || layout == "multimodal") ? sim::BuiltinLayout(layout)
                                                               : DecodeLayout(ParseJson(io.ReadAll(layout)));
  e.timbre = sim::ParseTimbre(o.get("timbre", "guitar"));
  e.goals = o.get("goals", e.goals);
  sim::CheckPlayable(e.layout, sim::ParseSequence(e.goals));  // fail early on a bad sequence
  e.instrument.candidates = static_cast<int>(o.integer("budget", e.instrument.candidates, 1, limits::kMaxBudgetCandidates));
  if (o.has("budget-ms")) {
    // Anytime: score for this much wall time per decision, charged to the simulated clock.
    if (o.has("budget")) throw UsageError("give --budget (candidates) or --budget-ms, not both");
    e.instrument.candidates = 0;
    if (o.get("budget-ms", "") == "auto") {
      // Algorithm 1's budget from the time left in the note (Fig. 10), no count cap.
      e.instrument.auto_budget = true;
    } else {
      const double ms = o.number("budget-ms", 0);
      if (!(ms > 0 && ms <= limits::kMaxBudgetMs))
        throw UsageError("--budget-ms must be auto or lie in (0, " +
                         std::to_string(static_cast<int>(limits::kMaxBudgetMs)) + "]");
      e.instrument.think_s = ms / 1000;
    }
  }
  e.eval_draws = static_cast<int>(o.integer("eval-draws", e.eval_draws, limits::kMinEvalDraws, limits::kMaxEvalDraws));
  e.jobs = static_cast<int>(o.integer("jobs", 2, 1, limits::kMaxJobs));
  // Ablations of issue 12's learner (the defaults are the method; the others reproduce before).
  e.instrument.sound_scale = Named(o, kSoundScales, "sound-scale", e.instrument.sound_scale);
  e.instrument.sound_prediction = Named(o, kSoundPredictions, "sound-prediction", e.instrument.sound_prediction);
  e.instrument.weights.mapping = Named(o, kWeightMappings, "weights", engine::WeightMapping::kClampedRange);
  e.instrument.estimate = Named(o, kPrecisionEstimates, "estimate", e.instrument.estimate);
  const std::string search = o.get("goal-search", "on");
  if (search != "on" && search != "off" && search != "hard" && search != "explore")
    throw UsageError("--goal-search must be on, hard, explore or off");
  e.instrument.search_goals = search != "off";
  if (search == "hard") e.instrument.search_concentration = 0;
  if (search == "explore") e.instrument.search_in_sampling = false;
  // The chance an uncharted position sounds like one of the goals not heard yet (GoalSearch::share).
  e.instrument.search_share = o.number("search-share", e.instrument.search_share);
  if (!(e.instrument.search_share > 0 && e.instrument.search_share <= 1)) throw UsageError("--search-share must lie in (0, 1]");
  e.instrument.predict_touch = OnOff(o, "touch-prediction", "off");
  e.instrument.landing_novelty = OnOff(o, "landing-novelty", e.instrument.landing_novelty ? "on" : "off");
  e.instrument.reach_ahead = OnOff(o, "reach-ahead", "on");
  e.instrument.near_components = OnOff(o, "near-components", "on");
  e.perception.frames_inside = Named(o, kEventFrames, "event-frames", e.perception.frames_inside);
  e.bof.pooling = Named(o, kPoolings, "pooling", e.bof.pooling);
  return e;
}

inline std::string Fmt(double v, int precision = 3) {
  std::ostringstream s;
  s << std::setprecision(precision) << v;
  return s.str();
}


/// The command line that reproduces a run, for reports: without --out, --jobs and --shard, which do
/// not change results (CanonicalArgs), so that a one-process run and a merge of shards agree.
inline std::string CommandLine(const std::vector<std::string>& args) {
  std::string cmd = "notereach";
  for (const std::string& a : CanonicalArgs(args)) cmd += " " + (a.find(' ') != std::string::npos ? "\"" + a + "\"" : a);
  return cmd;
}

/// The end of every experiment: a "Reproduce" section with the command line, report.html and
/// summary.json in `out`, timing.json (`timing`: wall time and threads, the one file allowed to
/// differ between runs of the same command), the summary on stdout, and one stderr line naming the
/// files written (`data_files` lists the experiment's CSV files).
inline void FinishExperiment(report::Document& doc, const std::vector<std::string>& args, const nlohmann::json& timing,
                             const std::filesystem::path& out, const nlohmann::json& summary,
                             const std::string& name, const std::string& data_files, Io& io,
                             std::ostream& err) {
  doc.Heading("Reproduce");
  doc.Preformatted(CommandLine(args) +
                   "\n\nThe wall time and thread count are in timing.json: they differ between machines, between --jobs and "
                   "between a one-process run and a merge of shards (--shard I/N, notereach experiment merge); every "
                   "other file here does not.");
  doc.Write((out / "report.html").string());
  io.Write((out / "summary.json").string(), summary.dump(2) + "\n");
  WriteTiming(out, timing, io);
  io.Write("-", summary.dump(2) + "\n");
  err << name << ": wrote " << (out / "report.html").string() << ", summary.json, timing.json, " << data_files << "\n";
}

/// The exploration budget per decision, for reports: "300 candidates", "anytime 20 ms" or
/// "anytime, the time left in the note".
inline std::string BudgetText(const lab::InstrumentOptions& i) {
  if (i.auto_budget) return "anytime, the time left in the note (--budget-ms auto)";
  if (i.candidates == 0) return "anytime " + Fmt(1000 * i.think_s) + " ms";
  return std::to_string(i.candidates) + " candidates";
}

/// How runs get their worlds and how the instrument model is learnt, for every summary's config.
inline nlohmann::json LearnerConfig(const lab::ExperimentOptions& e) {
  const auto& i = e.instrument;
  return {{"run_seed", "SplitMix64(SplitMix64(seed) xor run)"},
          {"sound_scale", NameOf(kSoundScales, i.sound_scale)},
          {"sound_prediction", NameOf(kSoundPredictions, i.sound_prediction)},
          {"estimate", NameOf(kPrecisionEstimates, i.estimate)},
          {"goal_search", !i.search_goals ? "off"
                          : (!i.search_in_sampling ? "explore" : (i.search_concentration > 0 ? "on" : "hard"))},
          {"touch_prediction", i.predict_touch ? "on" : "off"}, {"reach_ahead", i.reach_ahead ? "on" : "off"},
          {"near_components", i.near_components ? "on" : "off"},
          {"landing_novelty", i.landing_novelty ? "on" : "off"},
          {"search_share", i.search_share},
          {"event_frames", NameOf(kEventFrames, e.perception.frames_inside)},
          {"pooling", NameOf(kPoolings, e.bof.pooling)},
          {"budget", i.auto_budget ? "auto" : (i.candidates == 0 ? Fmt(1000 * i.think_s) + " ms" : std::to_string(i.candidates))},
          {"weights", NameOf(kWeightMappings, i.weights.mapping)}};
}

/// The option names CommonOptions reads, plus --out and --shard.
inline std::set<std::string> CommonOptionNames() {
  return {"runs",       "samples", "seed", "layout", "timbre",      "goals",           "budget",
          "budget-ms", "eval-draws", "jobs", "out", "shard",  "sound-scale", "sound-prediction", "weights", "estimate", "goal-search", "touch-prediction", "reach-ahead",
          "near-components", "landing-novelty", "search-share", "event-frames", "pooling"};
}

// Each experiment command: `plan` is a merge's (decode the runs from shards) or the world set's for
// one world; null for a command line (whole, or --shard I/N).
int ExperimentStrategies(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan = nullptr);
int ExperimentSnapshots(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan = nullptr);
int ExperimentProgress(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan = nullptr);
int ExperimentBody(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan = nullptr);
int ExperimentImitation(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan = nullptr);
int ExperimentCalibration(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan = nullptr);

}  // namespace notereach::server::cli
