#pragma once

// The simulated arm (ARCHITECTURE.md §3 "Arm"): a Bullet btMultiBody with three revolute joints
// standing beside the tactile table, and its kinematics.
//
// Frames (all right-handed, z up, metres):
//   R  robot frame: origin on the table surface, under the nominal shoulder axis; x points
//      towards the keyboard. The physics world is expressed in R.
//   B  arm base: the shoulder axis, at ArmGeometry::p_RB_m and yaw_RB_rad in R, at height
//      shoulder_height_m above the table.
//   F  fingertip: the centre of the fingertip sphere; its x-y is where it touches the table.
//
// The chain is SCARA-like: joint 0 (shoulder) and joint 1 (elbow) turn about vertical axes,
// joint 2 (finger pitch) about a horizontal axis at the end of the forearm, perpendicular to it.
// The finger points forwards and down; its pitch motor presses the fingertip onto the table with
// a limited torque, so the tip slides on the surface under contact and Coulomb friction.
//
// Bullet stays behind a pimpl: users of this header need no Bullet include path.

#include <Eigen/Core>
#include <memory>

namespace notereach::sim {

/// Joint-space vector: [shoulder, elbow, finger pitch] in rad (or rad/s, N·m).
using JointVector = Eigen::Vector3d;

/// Number of revolute joints of the arm.
inline constexpr int kNumJoints = 3;

/// Kinematic description of the arm. The design values are DesignGeometry(); a real arm differs
/// from them by a Miscalibration (controller.h), which its controller does not know.
struct ArmGeometry {
  Eigen::Vector2d p_RB_m{0.0, 0.0};  ///< Shoulder axis position in R (x, y). Design: origin.
  double yaw_RB_rad = 0.0;           ///< Yaw of the base in R. Design: 0.
  double shoulder_height_m = 0.051;  ///< Height of the arm plane above the table surface.
  double upper_arm_m = 0.16;         ///< Shoulder axis to elbow axis.
  double forearm_m = 0.12;           ///< Elbow axis to finger pitch axis.
  double finger_m = 0.06;            ///< Finger pitch axis to fingertip sphere centre.
  /// Angle of the finger below the horizontal at pitch encoder 0. Design: 50°.
  double finger_angle_rad = 0.8726646259971648;
  double tip_radius_m = 0.005;  ///< Radius of the fingertip sphere.
  /// Encoder zero offsets. Design: zero. With the transmission error below, the true joint
  /// angle θ and the encoder reading q are related by
  ///   θ = q + offset + a·sin(k·θ + φ)
  /// (the encoders sit on the motor side of the cable/pulley transmission).
  JointVector encoder_offset_rad = JointVector::Zero();
  /// Transmission error amplitude a per joint (eccentric pulleys, gear run-out). Design: zero.
  /// Must satisfy |a·k| ≤ 0.5 so that the encoder reading is monotonic in the joint angle.
  JointVector transmission_error_rad = JointVector::Zero();
  /// Cycles k of the transmission error per joint revolution (pulley ratio).
  JointVector transmission_harmonic{3.0, 3.0, 1.0};
  /// Phase φ of the transmission error per joint.
  JointVector transmission_phase_rad = JointVector::Zero();
  /// +1: elbow turned counter-clockwise (seen from above) from the upper arm; −1: clockwise.
  int elbow_sign = 1;
};

/// The arm as designed (the controller's nominal model).
ArmGeometry DesignGeometry();

/// True joint angle θ of joint `joint` for encoder reading q (solves θ = q + offset + a·sin(kθ+φ)).
double JointAngle(const ArmGeometry& geometry, int joint, double q_rad);
/// Encoder reading q for true joint angle θ: q = θ − offset − a·sin(kθ+φ).
double EncoderReading(const ArmGeometry& geometry, int joint, double theta_rad);

/// Forward kinematics: the fingertip sphere centre p_RF (3-D, in R) for encoder readings q.
Eigen::Vector3d FingertipPosition(const ArmGeometry& geometry, const JointVector& q_rad);

/// The fingertip's point on the table: the x-y of FingertipPosition().
Eigen::Vector2d FingertipOnTable(const ArmGeometry& geometry, const JointVector& q_rad);

/// Radial range [min, max] (distance from the shoulder axis, m) that the fingertip reaches with
/// the finger pitch encoder at `q_pitch_rad`.
Eigen::Vector2d ReachRange(const ArmGeometry& geometry, double q_pitch_rad);

/// True if p_RF (x-y in R) lies at least `margin_m` inside ReachRange().
bool IsReachable(const ArmGeometry& geometry, const Eigen::Vector2d& p_RF, double q_pitch_rad,
                 double margin_m = 0.0);

/// The point moved radially (about the shoulder axis) to lie `margin_m` inside ReachRange().
/// Points already inside are returned unchanged.
Eigen::Vector2d ClampToReach(const ArmGeometry& geometry, const Eigen::Vector2d& p_RF,
                             double q_pitch_rad, double margin_m);

/// Inverse kinematics in the table plane: the shoulder and elbow encoder readings that put the
/// fingertip at p_RF (x-y in R) with the pitch encoder held at `q_pitch_rad`, on the elbow side
/// given by geometry.elbow_sign. The returned vector's pitch entry is `q_pitch_rad`, so
/// FingertipOnTable(geometry, SolveIk(geometry, p, q)) == p up to rounding.
/// The shoulder angle is the one within ±π of `q_shoulder_near_rad` (continuity along a path).
/// Throws std::invalid_argument if p_RF is not finite or lies outside ReachRange() (the message
/// gives the point, its distance from the shoulder and the range); use ClampToReach() first to
/// get a clamped result instead.
JointVector SolveIk(const ArmGeometry& geometry, const Eigen::Vector2d& p_RF, double q_pitch_rad,
                    double q_shoulder_near_rad = 0.0);

/// Pitch encoder reading at which the fingertip sphere would sink `depth_m` below the table
/// surface (depth 0: just touching). Throws std::invalid_argument if the finger cannot reach.
double PitchForDepth(const ArmGeometry& geometry, double depth_m);

/// How one joint's motor turns a command into torque. Each step, from the encoders:
///   τ = clamp(kp·(q* − q)·[position mode] + kd·(q̇* − q̇), −τ_max, τ_max)
/// The motor is a torque-limited PD servo; in velocity mode (hold_position false) it is a
/// torque-limited damper towards q̇*, which is how the controller stops the arm.
struct MotorGains {
  double kp_Nm_per_rad;
  double kd_Nms_per_rad;
  double max_torque_Nm;
};

/// Physical parameters of the simulated arm and table top. Defaults give the behaviour the
/// acceptance of issue 3 relies on; changing them changes the error statistics.
struct ArmOptions {
  /// True geometry of the simulated arm. Default: the design (no miscalibration).
  ArmGeometry geometry = DesignGeometry();
  /// Fixed physics step. 500 Hz: stable contact for the light finger; 240 Hz lets the pressed
  /// finger chatter. Smaller steps cost proportionally more wall time.
  double time_step_s = 1.0 / 500.0;
  double gravity_m_s2 = 9.81;
  JointVector link_mass_kg{0.6, 0.35, 0.02};  ///< Upper arm, forearm, finger (mass at the tip).
  /// Per-joint motors. Shoulder and elbow limits make reaches faster than ≈0.6 s saturate;
  /// the pitch motor's limit sets the pressing force (≈ max_torque / horizontal finger reach).
  MotorGains shoulder{40.0, 1.2, 0.35};
  MotorGains elbow{15.0, 0.34, 0.2};
  MotorGains pitch{2.0, 0.004, 0.04};
  JointVector joint_damping_Nms{0.01, 0.005, 0.0};  ///< Viscous friction in the joints.
  /// Coulomb friction coefficient between fingertip and table (Bullet combines fingertip and
  /// table as a product; the table's is 1).
  double tip_friction = 0.4;
  int solver_iterations = 20;  ///< Bullet constraint solver iterations per step.
  /// Initial encoder readings. Default: a folded pose above the middle of the design keyboard,
  /// with the finger pitched down to the table.
  JointVector initial_q_rad{-1.04, 2.09, 0.0};
};

/// Command held by the motors until the next SetCommand().
struct JointCommand {
  JointVector position_rad = JointVector::Zero();    ///< q* (encoder reading).
  JointVector velocity_rad_s = JointVector::Zero();  ///< q̇*.
  /// Per joint: true = position servo (PD), false = velocity damper (kp ignored).
  Eigen::Vector3i hold_position = Eigen::Vector3i::Ones();
};

/// The arm and the table top in a headless Bullet btMultiBodyDynamicsWorld, stepped at a fixed
/// time step. Deterministic: the same options and the same command sequence give bit-identical
/// states on the same binary. Not thread-safe; one Arm per thread.
class Arm {
 public:
  /// Builds the world and lets the finger settle onto the table under its pitch motor (holding
  /// initial_q_rad). Throws std::invalid_argument on non-positive masses, gains, time step, or a
  /// geometry whose finger cannot touch the table.
  explicit Arm(ArmOptions options = {});
  ~Arm();
  Arm(const Arm&) = delete;
  Arm& operator=(const Arm&) = delete;

  const ArmOptions& options() const;
  double time_step_s() const;
  /// Simulated time since construction.
  double time_s() const;

  /// Sets what the motors track from the next Step() on. Throws std::invalid_argument on
  /// non-finite entries.
  void SetCommand(const JointCommand& command);
  const JointCommand& command() const;
  /// Advances the simulation by one time step.
  void Step();

  /// Encoder readings q (rad): EncoderReading() of the true joint angles.
  JointVector joint_positions() const;
  /// Encoder velocities q̇ (rad/s).
  JointVector joint_velocities() const;
  /// Motor torques applied during the last step (after the torque limit).
  JointVector motor_torques() const;

  /// Ground truth: the fingertip sphere centre in R, from the physics state.
  Eigen::Vector3d p_RF() const;
  /// Ground truth: fingertip velocity in R.
  Eigen::Vector3d v_RF() const;
  /// True if Bullet has a contact between the fingertip and the table.
  bool fingertip_in_contact() const;
  /// Normal force of the fingertip on the table in the last step (N), 0 when not in contact.
  double normal_force_N() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace notereach::sim
