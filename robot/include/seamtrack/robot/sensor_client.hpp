// The robot controller's sensor client (runtime): the real-time trigger loop.
//
// Every period (4 ms) on ABSOLUTE time (clock_nanosleep TIMER_ABSTIME, so
// the loop does not drift): read the joints (robot clock), push them into the
// joint history, send TRIGGER seq = k with t_send, take every result that is
// already there (non-blocking, kernel receive stamps), match it by seq
// (TriggerTracker), synchronise ok results in both modes into the Seam
// Location Buffers, and expire triggers whose result is later than the
// timeout (counted lost, never waited for). After N consecutive misses the
// watchdog state is set (the caller stops the motion).
//
// The robot clock is clock_id (CLOCK_MONOTONIC) plus robot_clock_offset_ns:
// a simulation sets a deliberate offset so that nothing can compare it with
// the sensor's clock by accident.
//
// Stepwise use, for a loop that owns the control cycle (a closed-loop
// procedure decides the motion from the measurements): begin() once, then
// each cycle wait_cycle() (sleeps until the next slot, absolute time),
// push_joints(), poll() (results in, synchronised, the per-frame mode's new
// seam locations handed out), the caller's control step, send_trigger();
// finish() lets the last results come in. Same bookkeeping as run().
//
// Threads: run() runs on the calling thread (give it SCHED_FIFO); it owns
// everything; stop() may be called from any thread. No allocation in the
// loop after construction (buffers are preallocated), except the tracker's
// latency record which is reserved up front.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "seamtrack/net/udp.hpp"
#include "seamtrack/robot/joint_history.hpp"
#include "seamtrack/robot/sync.hpp"
#include "seamtrack/robot/trigger_tracker.hpp"

namespace seamtrack::robot {

struct SensorClientOptions {
  net::SocketAddress sensor;  // where triggers go
  std::string bind_address = "127.0.0.1";
  Nanos period_ns = kRobotCycleNs;
  int trigger_every_cycles = 1;
  int clock_id = 1;                 // CLOCK_MONOTONIC
  Nanos robot_clock_offset_ns = 0;  // robot clock = clock_id + this
  TrackerOptions tracker;
  SyncParams sync;
  std::size_t buffer_capacity = 1 << 15;
  // Keep every matched result (seq, result) for diagnostics and ground-truth
  // evaluation in simulation; reserved up front, full = not recorded.
  std::size_t result_log_capacity = 0;
  // Fault injection for simulation; empty in a controller. A trigger with
  // drop_trigger(seq) true is not put on the wire (it is counted sent, so it
  // ends lost); a result with drop_result(seq) true is discarded on arrival,
  // as if the wire had lost it. Called from the loop: must not block.
  std::function<bool(std::uint32_t seq)> drop_trigger;
  std::function<bool(std::uint32_t seq)> drop_result;
};

struct ClientLoopStats {
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;  // cycles that started more than one period late
  Nanos max_lateness_ns = 0;   // how late a cycle woke, worst case
  std::uint64_t send_errors = 0;
  std::uint64_t bad_datagrams = 0;             // not a valid RESULT
  std::uint64_t pending_overflow = 0;          // results waiting for a joint sample: queue full
  std::array<std::uint64_t, 6> sync_status{};  // per SyncStatus, per-frame mode
};

class SensorClient {
 public:
  static std::unique_ptr<SensorClient> open(const SensorClientOptions& options,
                                            const Kinematics& kinematics, std::string* error);
  // Runs cycles until `cycles` have passed or stop() is called. read_joints
  // gets the robot-clock time of the cycle and returns the measured joints.
  void run(std::uint64_t cycles, const std::function<JointVector(Nanos t_robot_ns)>& read_joints);
  void stop() { stop_.store(true); }

  // ---- stepwise use (see the top of this file) ----
  // The first slot is one period from now.
  void begin();
  // Sleeps until the next slot and returns the slot's robot-clock time. A
  // late wake is counted (max_lateness_ns, overruns) but no slot is skipped,
  // so a simulator stepped once per call stays on the 4 ms grid.
  Nanos wait_cycle();
  // Joints measured at robot time t (qd: the servo's joint velocities, rad/s,
  // when the controller has them; the history then interpolates by Hermite).
  void push_joints(Nanos t_robot_ns, const JointVector& q, const JointVector* qd = nullptr);
  // Takes every result that has arrived, expires late triggers, and
  // synchronises what the joint history now covers; the per-frame mode's
  // newly synchronised seams are appended to *per_frame (seq order).
  void poll(std::vector<SyncedSeam>* per_frame);
  // A new d_net (e.g. calibrated after the client was opened).
  void set_d_net(Nanos d_net_ns) { options_.sync.d_net_ns = d_net_ns; }
  // Sends the next trigger now (t_send = the robot clock now).
  void send_trigger();
  // After the last trigger: joints keep coming from read_joints every cycle
  // until every result is in or timed out; nothing is waited for longer.
  void finish(const std::function<JointVector(Nanos t_robot_ns)>& read_joints);

  const TriggerTracker& tracker() const { return tracker_; }
  const ClientLoopStats& loop_stats() const { return loop_; }
  const SeamLocationBuffer& buffer(SyncMode mode) const {
    return buffers_[static_cast<std::size_t>(mode)];
  }
  Nanos robot_now_ns() const;
  std::uint16_t local_port() const { return endpoint_->port(); }
  struct LoggedResult {
    std::uint32_t seq = 0;
    net::Result result;
    Nanos t_arrival_ns = 0;  // robot clock: kernel receive stamp of the RESULT
  };
  const std::vector<LoggedResult>& result_log() const { return result_log_; }

 private:
  SensorClient(const SensorClientOptions& options, const Kinematics& kinematics);
  void drain_results();
  void try_pending(std::vector<SyncedSeam>* per_frame = nullptr);

  SensorClientOptions options_;
  Kinematics kinematics_;
  std::unique_ptr<net::UdpEndpoint> endpoint_;
  TriggerTracker tracker_;
  JointHistory<> history_;
  std::array<SeamLocationBuffer, kSyncModeCount> buffers_;
  static constexpr std::size_t kPending = 64;
  struct PendingResult {
    std::uint32_t seq = 0;
    net::Result result;
  };
  struct PendingFifo {  // fixed-size FIFO, no allocation
    std::array<PendingResult, kPending> items{};
    std::size_t head = 0, count = 0;
    bool push(const PendingResult& r) {
      if (count == kPending) return false;
      items[(head + count) % kPending] = r;
      ++count;
      return true;
    }
    const PendingResult& front() const { return items[head]; }
    void pop() {
      head = (head + 1) % kPending;
      --count;
    }
  };
  std::array<PendingFifo, kSyncModeCount> pending_;
  std::array<net::RxDatagram, 8> rx_{};
  ClientLoopStats loop_;
  std::vector<LoggedResult> result_log_;
  std::uint32_t seq_ = 0;
  Nanos next_slot_ = 0;  // stepwise use: the next slot on clock_id
  std::array<std::uint8_t, net::kMaxDatagramSize> tx_{};
  std::atomic_bool stop_{false};
};

}  // namespace seamtrack::robot
