#pragma once

#include <Eigen/Core>
#include <random>
#include <span>
#include <vector>

namespace notereach::engine {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
/// Dimension indices into a vector (0-based, distinct, in range).
using Indices = std::vector<int>;

/// One multivariate normal 𝒩(μ, Σ) with its precision Λ = Σ⁻¹ and log|Σ| kept alongside, so
/// queries never invert a D×D matrix.
struct Gaussian {
  Vector mean;
  Matrix covariance;
  Matrix precision;
  double log_det_covariance = 0;

  int dim() const { return static_cast<int>(mean.size()); }

  /// Builds the precision and log-determinant by a Cholesky factorisation of `covariance`.
  /// Throws std::invalid_argument if sizes differ, anything is non-finite, or Σ is not
  /// symmetric positive definite.
  static Gaussian FromCovariance(Vector mean, Matrix covariance);

  /// (x−μ)ᵀ Λ (x−μ).
  double Mahalanobis2(const Vector& x) const;
  /// log 𝒩(x | μ, Σ) = −½ (D log 2π + log|Σ| + (x−μ)ᵀΛ(x−μ)).
  double LogDensity(const Vector& x) const;
};

/// A Gaussian mixture Σₖ πₖ 𝒩(μₖ, Σₖ): the plain form that is copied, serialised and queried.
struct GaussianMixture {
  std::vector<double> weights;  ///< πₖ, non-negative, summing to 1.
  std::vector<Gaussian> components;

  int dim() const { return components.empty() ? 0 : components.front().dim(); }
  int size() const { return static_cast<int>(components.size()); }
  /// Throws std::invalid_argument unless the mixture is non-empty, every component has the same
  /// dimension and consistent sizes, and the weights are finite, ≥ 0 and sum to 1 (±1e-9).
  void Validate() const;
};

/// How component log-likelihoods become mixture weights for p(X|S=s).
enum class WeightMapping {
  /// Bayes: wₖ ∝ exp(aₖ).
  kPosterior,
  /// Paper §IV-A (after [50]): log-likelihoods are mapped linearly so that the lowest and the
  /// highest span at most `range_decades` orders of magnitude ([−K, 0] in log₁₀), then mapped back
  /// and normalised. Order is kept; only the spread is compressed.
  kCompressedRange,
  /// Bayes weights floored at `range_decades` orders of magnitude below the largest: no weight is
  /// more than K decades from the best (the §IV-A bound), but, unlike the linear map, one
  /// component far below the rest does not pull the others up to the best's level. (With tight
  /// components the spread of log-likelihoods reaches thousands of nats, and the linear map made
  /// a component 50 nats below the best nearly as likely as the best.)
  kClampedRange,
};

struct WeightOptions {
  /// Default kCompressedRange: in 40-D sound spaces the raw posteriors of p(X|S=s) are one-hot
  /// long before the model deserves it (paper §IV-A).
  WeightMapping mapping = WeightMapping::kCompressedRange;
  /// K of §IV-A, in decades; default 10 (the paper's). Larger keeps more of the raw contrast.
  double range_decades = 10;
  /// If false (default) a spread narrower than K decades is left as it is (the map only ever
  /// compresses); if true it is stretched to exactly K decades, as a literal reading of §IV-A.
  bool expand_narrow_ranges = false;
};

/// Turns unnormalised log-weights aₖ (log πₖ + log-likelihood) into normalised weights.
/// `weights` must have the size of `log_weights`; entries of −∞ get weight 0.
/// Throws std::invalid_argument if every entry is −∞ or any is NaN or +∞.
void NormalizeLogWeights(std::span<const double> log_weights, const WeightOptions& options,
                         std::span<double> weights);
std::vector<double> NormalizeLogWeights(std::span<const double> log_weights,
                                        const WeightOptions& options = {});

/// log p(x) = log Σₖ πₖ 𝒩(x|μₖ,Σₖ).
double LogDensity(const GaussianMixture& gmm, const Vector& x);

/// γₖ = πₖ 𝒩(x|μₖ,Σₖ) / Σⱼ πⱼ 𝒩(x|μⱼ,Σⱼ).
std::vector<double> Responsibilities(const GaussianMixture& gmm, const Vector& x);

/// The dimensions of {0..dim−1} not in `dims`, ascending. Throws on duplicates or out of range.
Indices Complement(int dim, const Indices& dims);

/// The marginal mixture over `dims` (in the order given). Each component's precision comes from
/// a Schur complement of the cached precision (or a small factorisation of Σ_MM, whichever block
/// is smaller); no D×D inversion.
GaussianMixture Marginal(const GaussianMixture& gmm, const Indices& dims);

/// The conditional mixture p(T | G = g) over the remaining dimensions T = Complement(given)
/// (ascending), eqs. (2)–(3). Per component: Σ_T|G = (Λ_TT)⁻¹ and the marginal of G by a Schur
/// complement of Λ when |T| ≤ |G|, else the covariance form Σ_TT − Σ_TG Σ_GG⁻¹ Σ_GT; either way
/// only min(|T|,|G|)-sized systems are solved. Weights: πₖ 𝒩(g | μ_G,ₖ, Σ_GG,ₖ), normalised
/// according to `options`. Throws std::invalid_argument on bad indices, sizes or non-finite g.
GaussianMixture Condition(const GaussianMixture& gmm, const Indices& given,
                          const Vector& given_values, const WeightOptions& options = {});

/// An approximate mode of the mixture (eq. 4's arg max): the mean of the component whose peak
/// πₖ 𝒩(μₖ|μₖ,Σₖ) = πₖ (2π)^{−D/2} |Σₖ|^{−½} is highest. Exact when components do not overlap.
Vector ApproximateMode(const GaussianMixture& gmm);

/// How ŝ(x) of eq. (4) picks the predicted output of a conditional mixture p(T | G = g).
enum class SoundPrediction {
  /// The conditional mean of the component most responsible for g (the largest Bayes weight
  /// P(c | G = g)): the most probable sound class. Default: it does not depend on how tight a
  /// component's output is.
  kMostResponsible,
  /// ApproximateMode: the conditional mean of the component whose conditional density peaks
  /// highest (eq. 4 read literally). Its peak grows as |Σ_T|G|^{−½}, so a component whose outputs
  /// are tight (a sound heard often) wins far from where it was learnt: with 21 sound dimensions
  /// at the variance floor it outweighs a fresh component even ~10 σ_X away.
  kHighestPeak,
};

/// The mean of the component of largest weight (ties: the first).
Vector MostWeightedMean(const GaussianMixture& gmm);

/// ŝ(x) of eq. (4) on p(T | G = g) with Bayes (kPosterior) weights, as `rule` says.
Vector PredictOutput(const GaussianMixture& gmm, const Indices& given, const Vector& given_values,
                     SoundPrediction rule = SoundPrediction::kMostResponsible);

/// Upper bound of the differential entropy, eq. (13) (Huber et al. 2008):
/// H ≤ Σₖ ωₖ (−log ωₖ + ½ log((2πe)^D |Σₖ|)). Equals H for a single Gaussian.
double EntropyUpperBound(const GaussianMixture& gmm);

/// Draws from a mixture. Factorises every covariance once at construction.
class MixtureSampler {
 public:
  explicit MixtureSampler(const GaussianMixture& gmm);
  Vector Draw(std::mt19937_64& rng) const;
  /// `n` draws as the columns of a dim×n matrix.
  Matrix Draw(int n, std::mt19937_64& rng) const;
  int dim() const { return dim_; }

 private:
  int dim_ = 0;
  std::vector<double> cumulative_;
  std::vector<Vector> means_;
  std::vector<Matrix> factors_;  // lower Cholesky factors Lₖ, Σₖ = Lₖ Lₖᵀ
};

}  // namespace notereach::engine
