#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "notereach/engine/gaussian_mixture.h"
#include "notereach/engine/incremental_gmm.h"
#include "notereach/sim/audio_features.h"
#include "notereach/sim/keyboard.h"
#include "notereach/sim/synth.h"

namespace notereach::lab {

/// How an event's per-frame posteriors become one vector (paper §III-B: max-pooling).
enum class Pooling {
  /// max over the event of what two consecutive frames agree on, maxₜ min(γₖ(t), γₖ(t+1)) (one
  /// frame: its own posteriors). At the perception's 50 % overlap every stretch of audio lies in
  /// exactly two consecutive frames, so a component counts if it holds over some stretch of the
  /// note in every window that hears it. Default (issue 12, sixth round): under plain max one
  /// frame that straddles a change of timbre toggled a component from one pluck of a key to the
  /// next (one pooled component is ≈ 0.74 ε), and a goal, one hearing of the demonstration, lay
  /// more than ε from most of the robot's own plucks of its key.
  kHeld,
  /// maxₜ γₖ(t), the paper's max-pooling (`--pooling max`).
  kMax,
};

/// Options of the bag-of-features model learnt over MFCC frames (paper §III-B).
struct BofOptions {
  /// A new component's standard deviation per MFCC coefficient, as a multiple of that
  /// coefficient's standard deviation over the training frames. Smaller makes more components.
  double scale_factor = 1.0;
  /// Novelty level of the incremental learner (χ² quantile over the 20 coefficients).
  double novelty_quantile = 0.99;
  /// Frames after which a component still below `prune_min_support` is dropped.
  std::int64_t prune_min_age = 400;
  double prune_min_support = 4;
  Pooling pooling = Pooling::kHeld;
};

/// The weight of the IOI in a sound vector, S = [BoF, w · IOI]: the BoF entries lie in [0, 1] and
/// two notes differ by ≈ 2 (one pooled component more or less is ≈ 1), so with w = 1 a key of the
/// same note and a different length (F:1 for F:0.5, 0.5 apart) would sound like the goal within ε
/// (half the distance between goals). With w = 3 a length twice or half as long counts as a
/// different note does; IOI is perceived to < 15 ms (0.05 in S).
inline constexpr double kIoiWeight = 3.0;
/// The IOI (s) of a sound vector.
inline double IoiSeconds(const Eigen::VectorXd& sound) { return sound.tail(1)[0] / kIoiWeight; }

/// The bag-of-features projection: each MFCC frame becomes its posterior vector over the
/// components of a GMM, and an event is the max over its frames (max-pooling). The GMM is learnt
/// with the engine's incremental learner; the sound vector of an event is S = [BoF, w · IOI].
class BagOfFeatures {
 public:
  /// Wraps a learnt mixture over MFCC frames. Throws std::invalid_argument if it is invalid.
  explicit BagOfFeatures(engine::GaussianMixture mixture, Pooling pooling = Pooling::kHeld);

  /// Streams the frames (columns of each matrix, in order) through an IncrementalGmm.
  /// Throws std::invalid_argument if there are no frames or the sizes differ.
  static BagOfFeatures Learn(const std::vector<Eigen::MatrixXd>& event_frames, const BofOptions& options = {});

  /// Number of components: the length of a pooled vector.
  int size() const { return static_cast<int>(log_norm_.size()); }
  int num_coefficients() const { return dim_; }
  const engine::GaussianMixture& mixture() const { return mixture_; }

  /// The per-frame posteriors γₖ pooled over the frames (columns) by pooling() (a vector of
  /// size(); zeros with no frames).
  Eigen::VectorXd Pool(const Eigen::MatrixXd& mfcc) const;
  Pooling pooling() const { return pooling_; }
  /// S = [Pool(event.mfcc), kIoiWeight · event.ioi_s].
  Eigen::VectorXd SoundVector(const sim::PerceivedEvent& event) const;
  /// Length of a sound vector: size() + 1.
  int sound_dim() const { return size() + 1; }

 private:
  engine::GaussianMixture mixture_;
  Pooling pooling_;
  int dim_ = 0;
  std::vector<double> log_norm_;  // log πₖ − ½ (D log 2π + log|Σₖ|)
};

/// A random note sequence (uniform over the layout's distinct sounds) for learning the BoF model.
std::vector<sim::Sound> RandomSequence(const sim::Layout& layout, int events, std::mt19937_64& rng);

/// Renders `events` random events with `timbre`, perceives the audio as the robot would, and
/// learns the BoF model from the MFCC frames heard (events cut by `perception`).
BagOfFeatures LearnBagOfFeatures(const sim::Layout& layout, sim::Timbre timbre, int events,
                                 std::uint64_t seed, const BofOptions& options = {},
                                 const sim::PerceptionOptions& perception = {});

}  // namespace notereach::lab
