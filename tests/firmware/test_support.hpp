// Helpers for the firmware tests: configs from YAML text, a robot-side
// client over loopback, and waiting for a reply with a named timeout.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/net/protocol.hpp"
#include "seamtrack/net/udp.hpp"

namespace seamtrack::firmware::test {

inline constexpr Nanos kReplyTimeoutNs = 5 * kNanosPerSecond;
inline constexpr std::uint32_t kLoopback = 0x7F000001;  // 127.0.0.1
inline constexpr std::uint32_t kForeign = 0x7F000002;   // 127.0.0.2

std::string sensor_yaml_path();
// A daemon config from YAML text; `sensor_model` is filled in when absent.
DaemonConfig config_from_yaml(const std::string& yaml);

// A robot-side socket on 127.0.0.1 (or `ip`), port 0.
class Client {
 public:
  explicit Client(std::uint32_t ip = kLoopback, std::uint32_t target_ip = kLoopback,
                  std::uint16_t target_port = 0);
  void set_target(const net::SocketAddress& t) { target_ = t; }
  net::SocketAddress local() const { return ep_->local_address(); }
  bool send_bytes(const std::vector<std::uint8_t>& b);
  template <class Msg>
  bool send(std::uint32_t seq, const Msg& m) {
    std::vector<std::uint8_t> b(net::kMaxDatagramSize);
    b.resize(net::encode(seq, m, b));
    return send_bytes(b);
  }
  bool trigger(std::uint32_t seq, std::int64_t t_send_ns, std::uint16_t preset = 0);
  // Next datagram decoded as Msg (skips nothing: a datagram of another type fails).
  template <class Msg>
  std::optional<Msg> receive(net::Header* h = nullptr, Nanos timeout = kReplyTimeoutNs) {
    const int n = ep_->receive_for(std::span<net::RxDatagram>(batch_.data(), 1), timeout);
    if (n != 1) return std::nullopt;
    Msg m;
    if (net::decode(batch_[0].bytes(), h, &m) != net::DecodeStatus::kOk) return std::nullopt;
    last_rx_ns_ = batch_[0].t_rx_ns;
    last_rx_source_ = batch_[0].t_rx_source;
    return m;
  }
  // True when nothing arrives within the timeout.
  bool silent(Nanos timeout);
  Nanos last_rx_ns() const { return last_rx_ns_; }
  net::TimestampSource last_rx_source() const { return last_rx_source_; }

 private:
  std::unique_ptr<net::UdpEndpoint> ep_;
  std::vector<net::RxDatagram> batch_;
  net::SocketAddress target_;
  Nanos last_rx_ns_ = 0;
  net::TimestampSource last_rx_source_ = net::TimestampSource::kUser;
};

// Whether this platform gives kernel software receive stamps on loopback
// (Linux does; qemu-user does not pass SO_TIMESTAMPING's control messages
// through). Found once, by sending a few datagrams to ourselves.
bool kernel_rx_stamps_on_loopback();

std::uint64_t counter(const CounterArray& c, net::Counter which);

}  // namespace seamtrack::firmware::test
