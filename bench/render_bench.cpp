// Speed of the synthetic stripe renderer: one 512 x 256 frame into
// a preallocated image, as a simulated camera renders it. Figures to report:
// BM_RenderNoisy (target <= 2 ms on one core) and BM_RenderNoisyRolling.
#include <benchmark/benchmark.h>

#include <cmath>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/sim/render.hpp"

namespace {

using seamtrack::Transform;
namespace v = seamtrack::sim;

constexpr double kPi = 3.14159265358979323846;

const seamtrack::SensorModel& sensor() {
  static const seamtrack::SensorModel m =
      seamtrack::load_sensor_model(std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml");
  return m;
}

enum class Level { kClean, kNoisy, kHard };

v::Scenario scenario(Level level, seamtrack::JointType joint = seamtrack::JointType::kVGroove) {
  v::Scenario sc;
  sc.workpiece.joint = joint;
  if (joint == seamtrack::JointType::kVGroove) sc.workpiece.opening_angle_rad = 60.0 * kPi / 180.0;
  sc.placement.T_B_W = v::place_seam_T_S_W(sc.workpiece, {0.0, 0.8, 0.3}, 6.0 * kPi / 180.0);
  v::Artefacts& a = sc.options.artefacts;
  if (level != Level::kClean) {
    a.read_noise.enabled = a.shot_noise.enabled = a.speckle.enabled = a.background.enabled = true;
  }
  if (level == Level::kHard) {
    a.background.glow_fs = 0.08;
    a.saturation.enabled = a.ghost.enabled = a.spatter.enabled = a.dropouts.enabled = true;
    a.dropouts.random_count = 2;
  }
  return sc;
}

void run_static(benchmark::State& state, Level level, bool truth) {
  v::Renderer r(sensor(), scenario(level));
  cv::Mat image;
  v::GroundTruth gt;
  std::uint64_t k = 0;
  for (auto _ : state) {
    r.set_frame_index(k++);
    r.render_into(image, truth ? &gt : nullptr);
    benchmark::DoNotOptimize(image.data);
  }
  state.counters["ms_per_frame"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 1e-3,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void run_rolling(benchmark::State& state, Level level) {
  v::Renderer r(sensor(), scenario(level));
  cv::Mat image;
  // 250 mm/s across the seam plus a slow height oscillation.
  const v::SensorPoseFn pose = [](double t_ns) {
    Transform T = Transform::Identity();
    T.translation() = Eigen::Vector3d(0.0, 250e-9 * t_ns - 0.4, 0.2 * std::sin(1e-6 * t_ns));
    return T;
  };
  std::uint64_t k = 0;
  for (auto _ : state) {
    r.set_frame_index(k++);
    r.render_into(pose, image, nullptr);
    benchmark::DoNotOptimize(image.data);
  }
  state.counters["ms_per_frame"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 1e-3,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_RenderClean(benchmark::State& s) {
  run_static(s, Level::kClean, false);
}
void BM_RenderNoisy(benchmark::State& s) {
  run_static(s, Level::kNoisy, false);
}
void BM_RenderNoisyWithTruth(benchmark::State& s) {
  run_static(s, Level::kNoisy, true);
}
void BM_RenderHard(benchmark::State& s) {
  run_static(s, Level::kHard, false);
}
void BM_RenderNoisyRolling(benchmark::State& s) {
  run_rolling(s, Level::kNoisy);
}
void BM_RenderHardRolling(benchmark::State& s) {
  run_rolling(s, Level::kHard);
}

BENCHMARK(BM_RenderClean)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderNoisy)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderNoisyWithTruth)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderHard)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderNoisyRolling)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderHardRolling)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
