// seamtrack calib delay: the paper's section 5 delay calibration, on recorded
// CSV data (robot/README.md, "Delay calibration") or on the robot simulator.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "command.hpp"
#include "output.hpp"
#include "seamtrack/calib/delay.hpp"
#include "seamtrack/robot/sim_run.hpp"

namespace seamtrack::cli {
namespace {

// The widest lag searched: a robot-sensor delay is milliseconds; a second is
// a wrong unit.
constexpr double kMaxLagMs = 1000.0;

struct DelayArgs {
  std::string robot_csv;
  std::string sensor_csv;
  std::string simulate;  // scenario file, "" = off
  bool simulate_flag = false;
  std::string write_csv;
  double min_lag_ms = 0.0;
  double max_lag_ms = 20.0;
  bool json = false;
  bool force = false;
};

void print_estimate(const char* what, const calib::DelayEstimate& e) {
  if (!e.ok) {
    std::printf("  %-8s FAILED: %s\n", what, e.error.c_str());
    return;
  }
  std::printf("  %-8s %10.3f us   (peak correlation %+.6f, %zu samples, grid %.1f ms)\n", what,
              e.delay_ns * 1e-3, e.peak_correlation, e.samples, ns_to_ms(e.lag_step_ns));
}

nlohmann::json estimate_json(const calib::DelayEstimate& e) {
  if (!e.ok) return {{"ok", false}, {"error", e.error}};
  return {{"ok", true},
          {"delay_ns", e.delay_ns},
          {"peak_correlation", e.peak_correlation},
          {"samples", e.samples},
          {"lag_step_ns", e.lag_step_ns}};
}

// Options that contradict each other or are out of range; empty when none.
std::string check_options(const DelayArgs& a) {
  const bool sim = a.simulate_flag || !a.simulate.empty();
  if (sim && !a.robot_csv.empty())
    return "--robot conflicts with --simulate: the simulator records its own CSVs (drop one)";
  if (sim && !a.sensor_csv.empty())
    return "--sensor conflicts with --simulate: the simulator records its own CSVs (drop one)";
  if (!a.simulate.empty() && !a.simulate_flag)
    return "--scenario needs --simulate (it names the simulator's scenario)";
  if (!a.write_csv.empty() && !sim)
    return "--write-csv needs --simulate (it writes the simulated recording)";
  if (!sim && (a.robot_csv.empty() || a.sensor_csv.empty()))
    return "give --robot and --sensor CSV files, or --simulate";
  if (!(std::isfinite(a.min_lag_ms) && a.min_lag_ms >= 0.0 && a.min_lag_ms <= kMaxLagMs))
    return "--min-lag-ms must be in [0, 1000] ms";
  if (!(std::isfinite(a.max_lag_ms) && a.max_lag_ms > a.min_lag_ms && a.max_lag_ms <= kMaxLagMs))
    return "--max-lag-ms must be above --min-lag-ms and at most 1000 ms";
  return {};
}

int run_delay(const DelayArgs& a) {
  if (const std::string why = check_options(a); !why.empty()) {
    std::fprintf(stderr, "seamtrack calib delay: %s\n", why.c_str());
    return 2;
  }
  calib::DelayRecording rec;
  double true_delta = 0.0, true_net = 0.0;
  const bool sim = a.simulate_flag || !a.simulate.empty();
  if (sim) {
    const std::filesystem::path file = a.simulate.empty()
                                           ? robot::scenario_dir() / "delay_sine.yaml"
                                           : std::filesystem::path(a.simulate);
    require_input_file(file);
    const robot::SimScenario sc = robot::load_sim_scenario(file);
    const robot::Kinematics k(robot::load_robot_model(sc.robot_model));
    SensorModel sensor = load_sensor_model(sc.sensor_model);
    if (sc.roi) sensor.roi = *sc.roi;
    const robot::RobotSim rsim = robot::simulate_robot(sc, k);
    robot::IdealCamera cam(sensor, robot::true_seam(sc), sc.measurement_noise_mm, sc.seed + 17);
    robot::RunOptions opt;
    opt.sync.T_N_S = sc.T_N_S;
    const robot::RunReport rep = robot::run_in_process(sc, sensor, rsim, cam, opt);
    const robot::LateralRecording lr = robot::record_lateral(sc, rsim, rep);
    rec.robot.t_ns = lr.robot_t_ns;
    rec.robot.value = lr.robot_lateral_mm;
    rec.t_send_ns = lr.t_send_ns;
    rec.seam_offset_ns = lr.seam_offset_ns;
    rec.y_mm = lr.y_mm;
    true_delta = rep.true_delta_T_ns;
    true_net = rep.true_d_net_ns;
    if (!a.json) {
      std::printf(
          "simulated %s: %zu joint samples, %zu sensor results (robot clock offset %+.6f s, sensor "
          "%+.6f s)\n",
          file.string().c_str(), rec.robot.size(), rec.t_send_ns.size(),
          ns_to_s(sc.timing.robot_clock_offset_ns), ns_to_s(sc.timing.sensor_clock_offset_ns));
    }
    if (!a.write_csv.empty()) {
      std::string why;
      auto staged = StagedDir::prepare(a.write_csv, a.force, "--write-csv", &why);
      if (!staged) {
        std::fprintf(stderr, "seamtrack calib delay: %s\n", why.c_str());
        return 2;
      }
      calib::write_delay_csv(rec, staged->work() / "delay_robot.csv",
                             staged->work() / "delay_sensor.csv");
      if (!staged->commit(&why)) {
        std::fprintf(stderr, "seamtrack calib delay: %s\n", why.c_str());
        return 1;
      }
      const auto dir = std::filesystem::path(a.write_csv);
      if (!a.json)
        std::printf("wrote %s and %s\n", (dir / "delay_robot.csv").c_str(),
                    (dir / "delay_sensor.csv").c_str());
    }
  } else {
    require_input_file(a.robot_csv);
    require_input_file(a.sensor_csv);
    try {
      rec = calib::read_delay_csv(a.robot_csv, a.sensor_csv);
    } catch (const std::runtime_error& e) {
      std::fprintf(stderr, "seamtrack calib delay: %s\n", e.what());
      return 2;
    }
  }
  calib::DelayOptions o;
  o.min_lag_ns = ms_to_ns(a.min_lag_ms);
  o.max_lag_ns = ms_to_ns(a.max_lag_ms);
  const calib::DelayCalibration cal = calib::calibrate_delays(rec, o);
  if (a.json) {
    nlohmann::json j = {{"delta_T", estimate_json(cal.delta_T)},
                        {"d_net", estimate_json(cal.d_net)}};
    if (sim) j["truth"] = {{"delta_T_ns", true_delta}, {"d_net_ns", true_net}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("delay calibration (cross-correlation, parabolic sub-sample peak):\n");
    print_estimate("DeltaT", cal.delta_T);
    print_estimate("d_net", cal.d_net);
    if (sim) {
      std::printf(
          "  truth    DeltaT %10.3f us, d_net %10.3f us (means over the simulated frames)\n",
          true_delta * 1e-3, true_net * 1e-3);
      if (cal.delta_T.ok && cal.d_net.ok) {
        std::printf("  error    DeltaT %+9.3f us, d_net %+9.3f us\n",
                    (cal.delta_T.delay_ns - true_delta) * 1e-3,
                    (cal.d_net.delay_ns - true_net) * 1e-3);
      }
    }
    if (cal.delta_T.ok && cal.d_net.ok) {
      std::printf("sync parameters: delta_T_ns: %lld, d_net_ns: %lld\n",
                  static_cast<long long>(std::llround(cal.delta_T.delay_ns)),
                  static_cast<long long>(std::llround(cal.d_net.delay_ns)));
    }
  }
  return cal.delta_T.ok && cal.d_net.ok ? 0 : 1;
}

void setup_calib_delay(CLI::App& app) {
  CLI::App* calib =
      subcommand_group(app, "calib", "Calibration (hand-eye, intrinsics, laser plane, delay)");
  auto* d = calib->add_subcommand("delay",
                                  "Time delay DeltaT and wire delay d_net from a sine across a "
                                  "straight seam (paper section 5)");
  static DelayArgs args;
  d->add_option("--robot", args.robot_csv, "robot CSV: t_ns,lateral_mm (robot clock)");
  d->add_option("--sensor", args.sensor_csv, "sensor CSV: t_send_ns,seam_offset_ns,y_mm");
  d->add_flag("--simulate", args.simulate_flag,
              "run the experiment in the robot simulator (robot/scenarios/delay_sine.yaml)");
  d->add_option("--scenario", args.simulate, "with --simulate: another scenario file");
  d->add_option("--write-csv", args.write_csv,
                "with --simulate: write the recorded CSVs into this directory");
  d->add_option("--min-lag-ms", args.min_lag_ms, "smallest DeltaT searched (ms)");
  d->add_option("--max-lag-ms", args.max_lag_ms, "largest DeltaT searched (ms)");
  d->add_flag("--json", args.json, "print one JSON object");
  d->add_flag("--force", args.force, "replace an existing --write-csv folder");
  d->callback([] {
    try {
      set_exit_code(run_delay(args));
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "seamtrack calib delay: %s\n", e.what());
      set_exit_code(2);
    }
  });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_calib_delay)
