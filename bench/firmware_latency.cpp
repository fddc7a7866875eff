// firmware_latency: the latency figures of issue 5, measured on the real
// daemon in-process over loopback with the robot-side probe client.
//  1. sim camera in zero-readout mode, N triggers at R Hz: kernel receive ->
//     acquisition start (from the results' own offsets) p50/p99/p99.9/max,
//     robot send -> result received p50/p99, with and without SCHED_FIFO.
//  2. the highest trigger rate with no BUSY at ROI 512 x 32 with the
//     realistic readout time (0.4375 ms) in real time.
// Speed is measured here, never asserted.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/net/probe.hpp"

namespace st = seamtrack;

namespace {

st::firmware::DaemonConfig make_config(bool fifo, bool zero_readout, int trigger_cpu,
                                       int worker_cpu) {
  const std::string yaml =
      std::string("sensor_model: ") + SEAMTRACK_SOURCE_DIR + "/testdata/sensor.yaml\n" +
      "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1], receive_buffer_bytes: "
      "4194304}\n" +
      "realtime: {policy: " + (fifo ? "fatal" : "off") +
      ", trigger_cpu: " + std::to_string(trigger_cpu) +
      ", worker_cpu: " + std::to_string(worker_cpu) + "}\n" +
      "camera:\n  backend: sim\n  roi: {x: 0, y: 112, width: 512, height: 32}\n  exposure_us: 100\n"
      "  sim: {pace: real, static_content: true, start_latency_us: 20, start_jitter_us: 5, "
      "zero_readout: " +
      (zero_readout ? "true" : "false") + "}\n";
  return st::firmware::parse_daemon_config(st::ConfigNode::parse(yaml, "bench"),
                                           SEAMTRACK_SOURCE_DIR);
}

int g_robot_priority = 60;

bool run(const st::firmware::DaemonConfig& cfg, double rate, std::uint64_t count,
         st::net::ProbeReport* r) {
  st::firmware::Daemon d(cfg);
  d.start();
  for (const std::string& w : d.warnings()) std::fprintf(stderr, "warning: %s\n", w.c_str());
  st::net::ProbeOptions o;
  o.target = d.local_address();
  o.bind_address = "127.0.0.1";
  o.rate_hz = rate;
  o.count = count;
  o.realtime_priority = g_robot_priority;
  std::string err;
  const bool ok = st::net::run_probe(o, r, &err);
  d.stop();
  if (std::getenv("FIRMWARE_BENCH_COUNTERS") != nullptr)
    std::fprintf(stderr, "%s", d.counters_report().c_str());
  if (!ok) std::fprintf(stderr, "probe: %s\n", err.c_str());
  return ok;
}

void latency_row(const char* name, const st::net::ProbeReport& r) {
  const auto s = r.start_offset();
  const auto rt = r.round_trip();
  std::printf(
      "| %-16s | %7llu | %5llu | %5llu | %7.1f | %7.1f | %7.1f | %8.1f | %8.1f | %8.1f |\n", name,
      static_cast<unsigned long long>(r.sent), static_cast<unsigned long long>(r.lost),
      static_cast<unsigned long long>(r.by_status[static_cast<int>(st::net::ResultStatus::kBusy)]),
      st::ns_to_us(s.p50), st::ns_to_us(s.p99), st::ns_to_us(s.p999), st::ns_to_us(s.max),
      st::ns_to_us(rt.p50), st::ns_to_us(rt.p99));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("firmware_latency: issue 5's latency figures");
  std::uint64_t count = 30000;
  double rate = 1000.0;
  std::uint64_t sweep_count = 2000;
  // Unpinned by default: on a small VM without isolated CPUs, pinning the
  // SCHED_FIFO trigger thread to a CPU the sender is not on costs an
  // inter-processor wake-up per trigger (measured: p50 41 us pinned vs 26 us
  // unpinned). On a sensor computer with isolcpus, pin it (--trigger-cpu).
  int trigger_cpu = -1, worker_cpu = -1;
  std::vector<double> sweep = {1000, 1250, 1500, 1750, 2000, 2100, 2200};
  app.add_option("--count", count, "triggers per latency run");
  app.add_option("--rate", rate, "trigger rate of the latency runs (Hz)");
  app.add_option("--sweep-count", sweep_count, "triggers per rate in the no-BUSY sweep");
  app.add_option("--sweep", sweep, "rates (Hz) tried in the no-BUSY sweep");
  app.add_option("--robot-priority", g_robot_priority,
                 "SCHED_FIFO priority of the robot-side probe (0: none)");
  app.add_option("--trigger-cpu", trigger_cpu, "CPU of the trigger thread (-1: not pinned)");
  app.add_option("--worker-cpu", worker_cpu, "CPU of the vision worker (-1: not pinned)");
  CLI11_PARSE(app, argc, argv);

  std::printf(
      "## receive -> start, zero-readout sim camera, loopback, %llu triggers at %.0f Hz\n\n",
      static_cast<unsigned long long>(count), rate);
  std::printf("| %-16s | %7s | %5s | %5s | %7s | %7s | %7s | %8s | %8s | %8s |\n", "threads",
              "sent", "lost", "busy", "p50 us", "p99 us", "p99.9 us", "max us", "rt p50", "rt p99");
  std::printf(
      "|------------------|---------|-------|-------|---------|---------|---------|----------|-----"
      "-----|----------|\n");
  int rc = 0;
  for (bool fifo : {true, false}) {
    st::net::ProbeReport r;
    if (!run(make_config(fifo, true, trigger_cpu, worker_cpu), rate, count, &r)) return 2;
    latency_row(fifo ? "SCHED_FIFO" : "SCHED_OTHER", r);
    if (r.lost > 0) rc = 1;
  }
  std::printf(
      "\n(rx -> start from each RESULT's t_start - t_rx; rt = robot send -> RESULT received.)\n\n");

  std::printf(
      "## highest rate with no BUSY, ROI 512 x 32, readout 0.4375 ms, real time, SCHED_FIFO, %llu "
      "triggers each\n\n",
      static_cast<unsigned long long>(sweep_count));
  std::printf("| rate Hz | sent | lost | busy | ok |\n|---------|------|------|------|----|\n");
  double best = 0.0;
  for (double hz : sweep) {
    st::net::ProbeReport r;
    if (!run(make_config(true, false, trigger_cpu, worker_cpu), hz, sweep_count, &r)) return 2;
    const auto busy = r.by_status[static_cast<int>(st::net::ResultStatus::kBusy)];
    std::printf("| %7.0f | %4llu | %4llu | %4llu | %4llu |\n", hz,
                static_cast<unsigned long long>(r.sent), static_cast<unsigned long long>(r.lost),
                static_cast<unsigned long long>(busy),
                static_cast<unsigned long long>(r.by_status[0]));
    if (busy == 0 && r.lost == 0) best = std::max(best, hz);
  }
  std::printf("\nhighest rate with no BUSY: %.0f Hz\n", best);
  return rc;
}
