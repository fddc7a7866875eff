// The dedicated NIC, for real: two network namespaces (robot side, sensor
// side) joined by two veth pairs that this test creates. The daemon is bound
// to the first pair's sensor end (SO_BINDTODEVICE); triggers over that link
// are served, the same triggers over the second link are not. Needs root
// (CAP_NET_ADMIN) to create namespaces; skipped with a message elsewhere.
// Traffic goes only to addresses inside the namespaces made here.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sched.h>
#include <unistd.h>

#include <cstdlib>
#include <functional>
#include <thread>

#include "seamtrack/firmware/daemon.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

constexpr std::uint32_t kRobotIp = 0x0AD50701;    // 10.213.7.1, in the robot namespace
constexpr std::uint32_t kSensorIp = 0x0AD50702;   // 10.213.7.2, sensor end of the dedicated link
constexpr std::uint32_t kRobotIp2 = 0x0AD50801;   // 10.213.8.1, the other link
constexpr std::uint32_t kSensorIp2 = 0x0AD50802;  // 10.213.8.2
constexpr Nanos kNoAnswerWaitNs = 300 * kNanosPerMilli;

int sh(const std::string& cmd) {
  return std::system((cmd + " >/dev/null 2>&1").c_str());
}

// Runs f on a thread that has entered network namespace `ns` (sockets
// created there stay in it).
void in_netns(const std::string& ns, const std::function<void()>& f) {
  std::string error;
  std::thread t([&] {
    const int fd = open(("/var/run/netns/" + ns).c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 || setns(fd, CLONE_NEWNET) != 0) {
      error = "cannot enter namespace " + ns;
      if (fd >= 0) close(fd);
      return;
    }
    close(fd);
    try {
      f();
    } catch (const std::exception& e) {
      error = e.what();
    }
  });
  t.join();
  if (!error.empty()) throw std::runtime_error(error);
}

class DedicatedNic : public ::testing::Test {
 protected:
  void SetUp() override {
    if (geteuid() != 0)
      GTEST_SKIP() << "netns test needs root to create network namespaces; skipped";
    if (sh("ip -V") != 0) GTEST_SKIP() << "netns test needs the ip command (iproute2); skipped";
    const std::string id = std::to_string(getpid());
    robot_ = "st-robot-" + id;
    sensor_ = "st-sensor-" + id;
    if (sh("ip netns add " + robot_) != 0 || sh("ip netns add " + sensor_) != 0) {
      GTEST_SKIP()
          << "cannot create network namespaces here (container without CAP_SYS_ADMIN?); skipped";
    }
    made_ = true;
    const std::vector<std::string> cmds = {
        "ip link add str0 netns " + robot_ + " type veth peer name sts0 netns " + sensor_,
        "ip link add str1 netns " + robot_ + " type veth peer name sts1 netns " + sensor_,
        "ip -n " + robot_ + " addr add 10.213.7.1/24 dev str0",
        "ip -n " + sensor_ + " addr add 10.213.7.2/24 dev sts0",
        "ip -n " + robot_ + " addr add 10.213.8.1/24 dev str1",
        "ip -n " + sensor_ + " addr add 10.213.8.2/24 dev sts1",
        "ip -n " + robot_ + " link set str0 up",
        "ip -n " + robot_ + " link set str1 up",
        "ip -n " + sensor_ + " link set sts0 up",
        "ip -n " + sensor_ + " link set sts1 up",
        "ip -n " + robot_ + " link set lo up",
        "ip -n " + sensor_ + " link set lo up",
    };
    for (const std::string& c : cmds) {
      // A root without a usable /run/netns (a chroot, some containers) can
      // add a namespace but not configure it: that is this environment, not
      // the daemon, so the test skips and says which step failed.
      if (sh(c) != 0)
        GTEST_SKIP() << "network namespaces cannot be set up here (`" << c << "` failed); skipped";
    }
  }
  void TearDown() override {
    if (!made_) return;
    // Deleting a namespace deletes the veth ends inside it.
    sh("ip netns del " + robot_);
    sh("ip netns del " + sensor_);
  }
  std::string robot_, sensor_;
  bool made_ = false;
};

TEST_F(DedicatedNic, TriggersOverTheBoundLinkAreServedOthersAreNot) {
  DaemonConfig cfg = config_from_yaml(
      "network: {interface: sts0, bind_address: 0.0.0.0, port: 0, allowlist: [10.213.7.1, "
      "10.213.8.1]}\n"
      "realtime: {policy: off}\n"
      "camera: {backend: sim, roi: {x: 0, y: 112, width: 512, height: 32}, sim: {pace: "
      "virtual}}\n");
  std::unique_ptr<Daemon> d;
  in_netns(sensor_, [&] { d = std::make_unique<Daemon>(cfg); });
  d->start();
  const std::uint16_t port = d->local_address().port;
  std::unique_ptr<Client> robot, other;
  in_netns(robot_, [&] {
    robot = std::make_unique<Client>(kRobotIp, kSensorIp, port);
    other = std::make_unique<Client>(kRobotIp2, kSensorIp2, port);
  });
  constexpr int kTriggers = 50;
  for (int k = 0; k < kTriggers; ++k) {
    // Over the dedicated link: served.
    ASSERT_TRUE(robot->trigger(static_cast<std::uint32_t>(k), k));
    net::Header h;
    const auto r = robot->receive<net::Result>(&h);
    ASSERT_TRUE(r) << "trigger " << k;
    EXPECT_EQ(h.seq, static_cast<std::uint32_t>(k));
    EXPECT_EQ(r->status, static_cast<std::uint8_t>(net::ResultStatus::kOk));
    // The same trigger over the other interface: not served.
    ASSERT_TRUE(other->trigger(static_cast<std::uint32_t>(k), k));
  }
  EXPECT_TRUE(other->silent(kNoAnswerWaitNs));
  d->stop();
  const CounterArray c = d->counters();
  EXPECT_EQ(counter(c, net::Counter::kTriggersRx), static_cast<std::uint64_t>(kTriggers));
  EXPECT_EQ(counter(c, net::Counter::kResultsTx), static_cast<std::uint64_t>(kTriggers));
  EXPECT_EQ(counter(c, net::Counter::kDatagramsRx), static_cast<std::uint64_t>(kTriggers));
}

}  // namespace
}  // namespace seamtrack::firmware::test
