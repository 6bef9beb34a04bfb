#pragma once
// The experiment commands' own limits and defaults, in one place: the CLI (experiment_*.cc)
// enforces them, and ParseExperimentRequest (POST /api/v1/experiments) keeps them wherever a
// server job's caps (experiment_jobs.h) are not tighter.

#include <array>
#include <cstdint>

namespace notereach::server::experiment_limits {

inline constexpr int kMaxRuns = 10000;
inline constexpr int kMaxSamples = 100000;
inline constexpr std::int64_t kMaxSeed = std::int64_t{1} << 62;
inline constexpr std::int64_t kDefaultSeed = 1;
/// --budget (candidates per decision) and --budget-ms.
inline constexpr int kMaxBudgetCandidates = 1000000;
inline constexpr double kMaxBudgetMs = 10000;
inline constexpr int kMinEvalDraws = 10;
inline constexpr int kMaxEvalDraws = 100000;
inline constexpr int kMaxJobs = 64;
/// Body reaches, test reaches, imitation attempts and self-evaluation draws per run.
inline constexpr int kMaxReaches = 100000;
inline constexpr int kMaxAttempts = 100000;
inline constexpr int kMaxSelfDraws = 100000;
inline constexpr int kMaxImitationCandidates = 1000;
/// Body experiment: --min-time, --max-time (s).
inline constexpr double kMaxMovementTime_s = 10;
/// Snapshots: --stages (how many, and the largest sample count) and --draws.
inline constexpr int kMaxStages = 12;
inline constexpr int kMaxStage = 100000;
inline constexpr int kMaxSnapshotDraws = 100000;
inline constexpr std::array<int, 3> kDefaultStages = {20, 80, 200};
inline constexpr int kSnapshotsDraws = 300;
/// Progress: --window and --plateau-window, --patience, --threshold (precision per sample cannot
/// change by more than 1).
inline constexpr int kMaxWindow = 10000;
inline constexpr int kMaxPatience = 100000;
inline constexpr double kMaxThreshold = 1;

/// Defaults that differ from lab::ExperimentOptions' (30 runs, 200 samples).
inline constexpr int kSnapshotsRuns = 1;  // the paper shows one example run
inline constexpr int kProgressRuns = 3;
inline constexpr int kBodyRuns = 5;
inline constexpr int kBodySamples = 150;
inline constexpr int kImitationRuns = 4;
inline constexpr int kImitationSamples = 400;

}  // namespace notereach::server::experiment_limits
