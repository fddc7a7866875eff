// Ceres cost functors of the hand-eye calibration (internal to seamtrack::calib;
// the tests include it for gradient checks).
//
// Parameter blocks (all in mm and Eigen quaternion order x, y, z, w):
//   q_N_S[4], t_N_S[3]   the sensor tool frame in the flange frame (unknown)
//   p_B[3]               the fixed feature point in the base frame (point-based)
//   q_B_T[4], t_B_T[3]   the calibration board in the base frame (pose-based)
//   e[6]                 the standardised error of one flange pose: the true
//                        flange pose is T_B_N * P(L e), P(xi) p = R(omega) p + v,
//                        xi = [omega (rad); v (mm)] a body twist in N, L the
//                        lower-triangular square root of its covariance, so
//                        e ~ N(0, I) a priori (errors in variables).
// Residuals are whitened (divided by their 1-sigma), so a residual of 1 is one
// standard deviation.
#pragma once

#include <ceres/rotation.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>

#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/core/transform.hpp"

namespace seamtrack::calib::detail {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

// p_N = P(L e)^-1 * T_B_N^-1 * p_B for a flange pose with standardised error e.
template <typename T>
Eigen::Matrix<T, 3, 1> base_to_perturbed_flange(const Transform& T_N_B, const Matrix6d& L,
                                                const T* e, const Eigen::Matrix<T, 3, 1>& p_B) {
  Eigen::Matrix<T, 6, 1> e_vec;
  for (int i = 0; i < 6; ++i) e_vec[i] = e[i];
  const Eigen::Matrix<T, 6, 1> xi = L.cast<T>() * e_vec;
  const Eigen::Matrix<T, 3, 1> p_N_nominal =
      T_N_B.linear().cast<T>() * p_B + T_N_B.translation().cast<T>();
  const Eigen::Matrix<T, 3, 1> shifted = p_N_nominal - xi.template tail<3>();
  // R(omega)^T * shifted = R(-omega) * shifted.
  const T minus_omega[3] = {-xi[0], -xi[1], -xi[2]};
  Eigen::Matrix<T, 3, 1> p_N;
  ceres::AngleAxisRotatePoint(minus_omega, shifted.data(), p_N.data());
  return p_N;
}

// p_S = T_N_S^-1 * p_N.
template <typename T>
Eigen::Matrix<T, 3, 1> flange_to_sensor(const T* q_N_S, const T* t_N_S,
                                        const Eigen::Matrix<T, 3, 1>& p_N) {
  const Eigen::Map<const Eigen::Quaternion<T>> q(q_N_S);
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_N_S);
  return q.conjugate() * (p_N - t);
}

// Point-based hand-eye: the sensor measures p_S of the fixed feature p_B.
// Residual (3) = W (predicted p_S - measured p_S), W the inverse square root
// of the measurement covariance (PointObservation::whitening_S).
struct PointHandEyeCost {
  PointHandEyeCost(const Transform& T_B_N, const Matrix6d& L, const Eigen::Vector3d& p_S,
                   const Eigen::Matrix3d& W)
      : T_N_B_(T_B_N.inverse()), L_(L), p_S_(p_S), W_(W) {}

  template <typename T>
  bool operator()(const T* q_N_S, const T* t_N_S, const T* p_B, const T* e, T* residual) const {
    const Eigen::Matrix<T, 3, 1> p_B_vec(p_B[0], p_B[1], p_B[2]);
    const Eigen::Matrix<T, 3, 1> p_N = base_to_perturbed_flange(T_N_B_, L_, e, p_B_vec);
    const Eigen::Matrix<T, 3, 1> predicted = flange_to_sensor(q_N_S, t_N_S, p_N);
    const Eigen::Matrix<T, 3, 1> d = predicted - p_S_.cast<T>();
    const Eigen::Matrix<T, 3, 1> w = W_.cast<T>() * d;
    for (int i = 0; i < 3; ++i) residual[i] = w[i];
    return true;
  }

  Transform T_N_B_;
  Matrix6d L_;
  Eigen::Vector3d p_S_;
  Eigen::Matrix3d W_;
};

// Prior of one flange pose's standardised error: residual (6) = e.
struct PosePriorCost {
  template <typename T>
  bool operator()(const T* e, T* residual) const {
    for (int i = 0; i < 6; ++i) residual[i] = e[i];
    return true;
  }
};

// OpenCV's camera model (pinhole, radial k1..k6 rational, tangential p1 p2),
// the templated twin of SensorModel::project_K (tests compare the two).
struct CameraParams {
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
  std::array<double, 8> dist{};
  static CameraParams from(const CameraIntrinsics& c) { return {c.fx, c.fy, c.cx, c.cy, c.dist}; }

  template <typename T>
  Eigen::Matrix<T, 2, 1> project(const Eigen::Matrix<T, 3, 1>& p_K) const {
    const T x = p_K[0] / p_K[2];
    const T y = p_K[1] / p_K[2];
    const T r2 = x * x + y * y;
    const T num = 1.0 + r2 * (dist[0] + r2 * (dist[1] + r2 * dist[4]));
    const T den = 1.0 + r2 * (dist[5] + r2 * (dist[6] + r2 * dist[7]));
    const T radial = num / den;
    const double p1 = dist[2], p2 = dist[3];
    const T xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    const T yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    return {fx * xd + cx, fy * yd + cy};
  }
};

// Pose-based hand-eye: the sensor's camera sees board corner p_T (board frame
// T) at pixel uv. Residual (2) = (predicted uv - measured uv) / sigma_px.
struct BoardReprojectionCost {
  BoardReprojectionCost(const Transform& T_B_N, const Matrix6d& L, const Transform& T_K_S,
                        const CameraParams& camera, const Eigen::Vector3d& p_T,
                        const Eigen::Vector2d& uv, double sigma_px)
      : T_N_B_(T_B_N.inverse()),
        L_(L),
        T_K_S_(T_K_S),
        camera_(camera),
        p_T_(p_T),
        uv_(uv),
        inv_sigma_(1.0 / sigma_px) {}

  template <typename T>
  bool operator()(const T* q_N_S, const T* t_N_S, const T* q_B_T, const T* t_B_T, const T* e,
                  T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q_board(q_B_T);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_board(t_B_T);
    const Eigen::Matrix<T, 3, 1> p_B = q_board * p_T_.cast<T>() + t_board;
    const Eigen::Matrix<T, 3, 1> p_N = base_to_perturbed_flange(T_N_B_, L_, e, p_B);
    const Eigen::Matrix<T, 3, 1> p_S = flange_to_sensor(q_N_S, t_N_S, p_N);
    const Eigen::Matrix<T, 3, 1> p_K =
        T_K_S_.linear().cast<T>() * p_S + T_K_S_.translation().cast<T>();
    if (!(p_K[2] > 1e-6)) return false;
    const Eigen::Matrix<T, 2, 1> uv = camera_.project(p_K);
    residual[0] = (uv[0] - uv_[0]) * inv_sigma_;
    residual[1] = (uv[1] - uv_[1]) * inv_sigma_;
    return true;
  }

  Transform T_N_B_;
  Matrix6d L_;
  Transform T_K_S_;
  CameraParams camera_;
  Eigen::Vector3d p_T_;
  Eigen::Vector2d uv_;
  double inv_sigma_;
};

}  // namespace seamtrack::calib::detail
