#pragma once

// Calibration of the robot frame to the keyboard frame (paper §III-C): the fingertip is taken to
// the four corners of the keyboard and to random points, and a map is fitted between the robot's
// own estimate of its fingertip (R) and the touch positions the table reports (K). The map is
// affine, so it absorbs the table pose and the affine part of the arm's miscalibration but not
// the part that varies non-linearly over the workspace: that residual is what the body model
// (§III-E) later learns.

#include <Eigen/Core>
#include <random>
#include <vector>

#include "notereach/sim/controller.h"
#include "notereach/sim/table.h"

namespace notereach::sim {

/// An affine map of the table plane from R to K, p_K = A·p_R + b, and its inverse.
class AffineCalibration {
 public:
  /// Identity map.
  AffineCalibration();
  /// Throws std::invalid_argument if A is singular (|det A| < 1e-12) or anything is non-finite.
  AffineCalibration(const Eigen::Matrix2d& A, const Eigen::Vector2d& b);

  const Eigen::Matrix2d& A() const { return A_; }
  const Eigen::Vector2d& b() const { return b_; }

  /// p_K = A·p_R + b.
  Eigen::Vector2d ToKeyboard(const Eigen::Vector2d& p_R) const;
  /// p_R = A⁻¹·(p_K − b).
  Eigen::Vector2d ToRobot(const Eigen::Vector2d& p_K) const;

  /// Fit statistics (0 for maps not made by FitAffine).
  double residual_rms_m = 0;  ///< RMS of ‖A·p_R + b − p_K‖ over the fitted points.
  double residual_max_m = 0;  ///< Largest such residual.
  int num_points = 0;

 private:
  Eigen::Matrix2d A_;
  Eigen::Matrix2d A_inv_;
  Eigen::Vector2d b_;
};

/// Least-squares affine fit p_K ≈ A·p_R + b over matched points (6 unknowns), with the residual
/// statistics filled in. Throws std::invalid_argument if the sizes differ, there are fewer than
/// 3 points, a point is not finite, or the points are collinear (the map is not determined).
AffineCalibration FitAffine(const std::vector<Eigen::Vector2d>& points_R,
                            const std::vector<Eigen::Vector2d>& points_K);

/// Options of the calibration routine.
struct CalibrationOptions {
  /// Random points in addition to the four corners (the paper: "a series of random positions
  /// which render the final calibration more robust").
  int num_random_points = 12;
  /// The "corners" are inset this far into the keyboard, so that the object is not pinned at
  /// an edge (Oracle::Clamp), which would corrupt the pair.
  double corner_inset_m = 0.01;
  /// Movement time of each calibration reach (slow: the calibration is not in a hurry).
  double movement_time_s = 2.0;
  /// Simulated time the arm is left still before each reading.
  double dwell_s = 0.2;
  /// The robot's prior guess of the keyboard pose in R, used only to aim at the targets.
  PlanarPose X_RK_guess = DesignTablePose();
  /// The fingertip is guided onto each marked target (the paper's operator with a GUI): after
  /// each reach the command is corrected by the touch error, up to this many reaches...
  int max_guidance_reaches = 4;
  /// ...or until the touch is this close to the target.
  double guidance_tolerance_m = 0.003;
};

/// Result of a calibration run: the fitted map and the pairs it was fitted on.
struct CalibrationResult {
  AffineCalibration map;
  std::vector<Eigen::Vector2d> points_R;  ///< Nominal fingertip estimates at rest.
  std::vector<Eigen::Vector2d> points_K;  ///< Touch positions reported by the table.
};

/// Runs the calibration with the controller: guides the fingertip to the four (inset) corners of
/// the keyboard, then to `num_random_points` uniform random points of it (from `rng`, which also
/// draws the touch noise), and fits FitAffine(estimates at rest, touches). Throws std::invalid_argument
/// on invalid options (negative counts, inset larger than half the keyboard, T not allowed).
CalibrationResult Calibrate(Controller& controller, std::mt19937_64& rng,
                            const CalibrationOptions& options = {});

/// A reach commanded in keyboard coordinates: the goal p_KG is mapped to R with the calibration
/// and handed to the controller. Throws std::invalid_argument if p_KG is not finite or not on
/// the keyboard (Oracle::OnKeyboard), with the values, or if the controller rejects the command.
ReachResult ReachKeyboard(Controller& controller, const AffineCalibration& calibration,
                          const Eigen::Vector2d& p_KG, double movement_time_s,
                          std::mt19937_64& rng);

/// How far (m) a point lies outside the keyboard [0, width] × [0, height] (0 on it; the Euclidean
/// distance to the rectangle otherwise; +∞ if not finite).
double DistanceOutsideKeyboard(const Layout& layout, const Eigen::Vector2d& p_K);

/// The point of the keyboard grown by margin_m (a rounded rectangle) nearest to p_K: p_K itself if
/// it lies within margin_m of the keyboard, else the point margin_m out from the keyboard point
/// nearest to it. Throws std::invalid_argument if p_K is not finite or margin_m is negative.
Eigen::Vector2d ClampCommand(const Layout& layout, const Eigen::Vector2d& p_K, double margin_m);

/// ClampCommand(layout, p_K, margin_m), then, if the controller would refuse the command (its
/// nominal goal calibration.ToRobot(·) off the table surface or out of reach: the robot's arm model
/// is centimetres off at the keyboard's sides, so a command 2 cm past a side edge can map to a goal
/// more than the surface's 6 cm past it), the farthest point towards it from the nearest keyboard
/// point that the controller accepts (bisection to 0.1 mm). On the keyboard: p_K unchanged.
Eigen::Vector2d ClampCommand(const Controller& controller, const AffineCalibration& calibration,
                             const Eigen::Vector2d& p_K, double margin_m);

/// A reach to a *command* in keyboard coordinates, which unlike a goal may lie up to `margin_m`
/// outside the keyboard: where the arm stops short of a goal near an edge, the command that lands
/// on it lies beyond the edge (a body-model correction, issue 12 item 5). The fingertip may end
/// there too; the object stays on the keyboard (the touch reads the edge). The margin must lie in
/// [0, the table's surface_margin_m] (the surface is the arm's workspace on the table, the
/// controller refuses goals off it). Throws std::invalid_argument for an invalid margin, a
/// non-finite command, a command more than margin_m (+1 nm) outside the keyboard (with its distance), or
/// if the controller rejects the command (ClampCommand with the controller avoids that).
ReachResult ReachKeyboardCommand(Controller& controller, const AffineCalibration& calibration,
                                 const Eigen::Vector2d& p_KC, double movement_time_s,
                                 double margin_m, std::mt19937_64& rng);

}  // namespace notereach::sim
