// The clock-free core of the sensor client: which triggers are outstanding,
// matching results to them by seq, counting late and lost results (never
// waiting for them), and the watchdog after N consecutive misses.
//
// The runtime (sensor_client.hpp) and the in-process simulator drive it with
// robot-clock times; it reads no clock itself. A result is "late" when it
// arrives after result_timeout_ns (its trigger was already counted lost), a
// "duplicate" when its seq was answered before, "unknown" when it matches no
// trigger sent. Every trigger ends as exactly one of: answered, lost.
//
// Units: ns (robot clock). Memory: fixed arrays, no allocation except the
// latency record (reserved in the constructor; full = not recorded, counted).
// Not thread safe: one loop owns it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "seamtrack/core/time.hpp"
#include "seamtrack/net/protocol.hpp"

namespace seamtrack::robot {

struct TrackerOptions {
  Nanos result_timeout_ns = 20 * kNanosPerMilli;  // later than this after t_send: lost
  int watchdog_misses = 25;                       // consecutive lost/busy/error results -> watchdog
  std::size_t latency_capacity = 1 << 16;         // round-trip latencies kept for p50/p99
};

struct TrackerStats {
  std::uint64_t triggers_sent = 0;
  std::uint64_t results = 0;  // matched to an outstanding trigger
  std::uint64_t ok = 0;
  std::uint64_t no_measurement = 0;  // no_line, no_seam, low_quality
  std::uint64_t busy = 0;
  std::uint64_t errors = 0;  // error statuses
  std::uint64_t lost = 0;    // no result within the timeout
  std::uint64_t late = 0;    // result after its trigger was counted lost (dropped)
  std::uint64_t duplicates = 0;
  std::uint64_t unknown = 0;  // seq or t_send of no trigger we sent
  std::uint64_t watchdog_trips = 0;
  std::uint64_t latency_dropped = 0;
};

enum class MatchResult : std::uint8_t { kMatched = 0, kLate = 1, kDuplicate = 2, kUnknown = 3 };

class TriggerTracker {
 public:
  explicit TriggerTracker(const TrackerOptions& options = {});

  // Call when trigger seq was sent at t_send (robot clock).
  void on_sent(std::uint32_t seq, Nanos t_send_ns);
  // A result arrived at t_arrival (robot clock). kMatched: use it.
  MatchResult on_result(std::uint32_t seq, const net::Result& result, Nanos t_arrival_ns);
  // Expires outstanding triggers older than the timeout (call every cycle).
  void on_cycle(Nanos now_ns);

  bool watchdog() const { return watchdog_; }
  int consecutive_misses() const { return consecutive_misses_; }
  void reset_watchdog();
  const TrackerStats& stats() const { return stats_; }
  std::size_t outstanding() const;
  // Round-trip latencies t_arrival - t_send of matched results (ns).
  const std::vector<Nanos>& latencies() const { return latencies_; }
  // Percentile (0..100) of the recorded latencies; 0 when none.
  Nanos latency_percentile(double p) const;

 private:
  struct Slot {
    std::uint32_t seq = 0;
    Nanos t_send_ns = 0;
    bool pending = false;   // sent, not yet answered or expired
    bool answered = false;  // a result was matched
    bool used = false;
  };
  static constexpr std::size_t kSlots = 256;  // power of two; > timeout / cycle
  Slot& slot(std::uint32_t seq) { return slots_[seq & (kSlots - 1)]; }
  void miss();

  TrackerOptions options_;
  std::array<Slot, kSlots> slots_{};
  TrackerStats stats_;
  std::vector<Nanos> latencies_;
  int consecutive_misses_ = 0;
  // Newest seq the sensor answered: a trigger found lost later than that
  // answer is not part of a run of misses (loss is only detected after the
  // timeout, so detection order is not trigger order).
  bool have_answered_ = false;
  std::uint32_t newest_answered_ = 0;
  bool watchdog_ = false;
  std::uint32_t oldest_pending_ = 0;
  bool have_sent_ = false;
  std::uint32_t last_sent_ = 0;
};

}  // namespace seamtrack::robot
