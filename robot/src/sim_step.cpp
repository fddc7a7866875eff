// The stepwise robot simulator (see sim_step.hpp).
#include "seamtrack/robot/sim_step.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace seamtrack::robot {

namespace {
constexpr Nanos kBusyAnswerNs = 30'000;
}

StepSimulator::StepSimulator(const SimScenario& scenario, const SensorModel& sensor,
                             const Kinematics& kinematics, SimCamera& camera,
                             const SyncParams& sync, const JointVector& q_start)
    : sc_(scenario),
      sensor_(sensor),
      kin_(kinematics),
      camera_(&camera),
      sync_(sync),
      rng_(scenario.seed),
      qd_rng_(scenario.seed + 0x5EED) {
  q_.push_back(q_start);
  qd_.push_back(JointVector::Zero());
  q_d_prev_ = q_start;
  history_.push(sc_.timing.robot_clock_offset_ns, q_start);
}

StepSimulator::StepSimulator(const SimScenario& scenario, const Kinematics& kinematics,
                             const JointVector& q_start)
    : sc_(scenario), kin_(kinematics), rng_(scenario.seed), qd_rng_(scenario.seed + 0x5EED) {
  q_.push_back(q_start);
  qd_.push_back(JointVector::Zero());
  q_d_prev_ = q_start;
  history_.push(sc_.timing.robot_clock_offset_ns, q_start);
}

JointVector StepSimulator::q_at(double tau) const {
  const double dt = static_cast<double>(sc_.dynamics.integration_step_ns);
  const double x = std::clamp(tau, 0.0, static_cast<double>(q_.size() - 1) * dt) / dt;
  const std::size_t i = static_cast<std::size_t>(x);
  if (i + 1 >= q_.size()) return q_.back();
  const double u = x - static_cast<double>(i), hs = dt * 1e-9;
  const double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u;
  const double h01 = -2 * u * u * u + 3 * u * u, h11 = u * u * u - u * u;
  return h00 * q_[i] + h10 * hs * qd_[i] + h01 * q_[i + 1] + h11 * hs * qd_[i + 1];
}

Transform StepSimulator::true_T_B_S(double tau) const {
  return kin_.forward(q_at(tau)) * sc_.T_N_S;
}
Transform StepSimulator::true_T_B_N() const {
  return kin_.forward(q_.back());
}

JointVector StepSimulator::robot_step(const JointVector& q_d) {
  const double w = 2.0 * std::numbers::pi * sc_.dynamics.natural_hz, z = sc_.dynamics.damping;
  const Nanos dt = sc_.dynamics.integration_step_ns;
  const double h = static_cast<double>(dt) * 1e-9, T = static_cast<double>(kRobotCycleNs) * 1e-9;
  const JointVector a = q_d_prev_, b = q_d, rd = (b - a) / T;
  auto accel = [&](double f, const JointVector& q, const JointVector& v) {
    return JointVector(w * w * (a + f * (b - a) - q) + 2.0 * z * w * (rd - v));
  };
  JointVector q = q_.back(), v = qd_.back();
  const int steps = static_cast<int>(kRobotCycleNs / dt);
  for (int i = 0; i < steps; ++i) {
    const double f0 = static_cast<double>(i) / steps, fh = (i + 0.5) / steps,
                 f1 = (i + 1.0) / steps;
    const JointVector k1q = v, k1v = accel(f0, q, v);
    const JointVector k2q = v + 0.5 * h * k1v,
                      k2v = accel(fh, q + 0.5 * h * k1q, v + 0.5 * h * k1v);
    const JointVector k3q = v + 0.5 * h * k2v,
                      k3v = accel(fh, q + 0.5 * h * k2q, v + 0.5 * h * k2v);
    const JointVector k4q = v + h * k3v, k4v = accel(f1, q + h * k3q, v + h * k3v);
    q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
    v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    q_.push_back(q);
    qd_.push_back(v);
  }
  q_d_prev_ = q_d;
  now_ += kRobotCycleNs;
  std::normal_distribution<double> n(0.0, sc_.dynamics.encoder_noise_rad);
  JointVector q_m = q;
  for (int j = 0; j < kJointCount; ++j) q_m[j] += n(rng_);
  // The servo's joint velocities go with the sample (noise as a
  // differentiated encoder: sqrt(2) * encoder noise / 4 ms), so the sync
  // interpolates by Hermite (joint_history.hpp).
  std::normal_distribution<double> nd(0.0, std::sqrt(2.0) * sc_.dynamics.encoder_noise_rad / T);
  JointVector qd_m = v;
  for (int j = 0; j < kJointCount; ++j) qd_m[j] += nd(qd_rng_);
  qd_measured_ = qd_m;
  history_.push(now_ + sc_.timing.robot_clock_offset_ns, q_m, qd_m);
  tracker_.on_cycle(now_ + sc_.timing.robot_clock_offset_ns);
  return q_m;
}

void StepSimulator::acquire_ready() {
  const TimingModel& tm = sc_.timing;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Nanos readout = sensor_.readout.readout_ns(sensor_.roi);
  for (Frame& f : in_flight_) {
    if (f.acquired || f.lost) continue;
    if (f.tau_rx < busy_until_) {
      f.busy = true;
      f.acquired = true;
      f.result.status = static_cast<std::uint8_t>(net::ResultStatus::kBusy);
      f.tau_arrival = f.tau_rx + kBusyAnswerNs + tm.wire_delay_ns;
      continue;
    }
    if (f.tau_start == 0) {
      f.tau_start = f.tau_rx + tm.camera_start_latency_ns +
                    static_cast<Nanos>(unit(rng_) * static_cast<double>(tm.sensor_jitter_ns));
    }
    if (f.tau_start + readout > now_)
      break;  // the trajectory does not reach the end of this frame yet
    busy_until_ = f.tau_start + readout;
    const Nanos tau_start = f.tau_start;
    const CameraFrame cf = camera_->capture(
        [&](double off) { return true_T_B_S(static_cast<double>(tau_start) + off); }, ++frame_no_);
    net::Result& r = f.result;
    r.t_rx_ns = f.tau_rx + tm.sensor_clock_offset_ns;
    r.start_offset_ns = (tau_start + tm.sensor_clock_offset_ns) - r.t_rx_ns;
    r.status = static_cast<std::uint8_t>(cf.measurement.status);
    r.joint = static_cast<std::uint8_t>(sc_.joint);
    r.frame = frame_no_;
    if (cf.measurement.valid()) {
      r.seam_offset_ns =
          (tau_start + tm.sensor_clock_offset_ns + std::llround(cf.seam_offset_ns)) - r.t_rx_ns;
      r.p_S_mm = {cf.measurement.p_S.x(), cf.measurement.p_S.y(), cf.measurement.p_S.z()};
      r.alpha_rad = cf.measurement.alpha_rad;
      r.quality = cf.measurement.quality;
      r.column_px = cf.measurement.column;
    }
    f.acquired = true;
    f.tau_arrival = busy_until_ + tm.processing_ns + tm.wire_delay_ns +
                    static_cast<Nanos>(unit(rng_) * static_cast<double>(tm.wire_jitter_ns));
    if (unit(rng_) < tm.result_loss) f.lost = true;
  }
}

void StepSimulator::sensor_cycle(std::vector<SeamLocation>& arrived) {
  if (!camera_) throw std::logic_error("StepSimulator::sensor_cycle: built without a camera");
  const TimingModel& tm = sc_.timing;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // Trigger for this cycle.
  Frame f;
  f.seq = ++seq_;
  f.tau_send = now_ + tm.send_latency_ns;
  f.result.t_send_ns = f.tau_send + tm.robot_clock_offset_ns;
  f.tau_rx = f.tau_send + tm.wire_delay_ns +
             static_cast<Nanos>(unit(rng_) * static_cast<double>(tm.wire_jitter_ns));
  f.lost = unit(rng_) < tm.trigger_loss;
  tracker_.on_sent(f.seq, f.result.t_send_ns);
  in_flight_.push_back(f);
  acquire_ready();
  // Deliver what has arrived by now, in order.
  while (!in_flight_.empty()) {
    Frame& g = in_flight_.front();
    if (g.lost) {
      in_flight_.pop_front();
      continue;
    }
    if (!g.acquired || g.tau_arrival > now_) break;
    if (tracker_.on_result(g.seq, g.result, g.tau_arrival + tm.robot_clock_offset_ns) ==
            MatchResult::kMatched &&
        g.result.status == static_cast<std::uint8_t>(net::ResultStatus::kOk)) {
      pending_.push_back(g);
    }
    in_flight_.pop_front();
  }
  while (!pending_.empty()) {
    SyncedSeam s;
    const SyncStatus st = synchronise(pending_.front().seq, pending_.front().result,
                                      SyncMode::kPerFrame, sync_, history_, kin_, &s);
    if (st == SyncStatus::kNotYet) break;
    if (st == SyncStatus::kOk) {
      synced_.push_back(s);
      arrived.push_back(make_seam_location(s.seq, s.T_B_C, s.measurement));
    }
    pending_.pop_front();
  }
}

}  // namespace seamtrack::robot
