// A cross-check renderer for vision_tests, deliberately unlike sim/'s: it
// follows only the sensor model (pinhole camera with OpenCV distortion, laser
// plane, ROI) and the joints' cross-sections (sim::cross_section, the seam
// definitions of docs/conventions.md via sim::seam_feature_W), and shares no
// rendering code with sim/.
//
// Per ROI pixel it casts n x n sub-pixel rays (its own fixed-point inverse of
// the distortion, a ray table built once per sensor), intersects each with
// the workpiece's prism (the cross-section extruded along x_W: a 2D
// intersection in W's y-z plane), and lights the first hit with
//   peak * exp(-d^2 / (2 sheet_sigma^2)) * max(0, cos incidence)
// where d is the hit's distance from the laser plane and the incidence is
// that of the laser ray from the fan's origin (a wall of a workpiece whose
// wall_optics are shiny: factor 1 wherever it is lit, a sheared edge sending
// the light to the camera; every other optics key is ignored); a hit the laser cannot reach
// (the segment to the fan's origin crosses the cross-section) is dark. The
// sub-pixel values are averaged (a box pixel). Then a background (a level
// plus a linear ramp across the columns), a multiplicative per-pixel
// log-normal speckle on the laser light, Gaussian read noise, rounding and
// clipping to 8 bit. No PSF, no shot noise, no blooming: a different habit
// from sim/'s on purpose. Pixels whose centre ray's hit lies farther than
// kPruneSigmas sheet sigmas from the laser plane (and whose 8 neighbours' do
// too) get the background only.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/transform.hpp"
#include "seamtrack/sim/workpiece.hpp"

namespace seamtrack::vision::xrender {

struct Scene {
  sim::Workpiece workpiece;
  Transform T_S_W = Transform::Identity();
  // The laser fan's origin, in S: on the laser plane, 100 mm before the S
  // origin along -z_S (the sensor's standoff, docs/sensor-model.md).
  Eigen::Vector3d laser_origin_S{0.0, 0.0, -100.0};
  double sheet_sigma_mm = 0.035;  // Gaussian thickness of the laser sheet (1 sigma)
  double peak = 200.0;            // 8-bit units on a face square to the laser, on the plane
  double background = 8.0;        // level at column 0
  double background_ramp = 0.0;   // added across the ROI's width (linear)
  double speckle_sigma = 0.0;     // log-normal speckle: factor exp(s N - s^2 / 2)
  double read_noise = 0.0;        // Gaussian, 8-bit units
  std::uint64_t noise_seed = 1;
  int supersample = 3;  // n x n rays per pixel
};

// The camera rays of every ROI sub-pixel: unit directions in S, row-major
// over (row, sub-row, column, sub-column). Built once per sensor model and n.
class RayTable {
 public:
  RayTable(const SensorModel& model, int supersample);
  const Eigen::Vector3d& ray(int roi_row, int roi_col, int sub_r, int sub_c) const;
  const Eigen::Vector3d& centre_ray(int roi_row, int roi_col) const;
  const Eigen::Vector3d& camera_S() const { return camera_S_; }
  int supersample() const { return n_; }
  const Roi& roi() const { return roi_; }
  // Largest |distort(undistort(p)) - p| over the table (normalised
  // coordinates), by this file's own forward distortion model.
  double max_inverse_residual() const { return max_residual_; }

 private:
  Roi roi_;
  int n_ = 3;
  Eigen::Vector3d camera_S_;
  std::vector<Eigen::Vector3d> rays_;
  std::vector<Eigen::Vector3d> centre_;
  double max_residual_ = 0.0;
};

// The 8-bit ROI image of a scene.
cv::Mat render(const RayTable& rays, const SensorModel& model, const Scene& scene);

// The seam point of the scene's workpiece in S (sim::seam_feature_W placed by T_S_W).
Eigen::Vector3d seam_point_S(const Scene& scene);

}  // namespace seamtrack::vision::xrender
