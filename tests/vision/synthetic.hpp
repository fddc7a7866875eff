// Test helpers of vision_tests and vision_bench: synthetic stripe images with
// known centres, exact analytic profiles, the default sensor model, and the
// random rendered scenes of the accuracy suites and the benchmark. Not part
// of the library; every figure here is exact by construction.
#pragma once

#include <cstdint>
#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <random>
#include <vector>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/vision/profile.hpp"

namespace seamtrack::vision::test {

SensorModel default_sensor();

// One Gaussian stripe per column: centre row (ROI rows; nullopt: no stripe),
// integrated analytically over each pixel's area, peak `peak` (image units)
// for a stripe centred on a pixel, plus `background` and Gaussian noise of
// `noise` (image units, seeded), clipped to [0, full_scale] and rounded.
struct StripeSpec {
  double sigma_px = 1.3;
  double peak = 190.0;
  double background = 8.0;
  double noise = 0.0;
  unsigned seed = 1;
  double full_scale = 255.0;
  int type = CV_8UC1;
};
cv::Mat stripe_image(int width, int height, const std::vector<std::optional<double>>& centres,
                     const StripeSpec& spec);
// Adds another Gaussian stripe (a reflection, a streak) onto an image.
void add_stripe(cv::Mat& img, const std::vector<std::optional<double>>& centres, double sigma_px,
                double peak, double full_scale);

// A profile made of exact points (y, z) in S with full-frame columns.
Profile make_profile(const std::vector<Eigen::Vector2d>& yz, const std::vector<float>& columns);

// Surface height of a workpiece section: z_S(y_S), nullopt where there is none.
using SurfaceFn = std::function<std::optional<double>(double y_mm)>;

// Exact per-column stripe rows of a section seen by `model` (full-frame rows,
// nullopt where the column sees no surface), by bisection on the exact
// triangulation; with the triangulated points.
struct ExactStripe {
  std::vector<std::optional<double>> row;  // per ROI column, full-frame row
  std::vector<std::optional<Eigen::Vector3d>> p_S;
};
ExactStripe exact_stripe(const SensorModel& model, const Roi& roi, const SurfaceFn& z_of_y);

// ---- random rendered scenes (sim/README.md, "Random test scenes") ----
// Drawn uniformly from these ranges by a counter-based generator (splitmix64,
// no standard-library distribution): the same (family, joint, set, seed,
// index) give the same scene on every platform. Lengths mm, angles deg.
struct SceneRanges {
  double y_mm = 4.5;                    // seam y_S in -y_mm .. y_mm (columns about 80 .. 430)
  double tilt_deg = 25.0;               // alpha in -tilt .. tilt, every joint
  double butt_z_mm[2] = {-2.0, 2.0};    // seam z_S per joint: the tilted profile
  double lap_z_mm[2] = {-1.0, 2.5};     // stays in the depth range (-4.85 .. 5.24
  double fillet_z_mm[2] = {-0.5, 2.5};  // at the centre column)
  double v_z_mm[2] = {-0.5, 3.0};
  double sigma_px[2] = {1.0, 2.0};   // stripe sigma across the stripe
  double peak_fs[2] = {0.60, 0.95};  // stripe peak on a face square to the laser
  double butt_gap_mm[2] = {0.0, 1.0};
  double butt_mismatch_mm = 0.5;    // -m .. m
  double step_mm[2] = {0.05, 0.5};  // pure step: |mismatch|, either sign, gap 0
  double lap_step_mm[2] = {1.0, 2.5};
  double fillet_opening_deg[2] = {75.0, 110.0};
  double v_opening_deg[2] = {50.0, 90.0};
  double v_root_gap_mm[2] = {0.0, 0.6};
  double v_depth_mm[2] = {1.5, 2.5};         // plate 1 mm thicker
  double shiny_fraction = 0.5;               // scenes whose walls are shiny (else diffuse)
  double hard_seam_dropout_fraction = 0.25;  // hard scenes with a dropout on the seam
};
inline constexpr SceneRanges kSceneRanges{};

enum class SceneFamily : std::uint8_t {
  kTilted,    // the given joint, the ranges above (butt: gap and mismatch as kButtTilt)
  kButtTilt,  // butt joints: gap 0 .. 1 mm, mismatch up to +-0.5 mm
  kPureStep,  // butt joints with gap 0 and a mismatch: a pure step
};
const char* to_string(SceneFamily family);

struct RandomScene {
  sim::Scenario scenario;
  bool shiny_walls = false;  // wall_optics shiny (else the walls are diffuse like the plates)
};
// set: 0 clean, 1 noisy, 2 hard (the artefact presets); every artefact seed
// comes from the same draw. kButtTilt and kPureStep ignore `joint` (butt).
RandomScene random_scene(SceneFamily family, JointType joint, int set, std::uint64_t seed,
                         int index);

}  // namespace seamtrack::vision::test
