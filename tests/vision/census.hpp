// Test helper of vision_tests: what the butt and V-groove censuses
// (butt_census.hpp, vgroove_census.hpp) share.
#pragma once

namespace seamtrack::vision::test {

// A refused frame this close to the truth (the hard seam RMS target) had the
// answer: only a gate stood between it and ok.
inline constexpr double kCensusNearMm = 0.025;

}  // namespace seamtrack::vision::test
