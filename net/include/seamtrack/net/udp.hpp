// UDP endpoint for the sensor link (IPv4).
//
// Binds to an address and port (port 0: the kernel picks one; read it back
// with port()) and, when an interface is named, to that interface with
// SO_BINDTODEVICE, so that the same datagram arriving on any other NIC is not
// delivered. Each received datagram carries its kernel receive timestamp
// (SO_TIMESTAMPING: software, or hardware where the NIC stamps), converted to
// the endpoint's sensor clock (CLOCK_MONOTONIC unless told otherwise), its
// source address, the interface it came in on (IP_PKTINFO) and whether that
// source is on the allowlist.
//
// receive() blocks in one recvmmsg(MSG_WAITFORONE) until at least one datagram
// is there and then returns every queued one up to the batch size: event
// driven, one system call per burst. It does not allocate: the caller owns the
// RxDatagram array, the endpoint owns preallocated message headers for up to
// kMaxBatch datagrams. shutdown() wakes a blocked receive() from any thread.
//
// Thread safety: one thread may call receive() while any threads call
// send_to() (the kernel serialises datagram sends) and shutdown().
#pragma once

#include <netinet/in.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "seamtrack/core/time.hpp"
#include "seamtrack/net/protocol.hpp"

namespace seamtrack::net {

// An IPv4 address and port, both in host byte order.
struct SocketAddress {
  std::uint32_t ip = 0;
  std::uint16_t port = 0;
  bool operator==(const SocketAddress&) const = default;
  std::string to_string() const;
  sockaddr_in to_sockaddr() const;
  static SocketAddress from_sockaddr(const sockaddr_in& sa);
};
// "a.b.c.d" (dotted quad only) and "a.b.c.d:port".
std::optional<std::uint32_t> parse_ipv4(std::string_view text);
std::optional<SocketAddress> parse_socket_address(std::string_view text);

enum class TimestampMode : std::uint8_t {
  kNone = 0,      // user-space clock read after the receive
  kSoftware = 1,  // kernel software receive stamps
  kHardware = 2,  // NIC hardware stamps (the sensor clock must be the PTP time base, CLOCK_TAI)
};

struct UdpOptions {
  std::string interface;  // SO_BINDTODEVICE when not empty
  std::string bind_address = "0.0.0.0";
  std::uint16_t port = 0;
  TimestampMode timestamps = TimestampMode::kSoftware;
  int sensor_clock = 1;                  // clockid_t: CLOCK_MONOTONIC (1) or CLOCK_TAI (11)
  int receive_buffer_bytes = 0;          // SO_RCVBUF when > 0
  std::vector<std::uint32_t> allowlist;  // source addresses accepted; empty: all
  // When SO_BINDTODEVICE is refused (no CAP_NET_RAW), open() fails unless
  // this is set; the endpoint then filters on the arrival interface itself.
  bool allow_unbound_device = false;
};

inline constexpr std::size_t kRxBufferSize = 2048;  // > kMaxDatagramSize, so oversize is seen
inline constexpr std::size_t kMaxBatch = 32;

struct RxDatagram {
  std::array<std::uint8_t, kRxBufferSize> data{};
  std::size_t size = 0;    // bytes received (at most kRxBufferSize)
  bool truncated = false;  // the datagram was larger than the buffer
  SocketAddress source;
  int ifindex = 0;           // arrival interface (0 if unknown)
  bool allowed = true;       // source on the allowlist
  bool on_interface = true;  // arrived on the configured interface (or none configured)
  Nanos t_rx_ns = 0;         // sensor clock
  TimestampSource t_rx_source = TimestampSource::kUser;
  Nanos t_rx_hw_raw_ns = 0;  // raw NIC stamp (0 if none)
  std::span<const std::uint8_t> bytes() const { return {data.data(), size}; }
};

class UdpEndpoint {
 public:
  // Opens and binds; nullptr with *error set (naming the step and errno text).
  static std::unique_ptr<UdpEndpoint> open(const UdpOptions& options, std::string* error);
  ~UdpEndpoint();
  UdpEndpoint(const UdpEndpoint&) = delete;
  UdpEndpoint& operator=(const UdpEndpoint&) = delete;

  SocketAddress local_address() const { return local_; }
  std::uint16_t port() const { return local_.port; }
  bool bound_to_device() const { return bound_to_device_; }
  // The best stamp this socket was set up for (what results will carry).
  TimestampSource timestamp_source() const { return ts_source_; }
  // Warnings from open() (e.g. hardware stamps refused; software used).
  const std::vector<std::string>& warnings() const { return warnings_; }

  // Blocks for at least one datagram; fills batch[0..n). Returns n > 0, 0
  // after shutdown(), -1 on a socket error (errno kept).
  int receive(std::span<RxDatagram> batch);
  // As receive() but returns 0 after timeout_ns with nothing received
  // (for clients such as `seamtrack probe`; the daemon uses receive()).
  int receive_for(std::span<RxDatagram> batch, Nanos timeout_ns);

  // Sends one datagram; false on error (errno kept).
  bool send_to(const SocketAddress& to, std::span<const std::uint8_t> bytes);

  void shutdown();
  bool is_shut_down() const;
  int fd() const { return fd_; }

 private:
  UdpEndpoint() = default;
  int receive_impl(std::span<RxDatagram> batch, int flags);
  int fd_ = -1;
  SocketAddress local_;
  bool bound_to_device_ = false;
  int want_ifindex_ = 0;
  int sensor_clock_ = 1;
  TimestampMode mode_ = TimestampMode::kSoftware;
  TimestampSource ts_source_ = TimestampSource::kUser;
  std::vector<std::uint32_t> allowlist_;
  std::vector<std::string> warnings_;
  struct Slots;
  std::unique_ptr<Slots> slots_;
  std::atomic_bool shut_{false};
};

// Reads the given clock (ns); the one clock helper the runtime shares.
Nanos clock_now_ns(int clock_id);

}  // namespace seamtrack::net
