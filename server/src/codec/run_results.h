#pragma once
// The per-run results of the experiments as JSON, for shards (`notereach experiment ... --shard
// I/N` writes them, `notereach experiment merge` reads them back). One codec per lab result type;
// every double round-trips exactly (nlohmann-json writes the shortest text that reads back as the
// same double) and NaN/±∞, which JSON has no numbers for, are written as the strings "nan", "inf"
// and "-inf". Decoding throws FieldError naming the field that is missing or of the wrong type.

#include <nlohmann/json.hpp>

#include "notereach/lab/body.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/learning_curves.h"

namespace notereach::server {

/// Bumped whenever an encoding below changes: merge refuses shards of another version.
inline constexpr int kRunResultsFormat = 2;

nlohmann::json EncodeRun(const lab::PrecisionRun& run);
void DecodeRun(const nlohmann::json& j, lab::PrecisionRun& run);
nlohmann::json EncodeRun(const lab::SnapshotRun& run);
void DecodeRun(const nlohmann::json& j, lab::SnapshotRun& run);
nlohmann::json EncodeRun(const lab::ProgressReport& run);
void DecodeRun(const nlohmann::json& j, lab::ProgressReport& run);
nlohmann::json EncodeRun(const lab::BodyRun& run);
void DecodeRun(const nlohmann::json& j, lab::BodyRun& run);
nlohmann::json EncodeRun(const lab::ImitationRun& run);
void DecodeRun(const nlohmann::json& j, lab::ImitationRun& run);

/// One forecast practice made, for shards and for a teaching session's journal alike. The flags
/// after `heard_goal`, the state (start, deadline, movement time) and the oracle's sound are
/// optional when decoding (records written before them keep their defaults).
nlohmann::json EncodeForecast(const lab::SuccessForecast& f);
lab::SuccessForecast DecodeForecast(const nlohmann::json& j);

}  // namespace notereach::server
