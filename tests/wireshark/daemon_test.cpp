// The dissector on a real exchange with seamtrackd on loopback: every
// message type, a BUSY, a refused CONFIG, a VERSION_REFUSED, garbage and a
// wrong-direction datagram. The capture is written from the test's own
// socket: every datagram it sent (stamped with CLOCK_REALTIME just before
// sendto) and every one it received (the kernel's SO_TIMESTAMPNS receive
// stamp), with the real addresses and ports; this needs no root and no
// capture privilege. Every field is checked against what the test sent and
// against net's decoding of what it received, and the dissector's verdict on
// each dropped datagram against the drop counter the daemon raised for it.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <random>

#include "capture_check.hpp"

namespace seamtrack::wireshark::test {
namespace {

// How long a reply may take: the sim camera's start latency (below) plus a
// loaded machine's scheduling; a missing reply fails the test, it is not a
// timing assertion.
constexpr int kReplyTimeoutMs = 5000;
// The sim camera's start latency: a second trigger sent right after the first
// is answered BUSY (as in tests/firmware's TriggerWhileBusyIsAnsweredBusyAtOnce).
constexpr int kStartLatencyUs = 300'000;
constexpr std::uint32_t kGarbageSeed = 23;

std::int64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// seamtrackd as a child process, on 127.0.0.1 and a port of its choosing.
class Seamtrackd {
 public:
  explicit Seamtrackd(const std::string& config_file) {
    int out[2];
    if (pipe(out) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], 1);
      close(out[0]);
      execl(SEAMTRACKD_PATH, "seamtrackd", "--config", config_file.c_str(),
            static_cast<char*>(nullptr));
      _exit(127);
    }
    close(out[1]);
    out_ = fdopen(out[0], "r");
    char line[512] = {};
    if (out_ == nullptr || std::fgets(line, sizeof line, out_) == nullptr) return;
    first_line_ = line;
    const auto at = first_line_.find("listening on 127.0.0.1:");
    if (at != std::string::npos)
      port_ = static_cast<std::uint16_t>(std::stoi(first_line_.substr(at + 23)));
  }
  ~Seamtrackd() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      if (out_ != nullptr) {
        char line[512];
        while (std::fgets(line, sizeof line, out_) != nullptr) {
        }
        std::fclose(out_);
      }
      waitpid(pid_, nullptr, 0);
    }
  }
  std::uint16_t port() const { return port_; }
  const std::string& first_line() const { return first_line_; }

 private:
  pid_t pid_ = -1;
  FILE* out_ = nullptr;
  std::string first_line_;
  std::uint16_t port_ = 0;
};

// The robot's socket; every datagram it sends or receives goes into the capture.
class Robot {
 public:
  Robot(std::uint16_t sensor_port, Capture* cap) : sensor_port_(sensor_port), cap_(cap) {
    fd_ = socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(kLoopback);
    a.sin_port = 0;
    bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    const int on = 1;
    setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on);
  }
  ~Robot() { close(fd_); }
  bool ok() const { return fd_ >= 0 && port_ != 0; }

  // Sends the bytes; returns the frame number in the capture.
  std::size_t send(const std::vector<std::uint8_t>& b, Expectation e) {
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_addr.s_addr = htonl(kLoopback);
    to.sin_port = htons(sensor_port_);
    const std::int64_t t = realtime_ns();
    const auto n = sendto(fd_, b.data(), b.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
    EXPECT_EQ(n, static_cast<ssize_t>(b.size())) << e.what;
    return cap_->add(Datagram{t, kLoopback, port_, kLoopback, sensor_port_, b}, std::move(e));
  }
  template <class Msg>
  std::size_t send(std::uint32_t seq, const Msg& m, const std::string& what) {
    return send(encoded(seq, m), valid_message(what, seq, m));
  }

  // Receives one datagram from the sensor and decodes it with net; the
  // capture's expectation is net's decoding. Returns its frame number, 0 on
  // a timeout or a datagram net refuses.
  std::size_t receive(net::Header* h_out = nullptr) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, kReplyTimeoutMs) != 1) return 0;
    std::vector<std::uint8_t> b(2048);
    char control[256];
    sockaddr_in from{};
    iovec iov{b.data(), b.size()};
    msghdr msg{};
    msg.msg_name = &from;
    msg.msg_namelen = sizeof from;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = recvmsg(fd_, &msg, 0);
    if (n <= 0) return 0;
    b.resize(static_cast<std::size_t>(n));
    std::int64_t t = realtime_ns();
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
        timespec ts{};
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        t = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
      }
    }
    net::Packet pk;
    if (net::parse_packet(b, &pk) != net::DecodeStatus::kOk) return 0;
    if (h_out != nullptr) *h_out = pk.header;
    Expectation e;
    const std::uint32_t seq = pk.header.seq;
    bool decoded = false;
    const auto as = [&]<class Msg>(Msg m, const char* what) {
      decoded = net::decode_payload(pk, &m) == net::DecodeStatus::kOk;
      if (decoded) e = valid_message(what, seq, m);
      if constexpr (std::is_same_v<Msg, net::Result>) last_result = m;
      if constexpr (std::is_same_v<Msg, net::StatusReply>) last_status = m;
      if constexpr (std::is_same_v<Msg, net::ConfigAck>) last_ack = m;
    };
    switch (pk.type()) {
      case net::MsgType::kResult:
        as(net::Result{}, "RESULT");
        break;
      case net::MsgType::kConfigAck:
        as(net::ConfigAck{}, "CONFIG_ACK");
        break;
      case net::MsgType::kStatusReply:
        as(net::StatusReply{}, "STATUS_REPLY");
        break;
      case net::MsgType::kCapabilities:
        as(net::Capabilities{}, "CAPABILITIES");
        break;
      case net::MsgType::kVersionRefused:
        as(net::VersionRefused{}, "VERSION_REFUSED");
        break;
      default:
        break;
    }
    if (!decoded) return 0;
    return cap_->add(Datagram{t, kLoopback, ntohs(from.sin_port), kLoopback, port_, b},
                     std::move(e));
  }

  net::Result last_result;
  net::StatusReply last_status;
  net::ConfigAck last_ack;

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
  std::uint16_t sensor_port_;
  Capture* cap_;
};

TEST(Dissector, RealExchangeWithSeamtrackdOnLoopback) {
  const auto tshark = find_tshark();
  if (!tshark) {
    if (in_ci())
      FAIL() << "tshark is not installed (CI=true): toolchain/install-deps.sh installs it";
    GTEST_SKIP() << "tshark is not installed (apt-get install tshark); skipped outside CI";
  }
  const std::string config = temp_path("seamtrackd.yaml");
  {
    std::ofstream f(config);
    f << "sensor_model: " << SEAMTRACK_SOURCE_DIR << "/testdata/sensor.yaml\n"
      << "network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1]}\n"
      << "realtime: {policy: off}\n"
      << "camera: {backend: sim, roi: {x: 0, y: 112, width: 512, height: 32}, exposure_us: 100,\n"
      << "         sim: {pace: real, start_latency_us: " << kStartLatencyUs
      << ", start_jitter_us: 0}}\n";
  }
  Seamtrackd daemon(config);
  std::remove(config.c_str());  // read at the start
  ASSERT_NE(daemon.port(), 0) << "seamtrackd did not say where it listens: " << daemon.first_line();
  Capture cap;
  Robot robot(daemon.port(), &cap);
  ASSERT_TRUE(robot.ok());

  // HELLO -> CAPABILITIES
  net::Hello hello;
  hello.t_send_ns = realtime_ns();
  const std::size_t f_hello = robot.send(100u, hello, "HELLO");
  const std::size_t f_caps = robot.receive();
  ASSERT_NE(f_caps, 0u) << "no CAPABILITIES";
  cap.link(f_hello, f_caps, std::nullopt);

  // STATUS_REQUEST -> STATUS_REPLY (the counters before the drops)
  net::StatusRequest sreq;
  sreq.t_send_ns = realtime_ns();
  const std::size_t f_s1 = robot.send(101u, sreq, "STATUS_REQUEST");
  const std::size_t f_r1 = robot.receive();
  ASSERT_NE(f_r1, 0u) << "no STATUS_REPLY";
  cap.link(f_s1, f_r1, std::nullopt);
  const net::StatusReply before = robot.last_status;

  // CONFIG applied, CONFIG refused
  net::Config cfg;
  cfg.mask = net::kConfigJoint | net::kConfigStripeMethod;
  cfg.joint = 0;          // butt: the sim camera's scene
  cfg.stripe_method = 2;  // gaussian
  const std::size_t f_c1 = robot.send(102u, cfg, "CONFIG joint butt, gaussian");
  const std::size_t f_a1 = robot.receive();
  ASSERT_NE(f_a1, 0u) << "no CONFIG_ACK";
  EXPECT_EQ(robot.last_ack.status, static_cast<std::uint8_t>(net::ConfigStatus::kApplied));
  cap.link(f_c1, f_a1, std::nullopt);
  net::Config bad;
  bad.mask = net::kConfigRoi;
  bad.roi_x = 100;
  bad.roi_width = 500;  // x + width > the 512 px image
  bad.roi_height = 32;
  const std::size_t f_c2 = robot.send(103u, bad, "CONFIG bad ROI");
  const std::size_t f_a2 = robot.receive();
  ASSERT_NE(f_a2, 0u) << "no CONFIG_ACK";
  EXPECT_EQ(robot.last_ack.status, static_cast<std::uint8_t>(net::ConfigStatus::kBadRoi));
  cap.link(f_c2, f_a2, std::nullopt);

  // Two TRIGGERs at once: the second is answered BUSY before the first's RESULT.
  net::Trigger t1;
  t1.t_send_ns = realtime_ns();
  const std::size_t f_t1 = robot.send(1u, t1, "TRIGGER 1");
  net::Trigger t2;
  t2.t_send_ns = realtime_ns();
  const std::size_t f_t2 = robot.send(2u, t2, "TRIGGER 2");
  std::map<std::uint32_t, std::size_t> result_frame;
  std::map<std::uint32_t, net::Result> results;
  for (int i = 0; i < 2; ++i) {
    net::Header h;
    const std::size_t f = robot.receive(&h);
    ASSERT_NE(f, 0u) << "no RESULT";
    result_frame[h.seq] = f;
    results[h.seq] = robot.last_result;
  }
  ASSERT_EQ(result_frame.size(), 2u);
  EXPECT_EQ(results[2].status, static_cast<std::uint8_t>(net::ResultStatus::kBusy));
  // ok: the sim camera's butt seam is found, so the measurement's fields and
  // t_seam are on the wire
  EXPECT_EQ(results[1].status, static_cast<std::uint8_t>(net::ResultStatus::kOk));
  cap.link(f_t1, result_frame[1], results[1].t_tx_ns - results[1].t_rx_ns);
  cap.link(f_t2, result_frame[2], results[2].t_tx_ns - results[2].t_rx_ns);

  // Datagrams the sensor drops; each names the counter the dissector must
  // name, compared below with the counter the daemon raised.
  std::map<std::string, std::uint64_t> dropped;
  {
    // another major version: answered with VERSION_REFUSED
    std::vector<std::uint8_t> v2 = encoded(200u, t1);
    v2[4] = 2;
    v2[5] = 1;
    Expectation e;
    e.what = "TRIGGER of major version 2";
    e.fields = expected_header_prefix(header_of<net::Trigger>(200u), 4);
    e.fields["seamtrack.version_major"] = "2";
    e.fields["seamtrack.version_minor"] = "1";
    e.fields["seamtrack.other_major.type"] = "1";
    e.fields["seamtrack.seq"] = "200";
    e.fields["seamtrack.payload"] = bytes_text(v2, net::kHeaderSize, v2.size());
    e.drop = "drop_bad_major";
    ++dropped[*e.drop];
    const std::size_t f_v2 = robot.send(v2, e);
    const std::size_t f_vr = robot.receive();
    ASSERT_NE(f_vr, 0u) << "no VERSION_REFUSED";
    cap.link(f_v2, f_vr, std::nullopt);
  }
  {
    // 64 random bytes without the magic. Bytes 8-11 say header_len 16 +
    // payload_len 48 = its size: the validation table checks the length
    // against them before the magic, net's parse_packet the magic first, and
    // both then agree on drop_bad_magic.
    std::mt19937 rng(kGarbageSeed);
    std::vector<std::uint8_t> g(64);
    for (auto& x : g) x = static_cast<std::uint8_t>(rng() & 0xFF);
    g[0] = 'G';
    g[8] = 16, g[9] = 0, g[10] = 48, g[11] = 0;
    ++dropped["drop_bad_magic"];
    robot.send(g, malformed_datagram("64 bytes of garbage", g, "drop_bad_magic"));
  }
  {
    const std::vector<std::uint8_t> s = {'S', 'T', 'R', 'K', 1, 0, 1, 0, 16};
    ++dropped["drop_truncated"];
    robot.send(s, malformed_datagram("9 bytes with the magic", s, "drop_truncated"));
  }
  {
    // A RESULT sent to the sensor.
    net::Result r = results[1];
    Expectation e = valid_message("RESULT sent to the sensor", 1u, r);
    e.drop = "drop_wrong_direction";
    ++dropped[*e.drop];
    robot.send(encoded(1u, r), e);
  }

  // STATUS_REQUEST -> STATUS_REPLY: the counters after the drops
  sreq.t_send_ns = realtime_ns();
  const std::size_t f_s2 = robot.send(104u, sreq, "STATUS_REQUEST");
  const std::size_t f_r2 = robot.receive();
  ASSERT_NE(f_r2, 0u) << "no STATUS_REPLY";
  cap.link(f_s2, f_r2, std::nullopt);
  const net::StatusReply after = robot.last_status;
  for (std::size_t i = 0; i < static_cast<std::size_t>(net::Counter::kCount); ++i) {
    const std::string name(net::to_string(static_cast<net::Counter>(i)));
    if (name.rfind("drop_", 0) != 0) continue;
    const std::uint64_t rose = after.counters[i] - before.counters[i];
    EXPECT_EQ(rose, dropped[name]) << "the daemon's " << name << " rose by " << rose
                                   << ", the dissector names it " << dropped[name] << " times";
  }

  cap.check(*tshark, temp_path("daemon.pcap"),
            "-o seamtrack.sensor_port:" + std::to_string(daemon.port()));
}

}  // namespace
}  // namespace seamtrack::wireshark::test
