// Algorithm 1's decision around the entropy scorer: strategies, the workspace box, draws of
// p(X|S=G) (GoalSampler, X(s) of eq. 5), where a reach lands (ReachMemory) and SelectNextPosition.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "notereach/engine/active_learning.h"
#include "internal.h"

namespace notereach::engine {
namespace {

using internal::kNegInf;
using internal::Fail;

}  // namespace

Strategy ParseStrategy(const std::string& name) {
  if (name == "random") return Strategy::kRandom;
  if (name == "prior") return Strategy::kPrior;
  if (name == "posterior") return Strategy::kPosterior;
  throw std::invalid_argument("unknown strategy '" + name + "' (known: random, prior, posterior)");
}

std::string ToString(Strategy strategy) {
  switch (strategy) {
    case Strategy::kRandom: return "random";
    case Strategy::kPrior: return "prior";
    case Strategy::kPosterior: return "posterior";
  }
  return "?";
}

void Box::Validate(int dim) const {
  if (lower.size() != dim || upper.size() != dim) {
    std::ostringstream msg;
    msg << "workspace box must have " << dim << " dimensions";
    Fail(msg.str());
  }
  if (!lower.allFinite() || !upper.allFinite() || !(lower.array() < upper.array()).all()) {
    Fail("workspace box needs finite bounds with lower < upper");
  }
}

bool Box::Contains(const Vector& x) const {
  return (x.array() >= lower.array()).all() && (x.array() <= upper.array()).all();
}

Vector Box::Clamp(const Vector& x) const { return x.cwiseMax(lower).cwiseMin(upper); }

GoalSampler::GoalSampler(const IncrementalGmm& model, const Indices& x_dims,
                         const std::vector<Vector>& goals, Box box, const WeightOptions& weights,
                         double discovery_radius, bool near_only)
    : box_(std::move(box)) {
  box_.Validate(static_cast<int>(x_dims.size()));
  if (model.empty()) return;
  const Indices s_dims = Complement(model.dim(), x_dims);
  if (!std::is_sorted(x_dims.begin(), x_dims.end())) Fail("GoalSampler: x_dims must ascend");
  if (goals.empty()) Fail("GoalSampler: no goals");
  const std::vector<char> found = DiscoveredGoals(model, x_dims, goals, discovery_radius);
  for (std::size_t j = 0; j < goals.size(); ++j) {
    std::optional<GaussianMixture> conditional;
    if (found[j]) conditional = GoalConditional(model, x_dims, goals[j], weights, near_only ? discovery_radius : 0.0);
    if (conditional) {
      samplers_.emplace_back(MixtureSampler(*conditional));
    } else {
      samplers_.emplace_back(std::nullopt);
    }
  }
}

Vector GoalSampler::UniformDraw(std::mt19937_64& rng) const {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Vector x(box_.lower.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    x[i] = box_.lower[i] + u(rng) * (box_.upper[i] - box_.lower[i]);
  }
  return x;
}

Vector GoalSampler::Draw(std::mt19937_64& rng) const {
  if (samplers_.empty()) return UniformDraw(rng);
  std::uniform_int_distribution<std::size_t> pick(0, samplers_.size() - 1);
  const std::optional<MixtureSampler>& slot = samplers_[pick(rng)];
  if (!slot) return UniformDraw(rng);
  const MixtureSampler& sampler = *slot;
  constexpr int kRedraws = 16;
  Vector x;
  for (int i = 0; i < kRedraws; ++i) {
    x = sampler.Draw(rng);
    if (box_.Contains(x)) return x;
  }
  return box_.Clamp(x);
}

double SoundError(const Vector& a, const Vector& b) {
  if (a.size() != b.size()) Fail("SoundError: sound vectors of different sizes");
  return (a - b).norm();
}

FilteredPositions SampleFilteredPositions(const IncrementalGmm& model, const Indices& x_dims,
                                          const Vector& sound, int n, double epsilon,
                                          int max_draws, std::mt19937_64& rng,
                                          const WeightOptions& weights, SoundPrediction prediction,
                                          double near_radius) {
  if (n < 0 || max_draws < 0 || !(epsilon >= 0)) {
    Fail("SampleFilteredPositions: need n >= 0, max_draws >= 0 and epsilon >= 0");
  }
  EntropyScorer predictor(model, x_dims, {sound}, weights, prediction);
  FilteredPositions out;
  const std::optional<GaussianMixture> conditional = GoalConditional(model, x_dims, sound, weights, near_radius);
  if (!conditional) return out;
  const MixtureSampler sampler(*conditional);
  while (static_cast<int>(out.positions.size()) < n && out.draws < max_draws) {
    Vector x = sampler.Draw(rng);
    ++out.draws;
    if (SoundError(predictor.PredictSound(x), sound) < epsilon) out.positions.push_back(std::move(x));
  }
  return out;
}

ReachMemory::ReachMemory(double scale) {
  if (!(scale > 0) || !std::isfinite(scale)) Fail("ReachMemory: scale must be positive and finite");
  inv_two_var_ = 0.5 / (scale * scale);
}

void ReachMemory::Add(const Vector& aim, const Vector& touch) {
  if (aim.size() == 0 || aim.size() != touch.size() || !aim.allFinite() || !touch.allFinite() ||
      (!aims_.empty() && aim.size() != aims_[0].size())) {
    Fail("ReachMemory::Add: aim and touch must be finite positions of one size");
  }
  aims_.push_back(aim);
  misses_.push_back(touch - aim);
}

Vector ReachMemory::PredictTouch(const Vector& aim) const {
  if (aims_.empty()) return aim;
  if (aim.size() != aims_[0].size() || !aim.allFinite()) Fail("ReachMemory::PredictTouch: bad aim");
  Vector miss = Vector::Zero(aim.size());
  double total = kPriorWeight;
  for (std::size_t i = 0; i < aims_.size(); ++i) {
    const double w = std::exp(-(aim - aims_[i]).squaredNorm() * inv_two_var_);
    miss += w * misses_[i];
    total += w;
  }
  return aim + miss / total;
}

Selection SelectNextPosition(const IncrementalGmm& model, const Indices& x_dims,
                             const std::vector<Vector>& goals, const Box& box,
                             const SelectionOptions& options, std::mt19937_64& rng) {
  const auto start = std::chrono::steady_clock::now();
  box.Validate(static_cast<int>(x_dims.size()));
  if (options.max_candidates < 0) Fail("SelectNextPosition: max_candidates must be >= 0");
  if (!(options.temperature > 0) || !std::isfinite(options.temperature)) {
    Fail("SelectNextPosition: temperature must be positive and finite");
  }
  if (options.strategy != Strategy::kRandom && options.max_candidates == 0 && !options.deadline) {
    Fail("SelectNextPosition: give a candidate count, a deadline or both");
  }
  Selection out;
  auto finish = [&] {
    out.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return out;
  };
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  auto uniform_in_box = [&] {
    Vector x(box.lower.size());
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      x[i] = box.lower[i] + uniform(rng) * (box.upper[i] - box.lower[i]);
    }
    return x;
  };
  if (model.empty()) {
    // No model yet: p(X|S=G) is the flat prior over the workspace.
    out.position = uniform_in_box();
    return finish();
  }
  if (options.strategy == Strategy::kRandom) {
    GoalSampler sampler(model, x_dims, goals, box, options.weights, options.search.radius,
                        options.search.near_only);
    out.position = sampler.Draw(rng);
    EntropyScorer scorer(model, x_dims, goals, options.weights, options.prediction, options.search, &box);
    out.entropy = scorer.entropy();
    return finish();
  }
  EntropyScorer scorer(model, x_dims, goals, options.weights, options.prediction, options.search, &box);
  out.entropy = scorer.entropy();
  std::optional<GoalSampler> sampler;
  if (options.strategy == Strategy::kPosterior) sampler.emplace(model, x_dims, goals, box, options.weights, options.search.radius,
                                                               options.search.near_only);
  double best_key = kNegInf;
  for (;;) {
    if (options.max_candidates > 0 && out.candidates_scored >= options.max_candidates) break;
    if (options.deadline && out.candidates_scored > 0 &&
        std::chrono::steady_clock::now() >= *options.deadline) {
      break;
    }
    const Vector x = sampler ? sampler->Draw(rng) : uniform_in_box();
    const double score =
        scorer.Score(options.reaches ? Vector(options.reaches->PredictTouch(x).cwiseMax(box.lower).cwiseMin(box.upper)) : x);
    ++out.candidates_scored;
    // Gumbel-max: arg max of score/τ + G, G ~ Gumbel(0,1), is a draw of softmax(score/τ).
    const double u = std::max(uniform(rng), std::numeric_limits<double>::min());
    const double key = score / options.temperature - std::log(-std::log(u));
    if (key > best_key) {
      best_key = key;
      out.position = x;
      out.score = score;
    }
    if (static_cast<int>(out.candidates.size()) < options.keep_candidates) {
      out.candidates.push_back(x);
      out.scores.push_back(score);
    }
  }
  return finish();
}

}  // namespace notereach::engine
