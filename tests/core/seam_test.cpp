#include "seamtrack/core/seam.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace seamtrack {
namespace {

constexpr double kTol = 1e-12;

TEST(Seam, FlatPlateFacingTheSensorHasAlphaZero) {
  // Normal towards the sensor is -z_S.
  EXPECT_NEAR(seam_alpha_from_normal({0, 0, -1}), 0.0, kTol);
  const Eigen::Vector3d n = seam_normal_S(0.0);
  EXPECT_NEAR(n.z(), -1.0, kTol);
}

TEST(Seam, AlphaRoundTripsThroughTheNormal) {
  for (double a = -1.5; a <= 1.5; a += 0.1) {
    EXPECT_NEAR(seam_alpha_from_normal(seam_normal_S(a)), a, kTol);
  }
  // A normal tilted towards +y_S has positive alpha.
  EXPECT_GT(seam_alpha_from_normal(Eigen::Vector3d(0, 0.3, -1).normalized()), 0.0);
}

TEST(Seam, SeamFrameAxes) {
  const Transform T_S_C = seam_frame_T_S_C({0.1, -2.0, 0.5}, 0.3);
  EXPECT_TRUE(is_valid_rigid(T_S_C, 1e-12));
  const Eigen::Vector3d z_C = T_S_C.linear().col(2);
  EXPECT_NEAR((z_C + seam_normal_S(0.3)).norm(), 0.0, kTol);
  EXPECT_NEAR((T_S_C.linear().col(0) - Eigen::Vector3d::UnitX()).norm(), 0.0, kTol);
  EXPECT_EQ(T_S_C.translation(), Eigen::Vector3d(0.1, -2.0, 0.5));
}

TEST(Seam, NamesRoundTrip) {
  for (const char* name : {"butt", "lap", "fillet", "v_groove"}) {
    const auto t = joint_type_from_string(name);
    ASSERT_TRUE(t) << name;
    EXPECT_EQ(to_string(*t), name);
  }
  EXPECT_FALSE(joint_type_from_string("V-groove"));
  for (const char* name : {"ok", "no_line", "no_seam", "low_quality", "error"}) {
    const auto s = seam_status_from_string(name);
    ASSERT_TRUE(s) << name;
    EXPECT_EQ(to_string(*s), name);
  }
}

}  // namespace
}  // namespace seamtrack
