// Synthetic calibration data with ground truth, for tests, the accuracy
// runner and the committed sets in testdata/calib/.
//
// Robot poses have a realistic spread (the tool tilted 10-35 deg about random
// axes, turned about z_S), the robot's joint noise (default 0.01 deg) enters
// through the forward kinematics when a RobotKinematics is given, otherwise as
// the equivalent flange-pose noise of an RX-class arm; sensor points get
// 0.02 mm noise, pixels 0.1 px; a few observations are made outliers.
//
// Deterministic for a given seed (std::mt19937_64). Units mm, rad.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::calib {

// Forward kinematics T_B_N(q) of a 6-axis arm (q in rad). Optional: without
// it the generator perturbs flange poses directly.
using ForwardKinematics = std::function<Transform(const Vector6d& q_rad)>;
// Inverse kinematics nearest a seed (optional; numeric_ik on fk otherwise).
using InverseKinematics =
    std::function<std::optional<Vector6d>(const Transform& T_B_N, const Vector6d& seed)>;

// Square root of the flange twist covariance for joint noise sigma_q at q
// (the body Jacobian by central differences of fk, times sigma_q).
Matrix6d joint_noise_sqrt_cov(const ForwardKinematics& fk, const Vector6d& q_rad,
                              double sigma_q_rad);

// Joint angles reaching T_B_N_target by damped Newton from q_seed; nullopt if
// it does not converge to 1e-9 mm / rad.
std::optional<Vector6d> numeric_ik(const ForwardKinematics& fk, const Transform& T_B_N_target,
                                   const Vector6d& q_seed);

struct SyntheticOptions {
  double joint_sigma_deg = 0.01;
  double point_sigma_mm = 0.02;
  double pixel_sigma_px = 0.1;
  int outliers = 2;            // observations turned into outliers
  double outlier_mm = 1.5;     // size of a point outlier (in the laser plane) / pose outlier
  double tilt_min_deg = 10.0;  // tool tilt away from the nominal orientation
  double tilt_max_deg = 35.0;
  double turn_max_deg = 60.0;  // turn about z_S
  // Where the point feature appears in the sensor's view (laser plane, mm):
  // y_S within +-fov_half_width_mm, z_S within [fov_depth_min_mm,
  // fov_depth_max_mm]; uniformly, or (fov_corners) at the four corners of
  // that rectangle in turn, which is the design that determines the rotation
  // of T_N_S best (the largest lever arms).
  double fov_half_width_mm = 5.0;
  double fov_depth_min_mm = -4.0;
  double fov_depth_max_mm = 4.0;
  bool fov_corners = false;
  // Board sets: the board centre's spread about the S origin seen from the
  // camera (K axes, half-ranges, mm).
  Eigen::Vector3d board_spread_mm = Eigen::Vector3d(1.0, 0.5, 2.0);
  // Without kinematics: flange-pose noise equivalent to joint_sigma_deg on an
  // RX-class arm (rotation sqrt(2) * sigma_q, translation sigma_q * 650 mm).
  double equivalent_lever_mm = 650.0;
  // Explicit flange-pose noise per axis (used without kinematics when both
  // are >= 0, instead of the equivalent of joint_sigma_deg).
  double flange_rot_sigma_deg = -1.0;
  double flange_trans_sigma_mm = -1.0;
  ForwardKinematics fk;                // optional
  InverseKinematics ik;                // optional, used with fk
  Vector6d q_seed = Vector6d::Zero();  // start of the IK (a pose above the work)
  // Feature: a corner on the laser line (x_S = 0) or a sphere centre.
  bool sphere = false;
  double sphere_radius_mm = 5.0;
  // Degenerate sets for tests.
  bool rotate_about_one_axis = false;  // all rotations about z_S
  bool no_rotation = false;
  bool feature_on_a_line = false;  // the feature always at z_S = 0
};

struct SyntheticPointSet {
  Transform T_N_S_true;
  Eigen::Vector3d p_B_true;
  std::vector<PointObservation> observations;
  std::vector<bool> is_outlier;
  std::vector<Vector6d> q_rad;  // measured joints (when fk is given)
  // Sphere sets: the profile points of each pose (S) and the side.
  std::vector<std::vector<Eigen::Vector3d>> profiles_S;
  std::vector<int> sphere_side;
};

struct ChessboardSpec {
  int cols = 7;  // inner corners along x_T
  int rows = 4;  // inner corners along y_T
  double square_mm = 1.0;
  std::vector<Eigen::Vector3d> corners_T() const;  // row-major, OpenCV's order
};

struct SyntheticBoardSet {
  Transform T_N_S_true;
  Transform T_B_T_true;
  std::vector<BoardObservation> observations;
  std::vector<bool> is_outlier;
  std::vector<Transform> T_K_T_true;  // board pose in the camera per image
  std::vector<Vector6d> q_rad;
};

// Default true sensor mounting of the synthetic sets.
Transform synthetic_T_N_S();

SyntheticPointSet make_point_set(int poses, std::uint64_t seed,
                                 const SyntheticOptions& options = {});

SyntheticBoardSet make_board_set(int poses, std::uint64_t seed, const SensorModel& sensor,
                                 const ChessboardSpec& board = {},
                                 const SyntheticOptions& options = {});

// Observations from given true flange poses (a pose plan driven through the
// simulator): the robot reports each pose with its noise (joints through fk
// when options.fk is given, else flange noise), the sensor sees the feature
// with options.point_sigma_mm in the laser plane (x_S = 0 of the default
// model: none across it) or the board's corners with pixel noise;
// options.outliers are added as in make_point_set / make_board_set.
SyntheticPointSet observe_point_poses(const std::vector<Transform>& T_B_N_true,
                                      const Transform& T_N_S_true, const Eigen::Vector3d& p_B_true,
                                      std::uint64_t seed, const SyntheticOptions& options = {});
SyntheticBoardSet observe_board_poses(const std::vector<Transform>& T_B_N_true,
                                      const Transform& T_N_S_true, const Transform& T_B_T_true,
                                      const SensorModel& sensor, std::uint64_t seed,
                                      const ChessboardSpec& board = {},
                                      const SyntheticOptions& options = {});

}  // namespace seamtrack::calib
