// The distinct rendered frames the vision benchmarks cycle through, as a
// camera delivers them: every joint type x clean / noisy / hard x per_case
// scenes (butt: tilted butt joints and pure steps in turn; the others
// tilted), drawn from the accuracy suites' documented ranges with their own
// seed, in a fixed shuffle so that no two neighbours come from one case.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/sim/render.hpp"
#include "synthetic.hpp"

namespace seamtrack::vision::bench {

constexpr int kCycleFramesPerCase = 9;
constexpr std::uint64_t kCycleSeed = 7;  // not the accuracy suites' seeds

struct CycleFrame {
  cv::Mat image;
  Roi roi;
  JointType joint;
};

inline std::vector<CycleFrame> cycle_frames(const SensorModel& sensor, std::uint64_t seed,
                                            int per_case, bool shuffle) {
  std::vector<CycleFrame> out;
  for (int j = 0; j < kJointTypeCount; ++j) {
    const auto joint = static_cast<JointType>(j);
    for (int set = 0; set < 3; ++set) {
      for (int i = 0; i < per_case; ++i) {
        const test::SceneFamily family =
            joint != JointType::kButt
                ? test::SceneFamily::kTilted
                : (i % 2 ? test::SceneFamily::kPureStep : test::SceneFamily::kButtTilt);
        const test::RandomScene s = test::random_scene(family, joint, set, seed, i);
        sim::RenderResult r = sim::render(sensor, s.scenario);
        out.push_back({r.image, r.truth.roi, joint});
      }
    }
  }
  if (shuffle) {  // an LCG's Fisher-Yates: the same order on every machine
    std::uint64_t x = 12345;
    for (std::size_t i = out.size() - 1; i > 0; --i) {
      x = x * 6364136223846793005ULL + 1442695040888963407ULL;
      std::swap(out[i], out[static_cast<std::size_t>((x >> 33) % (i + 1))]);
    }
  }
  return out;
}

}  // namespace seamtrack::vision::bench
