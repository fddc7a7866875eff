// Bounded single-producer single-consumer queue and a futex doorbell: the
// hand-off between the daemon's threads (firmware/README.md, "Threads and the trigger path").
//
// SpscQueue<T, N>: fixed capacity N (a power of two, checked at compile
// time), storage inside the object, copy deleted. try_push() fails (the
// caller counts the drop) when full; try_pop() fails when empty. Neither
// allocates, locks or blocks; exactly one thread may push and one other pop.
//
// Doorbell: a consumer sleeps in wait() until a producer ring()s; ring() is
// one atomic increment plus a futex wake only when someone sleeps. Any
// number of threads may ring; one thread waits. Event driven: no timeouts,
// no polling.
#pragma once

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <optional>

namespace seamtrack::firmware {

template <class T, std::size_t N>
class SpscQueue {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "capacity must be a power of two");

 public:
  SpscQueue() = default;
  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;

  static constexpr std::size_t capacity() { return N; }

  bool try_push(const T& value) {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_.load(std::memory_order_acquire) >= N) return false;
    slots_[head & (N - 1)] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  bool try_pop(T* out) {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_.load(std::memory_order_acquire)) return false;
    *out = slots_[tail & (N - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  bool empty() const {
    return tail_.load(std::memory_order_acquire) == head_.load(std::memory_order_acquire);
  }
  std::size_t size() const {
    return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
  }

 private:
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
  alignas(64) std::array<T, N> slots_{};
};

class Doorbell {
 public:
  // Returns the ring count to pass to wait(): read it BEFORE checking the
  // queues, so that a ring between the check and the wait is not missed.
  std::uint32_t armed() const { return count_.load(std::memory_order_acquire); }

  void ring() {
    count_.fetch_add(1, std::memory_order_acq_rel);
    if (sleepers_.load(std::memory_order_acquire) > 0) {
      syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&count_), FUTEX_WAKE_PRIVATE, 1, nullptr,
              nullptr, 0);
    }
  }

  // Sleeps while the count is still `seen`.
  void wait(std::uint32_t seen) {
    sleepers_.fetch_add(1, std::memory_order_acq_rel);
    while (count_.load(std::memory_order_acquire) == seen) {
      syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&count_), FUTEX_WAIT_PRIVATE, seen,
              nullptr, nullptr, 0);
    }
    sleepers_.fetch_sub(1, std::memory_order_acq_rel);
  }

 private:
  static_assert(sizeof(std::atomic<std::uint32_t>) == sizeof(std::uint32_t));
  std::atomic<std::uint32_t> count_{0};
  std::atomic<int> sleepers_{0};
};

}  // namespace seamtrack::firmware
