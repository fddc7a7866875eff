// seamtrack probe HOST:PORT --rate HZ --count N: trigger a sensor as a robot
// would and print loss, the answers by status and latency from the results'
// own timestamps. Exits 1 when any trigger went unanswered or any answer was
// an error RESULT (net::is_error_status), 2 on bad usage.
#include <arpa/inet.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "command.hpp"
#include "seamtrack/net/probe.hpp"

namespace seamtrack::cli {
namespace {

void print_row(const char* name, const net::Percentiles& p) {
  if (p.n == 0) {
    std::printf("  %-28s %8s\n", name, "-");
    return;
  }
  std::printf("  %-28s %9.1f %9.1f %9.1f %9.1f %8zu\n", name, ns_to_us(p.p50), ns_to_us(p.p99),
              ns_to_us(p.p999), ns_to_us(p.max), p.n);
}

nlohmann::json pct_json(const net::Percentiles& p) {
  return {{"n", p.n}, {"p50_ns", p.p50}, {"p99_ns", p.p99}, {"p999_ns", p.p999}, {"max_ns", p.max}};
}

void setup_probe(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("probe", "Trigger a sensor as a robot would; print loss and latency");
  static std::string target;
  static double rate_hz = 250.0;
  static std::uint64_t count = 1000;
  static std::string bind = "0.0.0.0";
  static double drain_s = 1.0;
  static std::uint16_t preset = 0;
  static bool as_json = false;
  cmd->add_option("HOST:PORT", target, "the sensor's trigger address, e.g. 192.168.50.2:50200")
      ->required();
  cmd->add_option("--rate", rate_hz, "triggers per second")->check(CLI::Range(0.1, 100000.0));
  cmd->add_option("--count", count, "number of triggers")->check(CLI::Range(1, 100000000));
  cmd->add_option("--bind", bind, "local IPv4 address to send from");
  cmd->add_option("--drain", drain_s, "seconds to wait for the last results")
      ->check(CLI::Range(0.0, 60.0));
  cmd->add_option("--preset", preset, "preset id carried by every trigger (0: none)");
  cmd->add_flag("--json", as_json, "print one JSON object");
  cmd->callback([] {
    net::ProbeOptions o;
    const auto addr = net::parse_socket_address(target);
    if (!addr) {
      std::fprintf(stderr, "seamtrack probe: '%s' is not HOST:PORT (IPv4 address or localhost)\n",
                   target.c_str());
      set_exit_code(2);
      return;
    }
    if (addr->port == 0) {
      std::fprintf(stderr,
                   "seamtrack probe: HOST:PORT: port 0 is no sensor's trigger port (give the "
                   "sensor's network.port, 1..65535)\n");
      set_exit_code(2);
      return;
    }
    if (!std::isfinite(drain_s)) {
      std::fprintf(stderr, "seamtrack probe: --drain: must be a number of seconds in [0, 60]\n");
      set_exit_code(2);
      return;
    }
    if (!std::isfinite(rate_hz)) {
      std::fprintf(stderr, "seamtrack probe: --rate: must be a number of Hz in [0.1, 100000]\n");
      set_exit_code(2);
      return;
    }
    in_addr bind_ip{};
    if (::inet_pton(AF_INET, bind.c_str(), &bind_ip) != 1) {
      std::fprintf(stderr, "seamtrack probe: --bind: '%s' is not an IPv4 address\n", bind.c_str());
      set_exit_code(2);
      return;
    }
    o.target = *addr;
    o.rate_hz = rate_hz;
    o.count = count;
    o.bind_address = bind;
    o.drain_timeout_ns = static_cast<Nanos>(drain_s * 1e9);
    o.preset_id = preset;
    net::ProbeReport r;
    std::string err;
    if (!net::run_probe(o, &r, &err)) {
      std::fprintf(stderr, "seamtrack probe: %s\n", err.c_str());
      set_exit_code(2);
      return;
    }
    if (r.version_refused > 0) {
      std::fprintf(stderr,
                   "seamtrack probe: the sensor at %s refused protocol %u.%u: it speaks %u.%u "
                   "(%llu VERSION_REFUSED answers); use a seamtrack of major version %u\n",
                   o.target.to_string().c_str(), unsigned{net::kVersionMajor},
                   unsigned{net::kVersionMinor}, unsigned{r.sensor_major}, unsigned{r.sensor_minor},
                   static_cast<unsigned long long>(r.version_refused), unsigned{r.sensor_major});
      set_exit_code(2);
      return;
    }
    const auto busy = r.by_status[static_cast<int>(net::ResultStatus::kBusy)];
    const auto ok = r.by_status[static_cast<int>(net::ResultStatus::kOk)];
    const std::uint64_t errors = r.errors();
    // Every status that was answered, by name (an unknown code as "status_N").
    nlohmann::json by_status = nlohmann::json::object();
    std::string by_status_text;
    for (int st = 0; st < 256; ++st) {
      if (r.by_status[st] == 0) continue;
      const auto code = static_cast<std::uint8_t>(st);
      const std::string name =
          net::is_known_result_status(code)
              ? std::string(net::to_string(static_cast<net::ResultStatus>(code)))
              : "status_" + std::to_string(st);
      by_status[name] = r.by_status[st];
      by_status_text += (by_status_text.empty() ? "" : ", ") + name + " " +
                        std::to_string(r.by_status[st]) +
                        (net::is_error_status(code) ? " (error)" : "");
    }
    if (as_json) {
      nlohmann::json j = {{"target", o.target.to_string()},
                          {"rate_hz", rate_hz},
                          {"sent", r.sent},
                          {"answered", r.answered},
                          {"lost", r.lost},
                          {"duplicates", r.duplicates},
                          {"ok", ok},
                          {"busy", busy},
                          {"errors", errors},
                          {"by_status", by_status},
                          {"start_offset", pct_json(r.start_offset())},
                          {"seam_offset", pct_json(r.seam_offset())},
                          {"rx_to_tx", pct_json(r.rx_to_tx())},
                          {"round_trip", pct_json(r.round_trip())}};
      std::printf("%s\n", j.dump().c_str());
    } else {
      std::printf(
          "probe %s: %llu sent at %.1f Hz, %llu answered, %llu lost (%.3f %%), %llu ok, %llu busy, "
          "%llu duplicate\n",
          o.target.to_string().c_str(), static_cast<unsigned long long>(r.sent), rate_hz,
          static_cast<unsigned long long>(r.answered), static_cast<unsigned long long>(r.lost),
          r.sent ? 100.0 * static_cast<double>(r.lost) / static_cast<double>(r.sent) : 0.0,
          static_cast<unsigned long long>(ok), static_cast<unsigned long long>(busy),
          static_cast<unsigned long long>(r.duplicates));
      std::printf("  answers by status: %s\n",
                  by_status_text.empty() ? "none" : by_status_text.c_str());
      if (errors > 0) {
        std::printf("  FAILED: %llu error RESULT%s of %llu answered\n",
                    static_cast<unsigned long long>(errors), errors == 1 ? "" : "s",
                    static_cast<unsigned long long>(r.answered));
      }
      std::printf("  %-28s %9s %9s %9s %9s %8s\n", "latency (us)", "p50", "p99", "p99.9", "max",
                  "n");
      print_row("receive -> start (sensor)", r.start_offset());
      print_row("receive -> seam (sensor)", r.seam_offset());
      print_row("receive -> send (sensor)", r.rx_to_tx());
      print_row("send -> result (round trip)", r.round_trip());
    }
    set_exit_code(r.lost > 0 || r.sent < count || errors > 0 ? 1 : 0);
  });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_probe)
