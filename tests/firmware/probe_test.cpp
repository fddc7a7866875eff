// seamtrack probe's engine (net/probe.hpp) against a real daemon on loopback:
// every trigger counted once as answered or lost, the percentiles taken from
// the results, and the options it cannot honour refused with a reason.
#include "seamtrack/net/probe.hpp"

#include <gtest/gtest.h>
#include <sched.h>

#include "seamtrack/firmware/daemon.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

constexpr std::uint64_t kTriggers = 300;
constexpr double kRateHz = 1000.0;
constexpr Nanos kShortDrainNs = 50 * kNanosPerMilli;
// The sim camera below: t_start = t_rx + 30 us latency + [0, 10) us jitter +
// exposure / 2 (50 us).
constexpr Nanos kMinStartOffsetNs = 80 * kNanosPerMicro;
constexpr Nanos kMaxStartOffsetNs = 90 * kNanosPerMicro;

DaemonConfig virtual_daemon() {
  return config_from_yaml(
      "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
      "realtime: {policy: off}\n"
      "camera:\n"
      "  backend: sim\n"
      "  roi: {x: 0, y: 112, width: 512, height: 32}\n"
      "  exposure_us: 100\n"
      "  sim: {pace: virtual, start_latency_us: 30, start_jitter_us: 10}\n");
}

net::ProbeOptions options_for(const net::SocketAddress& target) {
  net::ProbeOptions o;
  o.target = target;
  o.bind_address = "127.0.0.1";
  o.rate_hz = kRateHz;
  o.count = kTriggers;
  return o;
}

TEST(Probe, EveryTriggerOfADaemonIsAnsweredOnceAndItsOffsetsAreKept) {
  Daemon d(virtual_daemon());
  d.start();
  net::ProbeReport r;
  std::string err;
  ASSERT_TRUE(net::run_probe(options_for(d.local_address()), &r, &err)) << err;
  d.stop();
  EXPECT_EQ(r.sent, kTriggers);
  EXPECT_EQ(r.answered, kTriggers);
  EXPECT_EQ(r.lost, 0u);
  EXPECT_EQ(r.duplicates, 0u);
  EXPECT_EQ(r.unexpected, 0u);
  std::uint64_t by_status = 0;
  for (const std::uint64_t n : r.by_status) by_status += n;
  EXPECT_EQ(by_status, kTriggers);
  // The percentiles come from the results' own offsets (virtual time: exact).
  const net::Percentiles s = r.start_offset();
  ASSERT_GT(s.n, 0u);
  EXPECT_GE(s.p50, kMinStartOffsetNs);
  EXPECT_LE(s.max, kMaxStartOffsetNs);
  EXPECT_EQ(r.round_trip().n, kTriggers);
}

TEST(Probe, TriggersNobodyAnswersAreAllCountedLost) {
  Client silent_sensor;  // a bound socket that never replies
  net::ProbeOptions o = options_for(silent_sensor.local());
  o.drain_timeout_ns = kShortDrainNs;
  net::ProbeReport r;
  std::string err;
  ASSERT_TRUE(net::run_probe(o, &r, &err)) << err;
  EXPECT_EQ(r.sent, kTriggers);
  EXPECT_EQ(r.answered, 0u);
  EXPECT_EQ(r.lost, kTriggers);
}

TEST(Probe, ACpuThatCannotBeUsedIsRefusedBeforeAnythingIsSent) {
  Client silent_sensor;
  net::ProbeOptions o = options_for(silent_sensor.local());
  o.sender_cpu = CPU_SETSIZE + 5;
  net::ProbeReport r;
  std::string err;
  EXPECT_FALSE(net::run_probe(o, &r, &err));
  EXPECT_NE(err.find("cannot pin"), std::string::npos) << err;
  EXPECT_EQ(r.sent, 0u);
  EXPECT_TRUE(silent_sensor.silent(kShortDrainNs));
}

}  // namespace
}  // namespace seamtrack::firmware::test
