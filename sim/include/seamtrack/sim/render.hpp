// The synthetic stripe renderer: laser-line images of a workpiece as the
// sensor model (core/sensor_model.hpp) sees them, with exact ground truth.
//
// Geometry: the laser plane (SensorModel::laser_plane_S) cuts the workpiece;
// for every image column the renderer finds, by bracketing and root finding
// to 1e-9 px on the exact OpenCV projection (T_S_K, intrinsics, distortion),
// the surface points of the section that project into that column's centre,
// keeps those lit by the laser (a fan from laser_origin_S, no face in
// between) and seen by the camera (facing it, no face in between).
// A pixel integrates its whole width: where a face's lit and seen part ends
// inside a column (a vertex, a shadow's or an occlusion's end, found by
// bisection to 1/65536 px), that column shows the stripe of the covered part
// only, at its middle, its amplitude times the covered fraction (a face
// narrower than a column that covers no column centre is not drawn).
// Image formation: a Gaussian cross-section along the column (sigma_px, or
// from the laser sheet's physical 1/e^2 half width and the local surface
// angle), integrated analytically over each pixel's area, brightness from
// the angle of incidence (Lambert + optional Phong), then the artefacts of
// artefacts.hpp, quantised to 8 bit (CV_8UC1) or 10/12 bit (CV_16UC1, values
// 0..1023 / 0..4095, LSB aligned).
//
// Rolling readout (docs/conventions.md, "Time"): with a pose source, ROI column c is
// rendered with the pose at t_start + (c + 0.5) * T_ro / W
// (SensorModel::readout.column_offset_ns); the source gets that offset (ns,
// fractional) from t_start and returns T_B_S. The workpiece is fixed in B.
//
// Frames: S sensor, B base (B = S for a static sensor with T_B_S = I),
// W workpiece. The image is ROI-sized; every coordinate in GroundTruth is
// full-frame. Units mm, rad, ns; intensities in fractions of full scale.
//
// Memory and threads: Renderer owns its scratch buffers; render_into() into
// a preallocated image of the right size and type does not allocate (except
// the ground truth's vectors when one is asked for). A Renderer is not thread
// safe; use one per thread. No threads, clocks or I/O inside (the file
// functions below excepted).
//
// Test images: testdata/images/<joint>_<set>/NNN.png + NNN.json, <joint> in
// butt, lap, fillet, v_groove and <set> in clean, noisy, hard; see
// testdata/README.md and sim/README.md (scenario keys).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "seamtrack/core/config.hpp"
#include "seamtrack/core/schema.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/transform.hpp"
#include "seamtrack/sim/artefacts.hpp"
#include "seamtrack/sim/ground_truth.hpp"
#include "seamtrack/sim/workpiece.hpp"

namespace seamtrack::sim {

struct StripeOptions {
  // Gaussian sigma of the stripe across the stripe in the image, px (used
  // when laser_sigma_mm is 0); along a column it is sigma_px sqrt(1 + s^2)
  // for a stripe of image slope s = dv/du.
  double sigma_px = 1.3;
  // When > 0: the laser sheet's Gaussian sigma (mm, across the laser plane);
  // the stripe's sigma along the column then follows from the local surface
  // angle, combined in quadrature with blur_px (optics).
  double laser_sigma_mm = 0.0;
  double blur_px = 0.5;
  // Peak of the stripe on a surface square to the laser, noise-free.
  double peak_fs = 0.75;
  // The laser fan's source point, in S (must lie on the laser plane; it is
  // projected onto it). Default: 100 mm before the S origin along -z_S.
  Eigen::Vector3d laser_origin_S_mm{0.0, 0.0, -100.0};
};

struct RenderOptions {
  int bit_depth = 8;  // 8, 10 or 12
  StripeOptions stripe;
  Artefacts artefacts;
  // The image's ROI (full-frame); empty: the sensor model's roi.
  std::optional<Roi> roi;
  // Mixed into every artefact seed: frame k of a simulated camera.
  std::uint64_t frame_index = 0;
};

struct Scenario {
  std::string name;  // for messages and the ground truth
  Workpiece workpiece;
  WorkpiecePlacement placement;             // the workpiece in B
  Transform T_B_S = Transform::Identity();  // the static sensor pose
  RenderOptions options;
  // validate_scenario refuses a seam point that the static pose T_B_S does
  // not see in the ROI; a simulator that moves the sensor onto the seam
  // later turns this off.
  bool check_field_of_view = true;
};

// T_B_S at t_start + t_offset_ns (fractional ns); must be cheap and pure.
using SensorPoseFn = std::function<Transform(double t_offset_ns)>;

struct RenderResult {
  cv::Mat image;  // ROI-sized, CV_8UC1 or CV_16UC1
  GroundTruth truth;
};

// Checks a scenario against a sensor model; throws ConfigError whose key
// names the scenario key at fault (e.g. "workpiece.gap_mm", "stripe.sigma_px",
// "placement": the seam lies outside the field of view).
void validate_scenario(const SensorModel& sensor, const Scenario& scenario,
                       const std::string& source = "scenario");

class Renderer {
 public:
  // Validates (throws ConfigError) and precomputes.
  Renderer(const SensorModel& sensor, const Scenario& scenario);
  ~Renderer();
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // The ROI-sized image type this renderer produces.
  int image_type() const;  // CV_8UC1 or CV_16UC1
  cv::Size image_size() const;
  const Roi& roi() const;

  // Static sensor at scenario.T_B_S. `image` is reallocated only if its size
  // or type is wrong. truth may be null (faster: no ground truth vectors).
  void render_into(cv::Mat& image, GroundTruth* truth = nullptr);
  // Moving sensor: every ROI column with its own pose (rolling readout).
  void render_into(const SensorPoseFn& T_B_S_at, cv::Mat& image, GroundTruth* truth = nullptr);

  // For a simulated camera: change the frame index (fresh noise) and the
  // static pose between frames without re-validating.
  void set_frame_index(std::uint64_t frame_index);
  void set_sensor_pose(const Transform& T_B_S);
  // A new ROI (full-frame; must lie inside the image, else
  // std::invalid_argument). Buffers grow at most once to the largest ROI.
  void set_roi(const Roi& roi);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

RenderResult render(const SensorModel& sensor, const Scenario& scenario);
RenderResult render(const SensorModel& sensor, const Scenario& scenario,
                    const SensorPoseFn& T_B_S_at);

// Scenario files (YAML, keys in sim/README.md). Unknown keys are
// refused; every error names the file and the key.
// The keys of a render scenario with their ranges (parse_scenario checks the
// whole file against it first; `seamtrack schema scenario` prints it).
const FileSchema& scenario_schema();
Scenario parse_scenario(const ConfigNode& root);
Scenario load_scenario(const std::filesystem::path& file);
// The scenario as JSON text (for ground-truth files), deterministic.
std::string scenario_to_json(const Scenario& scenario);

// Writes image (PNG, 8 or 16 bit) and ground truth (JSON) as
// <dir>/<stem>.png and <dir>/<stem>.json; throws std::runtime_error.
void save_rendered(const RenderResult& result, const std::filesystem::path& dir,
                   const std::string& stem);

}  // namespace seamtrack::sim
