#include "notereach/sim/arm.h"

#include <btBulletCollisionCommon.h>
#include <btBulletDynamicsCommon.h>

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include "internal.h"

namespace notereach::sim {
namespace {

btScalar S(double v) { return static_cast<btScalar>(v); }
btVector3 V(double x, double y, double z) { return btVector3(S(x), S(y), S(z)); }
Eigen::Vector3d E(const btVector3& v) {
  return {static_cast<double>(v.x()), static_cast<double>(v.y()), static_cast<double>(v.z())};
}

Eigen::Vector2d Unit(double angle_rad) { return {std::cos(angle_rad), std::sin(angle_rad)}; }

Eigen::Vector2d RotateYaw(double yaw_rad, const Eigen::Vector2d& v) {
  const double c = std::cos(yaw_rad);
  const double s = std::sin(yaw_rad);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

// Horizontal reach of the forearm plus finger for a pitch encoder reading.
double EffectiveForearm(const ArmGeometry& g, double q_pitch_rad) {
  const double phi = g.finger_angle_rad + JointAngle(g, 2, q_pitch_rad);
  return g.forearm_m + g.finger_m * std::cos(phi);
}

void CheckTransmission(const ArmGeometry& g) {
  for (int i = 0; i < kNumJoints; ++i) {
    const double ak = g.transmission_error_rad[i] * g.transmission_harmonic[i];
    if (!(std::abs(ak) <= 0.5) || !std::isfinite(g.transmission_phase_rad[i])) {
      throw std::invalid_argument("ArmGeometry: transmission error of joint " + std::to_string(i) +
                                  " needs |a·k| ≤ 0.5, got " + std::to_string(ak));
    }
  }
}

using internal::Fmt;

void RequirePositive(double v, const char* what) {
  if (!(v > 0) || !std::isfinite(v)) {
    throw std::invalid_argument(std::string("Arm: ") + what + " must be positive and finite, got " +
                                std::to_string(v));
  }
}

// Rod-like link inertia about its centre of mass (x along the rod).
btVector3 RodInertia(double mass_kg, double length_m, double radius_m) {
  const double axial = 0.5 * mass_kg * radius_m * radius_m;
  const double transverse = mass_kg * (3.0 * radius_m * radius_m + length_m * length_m) / 12.0;
  return V(axial, transverse, transverse);
}

}  // namespace

ArmGeometry DesignGeometry() { return ArmGeometry{}; }

double EncoderReading(const ArmGeometry& g, int i, double theta) {
  const auto j = static_cast<Eigen::Index>(i);
  return theta - g.encoder_offset_rad[j] -
         g.transmission_error_rad[j] *
             std::sin(g.transmission_harmonic[j] * theta + g.transmission_phase_rad[j]);
}

double JointAngle(const ArmGeometry& g, int i, double q) {
  const auto j = static_cast<Eigen::Index>(i);
  const double a = g.transmission_error_rad[j];
  const double target = q + g.encoder_offset_rad[j];
  if (a == 0.0) return target;
  // Newton on f(θ) = θ − a·sin(kθ + φ) − target; f' = 1 − a·k·cos(...) ≥ 1/2.
  const double k = g.transmission_harmonic[j];
  const double ph = g.transmission_phase_rad[j];
  double theta = target;
  for (int it = 0; it < 50; ++it) {
    const double f = theta - a * std::sin(k * theta + ph) - target;
    const double step = f / (1.0 - a * k * std::cos(k * theta + ph));
    theta -= step;
    if (std::abs(step) < 1e-15) break;
  }
  return theta;
}

Eigen::Vector3d FingertipPosition(const ArmGeometry& g, const JointVector& q) {
  const double th1 = JointAngle(g, 0, q[0]);
  const double th12 = th1 + JointAngle(g, 1, q[1]);
  const double phi = g.finger_angle_rad + JointAngle(g, 2, q[2]);
  const Eigen::Vector2d p_B =
      g.upper_arm_m * Unit(th1) + (g.forearm_m + g.finger_m * std::cos(phi)) * Unit(th12);
  const Eigen::Vector2d p_R = g.p_RB_m + RotateYaw(g.yaw_RB_rad, p_B);
  return {p_R.x(), p_R.y(), g.shoulder_height_m - g.finger_m * std::sin(phi)};
}

Eigen::Vector2d FingertipOnTable(const ArmGeometry& g, const JointVector& q) {
  return FingertipPosition(g, q).head<2>();
}

Eigen::Vector2d ReachRange(const ArmGeometry& g, double q_pitch_rad) {
  const double l2 = EffectiveForearm(g, q_pitch_rad);
  return {std::abs(g.upper_arm_m - l2), g.upper_arm_m + l2};
}

bool IsReachable(const ArmGeometry& g, const Eigen::Vector2d& p_RF, double q_pitch_rad,
                 double margin_m) {
  if (!p_RF.allFinite()) return false;
  const Eigen::Vector2d range = ReachRange(g, q_pitch_rad);
  const double r = (p_RF - g.p_RB_m).norm();
  return r >= range[0] + margin_m && r <= range[1] - margin_m;
}

Eigen::Vector2d ClampToReach(const ArmGeometry& g, const Eigen::Vector2d& p_RF, double q_pitch_rad,
                             double margin_m) {
  if (!p_RF.allFinite()) {
    throw std::invalid_argument("ClampToReach: point " + Fmt(p_RF) + " is not finite");
  }
  const Eigen::Vector2d range = ReachRange(g, q_pitch_rad);
  const double lo = range[0] + margin_m;
  const double hi = range[1] - margin_m;
  if (!(lo < hi)) throw std::invalid_argument("ClampToReach: margin larger than the reach range");
  const Eigen::Vector2d d = p_RF - g.p_RB_m;
  const double r = d.norm();
  if (r >= lo && r <= hi) return p_RF;
  // A point on the shoulder axis has no direction: push it out along the base's x axis.
  const Eigen::Vector2d dir = r > 0 ? Eigen::Vector2d(d / r) : RotateYaw(g.yaw_RB_rad, {1.0, 0.0});
  return g.p_RB_m + std::clamp(r, lo, hi) * dir;
}

JointVector SolveIk(const ArmGeometry& g, const Eigen::Vector2d& p_RF, double q_pitch_rad,
                    double q_shoulder_near_rad) {
  if (!p_RF.allFinite() || !std::isfinite(q_pitch_rad) || !std::isfinite(q_shoulder_near_rad)) {
    throw std::invalid_argument("SolveIk: target " + Fmt(p_RF) + " or pitch " +
                                std::to_string(q_pitch_rad) + " is not finite");
  }
  const double l1 = g.upper_arm_m;
  const double l2 = EffectiveForearm(g, q_pitch_rad);
  const Eigen::Vector2d p_B = RotateYaw(-g.yaw_RB_rad, p_RF - g.p_RB_m);
  const double r2 = p_B.squaredNorm();
  const double r = std::sqrt(r2);
  const Eigen::Vector2d range = ReachRange(g, q_pitch_rad);
  if (r < range[0] || r > range[1]) {
    std::ostringstream msg;
    msg << "SolveIk: target " << Fmt(p_RF) << " lies " << r << " m from the shoulder, outside the"
        << " reach range [" << range[0] << ", " << range[1] << "] m";
    throw std::invalid_argument(msg.str());
  }
  const double c2 = std::clamp((r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0);
  const double th2 = (g.elbow_sign >= 0 ? 1.0 : -1.0) * std::acos(c2);
  double th1 = std::atan2(p_B.y(), p_B.x()) -
               std::atan2(l2 * std::sin(th2), l1 + l2 * std::cos(th2));
  // Shoulder angle within ±π of the reference, for continuity along a path.
  const double two_pi = 2.0 * std::numbers::pi;
  const double q1_raw = EncoderReading(g, 0, th1);
  th1 -= two_pi * std::round((q1_raw - q_shoulder_near_rad) / two_pi);
  return {EncoderReading(g, 0, th1), EncoderReading(g, 1, th2), q_pitch_rad};
}

double PitchForDepth(const ArmGeometry& g, double depth_m) {
  // Tip centre height h − Lf·sin φ must equal r_tip − depth.
  const double s = (g.shoulder_height_m - g.tip_radius_m + depth_m) / g.finger_m;
  if (!(s > -1.0 && s < 1.0) || !std::isfinite(s)) {
    throw std::invalid_argument("PitchForDepth: the finger cannot reach depth " +
                                std::to_string(depth_m) + " m below the table");
  }
  return EncoderReading(g, 2, std::asin(s) - g.finger_angle_rad);
}

// ---------------------------------------------------------------------------------------------

struct Arm::Impl {
  ArmOptions options;
  JointCommand command;
  double time_s = 0;
  JointVector torques = JointVector::Zero();
  Eigen::Vector3d p_RF = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_RF = Eigen::Vector3d::Zero();
  double normal_force_N = 0;
  bool in_contact = false;

  // Bullet objects, destroyed in reverse order of construction by the destructor below.
  btDefaultCollisionConfiguration collision_config;
  btCollisionDispatcher dispatcher{&collision_config};
  btDbvtBroadphase broadphase;
  btMultiBodyConstraintSolver solver;
  btMultiBodyDynamicsWorld world{&dispatcher, &broadphase, &solver, &collision_config};
  btBoxShape table_shape{btVector3(S(1.0), S(1.0), S(0.05))};
  btSphereShape tip_shape{S(0.005)};
  std::unique_ptr<btRigidBody> table;
  std::unique_ptr<btMultiBody> body;
  std::unique_ptr<btMultiBodyLinkCollider> tip_collider;

  explicit Impl(ArmOptions o);
  ~Impl();
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  void Step();
  double EncoderVelocity(int i) const;
  void UpdateMeasurements(const Eigen::Vector3d& previous_p_RF);
};

Arm::Impl::Impl(ArmOptions o) : options(std::move(o)), tip_shape(S(options.geometry.tip_radius_m)) {
  const ArmOptions& op = options;
  const ArmGeometry& g = op.geometry;
  RequirePositive(op.time_step_s, "time_step_s");
  for (int i = 0; i < kNumJoints; ++i) RequirePositive(op.link_mass_kg[i], "link_mass_kg");
  for (const MotorGains* m : {&op.shoulder, &op.elbow, &op.pitch}) {
    RequirePositive(m->max_torque_Nm, "max_torque_Nm");
    if (!(m->kp_Nm_per_rad >= 0) || !(m->kd_Nms_per_rad >= 0)) {
      throw std::invalid_argument("Arm: motor gains must be non-negative");
    }
  }
  RequirePositive(g.upper_arm_m, "upper_arm_m");
  RequirePositive(g.forearm_m, "forearm_m");
  RequirePositive(g.finger_m, "finger_m");
  RequirePositive(g.tip_radius_m, "tip_radius_m");
  RequirePositive(g.shoulder_height_m, "shoulder_height_m");
  if (!(op.tip_friction >= 0) || op.solver_iterations < 1 || !op.initial_q_rad.allFinite()) {
    throw std::invalid_argument("Arm: tip_friction, solver_iterations or initial_q_rad invalid");
  }
  CheckTransmission(g);
  (void)PitchForDepth(g, 0.0);  // Throws if the finger cannot touch the table.

  world.setGravity(V(0, 0, -op.gravity_m_s2));
  world.getSolverInfo().m_numIterations = op.solver_iterations;

  // Table top: a static box whose upper face is the plane z = 0 of R.
  {
    btTransform tr;
    tr.setIdentity();
    tr.setOrigin(V(0, 0, -0.05));
    btRigidBody::btRigidBodyConstructionInfo info(S(0), nullptr, &table_shape);
    info.m_startWorldTransform = tr;
    table = std::make_unique<btRigidBody>(info);
    table->setFriction(S(1.0));
    table->setRollingFriction(S(0));
    world.addRigidBody(table.get());
  }

  // Articulated arm with a fixed base at the shoulder.
  body = std::make_unique<btMultiBody>(kNumJoints, S(1.0), V(0.01, 0.01, 0.01), /*fixedBase=*/true,
                                       /*canSleep=*/false);
  {
    btTransform base;
    base.setIdentity();
    base.setOrigin(V(g.p_RB_m.x(), g.p_RB_m.y(), g.shoulder_height_m));
    base.setRotation(btQuaternion(btVector3(0, 0, 1), S(g.yaw_RB_rad)));
    body->setBaseWorldTransform(base);
  }
  const double link_radius = 0.012;
  const btQuaternion identity = btQuaternion::getIdentity();
  body->setupRevolute(0, S(op.link_mass_kg[0]),
                      RodInertia(op.link_mass_kg[0], g.upper_arm_m, link_radius), -1, identity,
                      V(0, 0, 1), V(0, 0, 0), V(0.5 * g.upper_arm_m, 0, 0), true);
  body->setupRevolute(1, S(op.link_mass_kg[1]),
                      RodInertia(op.link_mass_kg[1], g.forearm_m, link_radius), 0, identity,
                      V(0, 0, 1), V(0.5 * g.upper_arm_m, 0, 0), V(0.5 * g.forearm_m, 0, 0), true);
  // Finger: its mass sits in the tip sphere; the link frame is the forearm's at pitch 0, and
  // the pitch axis is the forearm's y axis (positive pitch turns the finger down).
  const double tip_inertia = 0.4 * op.link_mass_kg[2] * g.tip_radius_m * g.tip_radius_m;
  body->setupRevolute(2, S(op.link_mass_kg[2]), V(tip_inertia, tip_inertia, tip_inertia), 1,
                      identity, V(0, 1, 0), V(0.5 * g.forearm_m, 0, 0),
                      V(g.finger_m * std::cos(g.finger_angle_rad), 0,
                        -g.finger_m * std::sin(g.finger_angle_rad)),
                      true);
  body->finalizeMultiDof();
  body->setLinearDamping(S(0));
  body->setAngularDamping(S(0));
  body->setHasSelfCollision(false);
  for (int i = 0; i < kNumJoints; ++i) {
    body->setJointPos(i, S(JointAngle(g, i, op.initial_q_rad[i])));
    body->setJointVel(i, S(0));
  }
  world.addMultiBody(body.get());

  // Only the fingertip collides (the links pass above the table).
  tip_collider = std::make_unique<btMultiBodyLinkCollider>(body.get(), 2);
  tip_collider->setCollisionShape(&tip_shape);
  tip_collider->setFriction(S(op.tip_friction));
  tip_collider->setRollingFriction(S(0));
  tip_collider->setActivationState(DISABLE_DEACTIVATION);
  world.addCollisionObject(tip_collider.get(), btBroadphaseProxy::DefaultFilter,
                           btBroadphaseProxy::AllFilter);
  body->getLink(2).m_collider = tip_collider.get();

  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;
  body->forwardKinematics(scratch_q, scratch_m);
  body->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);
  p_RF = E(body->localPosToWorld(2, btVector3(0, 0, 0)));

  command.position_rad = op.initial_q_rad;
  command.velocity_rad_s.setZero();
  command.hold_position.setOnes();
}

Arm::Impl::~Impl() {
  world.removeCollisionObject(tip_collider.get());
  world.removeMultiBody(body.get());
  world.removeRigidBody(table.get());
}

double Arm::Impl::EncoderVelocity(int i) const {
  const ArmGeometry& g = options.geometry;
  const auto j = static_cast<Eigen::Index>(i);
  const double theta = static_cast<double>(body->getJointPos(i));
  const double dq_dtheta =
      1.0 - g.transmission_error_rad[j] * g.transmission_harmonic[j] *
                std::cos(g.transmission_harmonic[j] * theta + g.transmission_phase_rad[j]);
  return dq_dtheta * static_cast<double>(body->getJointVel(i));
}

void Arm::Impl::Step() {
  const MotorGains* gains[kNumJoints] = {&options.shoulder, &options.elbow, &options.pitch};
  body->clearForcesAndTorques();
  for (int i = 0; i < kNumJoints; ++i) {
    const double q = EncoderReading(options.geometry, i, static_cast<double>(body->getJointPos(i)));
    const double qd = EncoderVelocity(i);
    double tau = gains[i]->kd_Nms_per_rad * (command.velocity_rad_s[i] - qd);
    if (command.hold_position[i] != 0) tau += gains[i]->kp_Nm_per_rad * (command.position_rad[i] - q);
    tau = std::clamp(tau, -gains[i]->max_torque_Nm, gains[i]->max_torque_Nm);
    torques[i] = tau;
    body->addJointTorque(i, S(tau - options.joint_damping_Nms[i] * qd));
  }
  const Eigen::Vector3d previous = p_RF;
  world.stepSimulation(S(options.time_step_s), 0, S(options.time_step_s));
  time_s += options.time_step_s;
  UpdateMeasurements(previous);
}

void Arm::Impl::UpdateMeasurements(const Eigen::Vector3d& previous_p_RF) {
  p_RF = E(body->localPosToWorld(2, btVector3(0, 0, 0)));
  v_RF = (p_RF - previous_p_RF) / options.time_step_s;
  in_contact = false;
  normal_force_N = 0;
  const int n = dispatcher.getNumManifolds();
  for (int m = 0; m < n; ++m) {
    const btPersistentManifold* manifold = dispatcher.getManifoldByIndexInternal(m);
    if (manifold->getBody0() != tip_collider.get() && manifold->getBody1() != tip_collider.get()) {
      continue;
    }
    for (int c = 0; c < manifold->getNumContacts(); ++c) {
      const btManifoldPoint& pt = manifold->getContactPoint(c);
      if (pt.getDistance() <= S(1e-4)) {
        in_contact = true;
        normal_force_N += static_cast<double>(pt.getAppliedImpulse()) / options.time_step_s;
      }
    }
  }
}

Arm::Arm(ArmOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  // Let the finger come down onto the table under its pitch motor before anyone commands it.
  JointCommand settle;
  settle.position_rad = impl_->options.initial_q_rad;
  settle.position_rad[2] = PitchForDepth(impl_->options.geometry, 0.004);
  impl_->command = settle;
  for (int i = 0; i < 100; ++i) impl_->Step();
  impl_->time_s = 0;
}

Arm::~Arm() = default;

const ArmOptions& Arm::options() const { return impl_->options; }
double Arm::time_step_s() const { return impl_->options.time_step_s; }
double Arm::time_s() const { return impl_->time_s; }

void Arm::SetCommand(const JointCommand& command) {
  if (!command.position_rad.allFinite() || !command.velocity_rad_s.allFinite()) {
    throw std::invalid_argument("Arm::SetCommand: non-finite joint command");
  }
  impl_->command = command;
}

const JointCommand& Arm::command() const { return impl_->command; }
void Arm::Step() { impl_->Step(); }

JointVector Arm::joint_positions() const {
  JointVector q;
  for (int i = 0; i < kNumJoints; ++i) {
    q[i] = EncoderReading(impl_->options.geometry, i, static_cast<double>(impl_->body->getJointPos(i)));
  }
  return q;
}

JointVector Arm::joint_velocities() const {
  JointVector qd;
  for (int i = 0; i < kNumJoints; ++i) qd[i] = impl_->EncoderVelocity(i);
  return qd;
}

JointVector Arm::motor_torques() const { return impl_->torques; }
Eigen::Vector3d Arm::p_RF() const { return impl_->p_RF; }
Eigen::Vector3d Arm::v_RF() const { return impl_->v_RF; }
bool Arm::fingertip_in_contact() const { return impl_->in_contact; }
double Arm::normal_force_N() const { return impl_->normal_force_N; }

}  // namespace notereach::sim
