#include "notereach/sim/table.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>

namespace notereach::sim {

PlanarPose MakePlanarPose(double yaw_rad, const Eigen::Vector2d& translation_m) {
  PlanarPose X = PlanarPose::Identity();
  X.linear() = Eigen::Rotation2Dd(yaw_rad).toRotationMatrix();
  X.translation() = translation_m;
  return X;
}

PlanarPose DesignTablePose() {
  return MakePlanarPose(-0.5 * std::numbers::pi, Eigen::Vector2d(0.10, 0.14));
}

Table::Table(Layout layout, const PlanarPose& X_RK, TableOptions options)
    : oracle_(std::move(layout)), X_RK_(X_RK), X_KR_(X_RK.inverse()), options_(options) {
  if (!X_RK.matrix().allFinite()) throw std::invalid_argument("Table: pose X_RK is not finite");
  if (!(options_.touch_noise_m >= 0) || !(options_.surface_margin_m >= 0) ||
      !std::isfinite(options_.touch_noise_m) || !std::isfinite(options_.surface_margin_m)) {
    throw std::invalid_argument("Table: touch_noise_m " + std::to_string(options_.touch_noise_m) +
                                " and surface_margin_m " +
                                std::to_string(options_.surface_margin_m) +
                                " must be finite and non-negative");
  }
}

Eigen::Vector2d Table::ToKeyboard(const Eigen::Vector2d& p_R) const { return X_KR_ * p_R; }
Eigen::Vector2d Table::ToRobot(const Eigen::Vector2d& p_K) const { return X_RK_ * p_K; }

bool Table::OnSurface(const Eigen::Vector2d& p_R) const {
  if (!p_R.allFinite()) return false;
  const Eigen::Vector2d p_K = ToKeyboard(p_R);
  const double m = options_.surface_margin_m;
  return p_K.x() >= -m && p_K.y() >= -m && p_K.x() <= layout().width_m + m &&
         p_K.y() <= layout().height_m + m;
}

Eigen::Vector2d Table::ObjectPosition(const Eigen::Vector2d& p_RF) const {
  return oracle_.Clamp(ToKeyboard(p_RF));
}

Eigen::Vector2d Table::Touch(const Eigen::Vector2d& p_RF, std::mt19937_64& rng) const {
  std::normal_distribution<double> noise(0.0, 1.0);
  const double n_x = noise(rng);
  const double n_y = noise(rng);
  const Eigen::Vector2d p = ObjectPosition(p_RF) + options_.touch_noise_m * Eigen::Vector2d(n_x, n_y);
  return oracle_.Clamp(p);
}

}  // namespace notereach::sim
