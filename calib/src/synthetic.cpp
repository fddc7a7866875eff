#include "seamtrack/calib/synthetic.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <optional>
#include <random>
#include <utility>

#include "seamtrack/calib/features.hpp"

namespace seamtrack::calib {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kJacobianStepRad = 1e-6;
constexpr int kIkIterations = 200;
constexpr double kIkTolerance = 1e-9;
constexpr double kImageMarginPx = 5.0;
constexpr int kMaxResamples = 1000;
constexpr double kOutlierPoseDeg = 0.2;
constexpr double kProfilePointPitchMm = 0.05;
constexpr double kProfileHalfArcDeg = 70.0;

Eigen::Vector3d log_rotation(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

// P(xi) p = R(omega) p + v.
Transform twist_transform(const Vector6d& xi) {
  Transform P = Transform::Identity();
  const double angle = xi.head<3>().norm();
  if (angle > 0.0) P.linear() = Eigen::AngleAxisd(angle, xi.head<3>() / angle).toRotationMatrix();
  P.translation() = xi.tail<3>();
  return P;
}

Vector6d pose_error(const Transform& T, const Transform& target) {
  const Transform D = T.inverse() * target;
  Vector6d e;
  e.head<3>() = log_rotation(D.linear());
  e.tail<3>() = D.translation();
  return e;
}

struct Rng {
  explicit Rng(std::uint64_t seed) : gen(seed) {}
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(gen); }
  double normal() { return std::normal_distribution<double>(0.0, 1.0)(gen); }
  Vector6d normal6() {
    Vector6d v;
    for (int i = 0; i < 6; ++i) v[i] = normal();
    return v;
  }
  std::mt19937_64 gen;
};

// Orientation of S for one pose: the nominal (z_S down, x_S along x_B)
// turned about z_S and tilted about a random horizontal axis of S.
Eigen::Matrix3d sensor_orientation(Rng& rng, const SyntheticOptions& o) {
  const Eigen::Matrix3d R_nominal = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  if (o.no_rotation) return R_nominal;
  const double turn = rng.uniform(-o.turn_max_deg, o.turn_max_deg) * kDegToRad;
  const Eigen::Matrix3d R_turn =
      Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  if (o.rotate_about_one_axis) return R_nominal * R_turn;
  const double phi = rng.uniform(-M_PI, M_PI);
  const Eigen::Vector3d axis(std::cos(phi), std::sin(phi), 0.0);
  const double tilt = rng.uniform(o.tilt_min_deg, o.tilt_max_deg) * kDegToRad;
  return R_nominal * R_turn * Eigen::AngleAxisd(tilt, axis).toRotationMatrix();
}

// The reported flange pose of a true one, with its uncertainty.
struct NoisyPose {
  Transform T_B_N;
  Matrix6d L;
  Vector6d q = Vector6d::Zero();
  bool ok = true;
};

NoisyPose observe_pose(const Transform& T_B_N_true, Rng& rng, const SyntheticOptions& o,
                       Vector6d* seed) {
  NoisyPose p;
  const double sq = o.joint_sigma_deg * kDegToRad;
  if (o.fk) {
    const auto q = o.ik ? o.ik(T_B_N_true, *seed) : numeric_ik(o.fk, T_B_N_true, *seed);
    if (!q) {
      p.ok = false;
      return p;
    }
    *seed = *q;
    p.q = *q + sq * rng.normal6();
    p.T_B_N = o.fk(p.q);
    p.L = joint_noise_sqrt_cov(o.fk, p.q, sq);
    return p;
  }
  p.L = o.flange_rot_sigma_deg >= 0.0 && o.flange_trans_sigma_mm >= 0.0
            ? flange_pose_sqrt_cov(o.flange_rot_sigma_deg * kDegToRad, o.flange_trans_sigma_mm)
            : flange_pose_sqrt_cov(std::sqrt(2.0) * sq, sq * o.equivalent_lever_mm);
  p.T_B_N = T_B_N_true * twist_transform(p.L * rng.normal6()).inverse();
  return p;
}

std::vector<std::size_t> pick_outliers(std::size_t n, int count, Rng& rng) {
  std::vector<std::size_t> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  std::shuffle(idx.begin(), idx.end(), rng.gen);
  idx.resize(std::min<std::size_t>(n, static_cast<std::size_t>(std::max(count, 0))));
  return idx;
}

// A feature point measured on the laser line: in-plane noise only (x_S = 0).
Eigen::Vector3d measured_on_the_line(const Eigen::Vector3d& p_S, Rng& rng,
                                     const SyntheticOptions& o) {
  return p_S +
         Eigen::Vector3d(0.0, o.point_sigma_mm * rng.normal(), o.point_sigma_mm * rng.normal());
}

// Appends one observation of a point set with its reported pose.
void add_point_observation(SyntheticPointSet& set, PointObservation ob, const NoisyPose& pose) {
  ob.T_B_N = pose.T_B_N;
  ob.pose_sqrt_cov = pose.L;
  ob.label = "pose " + std::to_string(set.observations.size());
  set.observations.push_back(std::move(ob));
  set.q_rad.push_back(pose.q);
}

// The corners of the board at T_K_T as the camera sees them, with pixel
// noise; false when one is not imaged (behind the camera, or with
// `margin_px`, closer than that to the image border).
bool observe_corners(const SensorModel& sensor, const Transform& T_K_T,
                     const std::vector<Eigen::Vector3d>& corners, std::optional<double> margin_px,
                     Rng& rng, const SyntheticOptions& o, BoardObservation* ob) {
  for (const auto& c : corners) {
    const auto uv = sensor.project_K(T_K_T * c);
    if (!uv) return false;
    if (margin_px && (uv->x() < *margin_px || uv->y() < *margin_px ||
                      uv->x() > sensor.image.width - 1 - *margin_px ||
                      uv->y() > sensor.image.height - 1 - *margin_px))
      return false;
    ob->uv.push_back(*uv + o.pixel_sigma_px * Eigen::Vector2d(rng.normal(), rng.normal()));
  }
  return true;
}

// Appends one observation of a board set with its reported pose.
void add_board_observation(SyntheticBoardSet& set, BoardObservation ob, const NoisyPose& pose,
                           const std::vector<Eigen::Vector3d>& corners, const Transform& T_K_T,
                           const SyntheticOptions& o) {
  ob.T_B_N = pose.T_B_N;
  ob.pose_sqrt_cov = pose.L;
  ob.p_T = corners;
  ob.sigma_px = o.pixel_sigma_px;
  ob.label = "pose " + std::to_string(set.observations.size());
  set.observations.push_back(std::move(ob));
  set.T_K_T_true.push_back(T_K_T);
  set.q_rad.push_back(pose.q);
}

// o.outliers observations, drawn after the poses, moved by outlier_mm in the
// laser plane (a sphere's profile with its centre).
void add_point_outliers(SyntheticPointSet& set, Rng& rng, const SyntheticOptions& o) {
  set.is_outlier.assign(set.observations.size(), false);
  for (std::size_t j : pick_outliers(set.observations.size(), o.outliers, rng)) {
    const double a = rng.uniform(-M_PI, M_PI);
    const Eigen::Vector3d shift = o.outlier_mm * Eigen::Vector3d(0.0, std::cos(a), std::sin(a));
    set.observations[j].p_S += shift;
    if (j < set.profiles_S.size()) {
      for (auto& p : set.profiles_S[j]) p += shift;  // the profile as saved carries the outlier too
    }
    set.is_outlier[j] = true;
  }
}

// o.outliers observations whose flange pose is off by kOutlierPoseDeg and
// outlier_mm in random directions.
void add_board_outliers(SyntheticBoardSet& set, Rng& rng, const SyntheticOptions& o) {
  set.is_outlier.assign(set.observations.size(), false);
  for (std::size_t j : pick_outliers(set.observations.size(), o.outliers, rng)) {
    Vector6d xi;
    const Eigen::Vector3d axis =
        Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    const Eigen::Vector3d dir =
        Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    xi << kOutlierPoseDeg * kDegToRad * axis, o.outlier_mm * dir;
    set.observations[j].T_B_N = set.observations[j].T_B_N * twist_transform(xi);
    set.is_outlier[j] = true;
  }
}

}  // namespace

Matrix6d joint_noise_sqrt_cov(const ForwardKinematics& fk, const Vector6d& q, double sigma_q) {
  Matrix6d J;
  for (int i = 0; i < 6; ++i) {
    Vector6d dq = Vector6d::Zero();
    dq[i] = kJacobianStepRad;
    const Transform Tp = fk(q + dq), Tm = fk(q - dq);
    J.col(i) = (pose_error(Tm, Tp)) / (2.0 * kJacobianStepRad);
  }
  return sigma_q * J;
}

std::optional<Vector6d> numeric_ik(const ForwardKinematics& fk, const Transform& target,
                                   const Vector6d& seed) {
  Vector6d q = seed;
  for (int it = 0; it < kIkIterations; ++it) {
    const Transform T = fk(q);
    const Vector6d e = pose_error(T, target);
    if (e.head<3>().norm() < kIkTolerance && e.tail<3>().norm() < kIkTolerance) return q;
    Matrix6d J;
    for (int i = 0; i < 6; ++i) {
      Vector6d dq = Vector6d::Zero();
      dq[i] = kJacobianStepRad;
      J.col(i) = (pose_error(T, fk(q + dq)) - pose_error(T, fk(q - dq))) / (2.0 * kJacobianStepRad);
    }
    const double lambda = 1e-6;
    const Vector6d step =
        (J.transpose() * J + lambda * Matrix6d::Identity()).ldlt().solve(J.transpose() * e);
    q += step;
    if (!q.allFinite()) return std::nullopt;
  }
  return std::nullopt;
}

Transform synthetic_T_N_S() {
  // Sensor 185 mm below the flange, 55 mm ahead and 8 mm aside of its axis,
  // z_S roughly along z_N, with a few degrees of mounting tilt.
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(92.0 * kDegToRad, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(4.0 * kDegToRad, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(-7.0 * kDegToRad, Eigen::Vector3d::UnitY()))
                                .toRotationMatrix();
  return make_transform(Eigen::Vector3d(55.0, -8.0, 185.0), Eigen::Quaterniond(R));
}

std::vector<Eigen::Vector3d> ChessboardSpec::corners_T() const {
  std::vector<Eigen::Vector3d> c;
  for (int r = 0; r < rows; ++r)
    for (int k = 0; k < cols; ++k) c.emplace_back(k * square_mm, r * square_mm, 0.0);
  return c;
}

SyntheticPointSet make_point_set(int poses, std::uint64_t seed, const SyntheticOptions& o) {
  Rng rng(seed);
  SyntheticPointSet set;
  set.T_N_S_true = synthetic_T_N_S();
  set.p_B_true = Eigen::Vector3d(750.0, 120.0, 250.0);
  const Transform T_S_N = set.T_N_S_true.inverse();
  Vector6d q_seed = o.q_seed;
  const LaserPlane plane;  // x_S = 0
  int attempts = 0;
  while (static_cast<int>(set.observations.size()) < poses && attempts++ < kMaxResamples * poses) {
    const Eigen::Matrix3d R_B_S = sensor_orientation(rng, o);
    Eigen::Vector3d p_S;
    int side = 1;
    double h = 0.0;
    if (o.sphere) {
      side = rng.uniform(0.0, 1.0) < 0.5 ? -1 : 1;
      h = rng.uniform(0.4, 0.8) * o.sphere_radius_mm;
      p_S = Eigen::Vector3d(side * h, rng.uniform(-2.0, 2.0), rng.uniform(-0.5, 3.0));
    } else {
      // z before y: the draw order of the committed sets.
      const int corner = static_cast<int>(set.observations.size()) % 4;
      double z = 0.0;
      if (o.fov_corners)
        z = corner < 2 ? o.fov_depth_min_mm : o.fov_depth_max_mm;
      else if (!o.feature_on_a_line)
        z = rng.uniform(o.fov_depth_min_mm, o.fov_depth_max_mm);
      const double y = o.fov_corners ? (corner % 2 == 0 ? -1.0 : 1.0) * o.fov_half_width_mm
                                     : rng.uniform(-o.fov_half_width_mm, o.fov_half_width_mm);
      p_S = Eigen::Vector3d(0.0, y, o.feature_on_a_line ? 0.0 : z);
    }
    Transform T_B_S = Transform::Identity();
    T_B_S.linear() = R_B_S;
    T_B_S.translation() = set.p_B_true - R_B_S * p_S;
    const Transform T_B_N_true = T_B_S * T_S_N;
    const NoisyPose pose = observe_pose(T_B_N_true, rng, o, &q_seed);
    if (!pose.ok) continue;

    PointObservation ob;
    ob.sigma_mm = o.point_sigma_mm;
    if (o.sphere) {
      const double r = std::sqrt(o.sphere_radius_mm * o.sphere_radius_mm - h * h);
      std::vector<Eigen::Vector3d> profile;
      const double step = kProfilePointPitchMm / r;
      for (double phi = -kProfileHalfArcDeg * kDegToRad; phi <= kProfileHalfArcDeg * kDegToRad;
           phi += step) {
        Eigen::Vector3d p(0.0, p_S.y() + r * std::sin(phi), p_S.z() - r * std::cos(phi));
        if (std::abs(p.y()) > 6.4 || p.z() < -4.8 || p.z() > 5.2) continue;
        p.y() += o.point_sigma_mm * rng.normal();
        p.z() += o.point_sigma_mm * rng.normal();
        profile.push_back(p);
      }
      const SphereFit fit = fit_sphere_from_profile(profile, plane, o.sphere_radius_mm, side);
      if (!fit.ok) continue;
      ob.p_S = fit.centre_S;
      ob.sigma_mm = std::max(fit.sigma_mm, 1e-4);
      set.profiles_S.push_back(profile);
      set.sphere_side.push_back(side);
    } else {
      ob.p_S = measured_on_the_line(p_S, rng, o);
      ob.sigma_across_mm = 0.0;  // on the laser line: no noise across the plane x_S = 0
    }
    add_point_observation(set, std::move(ob), pose);
  }
  add_point_outliers(set, rng, o);
  return set;
}

SyntheticBoardSet make_board_set(int poses, std::uint64_t seed, const SensorModel& sensor,
                                 const ChessboardSpec& board, const SyntheticOptions& o) {
  Rng rng(seed);
  SyntheticBoardSet set;
  set.T_N_S_true = synthetic_T_N_S();
  set.T_B_T_true = make_transform(
      Eigen::Vector3d(700.0, -50.0, 200.0),
      Eigen::Quaterniond(Eigen::Matrix3d(Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal())));
  const std::vector<Eigen::Vector3d> corners = board.corners_T();
  const Eigen::Vector3d centre_T((board.cols - 1) * board.square_mm / 2.0,
                                 (board.rows - 1) * board.square_mm / 2.0, 0.0);
  const Transform T_K_S = sensor.T_S_K.inverse();
  const Transform T_N_K = set.T_N_S_true * sensor.T_S_K;
  const Eigen::Vector3d p_K0 = T_K_S.translation();  // the S origin seen from the camera
  Vector6d q_seed = o.q_seed;
  SyntheticOptions turn_opts = o;
  turn_opts.turn_max_deg = std::min(o.turn_max_deg, 30.0);
  int attempts = 0;
  while (static_cast<int>(set.observations.size()) < poses && attempts++ < kMaxResamples * poses) {
    // Board orientation in the camera: facing it, then turned and tilted.
    const Eigen::Matrix3d R_rel =
        Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal() * sensor_orientation(rng, turn_opts);
    Transform T_K_T = Transform::Identity();
    T_K_T.linear() = R_rel;
    const Eigen::Vector3d where =
        p_K0 + Eigen::Vector3d(rng.uniform(-o.board_spread_mm.x(), o.board_spread_mm.x()),
                               rng.uniform(-o.board_spread_mm.y(), o.board_spread_mm.y()),
                               rng.uniform(-o.board_spread_mm.z(), o.board_spread_mm.z()));
    T_K_T.translation() = where - R_rel * centre_T;
    BoardObservation ob;
    if (!observe_corners(sensor, T_K_T, corners, kImageMarginPx, rng, o, &ob)) continue;
    const Transform T_B_N_true = set.T_B_T_true * T_K_T.inverse() * T_N_K.inverse();
    const NoisyPose pose = observe_pose(T_B_N_true, rng, o, &q_seed);
    if (!pose.ok) continue;
    add_board_observation(set, std::move(ob), pose, corners, T_K_T, o);
  }
  add_board_outliers(set, rng, o);
  return set;
}

SyntheticPointSet observe_point_poses(const std::vector<Transform>& T_B_N_true,
                                      const Transform& T_N_S_true, const Eigen::Vector3d& p_B_true,
                                      std::uint64_t seed, const SyntheticOptions& o) {
  Rng rng(seed);
  SyntheticPointSet set;
  set.T_N_S_true = T_N_S_true;
  set.p_B_true = p_B_true;
  Vector6d q_seed = o.q_seed;
  for (const auto& T : T_B_N_true) {
    const NoisyPose pose = observe_pose(T, rng, o, &q_seed);
    if (!pose.ok) continue;
    PointObservation ob;
    ob.sigma_mm = o.point_sigma_mm;
    ob.sigma_across_mm = 0.0;
    ob.p_S = measured_on_the_line(T_N_S_true.inverse() * (T.inverse() * p_B_true), rng, o);
    add_point_observation(set, std::move(ob), pose);
  }
  add_point_outliers(set, rng, o);
  return set;
}

SyntheticBoardSet observe_board_poses(const std::vector<Transform>& T_B_N_true,
                                      const Transform& T_N_S_true, const Transform& T_B_T_true,
                                      const SensorModel& sensor, std::uint64_t seed,
                                      const ChessboardSpec& board, const SyntheticOptions& o) {
  Rng rng(seed);
  SyntheticBoardSet set;
  set.T_N_S_true = T_N_S_true;
  set.T_B_T_true = T_B_T_true;
  const std::vector<Eigen::Vector3d> corners = board.corners_T();
  const Transform T_K_N = (T_N_S_true * sensor.T_S_K).inverse();
  Vector6d q_seed = o.q_seed;
  for (const auto& T : T_B_N_true) {
    const Transform T_K_T = T_K_N * T.inverse() * T_B_T_true;
    BoardObservation ob;
    if (!observe_corners(sensor, T_K_T, corners, std::nullopt, rng, o, &ob)) continue;
    const NoisyPose pose = observe_pose(T, rng, o, &q_seed);
    if (!pose.ok) continue;
    add_board_observation(set, std::move(ob), pose, corners, T_K_T, o);
  }
  add_board_outliers(set, rng, o);
  return set;
}

}  // namespace seamtrack::calib
