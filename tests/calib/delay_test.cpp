// Delay estimation (the paper's section 5): synthetic series with a known
// lag, and the robot simulator's 1 Hz sine experiment with 3.4 ms injected.
#include "seamtrack/calib/delay.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "seamtrack/robot/sim_run.hpp"

namespace seamtrack::calib {
namespace {

constexpr double kTargetDelayTolNs = 10'000.0;  // the delay target: DeltaT within 10 us
constexpr double kSyntheticTolNs = 2'000.0;     // noise-free synthetic data, 4 ms grid
constexpr double kInjectedDeltaTNs = 3.4e6;

// r(t) = 2 sin(2 pi t), robot samples every 4 ms; the sensor sees -r(t + lag).
void synthetic(double lag_ns, double jitter_ns, TimeSeries* robot, TimeSeries* sensor) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> j(0.0, jitter_ns);
  auto r = [](double t_ns) { return 2.0 * std::sin(2.0 * std::numbers::pi * t_ns * 1e-9); };
  for (Nanos t = 0; t <= 10 * kNanosPerSecond; t += kRobotCycleNs) {
    robot->t_ns.push_back(t + 1'000'000'000'000);
    robot->value.push_back(r(static_cast<double>(t)));
  }
  for (Nanos t = 100'000'000; t < 9 * kNanosPerSecond; t += 2 * kRobotCycleNs) {
    const double extra = jitter_ns > 0 ? j(rng) - 0.5 * jitter_ns : 0.0;  // zero-mean
    sensor->t_ns.push_back(t + 1'000'000'000'000);
    sensor->value.push_back(-r(static_cast<double>(t) + lag_ns + extra) + 0.3);
  }
}

TEST(DelayEstimate, RecoversAKnownLagBelowTheSampleSpacing) {
  for (double lag : {3.4e6, 1.234e6, 7.777e6}) {
    TimeSeries robot, sensor;
    synthetic(lag, 0.0, &robot, &sensor);
    const DelayEstimate e = estimate_delay(robot, sensor);
    ASSERT_TRUE(e.ok) << e.error;
    EXPECT_NEAR(e.delay_ns, lag, kSyntheticTolNs);
    EXPECT_EQ(e.sign, -1.0);
    EXPECT_EQ(e.lag_step_ns, kRobotCycleNs);
  }
}

TEST(DelayEstimate, ZeroMeanJitterDoesNotBiasIt) {
  TimeSeries robot, sensor;
  synthetic(3.4e6, 0.5e6, &robot, &sensor);
  const DelayEstimate e = estimate_delay(robot, sensor);
  ASSERT_TRUE(e.ok) << e.error;
  EXPECT_NEAR(e.delay_ns, 3.4e6, kTargetDelayTolNs);
}

TEST(DelayEstimate, RefusesSeriesOnDifferentClocks) {
  TimeSeries robot, sensor;
  synthetic(3.4e6, 0.0, &robot, &sensor);
  for (Nanos& t : sensor.t_ns) t -= 1'000 * kNanosPerSecond;  // sensor clock by mistake
  const DelayEstimate e = estimate_delay(robot, sensor);
  EXPECT_FALSE(e.ok);
  EXPECT_NE(e.error.find("overlap"), std::string::npos) << e.error;
}

// d_net comes from the same frames with t_seam - t_rx removed; over seeds
// 1..10 its error was at most 11.8 us (seed 9), DeltaT's at most 9.3 us.
constexpr double kDnetTolNs = 15'000.0;
constexpr int kSeeds = 10;

TEST(DelayEstimate, SimulatedSineExperimentGivesDeltaTAndDnetForEverySeed) {
  using namespace seamtrack::robot;
  SimScenario sc = load_sim_scenario(scenario_dir() / "delay_sine.yaml");
  const Kinematics k(load_robot_model(sc.robot_model));
  SensorModel sensor = load_sensor_model(sc.sensor_model);
  if (sc.roi) sensor.roi = *sc.roi;
  double sum_sq = 0.0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    sc.seed = static_cast<std::uint64_t>(seed);
    const RobotSim robot = simulate_robot(sc, k);
    IdealCamera cam(sensor, sc.seam, sc.measurement_noise_mm, sc.seed + 17);
    RunOptions opt;
    opt.sync.T_N_S = sc.T_N_S;
    const RunReport rep = run_in_process(sc, sensor, robot, cam, opt);
    const LateralRecording lr = record_lateral(sc, robot, rep);
    DelayRecording rec;
    rec.robot.t_ns = lr.robot_t_ns;
    rec.robot.value = lr.robot_lateral_mm;
    rec.t_send_ns = lr.t_send_ns;
    rec.seam_offset_ns = lr.seam_offset_ns;
    rec.y_mm = lr.y_mm;
    const DelayCalibration cal = calibrate_delays(rec);
    ASSERT_TRUE(cal.delta_T.ok) << "seed " << seed << ": " << cal.delta_T.error;
    ASSERT_TRUE(cal.d_net.ok) << "seed " << seed << ": " << cal.d_net.error;
    // The injected mean delay is 3.4 ms by construction of the scenario; the
    // realised mean over these frames is what the estimate should find.
    EXPECT_NEAR(rep.true_delta_T_ns, kInjectedDeltaTNs, kTargetDelayTolNs) << "seed " << seed;
    EXPECT_NEAR(cal.delta_T.delay_ns, rep.true_delta_T_ns, kTargetDelayTolNs) << "seed " << seed;
    EXPECT_NEAR(cal.d_net.delay_ns, rep.true_d_net_ns, kDnetTolNs) << "seed " << seed;
    const double e = cal.delta_T.delay_ns - rep.true_delta_T_ns;
    sum_sq += e * e;
  }
  // Not one lucky seed: the RMS over all of them well inside the target too
  // (measured 4.7 us).
  EXPECT_LT(std::sqrt(sum_sq / kSeeds), 0.6 * kTargetDelayTolNs);
}

}  // namespace
}  // namespace seamtrack::calib
