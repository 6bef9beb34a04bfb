#include "notereach/engine/reference.h"

#include <Eigen/LU>
#include <cmath>
#include <limits>
#include "internal.h"

namespace notereach::engine::reference {
namespace {

using internal::kLog2Pi;

// log|A| of a symmetric positive definite matrix via LU (independent of the Cholesky paths).
double LogDet(const Matrix& a) {
  const Eigen::PartialPivLU<Matrix> lu(a);
  return lu.matrixLU().diagonal().array().abs().log().sum();
}

}  // namespace

GaussianMixture Condition(const GaussianMixture& gmm, const Indices& given, const Vector& values,
                          const WeightOptions& weights) {
  const Indices target = Complement(gmm.dim(), given);
  GaussianMixture out;
  std::vector<double> log_w;
  for (std::size_t k = 0; k < gmm.components.size(); ++k) {
    const Gaussian& c = gmm.components[k];
    const Matrix sgg_inv = c.covariance(given, given).inverse();
    const Matrix stg = c.covariance(target, given);
    const Vector e = values - c.mean(given);
    Matrix cov = c.covariance(target, target) - stg * sgg_inv * stg.transpose();
    cov = 0.5 * (cov + cov.transpose());
    Gaussian r;
    r.mean = c.mean(target) + stg * sgg_inv * e;
    r.covariance = cov;
    r.precision = cov.inverse();
    r.log_det_covariance = LogDet(cov);
    out.components.push_back(r);
    const double log_marg = -0.5 * (static_cast<double>(given.size()) * kLog2Pi +
                                    LogDet(c.covariance(given, given)) + e.dot(sgg_inv * e));
    log_w.push_back(std::log(gmm.weights[k]) + log_marg);
  }
  out.weights = NormalizeLogWeights(log_w, weights);
  return out;
}

double GoalSetEntropy(const GaussianMixture& gmm, const Indices& x_dims,
                      const std::vector<Vector>& goals, const WeightOptions& weights,
                      double near_radius, double log_volume) {
  const Indices s_dims = Complement(gmm.dim(), x_dims);
  double total = 0;
  for (const Vector& g : goals) {
    GaussianMixture near;
    for (std::size_t k = 0; k < gmm.components.size(); ++k) {
      if (near_radius > 0 && !((gmm.components[k].mean(s_dims) - g).norm() < near_radius)) continue;
      near.weights.push_back(gmm.weights[k]);
      near.components.push_back(gmm.components[k]);
    }
    if (near.components.empty()) {
      total += log_volume;
      continue;
    }
    const GaussianMixture cond = reference::Condition(near, s_dims, g, weights);
    const double d = static_cast<double>(x_dims.size());
    double h = 0;
    for (std::size_t k = 0; k < cond.components.size(); ++k) {
      const double w = cond.weights[k];
      if (w > 0) h += w * (-std::log(w) + 0.5 * (d * (kLog2Pi + 1) + cond.components[k].log_det_covariance));
    }
    total += h;
  }
  return std::log(static_cast<double>(goals.size())) + total / static_cast<double>(goals.size());
}

double EntropyAfterUpdate(const IncrementalGmm& model, const Indices& x_dims,
                          const std::vector<Vector>& goals, const Vector& joint_sample,
                          const WeightOptions& weights, double near_radius, double log_volume) {
  IncrementalGmm copy = model;
  copy.Update(joint_sample);
  return GoalSetEntropy(copy.Mixture(), x_dims, goals, weights, near_radius, log_volume);
}

Vector PredictSound(const GaussianMixture& gmm, const Indices& x_dims, const Vector& x,
                    SoundPrediction rule) {
  const Indices s_dims = Complement(gmm.dim(), x_dims);
  double best = -std::numeric_limits<double>::infinity();
  Vector out;
  for (std::size_t k = 0; k < gmm.components.size(); ++k) {
    const Gaussian& c = gmm.components[k];
    const Matrix sxx = c.covariance(x_dims, x_dims);
    const Matrix sxx_inv = sxx.inverse();
    const Vector e = x - c.mean(x_dims);
    const double log_w = std::log(gmm.weights[k]) -
                         0.5 * (LogDet(sxx) + e.dot(sxx_inv * e));
    const Matrix ssx = c.covariance(s_dims, x_dims);
    const Matrix cond = c.covariance(s_dims, s_dims) - ssx * sxx_inv * ssx.transpose();
    const double peak = rule == SoundPrediction::kHighestPeak ? log_w - 0.5 * LogDet(cond) : log_w;
    if (peak > best) {
      best = peak;
      out = c.mean(s_dims) + ssx * sxx_inv * e;
    }
  }
  return out;
}

}  // namespace notereach::engine::reference
