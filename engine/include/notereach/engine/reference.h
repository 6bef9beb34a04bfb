#pragma once

#include <vector>

#include "notereach/engine/gaussian_mixture.h"
#include "notereach/engine/incremental_gmm.h"

/// Textbook computations with no caching: explicit inversions of covariance blocks, whole-model
/// copies. They are the naive baseline of the benchmarks and an independent oracle for tests;
/// never use them on a hot path.
namespace notereach::engine::reference {

/// H̄(X|S=G) as defined by EntropyScorer, from the covariances alone: for every goal and
/// component, Σ_SS is inverted explicitly, the conditional covariance is
/// Σ_XX − Σ_XS Σ_SS⁻¹ Σ_SX, and eq. (13) is applied; goals combine as log|G| + mean.
/// With near_radius > 0 (GoalSearch::near_only), a goal's conditional keeps only the components
/// whose mean sound lies within near_radius of it, and a goal with none counts `log_volume`.
double GoalSetEntropy(const GaussianMixture& gmm, const Indices& x_dims,
                      const std::vector<Vector>& goals, const WeightOptions& weights = {},
                      double near_radius = 0, double log_volume = 0);

/// The naive score of Algorithm 1, lines 9–10: copy the whole model, Update the copy with the
/// joint sample, and recompute GoalSetEntropy from scratch.
double EntropyAfterUpdate(const IncrementalGmm& model, const Indices& x_dims,
                          const std::vector<Vector>& goals, const Vector& joint_sample,
                          const WeightOptions& weights = {}, double near_radius = 0,
                          double log_volume = 0);

/// ŝ(x) from the covariances: the conditional mean of S of the component with the highest
/// conditional peak wₖ(x) |Σ_S|X,ₖ|^{−½}, with Σ_XX inverted explicitly.
Vector PredictSound(const GaussianMixture& gmm, const Indices& x_dims, const Vector& x,
                    SoundPrediction rule = SoundPrediction::kMostResponsible);

/// Conditional mixture p(T|G=g) by the textbook formulas with explicit inversion of Σ_GG.
GaussianMixture Condition(const GaussianMixture& gmm, const Indices& given, const Vector& values,
                          const WeightOptions& weights = {});

}  // namespace notereach::engine::reference
