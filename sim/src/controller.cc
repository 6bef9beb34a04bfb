#include "notereach/sim/controller.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>
#include "internal.h"

namespace notereach::sim {
namespace {

using internal::Fmt;

}  // namespace

double MinimumJerk(double tau) {
  const double t = std::clamp(tau, 0.0, 1.0);
  return t * t * t * (10.0 + t * (-15.0 + 6.0 * t));
}

double MinimumJerkVelocity(double tau) {
  if (!(tau > 0.0 && tau < 1.0)) return 0.0;
  const double u = tau * (1.0 - tau);
  return 30.0 * u * u;
}

double MinimumJerkAcceleration(double tau) {
  if (!(tau > 0.0 && tau < 1.0)) return 0.0;
  return 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau);
}

Miscalibration DrawMiscalibration(const MiscalibrationScale& s, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Miscalibration m;
  m.upper_arm_m = s.link_length_m * n(rng);
  m.forearm_m = s.link_length_m * n(rng);
  m.finger_m = 0.25 * s.link_length_m * n(rng);
  m.shoulder_height_m = s.shoulder_height_m * n(rng);
  const double bx = n(rng);
  const double by = n(rng);
  m.base_offset_m = s.base_offset_m * Eigen::Vector2d(bx, by);
  m.base_yaw_rad = s.base_yaw_rad * n(rng);
  const double o0 = n(rng);
  const double o1 = n(rng);
  const double o2 = n(rng);
  m.encoder_offset_rad = s.encoder_offset_rad * JointVector(o0, o1, 0.2 * o2);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 2; ++i) {
    const double amplitude = s.transmission_error_rad * (0.75 + 0.25 * u(rng));
    const double sign = u(rng) < 0.5 ? -1.0 : 1.0;
    m.transmission_error_rad[i] = sign * amplitude;
    m.transmission_phase_rad[i] = 2.0 * std::numbers::pi * u(rng);
  }
  return m;
}

ArmGeometry ApplyMiscalibration(const ArmGeometry& nominal, const Miscalibration& e) {
  ArmGeometry g = nominal;
  g.upper_arm_m += e.upper_arm_m;
  g.forearm_m += e.forearm_m;
  g.finger_m += e.finger_m;
  g.shoulder_height_m += e.shoulder_height_m;
  g.p_RB_m += e.base_offset_m;
  g.yaw_RB_rad += e.base_yaw_rad;
  g.encoder_offset_rad += e.encoder_offset_rad;
  g.transmission_error_rad += e.transmission_error_rad;
  g.transmission_phase_rad += e.transmission_phase_rad;
  return g;
}

Controller::Controller(Arm& arm, const Table& table, ControllerOptions options)
    : arm_(arm), table_(table), options_(std::move(options)) {
  const ControllerOptions& o = options_;
  const bool ok = o.min_movement_time_s > 0 && o.min_movement_time_s <= o.comfortable_movement_time_s &&
                  o.comfortable_movement_time_s <= o.max_movement_time_s &&
                  std::isfinite(o.max_movement_time_s) && o.waypoint_period_s > 0 &&
                  o.done_tolerance_m > 0 && o.timeout_extra_s >= 0 && o.max_settle_s >= 0 && o.stop_deceleration_m_s2 > 0 &&
                  o.max_stop_s > 0 && std::isfinite(o.max_stop_s) && o.max_wall_s >= 0 &&
                  o.rest_joint_speed_rad_s > 0 && o.reach_margin_m >= 0 &&
                  std::isfinite(o.press_depth_m);
  if (!ok) {
    std::ostringstream msg;
    msg << "Controller: inconsistent options (movement times min " << o.min_movement_time_s
        << " ≤ comfortable " << o.comfortable_movement_time_s << " ≤ max "
        << o.max_movement_time_s << " s; way-point period " << o.waypoint_period_s
        << " s, tolerance " << o.done_tolerance_m << " m must be positive)";
    throw std::invalid_argument(msg.str());
  }
  press_pitch_rad_ = PitchForDepth(o.nominal, o.press_depth_m);
}

Eigen::Vector2d Controller::EstimateFingertip() const {
  return FingertipOnTable(options_.nominal, arm_.joint_positions());
}

bool Controller::Accepts(const Eigen::Vector2d& p_RG) const {
  return p_RG.allFinite() && table_.OnSurface(p_RG) &&
         IsReachable(options_.nominal, p_RG, arm_.joint_positions()[2], options_.reach_margin_m);
}

void Controller::Validate(const Eigen::Vector2d& p_RG, double T) const {
  const ControllerOptions& o = options_;
  if (!p_RG.allFinite()) {
    throw std::invalid_argument("Controller::Reach: goal " + Fmt(p_RG) + " is not finite");
  }
  if (!std::isfinite(T) || !(T > 0) || T < o.min_movement_time_s || T > o.max_movement_time_s) {
    std::ostringstream msg;
    msg << "Controller::Reach: movement time " << T << " s outside the allowed ["
        << o.min_movement_time_s << ", " << o.max_movement_time_s << "] s";
    throw std::invalid_argument(msg.str());
  }
  if (!table_.OnSurface(p_RG)) {
    throw std::invalid_argument("Controller::Reach: goal " + Fmt(p_RG) + " (R) = " +
                                Fmt(table_.ToKeyboard(p_RG)) + " (K) is off the table");
  }
  const double q_pitch = arm_.joint_positions()[2];
  if (!IsReachable(o.nominal, p_RG, q_pitch, o.reach_margin_m)) {
    const Eigen::Vector2d range = ReachRange(o.nominal, q_pitch);
    std::ostringstream msg;
    msg << "Controller::Reach: goal " << Fmt(p_RG) << " is "
        << (p_RG - o.nominal.p_RB_m).norm() << " m from the shoulder, outside the reach ["
        << range[0] + o.reach_margin_m << ", " << range[1] - o.reach_margin_m << "] m";
    throw std::invalid_argument(msg.str());
  }
}

JointCommand Controller::StopCommand() const {
  JointCommand stop;
  stop.position_rad = arm_.joint_positions();
  stop.position_rad[2] = press_pitch_rad_;
  stop.velocity_rad_s.setZero();
  stop.hold_position = Eigen::Vector3i(1, 1, 1);
  return stop;
}

void Controller::StepArm() {
  arm_.Step();
  if (observer_) observer_(arm_.time_s(), arm_.p_RF().head<2>());
}

double Controller::StopAndSettle() {
  const ControllerOptions& o = options_;
  const double dt = arm_.time_step_s();
  const JointVector q_s = arm_.joint_positions();
  JointVector v_s = arm_.joint_velocities();
  v_s[2] = 0;
  // Fingertip speed from the nominal Jacobian (central differences along v_s).
  const double h = 1e-6;
  const Eigen::Vector2d v_tip = (FingertipOnTable(o.nominal, q_s + h * v_s) -
                                 FingertipOnTable(o.nominal, q_s - h * v_s)) /
                                (2.0 * h);
  // Bounded whatever the physics reports: a NaN or huge speed must not stretch the ramp forever.
  const double ramp_s = v_tip.norm() / o.stop_deceleration_m_s2;
  const double t_stop = std::isfinite(ramp_s) ? std::clamp(ramp_s, dt, std::max(o.max_stop_s, dt)) : dt;
  JointCommand cmd;
  cmd.hold_position = Eigen::Vector3i(1, 1, 1);
  double t = 0;
  for (;;) {
    const double tr = std::min(t, t_stop);
    cmd.position_rad = q_s + v_s * (tr - tr * tr / (2.0 * t_stop));
    cmd.velocity_rad_s = v_s * (1.0 - tr / t_stop);
    cmd.position_rad[2] = press_pitch_rad_;
    arm_.SetCommand(cmd);
    StepArm();
    t += dt;
    if (t >= t_stop) {
      const JointVector qd = arm_.joint_velocities();
      const bool rest = std::abs(qd[0]) < o.rest_joint_speed_rad_s &&
                        std::abs(qd[1]) < o.rest_joint_speed_rad_s;
      if (rest || t >= t_stop + o.max_settle_s) break;
    }
  }
  return t;
}

ReachResult Controller::Reach(const Eigen::Vector2d& p_RG, double T, std::mt19937_64& rng) {
  Validate(p_RG, T);
  const ControllerOptions& o = options_;
  const double dt = arm_.time_step_s();

  ReachResult r;
  r.p_RG = p_RG;
  r.movement_time_s = T;
  const JointVector q0 = arm_.joint_positions();
  const double q_pitch = q0[2];  // the finger rests on the table; IK keeps this pitch
  r.p_RF_start_estimate = FingertipOnTable(o.nominal, q0);
  r.p_RF_start = arm_.p_RF().head<2>();

  // Way-points along the minimum-jerk path, solved on the nominal model.
  const int n = std::max(1, static_cast<int>(std::ceil(T / o.waypoint_period_s - 1e-9)));
  std::vector<JointVector> waypoints(static_cast<std::size_t>(n) + 1);
  double q_near = q0[0];
  for (int k = 0; k <= n; ++k) {
    const double s = MinimumJerk(static_cast<double>(k) / n);
    const Eigen::Vector2d p = r.p_RF_start_estimate + s * (p_RG - r.p_RF_start_estimate);
    JointVector q = SolveIk(o.nominal, ClampToReach(o.nominal, p, q_pitch, o.reach_margin_m),
                            q_pitch, q_near);
    q[2] = press_pitch_rad_;
    q_near = q[0];
    waypoints[static_cast<std::size_t>(k)] = q;
  }
  const double segment_s = T / n;

  // Track the way-points until the estimate is within tolerance or the timeout passes.
  JointCommand cmd;
  cmd.hold_position.setOnes();
  const double timeout_s = T + o.timeout_extra_s;
  const auto wall_start = std::chrono::steady_clock::now();
  double t = 0;
  for (long step = 1;; ++step) {
    const double seg = std::min(t / segment_s, static_cast<double>(n));
    const int k = std::min(static_cast<int>(seg), n - 1);
    const double frac = std::min(seg - k, 1.0);
    const JointVector& a = waypoints[static_cast<std::size_t>(k)];
    const JointVector& b = waypoints[static_cast<std::size_t>(k) + 1];
    cmd.position_rad = a + frac * (b - a);
    cmd.velocity_rad_s = t < T ? JointVector((b - a) / segment_s) : JointVector::Zero();
    cmd.velocity_rad_s[2] = 0;
    arm_.SetCommand(cmd);
    StepArm();
    t += dt;
    r.time_to_tolerance_s = t;
    CheckInterrupt(r, wall_start, step);
    if ((EstimateFingertip() - p_RG).norm() <= o.done_tolerance_m) break;
    if (t >= timeout_s) {
      r.timed_out = true;
      break;
    }
  }
  r.time_to_tolerance_s = t;
  r = Rest(r);
  r.p_KT = table_.Touch(r.p_RF, rng);
  return r;
}

ReachResult Controller::Rest(ReachResult r) {
  r.settle_time_s = StopAndSettle();
  r.time_to_done_s = r.time_to_tolerance_s + r.settle_time_s;
  r.p_RF_estimate = EstimateFingertip();
  r.p_RF = arm_.p_RF().head<2>();
  r.p_KF = table_.ToKeyboard(r.p_RF);
  r.p_KO = table_.ObjectPosition(r.p_RF);
  r.p_KT = r.p_KO;  // no touch noise drawn: an interrupted reach leaves the generator alone
  return r;
}

void Controller::CheckInterrupt(ReachResult& r, std::chrono::steady_clock::time_point wall_start, long step) {
  if (interrupt_ && interrupt_()) {
    r.timed_out = true;
    throw ReachInterrupted(Rest(r));
  }
  // The clock is read every 64 steps (64 ms of simulated time): cheap, and fine enough.
  if (options_.max_wall_s > 0 && step % 64 == 0) {
    const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    if (wall_s > options_.max_wall_s) {
      std::ostringstream msg;
      msg << "Controller: the reach ran " << wall_s << " s of wall time (bound " << options_.max_wall_s << " s) after "
          << r.time_to_tolerance_s << " s of simulated time";
      r.timed_out = true;
      throw ReachOverrun(msg.str(), Rest(r));
    }
  }
}

void Controller::Wait(double duration_s) {
  if (!(duration_s >= 0) || !std::isfinite(duration_s)) {
    throw std::invalid_argument("Controller::Wait: duration " + std::to_string(duration_s) +
                                " s must be finite and non-negative");
  }
  arm_.SetCommand(StopCommand());
  const auto steps = static_cast<long>(std::floor(duration_s / arm_.time_step_s() + 1e-9));
  const auto wall_start = std::chrono::steady_clock::now();
  ReachResult r;
  for (long i = 0; i < steps; ++i) {
    StepArm();
    r.time_to_tolerance_s = static_cast<double>(i + 1) * arm_.time_step_s();
    CheckInterrupt(r, wall_start, i + 1);
  }
}

}  // namespace notereach::sim
