// Time in seamtrack: int64 nanoseconds everywhere (docs/conventions.md, "Time").
// A time value says its clock in its name (t_send: robot clock; t_rx,
// t_start, t_seam: sensor clock). Nothing here reads a clock.
#pragma once

#include <chrono>
#include <cstdint>

namespace seamtrack {

using Nanos = std::int64_t;

inline constexpr Nanos kNanosPerMicro = 1'000;
inline constexpr Nanos kNanosPerMilli = 1'000'000;
inline constexpr Nanos kNanosPerSecond = 1'000'000'000;

// The robot's interpolation cycle (the paper's T_r).
inline constexpr Nanos kRobotCycleNs = 4 * kNanosPerMilli;

constexpr double ns_to_ms(Nanos ns) {
  return static_cast<double>(ns) * 1e-6;
}
constexpr double ns_to_us(Nanos ns) {
  return static_cast<double>(ns) * 1e-3;
}
constexpr double ns_to_s(Nanos ns) {
  return static_cast<double>(ns) * 1e-9;
}
constexpr Nanos ms_to_ns(double ms) {
  return static_cast<Nanos>(ms * 1e6 + (ms >= 0 ? 0.5 : -0.5));
}
constexpr Nanos us_to_ns(double us) {
  return static_cast<Nanos>(us * 1e3 + (us >= 0 ? 0.5 : -0.5));
}

}  // namespace seamtrack
