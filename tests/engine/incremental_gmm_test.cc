#include "notereach/engine/incremental_gmm.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <iostream>
#include <random>

#include "engine/test_util.h"

namespace notereach::engine {
namespace {

using testing::RandomSpd;
using testing::RandomVector;

IncrementalGmmOptions Options(int d, double scale) {
  IncrementalGmmOptions o;
  o.initial_scale = Vector::Constant(d, scale);
  return o;
}

double PrecisionError(const Gaussian& g) {
  const auto d = g.dim();
  return (g.precision * g.covariance - Matrix::Identity(d, d)).norm() / std::sqrt(double(d));
}

double LogDetError(const Gaussian& g) {
  Eigen::LLT<Matrix> llt(g.covariance);
  const double fresh = 2 * llt.matrixLLT().diagonal().array().log().sum();
  return std::fabs(g.log_det_covariance - fresh) / std::max(1.0, std::fabs(fresh));
}

// Streams 10 000 samples of one 41-D Gaussian into a single broad component: 10 000 rank-one
// updates of its precision and log-determinant.
void RunDriftCheck(int refactor_every, double* precision_error, double* log_det_error) {
  std::mt19937_64 rng(41);
  const int d = 41;
  IncrementalGmmOptions o = Options(d, 30.0);
  o.refactor_every = refactor_every;
  o.novelty_quantile = 0.999999;
  IncrementalGmm model(o);
  const Matrix cov = RandomSpd(d, rng);
  const Eigen::LLT<Matrix> llt(cov);
  for (int i = 0; i < 10000; ++i) model.Update(llt.matrixL() * RandomVector(d, rng));
  ASSERT_EQ(model.num_components(), 1);
  *precision_error = PrecisionError(model.components()[0].gaussian);
  *log_det_error = LogDetError(model.components()[0].gaussian);
}

TEST(IncrementalGmm, RankOneUpdatesStayExactOver10000Updates) {
  double pe = 0, le = 0;
  RunDriftCheck(64, &pe, &le);
  EXPECT_LT(pe, 1e-8);
  EXPECT_LT(le, 1e-8);
  RecordProperty("precision_error_refactor64", std::to_string(pe));
}

TEST(IncrementalGmm, RankOneUpdatesDriftLittleEvenWithoutRefactorisation) {
  double pe = 0, le = 0;
  RunDriftCheck(0, &pe, &le);
  EXPECT_LT(pe, 1e-8);
  EXPECT_LT(le, 1e-8);
}

TEST(IncrementalGmm, SingleComponentEqualsClosedFormMoments) {
  // With every posterior 1: μₙ = mean of the samples and n Σₙ = Σ₀ + Σᵢ (xᵢ−μₙ)(xᵢ−μₙ)ᵀ.
  std::mt19937_64 rng(2);
  const int d = 4;
  IncrementalGmmOptions o = Options(d, 50.0);
  o.novelty_quantile = 0.999999;
  IncrementalGmm model(o);
  Matrix xs(d, 300);
  for (int i = 0; i < xs.cols(); ++i) {
    xs.col(i) = RandomVector(d, rng);
    model.Update(xs.col(i));
  }
  ASSERT_EQ(model.num_components(), 1);
  const Vector mean = xs.rowwise().mean();
  const Matrix centered = xs.colwise() - mean;
  const Matrix expected = (Matrix(Vector::Constant(d, 2500.0).asDiagonal()) + centered * centered.transpose()) / 300.0;
  const Gaussian& g = model.components()[0].gaussian;
  EXPECT_LT((g.mean - mean).norm(), 1e-12);
  EXPECT_LT((g.covariance - expected).norm() / expected.norm(), 1e-12);
  EXPECT_NEAR(model.components()[0].support, 300.0, 1e-9);
}

TEST(IncrementalGmm, StaysPositiveDefiniteAndNormalised) {
  std::mt19937_64 rng(3);
  const int d = 6;
  IncrementalGmm model(Options(d, 0.8));
  std::uniform_real_distribution<double> u(-10, 10);
  for (int i = 0; i < 3000; ++i) {
    Vector x = RandomVector(d, rng, 0.3);
    x[0] += std::round(u(rng) / 4) * 4;  // a few clusters along dimension 0
    if (i % 97 == 0) x *= 30;             // outliers
    model.Update(x);
    if (i % 50 == 0) {
      double wsum = 0;
      for (int k = 0; k < model.num_components(); ++k) wsum += model.weight(k);
      ASSERT_NEAR(wsum, 1.0, 1e-12);
      for (const ComponentState& c : model.components()) {
        Eigen::LLT<Matrix> llt(c.gaussian.covariance);
        ASSERT_EQ(llt.info(), Eigen::Success);
        ASSERT_TRUE(c.gaussian.precision.allFinite());
        ASSERT_TRUE(std::isfinite(c.gaussian.log_det_covariance));
        ASSERT_LT(PrecisionError(c.gaussian), 1e-8);
      }
    }
  }
}

TEST(IncrementalGmm, FitOfKnownMixtureScoresCloseToTruth) {
  std::mt19937_64 rng(5);
  const int d = 5;
  GaussianMixture truth;
  truth.weights = {0.5, 0.3, 0.2};
  for (int k = 0; k < 3; ++k) {
    Vector mean = Vector::Zero(d);
    mean[k] = 8.0;
    mean[(k + 1) % d] = -4.0 * k;
    truth.components.push_back(Gaussian::FromCovariance(mean, RandomSpd(d, rng, 1.0)));
  }
  const MixtureSampler sampler(truth);
  IncrementalGmmOptions o = Options(d, 1.0);
  IncrementalGmm model(o);
  for (int i = 0; i < 4000; ++i) model.Update(sampler.Draw(rng));
  const GaussianMixture fit = model.Mixture();
  double ll_fit = 0, ll_true = 0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const Vector x = sampler.Draw(rng);
    ll_fit += LogDensity(fit, x);
    ll_true += LogDensity(truth, x);
  }
  ll_fit /= n;
  ll_true /= n;
  RecordProperty("components", model.num_components());
  std::cout << "held-out log-likelihood per sample: fit " << ll_fit << ", truth " << ll_true << " ("
            << model.num_components() << " components)\n";
  EXPECT_LT(std::fabs(ll_fit - ll_true), 0.05 * std::fabs(ll_true))
      << "fit " << ll_fit << " true " << ll_true << " components " << model.num_components();
}

TEST(IncrementalGmm, NoveltyCreatesAndFamiliarityUpdates) {
  IncrementalGmm model(Options(2, 1.0));
  model.Update(Vector::Zero(2));
  EXPECT_EQ(model.num_components(), 1);
  model.Update(Vector::Constant(2, 0.5));  // d² = 0.5 < χ²₂(0.95) ≈ 5.99
  EXPECT_EQ(model.num_components(), 1);
  model.Update(Vector::Constant(2, 100.0));
  EXPECT_EQ(model.num_components(), 2);
  EXPECT_NEAR(model.novelty_threshold(), -2 * std::log(0.05), 1e-9);
}

TEST(IncrementalGmm, PrunesSpuriousComponents) {
  IncrementalGmmOptions o = Options(1, 1.0);
  o.prune_min_age = 10;
  o.prune_min_support = 1.5;
  IncrementalGmm model(o);
  std::mt19937_64 rng(1);
  model.Update(Vector::Constant(1, 0.0));
  model.Update(Vector::Constant(1, 50.0));  // a lone outlier
  EXPECT_EQ(model.num_components(), 2);
  for (int i = 0; i < 11; ++i) model.Update(RandomVector(1, rng, 0.5));  // age 11 > 10
  EXPECT_EQ(model.num_components(), 1);
  EXPECT_LT(std::fabs(model.components()[0].gaussian.mean[0]), 1.0);
}

TEST(IncrementalGmm, VarianceFloorKeepsConstantDimensionsDefinite) {
  IncrementalGmmOptions o = Options(3, 1.0);
  o.min_scale = Vector::Constant(3, 1e-2);
  o.novelty_quantile = 0.999999;
  o.refactor_every = 16;
  IncrementalGmm model(o);
  std::mt19937_64 rng(4);
  for (int i = 0; i < 2000; ++i) {
    Vector x = RandomVector(3, rng, 0.2);
    x[2] = 0.0;  // a feature that never fires
    model.Update(x);
  }
  ASSERT_EQ(model.num_components(), 1);
  const Gaussian& g = model.components()[0].gaussian;
  EXPECT_GE(g.covariance(2, 2), 0.999 * 1e-4 * (1 - 1.0 / 16));
  EXPECT_TRUE(std::isfinite(g.log_det_covariance));
  EXPECT_LT(PrecisionError(g), 1e-8);
}

TEST(IncrementalGmm, StateRoundTripContinuesBitForBit) {
  std::mt19937_64 rng(6);
  IncrementalGmm a(Options(3, 0.7));
  for (int i = 0; i < 200; ++i) a.Update(RandomVector(3, rng, 2.0));
  IncrementalGmm b = IncrementalGmm::FromState(a.State());
  EXPECT_EQ(a.Fingerprint(), b.Fingerprint());
  for (int i = 0; i < 200; ++i) {
    const Vector x = RandomVector(3, rng, 2.0);
    a.Update(x);
    b.Update(x);
  }
  EXPECT_EQ(a.Fingerprint(), b.Fingerprint());
}

// A restored state must be one learning could reach: fuzz_model found an asymmetric covariance
// whose lower triangle passed LLT, accepted, then aborting the first refactor after an update.
TEST(IncrementalGmm, RestoredCovariancesAreSymmetricPositiveDefiniteAndWellConditioned) {
  std::mt19937_64 rng(8);
  IncrementalGmm a(Options(2, 1.0));
  for (int i = 0; i < 50; ++i) a.Update(RandomVector(2, rng, 2.0));
  const auto with = [&](const Matrix& covariance) {
    IncrementalGmmState s = a.State();
    s.components.front().gaussian.covariance = covariance;
    return s;
  };
  Matrix asymmetric(2, 2), indefinite(2, 2), ill(2, 2);
  asymmetric << 2.0, 9e16, 0.0, 4.0;
  indefinite << 1.0, 2.0, 2.0, 1.0;
  ill << 1.0, 0.0, 0.0, 1e-16;
  EXPECT_THROW(IncrementalGmm::FromState(with(asymmetric)), std::invalid_argument);
  EXPECT_THROW(IncrementalGmm::FromState(with(indefinite)), std::invalid_argument);
  EXPECT_THROW(IncrementalGmm::FromState(with(ill)), std::invalid_argument);
  // What learning itself stores is accepted, and keeps learning.
  IncrementalGmm b = IncrementalGmm::FromState(a.State());
  b.Update(RandomVector(2, rng, 2.0));
  b.Refactor();
  EXPECT_EQ(b.num_samples(), 51);
}

TEST(IncrementalGmm, SameSeedSameModel) {
  auto run = [] {
    std::mt19937_64 rng(77);
    IncrementalGmm m(Options(4, 0.5));
    for (int i = 0; i < 500; ++i) m.Update(RandomVector(4, rng, 2.0));
    return m.Fingerprint();
  };
  EXPECT_EQ(run(), run());
}

TEST(IncrementalGmm, RejectsBadSamplesAndOptionsWithoutChange) {
  IncrementalGmm model(Options(2, 1.0));
  model.Update(Vector::Zero(2));
  const auto before = model.Fingerprint();
  EXPECT_THROW(model.Update(Vector::Zero(3)), std::invalid_argument);
  Vector nan = Vector::Zero(2);
  nan[1] = std::nan("");
  EXPECT_THROW(model.Update(nan), std::invalid_argument);
  Vector inf = Vector::Zero(2);
  inf[0] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(model.Update(inf), std::invalid_argument);
  EXPECT_EQ(model.Fingerprint(), before);
  EXPECT_THROW(IncrementalGmm(IncrementalGmmOptions{}), std::invalid_argument);
  IncrementalGmmOptions bad = Options(2, 1.0);
  bad.novelty_quantile = 1.0;
  EXPECT_THROW(IncrementalGmm{bad}, std::invalid_argument);
  bad = Options(2, -1.0);
  EXPECT_THROW(IncrementalGmm{bad}, std::invalid_argument);
}

// fuzz_model (1-hour run, stop 20): a decoded model with an initial scale of 2e-320 (denormal)
// had a default floor of 2e-323, whose square is 0 and inverse infinite; its first refactor then
// aborted in the eigen-solver. Scales outside [1e-100, 1e100] are refused up front; at the bounds
// a model learns and refactors.
TEST(IncrementalGmm, RefusesScalesThatUnderOrOverflowAndWorksAtTheBounds) {
  for (double scale : {2.01e-320, 1e-101, 1e101}) {
    IncrementalGmmOptions o = Options(2, 1.0);
    o.initial_scale[1] = scale;
    EXPECT_THROW(IncrementalGmm{o}, std::invalid_argument) << scale;
    o = Options(2, 1.0);
    o.min_scale = Vector::Constant(2, scale);
    EXPECT_THROW(IncrementalGmm{o}, std::invalid_argument) << scale;
  }
  for (double scale : {1e-100, 1e100}) {
    IncrementalGmmOptions o = Options(2, 1.0);
    o.initial_scale = Vector::Constant(2, scale);
    IncrementalGmm model(o);
    model.Update(Vector::Zero(2));
    model.Update(Vector::Constant(2, scale));
    model.Update(Vector::Constant(2, 1e3 * scale));
    model.Refactor();
    for (const auto& c : model.components()) EXPECT_TRUE(std::isfinite(c.gaussian.log_det_covariance)) << scale;
  }
}

}  // namespace
}  // namespace notereach::engine

namespace notereach::engine {
namespace {

std::vector<Vector> Clusters(std::uint64_t seed, const std::vector<Vector>& centers, double sd, int per_cluster) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0, sd);
  std::vector<Vector> rows;
  for (int i = 0; i < per_cluster; ++i) {
    for (const Vector& c : centers) {  // interleaved, as a stream of observations would be
      Vector x = c;
      for (Eigen::Index k = 0; k < x.size(); ++k) x[k] += normal(rng);
      rows.push_back(x);
    }
  }
  return rows;
}

// The scale a first `gmm fit` takes without --scale: each column's robust spread, equivariant
// under scaling a column, and a fit with it finds separated clusters as a hand-chosen scale does.
TEST(InitialScaleFromData, IsEachColumnsRobustSpreadAndScalesWithTheData) {
  const std::vector<Vector> rows = Clusters(5, {Vector::Zero(3)}, 2.0, 4000);
  const Vector s = InitialScaleFromData(rows);
  for (Eigen::Index k = 0; k < 3; ++k) EXPECT_NEAR(s[k], 2.0, 0.1);
  std::vector<Vector> scaled = rows;
  for (Vector& x : scaled) x[1] *= -1000;
  const Vector t = InitialScaleFromData(scaled);
  EXPECT_NEAR(t[1] / s[1], 1000, 1e-9);
  EXPECT_DOUBLE_EQ(t[0], s[0]);
  // A constant column gets a small positive scale, so the model stays positive definite.
  for (Vector& x : scaled) x[2] = 4;
  EXPECT_DOUBLE_EQ(InitialScaleFromData(scaled)[2], 4e-3);
  EXPECT_THROW(InitialScaleFromData({}), std::invalid_argument);
  EXPECT_THROW(InitialScaleFromData({Vector::Zero(2), Vector::Zero(3)}), std::invalid_argument);
}

TEST(InitialScaleFromData, AFitWithItFindsSeparatedClusters) {
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    const std::vector<Vector> rows =
        Clusters(seed, {Vector::Zero(2), (Vector(2) << 20, 0).finished(), (Vector(2) << 0, 20).finished()}, 1.0, 300);
    const std::vector<Vector> first(rows.begin(), rows.begin() + 200);
    IncrementalGmmOptions o;
    o.initial_scale = InitialScaleFromData(first);
    IncrementalGmm gmm(o);
    for (const Vector& x : rows) gmm.Update(x);
    int heavy = 0;
    for (int k = 0; k < gmm.num_components(); ++k) heavy += gmm.weight(k) > 0.1;
    EXPECT_EQ(heavy, 3) << "seed " << seed << ": " << gmm.num_components() << " components";
  }
}

}  // namespace
}  // namespace notereach::engine
