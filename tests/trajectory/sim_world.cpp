#include "sim_world.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::robot::testing {
namespace {

constexpr std::size_t kKeepCycles = 6;     // true states kept for the camera
constexpr std::size_t kKeepMeasured = 64;  // joint samples kept for the sync
constexpr double kFlaggedQuality = 0.1;    // what the vision reports for a spatter frame it notices

}  // namespace

SimWorld::SimWorld(const Kinematics& kinematics, const SensorModel& sensor,
                   const ToolGeometry& tool, SimCamera& camera, const SimWorldConfig& config,
                   const JointVector& q0)
    : kin_(kinematics),
      sensor_(sensor),
      tool_(tool),
      camera_(camera),
      cfg_(config),
      rng_(config.seed),
      qd_rng_(config.seed + 0x5EED) {
  now_.tau_ns = 0.0;
  now_.q = q0;
  now_.qd.setZero();
  states_.push_back(now_);
  measured_.push_back(JointSample{0, q0, JointVector::Zero(), config.joint_velocities});
  r_prev_ = q0;
}

JointVector SimWorld::robot_step(const JointVector& q_d, const JointVector& /*qd_d*/) {
  const double T = static_cast<double>(kRobotCycleNs);
  const double tau0 = static_cast<double>(cycle_) * T;
  const JointVector r0 = r_prev_;
  const JointVector rdot = (q_d - r0) / T;                        // rad/ns
  const double w = 2.0 * M_PI * cfg_.dynamics.natural_hz * 1e-9;  // rad/ns
  const double z = cfg_.dynamics.damping;
  const double h = static_cast<double>(cfg_.dynamics.integration_step_ns);
  const int steps = std::max(1, static_cast<int>(std::lround(T / h)));
  const double dt = T / steps;
  auto acc = [&](double t, const JointVector& q, const JointVector& qd) -> JointVector {
    const JointVector r = r0 + rdot * (t - tau0);
    return w * w * (r - q) + 2.0 * z * w * (rdot - qd);
  };
  State s = now_;
  for (int i = 0; i < steps; ++i) {
    const double t = s.tau_ns;
    const JointVector k1q = s.qd, k1v = acc(t, s.q, s.qd);
    const JointVector k2q = s.qd + 0.5 * dt * k1v,
                      k2v = acc(t + 0.5 * dt, s.q + 0.5 * dt * k1q, k2q);
    const JointVector k3q = s.qd + 0.5 * dt * k2v,
                      k3v = acc(t + 0.5 * dt, s.q + 0.5 * dt * k2q, k3q);
    const JointVector k4q = s.qd + dt * k3v, k4v = acc(t + dt, s.q + dt * k3q, k4q);
    s.q += dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
    s.qd += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    s.tau_ns = tau0 + dt * (i + 1);
    states_.push_back(s);
  }
  now_ = s;
  while (states_.size() > kKeepCycles * static_cast<std::size_t>(steps) + 1) states_.pop_front();
  r_prev_ = q_d;
  ++cycle_;
  std::normal_distribution<double> noise(0.0, cfg_.dynamics.encoder_noise_rad);
  JointVector q_m = now_.q;
  for (int i = 0; i < kJointCount; ++i) q_m[i] += noise(rng_);
  JointVector qd_m = now_.qd * 1e9;  // rad/s
  // Velocity noise from its own stream, so that switching velocities on or
  // off leaves every other random draw of the world unchanged.
  std::normal_distribution<double> qd_noise(
      0.0, std::sqrt(2.0) * cfg_.dynamics.encoder_noise_rad / (kRobotCycleNs * 1e-9));
  for (int i = 0; i < kJointCount; ++i) qd_m[i] += qd_noise(qd_rng_);
  measured_.push_back(JointSample{cycle_ * kRobotCycleNs, q_m, qd_m, cfg_.joint_velocities});
  while (measured_.size() > kKeepMeasured) measured_.pop_front();
  return q_m;
}

JointVector SimWorld::q_true_at(double tau_ns) const {
  if (tau_ns <= states_.front().tau_ns) return states_.front().q;
  if (tau_ns >= states_.back().tau_ns) return states_.back().q;
  auto it = std::lower_bound(states_.begin(), states_.end(), tau_ns,
                             [](const State& s, double t) { return s.tau_ns < t; });
  const State& b = *it;
  const State& a = *(it - 1);
  const double u = (tau_ns - a.tau_ns) / (b.tau_ns - a.tau_ns);
  // Cubic Hermite with the velocities: exact to the integration's order.
  const double dt = b.tau_ns - a.tau_ns;
  const double u2 = u * u, u3 = u2 * u;
  return (2 * u3 - 3 * u2 + 1) * a.q + (u3 - 2 * u2 + u) * dt * a.qd + (-2 * u3 + 3 * u2) * b.q +
         (u3 - u2) * dt * b.qd;
}

JointVector SimWorld::q_measured_at(double tau_ns) const {
  // The two measured samples around tau, interpolated by robot/joint_history.hpp's
  // rules (Hermite with velocities, else the straight line).
  if (tau_ns <= static_cast<double>(measured_.front().t_ns)) return measured_.front().q;
  const Nanos t = std::llround(tau_ns);
  for (std::size_t i = 1; i < measured_.size(); ++i) {
    if (t <= measured_[i].t_ns) {
      const JointSample& a = measured_[i - 1];
      const JointSample& b = measured_[i];
      if (a.has_velocity && b.has_velocity) return JointHistory<>::interpolate_hermite(a, b, t);
      return JointHistory<>::interpolate_linear(a, b, t);
    }
  }
  return measured_.back().q;
}

void SimWorld::sensor_cycle(std::vector<SeamLocation>& arrived) {
  // The robot state is known up to tau = cycle_ * T; trigger j = cycle_ - 2
  // has been read out by then (start <= 1.2 ms + 3.5 ms readout), and its
  // result (about 5.5 ms after the trigger) is at the robot for the next cycle.
  const long j = cycle_ - 2;
  if (j < 0) return;
  ++triggers_;
  if (cfg_.answer_triggers >= 0 && j >= cfg_.answer_triggers) return;
  const TimingModel& tm = cfg_.timing;
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const double tau_send = static_cast<double>(j * kRobotCycleNs + tm.send_latency_ns);
  const double tau_rx = tau_send + static_cast<double>(tm.wire_delay_ns) +
                        uni(rng_) * static_cast<double>(tm.wire_jitter_ns);
  const double tau_start = tau_rx + static_cast<double>(tm.camera_start_latency_ns) +
                           uni(rng_) * static_cast<double>(tm.sensor_jitter_ns);
  const Transform T_N_S = tool_.T_N_S;
  CameraFrame frame = camera_.capture(
      [&](double offset_ns) { return kin_.forward(q_true_at(tau_start + offset_ns)) * T_N_S; },
      static_cast<std::uint64_t>(j));
  if (uni(rng_) < cfg_.result_loss) {
    ++lost_;
    return;
  }
  SeamMeasurement m = frame.measurement;
  if (m.valid() && uni(rng_) < cfg_.unreliable_fraction) {
    ++spatter_;
    if (uni(rng_) < 0.5) {
      m.quality = kFlaggedQuality;
    } else {
      const double mag =
          cfg_.spatter_min_mm + uni(rng_) * (cfg_.spatter_max_mm - cfg_.spatter_min_mm);
      m.p_S.y() += uni(rng_) < 0.5 ? -mag : mag;
    }
  }
  // Per-frame synchronisation on the robot clock: t_s = t_send + d_net +
  // (t_seam - t_rx), the last term a difference of sensor-clock times.
  const double off_r = static_cast<double>(tm.robot_clock_offset_ns);
  const double off_s = static_cast<double>(tm.sensor_clock_offset_ns);
  const double t_send_robot = tau_send + off_r;
  const double t_rx_sensor = tau_rx + off_s;
  const double t_seam_sensor = tau_start + frame.seam_offset_ns + off_s;
  const double d_net_cal =
      static_cast<double>(tm.wire_delay_ns) + 0.5 * static_cast<double>(tm.wire_jitter_ns);
  const double t_s_robot = t_send_robot + d_net_cal + (t_seam_sensor - t_rx_sensor);
  JointVector q_s = cfg_.ideal_sync ? q_true_at(tau_start + frame.seam_offset_ns)
                                    : q_measured_at(t_s_robot - off_r);
  const Transform T_B_S = kin_.forward(q_s) * T_N_S;
  const Transform T_B_C = T_B_S * seam_frame_T_S_C(m.p_S, m.alpha_rad);
  arrived.push_back(make_seam_location(static_cast<std::uint64_t>(j), T_B_C, m));
}

Transform SimWorld::true_T_B_N() const {
  return kin_.forward(now_.q);
}

ProcedureIo SimWorld::io() {
  ProcedureIo io;
  io.robot_step = [this](const JointVector& q_d, const JointVector& qd_d) {
    return robot_step(q_d, qd_d);
  };
  io.sensor_cycle = [this](std::vector<SeamLocation>& a) { sensor_cycle(a); };
  io.true_T_B_N = [this]() { return true_T_B_N(); };
  return io;
}

}  // namespace seamtrack::robot::testing
