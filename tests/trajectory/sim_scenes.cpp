#include "sim_scenes.hpp"

#include <cmath>
#include <stdexcept>

namespace seamtrack::robot::testing {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kTruthStepMm = 0.25;
constexpr double kApproxStepMm = 5.0;

}  // namespace

std::string default_sensor_path() {
#ifdef SEAMTRACK_SOURCE_DIR
  return std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml";
#else
  return "testdata/sensor.yaml";
#endif
}

Scene make_scene(Procedure procedure, SeamShape shape, const Kinematics& kin, double speed_mm_s) {
  Scene sc;
  const ToolGeometry tool = default_tool_geometry();
  const Transform T_B_L_home = kin.forward(kin.model().q_home) * tool.T_N_L;
  // Path frame P: origin at the seam start, x_P = x_B, z_P = -z_B (into the
  // plate lying on the table, sim.hpp's convention), y_P = -y_B.
  Transform T_B_P = Transform::Identity();
  T_B_P.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  T_B_P.translation() = T_B_L_home.translation() + Eigen::Vector3d(-40.0, 0.0, 0.0);
  std::vector<PathPiece> pieces;
  if (shape == SeamShape::kSCurve10) {
    pieces = {{20.0, 0.0},
              {10.0 * 90 * kDeg, 10.0},
              {10.0 * 90 * kDeg, -10.0},
              {25.0 * 45 * kDeg, 25.0},
              {20.0, 0.0}};
  } else {
    pieces = {{30.0, 0.0}, {80.0 * 40 * kDeg, 80.0}, {60.0 * 60 * kDeg, -60.0}, {30.0, 0.0}};
  }
  sc.seam = SeamCurve(T_B_P, pieces);
  for (double s = 0.0; s <= sc.seam.length_mm() + 1e-9; s += kTruthStepMm) {
    sc.truth_B.push_back(sc.seam.point_B(s));
  }

  ProcedureOptions& o = sc.options;
  o.procedure = procedure;
  o.motion.velocity_mm_s = speed_mm_s;
  o.tool = tool;
  o.surface_normal_B = Eigen::Vector3d::UnitZ();
  o.start_p_B = sc.seam.point_B(0.0);
  o.start_dir_B = sc.seam.tangent_B(0.0);
  o.seam_length_mm = sc.seam.length_mm();
  if (procedure == Procedure::kTeachUnknown) {
    // Teaching moves only the sensor: a shorter committed path (stopping
    // distance) and denser locations keep the prediction short.
    o.motion.accel_mm_s2 = o.motion.decel_mm_s2 = 20000.0;
    o.location_spacing_mm = 0.5;
    o.pursuit_mm = 4.0;
    o.prediction_curvature_share = 0.0;  // the straight tangent ahead (procedures.hpp)
  }
  if (procedure == Procedure::kTeachKnown || procedure == Procedure::kTrackKnown) {
    const Eigen::Vector3d shift(0.3, -0.4, 0.2);
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(0.3 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d p0 = sc.seam.point_B(0.0);
    for (double s = 0.0; s <= sc.seam.length_mm() + 1e-9; s += kApproxStepMm) {
      o.approx_path_B.push_back(p0 + R * (sc.seam.point_B(s) - p0) + shift);
    }
  }
  // Start at rest where the procedure wants the tool.
  ProcedureController probe(o, kin);
  auto q = kin.inverse_nearest(probe.start_T_B_N(), kin.model().q_home);
  if (!q) throw std::runtime_error("scene: start pose out of reach");
  sc.q_start = *q;
  return sc;
}

SimWorldConfig default_world(double unreliable, double loss, std::uint64_t seed) {
  SimWorldConfig w;
  w.unreliable_fraction = unreliable;
  w.result_loss = loss;
  w.seed = seed;
  return w;
}

SceneRun run_scene(const Scene& scene, const Kinematics& kin, const SensorModel& sensor,
                   const SimWorldConfig& world, SimCamera* camera, double ideal_noise_mm) {
  std::unique_ptr<IdealCamera> ideal;
  if (camera == nullptr) {
    ideal = std::make_unique<IdealCamera>(sensor, scene.seam, ideal_noise_mm, world.seed + 17);
    camera = ideal.get();
  }
  SimWorld w(kin, sensor, scene.options.tool, *camera, world, scene.q_start);
  ProcedureIo io = w.io();
  SceneRun run;
  run.report = run_procedure(scene.options, kin, scene.q_start, io, scene.truth_B);
  run.triggers = w.triggers();
  run.lost = w.lost();
  run.spatter = w.spatter();
  return run;
}

}  // namespace seamtrack::robot::testing
