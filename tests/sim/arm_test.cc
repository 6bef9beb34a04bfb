#include "notereach/sim/arm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "notereach/sim/controller.h"
#include "notereach/sim/table.h"

namespace notereach::sim {
namespace {

// A miscalibrated geometry with every kind of error, for kinematic round trips.
ArmGeometry PerturbedGeometry() {
  Miscalibration m;
  m.upper_arm_m = 0.004;
  m.forearm_m = -0.003;
  m.finger_m = 0.001;
  m.shoulder_height_m = 0.0008;
  m.base_offset_m = {0.003, -0.002};
  m.base_yaw_rad = 0.006;
  m.encoder_offset_rad = {0.03, -0.02, 0.004};
  m.transmission_error_rad = {0.1, -0.11, 0.0};
  m.transmission_phase_rad = {1.0, 4.0, 0.0};
  return ApplyMiscalibration(DesignGeometry(), m);
}

TEST(ArmKinematics, IkThenFkReturnsTargetOverTheKeyboard) {
  const PlanarPose X_RK = DesignTablePose();
  for (const ArmGeometry& g : {DesignGeometry(), PerturbedGeometry()}) {
    const double q_pitch = PitchForDepth(g, 0.0);
    double worst = 0;
    for (int i = -3; i <= 31; ++i) {
      for (int j = -3; j <= 15; ++j) {
        const Eigen::Vector2d p_R = X_RK * Eigen::Vector2d(0.01 * i, 0.01 * j);
        ASSERT_TRUE(IsReachable(g, p_R, q_pitch, 0.005));
        const JointVector q = SolveIk(g, p_R, q_pitch);
        EXPECT_EQ(q[2], q_pitch);
        worst = std::max(worst, (FingertipOnTable(g, q) - p_R).norm());
      }
    }
    EXPECT_LT(worst, 1e-9);
  }
}

TEST(ArmKinematics, IkKeepsTheShoulderNearTheReference) {
  const ArmGeometry g = DesignGeometry();
  const Eigen::Vector2d p_R(0.16, 0.02);
  const JointVector a = SolveIk(g, p_R, 0.0, 0.0);
  const JointVector b = SolveIk(g, p_R, 0.0, a[0] + 2.0 * M_PI);
  EXPECT_NEAR(b[0] - a[0], 2.0 * M_PI, 1e-12);
  EXPECT_LT((FingertipOnTable(g, b) - p_R).norm(), 1e-9);
}

TEST(ArmKinematics, EncoderAndJointAngleAreInverse) {
  const ArmGeometry g = PerturbedGeometry();
  for (int joint = 0; joint < kNumJoints; ++joint) {
    for (double q = -3.0; q <= 3.0; q += 0.37) {
      EXPECT_NEAR(EncoderReading(g, joint, JointAngle(g, joint, q)), q, 1e-12);
    }
  }
}

TEST(ArmKinematics, UnreachableTargetsThrowOrClamp) {
  const ArmGeometry g = DesignGeometry();
  const Eigen::Vector2d range = ReachRange(g, 0.0);
  ASSERT_LT(range[0], range[1]);
  const Eigen::Vector2d far(range[1] + 0.05, 0.0);
  const Eigen::Vector2d near(0.5 * range[0], 0.0);
  for (const Eigen::Vector2d& p : {far, near}) {
    EXPECT_FALSE(IsReachable(g, p, 0.0));
    try {
      SolveIk(g, p, 0.0);
      ADD_FAILURE() << "no exception for " << p.transpose();
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("outside the reach range"), std::string::npos);
    }
    const Eigen::Vector2d c = ClampToReach(g, p, 0.0, 0.005);
    EXPECT_TRUE(IsReachable(g, c, 0.0, 0.005 - 1e-12));
    EXPECT_LT((FingertipOnTable(g, SolveIk(g, c, 0.0)) - c).norm(), 1e-9);
    // Clamping is radial about the shoulder.
    EXPECT_NEAR(c.normalized().dot(p.normalized()), 1.0, 1e-12);
  }
  EXPECT_THROW(SolveIk(g, Eigen::Vector2d(NAN, 0.1), 0.0), std::invalid_argument);
  EXPECT_THROW(ClampToReach(g, Eigen::Vector2d(INFINITY, 0.1), 0.0, 0.0), std::invalid_argument);
}

TEST(ArmPhysics, FingertipRestsOnTheTableUnderContact) {
  Arm arm;
  EXPECT_TRUE(arm.fingertip_in_contact());
  EXPECT_NEAR(arm.p_RF().z(), arm.options().geometry.tip_radius_m, 5e-4);
  // Pressing torque over the finger's horizontal lever plus the finger's weight.
  EXPECT_GT(arm.normal_force_N(), 0.5);
  EXPECT_LT(arm.normal_force_N(), 3.0);
}

TEST(ArmPhysics, BulletStateMatchesForwardKinematics) {
  ArmOptions options;
  options.geometry = PerturbedGeometry();
  Arm arm(options);
  JointCommand cmd;
  cmd.position_rad = arm.joint_positions() + JointVector(0.3, -0.4, 0.0);
  cmd.position_rad[2] = PitchForDepth(options.geometry, 0.004);
  arm.SetCommand(cmd);
  for (int i = 0; i < 400; ++i) {
    arm.Step();
    if (i % 50 == 0) {
      const Eigen::Vector3d fk = FingertipPosition(options.geometry, arm.joint_positions());
      EXPECT_LT((arm.p_RF() - fk).norm(), 2e-5) << "step " << i;  // Bullet runs in float
    }
  }
  EXPECT_NEAR(arm.time_s(), 400 * arm.time_step_s(), 1e-9);
}

// The tip slides on the table against Coulomb friction: with the same torque-limited command,
// a higher friction coefficient slows the motion, and the normal force stays up while sliding.
TEST(ArmPhysics, FrictionAtTheFingertipResistsSliding) {
  double travelled[2];
  const double mu[2] = {0.05, 0.8};
  for (int k = 0; k < 2; ++k) {
    ArmOptions options;
    options.tip_friction = mu[k];
    Arm arm(options);
    const Eigen::Vector3d start = arm.p_RF();
    JointCommand cmd;
    cmd.position_rad = arm.joint_positions() + JointVector(0.6, 0.0, 0.0);
    cmd.position_rad[2] = PitchForDepth(options.geometry, 0.004);
    arm.SetCommand(cmd);
    bool always_in_contact = true;
    for (int i = 0; i < 60; ++i) {
      arm.Step();
      always_in_contact = always_in_contact && arm.fingertip_in_contact();
    }
    EXPECT_TRUE(always_in_contact) << "mu " << mu[k];
    travelled[k] = (arm.p_RF() - start).head<2>().norm();
  }
  EXPECT_GT(travelled[0], travelled[1] * 1.05)
      << "low friction " << travelled[0] << " m, high friction " << travelled[1] << " m";
}

TEST(ArmPhysics, TorquesRespectTheLimits) {
  Arm arm;
  JointCommand cmd;
  cmd.position_rad = arm.joint_positions() + JointVector(1.0, -1.0, 0.5);
  arm.SetCommand(cmd);
  const ArmOptions& o = arm.options();
  for (int i = 0; i < 50; ++i) {
    arm.Step();
    const JointVector tau = arm.motor_torques();
    EXPECT_LE(std::abs(tau[0]), o.shoulder.max_torque_Nm);
    EXPECT_LE(std::abs(tau[1]), o.elbow.max_torque_Nm);
    EXPECT_LE(std::abs(tau[2]), o.pitch.max_torque_Nm);
  }
  EXPECT_DOUBLE_EQ(std::abs(arm.motor_torques()[0]), o.shoulder.max_torque_Nm);
}

TEST(ArmPhysics, SameInputsGiveBitIdenticalStates) {
  auto run = [] {
    ArmOptions options;
    options.geometry = PerturbedGeometry();
    Arm arm(options);
    JointCommand cmd;
    cmd.position_rad = arm.joint_positions() + JointVector(0.2, 0.3, 0.0);
    cmd.position_rad[2] = PitchForDepth(options.geometry, 0.004);
    arm.SetCommand(cmd);
    for (int i = 0; i < 300; ++i) arm.Step();
    return std::make_pair(arm.joint_positions(), arm.p_RF());
  };
  const auto a = run();
  const auto b = run();
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(a.first[i], b.first[i]);
    EXPECT_EQ(a.second[i], b.second[i]);
  }
}

TEST(ArmPhysics, RejectsBadOptionsAndCommands) {
  ArmOptions bad_step;
  bad_step.time_step_s = 0;
  EXPECT_THROW(Arm{bad_step}, std::invalid_argument);
  ArmOptions bad_mass;
  bad_mass.link_mass_kg[1] = -1;
  EXPECT_THROW(Arm{bad_mass}, std::invalid_argument);
  ArmOptions bad_transmission;
  bad_transmission.geometry.transmission_error_rad[1] = 0.3;  // a·k = 1.2: not monotonic
  EXPECT_THROW(Arm{bad_transmission}, std::invalid_argument);
  ArmOptions short_finger;
  short_finger.geometry.finger_m = 0.01;  // cannot reach down to the table
  EXPECT_THROW(Arm{short_finger}, std::invalid_argument);
  Arm arm;
  JointCommand cmd;
  cmd.position_rad[0] = NAN;
  EXPECT_THROW(arm.SetCommand(cmd), std::invalid_argument);
}

}  // namespace
}  // namespace notereach::sim
