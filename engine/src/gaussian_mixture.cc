#include "notereach/engine/gaussian_mixture.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "notereach/engine/check.h"
#include "notereach/engine/special_functions.h"
#include "internal.h"

namespace notereach::engine {
namespace {

using internal::kLog2Pi;

using internal::Fail;

Matrix Symmetrized(const Matrix& a) { return 0.5 * (a + a.transpose()); }

void CheckIndices(int dim, const Indices& dims, const char* what) {
  std::vector<bool> seen(static_cast<std::size_t>(std::max(dim, 0)), false);
  for (int d : dims) {
    if (d < 0 || d >= dim) {
      std::ostringstream msg;
      msg << what << ": dimension index " << d << " outside [0, " << dim << ")";
      Fail(msg.str());
    }
    if (seen[static_cast<std::size_t>(d)]) {
      std::ostringstream msg;
      msg << what << ": dimension index " << d << " given twice";
      Fail(msg.str());
    }
    seen[static_cast<std::size_t>(d)] = true;
  }
}

double LogDetFromLlt(const Eigen::LLT<Matrix>& llt) {
  return 2.0 * llt.matrixLLT().diagonal().array().log().sum();
}

// The conditional of one component on G = g, plus the log marginal density of g.
struct ConditionalPart {
  Gaussian gaussian;
  double log_marginal = 0;
};

ConditionalPart ConditionComponent(const Gaussian& c, const Indices& t, const Indices& g,
                                   const Vector& value) {
  ConditionalPart out;
  const Vector e = value - c.mean(g);
  const auto nt = static_cast<Eigen::Index>(t.size());
  Gaussian& r = out.gaussian;
  double log_det_gg = 0, mahal = 0;
  if (t.size() <= g.size()) {
    // Precision route: Σ_T|G = (Λ_TT)⁻¹, marginal precision of G = Λ_GG − Λ_GT Λ_TT⁻¹ Λ_TG.
    const Matrix lambda_tt = c.precision(t, t);
    Eigen::LLT<Matrix> llt(lambda_tt);
    if (llt.info() != Eigen::Success) Fail("Condition: component precision block not positive definite");
    const Vector w = c.precision(t, g) * e;
    const Vector lw = llt.solve(w);
    r.mean = c.mean(t) - lw;
    r.precision = Symmetrized(lambda_tt);
    r.covariance = Symmetrized(llt.solve(Matrix::Identity(nt, nt)));
    r.log_det_covariance = -LogDetFromLlt(llt);
    log_det_gg = c.log_det_covariance - r.log_det_covariance;
    mahal = e.dot(c.precision(g, g) * e) - w.dot(lw);
  } else {
    // Covariance route: Σ_T|G = Σ_TT − Σ_TG Σ_GG⁻¹ Σ_GT; its precision is Λ_TT.
    const Matrix sigma_gg = c.covariance(g, g);
    Eigen::LLT<Matrix> llt(sigma_gg);
    if (llt.info() != Eigen::Success) Fail("Condition: component covariance block not positive definite");
    const Vector alpha = llt.solve(e);
    const Matrix sigma_tg = c.covariance(t, g);
    r.mean = c.mean(t) + sigma_tg * alpha;
    r.covariance = Symmetrized(c.covariance(t, t) - sigma_tg * llt.solve(sigma_tg.transpose()));
    r.precision = Symmetrized(c.precision(t, t));
    log_det_gg = LogDetFromLlt(llt);
    r.log_det_covariance = c.log_det_covariance - log_det_gg;
    mahal = e.dot(alpha);
  }
  mahal = std::max(mahal, 0.0);
  out.log_marginal = -0.5 * (static_cast<double>(g.size()) * kLog2Pi + log_det_gg + mahal);
  return out;
}

}  // namespace

Gaussian Gaussian::FromCovariance(Vector mean, Matrix covariance) {
  const auto d = mean.size();
  if (d == 0 || covariance.rows() != d || covariance.cols() != d) {
    std::ostringstream msg;
    msg << "Gaussian: mean of size " << d << " needs a " << d << "×" << d << " covariance, got "
        << covariance.rows() << "×" << covariance.cols();
    Fail(msg.str());
  }
  if (!mean.allFinite() || !covariance.allFinite()) Fail("Gaussian: non-finite mean or covariance");
  if (!covariance.isApprox(covariance.transpose(), 1e-9)) Fail("Gaussian: covariance not symmetric");
  Gaussian g;
  g.covariance = Symmetrized(covariance);
  Eigen::LLT<Matrix> llt(g.covariance);
  if (llt.info() != Eigen::Success || !(llt.matrixLLT().diagonal().array() > 0).all()) {
    Fail("Gaussian: covariance not positive definite");
  }
  g.mean = std::move(mean);
  g.precision = Symmetrized(llt.solve(Matrix::Identity(d, d)));
  g.log_det_covariance = LogDetFromLlt(llt);
  if (!std::isfinite(g.log_det_covariance)) Fail("Gaussian: covariance determinant out of range");
  return g;
}

double Gaussian::Mahalanobis2(const Vector& x) const {
  const Vector e = x - mean;
  return std::max(0.0, e.dot(precision * e));
}

double Gaussian::LogDensity(const Vector& x) const {
  return -0.5 * (static_cast<double>(dim()) * kLog2Pi + log_det_covariance + Mahalanobis2(x));
}

void GaussianMixture::Validate() const {
  if (components.empty()) Fail("mixture has no components");
  if (weights.size() != components.size()) Fail("mixture: one weight per component needed");
  const int d = dim();
  double sum = 0;
  for (std::size_t k = 0; k < components.size(); ++k) {
    const Gaussian& c = components[k];
    if (c.dim() != d || c.covariance.rows() != d || c.covariance.cols() != d ||
        c.precision.rows() != d || c.precision.cols() != d) {
      Fail("mixture: component " + std::to_string(k) + " has inconsistent dimensions");
    }
    if (!c.mean.allFinite() || !c.covariance.allFinite() || !c.precision.allFinite() ||
        !std::isfinite(c.log_det_covariance)) {
      Fail("mixture: component " + std::to_string(k) + " is not finite");
    }
    if (!(weights[k] >= 0) || !std::isfinite(weights[k])) {
      Fail("mixture: weight " + std::to_string(k) + " is negative or not finite");
    }
    sum += weights[k];
  }
  if (std::fabs(sum - 1) > 1e-9) Fail("mixture: weights sum to " + std::to_string(sum) + ", not 1");
}

void NormalizeLogWeights(std::span<const double> log_weights, const WeightOptions& options,
                         std::span<double> weights) {

  if (weights.size() != log_weights.size()) Fail("NormalizeLogWeights: size mismatch");
  double hi = -std::numeric_limits<double>::infinity();
  double lo = std::numeric_limits<double>::infinity();
  for (double a : log_weights) {
    if (std::isnan(a) || a == std::numeric_limits<double>::infinity()) {
      Fail("NormalizeLogWeights: NaN or +inf log-weight");
    }
    if (a == -std::numeric_limits<double>::infinity()) continue;
    hi = std::max(hi, a);
    lo = std::min(lo, a);
  }
  if (!std::isfinite(hi)) Fail("NormalizeLogWeights: every log-weight is -inf");
  double alpha = 1;
  if (options.mapping == WeightMapping::kCompressedRange) {
    const double range = options.range_decades * std::numbers::ln10;
    const double spread = hi - lo;
    if (spread > range || (options.expand_narrow_ranges && spread > 0)) alpha = range / spread;
  }
  const double floor = options.mapping == WeightMapping::kClampedRange
                            ? -options.range_decades * std::numbers::ln10
                            : -std::numeric_limits<double>::infinity();
  double sum = 0;
  for (std::size_t k = 0; k < log_weights.size(); ++k) {
    weights[k] = log_weights[k] == -std::numeric_limits<double>::infinity()
                     ? 0.0
                     : std::exp(std::max(floor, alpha * (log_weights[k] - hi)));
    sum += weights[k];
  }
  for (double& w : weights) w /= sum;
}

std::vector<double> NormalizeLogWeights(std::span<const double> log_weights,
                                        const WeightOptions& options) {
  std::vector<double> w(log_weights.size());
  NormalizeLogWeights(log_weights, options, w);
  return w;
}

double LogDensity(const GaussianMixture& gmm, const Vector& x) {
  if (x.size() != gmm.dim()) Fail("LogDensity: point has the wrong dimension");
  std::vector<double> terms(gmm.components.size());
  for (std::size_t k = 0; k < terms.size(); ++k) {
    terms[k] = std::log(gmm.weights[k]) + gmm.components[k].LogDensity(x);
  }
  return LogSumExp(terms);
}

std::vector<double> Responsibilities(const GaussianMixture& gmm, const Vector& x) {
  if (x.size() != gmm.dim()) Fail("Responsibilities: point has the wrong dimension");
  std::vector<double> terms(gmm.components.size());
  for (std::size_t k = 0; k < terms.size(); ++k) {
    terms[k] = std::log(gmm.weights[k]) + gmm.components[k].LogDensity(x);
  }
  return NormalizeLogWeights(terms, WeightOptions{.mapping = WeightMapping::kPosterior});
}

Indices Complement(int dim, const Indices& dims) {
  CheckIndices(dim, dims, "Complement");
  std::vector<bool> used(static_cast<std::size_t>(dim), false);
  for (int d : dims) used[static_cast<std::size_t>(d)] = true;
  Indices out;
  for (int d = 0; d < dim; ++d) {
    if (!used[static_cast<std::size_t>(d)]) out.push_back(d);
  }
  return out;
}

GaussianMixture Marginal(const GaussianMixture& gmm, const Indices& dims) {
  gmm.Validate();
  CheckIndices(gmm.dim(), dims, "Marginal");
  if (dims.empty()) Fail("Marginal: no dimensions kept");
  const Indices rest = Complement(gmm.dim(), dims);
  GaussianMixture out;
  out.weights = gmm.weights;
  const auto m = static_cast<Eigen::Index>(dims.size());
  for (const Gaussian& c : gmm.components) {
    Gaussian r;
    r.mean = c.mean(dims);
    r.covariance = Symmetrized(c.covariance(dims, dims));
    if (rest.empty()) {
      r.precision = c.precision;
      r.log_det_covariance = c.log_det_covariance;
    } else if (rest.size() <= dims.size()) {
      // Marginal precision = Schur complement Λ_MM − Λ_MR Λ_RR⁻¹ Λ_RM; log|Σ_MM| = log|Σ| + log|Λ_RR|.
      Eigen::LLT<Matrix> llt(c.precision(rest, rest));
      if (llt.info() != Eigen::Success) Fail("Marginal: precision block not positive definite");
      const Matrix lambda_rm = c.precision(rest, dims);
      r.precision = Symmetrized(c.precision(dims, dims) - lambda_rm.transpose() * llt.solve(lambda_rm));
      r.log_det_covariance = c.log_det_covariance + LogDetFromLlt(llt);
    } else {
      Eigen::LLT<Matrix> llt(r.covariance);
      if (llt.info() != Eigen::Success) Fail("Marginal: covariance block not positive definite");
      r.precision = Symmetrized(llt.solve(Matrix::Identity(m, m)));
      r.log_det_covariance = LogDetFromLlt(llt);
    }
    out.components.push_back(std::move(r));
  }
  return out;
}

GaussianMixture Condition(const GaussianMixture& gmm, const Indices& given,
                          const Vector& given_values, const WeightOptions& options) {
  gmm.Validate();
  CheckIndices(gmm.dim(), given, "Condition");
  if (static_cast<Eigen::Index>(given.size()) != given_values.size()) {
    std::ostringstream msg;
    msg << "Condition: " << given.size() << " indices but " << given_values.size() << " values";
    Fail(msg.str());
  }
  if (!given_values.allFinite()) Fail("Condition: non-finite conditioning value");
  const Indices target = Complement(gmm.dim(), given);
  if (target.empty()) Fail("Condition: every dimension is given, nothing left to condition");
  if (given.empty()) return gmm;
  GaussianMixture out;
  std::vector<double> log_w(gmm.components.size());
  for (std::size_t k = 0; k < gmm.components.size(); ++k) {
    ConditionalPart part = ConditionComponent(gmm.components[k], target, given, given_values);
    log_w[k] = (gmm.weights[k] > 0 ? std::log(gmm.weights[k])
                                   : -std::numeric_limits<double>::infinity()) +
               part.log_marginal;
    out.components.push_back(std::move(part.gaussian));
  }
  out.weights = NormalizeLogWeights(log_w, options);
  return out;
}

Vector ApproximateMode(const GaussianMixture& gmm) {
  gmm.Validate();
  std::size_t best = 0;
  double best_peak = -std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < gmm.components.size(); ++k) {
    if (!(gmm.weights[k] > 0)) continue;
    const double peak = std::log(gmm.weights[k]) - 0.5 * gmm.components[k].log_det_covariance;
    if (peak > best_peak) {
      best_peak = peak;
      best = k;
    }
  }
  return gmm.components[best].mean;
}

Vector MostWeightedMean(const GaussianMixture& gmm) {
  gmm.Validate();
  const auto best = std::max_element(gmm.weights.begin(), gmm.weights.end()) - gmm.weights.begin();
  return gmm.components[static_cast<std::size_t>(best)].mean;
}

Vector PredictOutput(const GaussianMixture& gmm, const Indices& given, const Vector& given_values,
                     SoundPrediction rule) {
  const GaussianMixture c =
      Condition(gmm, given, given_values, WeightOptions{.mapping = WeightMapping::kPosterior});
  return rule == SoundPrediction::kHighestPeak ? ApproximateMode(c) : MostWeightedMean(c);
}

double EntropyUpperBound(const GaussianMixture& gmm) {
  gmm.Validate();
  const double d = gmm.dim();
  double h = 0;
  for (std::size_t k = 0; k < gmm.components.size(); ++k) {
    const double w = gmm.weights[k];
    if (!(w > 0)) continue;
    h += w * (-std::log(w) + 0.5 * (d * (kLog2Pi + 1) + gmm.components[k].log_det_covariance));
  }
  return h;
}

MixtureSampler::MixtureSampler(const GaussianMixture& gmm) {
  gmm.Validate();
  dim_ = gmm.dim();
  double acc = 0;
  for (std::size_t k = 0; k < gmm.components.size(); ++k) {
    acc += gmm.weights[k];
    cumulative_.push_back(acc);
    means_.push_back(gmm.components[k].mean);
    Eigen::LLT<Matrix> llt(gmm.components[k].covariance);
    if (llt.info() != Eigen::Success) Fail("MixtureSampler: covariance not positive definite");
    factors_.emplace_back(llt.matrixL());
  }
  cumulative_.back() = 1.0;
}

Vector MixtureSampler::Draw(std::mt19937_64& rng) const {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double u = uniform(rng);
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), u);
  const auto k = static_cast<std::size_t>(
      std::min<std::ptrdiff_t>(it - cumulative_.begin(), static_cast<std::ptrdiff_t>(means_.size()) - 1));
  Vector z(dim_);
  for (int i = 0; i < dim_; ++i) z[i] = normal(rng);
  return means_[k] + factors_[k] * z;
}

Matrix MixtureSampler::Draw(int n, std::mt19937_64& rng) const {
  if (n < 0) Fail("MixtureSampler: negative number of draws");
  Matrix out(dim_, n);
  for (int i = 0; i < n; ++i) out.col(i) = Draw(rng);
  return out;
}

}  // namespace notereach::engine
