// What the vision thread shows the live view (firmware/doc/live-view.md):
// the latest frame's snapshot through a triple buffer, and the
// latency histograms /metrics exports.
//
// TripleBuffer<T>: one writer, one reader at a time, three slots allocated
// by the constructor. The writer fills back() and publish()es it with one
// atomic exchange: it never waits, never allocates, whatever the reader
// does. The reader's update() swaps the newest published slot to front()
// (one atomic exchange); front() then stays the reader's until its next
// update(), so a snapshot is never read while it is written (no torn
// snapshot, no data race: the exchanges order the slots' contents).
// Several reader threads serialise their update() + read of front() with a
// lock of their own, which the writer never touches.
//
// LatencyHistogram: cumulative counts per fixed upper bound (Prometheus
// `le` buckets), the sum and the count; one writer (relaxed atomics, no
// read-modify-write), any number of readers, which may see a count one
// sample ahead of the sum (a scrape between two stores).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/net/protocol.hpp"

namespace seamtrack::firmware {

template <class T>
class TripleBuffer {
 public:
  explicit TripleBuffer(const T& prototype) : slots_{prototype, prototype, prototype} {}
  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;

  // Writer: the slot to fill; it stays the writer's until publish().
  T& back() { return slots_[back_]; }
  // Writer: makes back() the newest snapshot and takes the slot the reader
  // does not hold as the next back().
  void publish() {
    const std::uint8_t prev =
        middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel);
    back_ = prev & kIndexMask;
    published_.fetch_add(1, std::memory_order_relaxed);
  }

  // Reader: true when a snapshot newer than front() was published; front()
  // is then that snapshot.
  bool update() {
    if ((middle_.load(std::memory_order_acquire) & kFresh) == 0) return false;
    const std::uint8_t prev = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = prev & kIndexMask;
    return true;
  }
  const T& front() const { return slots_[front_]; }
  // Snapshots published so far (any thread).
  std::uint64_t published() const { return published_.load(std::memory_order_relaxed); }

 private:
  static constexpr std::uint8_t kFresh = 0x4;
  static constexpr std::uint8_t kIndexMask = 0x3;
  std::array<T, 3> slots_;
  std::uint8_t back_ = 0;   // writer's
  std::uint8_t front_ = 1;  // reader's
  std::atomic<std::uint8_t> middle_{2};
  std::atomic<std::uint64_t> published_{0};
};

// One frame as the live view shows it. Buffers are sized for the full
// sensor image by the constructor; the writer only copies into them.
struct LiveSnapshot {
  LiveSnapshot() = default;
  explicit LiveSnapshot(ImageSize full_frame)
      : image(static_cast<std::size_t>(full_frame.width) * full_frame.height),
        stripe_row_px(static_cast<std::size_t>(full_frame.width)),
        profile_y_mm(static_cast<std::size_t>(full_frame.width)),
        profile_z_mm(static_cast<std::size_t>(full_frame.width)) {}

  std::uint64_t sequence = 0;  // 1, 2, ... per published frame; 0: none yet
  net::Result result;          // exactly the RESULT sent for this frame
  Roi roi;                     // the frame's ROI (full-frame px)
  int image_width = 0;         // = roi.width, roi.height (0: no image, camera error)
  int image_height = 0;
  bool image_16bit = false;          // the camera's pixels were 16-bit (shown >> 8)
  std::vector<std::uint8_t> image;   // row-major, image_width * image_height valid
  int stripe_count = 0;              // ROI columns; stripe_row_px[i] is column roi.x + i
  std::vector<float> stripe_row_px;  // full-frame row of the stripe; NaN: none found
  int profile_count = 0;             // profile points in S, in column order
  std::vector<float> profile_y_mm;
  std::vector<float> profile_z_mm;
  bool track_valid = false;        // the frame's pipeline had a seam track (vision.tracking)
  int track_ok_frames = 0;         // ok results in that track
  std::uint8_t camera_status = 0;  // CameraStatus of the frame
};

class LatencyHistogram {
 public:
  // Upper bounds, ns (the +Inf bucket follows).
  static constexpr std::array<std::int64_t, 14> kBoundsNs = {
      10'000,    20'000,    50'000,    100'000,    200'000,    500'000,    1'000'000,
      2'000'000, 3'000'000, 5'000'000, 10'000'000, 20'000'000, 50'000'000, 100'000'000};
  static constexpr std::size_t kBuckets = kBoundsNs.size() + 1;

  // Writer only.
  void record(std::int64_t ns) {
    std::size_t b = 0;
    while (b < kBoundsNs.size() && ns > kBoundsNs[b]) ++b;
    bump(counts_[b], 1);
    bump(sum_ns_, ns < 0 ? 0 : static_cast<std::uint64_t>(ns));
    bump(count_, 1);
  }
  // Samples with a value <= kBoundsNs[b] (b = kBoundsNs.size(): all).
  std::uint64_t cumulative(std::size_t b) const {
    std::uint64_t n = 0;
    for (std::size_t i = 0; i <= b && i < kBuckets; ++i)
      n += counts_[i].load(std::memory_order_relaxed);
    return n;
  }
  std::uint64_t count() const { return count_.load(std::memory_order_relaxed); }
  std::uint64_t sum_ns() const { return sum_ns_.load(std::memory_order_relaxed); }

 private:
  static void bump(std::atomic<std::uint64_t>& a, std::uint64_t n) {
    a.store(a.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  }
  std::array<std::atomic<std::uint64_t>, kBuckets> counts_{};
  std::atomic<std::uint64_t> sum_ns_{0};
  std::atomic<std::uint64_t> count_{0};
};

}  // namespace seamtrack::firmware
