// The four procedures closed loop in the in-process simulation (SimWorld:
// robot dynamics, encoder noise, the paper's sensor timing, per-frame sync,
// the geometric camera), checked against the ground truth.
#include <gtest/gtest.h>

#include <string>

#include "seamtrack/core/sensor_model.hpp"
#include "sim_scenes.hpp"

namespace seamtrack::robot {
namespace {

using testing::default_sensor_path;
using testing::default_world;
using testing::make_scene;
using testing::run_scene;
using testing::SeamShape;

constexpr double kTaughtRmsTargetMm = 0.030;  // the teach target: 30 um RMS perpendicular
constexpr double kLaserTargetMm = 0.100;      // the paper's 0.1 mm
constexpr double kSpatter = 0.05, kLoss = 0.05;
constexpr double kLimitTol = 1.01;  // finite differences at the 4 ms cycle
constexpr double kAccelAbsTolMmS2 = 60.0;
constexpr std::uint64_t kSeeds = 10;      // world seeds 1..kSeeds
constexpr double kWholeSeamShare = 0.95;  // "the whole seam": its ends lie in the margins
// The path's mean speed (start and stop included) at least this share of
// the velocity: the bends are passed at speed, not crawled through.
constexpr double kMinMeanSpeedShare = 0.85;
constexpr double kFieldHalfWidthMm = 6.5;  // 13 mm field of view across the seam

class Procedures : public ::testing::Test {
 protected:
  Procedures()
      : kin_(load_robot_model(default_robot_model_path())),
        sensor_(load_sensor_model(default_sensor_path())) {}
  void expect_limits(const ProcedureReport& r, const MotionDescriptor& m) {
    EXPECT_LE(r.max_speed_mm_s, m.velocity_mm_s * kLimitTol);
    EXPECT_LE(r.max_tangential_accel_mm_s2, m.accel_mm_s2 * kLimitTol + kAccelAbsTolMmS2);
    EXPECT_LE(r.max_tangential_decel_mm_s2, m.decel_mm_s2 * kLimitTol + kAccelAbsTolMmS2);
    EXPECT_LE(r.max_lateral_accel_mm_s2, m.lateral_accel_mm_s2 * kLimitTol + kAccelAbsTolMmS2);
  }
  Kinematics kin_;
  SensorModel sensor_;
};

TEST(ProcedureNames, RoundTripAndRefuseUnknown) {
  for (Procedure p : {Procedure::kTeachKnown, Procedure::kTeachUnknown, Procedure::kTrackKnown,
                      Procedure::kTrackUnknown}) {
    EXPECT_EQ(procedure_from_string(to_string(p)), p);
  }
  EXPECT_FALSE(procedure_from_string("weld-everything"));
  ProcedureOptions o;
  o.procedure = Procedure::kTeachKnown;  // needs approx_path_B
  EXPECT_NE(o.validate().find("approx_path_B"), std::string::npos);
}

TEST_F(Procedures, TeachKnownRecordsTheSeamWithinTarget) {
  auto scene = make_scene(Procedure::kTeachKnown, SeamShape::kSCurve10, kin_);
  auto run = run_scene(scene, kin_, sensor_, default_world(kSpatter, kLoss, 3));
  const ProcedureReport& r = run.report;
  ASSERT_TRUE(r.completed) << r.error;
  expect_limits(r, scene.options.motion);
  EXPECT_FALSE(r.stopped_with_locations);
  EXPECT_GT(r.taught_length_mm, 0.9 * scene.seam.length_mm());
  EXPECT_LT(r.taught_perp_rms_mm, kTaughtRmsTargetMm);
}

TEST_F(Procedures, TrackKnownKeepsTheLaserOnTheSeamWithSpatterAndLoss) {
  auto scene = make_scene(Procedure::kTrackKnown, SeamShape::kGentleS, kin_);
  auto world = default_world(kSpatter, kLoss, 5);
  scene.options.servo_natural_hz = world.dynamics.natural_hz;
  scene.options.servo_damping = world.dynamics.damping;
  auto run = run_scene(scene, kin_, sensor_, world);
  const ProcedureReport& r = run.report;
  ASSERT_TRUE(r.completed) << r.error;
  EXPECT_GT(run.lost, 0u);
  EXPECT_GT(run.spatter, 0u);
  expect_limits(r, scene.options.motion);
  EXPECT_GT(r.welded_length_mm, 0.9 * scene.seam.length_mm());
  EXPECT_LT(r.laser_perp_max_mm, kLaserTargetMm);
}

// Track-unknown at 250 mm/s with spatter and loss: the laser stays within
// 0.1 mm along the whole gentle S when the robot reports joint velocities and
// the sync interpolates by Hermite; with straight-line interpolation the
// sensor drifts off in the first bend (robot/TRAJECTORY.md). Every world seed
// of 1..10: seeds 2 and 4 used to hook round in the run-in (the run-in
// locations were a 35 mm backward continuation of the tangent of the first
// two or three measured points), others lost the seam behind one unflagged
// spatter point at the end of the measured seam.
TEST_F(Procedures, TrackUnknownKeepsTheLaserOnTheSeamForEverySeed) {
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    auto scene = make_scene(Procedure::kTrackUnknown, SeamShape::kGentleS, kin_);
    auto world = default_world(kSpatter, kLoss, seed);
    scene.options.servo_natural_hz = world.dynamics.natural_hz;
    scene.options.servo_damping = world.dynamics.damping;
    auto run = run_scene(scene, kin_, sensor_, world);
    const ProcedureReport& r = run.report;
    ASSERT_TRUE(r.completed) << r.error;
    EXPECT_GT(run.lost + run.spatter, 0u);
    expect_limits(r, scene.options.motion);
    EXPECT_FALSE(r.stopped_with_locations);
    EXPECT_GT(r.welded_length_mm, kWholeSeamShare * scene.seam.length_mm());
    EXPECT_LT(r.laser_perp_max_mm, kLaserTargetMm);
  }
}

// Teach-unknown at 250 mm/s through the whole S-curve (10 mm bends) from its
// start point and initial direction only, with spatter and loss, for every
// world seed of 1..10: the seam stays in the field of view and the taught
// seam is within 30 um RMS perpendicular. Following the osculating circle
// ahead (off by d^2 / R at the inflection) or the height of the estimate
// ahead (which zigzags the path) would lose the seam (TRAJECTORY.md).
TEST_F(Procedures, TeachUnknownSCurveAtFullSpeedForEverySeed) {
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    auto scene = make_scene(Procedure::kTeachUnknown, SeamShape::kSCurve10, kin_);
    auto run = run_scene(scene, kin_, sensor_, default_world(kSpatter, kLoss, seed));
    const ProcedureReport& r = run.report;
    ASSERT_TRUE(r.completed) << r.error;
    EXPECT_GT(run.lost + run.spatter, 0u);
    expect_limits(r, scene.options.motion);
    EXPECT_FALSE(r.stopped_with_locations);
    EXPECT_GT(r.mean_speed_mm_s, kMinMeanSpeedShare * scene.options.motion.velocity_mm_s);
    EXPECT_LT(r.sensor_offset_max_mm, kFieldHalfWidthMm);
    EXPECT_GT(r.taught_length_mm, kWholeSeamShare * scene.seam.length_mm());
    EXPECT_LT(r.taught_perp_rms_mm, kTaughtRmsTargetMm);
  }
}

// At 100 mm/s the unknown S-curve is taught end to end as well.
TEST_F(Procedures, TeachUnknownSCurveAtReducedSpeed) {
  auto scene = make_scene(Procedure::kTeachUnknown, SeamShape::kSCurve10, kin_, 100.0);
  auto run = run_scene(scene, kin_, sensor_, default_world(kSpatter, kLoss, 1));
  const ProcedureReport& r = run.report;
  ASSERT_TRUE(r.completed) << r.error;
  expect_limits(r, scene.options.motion);
  EXPECT_GT(r.taught_length_mm, 0.9 * scene.seam.length_mm());
  EXPECT_LT(r.taught_perp_rms_mm, kTaughtRmsTargetMm);
}

// The sensor stops answering half way: the buffer runs empty and the motion
// ends in a controlled stop within the deceleration limit, no jump.
TEST_F(Procedures, SensorSilenceEndsInAControlledStop) {
  auto scene = make_scene(Procedure::kTrackKnown, SeamShape::kGentleS, kin_);
  auto world = default_world(0.0, 0.0, 7);
  world.answer_triggers = 150;
  auto run = run_scene(scene, kin_, sensor_, world);
  const ProcedureReport& r = run.report;
  ASSERT_TRUE(r.completed) << r.error;
  expect_limits(r, scene.options.motion);
  EXPECT_LT(r.welded_length_mm, 0.8 * scene.seam.length_mm());  // it did stop early
  EXPECT_LT(r.laser_perp_max_mm, kLaserTargetMm);               // on the seam up to there
}

}  // namespace
}  // namespace seamtrack::robot
