// Kinematics of the RX160 model: the DH table against the URDF's geometry,
// FK/IK round trips over the workspace, singularities, the Jacobian against
// finite differences, and model-file errors.
#include "seamtrack/robot/kinematics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace seamtrack::robot {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kPositionTolMm = 1e-9;  // FK(IK(T)) vs T
constexpr double kRotationTolRad = 1e-10;
constexpr double kModelAgreementMm = 1e-9;  // DH table vs URDF chain
constexpr double kFiniteDiffStepRad = 1e-6;
constexpr double kJacobianTolLinear = 1e-4;   // mm/rad (central differences, h^2 error)
constexpr double kJacobianTolAngular = 1e-8;  // rad/rad
constexpr int kRandomPoses = 2000;

Kinematics rx160() {
  return Kinematics(load_robot_model(default_robot_model_path()));
}

// The RX160 straight from the URDF (ros-industrial/staubli rx160_macro.xacro):
// joint origins (m -> mm) and axes at q = 0, chained as origin * rot(axis, q).
Transform urdf_chain(const JointVector& q) {
  const Eigen::Vector3d origin[6] = {{0, 0, 550}, {150, 0, 0}, {0, 0, 825},
                                     {0, 0, 0},   {0, 0, 625}, {0, 0, 110}};
  const Eigen::Vector3d axis[6] = {Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY(),
                                   Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
                                   Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()};
  Transform T = Transform::Identity();
  for (int i = 0; i < 6; ++i) {
    T = T * Eigen::Translation3d(origin[i]) * Eigen::AngleAxisd(q[i], axis[i]);
  }
  return T;
}

JointVector random_joints(std::mt19937& rng, const RobotModel& m, double margin_rad) {
  JointVector q;
  for (int i = 0; i < kJointCount; ++i) {
    const auto& l = m.links[static_cast<std::size_t>(i)];
    std::uniform_real_distribution<double> d(l.q_min_rad + margin_rad, l.q_max_rad - margin_rad);
    q[i] = d(rng);
  }
  return q;
}

void expect_same_pose(const Transform& a, const Transform& b, double tol_mm, double tol_rad) {
  EXPECT_LT(translation_distance(a, b), tol_mm);
  EXPECT_LT(rotation_angle_between(a, b), tol_rad);
}

TEST(Kinematics, ZeroPoseIsStaublisZero) {
  const Kinematics k = rx160();
  const Transform T = k.forward(JointVector::Zero());
  EXPECT_NEAR(T.translation().x(), 150.0, kModelAgreementMm);
  EXPECT_NEAR(T.translation().y(), 0.0, kModelAgreementMm);
  EXPECT_NEAR(T.translation().z(), 2110.0, kModelAgreementMm);
  EXPECT_LT(rotation_angle_between(T, Transform::Identity()), kRotationTolRad);
}

TEST(Kinematics, DhTableMatchesUrdfGeometry) {
  const Kinematics k = rx160();
  std::mt19937 rng(1);
  for (int n = 0; n < kRandomPoses; ++n) {
    const JointVector q = random_joints(rng, k.model(), 0.0);
    expect_same_pose(k.forward(q), urdf_chain(q), kModelAgreementMm, kRotationTolRad);
  }
}

TEST(Kinematics, RoundTripOverTheWorkspaceFindsTheOriginalJoints) {
  const Kinematics k = rx160();
  std::mt19937 rng(2);
  int checked = 0;
  for (int n = 0; n < kRandomPoses; ++n) {
    const JointVector q = random_joints(rng, k.model(), 2.0 * kDeg);
    if (k.singularity_measure(q) < 1e-3) continue;  // singular poses have their own tests
    const Transform T = k.forward(q);
    const IkSolutions all = k.inverse_all(T, q);
    ASSERT_GT(all.count, 0);
    bool found_original = false;
    for (int i = 0; i < all.count; ++i) {
      const IkSolution& s = all.solution[static_cast<std::size_t>(i)];
      expect_same_pose(k.forward(s.q), T, kPositionTolMm * 1e3, kRotationTolRad * 1e2);
      if ((s.q - q).cwiseAbs().maxCoeff() < 1e-7) found_original = true;
    }
    EXPECT_TRUE(found_original) << "q = " << q.transpose();
    const auto nearest = k.inverse_nearest(T, q);
    ASSERT_TRUE(nearest.has_value());
    EXPECT_LT((*nearest - q).cwiseAbs().maxCoeff(), 1e-7);
    ++checked;
  }
  EXPECT_GT(checked, kRandomPoses / 2);
}

TEST(Kinematics, GenericPoseHasEightDistinctSolutions) {
  const Kinematics k = rx160();
  const JointVector q = (JointVector() << 10, 20, 100, 30, 60, -40).finished() * kDeg;
  const IkSolutions all = k.inverse_all(k.forward(q), q);
  ASSERT_EQ(all.count, 8);
  for (int i = 0; i < 8; ++i) {
    for (int j = i + 1; j < 8; ++j) {
      EXPECT_GT((all.solution[i].q - all.solution[j].q).norm(), 1e-3) << i << " " << j;
    }
    // Every configuration, within limits or not, reaches the pose.
    expect_same_pose(k.forward(all.solution[i].q), k.forward(q), 1e-6, 1e-9);
  }
}

TEST(Kinematics, NearestSolutionFollowsTheCurrentConfiguration) {
  const Kinematics k = rx160();
  // Same pose, seeds in two configurations: each seed gets its own branch back.
  const JointVector q_a = (JointVector() << 10, 20, 100, 30, 60, -40).finished() * kDeg;
  const IkSolutions all = k.inverse_all(k.forward(q_a), q_a);
  for (int i = 0; i < all.count; ++i) {
    const IkSolution& s = all.solution[static_cast<std::size_t>(i)];
    if (!s.within_limits) continue;
    const JointVector seed = s.q + JointVector::Constant(0.5 * kDeg);
    const auto nearest = k.inverse_nearest(k.forward(q_a), seed);
    ASSERT_TRUE(nearest.has_value());
    EXPECT_LT((*nearest - s.q).norm(), 1e-7);
  }
}

TEST(Kinematics, JointsBeyond360DegreesTakeTheTurnNearestTheSeed) {
  const Kinematics k = rx160();
  // q6 = 250 deg and q6 = -110 deg are the same pose; the seed decides.
  JointVector q = (JointVector() << 0, 20, 100, 0, 60, 250).finished() * kDeg;
  auto near_seed = k.inverse_nearest(k.forward(q), q);
  ASSERT_TRUE(near_seed.has_value());
  EXPECT_NEAR((*near_seed)[5], 250.0 * kDeg, 1e-9);
  JointVector seed = q;
  seed[5] = -100.0 * kDeg;
  near_seed = k.inverse_nearest(k.forward(q), seed);
  ASSERT_TRUE(near_seed.has_value());
  EXPECT_NEAR((*near_seed)[5], -110.0 * kDeg, 1e-9);
}

TEST(Kinematics, WristSingularityKeepsQ4AndStillReachesThePose) {
  const Kinematics k = rx160();
  const JointVector q = (JointVector() << 15, 10, 90, 40, 0, 25).finished() * kDeg;  // q5 = 0
  EXPECT_LT(k.singularity_measure(q), 1e-9);
  JointVector seed = q;
  seed[3] = -20.0 * kDeg;  // the seed's q4 is kept, q6 absorbs the rest
  const auto sol = k.inverse_nearest(k.forward(q), seed);
  ASSERT_TRUE(sol.has_value());
  EXPECT_NEAR((*sol)[3], seed[3], 1e-12);
  EXPECT_NEAR((*sol)[4], 0.0, 1e-6);
  expect_same_pose(k.forward(*sol), k.forward(q), kPositionTolMm * 1e3, 1e-9);
  for (double v : {(*sol)[0], (*sol)[1], (*sol)[2], (*sol)[3], (*sol)[5]})
    EXPECT_TRUE(std::isfinite(v));
}

TEST(Kinematics, ShoulderSingularityKeepsQ1) {
  const Kinematics k = rx160();
  // Put the wrist centre on axis 1: choose q2, q3 so that the wrist centre's x in the arm plane is
  // 0. Wrist centre x = 150 + 825 sin(q2) + 625 sin(q2 + q3); with q2 = -30 deg: 150 - 412.5 + 625
  // sin(q2+q3) = 0.
  const double q2 = -30.0 * kDeg;
  const double q3 = std::asin(262.5 / 625.0) - q2;
  JointVector qq = (JointVector() << 0, 0, 0, 10, 50, 20).finished() * kDeg;
  qq[1] = q2;
  qq[2] = q3;
  const Transform T = k.forward(qq);
  const Eigen::Vector3d p_w = T.translation() - 110.0 * T.linear().col(2);
  ASSERT_LT(std::hypot(p_w.x(), p_w.y()), 1e-9);
  JointVector seed = qq;
  seed[0] = 35.0 * kDeg;
  const IkSolutions all = k.inverse_all(T, seed);
  ASSERT_GT(all.count, 0);
  for (int i = 0; i < all.count; ++i) {
    expect_same_pose(k.forward(all.solution[i].q), T, 1e-6, 1e-9);
  }
  const auto sol = k.inverse_nearest(T, seed);
  ASSERT_TRUE(sol.has_value());
  EXPECT_NEAR((*sol)[0], seed[0], 1e-12);
}

TEST(Kinematics, ElbowStretchedIsReachedAndBeyondIsRefused) {
  const Kinematics k = rx160();
  const JointVector q = (JointVector() << 0, 30, 0, 0, 30, 0).finished() * kDeg;  // arm straight
  const Transform T = k.forward(q);
  const auto sol = k.inverse_nearest(T, q);
  ASSERT_TRUE(sol.has_value());
  expect_same_pose(k.forward(*sol), T, 1e-4, 1e-7);
  Transform far = T;
  far.translation() += 5.0 * (T.translation() - Eigen::Vector3d(0, 0, 550)).normalized();
  EXPECT_EQ(k.inverse_all(far, q).count, 0);
  EXPECT_FALSE(k.inverse_nearest(far, q).has_value());
}

TEST(Kinematics, JacobianMatchesFiniteDifferences) {
  const Kinematics k = rx160();
  std::mt19937 rng(3);
  for (int n = 0; n < 200; ++n) {
    const JointVector q = random_joints(rng, k.model(), 1.0 * kDeg);
    const Jacobian J = k.jacobian(q);
    for (int i = 0; i < kJointCount; ++i) {
      JointVector qp = q, qm = q;
      qp[i] += kFiniteDiffStepRad;
      qm[i] -= kFiniteDiffStepRad;
      const Transform Tp = k.forward(qp), Tm = k.forward(qm);
      const Eigen::Vector3d v = (Tp.translation() - Tm.translation()) / (2.0 * kFiniteDiffStepRad);
      const Eigen::AngleAxisd dR(Tp.linear() * Tm.linear().transpose());
      const Eigen::Vector3d w = dR.axis() * dR.angle() / (2.0 * kFiniteDiffStepRad);
      EXPECT_LT((J.block<3, 1>(0, i) - v).norm(), kJacobianTolLinear) << "joint " << i + 1;
      EXPECT_LT((J.block<3, 1>(3, i) - w).norm(), kJacobianTolAngular) << "joint " << i + 1;
    }
  }
}

TEST(Kinematics, LimitsAreChecked) {
  const Kinematics k = rx160();
  JointVector q = k.model().q_home;
  EXPECT_TRUE(k.within_limits(q));
  q[4] = 121.0 * kDeg;  // J5 max is +120
  EXPECT_FALSE(k.within_limits(q));
}

TEST(RobotModelFile, ErrorsNameTheKeyAndReason) {
  const std::string good =
      "name: t\njoints:\n"
      "  - {a_mm: 150, alpha_deg: -90, d_mm: 550, min_deg: -160, max_deg: 160, max_velocity_deg_s: "
      "200}\n"
      "  - {a_mm: 825, alpha_deg: 0, d_mm: 0, offset_deg: -90, min_deg: -137, max_deg: 137, "
      "max_velocity_deg_s: 200}\n"
      "  - {a_mm: 0, alpha_deg: 90, d_mm: 0, offset_deg: 90, min_deg: -150, max_deg: 150, "
      "max_velocity_deg_s: 255}\n"
      "  - {a_mm: 0, alpha_deg: -90, d_mm: 625, min_deg: -270, max_deg: 270, max_velocity_deg_s: "
      "315}\n"
      "  - {a_mm: 0, alpha_deg: 90, d_mm: 0, min_deg: -105, max_deg: 120, max_velocity_deg_s: "
      "360}\n"
      "  - {a_mm: 0, alpha_deg: 0, d_mm: 110, min_deg: -270, max_deg: 270, max_velocity_deg_s: "
      "870}\n";
  EXPECT_NO_THROW(parse_robot_model(ConfigNode::parse(good, "good.yaml")));
  auto message = [](const std::string& text) {
    try {
      parse_robot_model(ConfigNode::parse(text, "bad.yaml"));
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string bad = good;
  bad.replace(bad.find("d_mm: 0, min_deg: -105"), 7, "d_mm: 5");  // wrist not spherical
  EXPECT_NE(message(bad).find("joints[4].d_mm"), std::string::npos) << message(bad);
}

}  // namespace
}  // namespace seamtrack::robot
