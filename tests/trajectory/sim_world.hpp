// In-process closed-loop simulation world for the procedures (tests and
// trajectory_sim): a stepwise robot (the robot simulator's joint model,
// q'' = w^2 (r - q) + 2 zeta w (r' - q') with the setpoint interpolated
// linearly over the next cycle, RK4), encoder noise, the sensor's timing
// (wire delay + jitter, camera start latency + jitter, column readout,
// processing), a SimCamera (the geometric IdealCamera or the renderer +
// vision pipeline), unreliable measurements (spatter) and lost packets, and
// the per-frame synchronisation into B (docs/conventions.md, "Time") with robot and
// sensor clocks offset from each other.
//
// Units: mm, rad, ns. Allocates (histories); single-threaded.
#pragma once

#include <deque>
#include <memory>
#include <random>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/robot/joint_history.hpp"
#include "seamtrack/robot/procedures.hpp"
#include "seamtrack/robot/sim.hpp"

namespace seamtrack::robot::testing {

struct SimWorldConfig {
  RobotDynamics dynamics;            // natural_hz, damping, encoder noise, step
  TimingModel timing;                // delays, jitters, clock offsets
  double unreliable_fraction = 0.0;  // spatter: half flagged (low quality), half silently wrong
  double spatter_min_mm = 0.1;       // silent spatter offset across the seam, uniform in
  double spatter_max_mm = 2.0;       // +-[min, max]
  double result_loss = 0.0;          // probability that a result packet is lost
  // After this many triggers the sensor stops answering (-1: never).
  long answer_triggers = -1;
  // Diagnostic: synchronise with the true joints at the true seam time
  // (no interpolation, no encoder noise, no timing error).
  bool ideal_sync = false;
  // The robot reports its servo's joint velocities with every sample (noise
  // sqrt(2) * encoder noise / 4 ms, as a differentiated encoder) and the sync
  // interpolates by cubic Hermite (joint_history.hpp); false: positions only,
  // straight-line interpolation (the paper's eq. (1), corrected).
  bool joint_velocities = true;
  std::uint64_t seed = 1;
};

class SimWorld {
 public:
  SimWorld(const Kinematics& kinematics, const SensorModel& sensor, const ToolGeometry& tool,
           SimCamera& camera, const SimWorldConfig& config, const JointVector& q0);

  JointVector robot_step(const JointVector& q_d, const JointVector& qd_d);
  void sensor_cycle(std::vector<SeamLocation>& arrived);
  Transform true_T_B_N() const;
  ProcedureIo io();

  std::size_t triggers() const { return triggers_; }
  std::size_t lost() const { return lost_; }
  std::size_t spatter() const { return spatter_; }

 private:
  struct State {
    double tau_ns = 0.0;
    JointVector q = JointVector::Zero();
    JointVector qd = JointVector::Zero();
  };
  struct Pending {
    Nanos tau_arrival_ns = 0;
    SeamLocation location;
  };
  JointVector q_true_at(double tau_ns) const;
  JointVector q_measured_at(double tau_ns) const;

  const Kinematics& kin_;
  SensorModel sensor_;
  ToolGeometry tool_;
  SimCamera& camera_;
  SimWorldConfig cfg_;
  std::mt19937_64 rng_;
  std::mt19937_64 qd_rng_;            // joint velocity noise only
  std::deque<State> states_;          // the last few cycles, every step
  std::deque<JointSample> measured_;  // tau (as t_ns), q_m and qd_m every cycle
  std::deque<Pending> pending_;
  JointVector r_prev_ = JointVector::Zero();
  State now_;
  long cycle_ = 0;
  std::size_t triggers_ = 0, lost_ = 0, spatter_ = 0;
};

}  // namespace seamtrack::robot::testing
