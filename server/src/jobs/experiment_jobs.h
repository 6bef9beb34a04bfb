#pragma once
// The lab server's experiment jobs: `POST /api/v1/experiments` bodies validated into command lines,
// and a runner that executes each job as a child process of the server binary
// (`BINARY experiment NAME ARGS... --out WORK_DIR/ID`), reading its progress from the child's
// stderr (NOTEREACH_PROGRESS=json lines) and its results from the out dir.
//
// Why a child process: an experiment can be cancelled at any moment (SIGTERM, SIGKILL 2 s later),
// and a crash or a memory-hungry configuration cannot take the server down with it.
// Or, with Options::Backend::kSlurm, as a Slurm job array of shards plus a merge job
// (slurm_backend.h, scripts/slurm/sweep.sh), followed and cancelled the same way.
//
// results.csv is the CSV of each experiment that holds the data of its paper figure
// (ResultsFileName); the other CSV files stay in the job's out dir:
//   strategies  → runs.csv       samples to target per strategy and run (Fig. 6);
//                                curves.csv stays
//   snapshots   → precision.csv  estimated vs real precision per run, stage and goal (Figs. 7/8);
//                                points.csv stays
//   progress    → curves.csv     real/estimated precision and derivatives per sample (Fig. 12);
//                                runs.csv stays (its contents are also in summary.json "runs")
//   body        → reaches.csv    its only CSV (Fig. 9)
//   imitation   → attempts.csv   its only CSV (Fig. 15)
//   calibration → attempts.csv   its only CSV

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "jobs/slurm_backend.h"

namespace notereach::server::jobs {

/// Caps of a request (the CLI itself allows more; a server job must stay bounded).
inline constexpr int kMaxRuns = 1000;
inline constexpr int kMaxSamples = 5000;
inline constexpr int kMaxJobs = 8;
/// Body reaches, test reaches and imitation attempts per run.
inline constexpr int kMaxReaches = 10000;
inline constexpr int kMaxAttempts = 10000;
/// Self-evaluation draws per pair.
inline constexpr int kMaxSelfDraws = 10000;
/// Snapshot draws of p(X|S=g) per goal and stage (points.csv grows with it).
inline constexpr int kMaxSnapshotDraws = 10000;
/// Longest `goals` string accepted (characters).
inline constexpr std::size_t kMaxGoalsChars = 4096;
/// summary.json, results.csv and report.html are each read into memory up to this size; a larger
/// file fails the job (the files stay in the out dir).
inline constexpr std::uintmax_t kMaxArtifactBytes = 64u << 20;

/// The validated form of a POST /api/v1/experiments body.
struct ExperimentSpec {
  /// strategies | snapshots | progress | body | imitation | calibration.
  std::string name;
  /// CLI arguments after "experiment NAME", without --out. Every option is explicit (defaults
  /// filled in), so `options` describes exactly what runs.
  std::vector<std::string> args;
  /// Normalised options echoed to clients: {"name", every effective option in snake_case}.
  nlohmann::json options;
};

/// Validates {"name":..., "runs":30, "samples":200, "seed":1, "layout":"unimodal"|"multimodal",
/// "timbre":"guitar"|"banjo", "goals":"C:0.5 ...", "budget":300 | "budget_ms":300,
/// "eval_draws":1000, "jobs":2} plus each experiment's own options (snake_case of its CLI options):
///   strategies:  "strategies": ["random","prior","posterior"] or "random,prior"
///   snapshots:   "stages": [20,80,200] or "20,80,200" (no "samples": the last stage sets it),
///                "draws": 300, "strategy": "prior"
///   progress:    "strategy", "window": 20, "plateau_window", "threshold": 0.002, "patience": 20,
///                "min_samples": 40
///   body:        "body_reaches": 900, "test_reaches": 100, "min_time": 1, "max_time": 1.5,
///                "position_scale" (m, in (0, 1))
///   imitation, calibration: "body_reaches": 300, "attempts": 120, "candidates": 16,
///                "self_draws": 40 (self-evaluation draws per pair)
/// Defaults are the CLI's (e.g. runs 5 and samples 150 for body; layout multimodal and samples 400
/// for imitation).
/// Throws std::invalid_argument with a one-line message naming the field on: a body that is not an
/// object, a missing or unknown name, unknown keys, wrong types, non-finite or out-of-range
/// numbers (runs ≤ kMaxRuns, samples ≤ kMaxSamples, jobs ≤ kMaxJobs, ...), unknown layouts,
/// timbres or strategies, bad note sequences, both budget and budget_ms. Custom layout objects
/// are not accepted here (only the built-in names).
ExperimentSpec ParseExperimentRequest(const nlohmann::json& body);

/// The caps ParseExperimentRequest applies, as GET /api/v1/limits publishes them:
/// {"max_runs","max_samples","max_jobs","max_budget","max_budget_ms","max_reaches","max_attempts",
///  "max_goals_chars"}.
nlohmann::json ExperimentLimits();

/// The CSV of an experiment's out dir served as results.csv (see the table at the top); throws
/// std::invalid_argument for an unknown experiment name.
std::string ResultsFileName(const std::string& experiment);

struct JobUpdate {
  std::string id;
  /// queued | running | done | failed | cancelled | interrupted.
  std::string status;
  /// Runs finished / in all, as the child reports them (total is 0 until its first report); done
  /// never decreases.
  int done = 0, total = 0;
  /// Wall time since the job started running (0 while queued).
  double elapsed_s = 0;
  /// Estimated seconds left (from the child's own timing), −1 while unknown; 0 once done.
  double eta_s = -1;
  /// failed: the child's last "notereach: error: ..." line, else its exit status or signal (plus
  /// its last stderr line), or why it could not be started or its files could not be read.
  std::string error;
  /// Filled once, when status becomes "done": the files' contents.
  std::string summary_json, results_csv, report_html;
  /// The job's out dir (WORK_DIR/ID) with every file the experiment wrote; empty while queued.
  std::string out_dir;
  /// The child's process id while it runs (0 while queued and in the final update; 0 on Slurm).
  int pid = 0;
  /// On Slurm only: each array task's Slurm state (PENDING, RUNNING, COMPLETED, FAILED, ...) and
  /// the runs it has done of those it has (0/0 until its first progress line), by shard index;
  /// the array's and the merge job's ids. Empty for a local child.
  struct Shard {
    int index = 0;
    std::string state;
    int done = 0, total = 0;
  };
  std::vector<Shard> shards;
  std::string slurm_array_job, slurm_merge_job;
};

class ExperimentRunner {
 public:
  struct Options {
    /// The notereach executable the children run.
    std::filesystem::path binary;
    /// Each job writes into work_dir / id (created; emptied first if it exists).
    std::filesystem::path work_dir;
    /// Jobs running at once (one worker thread each); ≥ 1.
    int max_running = 1;
    /// Jobs waiting beyond the running ones; Submit throws when this many wait.
    int max_queued = 16;
    /// Where a job runs: a child process of `binary` here (kLocal), or a Slurm job array of
    /// slurm.shards shards plus a merge job (kSlurm; scripts/slurm/sweep.sh), work_dir then being
    /// a directory the cluster's nodes see at the same path, and `binary` too. A worker thread
    /// follows each Slurm job as it would a child, so max_running bounds both.
    enum class Backend { kLocal, kSlurm };
    Backend backend = Backend::kLocal;
    SlurmOptions slurm;
  };

  /// on_update is called on the runner's one notifier thread, never under a runner lock, in the
  /// order the updates happened (per job: queued, running, progress..., then one final status):
  /// on every status change and on progress (at most ~4 per second per job, plus the final
  /// progress). It may call Submit, Cancel, running() and queued(), but not Shutdown; an
  /// exception it throws is written to stderr and dropped. A job's out dir stays after it ended,
  /// whatever its status (removing it is the caller's choice). Linux only (fork, prctl).
  /// Throws std::invalid_argument if max_running < 1 or max_queued < 0.
  ExperimentRunner(Options options, std::function<void(const JobUpdate&)> on_update);
  ~ExperimentRunner();  // Shutdown()
  ExperimentRunner(const ExperimentRunner&) = delete;
  ExperimentRunner& operator=(const ExperimentRunner&) = delete;

  /// Queues a job (reported "queued"). `id` names its out dir: 1 to 64 characters of
  /// [A-Za-z0-9_-]. Throws std::length_error if max_queued jobs are already waiting,
  /// std::invalid_argument for a bad id or one that is queued or running, std::logic_error after
  /// Shutdown.
  void Submit(const std::string& id, const ExperimentSpec& spec);
  /// Cancels a queued or running job (its final update has status "cancelled"; a running child
  /// gets SIGTERM, and SIGKILL if it is still alive 2 s later; a Slurm job's array and merge job
  /// get scancel, and "cancelled" comes once squeue lists neither); false if unknown or finished.
  bool Cancel(const std::string& id);
  /// Jobs started and not yet finished.
  int running() const;
  /// Jobs waiting to start.
  int queued() const;

  struct OutFile {
    std::string name;
    std::uintmax_t bytes = 0;
  };
  /// The files job `id` wrote at the top of its out dir that a reader may fetch (.csv, .json,
  /// .svg, .html; by name), whatever its status; none for an unknown id or a job never started.
  std::vector<OutFile> OutFiles(const std::string& id) const;
  /// One of OutFiles(id)'s files. Throws std::invalid_argument naming the file if it is not one of
  /// them, std::length_error if it is over kMaxArtifactBytes, std::runtime_error if unreadable.
  std::string ReadOutFile(const std::string& id, const std::string& name) const;
  /// Stops every job (children killed), reporting "interrupted" for each queued or running one,
  /// and returns once every update has been delivered; idempotent. Throws std::logic_error if
  /// called from on_update.
  void Shutdown();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace notereach::server::jobs
