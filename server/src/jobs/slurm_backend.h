#pragma once
// Experiments on a Slurm cluster (used by the job runner; SlurmOptions is part of its Options): submission through
// scripts/slurm/sweep.sh (a job array of N shards plus a merge job after afterok), following the
// jobs with squeue (while queued or running) and `scontrol show job` (once ended; sacct too if the
// cluster keeps accounting), cancelling with scancel, and each shard's progress from its stderr
// file in the shared directory. Transport only: what a shard or the merge computes is the CLI's.
//
// The shared directory's layout is sweep.sh's (see its header); the paths below name it once for
// the server.

#include <chrono>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace notereach::server::jobs {

struct SlurmOptions {
  /// scripts/slurm/sweep.sh (relative paths are resolved against the server's working dir).
  std::filesystem::path sweep_script = "scripts/slurm/sweep.sh";
  /// Array tasks per experiment; an experiment of fewer runs gets one shard per run.
  int shards = 4;
  /// sbatch --partition, --time (of each shard), --cpus-per-task; empty/0: sweep.sh's defaults.
  std::string partition, time_limit;
  int cpus_per_task = 0;
  /// How often squeue/scontrol are asked and the shards' stderr files read. Shorter follows more
  /// closely and asks slurmctld more often.
  std::chrono::milliseconds poll_interval{1000};
  /// A Slurm client command (sbatch via sweep.sh, squeue, scontrol, scancel) that takes longer is
  /// killed and counted as failed (a slurmctld that does not answer).
  std::chrono::milliseconds command_timeout{30000};
};

/// sweep.sh's layout of DIR.
std::filesystem::path ShardOutDir(const std::filesystem::path& dir, int shard);
std::filesystem::path ShardLogPath(const std::filesystem::path& dir, int shard);
std::filesystem::path MergeLogPath(const std::filesystem::path& dir);

struct CommandResult {
  /// The raw wait status (or −1 if it could not be started or timed out: see `error`).
  int status = -1;
  std::string out, err;
  /// Why it could not be started, timed out or exited non-zero ("" if it exited 0).
  std::string error;
};

/// Runs `argv` (argv[0] looked up in PATH unless it has a '/') with stdout and stderr captured
/// (each up to 1 MiB), killing it after `timeout`.
CommandResult RunCommand(const std::vector<std::string>& argv, std::chrono::milliseconds timeout);

struct SlurmSubmission {
  std::string array_job, merge_job;
  int shards = 0;
};

/// Submits `binary experiment NAME ARGS...` as `shards` array tasks plus the merge job, into
/// `dir` (sweep.sh --dir). Throws std::runtime_error with sweep.sh's message if it fails.
SlurmSubmission SubmitSweep(const SlurmOptions& options, const std::filesystem::path& binary,
                            const std::string& name, const std::vector<std::string>& args,
                            const std::filesystem::path& dir, int shards);

/// Slurm's states of a submission's jobs: each array task's (by shard index) and the merge job's,
/// e.g. PENDING, RUNNING, COMPLETED, FAILED, CANCELLED, TIMEOUT; "UNKNOWN" when neither squeue,
/// scontrol nor sacct knows the job (it ended longer ago than the cluster's MinJobAge, without
/// accounting).
struct SlurmStates {
  std::map<int, std::string> shards;
  std::string merge;
  /// Why a query failed ("" if every command answered).
  std::string error;
};

/// True for the states a job does not leave (COMPLETED, FAILED, CANCELLED, TIMEOUT, ...).
bool IsFinalState(const std::string& state);

/// Asks squeue for the jobs still queued or running and scontrol (then sacct) for the others;
/// `known_final` (states already seen final) is not asked again. If the controller cannot be
/// reached, the jobs it could not say anything about are left out (and `error` says why).
SlurmStates QuerySlurm(const SlurmOptions& options, const SlurmSubmission& submission,
                       const SlurmStates& known_final);

/// scancel of the array and the merge job; returns "" or why it failed.
std::string CancelSlurm(const SlurmOptions& options, const SlurmSubmission& submission);

}  // namespace notereach::server::jobs
