// The real-time trigger loop against a fake sensor on loopback (port 0):
// results matched by seq, deliberate losses counted and skipped, the loop
// never stalls, the watchdog trips when the sensor goes silent.
#include "seamtrack/robot/sensor_client.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

namespace seamtrack::robot {
namespace {

constexpr std::uint64_t kCycles = 100;
constexpr std::uint32_t kDropEvery = 10;  // the fake sensor ignores every 10th trigger
// Generous, so that a loaded test machine does not turn slow answers into
// losses: only the deliberate drops may be lost.
constexpr Nanos kTestTimeoutNs = 300 * kNanosPerMilli;
constexpr Nanos kSensorClockOffsetNs = -777 * kNanosPerSecond;
constexpr Nanos kRobotClockOffsetNs = 1'000 * kNanosPerSecond;

class FakeSensor {
 public:
  explicit FakeSensor(bool silent) : silent_(silent) {
    net::UdpOptions o;
    o.bind_address = "127.0.0.1";
    o.allow_unbound_device = true;
    std::string error;
    ep_ = net::UdpEndpoint::open(o, &error);
    EXPECT_TRUE(ep_) << error;
    thread_ = std::thread([this] { loop(); });
  }
  ~FakeSensor() {
    stop_ = true;
    ep_->shutdown();
    thread_.join();
  }
  net::SocketAddress address() const { return ep_->local_address(); }

 private:
  void loop() {
    std::array<net::RxDatagram, 8> rx;
    std::array<std::uint8_t, net::kMaxDatagramSize> tx{};
    while (!stop_) {
      const int n = ep_->receive_for(rx, 20 * kNanosPerMilli);
      for (int i = 0; i < n; ++i) {
        net::Header h;
        net::Trigger t;
        if (net::decode(rx[i].bytes(), &h, &t) != net::DecodeStatus::kOk) continue;
        if (silent_ || h.seq % kDropEvery == 0) continue;
        net::Result r;
        r.t_send_ns = t.t_send_ns;
        r.t_rx_ns = rx[i].t_rx_ns + kSensorClockOffsetNs;
        r.start_offset_ns = 200'000;
        r.seam_offset_ns = 1'000'000;
        r.status = static_cast<std::uint8_t>(net::ResultStatus::kOk);
        r.p_S_mm = {0.0, 0.5, 0.0};
        const std::size_t len = net::encode(h.seq, r, tx);
        ep_->send_to(rx[i].source, {tx.data(), len});
      }
    }
  }
  bool silent_;
  std::unique_ptr<net::UdpEndpoint> ep_;
  std::atomic_bool stop_{false};
  std::thread thread_;
};

SensorClientOptions options_for(const FakeSensor& s) {
  SensorClientOptions o;
  o.sensor = s.address();
  o.robot_clock_offset_ns = kRobotClockOffsetNs;
  o.tracker.result_timeout_ns = kTestTimeoutNs;
  o.tracker.watchdog_misses = 8;
  return o;
}

TEST(SensorClient, MatchesResultsCountsLossesAndNeverStalls) {
  FakeSensor sensor(false);
  const Kinematics k(load_robot_model(default_robot_model_path()));
  std::string error;
  auto client = SensorClient::open(options_for(sensor), k, &error);
  ASSERT_TRUE(client) << error;
  const JointVector q = k.model().q_home;
  client->run(kCycles, [&](Nanos) { return q; });
  const TrackerStats& st = client->tracker().stats();
  EXPECT_EQ(client->loop_stats().cycles, kCycles);
  EXPECT_EQ(st.triggers_sent, kCycles);
  EXPECT_EQ(st.lost, kCycles / kDropEvery);
  EXPECT_EQ(st.results, kCycles - kCycles / kDropEvery);
  EXPECT_EQ(st.unknown, 0u);
  EXPECT_FALSE(client->tracker().watchdog());
  // Every ok result became a seam location, in seq order, in both modes.
  EXPECT_EQ(client->buffer(SyncMode::kPerFrame).size(), st.ok);
  EXPECT_EQ(client->buffer(SyncMode::kFixedDelay).size(), st.ok);
  const auto& b = client->buffer(SyncMode::kPerFrame);
  for (std::size_t i = 1; i < b.size(); ++i) EXPECT_TRUE(net::seq_newer(b[i].seq, b[i - 1].seq));
}

// The result log keeps every matched result up to its capacity; injected
// faults: a dropped trigger never reaches the sensor, a dropped result is
// discarded on arrival, and both end counted lost, never waited for.
TEST(SensorClient, LogsResultsAndInjectedLossesAreCountedLost) {
  constexpr std::uint32_t kInjectTriggerEvery = 7;  // seq % 7 == 3: trigger not sent
  constexpr std::uint32_t kInjectResultEvery = 11;  // seq % 11 == 5: result discarded
  FakeSensor sensor(false);
  const Kinematics k(load_robot_model(default_robot_model_path()));
  SensorClientOptions o = options_for(sensor);
  o.result_log_capacity = 2 * kCycles;
  o.drop_trigger = [](std::uint32_t seq) { return seq % kInjectTriggerEvery == 3; };
  o.drop_result = [](std::uint32_t seq) { return seq % kInjectResultEvery == 5; };
  std::string error;
  auto client = SensorClient::open(o, k, &error);
  ASSERT_TRUE(client) << error;
  const JointVector q = k.model().q_home;
  client->run(kCycles, [&](Nanos) { return q; });
  std::uint64_t expect_lost = 0;
  for (std::uint32_t seq = 1; seq <= kCycles; ++seq) {
    if (seq % kDropEvery == 0 || seq % kInjectTriggerEvery == 3 || seq % kInjectResultEvery == 5)
      ++expect_lost;
  }
  const TrackerStats& st = client->tracker().stats();
  EXPECT_EQ(st.triggers_sent, kCycles);
  EXPECT_EQ(st.lost, expect_lost);
  EXPECT_EQ(st.results, kCycles - expect_lost);
  ASSERT_EQ(client->result_log().size(), st.results);
  for (const auto& lr : client->result_log()) {
    EXPECT_NE(lr.seq % kInjectTriggerEvery, 3u);
    EXPECT_NE(lr.seq % kInjectResultEvery, 5u);
    EXPECT_NE(lr.seq % kDropEvery, 0u);
  }
}

TEST(SensorClient, WatchdogTripsWhenTheSensorIsSilentAndTheLoopGoesOn) {
  FakeSensor sensor(true);
  const Kinematics k(load_robot_model(default_robot_model_path()));
  SensorClientOptions o = options_for(sensor);
  o.tracker.result_timeout_ns = 20 * kNanosPerMilli;
  std::string error;
  auto client = SensorClient::open(o, k, &error);
  ASSERT_TRUE(client) << error;
  const JointVector q = k.model().q_home;
  client->run(kCycles, [&](Nanos) { return q; });
  EXPECT_EQ(client->loop_stats().cycles, kCycles);
  EXPECT_EQ(client->tracker().stats().lost, kCycles);
  EXPECT_TRUE(client->tracker().watchdog());
  EXPECT_EQ(client->tracker().stats().watchdog_trips, 1u);
}

}  // namespace
}  // namespace seamtrack::robot
