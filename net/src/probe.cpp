#include "seamtrack/net/probe.hpp"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <thread>

namespace seamtrack::net {

Percentiles percentiles(std::vector<std::int64_t> v) {
  Percentiles p;
  p.n = v.size();
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  auto rank = [&](double q) {
    const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
    return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
  };
  p.p50 = rank(0.50);
  p.p99 = rank(0.99);
  p.p999 = rank(0.999);
  p.max = v.back();
  return p;
}

namespace {
constexpr double kMinProbeRateHz = 0.01;               // 100 s between triggers
constexpr double kMaxProbeRateHz = 1e6;                // 1 us between triggers
constexpr std::uint64_t kMaxProbeCount = 100'000'000;  // the sample table: 100 M x 56 bytes
constexpr double kMaxProbeDurationS = 1e6;             // count / rate: due times stay in int64 ns
bool set_fifo(int priority) {
  if (priority <= 0) return true;
  sched_param p{};
  p.sched_priority = priority;
  return pthread_setschedparam(pthread_self(), SCHED_FIFO, &p) == 0;
}
void set_other() {
  sched_param p{};
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &p);
}
// Pins the calling thread to one CPU; the previous mask goes to *previous.
bool pin_to(int cpu, cpu_set_t* previous) {
  if (cpu < 0 || cpu >= CPU_SETSIZE) return false;
  if (pthread_getaffinity_np(pthread_self(), sizeof *previous, previous) != 0) return false;
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(cpu, &one);
  return pthread_setaffinity_np(pthread_self(), sizeof one, &one) == 0;
}

template <class F>
Percentiles collect(const std::vector<ProbeSample>& s, bool ok_only, F field) {
  std::vector<std::int64_t> v;
  v.reserve(s.size());
  for (const ProbeSample& x : s) {
    if (!x.answered) continue;
    if (ok_only && x.frame == 0) continue;
    v.push_back(field(x));
  }
  return percentiles(std::move(v));
}
}  // namespace

Percentiles ProbeReport::start_offset() const {
  return collect(samples, true, [](const ProbeSample& x) { return x.start_offset_ns; });
}
Percentiles ProbeReport::seam_offset() const {
  std::vector<std::int64_t> v;
  for (const ProbeSample& x : samples) {
    if (x.answered && x.status == static_cast<std::uint8_t>(ResultStatus::kOk))
      v.push_back(x.seam_offset_ns);
  }
  return percentiles(std::move(v));
}
Percentiles ProbeReport::rx_to_tx() const {
  return collect(samples, false, [](const ProbeSample& x) { return x.rx_to_tx_ns; });
}
Percentiles ProbeReport::round_trip() const {
  return collect(samples, false, [](const ProbeSample& x) { return x.round_trip_ns; });
}

bool is_error_status(std::uint8_t status) {
  switch (static_cast<ResultStatus>(status)) {
    case ResultStatus::kOk:
    case ResultStatus::kNoLine:
    case ResultStatus::kNoSeam:
    case ResultStatus::kLowQuality:
    case ResultStatus::kBusy:
      return false;
    default:
      return true;
  }
}

std::uint64_t ProbeReport::errors() const {
  std::uint64_t n = 0;
  for (int s = 0; s < 256; ++s)
    if (is_error_status(static_cast<std::uint8_t>(s))) n += by_status[s];
  return n;
}

std::string validate(const ProbeOptions& o) {
  if (!(std::isfinite(o.rate_hz) && o.rate_hz >= kMinProbeRateHz && o.rate_hz <= kMaxProbeRateHz))
    return "the rate must be a number in [0.01, 1e6] Hz";
  if (o.count == 0) return "the count must be at least 1";
  if (o.count > kMaxProbeCount) return "the count must be at most 1e8";
  if (static_cast<double>(o.count) / o.rate_hz > kMaxProbeDurationS)
    return "count / rate must be at most 1e6 s";
  if (o.target.port == 0) return "port 0 is no sensor's trigger port (give its network.port)";
  if (o.drain_timeout_ns < 0) return "the drain timeout must not be negative";
  return {};
}

bool run_probe(const ProbeOptions& o, ProbeReport* report, std::string* error) {
  if (const std::string why = validate(o); !why.empty()) {
    if (error != nullptr) *error = why;
    return false;
  }
  UdpOptions uo;
  uo.bind_address = o.bind_address;
  uo.timestamps = TimestampMode::kSoftware;
  uo.receive_buffer_bytes = 4 << 20;
  auto ep = UdpEndpoint::open(uo, error);
  if (!ep) return false;
  ProbeReport& r = *report;
  r = ProbeReport{};
  r.samples.assign(o.count, ProbeSample{});
  const auto robot_now = [&] { return clock_now_ns(CLOCK_MONOTONIC) + o.robot_clock_offset_ns; };
  std::atomic<std::uint64_t> answered{0};

  if (!set_fifo(o.realtime_priority)) {
    if (error != nullptr) *error = "SCHED_FIFO for the probe refused (needs CAP_SYS_NICE)";
    return false;
  }
  std::thread receiver([&] {
    set_fifo(o.realtime_priority);
    std::vector<RxDatagram> batch(kMaxBatch);
    for (;;) {
      const int n = ep->receive(batch);
      if (n <= 0) {
        if (ep->is_shut_down()) return;
        continue;
      }
      const Nanos t_robot = robot_now();
      for (int i = 0; i < n; ++i) {
        Header h;
        Result res;
        const auto bytes = batch[static_cast<std::size_t>(i)].bytes();
        if (decode(bytes, &h, &res) != DecodeStatus::kOk) {
          std::uint32_t refused_seq = 0;
          VersionRefused v;
          if (decode_version_refusal(bytes, &refused_seq, &v)) {
            ++r.version_refused;
            r.sensor_major = v.sensor_major;
            r.sensor_minor = v.sensor_minor;
          } else {
            ++r.unexpected;
          }
          continue;
        }
        const std::uint32_t k = h.seq - o.first_seq;
        if (k >= o.count) {
          ++r.unexpected;
          continue;
        }
        ProbeSample& s = r.samples[k];
        if (s.answered) {
          ++r.duplicates;
          continue;
        }
        s.answered = true;
        s.status = res.status;
        s.frame = res.frame;
        s.start_offset_ns = res.start_offset_ns;
        s.seam_offset_ns = res.seam_offset_ns;
        s.rx_to_tx_ns = res.t_tx_ns - res.t_rx_ns;
        s.round_trip_ns = t_robot - res.t_send_ns;
        s.t_rx_ns = res.t_rx_ns;
        ++r.by_status[res.status];
        answered.fetch_add(1, std::memory_order_release);
      }
    }
  });

  // Only the sender is pinned (after the receiver started, which keeps the
  // caller's mask). A refused pin is reported after the receiver is joined.
  cpu_set_t previous_mask;
  CPU_ZERO(&previous_mask);
  const bool pinned = o.sender_cpu >= 0 && pin_to(o.sender_cpu, &previous_mask);
  const bool pin_failed = o.sender_cpu >= 0 && !pinned;
  const Nanos period = static_cast<Nanos>(std::llround(1e9 / o.rate_hz));
  const Nanos t0 = clock_now_ns(CLOCK_MONOTONIC) + 10 * kNanosPerMilli;
  std::array<std::uint8_t, kHeaderSize + Trigger::kWireSize> buf;
  for (std::uint64_t k = 0; k < o.count && !pin_failed; ++k) {
    const Nanos due = t0 + static_cast<Nanos>(k) * period;
    timespec ts{static_cast<time_t>(due / kNanosPerSecond),
                static_cast<long>(due % kNanosPerSecond)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    Trigger t;
    t.t_send_ns = robot_now();
    t.preset_id = o.preset_id;
    const std::size_t len = encode(o.first_seq + static_cast<std::uint32_t>(k), t, buf);
    if (ep->send_to(o.target, std::span<const std::uint8_t>(buf.data(), len))) {
      ++r.sent;
    } else {
      ++r.send_errors;
    }
  }
  // Wait for the stragglers: until all are in or the drain timeout passes.
  const Nanos drain_end = clock_now_ns(CLOCK_MONOTONIC) + o.drain_timeout_ns;
  while (answered.load(std::memory_order_acquire) < r.sent &&
         clock_now_ns(CLOCK_MONOTONIC) < drain_end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  r.duration_ns = clock_now_ns(CLOCK_MONOTONIC) - t0;
  ep->shutdown();
  receiver.join();
  if (o.realtime_priority > 0) set_other();
  if (pinned) pthread_setaffinity_np(pthread_self(), sizeof previous_mask, &previous_mask);
  if (pin_failed) {
    if (error != nullptr)
      *error = "cannot pin the probe's sender to CPU " + std::to_string(o.sender_cpu);
    return false;
  }
  r.answered = answered.load();
  r.lost = r.sent - std::min(r.sent, r.answered);
  return true;
}

}  // namespace seamtrack::net
