// The live view (firmware/doc/live-view.md): seamtrackd's HTTP server
// (cpp-httplib) with the page `/`, /api/status, /api/frame.png,
// /api/profile.json, /metrics (Prometheus text format 0.0.4) and, with the
// token of http.token_file, POST /api/settings and POST /api/recorder/dump.
//
// It reads the daemon: the latest frame through the daemon's triple
// buffer (the vision thread never waits for it), counters and histograms
// through relaxed atomics; settings go to the readout thread through
// Daemon::apply_settings() (a lock-free queue, applied between frames). Its threads (a listener and
// a small pool) are created by start() with the caller's scheduling, so start it from a
// normal-priority thread; it takes no lock the daemon's threads take.
#pragma once

#include <memory>
#include <string>

#include "seamtrack/firmware/daemon.hpp"

namespace seamtrack::firmware {

class LiveView {
 public:
  // `http` gives the address (check_http_address() has passed). Throws
  // std::runtime_error naming the address when it cannot listen there.
  LiveView(Daemon& daemon, const HttpConfig& http);
  ~LiveView();
  LiveView(const LiveView&) = delete;
  LiveView& operator=(const LiveView&) = delete;

  void start();
  void stop();  // idempotent
  // The port it listens on (the configured one, or the one port 0 got).
  int port() const;

  // The responses, for tests without a socket.
  std::string status_json() const;
  std::string profile_json() const;
  std::string metrics_text() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace seamtrack::firmware
