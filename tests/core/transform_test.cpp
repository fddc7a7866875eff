#include "seamtrack/core/transform.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace seamtrack {
namespace {

constexpr double kExactTol = 1e-12;  // hand-computed values, double arithmetic

TEST(Transform, ComposesLikeHandComputedMatrices) {
  // T_a_b: rotate 90 deg about z, then translate (1, 2, 3).
  const Transform T_a_b =
      make_transform(Eigen::Vector3d(1, 2, 3),
                     Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())));
  // T_b_c: translate (10, 0, 0).
  const Transform T_b_c = make_transform(Eigen::Vector3d(10, 0, 0), Eigen::Quaterniond::Identity());
  const Transform T_a_c = T_a_b * T_b_c;
  // The point at c's origin is 10 mm along b's x, which is a's y: (1, 12, 3).
  EXPECT_NEAR(T_a_c.translation().x(), 1.0, kExactTol);
  EXPECT_NEAR(T_a_c.translation().y(), 12.0, kExactTol);
  EXPECT_NEAR(T_a_c.translation().z(), 3.0, kExactTol);
  // A point p_b = (0, 1, 0) is at a's (-1, 0, 0) + (1, 2, 3) = (0, 2, 3).
  const Eigen::Vector3d p_a = T_a_b * Eigen::Vector3d(0, 1, 0);
  EXPECT_NEAR(p_a.x(), 0.0, kExactTol);
  EXPECT_NEAR(p_a.y(), 2.0, kExactTol);
  EXPECT_NEAR(p_a.z(), 3.0, kExactTol);
}

TEST(Transform, InverseUndoesTheTransform) {
  const Transform T_a_b = make_transform_wxyz({5.0, -2.0, 7.5}, {0.5, 0.5, 0.5, 0.5});
  const Transform I = T_a_b * T_a_b.inverse();
  EXPECT_TRUE(I.matrix().isApprox(Eigen::Matrix4d::Identity(), kExactTol));
  // Hand-computed: q = (0.5, 0.5, 0.5, 0.5) is 120 deg about (1,1,1): x->y, y->z, z->x.
  const Eigen::Vector3d p_b = T_a_b.inverse() * Eigen::Vector3d(5.0, -1.0, 7.5);
  // p_a - t = (0, 1, 0) = R * p_b, and R maps z -> x, x -> y, y -> z, so p_b = (1, 0, 0).
  EXPECT_NEAR(p_b.x(), 1.0, kExactTol);
  EXPECT_NEAR(p_b.y(), 0.0, kExactTol);
  EXPECT_NEAR(p_b.z(), 0.0, kExactTol);
}

TEST(Transform, QuaternionOrderIsWFirst) {
  // 90 deg about x: w = cos 45, x = sin 45, y = z = 0.
  const double h = std::sqrt(0.5);
  const Transform T = make_transform_wxyz({0, 0, 0}, {h, h, 0.0, 0.0});
  const Eigen::Vector3d y_rotated = T.linear() * Eigen::Vector3d::UnitY();
  EXPECT_NEAR(y_rotated.z(), 1.0, kExactTol) << "q_wxyz must be read as w, x, y, z";
  const auto q = quaternion_wxyz(T);
  EXPECT_NEAR(q[0], h, kExactTol);
  EXPECT_NEAR(q[1], h, kExactTol);
  EXPECT_NEAR(q[2], 0.0, kExactTol);
  EXPECT_NEAR(q[3], 0.0, kExactTol);
}

TEST(Transform, QuaternionSignIsCanonical) {
  const Transform a = make_transform_wxyz({0, 0, 0}, {-0.5, -0.5, -0.5, -0.5});
  const auto q = quaternion_wxyz(a);
  EXPECT_GT(q[0], 0.0);
  EXPECT_NEAR(q[1], 0.5, kExactTol);
}

TEST(Transform, AngleAndDistanceBetween) {
  const Transform a = Transform::Identity();
  const Transform b = rotation_about(Eigen::Vector3d(1, 1, 0), 0.3);
  EXPECT_NEAR(rotation_angle_between(a, b), 0.3, kExactTol);
  const Transform c = rotation_about(Eigen::Vector3d::UnitZ(), M_PI - 1e-9);
  EXPECT_NEAR(rotation_angle_between(a, c), M_PI - 1e-9, 1e-12);
  Transform d = Transform::Identity();
  d.translation() = Eigen::Vector3d(3, 4, 0);
  EXPECT_NEAR(translation_distance(a, d), 5.0, kExactTol);
}

TEST(Transform, ValidityCheck) {
  EXPECT_TRUE(is_valid_rigid(rotation_about(Eigen::Vector3d::UnitY(), 1.0)));
  Transform bad = Transform::Identity();
  bad.linear()(0, 0) = 2.0;
  EXPECT_FALSE(is_valid_rigid(bad));
  Transform mirrored = Transform::Identity();
  mirrored.linear()(2, 2) = -1.0;
  EXPECT_FALSE(is_valid_rigid(mirrored));
  Transform nan = Transform::Identity();
  nan.translation().x() = NAN;
  EXPECT_FALSE(is_valid_rigid(nan));
}

}  // namespace
}  // namespace seamtrack
