// The robot simulator one 4 ms cycle at a time, for closed-loop procedures
// (trajectory-based control, procedures.hpp): the joint servo of sim.hpp
// stepped towards each new joint setpoint, the sensor's timing model and a
// SimCamera, and the robot side's tracker + joint history + per-frame
// synchronisation, delivering seam locations as they would arrive.
//
// Cycle k: robot_step() integrates [tau_k, tau_k+1] towards q_d and returns
// the measured joints at tau_k+1; sensor_cycle() sends trigger k at
// tau_k+1 + send latency, acquires every queued frame whose readout the
// integrated trajectory already covers, and hands over the seam locations
// whose results arrived and could be synchronised (seq order). Clocks as in
// sim.hpp (robot and sensor offsets); only the simulator converts.
//
// Without a camera (the second constructor) it is the robot alone: a UDP
// closed loop steps robot_step() and takes true_T_B_S() for the sensor
// daemon's pose channel; sensor_cycle() must not be called then.
//
// Memory: the dense trajectory grows with the run (simulation only). Not
// thread safe.
#pragma once

#include <deque>
#include <random>
#include <vector>

#include "seamtrack/robot/seam_buffer.hpp"
#include "seamtrack/robot/sim.hpp"
#include "seamtrack/robot/sync.hpp"
#include "seamtrack/robot/trigger_tracker.hpp"

namespace seamtrack::robot {

class StepSimulator {
 public:
  StepSimulator(const SimScenario& scenario, const SensorModel& sensor,
                const Kinematics& kinematics, SimCamera& camera, const SyncParams& sync,
                const JointVector& q_start);
  // The robot only (no sensor): robot_step(), true_T_B_S(), measured_qd().
  StepSimulator(const SimScenario& scenario, const Kinematics& kinematics,
                const JointVector& q_start);

  JointVector robot_step(const JointVector& q_d);
  // The joint velocities measured with the last robot_step() (rad/s, noisy).
  const JointVector& measured_qd() const { return qd_measured_; }
  void sensor_cycle(std::vector<SeamLocation>& arrived);
  Transform true_T_B_N() const;
  Transform true_T_B_S(double tau_ns) const;

  const TriggerTracker& tracker() const { return tracker_; }
  const std::vector<SyncedSeam>& synced() const { return synced_; }
  Nanos now_ns() const { return now_; }

 private:
  struct Frame {
    std::uint32_t seq = 0;
    Nanos tau_send = 0, tau_rx = 0, tau_start = 0, tau_arrival = 0;
    bool acquired = false, lost = false, busy = false;
    net::Result result;
  };
  JointVector q_at(double tau_ns) const;
  void acquire_ready();

  SimScenario sc_;
  SensorModel sensor_;
  Kinematics kin_;
  SimCamera* camera_ = nullptr;
  SyncParams sync_;
  TriggerTracker tracker_;
  JointHistory<> history_;
  std::mt19937_64 rng_;
  std::mt19937_64 qd_rng_;           // joint velocity noise only (own stream)
  std::vector<JointVector> q_, qd_;  // dense true trajectory, one per integration step
  JointVector q_d_prev_;
  JointVector qd_measured_ = JointVector::Zero();
  Nanos now_ = 0;
  Nanos busy_until_ = -1;
  std::uint32_t seq_ = 0;
  std::uint64_t frame_no_ = 0;
  std::deque<Frame> in_flight_;
  std::deque<Frame> pending_;  // arrived ok results waiting for joints
  std::vector<SyncedSeam> synced_;
};

}  // namespace seamtrack::robot
