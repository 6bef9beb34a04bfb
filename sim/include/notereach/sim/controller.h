#pragma once

// The paper's black-box Cartesian controller (§III-C, §IV): a reach command is a goal position
// and a movement time. The controller splits the straight path into way-points along a
// minimum-jerk profile, solves inverse kinematics on its *nominal* arm model, which is slightly
// wrong (Miscalibration), and drives the torque-limited joint servos along them. When its own
// estimate (nominal forward kinematics of the encoders) comes within a tolerance of the goal, or
// on a timeout, it stops the arm with a bounded deceleration; the motion is done when the arm is
// at rest.
//
// The real error therefore has a systematic part (the nominal model's error, which varies over
// the workspace) and a speed-dependent part (torque limits, tracking lag, tip friction, and the
// braking distance after "done"): faster reaches land farther off and later.

#include <Eigen/Core>
#include <chrono>
#include <functional>
#include <random>
#include <stdexcept>

#include "notereach/sim/arm.h"
#include "notereach/sim/table.h"

namespace notereach::sim {

/// Minimum-jerk blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ for τ ∈ [0, 1]: s(0) = 0, s(1) = 1, zero
/// velocity and acceleration at both ends. τ is clamped to [0, 1].
double MinimumJerk(double tau);
/// ds/dτ = 30τ² − 60τ³ + 30τ⁴ (0 outside [0, 1]).
double MinimumJerkVelocity(double tau);
/// d²s/dτ² = 60τ − 180τ² + 120τ³ (0 outside [0, 1]).
double MinimumJerkAcceleration(double tau);

/// How a real arm differs from the design (ArmGeometry): what its controller does not know.
struct Miscalibration {
  double upper_arm_m = 0;                     ///< Added to the upper arm length.
  double forearm_m = 0;                       ///< Added to the forearm length.
  double finger_m = 0;                        ///< Added to the finger length.
  double shoulder_height_m = 0;               ///< Added to the arm plane's height.
  Eigen::Vector2d base_offset_m{0.0, 0.0};    ///< Added to the base position in R.
  double base_yaw_rad = 0;                    ///< Added to the base yaw.
  JointVector encoder_offset_rad = JointVector::Zero();  ///< Encoder zero errors.
  /// Transmission error amplitudes and phases (ArmGeometry); the design has none.
  JointVector transmission_error_rad = JointVector::Zero();
  JointVector transmission_phase_rad = JointVector::Zero();
};

/// Scales from which DrawMiscalibration() draws a Miscalibration (Gaussian, zero mean, except
/// the transmission error). The defaults were tuned so that, after the affine table calibration
/// (calibration.h), comfortable reaches miss by ≈1 cm (issue 3 acceptance). The affine map
/// absorbs the base pose, the shoulder encoder offset and most of a length error exactly or
/// nearly (1 mm of length leaves ≈0.15 mm, 1° of elbow offset ≈0.4 mm): only the periodic
/// transmission error varies fast enough over the keyboard to survive the calibration.
struct MiscalibrationScale {
  double link_length_m = 0.004;         ///< Upper arm and forearm; the finger gets a quarter.
  double shoulder_height_m = 0.001;
  double base_offset_m = 0.003;         ///< Each axis.
  double base_yaw_rad = 0.005;          ///< ≈0.3°.
  double encoder_offset_rad = 0.035;    ///< ≈2°, shoulder and elbow; the pitch gets a fifth.
  /// Transmission error amplitude of the shoulder and elbow (≈8°, a cable-driven arm like the
  /// iCub's), drawn uniformly in [¾, 1] × this with a random sign and a uniform phase. The
  /// dominant term left after calibration: it goes through about one period across the
  /// keyboard, which no affine map can follow. Must stay ≤ 0.5 / harmonic (ArmGeometry).
  double transmission_error_rad = 0.14;
};

/// Draws a Miscalibration from `scale` using `rng`.
Miscalibration DrawMiscalibration(const MiscalibrationScale& scale, std::mt19937_64& rng);

/// The true geometry of an arm designed as `nominal` with error `error`.
ArmGeometry ApplyMiscalibration(const ArmGeometry& nominal, const Miscalibration& error);

/// Options of the Cartesian controller; each default is documented with its trade-off.
struct ControllerOptions {
  /// The controller's model of the arm (its IK and its estimate). Default: the design.
  ArmGeometry nominal = DesignGeometry();
  /// Fastest allowed movement time. At 0.4 s the longest keyboard reaches (≈30 cm) need more
  /// torque than the shoulder and elbow have: they lag, overshoot and land late.
  double min_movement_time_s = 0.4;
  /// A movement time at which the servos track the way-points closely (the "slow" reference of
  /// issue 3's acceptance).
  double comfortable_movement_time_s = 1.5;
  /// Slowest allowed movement time.
  double max_movement_time_s = 8.0;
  /// Way-point spacing in time (the IK runs once per way-point; joint targets are interpolated
  /// linearly in between). 20 ms, like the iCub Cartesian controller's period.
  double waypoint_period_s = 0.02;
  /// "Done" when the nominal estimate is within this distance of the goal (paper §IV-B: 5 mm).
  double done_tolerance_m = 0.005;
  /// A reach that is not done by T + timeout_extra_s ends with timed_out = true.
  double timeout_extra_s = 1.5;
  /// Depth below the table surface (nominal model) at which the pitch servo aims the fingertip:
  /// with its torque limit this presses the tip onto the table.
  double press_depth_m = 0.004;
  /// Once its estimate is within done_tolerance_m (or on timeout) the controller stops the arm
  /// smoothly: the joint velocities ramp down to zero at this fingertip deceleration. The
  /// stopping distance v²/(2a) is what makes fast reaches overshoot: ≈1 mm at the comfortable
  /// speed, 1–3 cm at the fastest. Larger values stop harder and shrink the speed effect.
  double stop_deceleration_m_s2 = 0.8;
  /// After the stop ramp the arm is at rest when every shoulder/elbow encoder velocity is below
  /// this (rad/s)...
  double rest_joint_speed_rad_s = 0.01;
  /// ...or this long after the ramp, whichever comes first.
  double max_settle_s = 0.3;
  /// Way-points that fall outside the nominal reach are pulled radially this far inside it.
  double reach_margin_m = 0.005;
  /// The stop ramp lasts at most this long (simulated): with the tracking timeout and
  /// max_settle_s it bounds every reach by T + timeout_extra_s + max_stop_s + max_settle_s of
  /// simulated time, whatever the physics does (a non-finite speed cannot stretch the ramp).
  double max_stop_s = 2.0;
  /// Wall-clock bound of one Reach or Wait (0: none). Past it the arm is stopped and the call
  /// throws ReachOverrun: a reach simulates ≈ 10 s at most, which takes well under a second on
  /// one core (a few seconds under the sanitizers), so only a broken simulation reaches it.
  double max_wall_s = 60.0;
};

/// Everything about one reach.
struct ReachResult {
  Eigen::Vector2d p_RG = Eigen::Vector2d::Zero();        ///< Commanded goal, R.
  double movement_time_s = 0;                            ///< Commanded movement time T.
  Eigen::Vector2d p_RF_start_estimate = Eigen::Vector2d::Zero();  ///< Nominal estimate at start.
  Eigen::Vector2d p_RF_start = Eigen::Vector2d::Zero();  ///< True fingertip at start, R.
  Eigen::Vector2d p_RF_estimate = Eigen::Vector2d::Zero();  ///< Nominal estimate at rest.
  Eigen::Vector2d p_RF = Eigen::Vector2d::Zero();        ///< True fingertip at rest, R.
  Eigen::Vector2d p_KF = Eigen::Vector2d::Zero();        ///< True fingertip at rest, K (unclamped).
  Eigen::Vector2d p_KO = Eigen::Vector2d::Zero();        ///< The object at rest, K (clamped).
  Eigen::Vector2d p_KT = Eigen::Vector2d::Zero();        ///< Touch the table reports, K.
  /// t̂: from the command until the motion was done (the arm at rest after its stop).
  double time_to_done_s = 0;
  /// From the command until the estimate first came within tolerance (or the timeout).
  double time_to_tolerance_s = 0;
  double settle_time_s = 0;   ///< From time_to_tolerance_s until done (the stop and settling).
  bool timed_out = false;     ///< Done by timeout rather than by the tolerance.
  /// t̂ − T (paper §III-E: Δt).
  double time_error_s() const { return time_to_done_s - movement_time_s; }
};

/// Thrown by Controller::Reach and Wait when the interrupt (Controller::set_interrupt) asks to
/// stop: the arm has been braked to rest first, and `result` says where it stopped.
struct ReachInterrupted : std::runtime_error {
  explicit ReachInterrupted(const ReachResult& r)
      : std::runtime_error("the reach was interrupted: a stop was asked for"), result(r) {}
  ReachResult result;
};

/// Thrown by Controller::Reach and Wait past ControllerOptions::max_wall_s of wall time (the arm
/// braked to rest first).
struct ReachOverrun : std::runtime_error {
  ReachOverrun(const std::string& what, const ReachResult& r) : std::runtime_error(what), result(r) {}
  ReachResult result;
};

/// The Cartesian controller of one arm on one table. Holds references: `arm` and `table` must
/// outlive it. Not thread-safe.
class Controller {
 public:
  /// Throws std::invalid_argument on inconsistent options (non-positive times or tolerances,
  /// min > comfortable > max out of order).
  Controller(Arm& arm, const Table& table, ControllerOptions options = {});

  const ControllerOptions& options() const { return options_; }
  Arm& arm() { return arm_; }
  const Table& table() const { return table_; }

  /// The controller's own estimate of the fingertip on the table (nominal FK of the encoders).
  Eigen::Vector2d EstimateFingertip() const;

  /// Reaches from wherever the arm is to the goal p_RG (in R) in movement time T, stops the arm
  /// and reads the table; `rng` draws the touch noise. Throws std::invalid_argument, with the
  /// values, if p_RG is not finite, lies off the table surface or outside the nominal reach, or
  /// if T is not finite or outside [min_movement_time_s, max_movement_time_s] (non-positive T is
  /// always rejected). Bounded by T + timeout_extra_s + max_stop_s + max_settle_s of simulated
  /// time and max_wall_s of wall time (then ReachOverrun); throws ReachInterrupted within one
  /// physics step of the interrupt returning true.
  ReachResult Reach(const Eigen::Vector2d& p_RG, double movement_time_s, std::mt19937_64& rng);
  /// True if Reach would accept the goal p_RG (finite, on the table surface, inside the nominal
  /// reach at the present pitch), whatever T.
  bool Accepts(const Eigen::Vector2d& p_RG) const;

  /// Called after every physics step of Reach and Wait with the arm's simulated time and the
  /// true fingertip on the table plane (R), e.g. to know where the object is when a note starts
  /// in the middle of a reach. Empty (default) for none.
  using StepObserver = std::function<void(double time_s, const Eigen::Vector2d& p_RF)>;
  void set_step_observer(StepObserver observer) { observer_ = std::move(observer); }

  /// Keeps the arm still (braking, fingertip pressed) for `duration_s` of simulated time, e.g.
  /// while a note plays. Throws std::invalid_argument on a negative or non-finite duration, and
  /// ReachInterrupted / ReachOverrun as Reach does.
  void Wait(double duration_s);

  /// Asked after every physics step of Reach and Wait; when it returns true the arm is braked to
  /// rest and the call throws ReachInterrupted (e.g. a job's stop flag). Must be cheap and
  /// thread-safe if set from another thread's state (an atomic load). Empty (default): never.
  using Interrupt = std::function<bool()>;
  void set_interrupt(Interrupt interrupt) { interrupt_ = std::move(interrupt); }

 private:
  void Validate(const Eigen::Vector2d& p_RG, double movement_time_s) const;
  JointCommand StopCommand() const;
  // Ramps the joint velocities to zero at stop_deceleration_m_s2 and waits for rest; returns
  // the simulated time it took.
  double StopAndSettle();
  void StepArm();
  // Throws ReachInterrupted / ReachOverrun (after braking) if the interrupt asks or the wall-time
  // bound that started at `wall_start` has passed; `r` is the reach so far.
  void CheckInterrupt(ReachResult& r, std::chrono::steady_clock::time_point wall_start, long step);
  ReachResult Rest(ReachResult r);  // brakes, settles and fills the rest fields of r

  Arm& arm_;
  const Table& table_;
  ControllerOptions options_;
  double press_pitch_rad_;
  StepObserver observer_;
  Interrupt interrupt_;
};

}  // namespace notereach::sim
