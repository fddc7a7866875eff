// In-process end-to-end run (see sim_run.hpp).
#include "seamtrack/robot/sim_run.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <random>

namespace seamtrack::robot {

namespace {
constexpr std::size_t kPendingCapacity = 64;  // results waiting for the joint sample after t_s
constexpr Nanos kBusyAnswerNs = 30'000;       // a BUSY result leaves this long after t_rx
}  // namespace

ErrorSummary summarise(const std::vector<SeamPointError>& errors) {
  ErrorSummary s;
  s.points = errors.size();
  if (errors.empty()) return s;
  double pp = 0.0, aa = 0.0, am = 0.0;
  for (const auto& e : errors) {
    pp += e.perp_mm * e.perp_mm;
    aa += e.along_mm * e.along_mm;
    am += e.along_mm;
    s.perp_max_mm = std::max(s.perp_max_mm, std::abs(e.perp_mm));
    s.along_max_mm = std::max(s.along_max_mm, std::abs(e.along_mm));
  }
  const double n = static_cast<double>(errors.size());
  s.perp_rms_mm = std::sqrt(pp / n);
  s.along_rms_mm = std::sqrt(aa / n);
  s.along_mean_mm = am / n;
  return s;
}

SeamPointError point_error(const SeamCurve& seam, std::uint32_t seq,
                           const Eigen::Vector3d& p_meas_B, double s_true_mm) {
  SeamPointError e;
  e.seq = seq;
  e.s_true_mm = s_true_mm;
  e.p_meas_B = p_meas_B;
  e.p_true_B = seam.point_B(s_true_mm);
  e.s_meas_mm = seam.project(p_meas_B, s_true_mm);
  const Transform W = seam.frame_B(e.s_meas_mm);
  const Eigen::Vector3d d = p_meas_B - W.translation();
  e.perp_mm = d.norm() * (d.dot(W.linear().col(1)) >= 0.0 ? 1.0 : -1.0);
  e.along_mm = e.s_meas_mm - s_true_mm;
  return e;
}

RobotSim simulate_robot(const SimScenario& scenario, const Kinematics& kinematics) {
  const TeachMotion motion(scenario);
  RobotSim robot(kinematics, scenario.dynamics, scenario.T_N_S);
  robot.run([&](Nanos tau) { return motion.T_B_S(tau); }, motion.duration_ns(),
            kinematics.model().q_home, scenario.seed * 7919 + 1);
  return robot;
}

RunReport run_in_process(const SimScenario& sc, const SensorModel& sensor, const RobotSim& robot,
                         SimCamera& camera, const RunOptions& options) {
  RunReport rep;
  const TimingModel& tm = sc.timing;
  std::mt19937_64 rng(sc.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto uniform_ns = [&](Nanos width) {
    return static_cast<Nanos>(unit(rng) * static_cast<double>(width));
  };
  const Nanos readout = sensor.readout.readout_ns(sensor.roi);
  const Nanos to_sensor = tm.sensor_clock_offset_ns;  // tau -> sensor clock
  const Nanos to_robot = tm.robot_clock_offset_ns;    // tau -> robot clock

  // ---- sensor side: every trigger's fate, in true time ----
  const auto& measured = robot.measured();
  Nanos busy_until = -1;
  std::uint64_t frame_no = 0;
  std::uint32_t missed = 0;
  double sum_delta = 0.0, sum_net = 0.0;
  std::size_t n_seen = 0;
  for (std::size_t k = 0; k < measured.size(); ++k) {
    if (k % static_cast<std::size_t>(sc.trigger_every_cycles) != 0) continue;
    FrameRecord f;
    f.seq = static_cast<std::uint32_t>(k / static_cast<std::size_t>(sc.trigger_every_cycles) + 1);
    f.truth.tau_send_ns = measured[k].t_ns + tm.send_latency_ns;
    f.result.t_send_ns = f.truth.tau_send_ns + to_robot;  // robot clock stamp
    f.trigger_lost = unit(rng) < tm.trigger_loss;
    f.truth.tau_rx_ns = f.truth.tau_send_ns + tm.wire_delay_ns + uniform_ns(tm.wire_jitter_ns);
    if (f.trigger_lost) {
      ++missed;
      rep.frames.push_back(f);
      continue;
    }
    net::Result& r = f.result;
    r.t_rx_ns = f.truth.tau_rx_ns + to_sensor;
    r.clock_state = static_cast<std::uint8_t>(net::ClockState::kMonotonic);
    r.timestamp_source = static_cast<std::uint8_t>(net::TimestampSource::kKernelSoftware);
    r.roi_x = static_cast<std::uint16_t>(sensor.roi.x);
    r.roi_y = static_cast<std::uint16_t>(sensor.roi.y);
    r.roi_width = static_cast<std::uint16_t>(sensor.roi.width);
    r.roi_height = static_cast<std::uint16_t>(sensor.roi.height);
    r.joint = static_cast<std::uint8_t>(sc.joint);
    Nanos tau_tx;
    if (f.truth.tau_rx_ns < busy_until) {
      f.busy = true;
      ++missed;
      r.status = static_cast<std::uint8_t>(net::ResultStatus::kBusy);
      r.p_S_mm = {std::nan(""), std::nan(""), std::nan("")};
      tau_tx = f.truth.tau_rx_ns + kBusyAnswerNs;
    } else {
      f.truth.tau_start_ns =
          f.truth.tau_rx_ns + tm.camera_start_latency_ns + uniform_ns(tm.sensor_jitter_ns);
      busy_until = f.truth.tau_start_ns + readout;
      const Nanos tau_start = f.truth.tau_start_ns;
      const CameraFrame cf = camera.capture(
          [&](double offset_ns) {
            return robot.T_B_S_true(static_cast<double>(tau_start) + offset_ns);
          },
          ++frame_no);
      r.frame = frame_no;
      // The sensor's own clock: t_start and t_seam are read on it, offsets are differences.
      const Nanos t_start_sensor = tau_start + to_sensor;
      r.start_offset_ns = t_start_sensor - r.t_rx_ns;
      r.status = static_cast<std::uint8_t>(cf.measurement.status);
      if (cf.measurement.valid()) {
        const Nanos t_seam_sensor =
            t_start_sensor + static_cast<Nanos>(std::llround(cf.seam_offset_ns));
        r.seam_offset_ns = t_seam_sensor - r.t_rx_ns;
        r.p_S_mm = {cf.measurement.p_S.x(), cf.measurement.p_S.y(), cf.measurement.p_S.z()};
        r.alpha_rad = cf.measurement.alpha_rad;
        r.quality = cf.measurement.quality;
        r.column_px = cf.measurement.column;
        f.truth.seam_seen = true;
        f.truth.tau_seam_ns = static_cast<double>(tau_start) + cf.seam_offset_ns;
        f.truth.s_true_mm = cf.s_true_mm;
        f.truth.p_true_B = cf.p_true_B;
        sum_delta += f.truth.tau_seam_ns - static_cast<double>(f.truth.tau_send_ns);
        sum_net += static_cast<double>(f.truth.tau_rx_ns - f.truth.tau_send_ns);
        ++n_seen;
      } else {
        r.p_S_mm = {std::nan(""), std::nan(""), std::nan("")};
      }
      tau_tx = busy_until + tm.processing_ns;
    }
    r.missed_triggers = missed;
    r.t_tx_ns = tau_tx + to_sensor;
    f.truth.tau_arrival_ns = tau_tx + tm.wire_delay_ns + uniform_ns(tm.wire_jitter_ns);
    f.result_lost = unit(rng) < tm.result_loss;
    rep.frames.push_back(f);
  }
  if (n_seen > 0) {
    rep.true_delta_T_ns = sum_delta / static_cast<double>(n_seen);
    rep.true_d_net_ns = sum_net / static_cast<double>(n_seen);
  }

  // ---- robot side: cycles and arrivals in time order, robot clock only ----
  std::vector<std::size_t> arrivals;
  for (std::size_t i = 0; i < rep.frames.size(); ++i) {
    if (!rep.frames[i].trigger_lost && !rep.frames[i].result_lost) arrivals.push_back(i);
  }
  std::sort(arrivals.begin(), arrivals.end(), [&](std::size_t a, std::size_t b) {
    return rep.frames[a].truth.tau_arrival_ns < rep.frames[b].truth.tau_arrival_ns;
  });
  TriggerTracker tracker(options.tracker);
  JointHistory<> history;
  const Kinematics& kin = robot.kinematics();
  std::array<SeamLocationBuffer, kSyncModeCount> buffers{
      SeamLocationBuffer(options.buffer_capacity), SeamLocationBuffer(options.buffer_capacity)};
  std::array<std::deque<std::size_t>, kSyncModeCount> pending;
  for (int m = 0; m < kSyncModeCount; ++m)
    rep.modes[static_cast<std::size_t>(m)].mode = static_cast<SyncMode>(m);

  auto try_pending = [&]() {
    for (int m = 0; m < kSyncModeCount; ++m) {
      auto& q = pending[static_cast<std::size_t>(m)];
      ModeOutcome& out = rep.modes[static_cast<std::size_t>(m)];
      while (!q.empty()) {
        const FrameRecord& f = rep.frames[q.front()];
        SyncedSeam seam;
        const SyncStatus st =
            synchronise(f.seq, f.result, out.mode, options.sync, history, kin, &seam);
        if (st == SyncStatus::kNotYet) break;  // keep the order: wait for the next joint sample
        ++out.sync_status[static_cast<std::size_t>(st)];
        if (st == SyncStatus::kOk) buffers[static_cast<std::size_t>(m)].add(seam);
        q.pop_front();
      }
    }
  };

  std::size_t next_arrival = 0;
  std::size_t next_frame = 0;
  for (std::size_t k = 0; k < measured.size(); ++k) {
    const Nanos tau_k = measured[k].t_ns;
    // Results that arrived before this cycle.
    while (next_arrival < arrivals.size() &&
           rep.frames[arrivals[next_arrival]].truth.tau_arrival_ns < tau_k) {
      const std::size_t i = arrivals[next_arrival++];
      const FrameRecord& f = rep.frames[i];
      const Nanos t_arrival_robot = f.truth.tau_arrival_ns + to_robot;
      if (tracker.on_result(f.seq, f.result, t_arrival_robot) == MatchResult::kMatched &&
          f.result.status == static_cast<std::uint8_t>(net::ResultStatus::kOk)) {
        for (int m = 0; m < kSyncModeCount; ++m) {
          auto& q = pending[static_cast<std::size_t>(m)];
          if (q.size() >= kPendingCapacity) {
            ++rep.modes[static_cast<std::size_t>(m)].pending_overflow;
            continue;
          }
          q.push_back(i);
        }
      }
      try_pending();
    }
    // The cycle: joint sample (robot clock), expire old triggers, send the next trigger.
    history.push(tau_k + to_robot, measured[k].q);
    ++rep.cycles;
    tracker.on_cycle(tau_k + to_robot);
    try_pending();
    if (next_frame < rep.frames.size() &&
        rep.frames[next_frame].truth.tau_send_ns - tm.send_latency_ns == tau_k) {
      tracker.on_sent(rep.frames[next_frame].seq, rep.frames[next_frame].result.t_send_ns);
      ++next_frame;
    }
  }
  // Results still on their way after the last cycle are taken (counted, not
  // synchronised: no joint sample follows them); then what is outstanding is lost.
  while (next_arrival < arrivals.size()) {
    const FrameRecord& f = rep.frames[arrivals[next_arrival++]];
    tracker.on_result(f.seq, f.result, f.truth.tau_arrival_ns + to_robot);
  }
  // After the run: whatever is still outstanding is lost.
  tracker.on_cycle(measured.back().t_ns + to_robot + 2 * options.tracker.result_timeout_ns +
                   tm.send_latency_ns);
  rep.stats = tracker.stats();
  rep.latency_p50_ns = tracker.latency_percentile(50.0);
  rep.latency_p99_ns = tracker.latency_percentile(99.0);

  // ---- ground truth evaluation (against the seam points: the root of a V) ----
  const SeamCurve truth = true_seam(sc);
  std::vector<const FrameRecord*> by_seq(rep.frames.size() + 2, nullptr);
  for (const FrameRecord& f : rep.frames) {
    if (f.seq < by_seq.size()) by_seq[f.seq] = &f;
  }
  for (int m = 0; m < kSyncModeCount; ++m) {
    ModeOutcome& out = rep.modes[static_cast<std::size_t>(m)];
    out.seams = buffers[static_cast<std::size_t>(m)].entries();
    for (const SyncedSeam& s : out.seams) {
      const FrameRecord* f = s.seq < by_seq.size() ? by_seq[s.seq] : nullptr;
      if (f == nullptr || !f->truth.seam_seen) continue;
      if (f->truth.s_true_mm < 0.0 || f->truth.s_true_mm > sc.seam.length_mm()) continue;
      out.errors.push_back(point_error(truth, s.seq, s.T_B_C.translation(), f->truth.s_true_mm));
    }
    out.summary = summarise(out.errors);
  }
  return rep;
}

LateralRecording record_lateral(const SimScenario& sc, const RobotSim& robot,
                                const RunReport& rep) {
  LateralRecording rec;
  const TeachMotion motion(sc);
  const Eigen::Vector3d y_dir = motion.T_B_S(0).linear().col(1);
  for (const JointSample& s : robot.measured()) {
    const Transform T_B_S = robot.kinematics().forward(s.q) * sc.T_N_S;
    rec.robot_t_ns.push_back(s.t_ns + sc.timing.robot_clock_offset_ns);
    rec.robot_lateral_mm.push_back(T_B_S.translation().dot(y_dir));
  }
  for (const FrameRecord& f : rep.frames) {
    if (f.trigger_lost || f.result_lost) continue;
    if (f.result.status != static_cast<std::uint8_t>(net::ResultStatus::kOk)) continue;
    rec.t_send_ns.push_back(f.result.t_send_ns);
    rec.seam_offset_ns.push_back(f.result.seam_offset_ns);
    rec.y_mm.push_back(f.result.p_S_mm[1]);
  }
  return rec;
}

}  // namespace seamtrack::robot
