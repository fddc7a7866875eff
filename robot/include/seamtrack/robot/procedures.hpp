// The four procedures of trajectory-based control (the paper's section 3):
//   teach-known    teaching an approximately known seam: the sensor tool S
//                  moves along given approximate locations; the seam buffer
//                  records (open loop, the paper's figure 3);
//   teach-unknown  teaching an unknown seam from its start point and initial
//                  direction: locations for S ahead of the sensor are
//                  predicted from the measured seam and appended while moving;
//   track-known    tracking an approximately known seam: the laser tool L is
//                  kept on the just-measured seam; the sensor ahead of it
//                  follows the approximate path's direction;
//   track-unknown  tracking an unknown seam: L on the just-measured seam, and
//                  the tool rotated about the laser axis z_L so that the
//                  sensor, mounted ahead of L, stays on the (predicted) seam.
//
// Two ways to use it:
//  * ProcedureController, stepwise, for a real controller or a UDP demo:
//    start() once, then every 4 ms hand it the synchronised seam locations
//    that arrived (in seq order) and the measured joints, and send the joint
//    setpoint it returns to the joint controller.
//  * run_procedure(): the whole closed loop in simulation, with the robot,
//    the sensor and the ground truth passed in as ProcedureIo callbacks.
//
// Frames: B base, N flange, S sensor tool, L laser tool (docs/conventions.md, "The seam point and
// its angle"). Units: mm, rad, s (reports), ns (cycle). Tool convention: z_S and z_L point towards
// the workpiece, x_S along the welding direction, x_L towards S. Memory: the controller allocates
// at construction only (its buffers); the report's paths are std::vectors filled by run_procedure.
// Not thread safe.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "seamtrack/core/transform.hpp"
#include "seamtrack/robot/kinematics.hpp"
#include "seamtrack/robot/seam_buffer.hpp"
#include "seamtrack/robot/setpoint_generator.hpp"

namespace seamtrack::robot {

enum class Procedure : std::uint8_t {
  kTeachKnown = 0,
  kTeachUnknown = 1,
  kTrackKnown = 2,
  kTrackUnknown = 3,
};
// "teach-known", "teach-unknown", "track-known", "track-unknown".
std::string_view to_string(Procedure p);
std::optional<Procedure> procedure_from_string(std::string_view name);

// The welding head: where S and L sit on the flange.
struct ToolGeometry {
  Transform T_N_L = Transform::Identity();
  Transform T_N_S = Transform::Identity();
};
// Plausible default: L 300 mm along z_N, S 35 mm ahead of L along x_L, both
// with the flange's orientation (z towards the workpiece).
ToolGeometry default_tool_geometry();

struct ProcedureOptions {
  Procedure procedure = Procedure::kTeachUnknown;
  MotionDescriptor motion;  // velocity 250 mm/s etc.
  ToolGeometry tool = default_tool_geometry();
  SeamBufferOptions seam;
  std::size_t motion_capacity = 256;  // Motion Location Buffer

  // Prior knowledge, in B. Unknown procedures: start point and initial
  // direction (and the workpiece normal, z_tool = -normal). Known
  // procedures: approx_path_B, the approximate seam (at least 2 points, e.g.
  // L1 and L2 of the paper's figure 3), start_p_B = its first point.
  Eigen::Vector3d start_p_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d start_dir_B = Eigen::Vector3d::UnitX();
  Eigen::Vector3d surface_normal_B = Eigen::Vector3d::UnitZ();
  std::vector<Eigen::Vector3d> approx_path_B;
  double seam_length_mm = 150.0;  // how far to go along the seam (unknown procedures)

  // Control parameters (unknown / tracking procedures).
  double location_spacing_mm = 1.0;  // spacing of appended locations
  double lookahead_mm = 0.0;         // buffered path kept ahead; 0 = automatic
  double pursuit_mm = 4.0;           // teach-unknown: aim this far ahead on the estimate
  // teach-unknown: share of the measured curvature the prediction ahead of
  // the measured end follows (1: the osculating circle, 0: the tangent).
  // 0, the straight tangent, is the minimax choice for a seam whose
  // curvature changes unannounced: off by d^2 / 2R entering, inside or
  // leaving a bend of radius R (d: distance beyond the measured end), where
  // the osculating circle is off by d^2 / R at an S-curve's inflection
  // (robot/TRAJECTORY.md).
  double prediction_curvature_share = 0.0;
  double run_in_mm = 5.0;  // tracking: S starts this far before the seam start
  // Seam lost: no accepted measurement over this length -> stop appending
  // (the buffer runs empty and the motion ends in a controlled stop).
  double lost_after_mm = 6.0;
  // Joint servo of the robot (q'' = w^2 (r - q) + 2 zeta w (r' - q')): when
  // servo_natural_hz > 0 the joint setpoints are shaped with the servo's
  // lag, r = q_d + e with w^2 e + 2 zeta w e' = q_d'' (one cycle of
  // look-ahead), so the arm does not cut curves. 0: plain setpoints.
  double servo_natural_hz = 0.0;
  // ... and its damping ratio zeta: the lag q_d'' / w^2 is low-passed with
  // 2 zeta / w (the servo's exact inverse; 0: no low-pass).
  double servo_damping = 0.8;

  std::string validate() const;  // empty when usable
};

// What the controller tells the robot each cycle.
struct CycleCommand {
  Setpoint tool;                            // T_B_T,d(k) of the controlled tool (S or L)
  Transform T_B_N = Transform::Identity();  // flange setpoint
  JointVector q_d = JointVector::Zero();    // rad
  JointVector qd_d = JointVector::Zero();   // rad/s (finite difference)
  bool ik_ok = true;
  bool welding = false;   // tracking: laser on
  bool finished = false;  // at rest, nothing left to do
};

class ProcedureController {
 public:
  // Throws std::invalid_argument when options.validate() is not empty.
  ProcedureController(const ProcedureOptions& options, const Kinematics& kinematics);

  // The robot is at rest at joints q_now; the tool pose is derived from them.
  void start(const JointVector& q_now);
  // The start pose a procedure wants (tool on the start point, oriented
  // along the initial direction); the caller moves the robot there first.
  Transform start_T_B_N() const;

  // One 4 ms cycle: seam locations that arrived since the last cycle (seq
  // order) and the measured joints; returns the next setpoint.
  CycleCommand cycle(const std::vector<SeamLocation>& arrived, const JointVector& q_measured);
  // Controlled stop (e.g. the sensor stopped answering).
  void abort();

  const SeamBuffer& seam() const { return seam_; }
  const SetpointGenerator& generator() const { return generator_; }
  const ProcedureOptions& options() const { return options_; }
  std::size_t appended() const { return appended_; }
  std::size_t append_refused() const { return append_refused_; }
  bool seam_lost() const { return seam_lost_; }

 private:
  void append_locations();
  bool append_tool(const Eigen::Vector3d& p_B, const Eigen::Vector3d& x_dir_B);
  Eigen::Matrix3d tool_rotation(const Eigen::Vector3d& x_dir_B) const;
  // Seam estimate (arc length sigma from the prior start; < 0 before it).
  std::optional<SeamEstimate> seam_at(double sigma, double curvature_share = 1.0) const;
  double lookahead() const;

  ProcedureOptions options_;
  const Kinematics& kin_;
  SeamBuffer seam_;
  SetpointGenerator generator_;
  Transform T_T_N_ = Transform::Identity();  // controlled tool -> flange
  Transform T_L_S_ = Transform::Identity();
  double lead_mm_ = 35.0;  // |p_L_S| in the tool plane
  JointVector q_prev_ = JointVector::Zero();
  bool have_prev_ = false;
  double sigma_next_ = 0.0;  // seam arc length of the next location to append
  std::size_t appended_ = 0;
  std::size_t append_refused_ = 0;
  std::size_t approx_index_ = 0;  // known procedures: next approx point
  double seam_offset_ = 0.0;      // sigma of the seam buffer's s = 0
  bool seam_started_ = false;
  bool seam_lost_ = false;
  bool done_appending_ = false;
  bool flushed_ = false;
  double last_accept_gen_s_ = 0.0;  // generator s when the last accepted point came
  std::size_t restarts_seen_ = 0;   // seam buffer restarts already acted on
  double weld_start_s_ = -1.0;      // generator s range of the weld (tracking)
  double weld_end_s_ = -1.0;
  Eigen::Vector3d prior_p_B_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d prior_dir_B_ = Eigen::Vector3d::UnitX();
  Eigen::Vector3d z_tool_B_ = -Eigen::Vector3d::UnitZ();
  Eigen::Vector3d last_x_dir_B_ = Eigen::Vector3d::UnitX();  // tool x of the last location
  Eigen::Vector3d path_dir_B_ = Eigen::Vector3d::UnitX();    // direction of the last segment
  std::vector<double> approx_s_;  // arc length at each approx_path_B point
  // Setpoint shaping (servo_natural_hz > 0): the last two joint setpoints.
  JointVector q_d1_ = JointVector::Zero(), q_d2_ = JointVector::Zero();
  int shaped_count_ = 0;
  JointVector lag_ = JointVector::Zero();  // shaping: the servo lag e (rad)
};

// ------------------------------------------------------------ simulation ---
// Callbacks that close the loop in simulation (in-process or over UDP).
struct ProcedureIo {
  // The joint controller runs one 4 ms cycle towards q_d (with velocity
  // qd_d); returns the joints measured at the end of the cycle.
  std::function<JointVector(const JointVector& q_d, const JointVector& qd_d)> robot_step;
  // Called after robot_step. Trigger the sensor for this cycle; append to `arrived` the
  // synchronised seam locations whose results came back since the last call, in seq order (lost
  // packets simply never come).
  std::function<void(std::vector<SeamLocation>& arrived)> sensor_cycle;
  // Ground truth for the evaluation: the true flange pose now.
  std::function<Transform()> true_T_B_N;
};

struct ProcedureReport {
  Procedure procedure = Procedure::kTeachUnknown;
  bool completed = false;  // ended at rest, no IK failure
  std::string error;       // why not
  std::size_t cycles = 0;
  std::size_t seam_locations = 0;  // arrived at the controller
  SeamBufferStats seam_stats;
  double duration_s = 0.0;

  // Setpoints (all of them, finite differences at the cycle).
  double max_speed_mm_s = 0.0;
  double max_tangential_accel_mm_s2 = 0.0;
  double max_tangential_decel_mm_s2 = 0.0;
  double max_lateral_accel_mm_s2 = 0.0;
  double max_angular_velocity_rad_s = 0.0;
  double min_speed_cruise_mm_s = 0.0;  // while locations were buffered, after the start
  bool stopped_with_locations = false;
  double mean_speed_mm_s = 0.0;

  // Teaching: the filtered seam against the truth, perpendicular distance.
  std::size_t taught_points = 0;
  double taught_length_mm = 0.0;
  double taught_perp_rms_mm = 0.0;
  double taught_perp_max_mm = 0.0;
  // Tracking: the true laser spot against the truth while welding.
  double welded_length_mm = 0.0;
  double laser_perp_rms_mm = 0.0;
  double laser_perp_max_mm = 0.0;
  // The seam in the sensor's field of view: largest distance of the true
  // sensor origin from the seam (FOV half width is about 6.5 mm).
  double sensor_offset_max_mm = 0.0;

  // Paths for the plot (B).
  std::vector<Eigen::Vector3d> truth_B, taught_B, sensor_B, laser_B;
  std::vector<Eigen::Vector2d> taught_error;  // (s_mm, perpendicular error mm)
  std::vector<Eigen::Vector2d> laser_error;   // (s_mm along the truth, error mm)
};

// Runs a procedure closed loop until it finishes or max_cycles pass.
// truth_B: the true seam as a dense polyline (spacing <= 0.5 mm), for the
// evaluation only; the controller never sees it. q_start: joints at which
// the robot is at rest at the start (use controller.start_T_B_N() + IK).
ProcedureReport run_procedure(const ProcedureOptions& options, const Kinematics& kinematics,
                              const JointVector& q_start, ProcedureIo& io,
                              const std::vector<Eigen::Vector3d>& truth_B,
                              std::size_t max_cycles = 100000);

// Perpendicular distance (mm) of p_B from a polyline, and the arc length of
// the nearest point (mm from the polyline's start).
struct PolylineDistance {
  double distance_mm = 0.0;
  double s_mm = 0.0;
};
PolylineDistance distance_to_polyline(const std::vector<Eigen::Vector3d>& polyline,
                                      const Eigen::Vector3d& p_B);

// Writes the PNG of the procedure: top view (x-y in B) of the true seam, the
// taught seam, the sensor and laser paths, and the error along the seam.
// Returns false with a reason in *error.
bool write_procedure_png(const ProcedureReport& report, const std::string& path,
                         std::string* error);

// One line per figure, for the demo's output.
std::string format_report(const ProcedureReport& report);

}  // namespace seamtrack::robot
