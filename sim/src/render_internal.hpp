// Internal pieces of the renderer shared by its source files (not public).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace seamtrack::sim::detail {

// splitmix64 finaliser: a good 64-bit mixing function (counter-based noise).
inline std::uint64_t mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

inline std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t frame, std::uint64_t stream) {
  return mix64(mix64(seed ^ (stream * 0xD1B54A32D192ED03ULL)) ^
               mix64(frame + 0x632BE59BD9B4E019ULL));
}

// 65536 standard normal quantiles at (k + 0.5) / 65536: a normal deviate
// from 16 random bits (tails cut at about 4.3 sigma).
const std::array<float, 65536>& normal_table();

// A small sequential generator (splitmix64 stream) for the random artefact
// layout (spatter positions, dropout spans); deterministic on every platform.
class SplitMix {
 public:
  explicit SplitMix(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    state_ += 0x9E3779B97F4A7C15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal() { return normal_table()[next() >> 48]; }

 private:
  std::uint64_t state_;
};

}  // namespace seamtrack::sim::detail
