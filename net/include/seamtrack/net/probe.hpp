// A robot-side trigger client: sends TRIGGERs to a sensor at a fixed rate,
// collects the RESULTs, and reports loss and latency from the results' own
// timestamps. Used by `seamtrack probe`, the firmware tests and the latency
// benchmark.
//
// The robot clock is CLOCK_MONOTONIC plus `robot_clock_offset_ns` (a
// deliberate offset, so that nothing can mix the two clocks unnoticed):
// t_send and the round trip are on it; the sensor-side figures are offsets
// on the sensor clock (t_start - t_rx, t_seam - t_rx, t_tx - t_rx).
//
// run_probe() owns one socket and two threads (sender: this thread, paced
// with absolute sleeps; receiver: blocking receive); it allocates its
// sample table before the first trigger. Thread safe: independent calls are
// independent.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "seamtrack/core/time.hpp"
#include "seamtrack/net/protocol.hpp"
#include "seamtrack/net/udp.hpp"

namespace seamtrack::net {

struct ProbeOptions {
  SocketAddress target;
  std::string bind_address = "0.0.0.0";
  double rate_hz = 250.0;
  std::uint64_t count = 1000;
  std::uint32_t first_seq = 0xFFFFFF00u;     // near the wrap on purpose
  Nanos drain_timeout_ns = kNanosPerSecond;  // wait this long for the last results
  Nanos robot_clock_offset_ns = 1'000'000 * kNanosPerSecond;
  std::uint16_t preset_id = 0;
  // > 0: sender and receiver run SCHED_FIFO at this priority, as a robot
  // controller's cycle would (a late SCHED_OTHER sender catches up in bursts,
  // and a burst meets a busy camera). Fails the probe when refused.
  int realtime_priority = 0;
  // >= 0: the sender thread runs on this CPU only. On loopback the sender's
  // CPU also runs the kernel's receive path for the trigger (where the
  // receive timestamp is taken and the daemon's trigger thread is woken),
  // the part a NIC interrupt plays on a sensor computer: pinning the sender
  // to the trigger thread's CPU measures the daemon as it runs with the
  // NIC's interrupt steered to that CPU (firmware/README.md).
  int sender_cpu = -1;
};

struct ProbeSample {
  bool answered = false;
  std::uint8_t status = 0;
  std::uint64_t frame = 0;
  std::int64_t start_offset_ns = 0;
  std::int64_t seam_offset_ns = 0;
  std::int64_t rx_to_tx_ns = 0;
  std::int64_t round_trip_ns = 0;  // robot receive - t_send
  Nanos t_rx_ns = 0;
};

struct Percentiles {
  std::size_t n = 0;
  std::int64_t p50 = 0, p99 = 0, p999 = 0, max = 0;
};
// Nearest-rank percentiles of the values (empty -> n = 0).
Percentiles percentiles(std::vector<std::int64_t> values);

struct ProbeReport {
  std::uint64_t sent = 0;
  std::uint64_t answered = 0;
  std::uint64_t lost = 0;        // sent and never answered
  std::uint64_t duplicates = 0;  // more than one RESULT for a seq
  std::uint64_t unexpected = 0;  // RESULTs for a seq never sent, undecodable datagrams
  std::uint64_t send_errors = 0;
  // VERSION_REFUSED answers: the sensor speaks another major version
  // (sensor_major.sensor_minor); nothing else will be answered.
  std::uint64_t version_refused = 0;
  std::uint8_t sensor_major = 0;
  std::uint8_t sensor_minor = 0;
  std::uint64_t by_status[256] = {};
  std::vector<ProbeSample> samples;  // index = trigger number (0..count-1)
  Nanos duration_ns = 0;
  // Percentiles over the answered triggers whose status is ok (start and
  // seam offsets need an acquisition) or all answered (tx, round trip).
  Percentiles start_offset() const;
  Percentiles seam_offset() const;
  Percentiles rx_to_tx() const;
  Percentiles round_trip() const;
  // Answers whose status is an error (is_error_status): the sensor ran and failed.
  std::uint64_t errors() const;
};

// An error RESULT: error, camera_error, camera_timeout, bad_preset,
// shutting_down or a status this build does not know. Not errors: ok,
// no_line, no_seam, low_quality (what the frame showed) and busy (the rate).
bool is_error_status(std::uint8_t status);

// Why the options cannot run (a rate that is not a finite number in
// (0, 1e6] Hz, no triggers, port 0); empty when they can.
std::string validate(const ProbeOptions& options);

// Returns false with *error when the options are invalid (validate()) or the
// socket cannot be opened.
bool run_probe(const ProbeOptions& options, ProbeReport* report, std::string* error);

}  // namespace seamtrack::net
