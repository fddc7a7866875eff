// Joint history: the robot's joint measurements q_m(k), 4 ms apart and
// time-stamped on the ROBOT clock, in a fixed-capacity ring buffer, and their
// linear interpolation at any time between two samples (docs/conventions.md, "Time",
// step 7), or a cubic Hermite where the samples carry joint velocities.
//
// Interpolation (derived in robot/README.md): for t_k <= t <= t_{k+1},
//   q(t) = ((t_{k+1} - t) q_k + (t - t_k) q_{k+1}) / (t_{k+1} - t_k),
// so q(t_k) = q_k and q(t_{k+1}) = q_{k+1}. The paper's printed equation (1)
// has the two weights swapped (it gives q_{k+1} at t_k); it is NOT used.
//
// Units: ns (robot clock) and rad. Memory: RingBuffer<T, N> holds N values
// inline (no allocation ever); N is a compile-time constant checked by
// static_assert; copying is deleted (a history is owned by one loop, and an
// accidental copy of 256 samples in a 4 ms loop is a bug). Not thread safe:
// the controller loop owns it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "seamtrack/core/time.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace seamtrack::robot {

// Fixed-capacity ring buffer: push() overwrites the oldest element when full.
template <class T, std::size_t N>
class RingBuffer {
  static_assert(N >= 2, "a ring buffer needs room for at least two elements");
  static_assert((N & (N - 1)) == 0, "capacity must be a power of two (index masking)");

 public:
  RingBuffer() = default;
  RingBuffer(const RingBuffer&) = delete;
  RingBuffer& operator=(const RingBuffer&) = delete;

  static constexpr std::size_t capacity() { return N; }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  bool full() const { return size_ == N; }
  void clear() {
    head_ = 0;
    size_ = 0;
  }

  void push(const T& value) {
    data_[(head_ + size_) & kMask] = value;
    if (size_ < N) {
      ++size_;
    } else {
      head_ = (head_ + 1) & kMask;
    }
  }
  // i = 0 is the oldest element, size() - 1 the newest. Unchecked.
  const T& operator[](std::size_t i) const { return data_[(head_ + i) & kMask]; }
  const T& oldest() const { return (*this)[0]; }
  const T& newest() const { return (*this)[size_ - 1]; }

 private:
  static constexpr std::size_t kMask = N - 1;
  std::array<T, N> data_{};
  std::size_t head_ = 0;
  std::size_t size_ = 0;
};

struct JointSample {
  Nanos t_ns = 0;  // robot clock
  JointVector q = JointVector::Zero();
  // Joint velocities at t_ns (rad/s), where the controller has them (its
  // servo's measured or commanded velocities); else has_velocity = false.
  JointVector qd = JointVector::Zero();
  bool has_velocity = false;
};

enum class InterpolationStatus : std::uint8_t {
  kOk = 0,
  kEmpty = 1,   // no samples yet
  kTooOld = 2,  // t before the oldest sample still held
  kNotYet = 3,  // t after the newest sample: wait for the next one (never extrapolated)
};
const char* to_string(InterpolationStatus status);

// 256 samples at 4 ms: about one second of history.
inline constexpr std::size_t kJointHistoryCapacity = 256;

template <std::size_t N = kJointHistoryCapacity>
class JointHistory {
 public:
  JointHistory() = default;
  JointHistory(const JointHistory&) = delete;
  JointHistory& operator=(const JointHistory&) = delete;

  // Appends a measurement; refused (false) unless t is later than the newest.
  bool push(Nanos t_ns, const JointVector& q) {
    if (!samples_.empty() && t_ns <= samples_.newest().t_ns) return false;
    samples_.push(JointSample{t_ns, q});
    return true;
  }
  // With velocities (rad/s): samples that both carry them are interpolated
  // by the cubic Hermite below instead of the straight line.
  bool push(Nanos t_ns, const JointVector& q, const JointVector& qd_rad_s) {
    if (!samples_.empty() && t_ns <= samples_.newest().t_ns) return false;
    samples_.push(JointSample{t_ns, q, qd_rad_s, true});
    return true;
  }
  std::size_t size() const { return samples_.size(); }
  const JointSample& oldest() const { return samples_.oldest(); }
  const JointSample& newest() const { return samples_.newest(); }
  const JointSample& operator[](std::size_t i) const { return samples_[i]; }
  void clear() { samples_.clear(); }

  // q(t) by the linear interpolation above; t equal to a sample time returns
  // that sample exactly.
  InterpolationStatus interpolate(Nanos t_ns, JointVector* q) const {
    if (samples_.empty()) return InterpolationStatus::kEmpty;
    if (t_ns < samples_.oldest().t_ns) return InterpolationStatus::kTooOld;
    if (t_ns > samples_.newest().t_ns) return InterpolationStatus::kNotYet;
    // Binary search for the last sample with t_k <= t.
    std::size_t lo = 0, hi = samples_.size() - 1;
    while (hi - lo > 1) {
      const std::size_t mid = lo + (hi - lo) / 2;
      if (samples_[mid].t_ns <= t_ns) {
        lo = mid;
      } else {
        hi = mid;
      }
    }
    const JointSample& a = samples_[lo];
    const JointSample& b = samples_[hi];
    if (t_ns == a.t_ns || lo == hi) {
      *q = a.q;
    } else if (t_ns == b.t_ns) {
      *q = b.q;
    } else if (a.has_velocity && b.has_velocity) {
      *q = interpolate_hermite(a, b, t_ns);
    } else {
      *q = interpolate_linear(a, b, t_ns);
    }
    return InterpolationStatus::kOk;
  }

  // The weights of the formula above, for two samples a (t_k) and b (t_{k+1}).
  static JointVector interpolate_linear(const JointSample& a, const JointSample& b, Nanos t_ns) {
    const double span = static_cast<double>(b.t_ns - a.t_ns);
    const double w_a = static_cast<double>(b.t_ns - t_ns) / span;  // weight of q_k
    const double w_b = static_cast<double>(t_ns - a.t_ns) / span;  // weight of q_{k+1}
    return w_a * a.q + w_b * b.q;
  }

  // Cubic Hermite through both samples with their velocities: with
  // u = (t - t_k) / h, h = t_{k+1} - t_k (s),
  //   q(t) = (2u^3 - 3u^2 + 1) q_k + (u^3 - 2u^2 + u) h qd_k
  //        + (3u^2 - 2u^3) q_{k+1} + (u^3 - u^2) h qd_{k+1},
  // the cubic with q(t_k) = q_k, q'(t_k) = qd_k, q(t_{k+1}) = q_{k+1},
  // q'(t_{k+1}) = qd_{k+1} (exact for any cubic motion). The straight line
  // misses the curvature of fast tool rotation by up to h^2 |q''| / 8.
  static JointVector interpolate_hermite(const JointSample& a, const JointSample& b, Nanos t_ns) {
    const double h_s = static_cast<double>(b.t_ns - a.t_ns) * 1e-9;
    const double u = static_cast<double>(t_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
    const double u2 = u * u, u3 = u2 * u;
    return (2.0 * u3 - 3.0 * u2 + 1.0) * a.q + (u3 - 2.0 * u2 + u) * h_s * a.qd +
           (3.0 * u2 - 2.0 * u3) * b.q + (u3 - u2) * h_s * b.qd;
  }

 private:
  RingBuffer<JointSample, N> samples_;
};

}  // namespace seamtrack::robot
