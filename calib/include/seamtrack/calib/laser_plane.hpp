// Laser-plane calibration from stripe images of a flat target at several
// known poses.
//
// Each view gives the stripe's sub-pixel pixels (from vision's
// StripeExtractor) and the target's plane z_P = 0 as T_S_P (the target's
// pose in S through the sensor's camera frame, e.g. from a printed pattern
// seen with the laser off and solvePnP, or from the robot). Every stripe
// pixel's viewing ray (exact camera model) meets the target plane in a 3D
// point; a total-least-squares plane through the points of all views, with
// iterative rejection of points beyond 4 sigma, is the laser plane in S.
// sigma: from the residual scatter, assuming independent point errors (errors
// of the target poses are shared by a whole stripe and show up as per-view
// offsets, which the report lists).
// Degenerate sets (all stripes on one line: one pose, or parallel targets at
// one height) are refused with what to add. A view that disagrees with the
// rest (its points far from the plane of the other views: an image of
// another scene, a wrong target pose) is named and left out; more than 30 %
// such views refuse the set.
//
// Units mm, rad; pixels full frame. Tools only (allocates); thread safe.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "seamtrack/core/schema.hpp"
#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::calib {

struct LaserPlaneView {
  std::string label;
  Transform T_S_P = Transform::Identity();  // the target; its surface is z_P = 0
  std::vector<Eigen::Vector2d> stripe_uv;   // full-frame pixels on the stripe
};

struct LaserPlaneOptions {
  double reject_sigma = 4.0;
  int min_views = 3;
  int min_points_per_view = 20;
  double min_spread_mm = 0.5;  // across-line spread of all points needed (1-sigma)
};

struct LaserPlaneResult {
  bool ok = false;
  std::string error;
  LaserPlane plane;         // n_S (unit, n . x_S > 0), d_mm
  double sigma_d_mm = 0.0;  // of the plane's offset at the points' centroid
  // Tilt 1-sigma about the in-plane axis across the stripes [0] and about the
  // stripes' mean direction [1].
  Eigen::Vector2d sigma_tilt_deg = Eigen::Vector2d::Zero();
  double rms_mm = 0.0;  // point-to-plane RMS (inliers)
  int points_used = 0;
  int points_rejected = 0;
  std::vector<double> view_offset_mm;       // mean signed distance of each view's points
  std::vector<std::string> rejected_views;  // views left out: they disagree with the rest
  double angle_to_nominal_deg = 0.0;        // between n_S and the model's previous normal
  std::vector<std::string> warnings;
};

// Stripe pixels of one full-frame image through vision::StripeExtractor
// (default parameters); columns without a line are skipped.
std::vector<Eigen::Vector2d> extract_stripe_pixels(const cv::Mat& image, const SensorModel& sensor);

// The keys of a views file, as the reader enforces them (`seamtrack schema
// laser-plane-views`; the table is in calib/doc/files.md).
const FileSchema& laser_plane_views_schema();

// Views file (YAML): views: [{T_S_P: {t_mm, q_wxyz}, image: FILE.png} or
// {T_S_P, stripe_px: [[u, v], ...]}]; images are read relative to the file
// and their stripes extracted. The whole file passes the schema first; then
// one of image / stripe_px per view, the image's size and the pixels inside
// the sensor's image. Throws ConfigError naming file and key.
std::vector<LaserPlaneView> load_laser_plane_views(const std::filesystem::path& file,
                                                   const SensorModel& sensor);

// Synthetic views: flat plates (vision's renderer) at `views` poses (heights
// z_S in -3..3 mm, tilts up to 15 deg), rendered with `truth` (the sensor with
// the true laser plane). Images are full-frame 8-bit.
struct SyntheticLaserPlaneSet {
  std::vector<cv::Mat> images;
  std::vector<Transform> T_S_P;
};
SyntheticLaserPlaneSet make_laser_plane_set(const SensorModel& truth, int views,
                                            std::uint64_t seed);

LaserPlaneResult calibrate_laser_plane(const std::vector<LaserPlaneView>& views,
                                       const SensorModel& sensor,
                                       const LaserPlaneOptions& options = {});

}  // namespace seamtrack::calib
