#include "notereach/engine/synthetic.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace notereach::engine {
namespace {

int KeyIndex(const SyntheticInstrument& s, const Vector& x) {
  const int keys = static_cast<int>(s.prototypes.size());
  const int columns = std::max(1, static_cast<int>(std::lround(std::sqrt(keys * 7.0 / 3.0))));
  const int rows = (keys + columns - 1) / columns;
  const double u = (x[0] - s.workspace.lower[0]) / (s.workspace.upper[0] - s.workspace.lower[0]);
  const double v = x.size() > 1 ? (x[1] - s.workspace.lower[1]) / (s.workspace.upper[1] - s.workspace.lower[1]) : 0.0;
  const int c = std::clamp(static_cast<int>(u * columns), 0, columns - 1);
  const int r = std::clamp(static_cast<int>(v * rows), 0, rows - 1);
  return std::min(r * columns + c, keys - 1);
}

}  // namespace

SyntheticInstrument MakeSyntheticInstrument(const SyntheticInstrumentOptions& o, std::mt19937_64& rng) {
  if (o.components < 1 || o.dim_x < 1 || o.dim_s < 1 || o.keys < 1 || o.goals < 1 || o.goals > o.keys) {
    throw std::invalid_argument("MakeSyntheticInstrument: sizes must be positive and goals <= keys");
  }
  const int d = o.dim_x + o.dim_s;
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> n01(0.0, 1.0);

  IncrementalGmmOptions opts;
  opts.initial_scale = Vector::Constant(d, 0.3);
  opts.initial_scale.head(o.dim_x).setConstant(0.04);
  IncrementalGmmState state{opts, 200, {}};

  SyntheticInstrument out{IncrementalGmm(opts), {}, {}, {}, {}};
  for (int i = 0; i < o.dim_x; ++i) out.x_dims.push_back(i);
  out.workspace.lower = Vector::Zero(o.dim_x);
  out.workspace.upper = Vector::Constant(o.dim_x, o.height_m);
  out.workspace.upper[0] = o.width_m;
  for (int k = 0; k < o.keys; ++k) {
    Vector p(o.dim_s);
    for (int i = 0; i < o.dim_s; ++i) p[i] = u01(rng) < 0.2 ? 0.5 + 0.5 * u01(rng) : 0.05 * u01(rng);
    p[o.dim_s - 1] = (k % 3 == 0 ? 0.5 : k % 3 == 1 ? 1.0 : 2.0);  // IOI-like entry
    out.prototypes.push_back(p);
  }
  out.goals.assign(out.prototypes.begin(), out.prototypes.begin() + o.goals);

  for (int k = 0; k < o.components; ++k) {
    Vector mean(d);
    for (int i = 0; i < o.dim_x; ++i) {
      mean[i] = out.workspace.lower[i] + u01(rng) * (out.workspace.upper[i] - out.workspace.lower[i]);
    }
    const int key = KeyIndex(out, mean.head(o.dim_x));
    for (int i = 0; i < o.dim_s; ++i) mean[o.dim_x + i] = out.prototypes[static_cast<std::size_t>(key)][i] + 0.02 * n01(rng);
    // Σ = L Lᵀ with a diagonal part (X: 1–3 cm, S: 0.03–0.1) and weak random coupling.
    Matrix l = Matrix::Zero(d, d);
    for (int i = 0; i < d; ++i) {
      l(i, i) = i < o.dim_x ? 0.01 + 0.02 * u01(rng) : 0.03 + 0.07 * u01(rng);
      for (int j = 0; j < i; ++j) l(i, j) = 0.2 * l(i, i) * n01(rng) / std::sqrt(double(d));
    }
    ComponentState c;
    c.gaussian = Gaussian::FromCovariance(mean, l * l.transpose());
    c.support = 1.0 + 9.0 * u01(rng);
    c.created_at = static_cast<std::int64_t>(u01(rng) * 150);
    state.components.push_back(std::move(c));
  }
  out.model = IncrementalGmm::FromState(std::move(state));
  return out;
}

Vector SyntheticSound(const SyntheticInstrument& instrument, const Vector& x, std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  Vector s = instrument.prototypes[static_cast<std::size_t>(KeyIndex(instrument, x))];
  for (Eigen::Index i = 0; i < s.size(); ++i) s[i] += 0.02 * n01(rng);
  return s;
}

double NearestPrototypeDistance(const SyntheticInstrument& instrument) {
  double nearest = std::numeric_limits<double>::infinity();
  const std::vector<Vector>& p = instrument.prototypes;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = 0; j < i; ++j) nearest = std::min(nearest, (p[i] - p[j]).norm());
  return nearest;
}

}  // namespace notereach::engine
