// The sensor model: camera, laser plane, readout timing and ROI of one
// physical sensor (sensor.yaml, docs/conventions.md, "Files").
//
// Frames: S sensor tool frame (laser plane nominally x_S = 0, z_S towards the
// workpiece, origin at the nominal standoff point), K camera optical frame
// (OpenCV). Pixel coordinates are full-frame sensor coordinates, whatever the
// ROI. Units: mm, rad, ns.
//
// The camera model is OpenCV's (pinhole + radial/tangential distortion, and
// the rational k4..k6 terms when 8 coefficients are given), implemented here
// exactly so that renderer, vision and calibration share one definition.
// A SensorModel is a plain value: copy it freely; const methods are thread
// safe and do not allocate.
#pragma once

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "seamtrack/core/config.hpp"
#include "seamtrack/core/schema.hpp"
#include "seamtrack/core/time.hpp"
#include "seamtrack/core/transform.hpp"

namespace seamtrack {

struct ImageSize {
  int width = 0;   // columns
  int height = 0;  // rows
};

// Region of interest in full-frame pixel coordinates.
struct Roi {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
  bool operator==(const Roi&) const = default;
  bool inside(const ImageSize& image) const {
    return x >= 0 && y >= 0 && width > 0 && height > 0 && x + width <= image.width &&
           y + height <= image.height;
  }
};

struct CameraIntrinsics {
  double fx = 0.0;  // px
  double fy = 0.0;  // px
  double cx = 0.0;  // px, full-frame
  double cy = 0.0;  // px, full-frame
  // OpenCV order k1, k2, p1, p2, k3, k4, k5, k6 (k4..k6: rational model).
  std::array<double, 8> dist{};
  int dist_count = 5;  // 4, 5 or 8, as given in the file
};

struct LaserPlane {
  Eigen::Vector3d n_S = Eigen::Vector3d::UnitX();  // unit normal, in S
  double d_mm = 0.0;                               // points p_S with n_S . p_S = d_mm
};

// Column-wise rolling readout (docs/conventions.md, "Time"): with an ROI of W columns
// and H rows the readout takes T_ro = full_frame * (W / columns) * (H / rows),
// and ROI column c is sampled at t_start + (c + 0.5) * T_ro / W.
struct ReadoutModel {
  double full_frame_ms = 3.5;
  int columns = 512;
  int rows = 256;

  Nanos readout_ns(const Roi& roi) const;
  // Offset (ns) from t_start to the sample time of a (sub-pixel) ROI column.
  double column_offset_ns(double roi_column, const Roi& roi) const;
};

struct SensorModel {
  std::string source;  // file it was loaded from (for messages)
  ImageSize image{512, 256};
  CameraIntrinsics camera;
  Transform T_S_K = Transform::Identity();
  LaserPlane laser_plane_S;
  ReadoutModel readout;
  Roi roi{0, 0, 512, 256};

  // Applies the distortion model to normalised coordinates (x/z, y/z).
  Eigen::Vector2d distort(const Eigen::Vector2d& xy) const;
  // Inverts distort() by Newton's method to 1e-14 (not OpenCV's five
  // fixed-point steps). Returns nullopt if it does not converge.
  std::optional<Eigen::Vector2d> undistort(const Eigen::Vector2d& xy_distorted) const;

  // p_K -> full-frame pixel; nullopt for points at or behind the camera.
  std::optional<Eigen::Vector2d> project_K(const Eigen::Vector3d& p_K) const;
  std::optional<Eigen::Vector2d> project_S(const Eigen::Vector3d& p_S) const;

  // Unit viewing ray of a full-frame pixel, in K.
  std::optional<Eigen::Vector3d> ray_K(const Eigen::Vector2d& uv) const;
  // Pixel -> ray -> intersection with the laser plane, in S (the exact
  // triangulation that fast paths are checked against).
  std::optional<Eigen::Vector3d> triangulate(const Eigen::Vector2d& uv) const;

  Eigen::Vector3d camera_centre_S() const { return T_S_K.translation(); }
};

// The keys of sensor.yaml with their physical ranges (the reader enforces
// them; `seamtrack schema sensor` prints them; README.md lists them).
const FileSchema& sensor_model_schema();

// Loads and validates against sensor_model_schema() and the checks below;
// throws ConfigError naming the file, key and reason.
SensorModel load_sensor_model(const std::filesystem::path& file);
// The ROI map of an input file ({x, y, width, height}, full-frame pixels:
// the sensor model's `roi`, a scenario's): x, y in 0..65535 and a size in
// 1..65535, each refused naming its key. Whether it lies inside an image is
// the caller's check. With origin_optional, a missing x or y is 0 (the
// daemon's config lets an ROI that starts at the image corner leave them out).
Roi read_roi(const ConfigNode& node, bool origin_optional = false);
SensorModel parse_sensor_model(const ConfigNode& root);

// Checks what the loader cannot see key by key: ROI inside the image, unit
// normal, camera in front of the plane, ... Throws ConfigError.
void validate_sensor_model(const SensorModel& model);

// Writes a model in the sensor.yaml form (round-trips exactly).
std::string sensor_model_to_yaml(const SensorModel& model);
void save_sensor_model(const SensorModel& model, const std::filesystem::path& file);

// Figures a user checks a sensor by (seamtrack sensor check).
struct SensorFigures {
  double standoff_mm = 0.0;              // camera centre to S origin
  double triangulation_angle_deg = 0.0;  // between the camera axis and the laser plane's z_S
  double depth_near_mm = 0.0;            // z_S at row 0 / last row, centre column
  double depth_far_mm = 0.0;
  double width_near_mm = 0.0;  // y_S span of the full width, at the near / centre / far row
  double width_centre_mm = 0.0;
  double width_far_mm = 0.0;
  // mm per pixel across (along a row, y_S) and in depth (along a column, z_S)
  // at the centre and the four corners: centre, TL, TR, BL, BR.
  std::array<double, 5> mm_per_px_across{};
  std::array<double, 5> mm_per_px_depth{};
  double readout_full_ms = 0.0;
  double readout_roi_ms = 0.0;
};
SensorFigures compute_sensor_figures(const SensorModel& model);

}  // namespace seamtrack
