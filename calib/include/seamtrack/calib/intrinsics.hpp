// Camera intrinsics of the sensor from chessboard images (OpenCV), and the
// chessboard detection and synthetic chessboard rendering it needs.
//
// The result replaces camera.{fx, fy, cx, cy, dist} of a sensor model; the
// rest (T_S_K, laser plane, readout, ROI) is kept from the model given. With
// the sensor's narrow field of view (about 7 x 4 deg) the high-order radial
// terms are not observable, so k3 is fixed at 0 by default and k2 can be;
// the principal point is kept from the model by default for the same reason.
//
// Board convention: inner corners cols x rows, square_mm pitch, corner (0, 0)
// at the board origin, the square diagonally outside corner 0 is black.
// With cols + rows odd the pattern is not symmetric under a half turn, and
// detections are reordered so that corner 0 is always the same physical
// corner (needed for hand-eye sets from images).
//
// Pixels are full-frame. Tools only (allocates); thread safe.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::calib {

struct ChessboardDetection {
  bool found = false;
  std::vector<Eigen::Vector2d> uv;  // cols x rows corners, row-major in board order
  std::string error;
};

ChessboardDetection detect_chessboard(const cv::Mat& gray, const ChessboardSpec& board);

// Renders the board (with a one-square white margin) seen by the sensor's
// camera at T_K_T, exact camera model, supersampled; 8-bit grey, 10 % black
// level, 90 % white.
cv::Mat render_chessboard(const SensorModel& sensor, const ChessboardSpec& board,
                          const Transform& T_K_T, int supersample = 3);

struct IntrinsicsOptions {
  // Fixed parameters keep the input model's values.
  bool fix_k3 = true;
  bool fix_k2 = false;
  bool fix_k1 = false;
  bool fix_tangential = false;
  // The principal point is hardly observable in the sensor's narrow field of
  // view (a 24 px error on 12 synthetic views when free): kept from the model
  // unless freed.
  bool fix_principal_point = true;
  int min_images = 6;
};

struct IntrinsicsResult {
  bool ok = false;
  std::string error;
  CameraIntrinsics camera;
  CameraIntrinsics sigma;  // 1-sigma of each value (OpenCV's, from the residuals)
  double rms_px = 0.0;     // reprojection RMS over all corners
  std::vector<double> per_image_rms_px;
  std::vector<std::string> used, rejected;  // image names
  std::vector<std::string> warnings;
};

// images: (name, 8-bit grey image) pairs of the full frame.
IntrinsicsResult calibrate_intrinsics(const std::vector<std::pair<std::string, cv::Mat>>& images,
                                      const ChessboardSpec& board, const SensorModel& base,
                                      const IntrinsicsOptions& options = {});

}  // namespace seamtrack::calib
