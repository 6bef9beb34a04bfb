#include "notereach/engine/active_learning.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "notereach/engine/check.h"
#include "notereach/engine/special_functions.h"
#include "internal.h"

namespace notereach::engine {
namespace {

using internal::kLog2Pi;
constexpr double kLog2PiE = kLog2Pi + 1.0;
using internal::kNegInf;

using internal::Fail;

}  // namespace

std::vector<char> DiscoveredGoals(const IncrementalGmm& model, const Indices& x_dims,
                                  const std::vector<Vector>& goals, double radius) {
  std::vector<char> found(goals.size(), radius > 0 ? 0 : 1);
  if (!(radius > 0)) return found;
  const Indices s_dims = Complement(model.dim(), x_dims);
  for (const ComponentState& c : model.components()) {
    const Vector mean_s = c.gaussian.mean(s_dims);
    for (std::size_t j = 0; j < goals.size(); ++j) {
      if (!found[j] && goals[j].size() == mean_s.size() && (mean_s - goals[j]).norm() < radius) found[j] = 1;
    }
  }
  return found;
}

std::optional<GaussianMixture> GoalConditional(const IncrementalGmm& model, const Indices& x_dims,
                                               const Vector& goal, const WeightOptions& weights,
                                               double near_radius) {
  const Indices s_dims = Complement(model.dim(), x_dims);
  if (goal.size() != static_cast<Eigen::Index>(s_dims.size())) Fail("GoalConditional: goal has the wrong size");
  if (!(near_radius > 0)) return Condition(model.Mixture(), s_dims, goal, weights);
  GaussianMixture near;
  for (const ComponentState& c : model.components()) {
    if ((c.gaussian.mean(s_dims) - goal).norm() < near_radius) {
      near.weights.push_back(c.support);
      near.components.push_back(c.gaussian);
    }
  }
  if (near.components.empty()) return std::nullopt;
  double total = 0;
  for (double w : near.weights) total += w;
  for (double& w : near.weights) w /= total;
  return Condition(near, s_dims, goal, weights);
}

bool EntropyScorer::Near(const Vector& mean_s, std::size_t goal) const {
  const double r = search_.near_radius();
  return !(r > 0) || (mean_s - goals_[goal]).norm() < r;
}

EntropyScorer::EntropyScorer(const IncrementalGmm& model, Indices x_dims, std::vector<Vector> goals,
                             WeightOptions weights, SoundPrediction prediction, GoalSearch search,
                             const Box* workspace)
    : x_dims_(std::move(x_dims)),
      goals_(std::move(goals)),
      search_(search),
      weights_(weights),
      prediction_(prediction),
      options_(model.options()),
      novelty_threshold_(model.novelty_threshold()),
      num_samples_(model.num_samples()) {
  if (model.empty()) Fail("EntropyScorer: the model has no components yet");
  dim_ = model.dim();
  s_dims_ = Complement(dim_, x_dims_);
  if (x_dims_.empty() || s_dims_.empty()) Fail("EntropyScorer: both X and S need dimensions");
  if (!std::is_sorted(x_dims_.begin(), x_dims_.end())) Fail("EntropyScorer: x_dims must ascend");
  dim_x_ = static_cast<int>(x_dims_.size());
  dim_s_ = static_cast<int>(s_dims_.size());
  if (goals_.empty()) Fail("EntropyScorer: no goals");
  for (std::size_t j = 0; j < goals_.size(); ++j) {
    if (goals_[j].size() != dim_s_ || !goals_[j].allFinite()) {
      std::ostringstream msg;
      msg << "EntropyScorer: goal " << j << " needs " << dim_s_ << " finite entries, has "
          << goals_[j].size();
      Fail(msg.str());
    }
  }
  if (search_.radius > 0) {
    if (!std::isfinite(search_.radius) || !(search_.share > 0 && search_.share <= 1) ||
        !(search_.concentration >= 0) || !std::isfinite(search_.concentration)) {
      Fail("EntropyScorer: a goal search needs a finite radius, a share in (0, 1] and a concentration >= 0");
    }
    if (workspace == nullptr) Fail("EntropyScorer: a goal search needs the workspace box");
    workspace->Validate(dim_x_);
    log_volume_ = (workspace->upper - workspace->lower).array().log().sum();
    workspace_ = *workspace;
    for (const Vector& m : search_.landing) {
      if (m.size() != dim_x_ || !m.allFinite()) Fail("EntropyScorer: a landing miss has the wrong size or is not finite");
    }
  }
  x_novelty_threshold_ = ChiSquareQuantile(options_.novelty_quantile, dim_x_);
  discovered_ = DiscoveredGoals(model, x_dims_, goals_, search_.radius);
  undiscovered_ = static_cast<int>(std::count(discovered_.begin(), discovered_.end(), 0));
  discovered_after_ = discovered_;
  Indices perm = x_dims_;
  perm.insert(perm.end(), s_dims_.begin(), s_dims_.end());
  const auto nx = static_cast<Eigen::Index>(dim_x_), ns = static_cast<Eigen::Index>(dim_s_);
  const auto ng = static_cast<Eigen::Index>(goals_.size());

  for (const ComponentState& cs : model.components()) {
    const Gaussian& g = cs.gaussian;
    Cache c;
    c.mean = g.mean(perm);
    c.precision = g.precision(perm, perm);
    c.log_det = g.log_det_covariance;
    c.support = cs.support;
    c.log_support = std::log(cs.support);
    c.created_at = cs.created_at;
    const Matrix sxx = g.covariance(x_dims_, x_dims_);
    Eigen::LLT<Matrix> llt_sxx(sxx);
    if (llt_sxx.info() != Eigen::Success) Fail("EntropyScorer: Σ_XX not positive definite");
    c.sxx_inv = llt_sxx.solve(Matrix::Identity(nx, nx));
    c.log_det_sxx = 2.0 * llt_sxx.matrixLLT().diagonal().array().log().sum();
    c.b = g.covariance(s_dims_, x_dims_) * c.sxx_inv;
    const double trace_cond =
        g.covariance(s_dims_, s_dims_).trace() - (c.b * g.covariance(x_dims_, s_dims_)).trace();
    c.inv_trace_cond = trace_cond > 0 ? 1.0 / trace_cond : 0.0;
    const Matrix lxx = c.precision.topLeftCorner(nx, nx);
    Eigen::LLT<Matrix> llt_lxx(lxx);
    if (llt_lxx.info() != Eigen::Success) Fail("EntropyScorer: Λ_XX not positive definite");
    const Matrix lxs = c.precision.topRightCorner(nx, ns);
    c.ps = c.precision.bottomRightCorner(ns, ns) - lxs.transpose() * llt_lxx.solve(lxs);
    c.ps = 0.5 * (c.ps + c.ps.transpose());
    const double log_det_lxx = 2.0 * llt_lxx.matrixLLT().diagonal().array().log().sum();
    c.log_det_ss = c.log_det + log_det_lxx;
    c.h = 0.5 * (dim_x_ * kLog2PiE - log_det_lxx);
    c.r.resize(ns, ng);
    c.q.resize(ng);
    c.a.resize(ng);
    c.near.resize(static_cast<std::size_t>(ng));
    for (Eigen::Index j = 0; j < ng; ++j) {
      const Vector e = goals_[static_cast<std::size_t>(j)] - c.mean.tail(ns);
      c.r.col(j).noalias() = c.ps * e;
      c.q[j] = std::max(0.0, e.dot(c.r.col(j)));
      c.a[j] = c.log_support - 0.5 * (dim_s_ * kLog2Pi + c.log_det_ss + c.q[j]);
      c.near[static_cast<std::size_t>(j)] = Near(c.mean.tail(ns), static_cast<std::size_t>(j));
    }
    caches_.push_back(std::move(c));
  }

  Vector var = options_.initial_scale.array().square();
  init_var_ = var(perm);
  new_log_det_ = init_var_.array().log().sum();
  new_log_det_s_ = init_var_.tail(ns).array().log().sum();
  new_h_ = 0.5 * (dim_x_ * kLog2PiE + (new_log_det_ - new_log_det_s_));

  const std::size_t n = caches_.size();
  d2x_.resize(n);
  upper_.resize(n);
  log_resp_.resize(n);
  exact_d2_.resize(n);
  log_p_.resize(n);
  gamma_.resize(n);
  exact_known_.resize(n);
  terms_a_.resize(static_cast<Eigen::Index>(n + 1), ng);
  terms_near_.resize(static_cast<Eigen::Index>(n + 1), ng);
  terms_h_.resize(n + 1);
  terms_support_.resize(n + 1);
  terms_source_.resize(n + 1);
  weights_scratch_.resize(n + 1);
  log_w_scratch_.resize(n + 1);
  z_.resize(dim_);
  e_.resize(dim_);
  tmp_.resize(dim_);
  es_.resize(ns);
  v_.resize(ns);
  mean_s_.resize(ns);

  for (std::size_t k = 0; k < n; ++k) RestoreTerms(k, k);
  entropy_ = EntropyFromTerms(static_cast<int>(n), discovered_);
}

double EntropyScorer::EntropyFromTerms(int count, const std::vector<char>& discovered) {
  const std::size_t m = static_cast<std::size_t>(count);
  std::span<double> log_w(log_w_scratch_.data(), m), w(weights_scratch_.data(), m);
  double total = 0;
  for (Eigen::Index j = 0; j < terms_a_.cols(); ++j) {
    if (!discovered[static_cast<std::size_t>(j)]) {
      total += log_volume_;  // the flat prior over the workspace
      continue;
    }
    bool any = false;
    for (std::size_t k = 0; k < m; ++k) {
      const auto r = static_cast<Eigen::Index>(k);
      any = any || terms_near_(r, j);
      log_w[k] = terms_near_(r, j) ? terms_a_(r, j) : kNegInf;
    }
    if (!any) {  // GoalSearch::near_only: no component sounds like this goal any more
      total += log_volume_;
      continue;
    }
    NormalizeLogWeights(log_w, weights_, w);
    double h = 0;
    for (std::size_t k = 0; k < m; ++k) {
      if (w[k] > 0) h += w[k] * (-std::log(w[k]) + terms_h_[k]);
    }
    total += h;
  }
  return std::log(static_cast<double>(terms_a_.cols())) + total / static_cast<double>(terms_a_.cols());
}

void EntropyScorer::ScreenX(const Vector& x) {
  // d²_X (the X-marginal Mahalanobis distance) bounds the joint one from below, so
  // log sp − ½(log|Σ| + d²_X) bounds each component's unnormalised log posterior from above.
  for (std::size_t k = 0; k < caches_.size(); ++k) {
    const Cache& c = caches_[k];
    const Vector ex = x - c.mean.head(dim_x_);
    const double d2 = std::max(0.0, ex.dot(c.sxx_inv * ex));
    d2x_[k] = d2;
    upper_[k] = c.log_support - 0.5 * (c.log_det + d2);
    log_resp_[k] = c.log_support - 0.5 * (c.log_det_sxx + d2);
  }
}

int EntropyScorer::BestForSound() const {
  // The most responsible component maximises log wₖ(x) = log sp − ½ (log|Σ_XX| + d²_X) + const;
  // the one of highest conditional peak wₖ(x)|Σ_S|X,ₖ|^{−½} maximises
  // log sp − ½ (d²_X + log|Σ|) = upper_[k] (the log|Σ_XX| terms cancel).
  const std::vector<double>& key = prediction_ == SoundPrediction::kHighestPeak ? upper_ : log_resp_;
  return static_cast<int>(std::max_element(key.begin(), key.end()) - key.begin());
}

Vector EntropyScorer::PredictSound(const Vector& x) {
  if (x.size() != dim_x_ || !x.allFinite()) Fail("EntropyScorer: position has the wrong size or is not finite");
  ScreenX(x);
  const Cache& c = caches_[static_cast<std::size_t>(BestForSound())];
  return c.mean.tail(dim_s_) + c.b * (x - c.mean.head(dim_x_));
}

double EntropyScorer::ProbabilityNear(const Vector& x, const Vector& g, double epsilon) {
  if (x.size() != dim_x_ || !x.allFinite()) Fail("EntropyScorer: position has the wrong size or is not finite");
  if (g.size() != dim_s_ || !g.allFinite() || !(epsilon >= 0)) Fail("EntropyScorer: bad sound or epsilon");
  ScreenX(x);
  const double top = *std::max_element(log_resp_.begin(), log_resp_.end());
  // Components below e^-30 of the most responsible one change the sum by less than 1e-13.
  constexpr double kNegligible = -30;
  double total = 0, near = 0;
  for (std::size_t k = 0; k < caches_.size(); ++k) {
    const double lw = log_resp_[k] - top;
    if (lw < kNegligible) continue;
    const double w = std::exp(lw);
    total += w;
    const Cache& c = caches_[k];
    es_.noalias() = c.mean.tail(dim_s_) - g;
    es_.noalias() += c.b * (x - c.mean.head(dim_x_));
    if (es_.norm() < epsilon) near += w;
  }
  return near / total;
}

bool EntropyScorer::WhereHeard(const Vector& x, const Vector& g, double epsilon) {
  if (x.size() != dim_x_ || !x.allFinite()) Fail("EntropyScorer: position has the wrong size or is not finite");
  if (g.size() != dim_s_ || !g.allFinite() || !(epsilon >= 0)) Fail("EntropyScorer: bad sound or epsilon");
  ScreenX(x);
  for (std::size_t k = 0; k < caches_.size(); ++k) {
    if (d2x_[k] <= x_novelty_threshold_ && (caches_[k].mean.tail(dim_s_) - g).norm() < epsilon) return true;
  }
  return false;
}

double EntropyScorer::Score(const Vector& x) {
  const Vector s = PredictSound(x);
  double after = EntropyAfter(x, s);
  if (undiscovered_ == 0) return entropy_ - after;
  // How likely x is to sound like nothing heard yet (EntropyAfter screened x: d2x_, log_resp_).
  double p_new = 1;
  if (search_.concentration > 0) {
    if (search_.landing.empty()) {
      p_new = NewAt(x);
    } else {
      double sum = 0;
      for (const Vector& m : search_.landing) sum += NewAt(workspace_.Clamp(x + m));
      p_new = sum / static_cast<double>(search_.landing.size());
    }
  } else {
    for (double d2 : d2x_) {
      if (d2 <= x_novelty_threshold_) return entropy_ - after;
    }
  }
  const double w = search_.share * p_new;
  if (w < 1e-6) return entropy_ - after;
  double found = 0;
  for (std::size_t j = 0; j < goals_.size(); ++j) {
    if (!discovered_[j]) found += EntropyAfter(x, goals_[j]);
  }
  after = (1 - w) * after + w * found / undiscovered_;
  return entropy_ - after;
}

double EntropyScorer::NewAt(const Vector& x) const {
  // Rule of succession at x: n(x) plucks were heard around x, and the next one there sounds
  // like nothing heard yet with α / (α + n(x)).
  double n = 0;
  for (const Cache& c : caches_) {
    n += c.support * std::exp(-0.5 * ((x - c.mean.head(dim_x_)).array().square() / init_var_.head(dim_x_).array()).sum());
  }
  return search_.concentration / (search_.concentration + n);
}

double EntropyScorer::EntropyAfter(const Vector& x, const Vector& s) {
  if (x.size() != dim_x_ || s.size() != dim_s_ || !x.allFinite() || !s.allFinite()) {
    Fail("EntropyScorer: sample has the wrong size or is not finite");
  }
  const std::size_t n = caches_.size();
  const auto nx = static_cast<Eigen::Index>(dim_x_), ns = static_cast<Eigen::Index>(dim_s_);
  z_.head(nx) = x;
  z_.tail(ns) = s;
  ScreenX(x);

  // Exact joint distances where the bound cannot rule a component out, for the posteriors and
  // for the novelty test (novel iff every d² exceeds the χ² quantile).
  const double log_min_post = options_.min_posterior > 0 ? std::log(options_.min_posterior) : kNegInf;
  auto exact = [&](std::size_t k) {
    const Cache& c = caches_[k];
    e_ = z_ - c.mean;
    tmp_.noalias() = c.precision * e_;
    exact_d2_[k] = std::max(0.0, e_.dot(tmp_));
    exact_known_[k] = 1;
    log_p_[k] = c.log_support - 0.5 * (c.log_det + exact_d2_[k]);
    ++last_exact_;
  };
  last_exact_ = 0;
  std::fill(exact_known_.begin(), exact_known_.end(), 0);
  const auto best = static_cast<std::size_t>(
      std::max_element(upper_.begin(), upper_.end()) - upper_.begin());
  exact(best);
  double ref = log_p_[best];
  bool novel = exact_d2_[best] > novelty_threshold_;
  // The joint distance splits as d² = d²_X + (s − mₖ(x))ᵀ Λ_SS (s − mₖ(x)) with mₖ(x) = E[S|x],
  // and λ_min(Λ_SS) ≥ 1/tr(Σ_S|X): a cheap second lower bound before the O(D²) exact one.
  auto lower_bound = [&](std::size_t k) {
    const Cache& c = caches_[k];
    es_.noalias() = s - c.mean.tail(ns);
    es_.noalias() -= c.b * (x - c.mean.head(nx));
    return d2x_[k] + es_.squaredNorm() * c.inv_trace_cond;
  };
  for (std::size_t k = 0; k < n; ++k) {
    if (exact_known_[k]) continue;
    auto matters = [&](double d2_lower) {
      const double upper = caches_[k].log_support - 0.5 * (caches_[k].log_det + d2_lower);
      return upper - ref >= log_min_post - 1e-9 || (novel && d2_lower <= novelty_threshold_);
    };
    if (!matters(d2x_[k]) || !matters(lower_bound(k))) continue;
    exact(k);
    ref = std::max(ref, log_p_[k]);
    novel = novel && exact_d2_[k] > novelty_threshold_;
  }

  // Assemble the per-component terms after the simulated update.
  const std::int64_t n_after = num_samples_ + 1;
  std::size_t m = 0;
  auto put = [&](std::size_t source, double support, double h) {
    terms_source_[m] = static_cast<int>(source);
    terms_support_[m] = support;
    terms_h_[m] = h;
    ++m;
  };
  last_touched_ = 0;
  std::copy(discovered_.begin(), discovered_.end(), discovered_after_.begin());
  auto discover = [&](const Vector& mean_s) {
    for (std::size_t j = 0; j < goals_.size(); ++j) {
      if (!discovered_after_[j] && (mean_s - goals_[j]).norm() < search_.radius) discovered_after_[j] = 1;
    }
  };
  if (novel) {
    if (undiscovered_ > 0) discover(s);
    for (std::size_t k = 0; k < n; ++k) {
      put(k, caches_[k].support, caches_[k].h);
      RestoreTerms(m - 1, k);
    }
    put(n, 1.0, new_h_);
    const Vector var_s = init_var_.tail(ns);
    for (Eigen::Index j = 0; j < terms_a_.cols(); ++j) {
      const Vector e = goals_[static_cast<std::size_t>(j)] - s;
      const double d2 = (e.array().square() / var_s.array()).sum();
      terms_a_(static_cast<Eigen::Index>(m - 1), j) = -0.5 * (dim_s_ * kLog2Pi + new_log_det_s_ + d2);
      terms_near_(static_cast<Eigen::Index>(m - 1), j) = Near(s, static_cast<std::size_t>(j));
    }
    last_touched_ = 1;
  } else {
    double lse = 0;
    for (std::size_t k = 0; k < n; ++k) {
      if (exact_known_[k]) lse += std::exp(log_p_[k] - ref);
    }
    lse = ref + std::log(lse);
    for (std::size_t k = 0; k < n; ++k) {
      const Cache& c = caches_[k];
      const double gamma = exact_known_[k] ? std::exp(log_p_[k] - lse) : 0.0;
      if (!(gamma >= options_.min_posterior) || gamma == 0) {
        put(k, c.support, c.h);
        RestoreTerms(m - 1, k);
        continue;
      }
      ++last_touched_;
      const double support = c.support + gamma;
      const double omega = gamma / support;
      const double log1m = std::log1p(-omega);
      e_ = z_ - c.mean;
      es_ = e_.tail(ns);
      const bool track_mean = undiscovered_ > 0 || search_.near_radius() > 0;
      if (track_mean) mean_s_.noalias() = c.mean.tail(ns) + omega * es_;  // the updated mean
      if (undiscovered_ > 0) discover(mean_s_);
      v_.noalias() = c.ps * es_;
      const double qss = std::max(0.0, es_.dot(v_));
      const double log_det = c.log_det + dim_ * log1m + std::log1p(omega * exact_d2_[k]);
      const double log_det_ss = c.log_det_ss + dim_s_ * log1m + std::log1p(omega * qss);
      put(k, support, 0.5 * (dim_x_ * kLog2PiE + (log_det - log_det_ss)));
      const double cs = omega / (1 + omega * qss);
      const double log_support = std::log(support);
      for (Eigen::Index j = 0; j < terms_a_.cols(); ++j) {
        const double t1 = c.r.col(j).dot(es_);
        const double quad = c.q[j] - 2 * omega * t1 + omega * omega * qss;
        const double t = t1 - omega * qss;
        const double d2 = std::max(0.0, (quad - cs * t * t) / (1 - omega));
        terms_a_(static_cast<Eigen::Index>(m - 1), j) =
            log_support - 0.5 * (dim_s_ * kLog2Pi + log_det_ss + d2);
        terms_near_(static_cast<Eigen::Index>(m - 1), j) = !track_mean || Near(mean_s_, static_cast<std::size_t>(j));
      }
    }
  }

  // Pruning as IncrementalGmm::Prune would do after this sample (the strongest always stays).
  if (options_.prune_min_age > 0) {
    std::size_t strongest = 0;
    for (std::size_t i = 1; i < m; ++i) {
      if (terms_support_[i] > terms_support_[strongest]) strongest = i;
    }
    std::size_t kept = 0;
    for (std::size_t i = 0; i < m; ++i) {
      const std::size_t src = static_cast<std::size_t>(terms_source_[i]);
      const std::int64_t created = src < n ? caches_[src].created_at : n_after;
      const bool spurious = n_after - created > options_.prune_min_age &&
                            terms_support_[i] < options_.prune_min_support;
      if (i == strongest || !spurious) {
        if (kept != i) {
          terms_a_.row(static_cast<Eigen::Index>(kept)) = terms_a_.row(static_cast<Eigen::Index>(i));
          terms_near_.row(static_cast<Eigen::Index>(kept)) = terms_near_.row(static_cast<Eigen::Index>(i));
          terms_h_[kept] = terms_h_[i];
          terms_support_[kept] = terms_support_[i];
          terms_source_[kept] = terms_source_[i];
        }
        ++kept;
      }
    }
    m = kept;
  }
  const double h = EntropyFromTerms(static_cast<int>(m), discovered_after_);
  // Restore the cached terms of the current model for the next call.
  for (std::size_t k = 0; k < n; ++k) RestoreTerms(k, k);
  return h;
}

void EntropyScorer::RestoreTerms(std::size_t row, std::size_t k) {
  const auto r = static_cast<Eigen::Index>(row);
  terms_a_.row(r) = caches_[k].a.transpose();
  for (std::size_t j = 0; j < goals_.size(); ++j) terms_near_(r, static_cast<Eigen::Index>(j)) = caches_[k].near[j];
  terms_h_[row] = caches_[k].h;
}

}  // namespace notereach::engine
