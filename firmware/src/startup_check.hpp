// seamtrackd --check: open everything start-up opens, then close it again.
//
// After load_daemon_config() has validated the file key by key, check_startup()
// does what Daemon's constructor and start() do with the outside world, in
// the same order, and names the config key each step comes from:
//   network.interface   the interface exists (if_nametoindex)
//   network.bind_address, network.port   a UDP socket binds there (the port free)
//   camera.*            the backend opens: the sim scenario, every replay image
//                       (readable, grey, full frame, one bit depth), the Aravis device
//   realtime.*_cpu      each pinned CPU exists and this process may run on it
//   realtime.*_priority SCHED_FIFO at that priority is granted
//   realtime.lock_memory  mlockall is granted
// A step that start-up treats as fatal (everything under network and camera;
// the realtime steps under policy: fatal) is an error; the realtime steps
// under policy: warn are warnings, as at start-up. Start-up only (threads, sockets, allocations).
#pragma once

#include <string>
#include <vector>

#include "seamtrack/firmware/daemon_config.hpp"

namespace seamtrack::firmware {

struct StartupCheck {
  std::vector<std::string> errors;    // "file: key: reason"
  std::vector<std::string> warnings;  // "file: key: reason"
  std::vector<std::string> opened;    // what was opened, for the OK line
  bool ok() const { return errors.empty(); }
};

StartupCheck check_startup(const DaemonConfig& config);

}  // namespace seamtrack::firmware
