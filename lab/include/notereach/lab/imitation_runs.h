#pragma once
// Some runs of the imitation experiment (a shard of it, `--shard I/N`), beside imitation.h.

#include <vector>

#include "notereach/lab/imitation.h"

namespace notereach::lab {

/// The runs SelectedRuns(options.common) names of RunImitationExperiment, in that order: run r is
/// exactly RunImitationExperiment's run r (same world seed RunSeed(seed, r), the same steps), so the
/// shards' runs put together equal the one-process experiment's. The steps are repeated here from
/// imitation.cc's OneImitationRun (which is private to it); experiment_shard_test checks that the
/// two agree byte for byte. Throws as RunImitationExperiment, and as SelectedRuns.
std::vector<ImitationRun> RunImitationRuns(const ImitationExperimentOptions& options, const ProgressFn& progress = {});

}  // namespace notereach::lab
