// live_view_latency: how late the live view shows a RESULT (the page's
// targets, firmware/doc/live-view.md). The real daemon in-process on loopback (sim camera in real
// time, every frame rendered with the sensor moving, ROI 512 x 32, as the example config;
// realtime.policy off: no privileges needed), triggered at --rate Hz from a robot thread; a client
// on this machine does what the page does, one round every --poll-ms: GET /api/status, and when the
// frame changed GET /api/profile.json and /api/frame.png?overlay=1. Printed as percentiles:
//  - first image: from the first GET of / to the first frame.png received;
//  - status: the RESULT shown by /api/status, from its t_tx (the daemon's
//    sensor clock, CLOCK_MONOTONIC here: the same clock as the client's)
//    to the response received;
//  - update: the same RESULT to the end of the round (its profile and image
//    on the page), per round that fetched them.
// Speed is measured here, never asserted.
#include <time.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "seamtrack/core/config.hpp"
#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/firmware/live_view.hpp"
#include "seamtrack/net/udp.hpp"

// After Eigen (through the headers above): <resolv.h>, which httplib.h
// includes, defines _res, a name Eigen uses.
#include <httplib.h>

namespace st = seamtrack;

namespace {

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void print_percentiles(const char* what, std::vector<double> ms) {
  if (ms.empty()) {
    std::printf("%-12s no samples\n", what);
    return;
  }
  std::sort(ms.begin(), ms.end());
  const auto q = [&ms](double p) {  // nearest rank
    const auto rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(ms.size())));
    return ms[std::min(ms.size(), std::max<std::size_t>(rank, 1)) - 1];
  };
  std::printf("%-12s p50 %7.2f ms  p90 %7.2f ms  p99 %7.2f ms  max %7.2f ms  (%zu)\n", what, q(0.5),
              q(0.9), q(0.99), ms.back(), ms.size());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"live_view_latency: RESULT -> live view, as percentiles"};
  double seconds = 30.0, rate = 250.0;
  int poll_ms = 100;
  app.add_option("--seconds", seconds, "duration of the run");
  app.add_option("--rate", rate, "trigger rate, Hz");
  app.add_option("--poll-ms", poll_ms, "the client's period (the page's: 100 ms)");
  CLI11_PARSE(app, argc, argv);

  const std::string yaml =
      std::string("sensor_model: ") + SEAMTRACK_SOURCE_DIR + "/testdata/sensor.yaml\n" +
      "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
      "realtime: {policy: off}\n"
      "camera:\n  backend: sim\n  roi: {x: 0, y: 112, width: 512, height: 32}\n"
      "  exposure_us: 100\n"
      "  sim: {pace: real, start_latency_us: 20, start_jitter_us: 5, motion: {speed_mm_s: 20, "
      "weave_amplitude_mm: 0.5, weave_period_s: 1.0}}\n"
      "http: {address: \"127.0.0.1:0\"}\n";
  st::firmware::DaemonConfig cfg =
      st::firmware::parse_daemon_config(st::ConfigNode::parse(yaml, "bench"), SEAMTRACK_SOURCE_DIR);
  st::firmware::Daemon d(cfg);
  d.start();
  st::firmware::LiveView view(d, cfg.http);
  view.start();

  // The robot: triggers at `rate`; RESULTs drained.
  std::atomic<bool> stop{false};
  std::thread robot([&] {
    st::net::UdpOptions o;
    o.bind_address = "127.0.0.1";
    o.receive_buffer_bytes = 4 << 20;
    std::string err;
    auto ep = st::net::UdpEndpoint::open(o, &err);
    if (!ep) {
      std::fprintf(stderr, "robot: %s\n", err.c_str());
      return;
    }
    const st::net::SocketAddress target = d.local_address();
    std::vector<st::net::RxDatagram> batch(16);
    const auto period = static_cast<std::int64_t>(1e9 / rate);
    std::int64_t next = mono_ns();
    std::uint32_t seq = 0;
    while (!stop.load()) {
      st::net::Trigger t;
      t.t_send_ns = mono_ns();
      std::array<std::uint8_t, st::net::kHeaderSize + st::net::Trigger::kWireSize> buf;
      const std::size_t n = st::net::encode(++seq, t, buf);
      ep->send_to(target, std::span<const std::uint8_t>(buf.data(), n));
      next += period;
      for (;;) {
        const std::int64_t left = next - mono_ns();
        if (left <= 0) break;
        ep->receive_for(batch, left);
      }
    }
  });

  httplib::Client http("127.0.0.1", view.port());
  std::vector<double> status_ms, update_ms;
  double first_image_ms = -1.0;
  std::uint64_t last_frame = 0;
  const std::int64_t t_begin = mono_ns();
  const std::int64_t t_end = t_begin + static_cast<std::int64_t>(seconds * 1e9);
  bool page_loaded = false;
  while (mono_ns() < t_end) {
    const std::int64_t t0 = mono_ns();
    if (!page_loaded) {
      const auto page = http.Get("/");
      page_loaded = page && page->status == 200;
    }
    const auto s = http.Get("/api/status");
    const std::int64_t t_status = mono_ns();
    if (s && s->status == 200) {
      const nlohmann::json j = nlohmann::json::parse(s->body);
      if (!j["result"].is_null()) {
        const auto frame = j["result"]["frame"].get<std::uint64_t>();
        const auto t_tx = j["result"]["t_tx_ns"].get<std::int64_t>();
        status_ms.push_back(static_cast<double>(t_status - t_tx) * 1e-6);
        if (frame != last_frame) {
          const auto p = http.Get("/api/profile.json");
          const auto png = http.Get("/api/frame.png?overlay=1");
          const std::int64_t t_done = mono_ns();
          if (p && png && png->status == 200) {
            update_ms.push_back(static_cast<double>(t_done - t_tx) * 1e-6);
            if (first_image_ms < 0.0) first_image_ms = static_cast<double>(t_done - t_begin) * 1e-6;
            last_frame = frame;
          }
        }
      }
    }
    const std::int64_t wait = t0 + static_cast<std::int64_t>(poll_ms) * 1'000'000 - mono_ns();
    if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
  }
  stop = true;
  robot.join();
  view.stop();
  const st::firmware::CounterArray c = d.counters();
  d.stop();
  std::printf("live view latency: %.0f s, triggers at %.0f Hz, client round every %d ms\n", seconds,
              rate, poll_ms);
  std::printf("first image %.1f ms after the first GET / (the daemon already triggered)\n",
              first_image_ms);
  print_percentiles("status", status_ms);
  print_percentiles("update", update_ms);
  std::printf(
      "triggers %llu, results ok %llu, busy %llu\n",
      static_cast<unsigned long long>(c[static_cast<std::size_t>(st::net::Counter::kTriggersRx)]),
      static_cast<unsigned long long>(c[static_cast<std::size_t>(st::net::Counter::kResultsOk)]),
      static_cast<unsigned long long>(c[static_cast<std::size_t>(st::net::Counter::kResultsBusy)]));
  return 0;
}
