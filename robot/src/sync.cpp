// Synchronisation of sensor results with the joint history (see the header).
#include "seamtrack/robot/sync.hpp"

#include <cmath>

namespace seamtrack::robot {

const char* to_string(InterpolationStatus status) {
  switch (status) {
    case InterpolationStatus::kOk:
      return "ok";
    case InterpolationStatus::kEmpty:
      return "empty";
    case InterpolationStatus::kTooOld:
      return "too_old";
    case InterpolationStatus::kNotYet:
      return "not_yet";
  }
  return "unknown";
}

const char* to_string(SyncMode mode) {
  switch (mode) {
    case SyncMode::kFixedDelay:
      return "fixed_delay";
    case SyncMode::kPerFrame:
      return "per_frame";
  }
  return "unknown";
}

const char* to_string(SyncStatus status) {
  switch (status) {
    case SyncStatus::kOk:
      return "ok";
    case SyncStatus::kNoMeasurement:
      return "no_measurement";
    case SyncStatus::kNotYet:
      return "not_yet";
    case SyncStatus::kTooOld:
      return "too_old";
    case SyncStatus::kEmpty:
      return "empty";
    case SyncStatus::kBadResult:
      return "bad_result";
  }
  return "unknown";
}

SeamMeasurement measurement_from_result(const net::Result& r) {
  SeamMeasurement m;
  m.status = r.status <= static_cast<std::uint8_t>(SeamStatus::kError)
                 ? static_cast<SeamStatus>(r.status)
                 : SeamStatus::kError;
  m.joint = r.joint < kJointTypeCount ? static_cast<JointType>(r.joint) : JointType::kButt;
  m.p_S = Eigen::Vector3d(r.p_S_mm[0], r.p_S_mm[1], r.p_S_mm[2]);
  m.alpha_rad = r.alpha_rad;
  m.gap_mm = r.gap_mm;
  m.mismatch_mm = r.mismatch_mm;
  m.width_mm = r.width_mm;
  m.quality = r.quality;
  m.column = r.column_px;
  return m;
}

Nanos sync_time_ns(const net::Result& r, SyncMode mode, const SyncParams& p) {
  switch (mode) {
    case SyncMode::kFixedDelay:
      return r.t_send_ns + p.delta_T_ns;
    case SyncMode::kPerFrame:
      // t_seam - t_rx: a difference of two sensor-clock times, so the sensor
      // clock's offset from the robot clock cancels.
      return r.t_send_ns + p.d_net_ns + r.seam_offset_ns;
  }
  return r.t_send_ns;
}

SyncedSeam make_synced_seam(std::uint32_t seq, SyncMode mode, Nanos t_s_ns, const JointVector& q,
                            const Kinematics& kinematics, const SyncParams& params,
                            const SeamMeasurement& measurement) {
  SyncedSeam s;
  s.seq = seq;
  s.mode = mode;
  s.t_s_ns = t_s_ns;
  s.q = q;
  s.T_B_S = kinematics.forward(q) * params.T_N_S;
  s.T_B_C = s.T_B_S * seam_frame_T_S_C(measurement.p_S, measurement.alpha_rad);
  s.measurement = measurement;
  return s;
}

SeamLocationBuffer::SeamLocationBuffer(std::size_t capacity) : capacity_(capacity) {
  entries_.reserve(capacity);
}

SeamLocationBuffer::Add SeamLocationBuffer::add(const SyncedSeam& seam) {
  if (!entries_.empty() && !net::seq_newer(seam.seq, entries_.back().seq)) {
    ++out_of_order_;
    return Add::kOutOfOrder;
  }
  if (entries_.size() >= capacity_) {
    ++full_;
    return Add::kFull;
  }
  entries_.push_back(seam);
  return Add::kStored;
}

void SeamLocationBuffer::clear() {
  entries_.clear();
  out_of_order_ = 0;
  full_ = 0;
}

}  // namespace seamtrack::robot
