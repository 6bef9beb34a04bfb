#pragma once
// The names of enumerated options, both ways: one table per option, shared by the CLI's flags
// (experiment_common.h) and the stored or requested session config (app/session_records.cc), so
// a value is spelt the same wherever it is written or read.

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "notereach/engine/gaussian_mixture.h"
#include "notereach/lab/bag_of_features.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/instrument.h"

namespace notereach::server {

/// The names of an option's values, both ways (one table per option).
template <typename E, std::size_t N>
using NameTable = std::array<std::pair<E, const char*>, N>;

template <typename E, std::size_t N>
std::string NameOf(const NameTable<E, N>& table, E value) {
  for (const auto& [v, name] : table)
    if (v == value) return name;
  return table[0].second;
}

/// The value named `text`, or nullopt.
template <typename E, std::size_t N>
std::optional<E> FindNamed(const NameTable<E, N>& table, const std::string& text) {
  for (const auto& [v, name] : table)
    if (text == name) return v;
  return std::nullopt;
}

/// Every name of the table, in its order.
template <typename E, std::size_t N>
std::vector<std::string> NamesOf(const NameTable<E, N>& table) {
  std::vector<std::string> out;
  for (const auto& entry : table) out.emplace_back(entry.second);
  return out;
}

/// The sixth round's perception (issue 12): an event's frames inside it or centred on its
/// onset (sim::PerceptionOptions::frames_inside), and the BoF's pooling (lab::Pooling).
constexpr NameTable<bool, 2> kEventFrames{{{true, "inside"}, {false, "centred"}}};
constexpr NameTable<lab::Pooling, 2> kPoolings{{{lab::Pooling::kHeld, "held"}, {lab::Pooling::kMax, "max"}}};

/// Issue 12's learner ablations (`--sound-scale`, `--sound-prediction`, `--estimate`) and the
/// mixture-weight mapping (`--weights`, `gmm weights --mapping`).
constexpr NameTable<lab::SoundScale, 2> kSoundScales{{{lab::SoundScale::kFromGoals, "goals"}, {lab::SoundScale::kFixed, "fixed"}}};
constexpr NameTable<engine::SoundPrediction, 2> kSoundPredictions{
    {{engine::SoundPrediction::kMostResponsible, "responsible"}, {engine::SoundPrediction::kHighestPeak, "peak"}}};
constexpr NameTable<lab::PrecisionEstimate, 4> kPrecisionEstimates{{{lab::PrecisionEstimate::kNearestPluck, "nearest"},
                                                                     {lab::PrecisionEstimate::kExpected, "expected"},
                                                                     {lab::PrecisionEstimate::kPredicted, "predicted"},
                                                                     {lab::PrecisionEstimate::kWhereHeard, "where-heard"}}};
constexpr NameTable<engine::WeightMapping, 3> kWeightMappings{{{engine::WeightMapping::kClampedRange, "clamped"},
                                                               {engine::WeightMapping::kCompressedRange, "compressed"},
                                                               {engine::WeightMapping::kPosterior, "posterior"}}};

/// Issue 13's imitation and self-evaluation options (the CLI's `--time-filter`, `--think`,
/// `--residual-errors`, `--recalibrate-on`, `--recalibration-slack`, `--recalibration-relevance`, `--self-evaluation`, `--self-starts`, `--busy-arrivals`, `--plan-commands`; the same fields
/// of an experiment request).
constexpr NameTable<lab::TimeFilter, 3> kTimeFilters{
    {{lab::TimeFilter::kOff, "off"}, {lab::TimeFilter::kProduct, "product"}, {lab::TimeFilter::kRest, "rest"}}};
constexpr NameTable<lab::ThinkCharge, 2> kThinkCharges{
    {{lab::ThinkCharge::kFixed, "fixed"}, {lab::ThinkCharge::kMeasured, "measured"}}};
constexpr NameTable<bool, 2> kResidualErrors{{{false, "prequential"}, {true, "current"}}};
constexpr NameTable<lab::RecalibrationData, 5> kRecalibrationData{{{lab::RecalibrationData::kAll, "all"},
                                                                  {lab::RecalibrationData::kRehearsals, "rehearsals"},
                                                                  {lab::RecalibrationData::kRehearsalsFromPrevious, "from-previous"},
                                                                  {lab::RecalibrationData::kRehearsalsByStart, "by-start"},
                                                                  {lab::RecalibrationData::kRehearsalsByRegime, "by-regime"}}};
constexpr NameTable<lab::RecalibrationSlack, 3> kRecalibrationSlack{{{lab::RecalibrationSlack::kOff, "off"},
                                                                    {lab::RecalibrationSlack::kLateness, "lateness"},
                                                                    {lab::RecalibrationSlack::kSlack, "slack"}}};
constexpr NameTable<lab::RecalibrationRelevance, 2> kRecalibrationRelevance{
    {{lab::RecalibrationRelevance::kAll, "all"}, {lab::RecalibrationRelevance::kBelieved, "believed"}}};
constexpr NameTable<lab::RecalibrationNearPrior, 2> kRecalibrationNearPrior{
    {{lab::RecalibrationNearPrior::kIdentity, "identity"}, {lab::RecalibrationNearPrior::kGoal, "goal"}}};
constexpr NameTable<lab::SelfEvaluationMethod, 2> kSelfEvaluationMethods{
    {{lab::SelfEvaluationMethod::kRollout, "rollout"}, {lab::SelfEvaluationMethod::kPairs, "pairs"}}};
constexpr NameTable<lab::SelfStarts, 2> kSelfStarts{
    {{lab::SelfStarts::kRehearsed, "rehearsed"}, {lab::SelfStarts::kModelled, "modelled"}}};
constexpr NameTable<lab::BusyArrivals, 4> kBusyArrivals{{{lab::BusyArrivals::kFailure, "failure"},
                                                         {lab::BusyArrivals::kNoAttempt, "no-attempt"},
                                                         {lab::BusyArrivals::kAtLeisure, "at-leisure"},
                                                         {lab::BusyArrivals::kNextNote, "next-note"}}};
constexpr NameTable<lab::PlanCommands, 3> kPlanCommands{{{lab::PlanCommands::kAsCorrected, "as-corrected"},
                                                         {lab::PlanCommands::kEstimatePlayed, "estimate-played"},
                                                         {lab::PlanCommands::kPlayed, "played"}}};

}  // namespace notereach::server
