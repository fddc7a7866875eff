// Setpoint Generator and Motion Location Buffer: every setpoint of every
// scenario is checked against the Motion descriptor's limits (finite
// differences at the 4 ms cycle), the motion never stops while locations
// remain, goes on at speed when locations are appended in time, and an
// empty buffer ends in a controlled stop at the last location.
#include "seamtrack/robot/setpoint_generator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "seamtrack/robot/motion_buffer.hpp"

namespace seamtrack::robot {
namespace {

constexpr double kT = 0.004;           // s, the cycle
constexpr double kSpeedTolMmS = 1e-6;  // speed is exact on lines, below on arcs
constexpr double kAccelRelTol = 0.01;  // chord effects at line/arc joins
constexpr double kAccelAbsTolMmS2 = 50.0;
constexpr double kAngularRelTol = 0.01;
constexpr double kPoseTolMm = 1e-6;  // final pose at the last location
constexpr double kRotTolRad = 1e-6;
constexpr int kMaxCycles = 200000;

MotionDescriptor default_motion() {
  MotionDescriptor m;
  m.velocity_mm_s = 250.0;
  m.accel_mm_s2 = 10000.0;
  m.decel_mm_s2 = 8000.0;
  m.lateral_accel_mm_s2 = 20000.0;
  m.angular_velocity_rad_s = 30.0;
  m.max_blend_mm = 5.0;
  return m;
}

Transform pose(double x, double y, double z, double yaw = 0.0) {
  Transform T = Transform::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

// Checks each setpoint as it comes; collects the figures.
struct Checker {
  explicit Checker(const MotionDescriptor& m) : motion(m) {}
  MotionDescriptor motion;
  std::vector<Transform> poses;
  std::vector<std::size_t> ahead;
  double max_speed = 0.0, max_acc = 0.0, max_dec = 0.0, max_lat = 0.0, max_ang = 0.0;
  int violations = 0;
  int stops_with_locations = 0;
  bool started = false;

  void add(const Setpoint& sp) {
    poses.push_back(sp.T_B_T);
    ahead.push_back(sp.locations_ahead);
    const std::size_t k = poses.size() - 1;
    if (k < 1) return;
    const Eigen::Vector3d d1 = poses[k].translation() - poses[k - 1].translation();
    const double v1 = d1.norm() / kT;
    max_speed = std::max(max_speed, v1);
    if (v1 > motion.velocity_mm_s + kSpeedTolMmS) ++violations;
    const double ang = rotation_angle_between(poses[k], poses[k - 1]) / kT;
    max_ang = std::max(max_ang, ang);
    if (ang > motion.angular_velocity_rad_s * (1.0 + kAngularRelTol)) ++violations;
    if (v1 > 0.0) started = true;
    // A stop (zero speed) while a location is still ahead, after the start.
    if (started && v1 == 0.0 && ahead[k - 1] > 0) ++stops_with_locations;
    if (k < 2) return;
    const Eigen::Vector3d d0 = poses[k - 1].translation() - poses[k - 2].translation();
    const double v0 = d0.norm() / kT;
    const double at = (v1 - v0) / kT;
    max_acc = std::max(max_acc, at);
    max_dec = std::max(max_dec, -at);
    if (at > motion.accel_mm_s2 * (1.0 + kAccelRelTol) + kAccelAbsTolMmS2) ++violations;
    if (-at > motion.decel_mm_s2 * (1.0 + kAccelRelTol) + kAccelAbsTolMmS2) ++violations;
    const Eigen::Vector3d a = (d1 - d0) / (kT * kT);
    const Eigen::Vector3d chord = d1 + d0;
    if (chord.norm() > 1e-12) {
      const Eigen::Vector3d t = chord.normalized();
      const double lat = (a - a.dot(t) * t).norm();
      max_lat = std::max(max_lat, lat);
      if (lat > motion.lateral_accel_mm_s2 * (1.0 + kAccelRelTol) + kAccelAbsTolMmS2) {
        ++violations;
      }
    }
  }
};

// Runs until at rest (or max cycles); calls hook(k) before each cycle.
template <typename Hook>
int run(SetpointGenerator& gen, Checker& check, Hook hook, int max_cycles = kMaxCycles) {
  int k = 0;
  for (; k < max_cycles; ++k) {
    hook(k);
    const Setpoint sp = gen.next();
    check.add(sp);
    if (!sp.moving && k > 0 && !gen.moving()) break;
  }
  return k;
}

void expect_clean(const Checker& c) {
  EXPECT_EQ(c.violations, 0) << "max speed " << c.max_speed << " acc " << c.max_acc << " dec "
                             << c.max_dec << " lat " << c.max_lat << " ang " << c.max_ang;
  EXPECT_EQ(c.stops_with_locations, 0);
}

TEST(BoundedBuffer, FifoFixedCapacityRefusesWhenFull) {
  BoundedBuffer<int> b(3);
  EXPECT_TRUE(b.push_back(1));
  EXPECT_TRUE(b.push_back(2));
  EXPECT_TRUE(b.push_back(3));
  EXPECT_FALSE(b.push_back(4));
  EXPECT_EQ(b.size(), 3u);
  EXPECT_EQ(b.front(), 1);
  b.pop_front();
  EXPECT_TRUE(b.push_back(5));  // wraps around
  EXPECT_EQ(b[0], 2);
  EXPECT_EQ(b[1], 3);
  EXPECT_EQ(b[2], 5);
  EXPECT_EQ(b.back(), 5);
  b.clear();
  EXPECT_TRUE(b.empty());
  EXPECT_THROW(BoundedBuffer<int>(0), std::invalid_argument);
}

TEST(MotionDescriptor, ValidateNamesTheBadField) {
  MotionDescriptor m = default_motion();
  EXPECT_EQ(m.validate(), "");
  m.decel_mm_s2 = -1.0;
  EXPECT_NE(m.validate().find("decel_mm_s2"), std::string::npos);
  EXPECT_THROW(SetpointGenerator(m, 8), std::invalid_argument);
}

TEST(SetpointGenerator, StraightLineTrapezoidEndsExactlyAtTheLocation) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 16);
  gen.reset(pose(0, 0, 0));
  ASSERT_EQ(gen.append(pose(100, 0, 0)), AppendResult::kOk);
  Checker c(m);
  run(gen, c, [](int) {});
  expect_clean(c);
  EXPECT_NEAR(c.max_speed, m.velocity_mm_s, kSpeedTolMmS);
  EXPECT_LT((c.poses.back().translation() - Eigen::Vector3d(100, 0, 0)).norm(), kPoseTolMm);
  EXPECT_FALSE(gen.moving());
  // The setpoints crowd at the start and the end (the paper's figure 3).
  const double first = (c.poses[1].translation() - c.poses[0].translation()).norm();
  const double mid =
      (c.poses[c.poses.size() / 2 + 1].translation() - c.poses[c.poses.size() / 2].translation())
          .norm();
  EXPECT_LT(first, 0.4 * mid);
  EXPECT_NEAR(mid, m.velocity_mm_s * kT, 1e-9);
}

TEST(SetpointGenerator, ShortMoveTriangularProfile) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 16);
  gen.reset(pose(0, 0, 0));
  ASSERT_EQ(gen.append(pose(2, 0, 0)), AppendResult::kOk);  // too short to reach 250 mm/s
  Checker c(m);
  run(gen, c, [](int) {});
  expect_clean(c);
  EXPECT_LT(c.max_speed, m.velocity_mm_s);
  EXPECT_LT((c.poses.back().translation() - Eigen::Vector3d(2, 0, 0)).norm(), kPoseTolMm);
}

TEST(SetpointGenerator, CornersAreRoundedWithoutStopping) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 16);
  gen.reset(pose(0, 0, 0));
  for (const auto& p : {pose(50, 0, 0), pose(50, 50, 0), pose(100, 50, 0), pose(100, 0, 0)}) {
    ASSERT_EQ(gen.append(p), AppendResult::kOk);
  }
  Checker c(m);
  run(gen, c, [](int) {});
  expect_clean(c);
  // Speed never 0 between the start and the final stop.
  for (std::size_t k = 2; k + 2 < c.poses.size(); ++k) {
    EXPECT_GT((c.poses[k + 1].translation() - c.poses[k].translation()).norm(), 0.0) << k;
  }
  // The path passes the corner (50, 0) within the blend's sag: d (1/cos45 - 1)...
  // for a 90 deg corner with tangent distance 5 mm the arc's middle is
  // 5 * (sqrt(2) - 1) = 2.07 mm from the corner.
  double nearest = 1e9;
  for (const auto& T : c.poses) {
    nearest = std::min(nearest, (T.translation() - Eigen::Vector3d(50, 0, 0)).norm());
  }
  EXPECT_NEAR(nearest, 5.0 * (std::sqrt(2.0) - 1.0), 0.1);  // sampled 1 mm apart
  EXPECT_LT((c.poses.back().translation() - Eigen::Vector3d(100, 0, 0)).norm(), kPoseTolMm);
}

TEST(SetpointGenerator, AppendingInTimeKeepsFullSpeedOnALine) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 64);
  gen.reset(pose(0, 0, 0));
  double next_x = 1.0;
  ASSERT_EQ(gen.append(pose(next_x, 0, 0)), AppendResult::kOk);
  Checker c(m);
  const double kLengthMm = 300.0;
  // Keep 10 mm buffered ahead (more than the 3.9 mm stopping distance).
  run(gen, c, [&](int) {
    while (next_x < kLengthMm && gen.remaining_mm() < 10.0) {
      next_x += 1.0;
      ASSERT_EQ(gen.append(pose(next_x, 0, 0)), AppendResult::kOk);
    }
  });
  expect_clean(c);
  // After the acceleration (25 ms), speed is 250 mm/s until the final braking.
  const std::size_t accel_cycles = 8, brake_cycles = 14;
  for (std::size_t k = accel_cycles; k + brake_cycles < c.poses.size(); ++k) {
    const double v = (c.poses[k + 1].translation() - c.poses[k].translation()).norm() / kT;
    ASSERT_NEAR(v, m.velocity_mm_s, kSpeedTolMmS) << "cycle " << k;
  }
  EXPECT_LT((c.poses.back().translation() - Eigen::Vector3d(kLengthMm, 0, 0)).norm(), kPoseTolMm);
}

TEST(SetpointGenerator, AppendingInTimeKeepsFullSpeedOnACircle) {
  // R = 20 mm at 250 mm/s: 3125 mm/s^2 lateral, inside the 20000 limit;
  // locations 1 mm apart, tangent orientation (12.5 rad/s < 30).
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 64);
  const double R = 20.0;
  auto on_circle = [&](double s) {
    const double a = s / R;
    return pose(R * std::sin(a), R * (1 - std::cos(a)), 0, a);
  };
  gen.reset(on_circle(0));
  double s_next = 0.0;
  Checker c(m);
  run(gen, c, [&](int) {
    while (s_next < 3 * 2 * M_PI * R && gen.remaining_mm() < 10.0) {
      s_next += 1.0;
      ASSERT_EQ(gen.append(on_circle(s_next)), AppendResult::kOk);
    }
  });
  expect_clean(c);
  // Cruise: within 1 % of 250 mm/s (chords of 1 mm-spaced arcs).
  int slow = 0;
  for (std::size_t k = 10; k + 14 < c.poses.size(); ++k) {
    const double v = (c.poses[k + 1].translation() - c.poses[k].translation()).norm() / kT;
    if (v < 0.99 * m.velocity_mm_s) ++slow;
  }
  EXPECT_EQ(slow, 0);
  // The path stays on the circle to within the sag of the blends.
  double worst = 0.0;
  for (const auto& T : c.poses) {
    const Eigen::Vector3d p = T.translation() - Eigen::Vector3d(0, R, 0);
    worst = std::max(worst, std::abs(p.head<2>().norm() - R));
  }
  EXPECT_LT(worst, 0.01);
}

TEST(SetpointGenerator, LateAppendSlowsButNeverStops) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 16);
  gen.reset(pose(0, 0, 0));
  ASSERT_EQ(gen.append(pose(30, 0, 0)), AppendResult::kOk);
  Checker c(m);
  bool appended = false;
  double min_speed_after = 1e9;
  run(gen, c, [&](int) {
    // While braking for x = 30, 1 mm before the end: append the next one.
    if (!appended && gen.remaining_mm() < 1.0 && gen.remaining_mm() > 0.0) {
      ASSERT_EQ(gen.append(pose(60, 5, 0)), AppendResult::kOk);
      appended = true;
    }
    if (appended && gen.moving())
      min_speed_after = std::min(min_speed_after, gen.current().speed_mm_s);
  });
  ASSERT_TRUE(appended);
  expect_clean(c);
  EXPECT_GT(min_speed_after, 0.0);
  EXPECT_LT((c.poses.back().translation() - Eigen::Vector3d(60, 5, 0)).norm(), kPoseTolMm);
}

TEST(SetpointGenerator, EmptyBufferEndsInAControlledStopAtTheLastLocation) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 64);
  gen.reset(pose(0, 0, 0));
  double next_x = 0.0;
  const double kStopFeedingAtMm = 80.0;
  Checker c(m);
  run(gen, c, [&](int) {
    // The sensor stops answering at x = 80: no more locations.
    while (next_x < kStopFeedingAtMm && gen.remaining_mm() < 6.0) {
      next_x += 1.0;
      gen.append(pose(next_x, 0.01 * next_x, 0));
    }
  });
  expect_clean(c);
  EXPECT_LE(c.max_dec, m.decel_mm_s2 * (1.0 + kAccelRelTol) + kAccelAbsTolMmS2);
  EXPECT_LT((c.poses.back().translation() - Eigen::Vector3d(80, 0.8, 0)).norm(), kPoseTolMm);
  // No jump: the largest step is one cycle at full speed.
  for (std::size_t k = 1; k < c.poses.size(); ++k) {
    ASSERT_LE((c.poses[k].translation() - c.poses[k - 1].translation()).norm(),
              m.velocity_mm_s * kT + 1e-9);
  }
  // It stays there.
  for (int i = 0; i < 10; ++i) {
    const Setpoint sp = gen.next();
    EXPECT_FALSE(sp.moving);
    EXPECT_LT((sp.T_B_T.translation() - Eigen::Vector3d(80, 0.8, 0)).norm(), kPoseTolMm);
  }
}

TEST(SetpointGenerator, RequestStopDeceleratesWithinLimitAndDistance) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 16);
  gen.reset(pose(0, 0, 0));
  ASSERT_EQ(gen.append(pose(500, 0, 0)), AppendResult::kOk);
  Checker c(m);
  double x_at_request = -1.0, v_at_request = 0.0;
  run(gen, c, [&](int k) {
    if (k == 100) {
      x_at_request = gen.current().T_B_T.translation().x();
      v_at_request = gen.current().speed_mm_s;
      gen.request_stop();
    }
  });
  EXPECT_EQ(c.violations, 0);  // (it stops with locations ahead: it was asked to)
  ASSERT_GT(x_at_request, 0.0);
  const double travelled = c.poses.back().translation().x() - x_at_request;
  EXPECT_LE(travelled, v_at_request * v_at_request / (2 * m.decel_mm_s2) + v_at_request * kT);
  EXPECT_FALSE(gen.moving());
  EXPECT_EQ(gen.append(pose(600, 0, 0)), AppendResult::kStopping);
}

TEST(SetpointGenerator, OrientationSlerpsAndRespectsTheAngularLimit) {
  MotionDescriptor m = default_motion();
  m.angular_velocity_rad_s = 10.0;
  SetpointGenerator gen(m, 16);
  gen.reset(pose(0, 0, 0, 0.0));
  const double kYaw = M_PI / 2;
  ASSERT_EQ(gen.append(pose(20, 0, 0, kYaw)), AppendResult::kOk);
  Checker c(m);
  run(gen, c, [](int) {});
  expect_clean(c);
  // 90 deg over 20 mm at 10 rad/s: at most 127 mm/s.
  EXPECT_LT(c.max_speed, 10.0 * 20.0 / kYaw + 1e-6);
  EXPECT_LT(rotation_angle_between(c.poses.back(), pose(20, 0, 0, kYaw)), kRotTolRad);
  // Halfway along, half the rotation (slerp in arc length).
  for (const auto& T : c.poses) {
    if (std::abs(T.translation().x() - 10.0) < 0.3) {
      EXPECT_NEAR(rotation_angle_between(T, pose(0, 0, 0, 0.0)), kYaw / 2, 0.03);
    }
  }
}

TEST(SetpointGenerator, RefusesBadLocationsAndAFullBuffer) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 2);
  gen.reset(pose(0, 0, 0));
  Transform bad = pose(1, 0, 0);
  bad.translation().x() = std::nan("");
  EXPECT_EQ(gen.append(bad), AppendResult::kInvalid);
  EXPECT_EQ(gen.append(pose(0, 0, 0)), AppendResult::kCoincident);
  EXPECT_EQ(gen.append(pose(10, 0, 0)), AppendResult::kOk);
  EXPECT_EQ(gen.append(pose(20, 0, 0)), AppendResult::kOk);
  EXPECT_EQ(gen.append(pose(30, 0, 0)), AppendResult::kFull);
  // Once the first is passed the buffer has room again.
  for (int k = 0; k < 200 && gen.append(pose(30, 0, 0)) == AppendResult::kFull; ++k) gen.next();
  Checker c(m);
  run(gen, c, [](int) {});
  EXPECT_LT((c.poses.back().translation() - Eigen::Vector3d(30, 0, 0)).norm(), kPoseTolMm);
  EXPECT_STRNE(to_string(AppendResult::kFull), "");
}

TEST(SetpointGenerator, ReversalStopsAtTheCornerAndGoesBack) {
  const MotionDescriptor m = default_motion();
  SetpointGenerator gen(m, 8);
  gen.reset(pose(0, 0, 0));
  ASSERT_EQ(gen.append(pose(20, 0, 0)), AppendResult::kOk);
  ASSERT_EQ(gen.append(pose(5, 0, 0)), AppendResult::kOk);
  Checker c(m);
  run(gen, c, [](int) {});
  EXPECT_EQ(c.violations, 0);
  double max_x = 0.0;
  for (const auto& T : c.poses) max_x = std::max(max_x, T.translation().x());
  EXPECT_NEAR(max_x, 20.0, 1e-6);
  EXPECT_LT((c.poses.back().translation() - Eigen::Vector3d(5, 0, 0)).norm(), kPoseTolMm);
}

// Random polylines, random orientations, locations appended at random
// moments (sometimes late, sometimes in bursts): every setpoint is checked.
TEST(SetpointGenerator, RandomStreamsNeverExceedTheLimits) {
  std::mt19937 rng(20261213);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (int trial = 0; trial < 40; ++trial) {
    MotionDescriptor m = default_motion();
    m.velocity_mm_s = 50.0 + 300.0 * uni(rng);
    m.accel_mm_s2 = 2000.0 + 20000.0 * uni(rng);
    m.decel_mm_s2 = 2000.0 + 20000.0 * uni(rng);
    m.lateral_accel_mm_s2 = 2000.0 + 30000.0 * uni(rng);
    m.max_blend_mm = 10.0 * uni(rng);
    SetpointGenerator gen(m, 32);
    gen.reset(pose(0, 0, 0));
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    double heading = 0.0, yaw = 0.0;
    int to_add = 60;
    Checker c(m);
    run(
        gen, c,
        [&](int) {
          const double lead = 20.0 * uni(rng);  // sometimes far too little
          while (to_add > 0 && gen.remaining_mm() < lead && !gen.full()) {
            heading += (uni(rng) - 0.5) * (uni(rng) < 0.2 ? 2.5 : 0.4);
            const double len = 0.3 + (uni(rng) < 0.3 ? 20.0 : 2.0) * uni(rng);
            p +=
                len * Eigen::Vector3d(std::cos(heading), std::sin(heading), 0.2 * (uni(rng) - 0.5));
            yaw += (uni(rng) - 0.5) * 0.3;
            Transform T = pose(p.x(), p.y(), p.z(), yaw);
            ASSERT_EQ(gen.append(T), AppendResult::kOk);
            --to_add;
          }
        },
        20000);
    SCOPED_TRACE(testing::Message() << "trial " << trial);
    EXPECT_EQ(c.violations, 0) << "max speed " << c.max_speed << "/" << m.velocity_mm_s << " acc "
                               << c.max_acc << "/" << m.accel_mm_s2 << " dec " << c.max_dec << "/"
                               << m.decel_mm_s2 << " lat " << c.max_lat << "/"
                               << m.lateral_accel_mm_s2 << " ang " << c.max_ang;
    EXPECT_EQ(to_add, 0);
    EXPECT_FALSE(gen.moving());
    EXPECT_LT((c.poses.back().translation() - p).norm(), kPoseTolMm);
  }
}

}  // namespace
}  // namespace seamtrack::robot
