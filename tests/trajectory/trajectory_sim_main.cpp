// trajectory_sim: runs one of the four procedures closed loop in the
// in-process simulation and prints the procedures' figures; writes the PNG.
//   trajectory_sim --procedure teach-unknown --png teach-unknown.png
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "seamtrack/core/config.hpp"
#include "sim_scenes.hpp"

using namespace seamtrack;
using namespace seamtrack::robot;
using namespace seamtrack::robot::testing;

int main(int argc, char** argv) {
  CLI::App app{"Closed-loop simulation of the trajectory-based control procedures"};
  std::string procedure_name = "teach-unknown", png, shape_name,
              sensor_path = default_sensor_path();
  double speed = 250.0, unreliable = 0.05, loss = 0.05, noise_mm = 0.005, servo_hz = -1.0;
  std::uint64_t seed = 1;
  double pursuit = -1.0, share = -1.0, accel = -1.0, window = -1.0, omega = -1.0, spacing = -1.0;
  long stop_answering = -1;
  bool ideal_sync = false;
  bool linear_sync = false;
  app.add_option("--procedure", procedure_name,
                 "teach-known, teach-unknown, track-known, track-unknown");
  app.add_option("--seam", shape_name,
                 "s-curve-10 (teaching default) or gentle-s (tracking default)");
  app.add_option("--speed", speed, "mm/s");
  app.add_option("--unreliable", unreliable, "fraction of spatter measurements");
  app.add_option("--loss", loss, "fraction of lost result packets");
  app.add_option("--noise", noise_mm, "ideal camera noise on y_S and z_S (mm)");
  app.add_option("--servo-shaping-hz", servo_hz,
                 "joint servo bandwidth for setpoint shaping (0 off; default the robot's)");
  app.add_option("--stop-answering-after", stop_answering,
                 "the sensor stops answering after N triggers");
  app.add_option("--sensor", sensor_path, "sensor model");
  app.add_option("--seed", seed);
  app.add_flag("--ideal-sync", ideal_sync,
               "diagnostic: synchronise with the true joints at the true time");
  app.add_flag("--linear-sync", linear_sync,
               "the robot reports positions only: straight-line joint interpolation "
               "(default: Hermite with the reported joint velocities)");
  app.add_option("--pursuit", pursuit, "teach-unknown: aim this far ahead on the estimate (mm)");
  app.add_option("--curvature-share", share,
                 "teach-unknown: share of the measured curvature followed ahead (0..1)");
  app.add_option("--accel", accel, "accel = decel (mm/s^2)");
  app.add_option("--prediction-window", window, "seam buffer end-fit window (mm)");
  app.add_option("--omega", omega, "angular velocity limit (rad/s)");
  app.add_option("--spacing", spacing, "spacing of appended locations (mm)");
  app.add_option("--png", png, "write the plot here");
  CLI11_PARSE(app, argc, argv);

  const auto procedure = procedure_from_string(procedure_name);
  if (!procedure) {
    std::cerr << "unknown procedure '" << procedure_name
              << "' (teach-known, teach-unknown, track-known, track-unknown)\n";
    return 2;
  }
  const bool track = *procedure == Procedure::kTrackKnown || *procedure == Procedure::kTrackUnknown;
  SeamShape shape = track ? SeamShape::kGentleS : SeamShape::kSCurve10;
  if (shape_name == "s-curve-10") {
    shape = SeamShape::kSCurve10;
  } else if (shape_name == "gentle-s") {
    shape = SeamShape::kGentleS;
  } else if (!shape_name.empty()) {
    std::cerr << "unknown seam '" << shape_name << "' (s-curve-10, gentle-s)\n";
    return 2;
  }
  try {
    const Kinematics kin(load_robot_model(default_robot_model_path()));
    const SensorModel sensor = load_sensor_model(sensor_path);
    Scene scene = make_scene(*procedure, shape, kin, speed);
    SimWorldConfig world = default_world(unreliable, loss, seed);
    world.answer_triggers = stop_answering;
    world.ideal_sync = ideal_sync;
    world.joint_velocities = !linear_sync;
    if (pursuit > 0) scene.options.pursuit_mm = pursuit;
    if (share >= 0) scene.options.prediction_curvature_share = share;
    if (accel > 0) scene.options.motion.accel_mm_s2 = scene.options.motion.decel_mm_s2 = accel;
    if (window > 0) scene.options.seam.prediction_window_mm = window;
    if (omega > 0) scene.options.motion.angular_velocity_rad_s = omega;
    if (spacing > 0) scene.options.location_spacing_mm = spacing;
    scene.options.servo_natural_hz = servo_hz < 0.0 ? world.dynamics.natural_hz : servo_hz;
    scene.options.servo_damping = world.dynamics.damping;
    const SceneRun run = run_scene(scene, kin, sensor, world, nullptr, noise_mm);
    std::printf("seam %s, %.1f mm long, speed %.0f mm/s, spatter %.0f %%, loss %.0f %%\n",
                shape == SeamShape::kSCurve10 ? "s-curve-10" : "gentle-s", scene.seam.length_mm(),
                speed, unreliable * 100, loss * 100);
    std::printf("triggers %zu, results lost %zu, spatter frames %zu\n", run.triggers, run.lost,
                run.spatter);
    std::cout << format_report(run.report);
    if (!png.empty()) {
      std::string err;
      if (!write_procedure_png(run.report, png, &err)) {
        std::cerr << err << "\n";
        return 1;
      }
      std::printf("wrote %s\n", png.c_str());
    }
    return run.report.completed ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "trajectory_sim: " << e.what() << "\n";
    return 1;
  }
}
