#include "notereach/lab/bag_of_features.h"

#include <cmath>
#include <stdexcept>

#include "notereach/engine/special_functions.h"

namespace notereach::lab {
namespace {
constexpr double kLog2Pi = 1.8378770664093454835606594728112;
}  // namespace

BagOfFeatures::BagOfFeatures(engine::GaussianMixture mixture, Pooling pooling)
    : mixture_(std::move(mixture)), pooling_(pooling) {
  mixture_.Validate();
  dim_ = mixture_.dim();
  for (std::size_t k = 0; k < mixture_.components.size(); ++k) {
    log_norm_.push_back(std::log(mixture_.weights[k]) -
                        0.5 * (dim_ * kLog2Pi + mixture_.components[k].log_det_covariance));
  }
}

BagOfFeatures BagOfFeatures::Learn(const std::vector<Eigen::MatrixXd>& event_frames, const BofOptions& options) {
  long frames = 0;
  int dim = -1;
  Eigen::VectorXd sum, sum2;
  for (const Eigen::MatrixXd& m : event_frames) {
    if (m.cols() == 0) continue;
    if (dim < 0) {
      dim = static_cast<int>(m.rows());
      sum = Eigen::VectorXd::Zero(dim);
      sum2 = Eigen::VectorXd::Zero(dim);
    }
    if (m.rows() != dim) throw std::invalid_argument("BagOfFeatures::Learn: frames of different sizes");
    sum += m.rowwise().sum();
    sum2 += m.array().square().rowwise().sum().matrix();
    frames += m.cols();
  }
  if (frames < 2) throw std::invalid_argument("BagOfFeatures::Learn: needs at least two MFCC frames");
  const Eigen::VectorXd mean = sum / static_cast<double>(frames);
  const Eigen::VectorXd var = (sum2 / static_cast<double>(frames) - mean.array().square().matrix()).cwiseMax(1e-12);
  engine::IncrementalGmmOptions o;
  o.initial_scale = options.scale_factor * var.cwiseSqrt();
  o.min_scale = 1e-2 * o.initial_scale;
  o.novelty_quantile = options.novelty_quantile;
  o.prune_min_age = options.prune_min_age;
  o.prune_min_support = options.prune_min_support;
  engine::IncrementalGmm gmm(o);
  for (const Eigen::MatrixXd& m : event_frames) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) gmm.Update(m.col(c));
  }
  return BagOfFeatures(gmm.Mixture(), options.pooling);
}

Eigen::VectorXd BagOfFeatures::Pool(const Eigen::MatrixXd& mfcc) const {
  const int n = size();
  Eigen::VectorXd pooled = Eigen::VectorXd::Zero(n);
  if (mfcc.cols() == 0) return pooled;
  if (mfcc.rows() != dim_) throw std::invalid_argument("BagOfFeatures::Pool: MFCC frames of the wrong size");
  std::vector<double> log_p(static_cast<std::size_t>(n));
  Eigen::VectorXd e(dim_), t(dim_), gamma(n), previous(n);
  for (Eigen::Index c = 0; c < mfcc.cols(); ++c) {
    for (int k = 0; k < n; ++k) {
      const engine::Gaussian& g = mixture_.components[static_cast<std::size_t>(k)];
      e = mfcc.col(c) - g.mean;
      t.noalias() = g.precision * e;
      log_p[static_cast<std::size_t>(k)] = log_norm_[static_cast<std::size_t>(k)] - 0.5 * std::max(0.0, e.dot(t));
    }
    const double lse = engine::LogSumExp(log_p);
    for (int k = 0; k < n; ++k) gamma[k] = std::exp(log_p[static_cast<std::size_t>(k)] - lse);
    if (pooling_ == Pooling::kMax || mfcc.cols() == 1) {
      pooled = pooled.cwiseMax(gamma);
    } else if (c > 0) {
      pooled = pooled.cwiseMax(gamma.cwiseMin(previous));
    }
    previous = gamma;
  }
  return pooled;
}

Eigen::VectorXd BagOfFeatures::SoundVector(const sim::PerceivedEvent& event) const {
  Eigen::VectorXd s(sound_dim());
  s << Pool(event.mfcc), kIoiWeight * event.ioi_s;
  return s;
}

std::vector<sim::Sound> RandomSequence(const sim::Layout& layout, int events, std::mt19937_64& rng) {
  const std::vector<sim::Sound> sounds = sim::Oracle(layout).DistinctSounds();
  std::uniform_int_distribution<std::size_t> pick(0, sounds.size() - 1);
  std::vector<sim::Sound> out;
  for (int i = 0; i < events; ++i) out.push_back(sounds[pick(rng)]);
  return out;
}

BagOfFeatures LearnBagOfFeatures(const sim::Layout& layout, sim::Timbre timbre, int events,
                                 std::uint64_t seed, const BofOptions& options,
                                 const sim::PerceptionOptions& perception) {
  if (events < 2) throw std::invalid_argument("LearnBagOfFeatures: needs at least 2 events");
  std::mt19937_64 rng(seed);
  const std::vector<sim::Sound> sequence = RandomSequence(layout, events, rng);
  const sim::Rendering audio = sim::RenderSequence(sequence, timbre, rng);
  std::vector<Eigen::MatrixXd> frames;
  for (const sim::PerceivedEvent& e : sim::Perceive(audio.samples, audio.sample_rate_hz, perception)) frames.push_back(e.mfcc);
  return BagOfFeatures::Learn(frames, options);
}

}  // namespace notereach::lab
