// The real-time trigger loop (see sensor_client.hpp).
#include "seamtrack/robot/sensor_client.hpp"

#include <time.h>

#include <cerrno>

namespace seamtrack::robot {

namespace {
timespec to_timespec(Nanos t) {
  timespec ts;
  ts.tv_sec = static_cast<time_t>(t / kNanosPerSecond);
  ts.tv_nsec = static_cast<long>(t % kNanosPerSecond);
  return ts;
}
}  // namespace

SensorClient::SensorClient(const SensorClientOptions& options, const Kinematics& kinematics)
    : options_(options),
      kinematics_(kinematics),
      tracker_(options.tracker),
      buffers_{SeamLocationBuffer(options.buffer_capacity),
               SeamLocationBuffer(options.buffer_capacity)} {
  result_log_.reserve(options.result_log_capacity);
}

std::unique_ptr<SensorClient> SensorClient::open(const SensorClientOptions& options,
                                                 const Kinematics& kinematics, std::string* error) {
  if (options.period_ns <= 0 || options.trigger_every_cycles < 1) {
    *error = "period_ns and trigger_every_cycles must be positive";
    return nullptr;
  }
  std::unique_ptr<SensorClient> c(new SensorClient(options, kinematics));
  net::UdpOptions u;
  u.bind_address = options.bind_address;
  u.port = 0;
  u.timestamps = net::TimestampMode::kSoftware;
  u.sensor_clock = options.clock_id;  // the endpoint stamps arrivals on the robot's base clock
  u.allow_unbound_device = true;
  u.allowlist = {options.sensor.ip};
  c->endpoint_ = net::UdpEndpoint::open(u, error);
  if (!c->endpoint_) return nullptr;
  return c;
}

Nanos SensorClient::robot_now_ns() const {
  return net::clock_now_ns(options_.clock_id) + options_.robot_clock_offset_ns;
}

void SensorClient::drain_results() {
  for (;;) {
    const int n = endpoint_->receive_for(rx_, 0);
    if (n <= 0) return;
    for (int i = 0; i < n; ++i) {
      const net::RxDatagram& d = rx_[static_cast<std::size_t>(i)];
      net::Header h;
      net::Result r;
      if (!d.allowed || d.truncated || net::decode(d.bytes(), &h, &r) != net::DecodeStatus::kOk) {
        ++loop_.bad_datagrams;
        continue;
      }
      if (options_.drop_result && options_.drop_result(h.seq)) continue;
      const Nanos t_arrival = d.t_rx_ns + options_.robot_clock_offset_ns;  // robot clock
      if (tracker_.on_result(h.seq, r, t_arrival) != MatchResult::kMatched) continue;
      if (result_log_.size() < result_log_.capacity())
        result_log_.push_back(LoggedResult{h.seq, r, t_arrival});
      if (r.status != static_cast<std::uint8_t>(net::ResultStatus::kOk)) continue;
      for (auto& p : pending_) {
        if (!p.push(PendingResult{h.seq, r})) ++loop_.pending_overflow;
      }
    }
    if (static_cast<std::size_t>(n) < rx_.size()) return;
  }
}

void SensorClient::try_pending(std::vector<SyncedSeam>* per_frame) {
  for (int m = 0; m < kSyncModeCount; ++m) {
    PendingFifo& p = pending_[static_cast<std::size_t>(m)];
    while (p.count > 0) {
      SyncedSeam s;
      const SyncStatus st = synchronise(p.front().seq, p.front().result, static_cast<SyncMode>(m),
                                        options_.sync, history_, kinematics_, &s);
      if (st == SyncStatus::kNotYet) break;
      if (m == static_cast<int>(SyncMode::kPerFrame))
        ++loop_.sync_status[static_cast<std::size_t>(st)];
      if (st == SyncStatus::kOk) {
        buffers_[static_cast<std::size_t>(m)].add(s);
        if (per_frame && m == static_cast<int>(SyncMode::kPerFrame)) per_frame->push_back(s);
      }
      p.pop();
    }
  }
}

void SensorClient::run(std::uint64_t cycles, const std::function<JointVector(Nanos)>& read_joints) {
  Nanos next = net::clock_now_ns(options_.clock_id) + options_.period_ns;
  for (std::uint64_t k = 0; k < cycles && !stop_.load(); ++k) {
    const timespec ts = to_timespec(next);
    while (clock_nanosleep(options_.clock_id, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const Nanos woke = net::clock_now_ns(options_.clock_id);
    const Nanos late = woke - next;
    if (late > loop_.max_lateness_ns) loop_.max_lateness_ns = late;
    if (late > options_.period_ns) ++loop_.overruns;
    ++loop_.cycles;
    // Joints of this cycle, on the robot clock.
    const Nanos t_joint = woke + options_.robot_clock_offset_ns;
    history_.push(t_joint, read_joints(t_joint));
    drain_results();
    tracker_.on_cycle(robot_now_ns());
    try_pending();
    if (k % static_cast<std::uint64_t>(options_.trigger_every_cycles) == 0) send_trigger();
    next += options_.period_ns;
    // A cycle that overran is not made up for by a burst: skip to the next slot.
    const Nanos now = net::clock_now_ns(options_.clock_id);
    while (next <= now) next += options_.period_ns;
  }
  // Let the last results come in: joints keep coming, no triggers are sent,
  // and no result is waited for longer than the timeout.
  const Nanos until = robot_now_ns() + options_.tracker.result_timeout_ns + options_.period_ns;
  while (robot_now_ns() < until && !stop_.load()) {
    const timespec ts = to_timespec(next);
    while (clock_nanosleep(options_.clock_id, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const Nanos t_joint = net::clock_now_ns(options_.clock_id) + options_.robot_clock_offset_ns;
    history_.push(t_joint, read_joints(t_joint));
    drain_results();
    tracker_.on_cycle(robot_now_ns());
    try_pending();
    next += options_.period_ns;
  }
  tracker_.on_cycle(robot_now_ns() + options_.tracker.result_timeout_ns + 1);
}

void SensorClient::begin() {
  next_slot_ = net::clock_now_ns(options_.clock_id) + options_.period_ns;
}

Nanos SensorClient::wait_cycle() {
  const timespec ts = to_timespec(next_slot_);
  while (clock_nanosleep(options_.clock_id, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
  const Nanos late = net::clock_now_ns(options_.clock_id) - next_slot_;
  if (late > loop_.max_lateness_ns) loop_.max_lateness_ns = late;
  if (late > options_.period_ns) ++loop_.overruns;
  ++loop_.cycles;
  const Nanos slot = next_slot_;
  next_slot_ += options_.period_ns;
  return slot + options_.robot_clock_offset_ns;
}

void SensorClient::push_joints(Nanos t_robot_ns, const JointVector& q, const JointVector* qd) {
  if (qd) {
    history_.push(t_robot_ns, q, *qd);
  } else {
    history_.push(t_robot_ns, q);
  }
}

void SensorClient::poll(std::vector<SyncedSeam>* per_frame) {
  drain_results();
  tracker_.on_cycle(robot_now_ns());
  try_pending(per_frame);
}

void SensorClient::send_trigger() {
  net::Trigger t;
  const std::uint32_t seq = ++seq_;
  t.t_send_ns = robot_now_ns();
  const std::size_t n = net::encode(seq, t, tx_);
  const bool dropped = options_.drop_trigger && options_.drop_trigger(seq);
  if (!dropped && (n == 0 || !endpoint_->send_to(options_.sensor, {tx_.data(), n})))
    ++loop_.send_errors;
  tracker_.on_sent(seq, t.t_send_ns);
}

void SensorClient::finish(const std::function<JointVector(Nanos)>& read_joints) {
  const Nanos until = robot_now_ns() + options_.tracker.result_timeout_ns + options_.period_ns;
  while (robot_now_ns() < until && !stop_.load()) {
    const Nanos t = wait_cycle();
    history_.push(t, read_joints(t));
    poll(nullptr);
  }
  tracker_.on_cycle(robot_now_ns() + options_.tracker.result_timeout_ns + 1);
}

}  // namespace seamtrack::robot
