#pragma once

#include <cstdint>
#include <vector>

#include "notereach/engine/gaussian_mixture.h"

namespace notereach::engine {

/// Options of the incremental learner (IGMM, Engel & Heinen 2010; FIGMN, Pinto & Engel 2015).
struct IncrementalGmmOptions {
  /// Per-dimension standard deviation σᵢ of a new component: Σ_new = diag(σ²). Required; its
  /// size fixes the model's dimension. Larger merges more, smaller creates more components.
  Vector initial_scale;
  /// A sample is novel when its Mahalanobis distance to every component exceeds the χ²_D quantile
  /// at this level; novel samples create components. Default 0.95; higher creates fewer, broader
  /// components.
  double novelty_quantile = 0.95;
  /// Components whose posterior for a sample is below this are left untouched by it (their
  /// change would be below round-off). Default 1e-10.
  double min_posterior = 1e-10;
  /// A component older than this many samples whose accumulated posterior is still below
  /// `prune_min_support` is spurious and removed. Default 100 samples; 0 disables pruning.
  std::int64_t prune_min_age = 100;
  /// Default 1.5: a component that gathered less than half a sample beyond its creating one.
  double prune_min_support = 1.5;
  /// Rank-one updates of a component between two exact refactorisations of its precision and
  /// log-determinant, which bounds round-off drift. Default 64; 0 never refactorises.
  int refactor_every = 64;
  /// Per-dimension floor on standard deviations, enforced at refactorisation: Σ ⪰ diag(floor²).
  /// Empty (default) means 1e-3 × initial_scale. Keeps Σ positive definite when a dimension is
  /// constant within a component (a sound feature that never fires).
  Vector min_scale;
};

/// A per-dimension initial_scale from data, for a first fit with no scale in mind: each column's
/// RobustSpread (a new component is as wide as the data's typical spread; what lies far from it
/// is novel). A constant column takes 1e-3 × max(1, |value|). Equivariant: scaling a column by c
/// scales its entry by |c|. Throws std::invalid_argument on no rows, rows of different sizes or
/// non-finite values.
Vector InitialScaleFromData(const std::vector<Vector>& rows);

/// One component's learning state, besides its Gaussian.
struct ComponentState {
  Gaussian gaussian;       ///< μ, Σ and the cached Λ = Σ⁻¹, log|Σ|.
  double support = 0;      ///< spₖ = Σ posteriors received (1 at creation).
  std::int64_t created_at = 0;   ///< Sample count when the component was created.
  int updates_since_refactor = 0;
};

/// The plain, copyable, serialisable state of an IncrementalGmm. Restoring it gives back a model
/// that continues bit for bit like the original.
struct IncrementalGmmState {
  IncrementalGmmOptions options;
  std::int64_t num_samples = 0;
  std::vector<ComponentState> components;
};

/// A Gaussian mixture learnt one sample at a time. Each component keeps its precision matrix and
/// log-determinant current by rank-one updates (Sherman–Morrison and the matrix determinant
/// lemma, O(D²) per touched component), refactorised every `refactor_every` updates.
///
/// Update of a component with posterior γ for sample x (exact weighted running moments):
///   spₖ ← spₖ + γ,  ω = γ/spₖ,  e = x − μₖ,  μₖ ← μₖ + ω e,  Σₖ ← (1−ω)(Σₖ + ω e eᵀ),
/// which stays positive definite because ω ≤ ½ (spₖ ≥ 1 before the update).
class IncrementalGmm {
 public:
  /// Throws std::invalid_argument if options are inconsistent (empty or non-positive scales,
  /// quantile outside (0,1), ...).
  explicit IncrementalGmm(IncrementalGmmOptions options);
  /// Restores a model; throws std::invalid_argument if the state is inconsistent.
  static IncrementalGmm FromState(IncrementalGmmState state);

  /// Learns one sample. Throws std::invalid_argument on a wrong size or non-finite entries.
  void Update(const Vector& x);

  /// Refactorises every component now (Λ and log|Σ| from a fresh Cholesky of Σ).
  void Refactor();

  int dim() const { return static_cast<int>(options_.initial_scale.size()); }
  int num_components() const { return static_cast<int>(components_.size()); }
  std::int64_t num_samples() const { return num_samples_; }
  bool empty() const { return components_.empty(); }
  const IncrementalGmmOptions& options() const { return options_; }
  const std::vector<ComponentState>& components() const { return components_; }
  /// χ²_D quantile used by the novelty test.
  double novelty_threshold() const { return novelty_threshold_; }
  /// The floor of standard deviations actually in force.
  const Vector& min_scale() const { return min_scale_; }

  /// πₖ = spₖ / Σⱼ spⱼ.
  double weight(int k) const;
  /// The model as a plain mixture (copies every component). Throws if empty.
  GaussianMixture Mixture() const;
  IncrementalGmmState State() const;

  /// What one Update(x) would do, without doing it: novelty and per-component posteriors
  /// (components below min_posterior get 0). Used by tests and by the naive baseline.
  struct UpdatePlan {
    bool creates = false;
    std::vector<double> posteriors;
  };
  UpdatePlan Plan(const Vector& x) const;

  /// True if component k would be pruned once the model has seen `num_samples` samples.
  bool IsSpurious(double support, std::int64_t created_at, std::int64_t num_samples) const;

  /// A 64-bit fingerprint of the exact state (every double's bits), for checking that a model
  /// restored or rebuilt elsewhere is the same model.
  std::uint64_t Fingerprint() const;

 private:
  void CheckSample(const Vector& x) const;
  void Create(const Vector& x);
  void UpdateComponent(ComponentState& c, const Vector& x, double gamma);
  void RefactorComponent(ComponentState& c);
  void Prune();
  double TotalSupport() const;

  IncrementalGmmOptions options_;
  Vector min_scale_;
  double novelty_threshold_ = 0;
  std::int64_t num_samples_ = 0;
  std::vector<ComponentState> components_;
};

}  // namespace notereach::engine
