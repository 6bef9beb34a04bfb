#include "notereach/engine/gaussian_mixture.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <numbers>

#include "engine/test_util.h"
#include "notereach/engine/reference.h"

namespace notereach::engine {
namespace {

using testing::RandomMixture;
using testing::RandomSpd;
using testing::RandomVector;

double RelErr(const Matrix& a, const Matrix& b) { return (a - b).norm() / std::max(1.0, b.norm()); }

struct Split {
  int dim;
  Indices given;
};

TEST(Condition, MatchesTextbookFormulasOnRandomMixtures) {
  std::mt19937_64 rng(7);
  const std::vector<Split> splits = {
      {2, {0}}, {5, {1, 3}}, {5, {0, 1, 2, 4}}, {12, {2, 5, 7}}, {12, {0, 1, 2, 3, 4, 5, 6, 8, 9}},
      {41, {0, 1}}, {41, Complement(41, {0, 1})}, {41, {3, 17, 40}}};
  for (const Split& split : splits) {
    const GaussianMixture gmm = RandomMixture(6, split.dim, rng, 1.0);
    for (int trial = 0; trial < 3; ++trial) {
      Vector g = gmm.components[static_cast<std::size_t>(trial)].mean(split.given) +
                 RandomVector(static_cast<int>(split.given.size()), rng, 0.3);
      for (WeightMapping mapping : {WeightMapping::kPosterior, WeightMapping::kCompressedRange}) {
        const WeightOptions opts{.mapping = mapping};
        const GaussianMixture fast = Condition(gmm, split.given, g, opts);
        const GaussianMixture slow = reference::Condition(gmm, split.given, g, opts);
        ASSERT_EQ(fast.size(), slow.size());
        double wsum = 0;
        for (int k = 0; k < fast.size(); ++k) {
          const auto ku = static_cast<std::size_t>(k);
          const Gaussian& a = fast.components[ku];
          const Gaussian& b = slow.components[ku];
          EXPECT_NEAR(fast.weights[ku], slow.weights[ku], 1e-9) << "dim " << split.dim;
          EXPECT_LT(RelErr(a.mean, b.mean), 1e-9);
          EXPECT_LT(RelErr(a.covariance, b.covariance), 1e-9);
          EXPECT_LT(RelErr(a.precision * a.covariance, Matrix::Identity(a.dim(), a.dim())), 1e-9);
          EXPECT_NEAR(a.log_det_covariance, b.log_det_covariance, 1e-8 * std::max(1.0, std::fabs(b.log_det_covariance)));
          wsum += fast.weights[ku];
        }
        EXPECT_NEAR(wsum, 1.0, 1e-12);
      }
    }
  }
}

TEST(Marginal, BlocksAndSchurPrecision) {
  std::mt19937_64 rng(11);
  for (int d : {3, 8, 41}) {
    const GaussianMixture gmm = RandomMixture(4, d, rng);
    for (const Indices& dims : {Indices{0}, Indices{0, 2}, Complement(d, {1})}) {
      const GaussianMixture m = Marginal(gmm, dims);
      for (int k = 0; k < m.size(); ++k) {
        const auto ku = static_cast<std::size_t>(k);
        const Gaussian& c = m.components[ku];
        EXPECT_LT(RelErr(c.mean, gmm.components[ku].mean(dims)), 1e-15);
        EXPECT_LT(RelErr(c.precision * c.covariance, Matrix::Identity(c.dim(), c.dim())), 1e-9);
        const double lu = c.covariance.partialPivLu().matrixLU().diagonal().array().abs().log().sum();
        EXPECT_NEAR(c.log_det_covariance, lu, 1e-9 * std::max(1.0, std::fabs(lu)));
      }
    }
  }
}

TEST(Entropy, EqualsExactEntropyForOneGaussian) {
  std::mt19937_64 rng(3);
  for (int d : {1, 2, 7, 41}) {
    GaussianMixture g;
    g.weights = {1.0};
    g.components = {Gaussian::FromCovariance(RandomVector(d, rng), RandomSpd(d, rng))};
    const double exact = 0.5 * (d * std::log(2 * std::numbers::pi * std::numbers::e) +
                                g.components[0].log_det_covariance);
    EXPECT_NEAR(EntropyUpperBound(g), exact, 1e-12 * std::max(1.0, std::fabs(exact)));
  }
}

TEST(Entropy, BoundsMonteCarloEntropyOfMixtures) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 4; ++trial) {
    const int d = 2 + trial;
    const GaussianMixture gmm = RandomMixture(5, d, rng, trial % 2 ? 0.5 : 3.0);  // overlapping or not
    const MixtureSampler sampler(gmm);
    const int n = 20000;
    double sum = 0, sum2 = 0;
    for (int i = 0; i < n; ++i) {
      const double lp = -LogDensity(gmm, sampler.Draw(rng));
      sum += lp;
      sum2 += lp * lp;
    }
    const double mc = sum / n;
    const double se = std::sqrt((sum2 / n - mc * mc) / n);
    EXPECT_GE(EntropyUpperBound(gmm), mc - 4 * se) << "trial " << trial;
  }
}

TEST(Sampler, ReproducesMeanAndCovariance) {
  std::mt19937_64 rng(9);
  const int d = 3;
  GaussianMixture g;
  g.weights = {1.0};
  const Matrix cov = RandomSpd(d, rng);
  g.components = {Gaussian::FromCovariance(Vector::Constant(d, 2.0), cov)};
  const int n = 200000;
  const Matrix x = MixtureSampler(g).Draw(n, rng);
  const Vector mean = x.rowwise().mean();
  const Matrix centered = x.colwise() - mean;
  const Matrix emp = centered * centered.transpose() / (n - 1);
  for (int i = 0; i < d; ++i) {
    EXPECT_NEAR(mean[i], 2.0, 5 * std::sqrt(cov(i, i) / n));
    for (int j = 0; j < d; ++j) {
      const double se = std::sqrt((cov(i, i) * cov(j, j) + cov(i, j) * cov(i, j)) / n);
      EXPECT_NEAR(emp(i, j), cov(i, j), 5 * se);
    }
  }
}

TEST(Sampler, MixtureWeightsAreRespected) {
  std::mt19937_64 rng(10);
  GaussianMixture g;
  g.weights = {0.2, 0.8};
  g.components = {Gaussian::FromCovariance(Vector::Constant(1, -10), Matrix::Identity(1, 1)),
                  Gaussian::FromCovariance(Vector::Constant(1, 10), Matrix::Identity(1, 1))};
  const Matrix x = MixtureSampler(g).Draw(50000, rng);
  const double share = (x.array() > 0).cast<double>().mean();
  EXPECT_NEAR(share, 0.8, 5 * std::sqrt(0.16 / 50000));
}

TEST(NormalizeLogWeights, PosteriorIsSoftmax) {
  const std::vector<double> a = {-3.0, 0.0, 1.5, -700.0};
  const std::vector<double> w = NormalizeLogWeights(a, {.mapping = WeightMapping::kPosterior});
  double z = 0;
  for (double v : a) z += std::exp(v);
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_NEAR(w[k], std::exp(a[k]) / z, 1e-15);
}

TEST(NormalizeLogWeights, CompressesToKDecadesKeepingOrder) {
  const std::vector<double> a = {-5000.0, -20.0, -900.0, 0.0, -3000.0};
  for (double k : {1.0, 10.0, 50.0}) {
    const auto w = NormalizeLogWeights(a, {.mapping = WeightMapping::kCompressedRange, .range_decades = k});
    const double hi = *std::max_element(w.begin(), w.end());
    const double lo = *std::min_element(w.begin(), w.end());
    EXPECT_NEAR(std::log10(hi / lo), k, 1e-9);
    for (std::size_t i = 0; i < a.size(); ++i)
      for (std::size_t j = 0; j < a.size(); ++j)
        if (a[i] < a[j]) {
          EXPECT_LT(w[i], w[j]);
        }
    // Linear in the log domain: the mapped log-weights are an affine function of a.
    const double slope = (std::log(w[1]) - std::log(w[3])) / (a[1] - a[3]);
    EXPECT_NEAR((std::log(w[2]) - std::log(w[3])) / (a[2] - a[3]), slope, 1e-9);
  }
}

TEST(NormalizeLogWeights, NarrowSpreadUnchangedUnlessExpanding) {
  const std::vector<double> a = {0.0, -1.0};
  const auto w = NormalizeLogWeights(a, {});
  EXPECT_NEAR(w[1] / w[0], std::exp(-1.0), 1e-15);
  const auto s = NormalizeLogWeights(a, {.expand_narrow_ranges = true});
  EXPECT_NEAR(std::log10(s[0] / s[1]), 10.0, 1e-9);
}

TEST(NormalizeLogWeights, RejectsDegenerateInput) {
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(NormalizeLogWeights(std::vector<double>{-inf, -inf}), std::invalid_argument);
  EXPECT_THROW(NormalizeLogWeights(std::vector<double>{0.0, std::nan("")}), std::invalid_argument);
  EXPECT_THROW(NormalizeLogWeights(std::vector<double>{inf}), std::invalid_argument);
}

// Issue 12's cause: §IV-A's linear map squeezes the whole spread of log-likelihoods into K
// decades. Once one component is far below the rest (tight components put thousands of nats
// between the best and the worst match of a goal), a component 50 nats below the best gets
// nearly the best's weight, and p(X|S=g) spreads over keys that do not sound like g. The clamped
// map keeps Bayes' contrast inside K decades and floors the rest at 10^−K.
TEST(NormalizeLogWeights, ClampedRangeKeepsTheContrastThatOneFarComponentErases) {
  const std::vector<double> a = {0.0, -50.0, -5000.0};
  const std::vector<double> linear = NormalizeLogWeights(a, {.mapping = WeightMapping::kCompressedRange});
  const double k = 10 * std::numbers::ln10;
  EXPECT_NEAR(linear[1] / linear[0], std::exp(-50.0 * k / 5000.0), 1e-12);  // 0.79: nearly the best's
  const std::vector<double> clamped = NormalizeLogWeights(a, {.mapping = WeightMapping::kClampedRange});
  EXPECT_NEAR(clamped[1] / clamped[0], 1e-10, 1e-22);  // 50 nats > 10 decades: at the floor
  EXPECT_NEAR(clamped[2] / clamped[0], 1e-10, 1e-22);
  // Inside the range the clamped map is Bayes.
  const std::vector<double> b = {0.0, -5.0, -5000.0};
  const std::vector<double> near = NormalizeLogWeights(b, {.mapping = WeightMapping::kClampedRange});
  EXPECT_NEAR(near[1] / near[0], std::exp(-5.0), 1e-12);
  double sum = 0;
  for (double w : near) sum += w;
  EXPECT_NEAR(sum, 1.0, 1e-12);
  // −∞ still gets weight 0.
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(NormalizeLogWeights(std::vector<double>{0.0, -inf}, {.mapping = WeightMapping::kClampedRange})[1], 0.0);
}

TEST(ApproximateMode, FindsTheHighestPeak) {
  GaussianMixture g;
  g.weights = {0.7, 0.3};
  g.components = {Gaussian::FromCovariance(Vector::Constant(1, 0.0), Matrix::Constant(1, 1, 4.0)),
                  Gaussian::FromCovariance(Vector::Constant(1, 10.0), Matrix::Constant(1, 1, 0.01))};
  // Peak heights: 0.7/2 vs 0.3/0.1 → the narrow one wins, as a grid search of the density says.
  double best_x = 0, best = -1e300;
  for (double x = -5; x < 15; x += 1e-3) {
    const double v = LogDensity(g, Vector::Constant(1, x));
    if (v > best) {
      best = v;
      best_x = x;
    }
  }
  EXPECT_NEAR(ApproximateMode(g)[0], best_x, 2e-3);
}

// ŝ(x) of eq. (4): a component whose outputs are tight peaks so high that, read literally as the
// arg max of p(S|x), it wins where another component is far more probable; the most responsible
// component's mean is the sound the robot should expect there.
TEST(PredictOutput, MostResponsibleIgnoresHowTightAFarComponentIs) {
  GaussianMixture g;
  g.weights = {0.5, 0.5};
  // [x, s]: component 0 at x = 0 with a broad s around 1; component 1 at x = 3 (3 σ away) with
  // s tight around 5.
  Matrix broad = Matrix::Zero(2, 2), tight = Matrix::Zero(2, 2);
  broad.diagonal() << 1.0, 0.25;
  tight.diagonal() << 1.0, 1e-8;
  g.components = {Gaussian::FromCovariance((Vector(2) << 0.0, 1.0).finished(), broad),
                  Gaussian::FromCovariance((Vector(2) << 3.0, 5.0).finished(), tight)};
  const Vector x = Vector::Constant(1, 0.0);
  // P(c=1 | x=0) = e^{-4.5} / (1 + e^{-4.5}) ≈ 0.011, but its peak is 5000× higher.
  EXPECT_NEAR(PredictOutput(g, {0}, x, SoundPrediction::kMostResponsible)[0], 1.0, 1e-12);
  EXPECT_NEAR(PredictOutput(g, {0}, x, SoundPrediction::kHighestPeak)[0], 5.0, 1e-12);
  // Far on component 1's side both rules agree.
  EXPECT_NEAR(PredictOutput(g, {0}, Vector::Constant(1, 3.0))[0], 5.0, 1e-12);
  const GaussianMixture c = Condition(g, {0}, x, WeightOptions{.mapping = WeightMapping::kPosterior});
  EXPECT_NEAR(c.weights[1], std::exp(-4.5) / (1 + std::exp(-4.5)), 1e-12);
  EXPECT_EQ(MostWeightedMean(c), c.components[0].mean);
}

TEST(Condition, RejectsBadArguments) {
  std::mt19937_64 rng(1);
  const GaussianMixture gmm = RandomMixture(2, 4, rng);
  EXPECT_THROW(Condition(gmm, {0, 0}, Vector::Zero(2)), std::invalid_argument);
  EXPECT_THROW(Condition(gmm, {0, 7}, Vector::Zero(2)), std::invalid_argument);
  EXPECT_THROW(Condition(gmm, {0}, Vector::Zero(2)), std::invalid_argument);
  EXPECT_THROW(Condition(gmm, {0, 1, 2, 3}, Vector::Zero(4)), std::invalid_argument);
  Vector bad = Vector::Zero(1);
  bad[0] = std::nan("");
  EXPECT_THROW(Condition(gmm, {0}, bad), std::invalid_argument);
  EXPECT_THROW(Gaussian::FromCovariance(Vector::Zero(2), -Matrix::Identity(2, 2)), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::engine
