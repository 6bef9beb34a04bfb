#include "notereach/lab/sound_separation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace notereach::lab {

LabelledSounds HearRandomEvents(const BagOfFeatures& bof, const sim::Layout& layout, sim::Timbre timbre,
                                int events, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  LabelledSounds out;
  out.sounds = sim::Oracle(layout).DistinctSounds();
  // One extra event so that the last labelled one is closed by an onset.
  const std::vector<sim::Sound> sequence = RandomSequence(layout, events + 1, rng);
  const sim::Rendering audio = sim::RenderSequence(sequence, timbre, rng);
  const std::vector<sim::PerceivedEvent> heard = sim::Perceive(audio.samples, audio.sample_rate_hz);
  out.events_played = events;
  if (static_cast<int>(heard.size()) != events) {
    std::ostringstream msg;
    msg << "perception heard " << heard.size() << " events of " << events << " played";
    throw std::runtime_error(msg.str());
  }
  for (int i = 0; i < events; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    out.vectors.push_back(bof.SoundVector(heard[iu]));
    out.labels.push_back(static_cast<int>(std::find(out.sounds.begin(), out.sounds.end(), sequence[iu]) -
                                          out.sounds.begin()));
    out.ioi_error_s.push_back(heard[iu].ioi_s - (audio.onset_s[iu + 1] - audio.onset_s[iu]));
  }
  return out;
}

SeparationReport NearestCentroid(const LabelledSounds& train, const LabelledSounds& test) {
  const std::size_t classes = train.sounds.size();
  if (classes == 0 || train.vectors.empty() || test.vectors.empty()) {
    throw std::invalid_argument("NearestCentroid: empty training or test set");
  }
  const auto dim = train.vectors[0].size();
  std::vector<Eigen::VectorXd> centroid(classes, Eigen::VectorXd::Zero(dim));
  std::vector<int> count(classes, 0);
  for (std::size_t i = 0; i < train.vectors.size(); ++i) {
    centroid[static_cast<std::size_t>(train.labels[i])] += train.vectors[i];
    count[static_cast<std::size_t>(train.labels[i])]++;
  }
  for (std::size_t c = 0; c < classes; ++c) {
    if (count[c]) centroid[c] /= count[c];
  }
  SeparationReport r;
  r.confusion = Eigen::MatrixXi::Zero(static_cast<Eigen::Index>(classes), static_cast<Eigen::Index>(classes));
  for (const sim::Sound& s : train.sounds) {
    std::ostringstream name;
    name << s.note << ":" << s.duration_s;
    r.labels.push_back(name.str());
  }
  int correct = 0;
  for (std::size_t i = 0; i < test.vectors.size(); ++i) {
    std::size_t best = 0;
    double best_d = std::numeric_limits<double>::infinity();
    for (std::size_t c = 0; c < classes; ++c) {
      if (!count[c]) continue;
      const double d = (centroid[c] - test.vectors[i]).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = c;
      }
    }
    r.confusion(test.labels[i], static_cast<Eigen::Index>(best))++;
    correct += static_cast<int>(best) == test.labels[i];
  }
  r.accuracy = static_cast<double>(correct) / static_cast<double>(test.vectors.size());
  return r;
}

}  // namespace notereach::lab
