#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "notereach/lab/bag_of_features.h"

namespace notereach::lab {

/// Sound vectors S = [BoF, kIoiWeight · IOI] of freshly synthesized random events, as the robot
/// hears them, with the labels only the oracle knows.
struct LabelledSounds {
  std::vector<Eigen::VectorXd> vectors;
  std::vector<int> labels;      ///< Index into `sounds`.
  std::vector<sim::Sound> sounds;
  std::vector<double> ioi_error_s;  ///< Perceived IOI − true IOI, per event.
  int events_played = 0;
};

/// Plays `events` random events (uniform over the layout's distinct sounds) with `timbre`,
/// perceives the audio and projects each event with `bof`. Perceived events are paired with
/// played ones in order; throws std::runtime_error if onsets were missed or doubled.
LabelledSounds HearRandomEvents(const BagOfFeatures& bof, const sim::Layout& layout, sim::Timbre timbre,
                                int events, std::uint64_t seed);

/// Nearest-centroid classification of `test` with centroids from `train` (same label set).
struct SeparationReport {
  double accuracy = 0;
  Eigen::MatrixXi confusion;  ///< rows: true label, columns: predicted.
  std::vector<std::string> labels;
};
SeparationReport NearestCentroid(const LabelledSounds& train, const LabelledSounds& test);

}  // namespace notereach::lab
