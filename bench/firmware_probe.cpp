// firmware_probe HOST:PORT: the robot-side probe (net/probe.hpp) against a
// running seamtrackd, for the soak (bench/firmware-soak.sh): N triggers at
// R Hz; prints sent, lost, BUSY and the other statuses, and the latency
// distributions (p50 / p99 / p99.9 / max): acquisition start -> RESULT sent,
// receive -> start, receive -> RESULT sent, round trip. Exit 1 on loss.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "seamtrack/net/probe.hpp"

namespace st = seamtrack;

namespace {

void row(const char* name, const st::net::Percentiles& p) {
  std::printf("  %-26s p50 %9.1f  p99 %9.1f  p99.9 %9.1f  max %9.1f us  (%zu)\n", name,
              st::ns_to_us(p.p50), st::ns_to_us(p.p99), st::ns_to_us(p.p999), st::ns_to_us(p.max),
              p.n);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("firmware_probe: triggers against a running seamtrackd, with percentiles");
  std::string target;
  double rate = 1000.0;
  std::uint64_t count = 10000;
  int priority = 0;
  int cpu = -1;
  st::net::ProbeOptions o;
  app.add_option("HOST:PORT", target, "the daemon's address")->required();
  app.add_option("--rate", rate, "triggers per second");
  app.add_option("--count", count, "triggers");
  app.add_option("--priority", priority, "SCHED_FIFO priority of the probe's threads (0: none)");
  app.add_option("--cpu", cpu, "CPU of the probe's sender (-1: not pinned)");
  app.add_option("--first-seq", o.first_seq,
                 "seq of the first trigger (a second run continues where the first ended, so "
                 "that the daemon counts none stale)");
  CLI11_PARSE(app, argc, argv);
  const auto addr = st::net::parse_socket_address(target);
  if (!addr) {
    std::fprintf(stderr, "firmware_probe: '%s' is not HOST:PORT\n", target.c_str());
    return 2;
  }
  o.target = *addr;
  o.bind_address = "127.0.0.1";
  o.rate_hz = rate;
  o.count = count;
  o.realtime_priority = priority;
  o.sender_cpu = cpu;
  st::net::ProbeReport r;
  std::string err;
  if (!st::net::run_probe(o, &r, &err)) {
    std::fprintf(stderr, "firmware_probe: %s\n", err.c_str());
    return 2;
  }
  std::vector<std::int64_t> acq;
  for (const auto& s : r.samples) {
    if (s.answered && s.status < static_cast<std::uint8_t>(st::net::ResultStatus::kBusy))
      acq.push_back(s.rx_to_tx_ns - s.start_offset_ns);
  }
  const auto busy = r.by_status[static_cast<int>(st::net::ResultStatus::kBusy)];
  std::printf(
      "probe: %llu sent at %.0f Hz, %llu answered, %llu lost, %llu busy, %llu ok, %llu "
      "duplicates\n",
      static_cast<unsigned long long>(r.sent), rate, static_cast<unsigned long long>(r.answered),
      static_cast<unsigned long long>(r.lost), static_cast<unsigned long long>(busy),
      static_cast<unsigned long long>(r.by_status[0]),
      static_cast<unsigned long long>(r.duplicates));
  row("acquisition -> RESULT", st::net::percentiles(acq));
  row("receive -> start", r.start_offset());
  row("receive -> RESULT", r.rx_to_tx());
  row("round trip", r.round_trip());
  return r.lost > 0 ? 1 : 0;
}
