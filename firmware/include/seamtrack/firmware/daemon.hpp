// seamtrackd's core: trigger -> acquisition -> vision -> result
// (docs/conventions.md ("Time", "What the daemon promises") and firmware/README.md ("Threads and
// the trigger path")), as a class so that tests and benchmarks run the real daemon in-process over
// loopback.
//
// Threads (each created by start(), joined by stop()):
//  - trigger (SCHED_FIFO trigger_priority, trigger_cpu): blocks in one
//    recvmmsg; validates and counts every datagram; starts the acquisition of
//    a valid TRIGGER at once when the camera is idle and a frame buffer is
//    free, else answers BUSY at once; hands CONFIG to the readout thread and
//    STATUS / HELLO to the service thread.
//  - readout (SCHED_FIFO worker_priority, worker_cpu): waits for the frame,
//    applies CONFIG and presets between frames (and sends CONFIG_ACK naming
//    the first frame they apply to), frees the camera for the next trigger.
//  - vision (SCHED_FIFO worker_priority - 10, worker_cpu): runs the vision
//    pipeline, turns the seam column into t_seam, sends the RESULT.
//  - service (normal priority): STATUS_REPLY with the latency summary,
//    CAPABILITIES.
// Hand-offs are bounded SPSC queues of frame-buffer indices; frame buffers
// and pipelines for every joint type and stripe method are allocated before
// start() returns; the pipelines share one triangulation table (the sensor's
// full frame), built once in the constructor. On the trigger -> result path nothing allocates, no
// thread waits for a lock another thread holds, and nothing logs.
//
// Every valid TRIGGER gets exactly one RESULT; every dropped datagram raises
// exactly one counter (net::Counter). Thread safety: start(), stop() and the
// destructor from one controlling thread; counters() from any thread.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "seamtrack/firmware/camera.hpp"
#include "seamtrack/firmware/daemon_config.hpp"
#include "seamtrack/firmware/snapshot.hpp"
#include "seamtrack/net/protocol.hpp"
#include "seamtrack/net/udp.hpp"

namespace seamtrack::firmware {

class Recorder;

inline constexpr std::uint8_t kFirmwareMajor = 0;
inline constexpr std::uint8_t kFirmwareMinor = 1;
inline constexpr std::uint8_t kFirmwarePatch = 0;

// The camera the config asks for (sim, replay or aravis). Throws
// std::runtime_error or ConfigError naming what is wrong.
std::unique_ptr<Camera> make_camera(const DaemonConfig& config);

using CounterArray = std::array<std::uint64_t, net::kCounterSlots>;

class Daemon {
 public:
  // Opens the socket and builds everything; throws std::runtime_error with
  // the reason (socket, camera, pipeline). `camera` null: make_camera(config).
  explicit Daemon(const DaemonConfig& config, std::unique_ptr<Camera> camera = nullptr);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Starts the threads. A real-time set-up failure is a warning (see
  // warnings()) or, with realtime.policy fatal, std::runtime_error.
  void start();
  // Stops receiving, answers every trigger already accepted, joins. Idempotent.
  void stop();

  net::SocketAddress local_address() const;
  CounterArray counters() const;
  // One "name value" line per counter.
  std::string counters_report() const;
  std::vector<std::string> warnings() const;
  // "memory at start: locked X MiB, resident Y MiB" (after start(); STATUS
  // carries the same figures in KiB as memory_locked_kib / memory_resident_kib).
  std::string memory_report() const;
  // Per-stage durations (receive -> start, start -> acquired, -> vision,
  // vision, -> sent, start -> sent) over the last 1024 frames: p50 / p99 /
  // max in us, one line per stage.
  std::string stage_report() const;
  const DaemonConfig& config() const;
  // Pipelines (one per joint type and stripe method) and the distinct
  // triangulation tables they hold (1: all share one).
  std::size_t pipeline_count() const;
  std::size_t triangulation_table_count() const;

  // The live view's side (firmware/src/live_view.cpp), any thread. The
  // vision thread's latest frame: null unless config().http.enabled; its
  // reader side (update(), front()) one thread at a time.
  TripleBuffer<LiveSnapshot>* live_snapshots() const;
  // rx -> acquisition start and acquisition start -> RESULT sent, every frame.
  const LatencyHistogram& rx_start_histogram() const;
  const LatencyHistogram& start_sent_histogram() const;
  // STATUS's latency summary (the last 1024 frames), ns.
  struct LatencySummary {
    std::uint32_t window = 0;
    std::int64_t rx_to_start_p50 = 0, rx_to_start_p99 = 0, rx_to_start_max = 0;
    std::int64_t rx_to_tx_p50 = 0, rx_to_tx_p99 = 0, rx_to_tx_max = 0;
  };
  LatencySummary latency_summary() const;
  // RESULTs sent with this status.
  std::uint64_t results_with_status(net::ResultStatus s) const;
  bool camera_busy() const;
  std::uint64_t frames_started() const;

  // The recorder (firmware/doc/live-view.md, "The recorder"): null unless
  // config().recorder.frames > 0.
  Recorder* recorder() const;
  // The live view's settings (firmware/doc/live-view.md, "Settings"): `c`
  // is checked as a CONFIG datagram is (the same refusals) and applied by
  // the readout thread between frames; the outcome as its CONFIG_ACK would
  // carry it (first_frame: the first frame with the new values). Waits up to
  // `timeout_ns` for the readout thread. One caller at a time, after start().
  struct SettingsOutcome {
    net::ConfigStatus status = net::ConfigStatus::kApplied;
    std::uint64_t first_frame = 0;
    std::string reason;
  };
  SettingsOutcome apply_settings(const net::Config& c, Nanos timeout_ns);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace seamtrack::firmware
