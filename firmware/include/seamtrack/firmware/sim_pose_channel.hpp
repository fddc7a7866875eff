// The simulation-only pose channel between a robot simulator and seamtrackd's
// sim camera: time-stamped samples of the TRUE sensor pose T_B_S on the
// SENSOR clock, in a ring of fixed capacity in a shared-memory file (mmap).
// The simulator writes each sample a little ahead of real time (the poses of
// the servo cycle it has just integrated); the camera interpolates the pose at
// every ROI column's sample time, so a closed loop (the robot's motion decided
// by the measurements) can be rendered. A real sensor never has this channel.
//
// Protocol: one writer, any number of readers, no locks. Every entry is a
// seqlock: the writer marks entry i "being written" (seq = 2i + 1), writes the
// words, then marks it complete (seq = 2i + 2) and publishes count = i + 1. A
// reader accepts entry i only if its seq reads 2i + 2 before and after the
// copy; otherwise the writer has lapped it (kOverwritten). Sample times must
// increase strictly (the writer refuses others).
//
// Frames: T_B_S, S sensor tool, B robot base. Units: mm, ns (sensor clock).
// Memory: the mapping is owned by the writer / reader object; nothing is
// allocated after open(), so lookups are fine on the daemon's frame path.
// Thread safety: a writer from one thread; a reader from any number of
// threads and processes (its calls are const and lock free).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include "seamtrack/core/time.hpp"
#include "seamtrack/core/transform.hpp"

namespace seamtrack::firmware {

enum class PoseLookup : std::uint8_t {
  kOk = 0,
  kEmpty,        // nothing written yet
  kNotYet,       // t is after the newest sample (the simulator is behind)
  kTooOld,       // t is before the oldest sample still in the ring
  kOverwritten,  // the writer lapped the reader during the lookup
};
std::string_view to_string(PoseLookup r);

inline constexpr std::size_t kPoseChannelMaxCapacity = 1u << 20;

class PoseChannelWriter {
 public:
  // Creates (or truncates) the file and maps it. capacity: samples kept (at
  // least 4, at most kPoseChannelMaxCapacity). nullptr with *error on failure.
  static std::unique_ptr<PoseChannelWriter> create(const std::filesystem::path& file,
                                                   std::size_t capacity, std::string* error);
  ~PoseChannelWriter();
  PoseChannelWriter(const PoseChannelWriter&) = delete;
  PoseChannelWriter& operator=(const PoseChannelWriter&) = delete;

  // Appends a sample; false (nothing written) if t_sensor_ns is not after the
  // last sample's time.
  bool write(Nanos t_sensor_ns, const Transform& T_B_S);
  std::uint64_t written() const { return written_; }
  Nanos last_t_ns() const { return last_t_; }

 private:
  PoseChannelWriter() = default;
  void* map_ = nullptr;
  std::size_t bytes_ = 0;
  std::size_t capacity_ = 0;
  std::uint64_t written_ = 0;
  Nanos last_t_ = 0;
};

class PoseChannelReader {
 public:
  // Maps an existing channel file read-only; checks its magic, version and
  // size. nullptr with *error (naming the file and the reason) on failure.
  static std::unique_ptr<PoseChannelReader> open(const std::filesystem::path& file,
                                                 std::string* error);
  ~PoseChannelReader();
  PoseChannelReader(const PoseChannelReader&) = delete;
  PoseChannelReader& operator=(const PoseChannelReader&) = delete;

  // Time of the newest sample.
  PoseLookup newest(Nanos* t_ns) const;
  // T_B_S at sensor time t_ns (fractional), interpolated between the two
  // samples around it (translation linearly, rotation by slerp).
  PoseLookup at(double t_ns, Transform* T_B_S) const;

 private:
  PoseChannelReader() = default;
  bool read_entry(std::uint64_t i, double* t_ns, Transform* T) const;
  const void* map_ = nullptr;
  std::size_t bytes_ = 0;
  std::size_t capacity_ = 0;
};

}  // namespace seamtrack::firmware
