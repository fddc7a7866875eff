// firmware_load: the daemon's result path under a competing load (issue 21).
// The real daemon in-process on loopback, configured as the example config
// runs it (sim camera in real time, every frame rendered with the sensor
// weaving, ROI 512 x 32, SCHED_FIFO threads, trigger and readout on CPU 1,
// vision on CPU 0, memory locked), the robot-side probe at 250 Hz, and
// `stress-ng --cpu N` (Debian's, normal priority) loading every CPU for the
// whole run. Prints the acquisition start -> RESULT sent distribution
// (p50 / p99 / p99.9 / max), receive -> start p99, BUSY, queue_overflow,
// lost and slow_results, and the daemon's per-stage summary of the last
// 1024 frames. Speed is measured here, never asserted.
// --live-view: the live view on 127.0.0.1 (any port) with headless Chromium
// showing its page (10 frames/s) for the whole run (issue 22's target:
// the same figures within 10 % of a run without it, no BUSY added).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/firmware/live_view.hpp"
#include "seamtrack/net/probe.hpp"

namespace st = seamtrack;

namespace {

st::firmware::DaemonConfig make_config(bool fifo, bool lock, bool still) {
  const std::string scene =
      still ? std::string("static_content: true")
            : std::string("motion: {speed_mm_s: 20, weave_amplitude_mm: 0.5, weave_period_s: 1.0}");
  const std::string yaml =
      std::string("sensor_model: ") + SEAMTRACK_SOURCE_DIR + "/testdata/sensor.yaml\n" +
      "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1], receive_buffer_bytes: "
      "4194304}\n" +
      "realtime: {policy: " + (fifo ? "fatal" : "off") +
      ", slow_result_ms: 5, trigger_cpu: 1, readout_cpu: 1, worker_cpu: 0, lock_memory: " +
      (lock ? "true" : "false") + "}\n" +
      "camera:\n  backend: sim\n  roi: {x: 0, y: 112, width: 512, height: 32}\n  exposure_us: 100\n"
      "  sim: {pace: real, start_latency_us: 20, start_jitter_us: 5, " +
      scene + "}\n";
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
  int robot_priority = 60;
  app.add_option("--count", count, "triggers (100000 at 250 Hz: 400 s)");
  app.add_option("--rate", rate, "trigger rate, Hz");
  app.add_option("--load-cpus", load_cpus, "stress-ng --cpu workers (0: no load)");
  app.add_option("--stress-args", stress_extra, "more stress-ng arguments, e.g. '--vm 1'");
  app.add_flag("--no-fifo", no_fifo, "daemon threads at normal priority (realtime.policy off)");
  app.add_flag("--no-lock", no_lock, "realtime.lock_memory false");
  app.add_flag("--still", still, "sim camera renders once (static_content) instead of every frame");
  app.add_flag("--live-view", live_view, "the live view on, headless Chromium viewing it");
  app.add_option("--robot-priority", robot_priority, "SCHED_FIFO priority of the probe (0: none)");
  CLI11_PARSE(app, argc, argv);

  st::firmware::DaemonConfig cfg = make_config(!no_fifo, !no_lock, still);
  if (live_view) st::firmware::parse_http_address("127.0.0.1:0", &cfg.http);
  st::firmware::Daemon d(cfg);
  d.start();
  std::unique_ptr<st::firmware::LiveView> view;
  pid_t browser = 0;
  if (live_view) {
    view = std::make_unique<st::firmware::LiveView>(d, cfg.http);
    view->start();
    const auto run_ms = static_cast<long long>(1000.0 * static_cast<double>(count) / rate) + 5000;
    browser = fork();
    if (browser == 0) {
      setpgid(0, 0);
      const std::string cmd =
          "exec chromium --headless --no-sandbox --disable-gpu --disable-background-networking "
          "--disable-component-update --disable-sync --no-first-run "
          "--user-data-dir=/tmp/firmware_load_chromium --timeout=" +
          std::to_string(run_ms) + " --dump-dom http://127.0.0.1:" + std::to_string(view->port()) +
          "/ >/dev/null 2>&1";
      execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    std::printf("live view: http://127.0.0.1:%d/, headless Chromium viewing it\n", view->port());
    sleep(4);  // the browser is up and polling before the first trigger
  }
  for (const std::string& w : d.warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  std::printf("%s\n", d.memory_report().c_str());
  const pid_t load = load_cpus > 0 ? start_load(load_cpus, stress_extra) : 0;
  std::printf("load: %s\n",
              load_cpus > 0
                  ? ("stress-ng --cpu " + std::to_string(load_cpus) + " " + stress_extra).c_str()
                  : "none");
  std::fflush(stdout);
  sleep(1);  // the load is running before the first trigger

  st::net::ProbeOptions o;
  o.target = d.local_address();
  o.bind_address = "127.0.0.1";
  o.rate_hz = rate;
  o.count = count;
  o.realtime_priority = robot_priority;
  o.sender_cpu = 1;  // the trigger CPU (the NIC interrupt's, firmware/README.md)
  st::net::ProbeReport r;
  std::string err;
  const bool ok = st::net::run_probe(o, &r, &err);
  stop_load(load);
  const std::uint64_t snapshots_published =
      view ? d.live_snapshots()->published() : 0;  // frames published to the view
  stop_load(browser);
  if (view) view->stop();
  const std::string stages = d.stage_report();
  d.stop();
  if (!ok) {
    std::fprintf(stderr, "probe: %s\n", err.c_str());
    return 2;
  }
  const st::firmware::CounterArray c = d.counters();

  // acquisition start -> RESULT sent: t_tx - t_start of every frame-bearing
  // RESULT (statuses below busy: the camera delivered a frame).
  std::vector<std::int64_t> acq;
  std::vector<std::int64_t> rx_start;
  for (const auto& s : r.samples) {
    if (!s.answered || s.status >= static_cast<std::uint8_t>(st::net::ResultStatus::kBusy))
      continue;
    acq.push_back(s.rx_to_tx_ns - s.start_offset_ns);
    rx_start.push_back(s.start_offset_ns);
  }
  const st::net::Percentiles a = st::net::percentiles(acq);
  const st::net::Percentiles b = st::net::percentiles(rx_start);
  const auto busy = r.by_status[static_cast<int>(st::net::ResultStatus::kBusy)];
  std::printf("\n%llu triggers at %.0f Hz, threads %s, memory %s, scene %s\n",
              static_cast<unsigned long long>(r.sent), rate, no_fifo ? "SCHED_OTHER" : "SCHED_FIFO",
              no_lock ? "unlocked" : "locked", still ? "still" : "rendered per frame");
  std::printf("acquisition -> RESULT: p50 %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us (%zu)\n",
              st::ns_to_us(a.p50), st::ns_to_us(a.p99), st::ns_to_us(a.p999), st::ns_to_us(a.max),
              a.n);
  std::printf("rx -> start: p50 %.1f us, p99 %.1f us, max %.1f us\n", st::ns_to_us(b.p50),
              st::ns_to_us(b.p99), st::ns_to_us(b.max));
  std::printf("lost %llu, busy %llu, queue_overflow %llu, slow_results %llu, duplicates %llu\n",
              static_cast<unsigned long long>(r.lost), static_cast<unsigned long long>(busy),
              static_cast<unsigned long long>(counter(c, st::net::Counter::kQueueOverflow)),
              static_cast<unsigned long long>(counter(c, st::net::Counter::kSlowResults)),
              static_cast<unsigned long long>(r.duplicates));
  if (live_view)
    std::printf("live view: %llu snapshots published\n",
                static_cast<unsigned long long>(snapshots_published));
  std::printf("\nper stage, last 1024 frames:\n%s", stages.c_str());
  return r.lost > 0 ? 1 : 0;
}
