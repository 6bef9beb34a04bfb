#pragma once

// The tactile table (paper §III-C, the Reactable): a keyboard drawn in frame K on the table
// surface, a virtual object that follows the fingertip, and touch sensing with noise.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <random>

#include "notereach/sim/keyboard.h"

namespace notereach::sim {

/// Pose of the keyboard frame K in the robot frame R, in the table plane: p_R = X_RK · p_K.
/// Both frames lie on the table surface (z = 0 of R), so the pose is planar.
using PlanarPose = Eigen::Isometry2d;

/// Builds a planar pose from a yaw and a translation.
PlanarPose MakePlanarPose(double yaw_rad, const Eigen::Vector2d& translation_m);

/// Where the keyboard is meant to lie in front of the design arm (arm.h): its lower-left corner
/// at R (0.10, 0.14), its x axis along −y of R (to the robot's right), its y axis along +x of R
/// (away from the robot). The 28 × 12 cm unimodal keyboard then spans x ∈ [0.10, 0.22] m,
/// y ∈ [−0.14, 0.14] m of R, 0.10–0.26 m from the shoulder.
PlanarPose DesignTablePose();

/// Options of the touch sensor.
struct TableOptions {
  /// Standard deviation of the Gaussian noise on each axis of a reported touch (≈1 mm, the
  /// paper's Reactable). 0 gives exact readings.
  double touch_noise_m = 0.001;
  /// How far the table surface extends beyond the keyboard on every side. Reaches may end
  /// anywhere on the surface; the object stays on the keyboard. Generous, because a goal
  /// commanded in the robot's (miscalibrated) view of R may lie centimetres from where the
  /// keyboard truly is.
  double surface_margin_m = 0.06;
};

/// The table with its keyboard at a true pose X_RK (unknown to the robot, which only sees touch
/// positions in K). The virtual object follows the fingertip and cannot leave the keyboard.
class Table {
 public:
  /// Throws std::invalid_argument on an invalid layout (ValidateLayout), a non-finite pose,
  /// or negative noise or margin.
  Table(Layout layout, const PlanarPose& X_RK, TableOptions options = {});

  const Oracle& oracle() const { return oracle_; }
  const Layout& layout() const { return oracle_.layout(); }
  const PlanarPose& X_RK() const { return X_RK_; }
  const TableOptions& options() const { return options_; }

  /// Exact change of frame, no clamping: p_K = X_KR · p_R.
  Eigen::Vector2d ToKeyboard(const Eigen::Vector2d& p_R) const;
  /// Exact change of frame, no clamping: p_R = X_RK · p_K.
  Eigen::Vector2d ToRobot(const Eigen::Vector2d& p_K) const;

  /// True if the point (in R) lies on the table surface: the keyboard grown by surface_margin_m.
  bool OnSurface(const Eigen::Vector2d& p_R) const;

  /// The virtual object (the paper's yellow circle) for a fingertip at p_RF: the fingertip's
  /// position in K, clamped onto the keyboard (Oracle::Clamp).
  Eigen::Vector2d ObjectPosition(const Eigen::Vector2d& p_RF) const;

  /// What the table reports: ObjectPosition(p_RF) plus Gaussian noise of touch_noise_m per axis,
  /// clamped onto the keyboard (the sensor reports points of its surface only).
  Eigen::Vector2d Touch(const Eigen::Vector2d& p_RF, std::mt19937_64& rng) const;

 private:
  Oracle oracle_;
  PlanarPose X_RK_;
  PlanarPose X_KR_;
  TableOptions options_;
};

}  // namespace notereach::sim
