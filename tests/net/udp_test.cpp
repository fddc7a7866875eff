// UDP endpoint over loopback: port 0, kernel receive stamps in the sensor
// clock, batch receive, allowlist (127.0.0.2 as the foreign source), oversize
// detection, shutdown waking a blocked receive.
#include "seamtrack/net/udp.hpp"

#include <gtest/gtest.h>
#include <time.h>

#include <chrono>
#include <thread>
#include <vector>

namespace seamtrack::net {
namespace {

constexpr std::uint32_t kLoopback = 0x7F000001;  // 127.0.0.1
constexpr std::uint32_t kForeign = 0x7F000002;   // 127.0.0.2
// A kernel stamp is taken before the user-space clock read that follows the
// receive, and not long before it on an idle machine.
constexpr Nanos kStampToUserMaxNs = 500 * kNanosPerMilli;
constexpr Nanos kReceiveTimeoutNs = 2 * kNanosPerSecond;

std::unique_ptr<UdpEndpoint> open_or_die(UdpOptions o) {
  std::string err;
  auto ep = UdpEndpoint::open(o, &err);
  EXPECT_NE(ep, nullptr) << err;
  return ep;
}

UdpOptions loopback(std::uint32_t ip = kLoopback) {
  UdpOptions o;
  o.bind_address = SocketAddress{ip, 0}.to_string();
  o.bind_address.resize(o.bind_address.find(':'));
  return o;
}

TEST(Address, Parse) {
  EXPECT_EQ(parse_ipv4("127.0.0.1"), kLoopback);
  EXPECT_FALSE(parse_ipv4("127.0.0"));
  EXPECT_FALSE(parse_ipv4("127.0.0.256"));
  EXPECT_FALSE(parse_ipv4("127.0.0.1 "));
  const auto a = parse_socket_address("10.1.2.3:5000");
  ASSERT_TRUE(a);
  EXPECT_EQ(a->ip, 0x0A010203u);
  EXPECT_EQ(a->port, 5000);
  EXPECT_EQ(a->to_string(), "10.1.2.3:5000");
  EXPECT_FALSE(parse_socket_address("10.1.2.3"));
  EXPECT_FALSE(parse_socket_address("10.1.2.3:70000"));
  EXPECT_EQ(parse_socket_address("localhost:1")->ip, kLoopback);
}

TEST(Udp, PortZeroIsReadBack) {
  auto ep = open_or_die(loopback());
  ASSERT_NE(ep, nullptr);
  EXPECT_NE(ep->port(), 0);
  EXPECT_EQ(ep->local_address().ip, kLoopback);
}

TEST(Udp, KernelStampIsInTheSensorClockAndPrecedesTheReceive) {
  auto rx = open_or_die(loopback());
  auto tx = open_or_die(loopback());
  ASSERT_TRUE(rx && tx);
  // Kernel software stamps, except where the environment has none (qemu-user
  // runs the aarch64 tests without SO_TIMESTAMPING): then the endpoint says so
  // and stamps in user space, and the same bounds hold.
  TimestampSource expected_source = TimestampSource::kKernelSoftware;
  if (rx->timestamp_source() == TimestampSource::kUser) {
    ASSERT_FALSE(rx->warnings().empty()) << "fell back to user-space stamps without a warning";
    expected_source = TimestampSource::kUser;
  }
  EXPECT_EQ(rx->timestamp_source(), expected_source);
  // The kernel switches its receive stamping on lazily (a deferred static
  // key), so the first datagrams after the first timestamping socket of a
  // process may arrive unstamped; the endpoint then says so per datagram
  // (t_rx_source kUser). Send until one is stamped, at most kWarmupDatagrams.
  constexpr int kWarmupDatagrams = 50;
  constexpr auto kWarmupPause = std::chrono::milliseconds(5);
  const std::vector<std::uint8_t> msg{1, 2, 3};
  bool stamped = false;
  for (int attempt = 0; attempt < kWarmupDatagrams && !stamped; ++attempt) {
    const Nanos before = clock_now_ns(CLOCK_MONOTONIC);
    ASSERT_TRUE(tx->send_to(rx->local_address(), msg));
    std::vector<RxDatagram> batch(4);
    ASSERT_EQ(rx->receive_for(batch, kReceiveTimeoutNs), 1);
    const Nanos after = clock_now_ns(CLOCK_MONOTONIC);
    const RxDatagram& d = batch[0];
    EXPECT_EQ(d.size, 3u);
    EXPECT_EQ(d.source, tx->local_address());
    EXPECT_GE(d.t_rx_ns, before);
    EXPECT_LE(d.t_rx_ns, after);
    EXPECT_GT(d.ifindex, 0);
    EXPECT_TRUE(d.allowed);
    if (d.t_rx_source != expected_source) {
      EXPECT_EQ(d.t_rx_source, TimestampSource::kUser) << "an unstamped datagram must say so";
      std::this_thread::sleep_for(kWarmupPause);  // let the kernel's deferred work run
      continue;
    }
    stamped = true;
    EXPECT_LT(after - d.t_rx_ns, kStampToUserMaxNs);
  }
  EXPECT_TRUE(stamped) << "no datagram of " << kWarmupDatagrams << " carried a receive stamp";
}

TEST(Udp, BatchReceiveReturnsEveryQueuedDatagramInOrder) {
  auto rx = open_or_die(loopback());
  auto tx = open_or_die(loopback());
  ASSERT_TRUE(rx && tx);
  constexpr int kSent = 10;
  for (int i = 0; i < kSent; ++i) {
    const std::vector<std::uint8_t> msg{static_cast<std::uint8_t>(i)};
    ASSERT_TRUE(tx->send_to(rx->local_address(), msg));
  }
  std::vector<RxDatagram> batch(kMaxBatch);
  int got = 0;
  Nanos prev = 0;
  while (got < kSent) {
    const int n = rx->receive_for(batch, kReceiveTimeoutNs);
    ASSERT_GT(n, 0);
    for (int i = 0; i < n; ++i) {
      EXPECT_EQ(batch[static_cast<std::size_t>(i)].data[0], got);
      EXPECT_GE(batch[static_cast<std::size_t>(i)].t_rx_ns, prev);
      prev = batch[static_cast<std::size_t>(i)].t_rx_ns;
      ++got;
    }
  }
  EXPECT_EQ(got, kSent);
}

TEST(Udp, AllowlistMarksForeignSources) {
  UdpOptions o = loopback();
  o.allowlist = {kLoopback};
  auto rx = open_or_die(o);
  auto friendly = open_or_die(loopback(kLoopback));
  auto foreign = open_or_die(loopback(kForeign));
  ASSERT_TRUE(rx && friendly && foreign);
  const std::vector<std::uint8_t> msg{9};
  ASSERT_TRUE(foreign->send_to(rx->local_address(), msg));
  ASSERT_TRUE(friendly->send_to(rx->local_address(), msg));
  std::vector<RxDatagram> batch(1);
  ASSERT_EQ(rx->receive_for(batch, kReceiveTimeoutNs), 1);
  EXPECT_EQ(batch[0].source.ip, kForeign);
  EXPECT_FALSE(batch[0].allowed);
  ASSERT_EQ(rx->receive_for(batch, kReceiveTimeoutNs), 1);
  EXPECT_EQ(batch[0].source.ip, kLoopback);
  EXPECT_TRUE(batch[0].allowed);
}

TEST(Udp, OversizedDatagramIsSeenAsSuch) {
  auto rx = open_or_die(loopback());
  auto tx = open_or_die(loopback());
  ASSERT_TRUE(rx && tx);
  const std::vector<std::uint8_t> big(kRxBufferSize + 100, 0x55);
  ASSERT_TRUE(tx->send_to(rx->local_address(), big));
  std::vector<RxDatagram> batch(1);
  ASSERT_EQ(rx->receive_for(batch, kReceiveTimeoutNs), 1);
  EXPECT_TRUE(batch[0].truncated);
  EXPECT_EQ(batch[0].size, kRxBufferSize);
}

TEST(Udp, ShutdownWakesABlockedReceive) {
  auto rx = open_or_die(loopback());
  ASSERT_NE(rx, nullptr);
  std::atomic<int> result{-2};
  std::thread t([&] {
    std::vector<RxDatagram> batch(2);
    result = rx->receive(batch);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(result.load(), -2);  // still blocked: nothing was sent
  rx->shutdown();
  t.join();
  EXPECT_EQ(result.load(), 0);
}

TEST(Udp, UnknownInterfaceIsRefusedByName) {
  UdpOptions o = loopback();
  o.interface = "nosuchif0";
  std::string err;
  EXPECT_EQ(UdpEndpoint::open(o, &err), nullptr);
  EXPECT_NE(err.find("nosuchif0"), std::string::npos) << err;
}

TEST(Udp, BindToLoopbackDeviceStillReceivesLoopbackTraffic) {
  UdpOptions o = loopback();
  o.interface = "lo";
  o.allow_unbound_device = true;
  auto rx = open_or_die(o);
  auto tx = open_or_die(loopback());
  ASSERT_TRUE(rx && tx);
  const std::vector<std::uint8_t> msg{1};
  ASSERT_TRUE(tx->send_to(rx->local_address(), msg));
  std::vector<RxDatagram> batch(1);
  ASSERT_EQ(rx->receive_for(batch, kReceiveTimeoutNs), 1);
  EXPECT_TRUE(batch[0].on_interface);
}

}  // namespace
}  // namespace seamtrack::net
