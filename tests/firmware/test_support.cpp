#include "test_support.hpp"

#include <chrono>
#include <stdexcept>
#include <thread>

namespace seamtrack::firmware::test {

std::string sensor_yaml_path() {
  return std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml";
}

DaemonConfig config_from_yaml(const std::string& yaml) {
  std::string text = yaml;
  if (text.find("sensor_model:") == std::string::npos)
    text = "sensor_model: " + sensor_yaml_path() + "\n" + text;
  return parse_daemon_config(ConfigNode::parse(text, "test.yaml"), SEAMTRACK_SOURCE_DIR);
}

Client::Client(std::uint32_t ip, std::uint32_t target_ip, std::uint16_t target_port)
    : batch_(4), target_{target_ip, target_port} {
  net::UdpOptions o;
  o.bind_address = net::SocketAddress{ip, 0}.to_string();
  o.bind_address.resize(o.bind_address.find(':'));
  o.receive_buffer_bytes = 4 << 20;
  std::string err;
  ep_ = net::UdpEndpoint::open(o, &err);
  if (!ep_) throw std::runtime_error("test client: " + err);
}

bool kernel_rx_stamps_on_loopback() {
  static const bool available = [] {
    // The kernel turns receive stamping on lazily (deferred work after the
    // first stamping socket): keep asking for up to a second.
    constexpr int kTries = 100;
    constexpr auto kPause = std::chrono::milliseconds(10);
    Client rx;
    Client tx(kLoopback, kLoopback, rx.local().port);
    for (int i = 0; i < kTries; ++i) {
      if (i > 0) std::this_thread::sleep_for(kPause);
      if (!tx.send(static_cast<std::uint32_t>(i), net::StatusRequest{})) return false;
      if (rx.receive<net::StatusRequest>(nullptr, kReplyTimeoutNs) &&
          rx.last_rx_source() == net::TimestampSource::kKernelSoftware) {
        return true;
      }
    }
    return false;
  }();
  return available;
}

bool Client::send_bytes(const std::vector<std::uint8_t>& b) {
  return ep_->send_to(target_, b);
}

bool Client::trigger(std::uint32_t seq, std::int64_t t_send_ns, std::uint16_t preset) {
  net::Trigger t;
  t.t_send_ns = t_send_ns;
  t.preset_id = preset;
  return send(seq, t);
}

bool Client::silent(Nanos timeout) {
  return ep_->receive_for(std::span<net::RxDatagram>(batch_.data(), 1), timeout) == 0;
}

std::uint64_t counter(const CounterArray& c, net::Counter which) {
  return c[static_cast<std::size_t>(which)];
}

}  // namespace seamtrack::firmware::test
