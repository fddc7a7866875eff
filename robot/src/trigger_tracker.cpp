// Matching results to triggers by seq; late/lost accounting; watchdog.
#include "seamtrack/robot/trigger_tracker.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::robot {

TriggerTracker::TriggerTracker(const TrackerOptions& options) : options_(options) {
  latencies_.reserve(options_.latency_capacity);
}

void TriggerTracker::on_sent(std::uint32_t seq, Nanos t_send_ns) {
  Slot& s = slot(seq);
  if (s.used && s.pending) {
    // The ring came round before this trigger expired (timeout too long for
    // the ring): count it lost now rather than overwrite it silently.
    ++stats_.lost;
    miss();
  }
  s = Slot{seq, t_send_ns, true, false, true};
  ++stats_.triggers_sent;
  if (!have_sent_) oldest_pending_ = seq;
  have_sent_ = true;
  last_sent_ = seq;
}

MatchResult TriggerTracker::on_result(std::uint32_t seq, const net::Result& result,
                                      Nanos t_arrival_ns) {
  Slot& s = slot(seq);
  if (!s.used || s.seq != seq || s.t_send_ns != result.t_send_ns) {
    ++stats_.unknown;
    return MatchResult::kUnknown;
  }
  if (s.answered) {
    ++stats_.duplicates;
    return MatchResult::kDuplicate;
  }
  if (!s.pending) {
    ++stats_.late;
    return MatchResult::kLate;
  }
  s.pending = false;
  s.answered = true;
  ++stats_.results;
  if (!have_answered_ || net::seq_newer(seq, newest_answered_)) {
    have_answered_ = true;
    newest_answered_ = seq;
  }
  if (latencies_.size() < latencies_.capacity()) {
    latencies_.push_back(t_arrival_ns - s.t_send_ns);
  } else {
    ++stats_.latency_dropped;
  }
  using RS = net::ResultStatus;
  switch (static_cast<RS>(result.status)) {
    case RS::kOk:
      ++stats_.ok;
      consecutive_misses_ = 0;
      break;
    case RS::kNoLine:
    case RS::kNoSeam:
    case RS::kLowQuality:
      ++stats_.no_measurement;
      consecutive_misses_ = 0;  // the sensor answers; the seam is just not there
      break;
    case RS::kBusy:
      ++stats_.busy;
      miss();
      break;
    default:
      ++stats_.errors;
      miss();
      break;
  }
  return MatchResult::kMatched;
}

void TriggerTracker::on_cycle(Nanos now_ns) {
  if (!have_sent_) return;
  // Walk from the oldest pending trigger up to the newest sent.
  while (net::seq_distance(last_sent_, oldest_pending_) >= 0) {
    Slot& s = slot(oldest_pending_);
    if (s.used && s.seq == oldest_pending_ && s.pending) {
      if (now_ns - s.t_send_ns <= options_.result_timeout_ns) break;
      s.pending = false;
      ++stats_.lost;
      if (!have_answered_ || !net::seq_newer(newest_answered_, s.seq)) miss();
    }
    if (oldest_pending_ == last_sent_) break;
    ++oldest_pending_;
  }
}

void TriggerTracker::miss() {
  ++consecutive_misses_;
  if (!watchdog_ && consecutive_misses_ >= options_.watchdog_misses) {
    watchdog_ = true;
    ++stats_.watchdog_trips;
  }
}

void TriggerTracker::reset_watchdog() {
  watchdog_ = false;
  consecutive_misses_ = 0;
}

std::size_t TriggerTracker::outstanding() const {
  std::size_t n = 0;
  for (const Slot& s : slots_) n += (s.used && s.pending) ? 1 : 0;
  return n;
}

Nanos TriggerTracker::latency_percentile(double p) const {
  if (latencies_.empty()) return 0;
  std::vector<Nanos> sorted = latencies_;
  std::sort(sorted.begin(), sorted.end());
  const double idx = std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(sorted.size() - 1);
  return sorted[static_cast<std::size_t>(std::lround(idx))];
}

}  // namespace seamtrack::robot
