// Robot-sensor synchronisation (docs/conventions.md, "Time"; the paper's eq. 1-2):
// place each sensor result on the ROBOT's time axis, interpolate the joint
// history there and turn the measurement into a seam location in B:
//   T_B_C = T_B_N(q(t_s)) * T_N_S * T_S_C.
//
// Two modes, side by side:
//  - kFixedDelay (the paper): t_s = t_send + DeltaT, one calibrated delay for
//    every frame (it absorbs the mean of the wire delay, the acquisition
//    start latency and the readout to the seam's column, but none of their
//    variation);
//  - kPerFrame (seamtrack): t_s = t_send + d_net + (t_seam - t_rx), where
//    t_seam - t_rx is measured by the sensor for this frame on the sensor's
//    own clock and only the wire delay d_net is calibrated.
// Only t_send (robot clock) and DIFFERENCES of sensor-clock times (the
// result's offsets) are used: no sensor-clock absolute time is ever compared
// with a robot-clock time (result.t_rx_ns and t_tx_ns are not read here).
//
// Units: ns, mm, rad. Frames: B, N, S, C. No allocation except
// SeamLocationBuffer's constructor; not thread safe (one loop owns them).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/time.hpp"
#include "seamtrack/core/transform.hpp"
#include "seamtrack/net/protocol.hpp"
#include "seamtrack/robot/joint_history.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace seamtrack::robot {

enum class SyncMode : std::uint8_t { kFixedDelay = 0, kPerFrame = 1 };
inline constexpr int kSyncModeCount = 2;
const char* to_string(SyncMode mode);

struct SyncParams {
  Nanos delta_T_ns = 3'400'000;  // fixed-delay mode: t_send -> seam sample (paper: 3.4 ms)
  Nanos d_net_ns = 100'000;      // per-frame mode: t_send -> t_rx (wire delay)
  Transform T_N_S = Transform::Identity();
};

// The measurement a result carries (status, p_S, alpha, ...).
SeamMeasurement measurement_from_result(const net::Result& result);

// t_s on the robot clock for this result in this mode.
Nanos sync_time_ns(const net::Result& result, SyncMode mode, const SyncParams& params);

struct SyncedSeam {
  std::uint32_t seq = 0;
  SyncMode mode = SyncMode::kPerFrame;
  Nanos t_s_ns = 0;  // robot clock (kept for diagnostics; the order is seq)
  JointVector q = JointVector::Zero();
  Transform T_B_S = Transform::Identity();
  Transform T_B_C = Transform::Identity();
  SeamMeasurement measurement;
};

enum class SyncStatus : std::uint8_t {
  kOk = 0,
  kNoMeasurement = 1,  // the result has no seam (status not ok)
  kNotYet = 2,         // the joint sample after t_s has not arrived: retry next cycle
  kTooOld = 3,         // t_s is older than the joint history
  kEmpty = 4,          // no joint samples
  kBadResult = 5,      // non-finite numbers in the result
};
const char* to_string(SyncStatus status);

// Completes a SyncedSeam from joints already interpolated at t_s.
SyncedSeam make_synced_seam(std::uint32_t seq, SyncMode mode, Nanos t_s_ns, const JointVector& q,
                            const Kinematics& kinematics, const SyncParams& params,
                            const SeamMeasurement& measurement);

template <std::size_t N>
SyncStatus synchronise(std::uint32_t seq, const net::Result& result, SyncMode mode,
                       const SyncParams& params, const JointHistory<N>& history,
                       const Kinematics& kinematics, SyncedSeam* out) {
  if (result.status != static_cast<std::uint8_t>(net::ResultStatus::kOk))
    return SyncStatus::kNoMeasurement;
  const SeamMeasurement m = measurement_from_result(result);
  if (!m.p_S.allFinite() || !std::isfinite(m.alpha_rad)) return SyncStatus::kBadResult;
  const Nanos t_s = sync_time_ns(result, mode, params);
  JointVector q;
  switch (history.interpolate(t_s, &q)) {
    case InterpolationStatus::kOk:
      break;
    case InterpolationStatus::kEmpty:
      return SyncStatus::kEmpty;
    case InterpolationStatus::kTooOld:
      return SyncStatus::kTooOld;
    case InterpolationStatus::kNotYet:
      return SyncStatus::kNotYet;
  }
  *out = make_synced_seam(seq, mode, t_s, q, kinematics, params, m);
  return SyncStatus::kOk;
}

// Bounded store of synchronised seam locations in seq order: a location
// whose seq is not newer than the last one stored is refused (counted), and
// so is one that arrives when the buffer is full. Memory: capacity entries
// allocated in the constructor; add() never allocates.
class SeamLocationBuffer {
 public:
  explicit SeamLocationBuffer(std::size_t capacity);
  enum class Add : std::uint8_t { kStored = 0, kOutOfOrder = 1, kFull = 2 };
  Add add(const SyncedSeam& seam);
  std::size_t size() const { return entries_.size(); }
  std::size_t capacity() const { return capacity_; }
  const SyncedSeam& operator[](std::size_t i) const { return entries_[i]; }
  const std::vector<SyncedSeam>& entries() const { return entries_; }
  std::size_t refused_out_of_order() const { return out_of_order_; }
  std::size_t refused_full() const { return full_; }
  void clear();

 private:
  std::size_t capacity_;
  std::vector<SyncedSeam> entries_;
  std::size_t out_of_order_ = 0;
  std::size_t full_ = 0;
};

}  // namespace seamtrack::robot
