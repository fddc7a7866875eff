// Bounded buffers of trajectory-based control: the Motion Location Buffer
// (the tool locations the Setpoint Generator moves through) is a
// BoundedBuffer of locations, appendable while the robot moves.
//
// BoundedBuffer<T>: a first-in first-out ring of fixed capacity, chosen at
// construction and allocated once there; push_back on a full buffer is
// refused (returns false), never grows and never overwrites. Index 0 is the
// oldest element. Copying is deleted (a buffer is owned by one component);
// moving is allowed. Not thread safe: one owner calls it (the 4 ms loop).
#pragma once

#include <cstddef>
#include <stdexcept>
#include <utility>
#include <vector>

namespace seamtrack::robot {

template <typename T>
class BoundedBuffer {
 public:
  // capacity must be at least 1 (std::invalid_argument otherwise).
  explicit BoundedBuffer(std::size_t capacity) : slots_(capacity) {
    if (capacity == 0) {
      throw std::invalid_argument("BoundedBuffer: capacity must be at least 1");
    }
  }
  BoundedBuffer(const BoundedBuffer&) = delete;
  BoundedBuffer& operator=(const BoundedBuffer&) = delete;
  BoundedBuffer(BoundedBuffer&&) noexcept = default;
  BoundedBuffer& operator=(BoundedBuffer&&) noexcept = default;

  std::size_t capacity() const { return slots_.size(); }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  bool full() const { return size_ == slots_.size(); }

  // Appends at the back; false (and nothing changes) when full.
  bool push_back(const T& value) {
    if (full()) {
      return false;
    }
    slots_[(head_ + size_) % slots_.size()] = value;
    ++size_;
    return true;
  }

  // Removes the oldest element; no-op on an empty buffer.
  void pop_front() {
    if (size_ == 0) {
      return;
    }
    head_ = (head_ + 1) % slots_.size();
    --size_;
  }

  void clear() {
    head_ = 0;
    size_ = 0;
  }

  // i = 0 is the oldest; i must be < size() (unchecked, as std::vector).
  T& operator[](std::size_t i) { return slots_[(head_ + i) % slots_.size()]; }
  const T& operator[](std::size_t i) const { return slots_[(head_ + i) % slots_.size()]; }
  T& front() { return (*this)[0]; }
  const T& front() const { return (*this)[0]; }
  T& back() { return (*this)[size_ - 1]; }
  const T& back() const { return (*this)[size_ - 1]; }

 private:
  std::vector<T> slots_;
  std::size_t head_ = 0;
  std::size_t size_ = 0;
};

}  // namespace seamtrack::robot
