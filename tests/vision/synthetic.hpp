// Test helpers of vision_tests: synthetic stripe images with known centres,
// exact analytic profiles, and the default sensor model. Not part of the
// library; every figure here is exact by construction.
#pragma once

#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <random>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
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

}  // namespace seamtrack::vision::test
