// UDP endpoint: socket set-up (bind, SO_BINDTODEVICE, SO_TIMESTAMPING,
// IP_PKTINFO) and the batch receive that reads kernel stamps from the cmsgs.
#include "seamtrack/net/udp.hpp"

#include <arpa/inet.h>
#include <linux/errqueue.h>
#include <linux/net_tstamp.h>
#include <linux/sockios.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>

namespace seamtrack::net {

namespace {

std::string errno_text(const char* what) {
  return std::string(what) + ": " + std::strerror(errno);
}

Nanos to_ns(const timespec& ts) {
  return static_cast<Nanos>(ts.tv_sec) * kNanosPerSecond + static_cast<Nanos>(ts.tv_nsec);
}

// Control buffer big enough for SCM_TIMESTAMPING + IP_PKTINFO (+ slack).
constexpr std::size_t kControlSize = 256;

}  // namespace

Nanos clock_now_ns(int clock_id) {
  timespec ts{};
  clock_gettime(static_cast<clockid_t>(clock_id), &ts);
  return to_ns(ts);
}

// ---- addresses ----

std::string SocketAddress::to_string() const {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%u.%u.%u.%u:%u", (ip >> 24) & 0xFF, (ip >> 16) & 0xFF,
                (ip >> 8) & 0xFF, ip & 0xFF, port);
  return buf;
}

sockaddr_in SocketAddress::to_sockaddr() const {
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(port);
  sa.sin_addr.s_addr = htonl(ip);
  return sa;
}

SocketAddress SocketAddress::from_sockaddr(const sockaddr_in& sa) {
  return SocketAddress{ntohl(sa.sin_addr.s_addr), ntohs(sa.sin_port)};
}

std::optional<std::uint32_t> parse_ipv4(std::string_view text) {
  std::uint32_t ip = 0;
  const char* p = text.data();
  const char* end = text.data() + text.size();
  for (int i = 0; i < 4; ++i) {
    unsigned octet = 0;
    auto [next, ec] = std::from_chars(p, end, octet);
    if (ec != std::errc() || next == p || octet > 255 || next - p > 3) return std::nullopt;
    ip = (ip << 8) | octet;
    p = next;
    if (i < 3) {
      if (p == end || *p != '.') return std::nullopt;
      ++p;
    }
  }
  if (p != end) return std::nullopt;
  return ip;
}

std::optional<SocketAddress> parse_socket_address(std::string_view text) {
  const auto colon = text.rfind(':');
  if (colon == std::string_view::npos) return std::nullopt;
  std::string_view host = text.substr(0, colon);
  if (host == "localhost") host = "127.0.0.1";
  const auto ip = parse_ipv4(host);
  if (!ip) return std::nullopt;
  const std::string_view port_text = text.substr(colon + 1);
  unsigned port = 0;
  auto [next, ec] = std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (ec != std::errc() || next != port_text.data() + port_text.size() || port_text.empty() ||
      port > 65535) {
    return std::nullopt;
  }
  return SocketAddress{*ip, static_cast<std::uint16_t>(port)};
}

// ---- endpoint ----

struct UdpEndpoint::Slots {
  std::array<mmsghdr, kMaxBatch> msgs{};
  std::array<iovec, kMaxBatch> iov{};
  std::array<sockaddr_in, kMaxBatch> names{};
  alignas(cmsghdr) std::array<std::array<std::uint8_t, kControlSize>, kMaxBatch> control{};
};

std::unique_ptr<UdpEndpoint> UdpEndpoint::open(const UdpOptions& o, std::string* error) {
  std::unique_ptr<UdpEndpoint> ep(new UdpEndpoint());
  ep->slots_ = std::make_unique<Slots>();
  ep->allowlist_ = o.allowlist;
  ep->sensor_clock_ = o.sensor_clock;
  ep->mode_ = o.timestamps;
  auto fail = [&](std::string msg) -> std::unique_ptr<UdpEndpoint> {
    if (error != nullptr) *error = std::move(msg);
    return nullptr;
  };

  const auto bind_ip = parse_ipv4(o.bind_address);
  if (!bind_ip) return fail("bind address '" + o.bind_address + "' is not an IPv4 address");

  ep->fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (ep->fd_ < 0) return fail(errno_text("socket"));
  const int one = 1;
  if (setsockopt(ep->fd_, IPPROTO_IP, IP_PKTINFO, &one, sizeof one) != 0) {
    return fail(errno_text("setsockopt(IP_PKTINFO)"));
  }
  if (o.receive_buffer_bytes > 0 &&
      setsockopt(ep->fd_, SOL_SOCKET, SO_RCVBUF, &o.receive_buffer_bytes,
                 sizeof o.receive_buffer_bytes) != 0) {
    return fail(errno_text("setsockopt(SO_RCVBUF)"));
  }

  if (!o.interface.empty()) {
    ep->want_ifindex_ = static_cast<int>(if_nametoindex(o.interface.c_str()));
    if (ep->want_ifindex_ == 0) return fail("interface '" + o.interface + "' does not exist");
    if (setsockopt(ep->fd_, SOL_SOCKET, SO_BINDTODEVICE, o.interface.c_str(),
                   static_cast<socklen_t>(o.interface.size())) == 0) {
      ep->bound_to_device_ = true;
    } else if (o.allow_unbound_device) {
      ep->warnings_.push_back(errno_text(("SO_BINDTODEVICE " + o.interface).c_str()) +
                              "; filtering on the arrival interface instead");
    } else {
      return fail(errno_text(("SO_BINDTODEVICE " + o.interface).c_str()));
    }
  }

  if (o.timestamps != TimestampMode::kNone) {
    int flags = SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE;
    if (o.timestamps == TimestampMode::kHardware) {
      flags |= SOF_TIMESTAMPING_RX_HARDWARE | SOF_TIMESTAMPING_RAW_HARDWARE;
      // The NIC must be told to stamp received packets (needs CAP_NET_ADMIN).
      bool hw_ok = false;
      if (!o.interface.empty()) {
        hwtstamp_config cfg{};
        cfg.tx_type = HWTSTAMP_TX_OFF;
        cfg.rx_filter = HWTSTAMP_FILTER_ALL;
        ifreq ifr{};
        std::strncpy(ifr.ifr_name, o.interface.c_str(), IFNAMSIZ - 1);
        ifr.ifr_data = reinterpret_cast<char*>(&cfg);
        hw_ok = ioctl(ep->fd_, SIOCSHWTSTAMP, &ifr) == 0;
        if (!hw_ok) {
          ep->warnings_.push_back(errno_text(("SIOCSHWTSTAMP " + o.interface).c_str()) +
                                  "; using software receive stamps");
        }
      } else {
        ep->warnings_.push_back("hardware stamps need a named interface; using software stamps");
      }
      ep->ts_source_ = hw_ok ? TimestampSource::kHardware : TimestampSource::kKernelSoftware;
    } else {
      ep->ts_source_ = TimestampSource::kKernelSoftware;
    }
    if (setsockopt(ep->fd_, SOL_SOCKET, SO_TIMESTAMPING, &flags, sizeof flags) != 0) {
      if (errno != ENOPROTOOPT) return fail(errno_text("setsockopt(SO_TIMESTAMPING)"));
      // No kernel receive stamps in this environment (qemu-user, the aarch64
      // test run, does not emulate SO_TIMESTAMPING): the user-space clock read
      // after the receive, said once, as for the hardware fallback.
      ep->warnings_.push_back(errno_text("setsockopt(SO_TIMESTAMPING)") +
                              "; using user-space receive stamps");
      ep->ts_source_ = TimestampSource::kUser;
    }
  }

  SocketAddress want{*bind_ip, o.port};
  const sockaddr_in sa = want.to_sockaddr();
  if (::bind(ep->fd_, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) != 0) {
    return fail(errno_text(("bind " + want.to_string()).c_str()));
  }
  sockaddr_in bound{};
  socklen_t len = sizeof bound;
  if (getsockname(ep->fd_, reinterpret_cast<sockaddr*>(&bound), &len) != 0) {
    return fail(errno_text("getsockname"));
  }
  ep->local_ = SocketAddress::from_sockaddr(bound);

  Slots& s = *ep->slots_;
  for (std::size_t i = 0; i < kMaxBatch; ++i) {
    s.msgs[i].msg_hdr.msg_name = &s.names[i];
    s.msgs[i].msg_hdr.msg_iov = &s.iov[i];
    s.msgs[i].msg_hdr.msg_iovlen = 1;
  }
  return ep;
}

UdpEndpoint::~UdpEndpoint() {
  if (fd_ >= 0) ::close(fd_);
}

void UdpEndpoint::shutdown() {
  shut_.store(true);
  // On Linux, shutdown(SHUT_RD) on a UDP socket wakes a blocked receiver
  // (which then reads 0 bytes) even though it reports ENOTCONN.
  ::shutdown(fd_, SHUT_RD);
}

bool UdpEndpoint::is_shut_down() const {
  return shut_.load();
}

int UdpEndpoint::receive(std::span<RxDatagram> batch) {
  return receive_impl(batch, MSG_WAITFORONE);
}

int UdpEndpoint::receive_for(std::span<RxDatagram> batch, Nanos timeout_ns) {
  pollfd p{fd_, POLLIN, 0};
  const int timeout_ms = static_cast<int>((timeout_ns + kNanosPerMilli - 1) / kNanosPerMilli);
  const int r = ::poll(&p, 1, timeout_ms);
  if (r < 0) return errno == EINTR ? 0 : -1;
  if (r == 0) return 0;
  return receive_impl(batch, MSG_DONTWAIT);
}

int UdpEndpoint::receive_impl(std::span<RxDatagram> batch, int flags) {
  if (shut_.load()) return 0;
  Slots& s = *slots_;
  const unsigned n = static_cast<unsigned>(std::min(batch.size(), kMaxBatch));
  if (n == 0) return 0;
  for (unsigned i = 0; i < n; ++i) {
    s.iov[i].iov_base = batch[i].data.data();
    s.iov[i].iov_len = batch[i].data.size();
    msghdr& h = s.msgs[i].msg_hdr;
    h.msg_namelen = sizeof(sockaddr_in);
    h.msg_control = s.control[i].data();
    h.msg_controllen = kControlSize;
    h.msg_flags = 0;
  }
  int got = 0;
  do {
    got = ::recvmmsg(fd_, s.msgs.data(), n, flags, nullptr);
  } while (got < 0 && errno == EINTR && !shut_.load());
  if (got < 0) return (errno == EAGAIN || errno == EWOULDBLOCK || shut_.load()) ? 0 : -1;
  if (shut_.load()) return 0;
  // Offset from the kernel's CLOCK_REALTIME stamps to the sensor clock, read
  // once per batch (two vDSO calls).
  const Nanos real_now = clock_now_ns(CLOCK_REALTIME);
  const Nanos sensor_now = clock_now_ns(sensor_clock_);
  const Nanos real_to_sensor = sensor_now - real_now;
  int out = 0;
  for (int i = 0; i < got; ++i) {
    const msghdr& h = s.msgs[static_cast<std::size_t>(i)].msg_hdr;
    const unsigned len = s.msgs[static_cast<std::size_t>(i)].msg_len;
    if (len == 0 && h.msg_namelen == 0) continue;  // shutdown wake-up
    RxDatagram& d = batch[static_cast<std::size_t>(i)];
    d.size = std::min<std::size_t>(len, d.data.size());
    d.truncated = (h.msg_flags & MSG_TRUNC) != 0;
    d.source = SocketAddress::from_sockaddr(s.names[static_cast<std::size_t>(i)]);
    d.ifindex = 0;
    d.t_rx_ns = sensor_now;
    d.t_rx_source = TimestampSource::kUser;
    d.t_rx_hw_raw_ns = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&h); c != nullptr;
         c = CMSG_NXTHDR(const_cast<msghdr*>(&h), c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPING) {
        scm_timestamping ts{};
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        const Nanos sw = to_ns(ts.ts[0]);
        const Nanos hw = to_ns(ts.ts[2]);
        d.t_rx_hw_raw_ns = hw;
        if (mode_ == TimestampMode::kHardware && hw != 0) {
          d.t_rx_ns = hw;  // PHC time: the PTP time base the sensor clock follows
          d.t_rx_source = TimestampSource::kHardware;
        } else if (sw != 0) {
          d.t_rx_ns = sw + real_to_sensor;
          d.t_rx_source = TimestampSource::kKernelSoftware;
        }
      } else if (c->cmsg_level == IPPROTO_IP && c->cmsg_type == IP_PKTINFO) {
        in_pktinfo pi{};
        std::memcpy(&pi, CMSG_DATA(c), sizeof pi);
        d.ifindex = pi.ipi_ifindex;
      }
    }
    d.allowed = allowlist_.empty() ||
                std::find(allowlist_.begin(), allowlist_.end(), d.source.ip) != allowlist_.end();
    d.on_interface = want_ifindex_ == 0 || d.ifindex == want_ifindex_;
    ++out;
  }
  return out;
}

bool UdpEndpoint::send_to(const SocketAddress& to, std::span<const std::uint8_t> bytes) {
  const sockaddr_in sa = to.to_sockaddr();
  ssize_t r = 0;
  do {
    r = ::sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&sa),
                 sizeof sa);
  } while (r < 0 && errno == EINTR);
  return r == static_cast<ssize_t>(bytes.size());
}

}  // namespace seamtrack::net
