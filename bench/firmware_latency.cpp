// firmware_latency: the daemon's trigger-path latency and its highest
// BUSY-free rate, measured on the real daemon in-process over loopback with
// the robot-side probe client.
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

struct Cpus {
  int trigger = 1, readout = 1, worker = 0, probe = 1;
};

st::firmware::DaemonConfig make_config(bool fifo, bool zero_readout, const Cpus& cpus) {
  const std::string yaml =
      std::string("sensor_model: ") + SEAMTRACK_SOURCE_DIR + "/testdata/sensor.yaml\n" +
      "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1], receive_buffer_bytes: "
      "4194304}\n" +
      "realtime: {policy: " + (fifo ? "fatal" : "off") +
      ", trigger_cpu: " + std::to_string(cpus.trigger) +
      ", readout_cpu: " + std::to_string(cpus.readout) +
      ", worker_cpu: " + std::to_string(cpus.worker) + "}\n" +
      "camera:\n  backend: sim\n  roi: {x: 0, y: 112, width: 512, height: 32}\n  exposure_us: 100\n"
      "  sim: {pace: real, static_content: true, start_latency_us: 20, start_jitter_us: 5, "
      "zero_readout: " +
      (zero_readout ? "true" : "false") + "}\n";
  return st::firmware::parse_daemon_config(st::ConfigNode::parse(yaml, "bench"),
                                           SEAMTRACK_SOURCE_DIR);
}

int g_robot_priority = 60;
int g_probe_cpu = -1;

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
  o.sender_cpu = g_probe_cpu;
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

// The camera's busy time per frame in the sweep's configuration: start
// latency (20 us) + its jitter (at most 5 us) + exposure (100 us) + readout of
// 32 rows (437.5 us).
constexpr double kFrameTimeUs = 20.0 + 5.0 + 100.0 + 437.5;

// BUSY answers split by the interval since the last trigger that started a
// frame (sensor receive stamps): after less than a frame time the camera was
// rightly busy (the sender was late and caught up: a burst); after a frame
// time or more the daemon refused a trigger it could have served.
struct BusySplit {
  std::uint64_t after_burst = 0, unjustified = 0;
  double min_gap_us = -1.0;
};
BusySplit split_busy(const st::net::ProbeReport& r) {
  const auto busy = static_cast<std::uint8_t>(st::net::ResultStatus::kBusy);
  BusySplit b;
  bool have_start = false;
  st::Nanos last_start_rx = 0;
  for (const auto& cur : r.samples) {
    if (!cur.answered) continue;
    if (cur.status != busy) {
      have_start = true;
      last_start_rx = cur.t_rx_ns;
      continue;
    }
    if (!have_start) {
      ++b.unjustified;
      continue;
    }
    const double gap = st::ns_to_us(cur.t_rx_ns - last_start_rx);
    if (b.min_gap_us < 0.0 || gap < b.min_gap_us) b.min_gap_us = gap;
    if (gap < kFrameTimeUs) {
      ++b.after_burst;
    } else {
      ++b.unjustified;
    }
  }
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("firmware_latency: trigger-path latency and the highest rate without BUSY");
  std::uint64_t count = 30000;
  double rate = 1000.0;
  std::uint64_t sweep_count = 2000;
  // CPUs: the trigger and readout threads on CPU 1, vision on CPU 0, and the
  // probe's sender on the trigger CPU. On loopback the sender's CPU runs the
  // kernel's receive path (timestamp, wake-up of the trigger thread): the
  // NIC interrupt's part on a sensor computer, where it is steered to the
  // trigger CPU (firmware/README.md). Waking a thread on the other vCPU of
  // this VM costs an inter-processor interrupt into a halted vCPU: measured
  // p50 62 us vs 7 us on the same CPU.
  Cpus cpus;
  int readout_cpu = -2, probe_cpu = -2;  // -2: as the trigger thread
  std::vector<double> sweep = {250, 500, 750, 1000, 1250, 1500, 1750, 2000};
  app.add_option("--count", count, "triggers per latency run");
  app.add_option("--rate", rate, "trigger rate of the latency runs (Hz)");
  app.add_option("--sweep-count", sweep_count, "triggers per rate in the no-BUSY sweep");
  app.add_option("--sweep", sweep, "rates (Hz) tried in the no-BUSY sweep");
  app.add_option("--robot-priority", g_robot_priority,
                 "SCHED_FIFO priority of the robot-side probe (0: none)");
  app.add_option("--trigger-cpu", cpus.trigger, "CPU of the trigger thread (-1: not pinned)");
  app.add_option("--readout-cpu", readout_cpu,
                 "CPU of the readout thread (-1: not pinned; default: the trigger CPU)");
  app.add_option("--worker-cpu", cpus.worker, "CPU of the vision thread (-1: not pinned)");
  app.add_option("--probe-cpu", probe_cpu,
                 "CPU of the probe's sender (-1: not pinned; default: the trigger CPU)");
  CLI11_PARSE(app, argc, argv);
  cpus.readout = readout_cpu == -2 ? cpus.trigger : readout_cpu;
  cpus.probe = probe_cpu == -2 ? cpus.trigger : probe_cpu;
  g_probe_cpu = cpus.probe;
  std::printf("CPUs: trigger %d, readout %d, vision %d, probe sender %d (-1: not pinned)\n\n",
              cpus.trigger, cpus.readout, cpus.worker, cpus.probe);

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
    if (!run(make_config(fifo, true, cpus), rate, count, &r)) return 2;
    latency_row(fifo ? "SCHED_FIFO" : "SCHED_OTHER", r);
    if (r.lost > 0) rc = 1;
  }
  std::printf(
      "\n(rx -> start from each RESULT's t_start - t_rx; rt = robot send -> RESULT received.)\n\n");

  std::printf(
      "## highest rate with no BUSY, ROI 512 x 32, readout 0.4375 ms, real time, SCHED_FIFO, %llu "
      "triggers each\n\n",
      static_cast<unsigned long long>(sweep_count));
  std::printf(
      "| rate Hz | sent | lost | busy | ok | busy < frame time after the last start | other busy | "
      "shortest gap before a BUSY, us |\n"
      "|---------|------|------|------|----|------|------|------|\n");
  double best = 0.0, best_daemon = 0.0;
  for (double hz : sweep) {
    st::net::ProbeReport r;
    if (!run(make_config(true, false, cpus), hz, sweep_count, &r)) return 2;
    const auto busy = r.by_status[static_cast<int>(st::net::ResultStatus::kBusy)];
    const BusySplit b = split_busy(r);
    std::printf("| %7.0f | %4llu | %4llu | %4llu | %4llu | %4llu | %4llu | %s |\n", hz,
                static_cast<unsigned long long>(r.sent), static_cast<unsigned long long>(r.lost),
                static_cast<unsigned long long>(busy),
                static_cast<unsigned long long>(r.by_status[0]),
                static_cast<unsigned long long>(b.after_burst),
                static_cast<unsigned long long>(b.unjustified),
                b.min_gap_us < 0.0 ? "-" : std::to_string(static_cast<int>(b.min_gap_us)).c_str());
    // Above the camera's own limit every trigger meets a busy camera.
    if (b.unjustified == 0 && r.lost == 0 && 1e6 / hz >= kFrameTimeUs)
      best_daemon = std::max(best_daemon, hz);
    if (busy == 0 && r.lost == 0) best = std::max(best, hz);
  }
  std::printf("\nhighest rate with no BUSY: %.0f Hz\n", best);
  std::printf(
      "highest rate (at most the camera's limit, %.0f Hz) with no BUSY but after a trigger less "
      "than a frame time (%.1f us) after the last frame start: %.0f Hz\n",
      1e6 / kFrameTimeUs, kFrameTimeUs, best_daemon);
  return rc;
}
