// The kernel of the body model's calibrated draws over practised commands, the choice of its
// bandwidth by leave-one-out energy score (issue 13, sixth round), the errors it picks (their
// trend, today's model's errors) and the draws it makes.
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "notereach/engine/body_model.h"
#include "internal.h"

namespace notereach::engine {
namespace {

// ‖r_i − r_k‖ of every pair of residuals[0, n).
Eigen::MatrixXd ErrorDistances(const std::vector<DeadlineResidual>& residuals, std::size_t n) {
  Eigen::MatrixXd distance(n, n);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < n; ++k) distance(i, k) = (residuals[i].error - residuals[k].error).norm();
  }
  return distance;
}

// ResidualKernel::LeaveOneOutScore with the distances computed once (n >= 2).
double LeaveOneOut(const ResidualKernel& kernel, const std::vector<DeadlineResidual>& residuals, std::size_t n,
                   double m, const Eigen::MatrixXd& distance) {
  constexpr std::size_t kMaxHeldOut = 100;
  const std::size_t held = std::min(n, kMaxHeldOut);
  const double prior = std::max(kernel.prior_count, 0.0);
  const double spread = prior / static_cast<double>(n - 1);
  std::vector<double> w;
  Eigen::VectorXd p(n);
  double total = 0;
  for (std::size_t t = 0; t < held; ++t) {
    const std::size_t j = (2 * t + 1) * n / (2 * held);
    kernel.Weights(residuals, n, ResidualKernel::Command(residuals[j]), m, j, w);
    double sum = 0;
    for (double v : w) sum += v;
    const double norm = sum + prior;
    if (!(norm > 0)) continue;  // no prior count and no neighbour: nothing forecast
    for (std::size_t i = 0; i < n; ++i) p[static_cast<Eigen::Index>(i)] = i == j ? 0.0 : (w[i] + spread) / norm;
    total += p.dot(distance.col(static_cast<Eigen::Index>(j))) - 0.5 * p.dot(distance * p);
  }
  return total / static_cast<double>(held);
}

}  // namespace

Eigen::Matrix<double, 6, 1> ResidualKernel::Command(const DeadlineResidual& r) {
  Eigen::Matrix<double, 6, 1> c;
  c << r.start, r.goal, r.movement_time_s, r.deadline_s;
  return c;
}

void ResidualKernel::Weights(const std::vector<DeadlineResidual>& residuals, std::size_t n,
                             const Eigen::Matrix<double, 6, 1>& query, double m, std::size_t skip,
                             std::vector<double>& weights) const {
  if (n > residuals.size()) internal::Fail("ResidualKernel: more residuals asked for than there are");
  if (!(m > 0) || !std::isfinite(m)) internal::Fail("ResidualKernel: the bandwidth multiple must be positive");
  weights.resize(n);
  const Eigen::Matrix<double, 6, 1> inverse_h = (m * scales).cwiseInverse();
  const double count = static_cast<double>(n);
  const double life = half_life * count;
  for (std::size_t j = 0; j < n; ++j) {
    if (j == skip) {
      weights[j] = 0;
      continue;
    }
    const double recency = life > 0 ? std::exp2(-(count - 1 - static_cast<double>(j)) / life) : 1.0;
    weights[j] = recency * std::exp(-0.5 * (Command(residuals[j]) - query).cwiseProduct(inverse_h).squaredNorm());
  }
}

double ResidualKernel::LeaveOneOutScore(const std::vector<DeadlineResidual>& residuals, std::size_t n,
                                        double m) const {
  if (n > residuals.size()) internal::Fail("ResidualKernel: more residuals asked for than there are");
  if (!(m > 0) || !std::isfinite(m)) internal::Fail("ResidualKernel: the bandwidth multiple must be positive");
  if (n < 2) return 0;
  return LeaveOneOut(*this, residuals, n, m, ErrorDistances(residuals, n));
}

double ResidualKernel::CrossValidatedBandwidth(const std::vector<DeadlineResidual>& residuals, std::size_t n,
                                               const std::vector<double>& grid) const {
  if (grid.empty()) internal::Fail("ResidualKernel: empty bandwidth grid");
  for (double m : grid) {
    if (!(m > 0) || !std::isfinite(m)) internal::Fail("ResidualKernel: the bandwidth multiple must be positive");
  }
  if (n > residuals.size()) internal::Fail("ResidualKernel: more residuals asked for than there are");
  if (n < 8) return 1;
  const Eigen::MatrixXd distance = ErrorDistances(residuals, n);
  double best = grid.front(), best_score = std::numeric_limits<double>::infinity();
  for (double m : grid) {
    const double score = LeaveOneOut(*this, residuals, n, m, distance);
    if (score < best_score) {
      best_score = score;
      best = m;
    }
  }
  return best;
}

const std::vector<double>& ResidualKernel::DefaultGrid() {
  static const std::vector<double> grid = {0.25, 0.35, 0.5, 0.7, 1.0, 1.4};
  return grid;
}

std::size_t ResidualKernel::RefitPoint(std::size_t n) {
  std::size_t point = 0;
  for (std::size_t next = 8; next <= n; next = (5 * next + 3) / 4) point = next;
  return point;
}

double ResidualKernel::TrendSlope(const std::vector<DeadlineResidual>& residuals, std::size_t n) {
  if (n > residuals.size()) internal::Fail("ResidualKernel: more residuals asked for than there are");
  if (n < 8) return 0;
  constexpr double kFloor = 1e-8;  // (0.1 mm)²: an exact hit would weigh as −∞ in the log
  const double count = static_cast<double>(n);
  double mean_t = 0, mean_y = 0;
  for (std::size_t j = 0; j < n; ++j) {
    mean_t += ((static_cast<double>(j) + 1) / count - 1) / count;
    mean_y += std::log(std::max(residuals[j].error.squaredNorm(), kFloor)) / count;
  }
  double stt = 0, sty = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const double t = (static_cast<double>(j) + 1) / count - 1 - mean_t;
    stt += t * t;
    sty += t * (std::log(std::max(residuals[j].error.squaredNorm(), kFloor)) - mean_y);
  }
  return sty / stt;
}

ResidualKernel BodyModel::residual_kernel() const {
  ResidualKernel kernel{options_.deadline_gmm.initial_scale.tail<6>(), options_.deadline_residual_half_life,
                        options_.deadline_residual_prior_count};
  if (options_.deadline_residual_time_scale_s > 0) kernel.scales.tail<2>().setConstant(options_.deadline_residual_time_scale_s);
  return kernel;
}

void BodyModel::RefitResidualTrend() {
  if (options_.deadline_residual_trend) residual_trend_slope_ = ResidualKernel::TrendSlope(residuals_, residuals_.size());
}

void BodyModel::RefitResidualBandwidth() {
  if (!options_.deadline_residual_cross_validate) return;
  residual_bandwidth_ = residual_kernel().CrossValidatedBandwidth(
      residuals_, ResidualKernel::RefitPoint(residuals_.size()), ResidualKernel::DefaultGrid());
}

void BodyModel::RefreshCurrentErrors() {
  if (!options_.deadline_residual_current) return;  // the prequential residuals are drawn as they are
  current_errors_.resize(residuals_.size());
  for (std::size_t j = 0; j < residuals_.size(); ++j) {
    const DeadlineResidual& r = residuals_[j];
    current_errors_[j] =
        r.observed.allFinite()
            ? Eigen::Vector2d(r.observed - ExpectedPositionErrorAtDeadline(r.start, r.goal, r.movement_time_s, r.deadline_s))
            : r.error;
  }
}

Eigen::Vector2d BodyModel::draw_error(std::size_t j) const {
  const Eigen::Vector2d e = options_.deadline_residual_current ? current_errors_[j] : residuals_[j].error;
  if (residual_trend_slope_ == 0) return e;
  const double t = (static_cast<double>(j) + 1) / static_cast<double>(residuals_.size()) - 1;
  return e * std::exp(-0.5 * residual_trend_slope_ * t);
}

std::vector<Eigen::Vector2d> BodyModel::SampleCalibratedPositionsAtDeadline(
    const Eigen::Vector2d& start, const Eigen::Vector2d& goal, double movement_time_s,
    double deadline_s, int n, std::mt19937_64& rng) const {
  if (n < 0) internal::Fail("BodyModel::SampleCalibratedPositionsAtDeadline: n must be >= 0, got " + std::to_string(n));
  const double n0 = options_.deadline_residual_prior_count;
  if (n0 <= 0 || residuals_.empty()) return SamplePositionsAtDeadline(start, goal, movement_time_s, deadline_s, n, rng);
  const GaussianMixture conditional = PositionErrorAtDeadline(start, goal, movement_time_s, deadline_s);
  const MixtureSampler sampler(conditional);
  std::vector<Eigen::Vector2d> out;
  out.reserve(static_cast<std::size_t>(n));
  // Kernel weights over the command [xⁱ, xᵍ, T, τ] (ResidualKernel).
  Eigen::Matrix<double, 6, 1> query;
  query << start, goal, movement_time_s, deadline_s;
  std::vector<double> cumulative;
  residual_kernel().Weights(residuals_, residuals_.size(), query, residual_bandwidth_, residuals_.size(), cumulative);
  // With deadline_residual_centred, the residuals' weighted mean for this query (their shared bias).
  Eigen::Vector2d bias = Eigen::Vector2d::Zero();
  double total = 0;
  for (std::size_t j = 0; j < cumulative.size(); ++j) {
    if (options_.deadline_residual_centred) bias += cumulative[j] * draw_error(j);
    total += cumulative[j];
    cumulative[j] = total;
  }
  if (total > 0) bias /= total;
  const Eigen::Vector2d mean = MixtureMean(conditional).head<2>() - bias;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int j = 0; j < n; ++j) {
    const double u = unit(rng) * (n0 + total);
    if (u < n0) {
      out.emplace_back(goal + sampler.Draw(1, rng).col(0));
      continue;
    }
    const auto it = std::lower_bound(cumulative.begin(), cumulative.end(), u - n0);
    const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(it - cumulative.begin()), residuals_.size() - 1);
    out.emplace_back(goal + mean + draw_error(k));
  }
  return out;
}

}  // namespace notereach::engine
