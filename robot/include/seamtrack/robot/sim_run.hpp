// In-process end-to-end simulation: the robot simulator, the sensor's timing
// model (wire delay and jitter, start latency and jitter, busy camera,
// losses, both clocks), a SimCamera, and on the robot side the same
// TriggerTracker, JointHistory and synchronise() the real client uses, in
// both sync modes side by side; then the reconstruction error against the
// ground truth. Also the ground-truth evaluation used by the UDP demo.
//
// The robot side of the run sees only what a controller would: robot-clock
// joint samples and t_send, and the results as the sensor encodes them
// (sensor-clock t_rx and offsets). Ground truth (true times, true seam) is
// kept apart in FrameRecord::truth and used only by evaluate().
//
// Units: mm, ns. Allocates (records); no threads, sockets or clocks.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "seamtrack/net/protocol.hpp"
#include "seamtrack/robot/sim.hpp"
#include "seamtrack/robot/sync.hpp"
#include "seamtrack/robot/trigger_tracker.hpp"

namespace seamtrack::robot {

struct FrameTruth {
  Nanos tau_send_ns = 0;
  Nanos tau_rx_ns = 0;
  Nanos tau_start_ns = 0;
  double tau_seam_ns = 0.0;
  Nanos tau_arrival_ns = 0;  // result at the robot
  double s_true_mm = 0.0;
  Eigen::Vector3d p_true_B = Eigen::Vector3d::Zero();
  bool seam_seen = false;
};

struct FrameRecord {
  std::uint32_t seq = 0;
  bool trigger_lost = false;
  bool result_lost = false;
  bool busy = false;
  net::Result result;  // as the sensor sent it (sensor clock)
  FrameTruth truth;
};

// Error of one synchronised seam point against the true seam.
struct SeamPointError {
  std::uint32_t seq = 0;
  double s_true_mm = 0.0;  // arc length of the true seam point (what was under the laser)
  double s_meas_mm = 0.0;  // arc length of the measured point's foot on the true seam
  double perp_mm = 0.0;    // distance from the true seam (signed: + towards the curve's left, y_W)
  double along_mm = 0.0;   // s_meas - s_true
  Eigen::Vector3d p_meas_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d p_true_B = Eigen::Vector3d::Zero();
};

struct ErrorSummary {
  std::size_t points = 0;
  double perp_rms_mm = 0.0, perp_max_mm = 0.0;
  double along_rms_mm = 0.0, along_max_mm = 0.0;
  double along_mean_mm = 0.0;
};
ErrorSummary summarise(const std::vector<SeamPointError>& errors);

// Error of a measured point given the true seam point it should be.
SeamPointError point_error(const SeamCurve& seam, std::uint32_t seq,
                           const Eigen::Vector3d& p_meas_B, double s_true_mm);

struct ModeOutcome {
  SyncMode mode = SyncMode::kPerFrame;
  std::vector<SyncedSeam> seams;       // the Seam Location Buffer, in seq order
  std::vector<SeamPointError> errors;  // points on the seam (0 <= s_true <= length)
  ErrorSummary summary;
  std::array<std::uint64_t, 6> sync_status{};  // count per SyncStatus
  std::uint64_t pending_overflow = 0;
};

struct RunReport {
  std::vector<FrameRecord> frames;
  TrackerStats stats;
  Nanos latency_p50_ns = 0, latency_p99_ns = 0;
  std::uint64_t cycles = 0;
  std::array<ModeOutcome, kSyncModeCount> modes;
  // The true mean of t_seam - t_send and of t_rx - t_send over the frames
  // that saw the seam (what DeltaT and d_net should come out as).
  double true_delta_T_ns = 0.0;
  double true_d_net_ns = 0.0;
};

struct RunOptions {
  SyncParams sync;  // T_N_S, DeltaT, d_net used by the robot side
  TrackerOptions tracker;
  std::size_t buffer_capacity = 1 << 15;
};

// Runs the whole scenario in one process. The robot must already have run()
// the motion; camera is called once per acquired frame, in order.
RunReport run_in_process(const SimScenario& scenario, const SensorModel& sensor,
                         const RobotSim& robot, SimCamera& camera, const RunOptions& options);

// The section 5 experiment's raw data from a run: the robot's lateral sensor
// position across the seam (y_S of the commanded frame, from the MEASURED
// joints, robot clock) and, per ok result that arrived, t_send, t_seam - t_rx
// and p_S.y. calib::DelayRecording holds the same columns.
struct LateralRecording {
  std::vector<Nanos> robot_t_ns;
  std::vector<double> robot_lateral_mm;
  std::vector<Nanos> t_send_ns;
  std::vector<Nanos> seam_offset_ns;
  std::vector<double> y_mm;
};
LateralRecording record_lateral(const SimScenario& scenario, const RobotSim& robot,
                                const RunReport& report);

// Simulates the scenario's robot (motion, IK, dynamics): the common first step.
RobotSim simulate_robot(const SimScenario& scenario, const Kinematics& kinematics);

}  // namespace seamtrack::robot
