// Scenes for the procedures in simulation: the seams the targets
// name, placed under an RX160 at its welding pose, the prior knowledge each
// procedure gets, and one call that runs a scene closed loop in SimWorld.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/robot/kinematics.hpp"
#include "seamtrack/robot/procedures.hpp"
#include "seamtrack/robot/seam_curve.hpp"
#include "sim_world.hpp"

namespace seamtrack::robot::testing {

enum class SeamShape {
  kSCurve10,  // straight 20, +R10 90 deg, -R10 90 deg, +R25 45 deg, straight 20 (teaching)
  kGentleS,   // straight 30, +R80 40 deg, -R60 60 deg, straight 30 (tracking)
};

struct Scene {
  SeamCurve seam;
  std::vector<Eigen::Vector3d> truth_B;  // dense polyline of the seam, 0.25 mm
  ProcedureOptions options;
  JointVector q_start = JointVector::Zero();
};

// The seam starts under the laser tool at the RX160's home pose; the plate's
// normal is +z_B. Known procedures get the seam sampled every 5 mm, displaced
// by a placement error of (0.3, -0.4, 0.2) mm and 0.3 deg about z_B (an
// approximately known CAD path); unknown ones only the start point and the
// initial direction.
Scene make_scene(Procedure procedure, SeamShape shape, const Kinematics& kinematics,
                 double speed_mm_s = 250.0);

// The paper's sensor timing with seamtrack's per-frame sync; realistic robot.
SimWorldConfig default_world(double unreliable, double loss, std::uint64_t seed);

// Runs the scene with the given camera (nullptr: the geometric IdealCamera
// with noise_mm on y_S and z_S). Fills *world_out figures if not null.
struct SceneRun {
  ProcedureReport report;
  std::size_t triggers = 0, lost = 0, spatter = 0;
};
SceneRun run_scene(const Scene& scene, const Kinematics& kinematics, const SensorModel& sensor,
                   const SimWorldConfig& world, SimCamera* camera = nullptr,
                   double ideal_noise_mm = 0.005);

std::string default_sensor_path();

}  // namespace seamtrack::robot::testing
