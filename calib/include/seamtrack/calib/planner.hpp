// Pose planner of the hand-eye calibration: which robot poses to take.
//
// The estimators are at their Cramer-Rao bound (handeye.hpp), so what decides
// the accuracy of T_N_S is the pose set. plan_poses draws random candidate
// poses within the limits (tilt and turn of the sensor, the feature or board
// inside the field of view and depth range, joint limits through the robot
// model or a flange workspace box, a minimum distance of the flange from the
// part) and chooses `poses` of them that minimise the predicted covariance of
// T_N_S (its Cramer-Rao bound with the stated noise): greedy forward
// selection, then exchange passes (swap a chosen pose for a candidate while
// that lowers the criterion). Criterion "A": the trace of the T_N_S
// covariance with rotations at lever_mm (as the observability check compares
// them); "D": its log-determinant (unit free). Informations of different poses
// add, so each candidate's is computed once.
//
// Point method: the feature (a corner, a seam point) at p_B is seen on the
// laser line: each candidate is a pixel of the image triangulated on the
// laser plane (a quarter of them near the image corners, where the lever arm
// for the rotation of T_N_S is largest) and a sensor orientation. Board
// method: the board (T_B_T) in front of the camera, all corners inside the
// image.
//
// The plan is as good as the approximate T_N_S and feature / board position
// it is given: a point candidate puts the feature on the laser plane of the
// approximate sensor; in the cell, jog along x_S until the laser line meets
// the feature (a shift along x_S does not change the design).
//
// Units mm, rad (degrees in *_deg). Deterministic for a seed. Tools only
// (allocates); thread safe.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace seamtrack::calib {

struct PlanOptions {
  std::string method = "point";  // "point" or "board"
  int poses = 20;
  int candidates = 2000;  // random candidates within the limits
  std::uint64_t seed = 1;
  std::string criterion = "A";  // "A" or "D"
  double lever_mm = 50.0;       // rotations in the A criterion, as in HandEyeOptions
  int exchange_passes = 6;
  // Limits. Tilt: the angle between z_S and the nominal viewing direction
  // (-part_normal_B for points; facing the board for boards); turn: about
  // z_S from the nominal orientation (x_S along x_B projected on the part).
  double tilt_min_deg = 0.0;
  double tilt_max_deg = 45.0;
  double turn_max_deg = 90.0;
  Eigen::Vector3d part_normal_B = Eigen::Vector3d::UnitZ();
  // The flange origin at least this far from the part's plane (through the
  // feature, or the board's plane), on its normal's side.
  double min_part_distance_mm = 100.0;
  std::optional<Eigen::AlignedBox3d> flange_box_B;  // the flange origin inside it
  double image_margin_px = 8.0;                     // the feature / corners this far inside
  // Board method: the board centre's spread about the S origin (K axes,
  // half-ranges, mm).
  Eigen::Vector3d board_spread_mm = Eigen::Vector3d(1.0, 0.5, 2.0);
  ChessboardSpec board;
  // Noise of the prediction: with a robot model, joint noise through its
  // body Jacobian; else the flange-pose noise (per axis).
  double joint_sigma_deg = 0.01;
  double flange_rot_sigma_deg = 0.014;
  double flange_trans_sigma_mm = 0.113;
  double sensor_sigma_mm = 0.02;  // in the laser plane (none across it)
  double pixel_sigma_px = 0.1;
};

struct PlannedPose {
  Transform T_B_N = Transform::Identity();        // the flange pose to command
  std::optional<Vector6d> q_rad;                  // joint angles (with a robot model)
  Eigen::Vector3d p_S = Eigen::Vector3d::Zero();  // point: where the feature appears
  Transform T_K_T = Transform::Identity();        // board: the board in the camera
  double tilt_deg = 0.0;
  double turn_deg = 0.0;
};

struct PosePlan {
  bool ok = false;
  std::string error;
  std::vector<PlannedPose> poses;  // the planned set
  // The first `poses` random candidates drawn uniformly within the same
  // limits (for points: the feature anywhere in the image).
  std::vector<PlannedPose> naive;
  CramerRaoBound predicted;        // of the planned set
  CramerRaoBound naive_predicted;  // of the naive set
  int candidates_tried = 0;
  int candidates_valid = 0;
  double criterion = 0.0;
  double naive_criterion = 0.0;
};

// T_N_S: the approximate mounting; p_B: the feature (point) or ignored;
// T_B_T: the board (board method) or ignored; kinematics: optional (joint
// limits, IK nearest its home, joint noise).
PosePlan plan_poses(const PlanOptions& options, const SensorModel& sensor, const Transform& T_N_S,
                    const Eigen::Vector3d& p_B, const Transform& T_B_T,
                    const robot::Kinematics* kinematics = nullptr);

// A lower bound on the rotation error of T_N_S that no point plan can beat,
// whatever its tilts, turns, joint limits or distances: the Cramer-Rao bound
// of a relaxed problem in which the feature's position in B is known. Then
// a pose measures p_S = exp(-omega) (R_S_N p_N + t_S_N) - v, to first order
// d p_S = [p_S]x omega - v, with the covariance Sigma(p_S) = S + sigma_r^2
// [w]x [w]x^T + sigma_t^2 I (S: the sensor noise in the laser plane, w =
// R_S_N p_N, the lever of the flange rotation noise): both depend on p_S
// only, not on the pose's orientation. Knowing p_B adds information, so the
// marginal information of omega of every real plan is at most the sum over
// its poses of the Schur complement of [[p]x, -I]^T Sigma^-1 [[p]x, -I] —
// the same for every plan with the same p_S. The bound is then the
// A-optimal design over the pixels of the image (a grid of grid_px, within
// image_margin_px of the edges) triangulated on the laser plane: weights
// over the grid, `poses` in all, by the multiplicative algorithm, with the
// convexity certificate 2 f(w) - max_k d_k(w) <= f* (f: the trace of the
// rotation covariance, d_k its derivative along pixel k), so the bound holds
// even where the iteration has not converged. Flange-pose noise
// (options.flange_rot_sigma_deg, flange_trans_sigma_mm, per axis) and
// options.sensor_sigma_mm, options.poses, options.image_margin_px.
struct PointRotationBound {
  bool ok = false;
  std::string error;
  double rms_rot_deg = 0.0;         // the certified lower bound of sqrt(trace)
  double design_rms_rot_deg = 0.0;  // that of the relaxed design found (>= the bound)
  Eigen::Vector3d sigma_rot_deg = Eigen::Vector3d::Zero();  // per axis of the design found
  int grid_points = 0;
  // Where the design found puts its poses (p_S, mm) and its share of them.
  std::vector<Eigen::Vector3d> support_p_S;
  std::vector<double> support_share;
};
PointRotationBound point_rotation_bound(const PlanOptions& options, const SensorModel& sensor,
                                        const Transform& T_N_S, double grid_px = 4.0);

}  // namespace seamtrack::calib
