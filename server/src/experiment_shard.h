#pragma once
// Scale-out of the experiments (README, "Scale-out: shards and merge"): `--shard I/N` computes the
// runs r with r mod N = I and writes their raw results into --out (runs/run-NNNNNN.json and a
// shard.json manifest), and `notereach experiment merge OUT DIR...` reads every shard back and
// writes what the one-process run writes, byte for byte. An experiment command asks its RunPlan
// which runs to compute, whether to decode them from shards instead, and where they go.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cli_common.h"
#include "codec/json_fields.h"
#include "codec/run_results.h"

namespace notereach::server::cli {

/// Shard I of N (0 <= I < N).
struct ShardSpec {
  int index = 0, count = 1;
};
/// "I/N" with 0 <= I < N <= kMaxShards, else UsageError.
ShardSpec ParseShard(const std::string& text);
inline constexpr int kMaxShards = 10000;

/// The per-run results of the shards being merged: run index → the JSON array of that run's
/// results (several for strategies: one per strategy), and the file it came from (for errors).
struct MergedRun {
  nlohmann::json results;
  std::string file;
};
using MergedRuns = std::map<int, MergedRun>;

/// How one experiment command gets its runs.
///  - whole: compute every run, write the outputs;
///  - shard (--shard I/N): compute runs r with (offset + r) mod N = I, write their results;
///  - merge: decode every run from `merged`, write the outputs into `merge_out`.
/// `offset` is the run's place in the shard split before this experiment's own runs
/// (calibration --worlds splits the flattened (world, run) index); `collect`, if set, receives a
/// shard's encoded runs instead of --out (the world set writes one shard directory for all worlds).
struct RunPlan {
  std::optional<ShardSpec> shard;
  int offset = 0;
  const MergedRuns* merged = nullptr;
  std::filesystem::path merge_out;
  std::map<int, nlohmann::json>* collect = nullptr;
  /// Merge: the config the shards were run with (compared with the config the command line gives now).
  const nlohmann::json* merged_config = nullptr;
  /// Merge: what timing.json says (the shards' wall times and threads).
  nlohmann::json merge_timing;
  /// If set, receives the experiment's number of runs once its options are read (the world set
  /// needs it to place the next world's runs in the flattened index).
  int* runs_out = nullptr;

  bool merging() const { return merged != nullptr; }
  bool sharding() const { return shard.has_value(); }
  /// The runs of 0..runs-1 to compute (ExperimentOptions::run_indices; empty when whole or merging).
  std::vector<int> Indices(int runs) const;
  /// Where the outputs go: merge_out when merging, else `out`.
  std::filesystem::path Out(const std::filesystem::path& out) const { return merging() ? merge_out : out; }
  /// Merging: throws UsageError if `config` (what the command line now gives) is not the shards'.
  void CheckConfig(const nlohmann::json& config) const;
  /// timing.json's content: the merge's when merging, else this process's wall time and threads.
  nlohmann::json Timing(double wall_s, int jobs) const;
  /// Reports the experiment's number of runs to `runs_out` (if set).
  void SetRuns(int runs) const {
    if (runs_out != nullptr) *runs_out = runs;
  }

  /// Merging: the `runs` runs decoded, in run order (each run's results in their order), each run
  /// holding `per_run` results; `check`, if given, throws FieldError for a result the writer cannot
  /// take (sizes it indexes by), so that a corrupted file is an error naming it, not a crash.
  template <typename Run>
  std::vector<Run> Decode(int runs, std::size_t per_run = 1, const std::function<void(const Run&)>& check = {}) const {
    std::vector<Run> out;
    for (int r = 0; r < runs; ++r) {
      const MergedRun& m = Find(offset + r);
      try {
        if (m.results.size() != per_run) {
          throw FieldError("holds " + std::to_string(m.results.size()) + " results, the experiment has " +
                           std::to_string(per_run) + " per run");
        }
        for (const nlohmann::json& j : m.results) {
          Run run;
          DecodeRun(j, run);
          if (run.run != r) throw FieldError("run: " + std::to_string(run.run) + " in the file of run " + std::to_string(r));
          if (check) check(run);
          out.push_back(std::move(run));
        }
      } catch (const std::exception& e) {
        throw UsageError(m.file + ": " + e.what());
      }
    }
    return out;
  }
  /// Sharding: the runs' encoded results grouped by run index (offset + run), into `collect` or,
  /// at the top level, into --out (runs/, shard.json, timing.json: see WriteShard).
  template <typename Run>
  std::map<int, nlohmann::json> Encode(const std::vector<Run>& runs) const {
    std::map<int, nlohmann::json> by_index;
    for (const Run& run : runs) {
      nlohmann::json& a = by_index[offset + run.run];
      if (a.is_null()) a = nlohmann::json::array();
      a.push_back(EncodeRun(run));
    }
    return by_index;
  }

 private:
  const MergedRun& Find(int index) const;
};

/// The command line with --out, --jobs and --shard removed (they do not change results): what the
/// report's Reproduce section shows and what a shard's manifest records.
std::vector<std::string> CanonicalArgs(const std::vector<std::string>& args);

/// A shard's directory: runs/run-NNNNNN.json per run index (a JSON array of that run's results),
/// shard.json (format, experiment, canonical args, config, seed, shard index and count, total runs,
/// the run indices) and timing.json (wall time and threads, which may differ between machines).
void WriteShard(const std::filesystem::path& out, const std::string& experiment, const std::vector<std::string>& args,
                const nlohmann::json& config, const nlohmann::json& seed, const ShardSpec& shard, int total_runs,
                const std::map<int, nlohmann::json>& runs, double wall_s, int jobs, Io& io, std::ostream& err);

/// timing.json of a whole run or a merge: how long it took, on how many threads (the one output
/// that is allowed to differ between a one-process run and a merge of shards).
void WriteTiming(const std::filesystem::path& out, const nlohmann::json& timing, Io& io);

/// Called by an experiment command when it has its runs: in a shard, writes (or collects) them and
/// returns true (the command is done); otherwise false (the caller writes its outputs).
template <typename Run>
bool FinishShard(const RunPlan& plan, const std::vector<Run>& runs, const std::string& experiment,
                 const std::vector<std::string>& args, const nlohmann::json& config, const nlohmann::json& seed, int total_runs,
                 double wall_s, int jobs, const std::filesystem::path& out, Io& io, std::ostream& err) {
  if (!plan.sharding()) return false;
  std::map<int, nlohmann::json> encoded = plan.Encode(runs);
  if (plan.collect != nullptr) {
    for (auto& [index, results] : encoded) (*plan.collect)[index] = std::move(results);
  } else {
    WriteShard(out, experiment, args, config, seed, *plan.shard, total_runs, encoded, wall_s, jobs, io, err);
  }
  return true;
}

/// The runs of an experiment of `runs` runs as `plan` says: decoded from the shards when merging,
/// none for a shard that has none (N > runs: such shards are allowed and merge like the others),
/// else compute() (which computes the runs plan.Indices names, or all).
template <typename Run, typename Compute>
std::vector<Run> ObtainRuns(const RunPlan& plan, int runs, Compute compute, std::size_t per_run = 1,
                            const std::function<void(const Run&)>& check = {}) {
  if (plan.merging()) return plan.Decode<Run>(runs, per_run, check);
  if (plan.sharding() && plan.Indices(runs).empty()) return {};
  return compute();
}

/// The plan of a top-level command: `given` (a merge's, or the world set's for one world) or, if
/// none, --shard's (UsageError if --shard is given where a plan is).
RunPlan PlanFor(const Options& o, const RunPlan* given);

/// `notereach experiment merge OUT SHARD_DIR...`.
int ExperimentMerge(const std::vector<std::string>& args, Io& io, std::ostream& err);
/// Runs experiment args[1] with `plan` (cli_experiment.cc).
int RunExperimentPlanned(const std::vector<std::string>& args, Io& io, std::ostream& err, const RunPlan* plan);

}  // namespace notereach::server::cli
