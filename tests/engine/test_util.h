#pragma once

#include <Eigen/Core>
#include <random>

#include "notereach/engine/gaussian_mixture.h"

namespace notereach::engine::testing {

inline Matrix RandomMatrix(int rows, int cols, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Matrix m(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) m(i, j) = n(rng);
  return m;
}

inline Vector RandomVector(int d, std::mt19937_64& rng, double scale = 1.0) {
  return scale * RandomMatrix(d, 1, rng).col(0);
}

/// A random SPD matrix with eigenvalues spread over about two decades.
inline Matrix RandomSpd(int d, std::mt19937_64& rng, double scale = 1.0) {
  const Matrix a = RandomMatrix(d, d, rng);
  Matrix s = a * a.transpose() / d + 0.05 * Matrix::Identity(d, d);
  return scale * s;
}

inline GaussianMixture RandomMixture(int n, int d, std::mt19937_64& rng, double spread = 3.0) {
  GaussianMixture g;
  std::uniform_real_distribution<double> u(0.2, 1.0);
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    g.components.push_back(Gaussian::FromCovariance(RandomVector(d, rng, spread), RandomSpd(d, rng)));
    g.weights.push_back(u(rng));
    sum += g.weights.back();
  }
  for (double& w : g.weights) w /= sum;
  return g;
}

}  // namespace notereach::engine::testing
