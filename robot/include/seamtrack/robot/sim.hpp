// The robot simulator: a scenario (seam path in B, joint type, motion,
// robot dynamics, timing, clocks), the robot's true joint trajectory from a
// 250 Hz joint position controller with second-order joint dynamics, encoder
// noise on the measured joints, and the true continuous sensor pose T_B_S(tau)
// that drives the simulated camera (each image column sees the pose at its
// own sample time).
//
// Time: tau is the simulator's TRUE time (ns since the start of the motion).
// The robot clock reads tau + robot_clock_offset_ns, the sensor clock
// tau + sensor_clock_offset_ns; the two offsets are deliberately far apart
// (default 1000 s + a fraction) so that code that mixes the clocks produces
// errors of kilometres, not microns. Only the simulator (and the ground-truth
// evaluation) ever converts between them.
//
// Units: mm, rad, ns. Frames: B, N, S (docs/conventions.md, "The seam point and its angle"); the
// seam path's plane frame P has z_P into the material (the workpiece frame W of sim/workpiece.hpp),
// so a plate lying on a table has z_P = -z_B.
//
// Memory: RobotSim::run() allocates the dense trajectory once (one state per
// integration step); queries do not allocate. Plain values, no threads,
// sockets or clocks; const methods are thread safe.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "seamtrack/core/config.hpp"
#include "seamtrack/core/schema.hpp"
#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/time.hpp"
#include "seamtrack/core/transform.hpp"
#include "seamtrack/robot/joint_history.hpp"
#include "seamtrack/robot/kinematics.hpp"
#include "seamtrack/robot/seam_curve.hpp"

namespace seamtrack::robot {

// Timing of one trigger's path (docs/conventions.md, "Time").
struct TimingModel {
  Nanos send_latency_ns = 20'000;           // joint read -> trigger stamped and sent
  Nanos wire_delay_ns = 100'000;            // t_send -> t_rx, fixed part
  Nanos wire_jitter_ns = 20'000;            // + uniform [0, this)
  Nanos camera_start_latency_ns = 500'000;  // t_rx -> t_start, fixed part
  Nanos sensor_jitter_ns = 500'000;         // + uniform [0, this) (the paper's 0.5 ms)
  Nanos processing_ns = 700'000;            // end of readout -> result sent
  Nanos robot_clock_offset_ns = 1'000 * kNanosPerSecond + 123'456'789;
  Nanos sensor_clock_offset_ns = -37 * kNanosPerSecond + 987'654'321;
  double trigger_loss = 0.0;  // probability that a trigger never arrives
  double result_loss = 0.0;   // probability that a result never arrives
};

struct RobotDynamics {
  double natural_hz = 25.0;  // joint servo bandwidth (below the arm's ~20-40 Hz modes)
  double damping = 0.8;
  double encoder_noise_rad = 2e-6;  // Gaussian, per joint and sample
  Nanos integration_step_ns = 50'000;
};

struct MotionSpec {
  double speed_mm_s = 250.0;
  double accel_mm_s2 = 5'000.0;
  double lead_mm = 8.0;               // L1 before the seam start, L2 after its end
  double lateral_amplitude_mm = 0.0;  // sine across the seam (y_S), 0: none
  double lateral_frequency_hz = 1.0;
  double duration_s = 0.0;  // with speed 0: how long the sine runs
};

struct SimScenario {
  std::string source;
  std::string name;
  std::filesystem::path robot_model;   // resolved path
  std::filesystem::path sensor_model;  // resolved path
  std::optional<Roi> roi;              // overrides the sensor model's ROI
  Transform T_N_S = Transform::Identity();
  SeamCurve seam;
  JointType joint = JointType::kButt;
  double gap_mm = 0.0;  // butt gap / V-groove root gap, for the renderer
  // V-groove cross-section (seam keys depth_mm, opening_angle_deg,
  // plate_thickness_mm; the demo hands the same values to the renderer's
  // workpiece, sim/workpiece.hpp): the V's depth below the plate surface,
  // its full opening angle, and the plates' thickness.
  double depth_mm = 2.5;
  double opening_angle_deg = 60.0;
  double plate_thickness_mm = 3.0;
  MotionSpec motion;
  RobotDynamics dynamics;
  TimingModel timing;
  int trigger_every_cycles = 1;         // 1: a trigger every 4 ms
  double measurement_noise_mm = 0.003;  // ideal camera: sigma of p_S's y and z
  std::uint64_t seed = 1;
};

// Reads a scenario file (keys in robot/README.md); paths in it are relative
// to the file. Throws ConfigError naming the file, the key and the reason.
SimScenario load_sim_scenario(const std::filesystem::path& file);
// The keys of a robot scenario with their ranges (parse_sim_scenario checks
// the whole file against it first; `seamtrack schema robot-scenario` prints it).
const FileSchema& sim_scenario_schema();
SimScenario parse_sim_scenario(const ConfigNode& root, const std::filesystem::path& base_dir);
// The scenarios shipped in robot/scenarios/.
std::filesystem::path scenario_dir();

// The seam point of the scenario's joint in the workpiece frame W of the
// seam path (x_W along the path, z_W = z_P into the material, origin on the
// path, which is the plate surface: sim/workpiece.hpp), as docs/conventions.md
// section 2 defines it: (y_W, z_W) = (0, 0) for butt (midpoint of the top
// edges), lap (the inner corner) and fillet (the face lines' intersection);
// (0, depth_mm) for a V-groove (the root, the middle of the root gap).
Eigen::Vector2d seam_point_W(const SimScenario& scenario);

// The curve the seam point sweeps when the joint's cross-section is swept
// along `path` (a path on the plate surface, like scenario.seam): the path
// moved by seam_point_W along z_P (every seam point above lies at y_W = 0,
// so the move is exact for curved paths too).
SeamCurve seam_point_curve(const SimScenario& scenario, const SeamCurve& path);

// The TRUE seam: seam_point_curve(scenario, scenario.seam). The cameras'
// ground truth, the errors, and the taught motion's L1 -> L2 use it; the
// renderer's workpiece is placed by scenario.seam itself.
SeamCurve true_seam(const SimScenario& scenario);

// The taught motion: the sensor frame S moves along the straight line L1 -> L2
// (the least-squares line through the TRUE seam, true_seam(): for a V-groove
// the root line, as an integrator teaches it; extended by lead_mm at both ends)
// with a trapezoidal speed profile and constant orientation (x_S along the
// line, z_S = z_P into the material), plus the lateral sine along y_S.
class TeachMotion {
 public:
  TeachMotion(const SimScenario& scenario);
  Transform T_B_S(Nanos tau_ns) const;  // the commanded sensor pose
  Nanos duration_ns() const { return duration_ns_; }
  const Eigen::Vector3d& L1() const { return L1_; }
  const Eigen::Vector3d& L2() const { return L2_; }

 private:
  Eigen::Vector3d L1_, L2_, dir_;
  Eigen::Matrix3d R_B_S_;
  double distance_ = 0.0, v_ = 0.0, a_ = 0.0, t_acc_ = 0.0, t_total_ = 0.0;
  double amp_ = 0.0, freq_ = 0.0;
  Nanos duration_ns_ = 0;
};

// The robot: setpoints every 4 ms from the commanded pose through the inverse
// kinematics (nearest solution), a joint controller that interpolates them
// linearly over the next cycle (a one-cycle command delay) with velocity feed
// forward, q'' = w^2 (r - q) + 2 zeta w (r' - q'), integrated by RK4.
class RobotSim {
 public:
  RobotSim(const Kinematics& kinematics, const RobotDynamics& dynamics, const Transform& T_N_S);

  // Simulates tau in [0, duration + settle]; throws std::runtime_error if a
  // setpoint is out of reach.
  void run(const std::function<Transform(Nanos tau_ns)>& T_B_S_command, Nanos duration_ns,
           const JointVector& q_seed, std::uint64_t seed);

  Nanos end_ns() const { return end_ns_; }
  // True joints and pose at any tau in [0, end] (cubic Hermite between steps).
  JointVector q_true(double tau_ns) const;
  Transform T_B_S_true(double tau_ns) const;
  // Measured joints: one per 4 ms cycle at tau_k = k * kRobotCycleNs, with
  // encoder noise (true time; add the robot clock offset to stamp them).
  const std::vector<JointSample>& measured() const { return measured_; }
  const std::vector<JointVector>& setpoints() const { return setpoints_; }
  const Kinematics& kinematics() const { return kinematics_; }
  const Transform& T_N_S() const { return T_N_S_; }

 private:
  Kinematics kinematics_;
  RobotDynamics dyn_;
  Transform T_N_S_;
  std::vector<JointVector> q_, qd_;  // at every integration step
  std::vector<JointVector> setpoints_;
  std::vector<JointSample> measured_;
  Nanos end_ns_ = 0;
};

// What the camera reports for one frame, before the sensor encodes it.
struct CameraFrame {
  SeamMeasurement measurement;  // status, p_S, alpha, column (full-frame)
  double seam_offset_ns = 0.0;  // t_seam - t_start (from the seam's ROI column)
  // Ground truth (simulator only): the seam's arc length under the laser
  // plane at the seam's true sample time, and that point in B.
  double s_true_mm = 0.0;
  Eigen::Vector3d p_true_B = Eigen::Vector3d::Zero();
};

// A simulated camera: measures the seam for a frame that starts at
// tau_start, with the pose of each column given by T_B_S_at(offset from
// t_start, ns). Implemented here geometrically (IdealCamera) and in the CLI
// by the renderer + vision pipeline.
class SimCamera {
 public:
  virtual ~SimCamera() = default;
  virtual CameraFrame capture(const std::function<Transform(double offset_ns)>& T_B_S_at,
                              std::uint64_t frame) = 0;
};

// The seam point found exactly: the laser plane at the seam column's sample
// time cut with the seam path (fixed-point iteration on the column), plus
// Gaussian noise of measurement_noise_mm on p_S's y and z (a vision error
// model). `seam` is the curve of the seam points (true_seam(): for a
// V-groove the root line), not the plate-surface path.
class IdealCamera : public SimCamera {
 public:
  IdealCamera(const SensorModel& sensor, const SeamCurve& seam, double noise_mm,
              std::uint64_t seed);
  CameraFrame capture(const std::function<Transform(double offset_ns)>& T_B_S_at,
                      std::uint64_t frame) override;

 private:
  SensorModel sensor_;
  SeamCurve seam_;
  double noise_mm_;
  std::mt19937_64 rng_;
  double s_hint_ = 0.0;
};

// The exact seam under the laser plane for a moving sensor (used by the
// ideal camera and by the ground truth of every camera): returns the arc
// length s, the ROI column offset time and p_S; nullopt when the seam is
// outside the image.
struct SeamHit {
  double s_mm = 0.0;
  double column = 0.0;  // full-frame
  double offset_ns = 0.0;
  Eigen::Vector3d p_S = Eigen::Vector3d::Zero();
};
std::optional<SeamHit> find_seam_hit(const SensorModel& sensor, const SeamCurve& seam,
                                     const std::function<Transform(double offset_ns)>& T_B_S_at,
                                     double s_hint);

}  // namespace seamtrack::robot
