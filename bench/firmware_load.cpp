// firmware_load: the daemon's result path under a competing load.
// The real daemon in-process on loopback, configured as the example config
// runs it (sim camera in real time, every frame rendered with the sensor
// moving, ROI 512 x 32, SCHED_FIFO threads, trigger and readout on CPU 1,
// vision on CPU 1 too, memory locked), the robot-side probe at 250 Hz
// (SCHED_FIFO 50, on CPU 1), `stress-ng --cpu N` (Debian's, normal priority) loading every
// CPU for the whole run and, with --flood, garbage and foreign triggers
// beside the valid ones. Prints the acquisition start -> RESULT sent
// distribution (p50 / p99 / p99.9 / max), BUSY, queue_overflow, lost and
// slow_results, the daemon's per-stage summary of the last 1024 frames, and
// from a second run with the zero-readout camera (t_start is the instant the
// trigger thread starts the camera) receive -> start. Beside the main run a
// bare ticker thread (SCHED_FIFO 95, on the daemon's CPU, nothing but
// clock_nanosleep to the next millisecond) measures how late this machine
// wakes its highest-priority thread under the same load at the same time:
// its lateness is printed beside the daemon's figures, and their ratio, so
// that the daemon's worst case stands next to the machine's own bound.
// Speed is measured here, never asserted.
// --live-view: the live view on 127.0.0.1 (any port) with headless Chromium
// showing its page (10 frames/s) for the whole main run (the same figures
// within 10 % of a run without it, no BUSY added, is the live view's target).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/firmware/live_view.hpp"
#include "seamtrack/net/probe.hpp"

namespace st = seamtrack;

namespace {

int g_vision_cpu = 1;

st::firmware::DaemonConfig make_config(bool fifo, bool lock, bool still, bool zero_readout) {
  const std::string scene =
      still ? std::string("static_content: true")
            : std::string("motion: {speed_mm_s: 20, weave_amplitude_mm: 0.5, weave_period_s: 1.0}");
  const std::string yaml =
      std::string("sensor_model: ") + SEAMTRACK_SOURCE_DIR + "/testdata/sensor.yaml\n" +
      "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1], receive_buffer_bytes: "
      "4194304}\n" +
      "realtime: {policy: " + (fifo ? "fatal" : "off") +
      ", slow_result_ms: 5, trigger_cpu: 1, readout_cpu: 1, worker_cpu: " +
      std::to_string(g_vision_cpu) + ", lock_memory: " + (lock ? "true" : "false") + "}\n" +
      "camera:\n  backend: sim\n  roi: {x: 0, y: 112, width: 512, height: 32}\n  exposure_us: 100\n"
      "  sim: {pace: real, start_latency_us: 20, start_jitter_us: 5, zero_readout: " +
      (zero_readout ? "true" : "false") + ", " + scene + "}\n";
  return st::firmware::parse_daemon_config(st::ConfigNode::parse(yaml, "bench"),
                                           SEAMTRACK_SOURCE_DIR);
}

// stress-ng as a child process; killed (its process group) at the end.
pid_t start_load(int cpus, const std::string& extra) {
  const pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    const std::string cmd =
        "exec stress-ng --cpu " + std::to_string(cpus) + " --quiet " + extra + " >/dev/null";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

void stop_load(pid_t pid) {
  if (pid <= 0) return;
  kill(-pid, SIGTERM);
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
}

// A flood beside the triggers: `rate` datagrams a second, half of
// them random bytes from the robot's own address (dropped as bad magic,
// truncated, ...), half valid TRIGGERs from a foreign address (dropped as
// not allowed), sent in bursts every millisecond at normal priority.
class Flood {
 public:
  Flood(const st::net::SocketAddress& target, double rate) {
    if (rate <= 0.0) return;
    thread_ = std::thread([this, target, rate] { run(target, rate); });
  }
  ~Flood() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  std::uint64_t sent() const { return sent_; }

 private:
  static int socket_on(const char* ip) {
    const int fd = socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    inet_pton(AF_INET, ip, &a.sin_addr);
    bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    return fd;
  }
  void run(const st::net::SocketAddress& target, double rate) {
    const int own = socket_on("127.0.0.1");
    const int foreign = socket_on("127.0.0.2");
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(target.port);
    to.sin_addr.s_addr = htonl(target.ip);
    std::mt19937_64 rng(21);
    std::array<std::uint8_t, st::net::kHeaderSize + st::net::Trigger::kWireSize> trig{};
    st::net::encode(7u, st::net::Trigger{}, trig);
    std::array<std::uint8_t, 200> junk{};
    const int per_ms = std::max(1, static_cast<int>(rate / 1000.0));
    timespec next{};
    clock_gettime(CLOCK_MONOTONIC, &next);
    while (!stop_) {
      for (int i = 0; i < per_ms; ++i) {
        if (i % 2 == 0) {
          const std::size_t n = 1 + rng() % junk.size();
          for (std::size_t k = 0; k < n; ++k) junk[k] = static_cast<std::uint8_t>(rng());
          sendto(own, junk.data(), n, 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
        } else {
          sendto(foreign, trig.data(), trig.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
        }
        ++sent_;
      }
      next.tv_nsec += 1'000'000;
      if (next.tv_nsec >= 1'000'000'000) {
        next.tv_nsec -= 1'000'000'000;
        ++next.tv_sec;
      }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
    }
    close(own);
    close(foreign);
  }
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> sent_{0};
};

// The machine's own bound: a SCHED_FIFO thread that only sleeps to the next
// period boundary (absolute, CLOCK_MONOTONIC) and records how late it woke.
// Its work per tick is a clock read and a store (a few us per ms beside the
// daemon on its CPU). The samples are preallocated and touched before the
// start.
class Ticker {
 public:
  Ticker(int priority, int cpu, std::int64_t period_ns, std::size_t max_ticks)
      : period_ns_(period_ns), late_ns_(max_ticks, 0) {
    thread_ = std::thread([this, priority, cpu] { run(priority, cpu); });
  }
  ~Ticker() { stop(); }
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  // After stop(): the lateness of every tick.
  std::vector<std::int64_t> lateness() const {
    return std::vector<std::int64_t>(late_ns_.begin(),
                                     late_ns_.begin() + static_cast<std::ptrdiff_t>(ticks_));
  }
  const std::string& error() const { return error_; }

 private:
  void run(int priority, int cpu) {
    sched_param sp{};
    sp.sched_priority = priority;
    if (int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); e != 0) {
      error_ = std::string("SCHED_FIFO ") + std::to_string(priority) + ": " + std::strerror(e);
    }
    if (cpu >= 0) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(cpu, &set);
      pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    }
    timespec next{};
    clock_gettime(CLOCK_MONOTONIC, &next);
    auto ns_of = [](const timespec& t) {
      return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
    };
    while (!stop_ && ticks_ < late_ns_.size()) {
      next.tv_nsec += period_ns_;
      while (next.tv_nsec >= 1'000'000'000) {
        next.tv_nsec -= 1'000'000'000;
        ++next.tv_sec;
      }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
      timespec now{};
      clock_gettime(CLOCK_MONOTONIC, &now);
      late_ns_[ticks_++] = ns_of(now) - ns_of(next);
    }
  }
  std::int64_t period_ns_;
  std::vector<std::int64_t> late_ns_;
  std::size_t ticks_ = 0;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::string error_;
};

std::uint64_t counter(const st::firmware::CounterArray& c, st::net::Counter which) {
  return c[static_cast<std::size_t>(which)];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("firmware_load: the result path under a competing load");
  std::uint64_t count = 10000;
  double rate = 250.0;
  int load_cpus = 2;
  std::string stress_extra;
  bool no_fifo = false, no_lock = false, still = false, live_view = false;
  // Below the vision thread's 60: the probe's sender shares CPU 1 with the
  // daemon (it stands in for the NIC interrupt there) and must not hold the
  // vision thread off at an equal SCHED_FIFO priority.
  int robot_priority = 50;
  double flood_rate = 0.0;
  std::uint64_t rx_count = 10000;
  int ticker_priority = 95;
  int ticker_cpu = 1;
  app.add_option("--count", count, "triggers (100000 at 250 Hz: 400 s)");
  app.add_option("--rate", rate, "trigger rate, Hz");
  app.add_option("--load-cpus", load_cpus, "stress-ng --cpu workers (0: no load)");
  app.add_option("--stress-args", stress_extra, "more stress-ng arguments, e.g. '--vm 1'");
  app.add_flag("--no-fifo", no_fifo, "daemon threads at normal priority (realtime.policy off)");
  app.add_flag("--no-lock", no_lock, "realtime.lock_memory false");
  app.add_flag("--still", still, "sim camera renders once (static_content) instead of every frame");
  app.add_flag("--live-view", live_view, "the live view on, headless Chromium viewing it");
  app.add_option("--robot-priority", robot_priority, "SCHED_FIFO priority of the probe (0: none)");
  app.add_option("--vision-cpu", g_vision_cpu,
                 "CPU of the vision thread (realtime.worker_cpu; the trigger and readout threads "
                 "run on CPU 1)");
  app.add_option("--flood", flood_rate,
                 "datagrams/s of garbage and foreign triggers beside the triggers (0: none)");
  app.add_option("--rx-count", rx_count,
                 "triggers of the second run (zero-readout camera: receive -> start alone; 0: "
                 "skip)");
  app.add_option("--ticker-priority", ticker_priority,
                 "SCHED_FIFO priority of the bare 1 ms ticker beside the main run (0: no ticker)");
  app.add_option("--ticker-cpu", ticker_cpu, "CPU of the ticker (the daemon's: 1)");
  CLI11_PARSE(app, argc, argv);

  const pid_t load = load_cpus > 0 ? start_load(load_cpus, stress_extra) : 0;
  std::printf(
      "load: %s%s\n",
      load_cpus > 0 ? ("stress-ng --cpu " + std::to_string(load_cpus) + " " + stress_extra).c_str()
                    : "none",
      flood_rate > 0.0
          ? (", flood " + std::to_string(static_cast<int>(flood_rate)) + " datagrams/s").c_str()
          : "");
  std::fflush(stdout);
  sleep(1);  // the load is running before the first trigger

  // One daemon, `n` triggers; the report, its counters and its stage summary.
  struct Run {
    st::net::ProbeReport r;
    std::vector<std::int64_t> ticker_late_ns;  // the bare ticker's, over the same probe run
    std::string ticker_error;
    st::firmware::CounterArray c{};
    std::string stages, memory;
    std::uint64_t flooded = 0;
    std::uint64_t snapshots = 0;  // frames published to the live view
  };
  const auto run = [&](bool zero, std::uint64_t n, Run* out) {
    st::firmware::DaemonConfig cfg = make_config(!no_fifo, !no_lock, still, zero);
    const bool view_on = live_view && !zero;
    if (view_on) st::firmware::parse_http_address("127.0.0.1:0", &cfg.http);
    st::firmware::Daemon d(cfg);
    d.start();
    std::unique_ptr<st::firmware::LiveView> view;
    pid_t browser = 0;
    if (view_on) {
      view = std::make_unique<st::firmware::LiveView>(d, cfg.http);
      view->start();
      const auto run_ms = static_cast<long long>(1000.0 * static_cast<double>(n) / rate) + 5000;
      browser = fork();
      if (browser == 0) {
        setpgid(0, 0);
        const std::string cmd =
            "exec chromium --headless --no-sandbox --disable-gpu --disable-background-networking "
            "--disable-component-update --disable-sync --no-first-run "
            "--user-data-dir=/tmp/firmware_load_chromium --timeout=" +
            std::to_string(run_ms) +
            " --dump-dom http://127.0.0.1:" + std::to_string(view->port()) + "/ >/dev/null 2>&1";
        execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
        _exit(127);
      }
      std::printf("live view: http://127.0.0.1:%d/, headless Chromium viewing it\n", view->port());
      sleep(4);  // the browser is up and polling before the first trigger
    }
    for (const std::string& w : d.warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());
    out->memory = d.memory_report();
    st::net::ProbeOptions o;
    o.target = d.local_address();
    o.bind_address = "127.0.0.1";
    o.rate_hz = rate;
    o.count = n;
    o.realtime_priority = robot_priority;
    o.sender_cpu = 1;  // the trigger CPU (the NIC interrupt's, firmware/README.md)
    std::string err;
    bool ok = false;
    {
      constexpr std::int64_t kTickNs = 1'000'000;
      // Room for the run's ticks at its rate, with 10 % and 10 s to spare.
      const auto max_ticks =
          static_cast<std::size_t>(1.1 * static_cast<double>(n) / rate * 1000.0 + 10000.0);
      std::unique_ptr<Ticker> ticker;
      if (!zero && ticker_priority > 0) {
        ticker = std::make_unique<Ticker>(ticker_priority, ticker_cpu, kTickNs, max_ticks);
      }
      Flood flood(d.local_address(), flood_rate);
      ok = st::net::run_probe(o, &out->r, &err);
      out->flooded = flood.sent();
      if (ticker) {
        ticker->stop();
        out->ticker_late_ns = ticker->lateness();
        out->ticker_error = ticker->error();
      }
    }
    if (view) {
      out->snapshots = d.live_snapshots()->published();
      stop_load(browser);
      view->stop();
    }
    out->stages = d.stage_report();
    d.stop();
    out->c = d.counters();
    if (!ok) std::fprintf(stderr, "probe: %s\n", err.c_str());
    return ok;
  };
  Run main_run, rx_run;
  const bool ok = run(false, count, &main_run) && (rx_count == 0 || run(true, rx_count, &rx_run));
  stop_load(load);
  if (!ok) return 2;
  const st::net::ProbeReport& r = main_run.r;
  const st::firmware::CounterArray& c = main_run.c;
  std::printf("%s\n", main_run.memory.c_str());

  // acquisition start -> RESULT sent: t_tx - t_start of every frame-bearing
  // RESULT (statuses below busy: the camera delivered a frame).
  std::vector<std::int64_t> acq;
  for (const auto& s : r.samples) {
    if (!s.answered || s.status >= static_cast<std::uint8_t>(st::net::ResultStatus::kBusy))
      continue;
    acq.push_back(s.rx_to_tx_ns - s.start_offset_ns);
  }
  const st::net::Percentiles a = st::net::percentiles(acq);
  const auto busy = r.by_status[static_cast<int>(st::net::ResultStatus::kBusy)];
  std::printf("\n%llu triggers at %.0f Hz, threads %s, memory %s, scene %s, %llu flood datagrams\n",
              static_cast<unsigned long long>(r.sent), rate, no_fifo ? "SCHED_OTHER" : "SCHED_FIFO",
              no_lock ? "unlocked" : "locked", still ? "still" : "rendered per frame",
              static_cast<unsigned long long>(main_run.flooded));
  std::printf("acquisition -> RESULT: p50 %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us (%zu)\n",
              st::ns_to_us(a.p50), st::ns_to_us(a.p99), st::ns_to_us(a.p999), st::ns_to_us(a.max),
              a.n);
  std::printf("lost %llu, busy %llu, queue_overflow %llu, slow_results %llu, duplicates %llu\n",
              static_cast<unsigned long long>(r.lost), static_cast<unsigned long long>(busy),
              static_cast<unsigned long long>(counter(c, st::net::Counter::kQueueOverflow)),
              static_cast<unsigned long long>(counter(c, st::net::Counter::kSlowResults)),
              static_cast<unsigned long long>(r.duplicates));
  if (!main_run.ticker_late_ns.empty()) {
    const st::net::Percentiles t = st::net::percentiles(main_run.ticker_late_ns);
    const auto over = std::count_if(main_run.ticker_late_ns.begin(), main_run.ticker_late_ns.end(),
                                    [](std::int64_t v) { return v > 5'000'000; });
    std::printf(
        "machine bound: bare SCHED_FIFO %d ticker on CPU %d, 1 ms period, same run: wake-up "
        "lateness p50 %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us (%zu ticks, %lld later "
        "than 5 ms)%s%s\n",
        ticker_priority, ticker_cpu, st::ns_to_us(t.p50), st::ns_to_us(t.p99), st::ns_to_us(t.p999),
        st::ns_to_us(t.max), t.n, static_cast<long long>(over),
        main_run.ticker_error.empty() ? "" : "; WARNING: ", main_run.ticker_error.c_str());
    const auto ratio = [](std::int64_t x, std::int64_t y) {
      return y > 0 ? static_cast<double>(x) / static_cast<double>(y) : 0.0;
    };
    std::printf(
        "daemon / machine: acquisition -> RESULT max %.2f ms against the ticker's max lateness "
        "%.2f ms (ratio %.2f); p99.9 %.2f ms against %.3f ms (ratio %.1f)\n",
        st::ns_to_us(a.max) / 1e3, st::ns_to_us(t.max) / 1e3, ratio(a.max, t.max),
        st::ns_to_us(a.p999) / 1e3, st::ns_to_us(t.p999) / 1e3, ratio(a.p999, t.p999));
  }
  if (live_view)
    std::printf("live view: %llu snapshots published\n",
                static_cast<unsigned long long>(main_run.snapshots));
  std::printf("\nper stage, last 1024 frames:\n%s", main_run.stages.c_str());
  if (rx_count > 0) {
    const st::net::Percentiles b = rx_run.r.start_offset();
    std::printf(
        "\nreceive -> start, zero-readout camera (t_start = the instant the trigger thread starts "
        "it), %llu triggers, same load: p50 %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us; lost "
        "%llu, busy %llu\n",
        static_cast<unsigned long long>(rx_run.r.sent), st::ns_to_us(b.p50), st::ns_to_us(b.p99),
        st::ns_to_us(b.p999), st::ns_to_us(b.max), static_cast<unsigned long long>(rx_run.r.lost),
        static_cast<unsigned long long>(
            rx_run.r.by_status[static_cast<int>(st::net::ResultStatus::kBusy)]));
  }
  return r.lost > 0 || (rx_count > 0 && rx_run.r.lost > 0) ? 1 : 0;
}
