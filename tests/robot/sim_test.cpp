// Robot simulator and in-process run: seam curves, the taught motion, joint
// dynamics, the ideal camera's exact seam hit, and the synchronisation
// accuracy of both modes against ground truth.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "seamtrack/robot/sim_run.hpp"
#include "seamtrack/robot/sim_step.hpp"

namespace seamtrack::robot {
namespace {

constexpr double kCurveTolMm = 1e-9;
// The teach targets of robot/README.md (per-frame mode, 250 mm/s, 5 mm bends, 0.5 ms sensor jitter,
// 20 us wire jitter).
constexpr double kPerFramePerpRmsMm = 0.020;
constexpr double kPerFrameAlongRmsMm = 0.010;
constexpr double kAlongImprovementFactor = 5.0;

std::filesystem::path scenario(const char* name) {
  return scenario_dir() / name;
}

TEST(SeamCurve, ArcsJoinAndProjectionFindsTheFoot) {
  const SeamCurve c(Transform::Identity(),
                    {{10.0, 0.0}, {std::numbers::pi * 5.0 / 2.0, 5.0}, {10.0, 0.0}});
  // After a quarter circle of radius 5 turning left: at (15, 5) heading +y.
  const Eigen::Vector3d end_arc = c.point_B(10.0 + std::numbers::pi * 5.0 / 2.0);
  EXPECT_NEAR(end_arc.x(), 15.0, kCurveTolMm);
  EXPECT_NEAR(end_arc.y(), 5.0, kCurveTolMm);
  EXPECT_NEAR(c.tangent_B(c.length_mm()).y(), 1.0, kCurveTolMm);
  // A point 0.3 mm outside the arc projects onto it.
  const double s_mid = 10.0 + std::numbers::pi * 5.0 / 4.0;
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ().cross(c.tangent_B(s_mid));
  const Eigen::Vector3d p = c.point_B(s_mid) - 0.3 * n;
  EXPECT_NEAR(c.project(p, s_mid + 1.0), s_mid, 1e-9);
}

TEST(RobotSim, TrueTrajectoryTracksTheCommandWithBoundedLag) {
  const SimScenario sc = load_sim_scenario(scenario("teach_s_curve.yaml"));
  const Kinematics k(load_robot_model(sc.robot_model));
  const TeachMotion motion(sc);
  const RobotSim robot = simulate_robot(sc, k);
  // Mid-motion (constant speed) the true pose lags the command by about one
  // 4 ms cycle (the controller's command delay): 1 mm at 250 mm/s, not 10.
  const Nanos tau = motion.duration_ns() / 2;
  const double lag_mm =
      translation_distance(robot.T_B_S_true(static_cast<double>(tau)), motion.T_B_S(tau));
  EXPECT_GT(lag_mm, 0.2);
  EXPECT_LT(lag_mm, 2.0);
  // At the end it has settled on L2.
  EXPECT_LT(translation_distance(robot.T_B_S_true(static_cast<double>(robot.end_ns())),
                                 motion.T_B_S(motion.duration_ns())),
            0.01);
}

TEST(IdealCamera, HitLiesOnTheLaserPlaneAtItsColumnTime) {
  const SimScenario sc = load_sim_scenario(scenario("teach_s_curve.yaml"));
  SensorModel sensor = load_sensor_model(sc.sensor_model);
  sensor.roi = *sc.roi;
  const TeachMotion motion(sc);
  const Nanos t0 = motion.duration_ns() / 3;
  auto pose = [&](double off) { return motion.T_B_S(t0 + static_cast<Nanos>(off)); };
  const auto hit = find_seam_hit(sensor, sc.seam, pose, 0.0);
  ASSERT_TRUE(hit.has_value());
  const Transform T = pose(hit->offset_ns);
  EXPECT_NEAR((T.inverse() * sc.seam.point_B(hit->s_mm)).x(), 0.0, 1e-6);
  EXPECT_NEAR(hit->offset_ns,
              sensor.readout.column_offset_ns(hit->column - sensor.roi.x, sensor.roi), 0.05);
}

RunReport run(const SimScenario& sc, const RunOptions& opt_in) {
  const Kinematics k(load_robot_model(sc.robot_model));
  SensorModel sensor = load_sensor_model(sc.sensor_model);
  if (sc.roi) sensor.roi = *sc.roi;
  const RobotSim robot = simulate_robot(sc, k);
  IdealCamera cam(sensor, sc.seam, sc.measurement_noise_mm, sc.seed + 17);
  RunOptions opt = opt_in;
  opt.sync.T_N_S = sc.T_N_S;
  return run_in_process(sc, sensor, robot, cam, opt);
}

RunOptions calibrated(const RunReport& truth_run) {
  RunOptions o;
  o.sync.delta_T_ns = static_cast<Nanos>(std::llround(truth_run.true_delta_T_ns));
  o.sync.d_net_ns = static_cast<Nanos>(std::llround(truth_run.true_d_net_ns));
  return o;
}

TEST(InProcess, PerFrameModeMeetsTheTargetsAndBeatsFixedDelay) {
  const SimScenario sc = load_sim_scenario(scenario("teach_s_curve.yaml"));
  const RunReport first = run(sc, RunOptions{});
  const RunReport rep = run(sc, calibrated(first));
  const ErrorSummary& fixed = rep.modes[0].summary;
  const ErrorSummary& frame = rep.modes[1].summary;
  ASSERT_GT(frame.points, 100u);
  EXPECT_LT(frame.perp_rms_mm, kPerFramePerpRmsMm);
  EXPECT_LT(frame.along_rms_mm, kPerFrameAlongRmsMm);
  EXPECT_GT(fixed.along_rms_mm, kAlongImprovementFactor * frame.along_rms_mm);
}

TEST(InProcess, ClockOffsetsDoNotChangeTheResult) {
  // Moving either clock by hours changes nothing on the robot side: no code
  // compares a sensor-clock time with a robot-clock time.
  SimScenario sc = load_sim_scenario(scenario("teach_s_curve.yaml"));
  const RunReport a = run(sc, RunOptions{});
  sc.timing.sensor_clock_offset_ns += 3 * 3600 * kNanosPerSecond + 17;
  sc.timing.robot_clock_offset_ns -= 5 * 3600 * kNanosPerSecond + 3;
  const RunReport b = run(sc, RunOptions{});
  for (int m = 0; m < kSyncModeCount; ++m) {
    ASSERT_EQ(a.modes[m].errors.size(), b.modes[m].errors.size());
    EXPECT_NEAR(a.modes[m].summary.perp_rms_mm, b.modes[m].summary.perp_rms_mm, 1e-9);
    EXPECT_NEAR(a.modes[m].summary.along_rms_mm, b.modes[m].summary.along_rms_mm, 1e-9);
  }
}

TEST(InProcess, TenPercentLossThinsTheBufferButKeepsTheAccuracy) {
  SimScenario sc = load_sim_scenario(scenario("teach_s_curve.yaml"));
  const RunReport clean = run(sc, RunOptions{});
  sc.timing.trigger_loss = 0.05;
  sc.timing.result_loss = 0.05;
  const RunReport lossy = run(sc, calibrated(clean));
  EXPECT_EQ(lossy.cycles, clean.cycles);  // the loop never waited
  EXPECT_GT(lossy.stats.lost, lossy.stats.triggers_sent / 20);
  EXPECT_EQ(lossy.stats.results + lossy.stats.lost, lossy.stats.triggers_sent)
      << "late " << lossy.stats.late << " unknown " << lossy.stats.unknown << " dup "
      << lossy.stats.duplicates;
  const ErrorSummary& frame = lossy.modes[1].summary;
  EXPECT_LT(frame.points, clean.modes[1].summary.points);
  EXPECT_GT(frame.points, clean.modes[1].summary.points * 8 / 10);
  EXPECT_LT(frame.perp_rms_mm, kPerFramePerpRmsMm);
  EXPECT_LT(frame.along_rms_mm, kPerFrameAlongRmsMm);
}

}  // namespace
}  // namespace seamtrack::robot

namespace seamtrack::robot {
namespace {

TEST(StepSimulator, ClosedLoopStepsDeliverSynchronisedSeamLocations) {
  // Drive the stepwise simulator with the open-loop teach setpoints: the
  // seam locations it hands over lie on the true seam.
  const SimScenario sc = load_sim_scenario(scenario_dir() / "teach_s_curve.yaml");
  const Kinematics k(load_robot_model(sc.robot_model));
  SensorModel sensor = load_sensor_model(sc.sensor_model);
  sensor.roi = *sc.roi;
  const TeachMotion motion(sc);
  IdealCamera cam(sensor, sc.seam, sc.measurement_noise_mm, 3);
  SyncParams sync;
  sync.T_N_S = sc.T_N_S;
  sync.d_net_ns = sc.timing.wire_delay_ns + sc.timing.wire_jitter_ns / 2;
  const Transform T_S_N = sc.T_N_S.inverse();
  JointVector q = *k.inverse_nearest(motion.T_B_S(0) * T_S_N, k.model().q_home);
  StepSimulator sim(sc, sensor, k, cam, sync, q);
  std::vector<SeamLocation> arrived;
  for (Nanos t = kRobotCycleNs; t <= motion.duration_ns(); t += kRobotCycleNs) {
    q = *k.inverse_nearest(motion.T_B_S(t) * T_S_N, q);
    sim.robot_step(q);
    sim.sensor_cycle(arrived);
  }
  ASSERT_GT(arrived.size(), 100u);
  double sum2 = 0.0;
  int n = 0;
  for (const SeamLocation& l : arrived) {
    const double s = sc.seam.project(l.p_B, 0.5 * sc.seam.length_mm());
    if (s < 0.0 || s > sc.seam.length_mm()) continue;
    sum2 += (l.p_B - sc.seam.point_B(s)).squaredNorm();
    ++n;
  }
  ASSERT_GT(n, 100);
  EXPECT_LT(std::sqrt(sum2 / n), kPerFramePerpRmsMm);
  for (std::size_t i = 1; i < arrived.size(); ++i) EXPECT_GT(arrived[i].seq, arrived[i - 1].seq);
}

}  // namespace
}  // namespace seamtrack::robot
