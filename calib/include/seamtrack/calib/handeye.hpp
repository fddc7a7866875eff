// Hand-eye calibration of the sensor tool frame T_N_S (flange N -> sensor S).
//
// Two methods, one result type:
//  * point-based: at M robot poses the sensor measures one fixed feature (a
//    sphere centre, a corner, a seam point) at p_S; unknowns T_N_S and the
//    feature's p_B; residual T_N_S^-1 * T_B_N^-1 * p_B - p_S.
//  * pose-based: the sensor's camera sees a chessboard fixed in the cell;
//    closed-form start with OpenCV calibrateHandEye (PARK and ANDREFF only:
//    TSAI/HORAUD/DANIILIDIS are wrong on some motion sets in OpenCV 4.6), then
//    a refinement on pixel reprojection error jointly over T_N_S and T_B_T.
// Both are solved with Ceres (rotation on EigenQuaternionManifold) as an
// errors-in-variables problem: each flange pose has a 6-dof correction with a
// prior from its stated uncertainty, so noise of the robot enters the
// covariance honestly. Outliers are found with a Cauchy loss, flagged per
// observation (chi-square test against the robust scale of the residuals)
// and left out of the final least-squares solve; the residual variance
// sigma^2 = SSR / (m - n) of that solve is checked against the stated noise
// (a warning either way) and scales the covariance, reported as 1-sigma in
// mm and degrees.
// An observability check (singular values of the whitened Jacobian, parameter
// correlations) refuses degenerate sets with a message naming the missing
// motion.
//
// Units: mm, rad (degrees only in the *_deg fields). Frames in every name.
// Pure functions: no threads, clocks or I/O; thread safe; they allocate.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/transform.hpp"

namespace seamtrack::calib {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// Uncertainty of a flange pose T_B_N: the true pose is T_B_N * P(xi) with the
// body twist xi = [omega (rad); v (mm)] in N, xi = L * e, e ~ N(0, I).
// pose_sqrt_cov is L (any square root of the twist covariance works).
Matrix6d flange_pose_sqrt_cov(double sigma_rot_rad, double sigma_trans_mm);

struct PointObservation {
  Transform T_B_N = Transform::Identity();
  Matrix6d pose_sqrt_cov = Matrix6d::Zero();
  Eigen::Vector3d p_S = Eigen::Vector3d::Zero();  // measured feature, mm
  // 1-sigma of p_S in the laser plane (y_S, z_S) and across it (along
  // plane_normal_S, about x_S). A point measured on the laser line has no
  // noise across the plane: sigma_across_mm = 0 (the estimator uses a floor
  // of kMinAcrossSigmaMm: an exact constraint has no finite weight). Negative:
  // sigma_mm on all three axes (a sphere centre, a point from elsewhere).
  double sigma_mm = 0.02;
  double sigma_across_mm = -1.0;
  Eigen::Vector3d plane_normal_S = Eigen::Vector3d::UnitX();
  std::string label;  // names it in messages ("data.yaml: observations[3]")

  // The measurement covariance of p_S (mm^2, S axes) and its inverse square
  // root (the residual whitening).
  Eigen::Matrix3d covariance_S() const;
  Eigen::Matrix3d whitening_S() const;
};

// Floor of the across-plane sigma of a point on the laser line (mm): the
// laser plane's own calibration error is of this order; 50 times below the
// in-plane noise, so the information it adds beside the robot noise
// (>= 0.02 mm at the feature) is below 0.1 %.
inline constexpr double kMinAcrossSigmaMm = 1e-3;

// A chessboard (or any planar target) seen by the sensor's camera.
struct BoardObservation {
  Transform T_B_N = Transform::Identity();
  Matrix6d pose_sqrt_cov = Matrix6d::Zero();
  std::vector<Eigen::Vector3d> p_T;  // corners in the board frame T (z_T = 0), mm
  std::vector<Eigen::Vector2d> uv;   // their full-frame pixels, same order
  double sigma_px = 0.1;             // 1-sigma of each pixel coordinate
  std::string label;
};

struct HandEyeOptions {
  bool robust = true;                  // Cauchy loss + outlier rejection
  double outlier_probability = 0.999;  // chi-square quantile of the outlier test
  int min_observations = 6;            // fewer inliers: refused
  double max_outlier_fraction = 0.3;   // more outliers: refused
  // Observability: a direction whose 1-sigma exceeds refuse_* is refused,
  // one above warn_* warns. Rotations are compared through lever_mm.
  double lever_mm = 50.0;
  double warn_sigma_mm = 0.5;
  double refuse_sigma_mm = 5.0;
  double warn_correlation = 0.98;
  // The covariance is scaled by max(SSR / (m - n), min_covariance_scale).
  // 1 (default): by the residual variance, but never to sigmas smaller than
  // the stated noise implies. The residual variance of a 20-pose point set
  // has only ~45 degrees of freedom: it falls below 0.7, and the sigmas
  // below 84 % of their true value, in about 1 set of 16; a calibration
  // that claims more certainty than its inputs allow is the worse error.
  // 0: by the residual variance alone (sigmas that may fall below the stated noise).
  double min_covariance_scale = 1.0;
  // The noise check: the residual variance is compared with the stated noise
  // at this two-sided probability (its chi-square distribution with m - n
  // degrees of freedom); outside, a warning names the direction, and the
  // covariance is scaled by the estimated variance alone (no floor).
  double noise_check_probability = 0.997;
  std::optional<Transform> T_N_S_guess;  // skips the closed-form start
  int max_iterations = 100;
};

struct ObservationResidual {
  std::string label;
  // Measurement residual with the nominal flange pose (no correction): what a
  // classic hand-eye reports; mm (point) or px (board).
  double rms = 0.0;
  double max = 0.0;                  // largest residual component magnitude, mm or px
  double rms_fitted = 0.0;           // the same with the fitted flange-pose correction
  double chi2 = 0.0;                 // whitened squared residual incl. the pose correction
  double pose_correction_mm = 0.0;   // size of the flange-pose correction (translation)
  double pose_correction_deg = 0.0;  // and rotation
  bool outlier = false;
  int outlier_corners = 0;  // board: corners flagged within an inlier image
};

struct Observability {
  std::vector<std::string> parameter_names;  // e.g. "T_N_S.t_x_S"
  std::vector<double> singular_values;       // of the column-scaled whitened Jacobian, descending
  double weakest_sigma_mm = 0.0;          // 1-sigma along the weakest direction (rotations * lever)
  std::vector<double> weakest_direction;  // unit vector over parameter_names
  Eigen::MatrixXd correlation;            // of parameter_names
  bool degenerate = false;
  std::string diagnosis;  // the missing motion, in words
};

struct ClosedFormEstimate {
  std::string method;  // "PARK", "ANDREFF", "linear"
  Transform T_N_S = Transform::Identity();
  bool ok = false;
};

struct HandEyeResult {
  bool ok = false;
  std::string error;   // why it failed or was refused (names the observation where it can)
  std::string method;  // "point" or "board"

  Transform T_N_S = Transform::Identity();
  // 1-sigma of T_N_S along the S axes: position of the S origin (mm) and
  // rotation about x_S, y_S, z_S (deg); covariance [rot (rad); t (mm)] in S,
  // for the perturbation T_N_S_true = T_N_S * [exp(rot), t].
  Eigen::Vector3d sigma_t_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_rot_deg = Eigen::Vector3d::Zero();
  Matrix6d covariance_S = Matrix6d::Zero();

  Eigen::Vector3d p_B = Eigen::Vector3d::Zero();  // point-based: the feature
  Eigen::Vector3d sigma_p_B_mm = Eigen::Vector3d::Zero();
  Transform T_B_T = Transform::Identity();  // pose-based: the board

  double ssr = 0.0;                // whitened sum of squared residuals (inliers, final solve)
  int residual_count = 0;          // m
  int parameter_count = 0;         // n (incl. pose corrections)
  double residual_variance = 0.0;  // sigma^2 = SSR / (m - n)
  // The noise check. noise_scale = sqrt(residual_variance): the residuals'
  // 1-sigma in units of the stated noise (1 = the stated noise is right),
  // with noise_dof = m - n degrees of freedom; [noise_scale_low,
  // noise_scale_high] the range a right stated noise gives with
  // noise_check_probability. robust_scale: the median-based scale of the
  // robust stage (outliers cannot inflate it) that the outlier test is judged
  // against. covariance_scale: the variance factor applied to the covariance.
  double noise_scale = 0.0;
  int noise_dof = 0;
  double noise_scale_low = 0.0;
  double noise_scale_high = 0.0;
  double robust_scale = 1.0;
  std::string noise_verdict;  // "consistent", "stated noise too small", "stated noise too large"
  double covariance_scale = 1.0;
  double rms = 0.0;  // measurement residual RMS of the inliers, mm or px
  double max_residual = 0.0;
  std::vector<ObservationResidual> observations;
  int outlier_count = 0;
  Observability observability;
  std::vector<ClosedFormEstimate> closed_form;
  std::vector<std::string> warnings;
  std::vector<std::string> guidance;  // advice on poses to add
};

HandEyeResult calibrate_point_based(const std::vector<PointObservation>& observations,
                                    const HandEyeOptions& options = {});

HandEyeResult calibrate_pose_based(const std::vector<BoardObservation>& observations,
                                   const SensorModel& sensor, const HandEyeOptions& options = {});

// Closed-form T_N_S from board observations through solvePnP and OpenCV's
// calibrateHandEye (method "PARK" or "ANDREFF"). Returns ok = false with no
// throw if OpenCV cannot solve.
ClosedFormEstimate closed_form_pose_based(const std::vector<BoardObservation>& observations,
                                          const SensorModel& sensor, const std::string& method);

// Cramer-Rao lower bound of T_N_S at the truth: the inverse Fisher information
// of the unknowns ([rot_S, t_S] of T_N_S and p_B or T_B_T) with the stated
// noise of every observation (sensor points or pixels, and the flange-pose
// noise pose_sqrt_cov propagated to the measurement), marginalised over the
// other unknowns. No unbiased estimator can have a smaller covariance on these
// poses; sqrt(trace) of each 3x3 block bounds the RMS of |error|. Pass only
// the observations an estimator would keep (the inliers).
struct CramerRaoBound {
  bool ok = false;
  std::string error;
  Matrix6d covariance_S = Matrix6d::Zero();  // [rot (rad); t (mm)], as HandEyeResult
  Eigen::Vector3d sigma_t_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_rot_deg = Eigen::Vector3d::Zero();
  double rms_t_mm = 0.0;     // sqrt(trace) of the translation block
  double rms_rot_deg = 0.0;  // sqrt(trace) of the rotation block
};

// Point-based bound with the measurement covariance of each p_S (mm^2, S axes):
// sensor_cov_S[j] if given (same length as observations), else the
// observation's covariance_S(). A corner on the laser line has no noise
// across the plane: diag(0, s^2, s^2).
CramerRaoBound point_based_crlb(const std::vector<PointObservation>& observations,
                                const Transform& T_N_S, const Eigen::Vector3d& p_B,
                                const std::vector<Eigen::Matrix3d>& sensor_cov_S = {});

CramerRaoBound pose_based_crlb(const std::vector<BoardObservation>& observations,
                               const SensorModel& sensor, const Transform& T_N_S,
                               const Transform& T_B_T);

// The Fisher information the bounds above sum: of one point observation over
// [rot_S, t_S of T_N_S, p_B] (9 x 9; sensor_cov_S: nullptr for its
// covariance_S()), and of board observations over [rot_S, t_S, rot_B, t of
// T_B_T] (12 x 12), each pose's correction marginalised. Informations of
// different poses add, which is what a pose planner needs.
Eigen::MatrixXd point_information(const PointObservation& observation, const Transform& T_N_S,
                                  const Eigen::Vector3d& p_B,
                                  const Eigen::Matrix3d* sensor_cov_S = nullptr);
Eigen::MatrixXd pose_based_information(const std::vector<BoardObservation>& observations,
                                       const SensorModel& sensor, const Transform& T_N_S,
                                       const Transform& T_B_T);
// The bound of a summed information (rows 0-5: T_N_S). ok = false if singular.
CramerRaoBound bound_from_information(const Eigen::MatrixXd& information);

// Error of an estimate against the truth, in S axes: translation (mm) and the
// rotation vector (rad) of T_N_S_est^-1 * T_N_S_true.
struct PoseError {
  Eigen::Vector3d t_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rot_rad = Eigen::Vector3d::Zero();
};
PoseError pose_error_S(const Transform& T_N_S_est, const Transform& T_N_S_true);

// Chi-square quantile: x with P(X <= x) = probability (Wilson-Hilferty; within ~2 % for k >= 2 at p
// <= 0.999).
double chi2_quantile(int dof, double probability);

}  // namespace seamtrack::calib
