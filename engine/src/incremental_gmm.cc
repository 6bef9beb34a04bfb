#include "notereach/engine/incremental_gmm.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "notereach/engine/check.h"
#include "notereach/engine/statistics.h"
#include "notereach/engine/special_functions.h"
#include "internal.h"

namespace notereach::engine {
namespace {

using internal::Fail;

constexpr double kMinScale = 1e-100, kMaxScale = 1e100;
// Largest condition number of a restored covariance (learning keeps them far below: σ spans a few
// decades at most).
constexpr double kMaxCondition = 1e15;

void ValidateOptions(const IncrementalGmmOptions& o) {
  const auto d = o.initial_scale.size();
  if (d == 0) Fail("IncrementalGmm: initial_scale is empty (it fixes the dimension)");
  // Scales are squared (variances), inverted (whitening) and scaled by 1e-3 (the default floor):
  // outside [kMinScale, kMaxScale] these under- or overflow and a covariance stops being positive
  // definite (fuzz_model: an initial scale of 2e-320 made the floor 0 and its inverse infinite).
  if (!o.initial_scale.allFinite() || !(o.initial_scale.array() >= kMinScale).all() ||
      !(o.initial_scale.array() <= kMaxScale).all()) {
    Fail("IncrementalGmm: initial_scale must lie in [1e-100, 1e100] in every dimension");
  }
  if (o.min_scale.size() != 0) {
    if (o.min_scale.size() != d) {
      std::ostringstream msg;
      msg << "IncrementalGmm: min_scale has " << o.min_scale.size() << " entries, expected " << d;
      Fail(msg.str());
    }
    if (!o.min_scale.allFinite() || !(o.min_scale.array() >= kMinScale).all() ||
        !(o.min_scale.array() <= kMaxScale).all()) {
      Fail("IncrementalGmm: min_scale must lie in [1e-100, 1e100]");
    }
  }
  if (!(o.novelty_quantile > 0 && o.novelty_quantile < 1)) {
    Fail("IncrementalGmm: novelty_quantile must lie in (0, 1), got " +
         std::to_string(o.novelty_quantile));
  }
  if (!(o.min_posterior >= 0 && o.min_posterior < 1)) {
    Fail("IncrementalGmm: min_posterior must lie in [0, 1)");
  }
  if (o.prune_min_age < 0 || !(o.prune_min_support >= 0) || !std::isfinite(o.prune_min_support)) {
    Fail("IncrementalGmm: pruning thresholds must be non-negative");
  }
  if (o.refactor_every < 0) Fail("IncrementalGmm: refactor_every must be >= 0");
}

using internal::kLog2Pi;

}  // namespace

IncrementalGmm::IncrementalGmm(IncrementalGmmOptions options) : options_(std::move(options)) {
  ValidateOptions(options_);
  min_scale_ = options_.min_scale.size() ? options_.min_scale : Vector(1e-3 * options_.initial_scale);
  novelty_threshold_ = ChiSquareQuantile(options_.novelty_quantile, dim());
}

IncrementalGmm IncrementalGmm::FromState(IncrementalGmmState state) {
  IncrementalGmm model(std::move(state.options));
  if (state.num_samples < 0) Fail("IncrementalGmm state: negative sample count");
  const int d = model.dim();
  for (std::size_t k = 0; k < state.components.size(); ++k) {
    const ComponentState& c = state.components[k];
    const Gaussian& g = c.gaussian;
    const std::string which = "IncrementalGmm state: component " + std::to_string(k);
    if (g.dim() != d || g.covariance.rows() != d || g.covariance.cols() != d ||
        g.precision.rows() != d || g.precision.cols() != d) {
      Fail(which + " has the wrong dimension (model is " + std::to_string(d) + "-D)");
    }
    if (!g.mean.allFinite() || !g.covariance.allFinite() || !g.precision.allFinite() ||
        !std::isfinite(g.log_det_covariance)) {
      Fail(which + " is not finite");
    }
    if (!(c.support > 0) || !std::isfinite(c.support)) Fail(which + " has non-positive support");
    if (c.created_at < 0 || c.created_at > state.num_samples) Fail(which + " has a bad creation time");
    if (c.updates_since_refactor < 0) Fail(which + " has a negative update count");
    // LLT reads one triangle only: an asymmetric Σ passed it, then failed its first refactor
    // (found by fuzz_model). Symmetric as Gaussian::FromCovariance asks, positive definite, and
    // conditioned well enough that refactoring it (in double precision) cannot fail.
    if (!g.covariance.isApprox(g.covariance.transpose(), 1e-9)) Fail(which + " covariance is not symmetric");
    Eigen::SelfAdjointEigenSolver<Matrix> eig(0.5 * (g.covariance + g.covariance.transpose()), Eigen::EigenvaluesOnly);
    if (eig.info() != Eigen::Success || !(eig.eigenvalues().minCoeff() > 0)) {
      Fail(which + " covariance is not positive definite");
    }
    if (eig.eigenvalues().maxCoeff() > kMaxCondition * eig.eigenvalues().minCoeff()) {
      Fail(which + " covariance is too ill-conditioned (condition number over 1e15)");
    }
  }
  model.num_samples_ = state.num_samples;
  model.components_ = std::move(state.components);
  return model;
}

void IncrementalGmm::CheckSample(const Vector& x) const {
  if (x.size() != dim()) {
    std::ostringstream msg;
    msg << "IncrementalGmm: sample has " << x.size() << " dimensions, model has " << dim();
    Fail(msg.str());
  }
  if (!x.allFinite()) Fail("IncrementalGmm: sample has a non-finite entry");
}

double IncrementalGmm::TotalSupport() const {
  double total = 0;
  for (const ComponentState& c : components_) total += c.support;
  return total;
}

double IncrementalGmm::weight(int k) const {
  NR_DEMAND(k >= 0 && k < num_components());
  return components_[static_cast<std::size_t>(k)].support / TotalSupport();
}

IncrementalGmm::UpdatePlan IncrementalGmm::Plan(const Vector& x) const {
  CheckSample(x);
  UpdatePlan plan;
  const std::size_t n = components_.size();
  plan.posteriors.assign(n, 0.0);
  if (n == 0) {
    plan.creates = true;
    return plan;
  }
  const double log_total = std::log(TotalSupport());
  std::vector<double> log_p(n);
  bool novel = true;
  for (std::size_t k = 0; k < n; ++k) {
    const Gaussian& g = components_[k].gaussian;
    const double d2 = g.Mahalanobis2(x);
    novel = novel && d2 > novelty_threshold_;
    log_p[k] = std::log(components_[k].support) - log_total -
               0.5 * (dim() * kLog2Pi + g.log_det_covariance + d2);
  }
  if (novel) {
    plan.creates = true;
    return plan;
  }
  NormalizeLogWeights(log_p, WeightOptions{.mapping = WeightMapping::kPosterior}, plan.posteriors);
  for (double& gamma : plan.posteriors) {
    if (gamma < options_.min_posterior) gamma = 0;
  }
  return plan;
}

void IncrementalGmm::Update(const Vector& x) {
  const UpdatePlan plan = Plan(x);
  ++num_samples_;
  if (plan.creates) {
    Create(x);
  } else {
    for (std::size_t k = 0; k < components_.size(); ++k) {
      if (plan.posteriors[k] > 0) UpdateComponent(components_[k], x, plan.posteriors[k]);
    }
  }
  Prune();
}

void IncrementalGmm::Create(const Vector& x) {
  ComponentState c;
  const Vector var = options_.initial_scale.array().square();
  c.gaussian.mean = x;
  c.gaussian.covariance = var.asDiagonal();
  c.gaussian.precision = var.cwiseInverse().asDiagonal();
  c.gaussian.log_det_covariance = var.array().log().sum();
  c.support = 1;
  c.created_at = num_samples_;
  components_.push_back(std::move(c));
}

void IncrementalGmm::UpdateComponent(ComponentState& c, const Vector& x, double gamma) {
  Gaussian& g = c.gaussian;
  c.support += gamma;
  const double omega = gamma / c.support;  // ≤ ½ since support ≥ 1 before
  const Vector e = x - g.mean;
  const Vector u = g.precision * e;
  const double d2 = std::max(0.0, e.dot(u));
  g.mean.noalias() += omega * e;
  // Σ ← (1−ω)(Σ + ω e eᵀ)
  g.covariance.noalias() += omega * e * e.transpose();
  g.covariance *= (1 - omega);
  // Λ ← (Λ − ω/(1+ω d²) u uᵀ)/(1−ω)      (Sherman–Morrison)
  g.precision.noalias() -= (omega / (1 + omega * d2)) * u * u.transpose();
  g.precision /= (1 - omega);
  // log|Σ| ← log|Σ| + D log(1−ω) + log(1 + ω d²)   (matrix determinant lemma)
  g.log_det_covariance += dim() * std::log1p(-omega) + std::log1p(omega * d2);
  ++c.updates_since_refactor;
  const bool due = options_.refactor_every > 0 && c.updates_since_refactor >= options_.refactor_every;
  if (due || !(g.precision.diagonal().array() > 0).all() || !std::isfinite(g.log_det_covariance)) {
    RefactorComponent(c);
  }
}

void IncrementalGmm::RefactorComponent(ComponentState& c) {
  Gaussian& g = c.gaussian;
  const auto d = g.covariance.rows();
  g.covariance = 0.5 * (g.covariance + g.covariance.transpose());
  // Enforce Σ ⪰ diag(floor²): check Σ − 0.999·diag(floor²) ≻ 0, else clamp the eigenvalues of
  // the floor-whitened covariance at 1 (the smallest change in that metric).
  const Vector floor_var = min_scale_.array().square();
  Matrix slack = g.covariance;
  slack.diagonal() -= 0.999 * floor_var;
  Eigen::LLT<Matrix> check(slack);
  if (check.info() != Eigen::Success) {
    const Vector s_inv = min_scale_.cwiseInverse();
    const Matrix whitened = s_inv.asDiagonal() * g.covariance * s_inv.asDiagonal();
    Eigen::SelfAdjointEigenSolver<Matrix> eig(whitened);
    NR_DEMAND(eig.info() == Eigen::Success);
    const Vector clamped = eig.eigenvalues().cwiseMax(1.0);
    const Matrix fixed = eig.eigenvectors() * clamped.asDiagonal() * eig.eigenvectors().transpose();
    g.covariance = min_scale_.asDiagonal() * fixed * min_scale_.asDiagonal();
    g.covariance = 0.5 * (g.covariance + g.covariance.transpose());
  }
  Eigen::LLT<Matrix> llt(g.covariance);
  NR_DEMAND(llt.info() == Eigen::Success);
  g.precision = llt.solve(Matrix::Identity(d, d));
  g.precision = 0.5 * (g.precision + g.precision.transpose());
  g.log_det_covariance = 2.0 * llt.matrixLLT().diagonal().array().log().sum();
  NR_DEMAND(std::isfinite(g.log_det_covariance));
  c.updates_since_refactor = 0;
}

void IncrementalGmm::Refactor() {
  for (ComponentState& c : components_) RefactorComponent(c);
}

bool IncrementalGmm::IsSpurious(double support, std::int64_t created_at,
                                std::int64_t num_samples) const {
  return options_.prune_min_age > 0 && num_samples - created_at > options_.prune_min_age &&
         support < options_.prune_min_support;
}

void IncrementalGmm::Prune() {
  if (options_.prune_min_age == 0 || components_.empty()) return;
  std::size_t strongest = 0;
  for (std::size_t k = 1; k < components_.size(); ++k) {
    if (components_[k].support > components_[strongest].support) strongest = k;
  }
  std::vector<ComponentState> kept;
  kept.reserve(components_.size());
  for (std::size_t k = 0; k < components_.size(); ++k) {
    const ComponentState& c = components_[k];
    if (k == strongest || !IsSpurious(c.support, c.created_at, num_samples_)) {
      kept.push_back(std::move(components_[k]));
    }
  }
  components_ = std::move(kept);
}

GaussianMixture IncrementalGmm::Mixture() const {
  if (components_.empty()) Fail("IncrementalGmm: the model has no components yet");
  GaussianMixture m;
  const double total = TotalSupport();
  for (const ComponentState& c : components_) {
    m.weights.push_back(c.support / total);
    m.components.push_back(c.gaussian);
  }
  return m;
}

IncrementalGmmState IncrementalGmm::State() const {
  return IncrementalGmmState{options_, num_samples_, components_};
}

std::uint64_t IncrementalGmm::Fingerprint() const {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  auto mix = [&h](std::uint64_t v) {
    for (int i = 0; i < 8; ++i) {
      h ^= (v >> (8 * i)) & 0xffu;
      h *= 1099511628211ull;
    }
  };
  auto mix_double = [&](double v) { mix(std::bit_cast<std::uint64_t>(v)); };
  auto mix_array = [&](const auto& a) {
    for (Eigen::Index i = 0; i < a.size(); ++i) mix_double(a.data()[i]);
  };
  mix(static_cast<std::uint64_t>(num_samples_));
  mix(components_.size());
  for (const ComponentState& c : components_) {
    mix_array(c.gaussian.mean);
    mix_array(c.gaussian.covariance);
    mix_array(c.gaussian.precision);
    mix_double(c.gaussian.log_det_covariance);
    mix_double(c.support);
    mix(static_cast<std::uint64_t>(c.created_at));
    mix(static_cast<std::uint64_t>(c.updates_since_refactor));
  }
  return h;
}

Vector InitialScaleFromData(const std::vector<Vector>& rows) {
  if (rows.empty()) throw std::invalid_argument("InitialScaleFromData: no rows");
  const Eigen::Index d = rows.front().size();
  Vector scale(d);
  std::vector<double> column(rows.size());
  for (Eigen::Index i = 0; i < d; ++i) {
    for (std::size_t r = 0; r < rows.size(); ++r) {
      if (rows[r].size() != d) throw std::invalid_argument("InitialScaleFromData: rows of different sizes");
      column[r] = rows[r][i];
    }
    const double spread = RobustSpread(column);
    scale[i] = spread > 0 ? spread : 1e-3 * std::max(1.0, std::abs(column.front()));
  }
  return scale;
}

}  // namespace notereach::engine
