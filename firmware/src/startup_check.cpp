#include "startup_check.hpp"

#include <arpa/inet.h>
#include <net/if.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <exception>
#include <thread>

#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/firmware/realtime.hpp"

namespace seamtrack::firmware {

namespace {

// Binds a UDP socket to address:port as the daemon's endpoint would (an
// errno text on failure, empty on success).
// A refused SO_BINDTODEVICE goes to *device_warning when allow_unbound
// (the endpoint then runs unbound, as at start-up).
std::string try_bind(const std::string& address, std::uint16_t port, const std::string& device,
                     bool allow_unbound, std::string* device_warning) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return std::string("socket: ") + std::strerror(errno);
  std::string why;
  if (!device.empty() && ::setsockopt(fd, SOL_SOCKET, SO_BINDTODEVICE, device.c_str(),
                                      static_cast<socklen_t>(device.size())) != 0) {
    const std::string text = "SO_BINDTODEVICE " + device + ": " + std::strerror(errno) +
                             (errno == EPERM ? " (needs CAP_NET_RAW)" : "");
    if (allow_unbound)
      *device_warning = text;
    else
      why = text;
  }
  if (why.empty()) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    if (::inet_pton(AF_INET, address.c_str(), &a.sin_addr) != 1) {
      why = "not an IPv4 address";
    } else if (::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
      why = std::strerror(errno);
      if (errno == EADDRINUSE) why += " (another seamtrackd, or another program, has the port)";
      if (errno == EADDRNOTAVAIL) why += " (not an address of this machine)";
    }
  }
  ::close(fd);
  return why;
}

}  // namespace

StartupCheck check_startup(const DaemonConfig& c) {
  StartupCheck out;
  const std::string& file = c.source;
  auto error = [&](const std::string& key, const std::string& reason) {
    out.errors.push_back(file + ": " + key + ": " + reason);
  };
  auto warning = [&](const std::string& key, const std::string& reason) {
    out.warnings.push_back(file + ": " + key + ": " + reason + " (start-up warns and goes on)");
  };

  // ---- network ----
  bool interface_ok = true;
  if (!c.udp.interface.empty()) {
    if (::if_nametoindex(c.udp.interface.c_str()) == 0) {
      interface_ok = false;
      error("network.interface", "no network interface '" + c.udp.interface +
                                     "' on this machine (`ip link` lists them)");
    } else {
      out.opened.push_back("interface " + c.udp.interface);
    }
  }
  if (interface_ok) {
    std::string device_warning;
    const std::string why = try_bind(c.udp.bind_address, c.udp.port, c.udp.interface,
                                     c.udp.allow_unbound_device, &device_warning);
    if (!device_warning.empty()) warning("network.interface", device_warning);
    if (why.starts_with("SO_BINDTODEVICE")) {
      error("network.interface", why);
    } else if (!why.empty()) {
      const bool address = why.find("not an address") != std::string::npos;
      error(address ? "network.bind_address" : "network.port",
            "cannot bind " + c.udp.bind_address + ":" + std::to_string(c.udp.port) + ": " + why);
    } else {
      out.opened.push_back("UDP " + c.udp.bind_address + ":" + std::to_string(c.udp.port));
    }
  }

  // ---- camera ----
  const char* camera_key = c.backend == net::CameraBackend::kReplay   ? "camera.replay.folder"
                           : c.backend == net::CameraBackend::kAravis ? "camera.aravis.device"
                                                                      : "camera.sim";
  try {
    const std::unique_ptr<Camera> cam = make_camera(c);
    out.opened.push_back(std::string("camera ") + std::string(net::to_string(c.backend)));
  } catch (const std::exception& e) {
    error(camera_key, e.what());
  }

  // ---- realtime ----
  const RealtimeConfig& rt = c.realtime;
  if (rt.policy != RealtimePolicy::kOff) {
    const bool fatal = rt.policy == RealtimePolicy::kFatal;
    auto report = [&](const std::string& key, const std::string& reason) {
      if (fatal)
        error(key, reason + " (policy: fatal)");
      else
        warning(key, reason);
    };
    cpu_set_t allowed;
    CPU_ZERO(&allowed);
    sched_getaffinity(0, sizeof allowed, &allowed);
    const long configured = ::sysconf(_SC_NPROCESSORS_CONF);
    for (const auto& [key, cpu] :
         {std::pair<const char*, int>{"realtime.trigger_cpu", rt.trigger_cpu},
          {"realtime.worker_cpu", rt.worker_cpu},
          {"realtime.readout_cpu", rt.readout_cpu}}) {
      if (cpu < 0) continue;
      if (cpu >= configured) {
        report(key, "CPU " + std::to_string(cpu) + " does not exist (this machine has CPUs 0.." +
                        std::to_string(configured - 1) + ")");
      } else if (!CPU_ISSET(cpu, &allowed)) {
        report(key, "CPU " + std::to_string(cpu) +
                        " is outside this process's affinity mask (isolcpus, cgroup or systemd "
                        "CPUAffinity)");
      }
    }
    // SCHED_FIFO, on a thread of its own (this one keeps its policy).
    for (const auto& [key, prio] :
         {std::pair<const char*, int>{"realtime.trigger_priority", rt.trigger_priority},
          {"realtime.worker_priority", rt.worker_priority}}) {
      std::string why;
      const int priority = prio;  // clang 14 lets a lambda capture no structured binding
      std::thread([&why, priority] {
        if (!set_thread_fifo(priority, &why)) return;
      }).join();
      if (!why.empty()) report(key, why);
    }
    if (rt.lock_memory) {
      std::string why;
      if (lock_all_memory(&why))
        ::munlockall();
      else
        report("realtime.lock_memory", why);
    }
  }
  return out;
}

}  // namespace seamtrack::firmware
