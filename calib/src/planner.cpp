// Pose planner (see planner.hpp): random candidates within the limits, each
// with its Fisher information; greedy selection and exchange on the
// predicted covariance of T_N_S.
#include "seamtrack/calib/planner.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace seamtrack::calib {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kRadToDeg = 180.0 / M_PI;
// Share of point candidates drawn near the image corners (the largest lever
// arms for the rotation of T_N_S) and how near (fraction of the image size).
constexpr double kCornerShare = 0.25;
constexpr double kCornerZone = 0.08;
// Regularisation of the first greedy steps (relative to the mean candidate
// information's trace), so that the criterion is defined before the set is
// complete.
constexpr double kRegularisation = 1e-6;
// Candidates drawn per candidate wanted before giving up (limits that leave
// little room).
constexpr int kDrawsPerCandidate = 50;
constexpr double kMinImprovement = 1e-9;  // relative, of an exchange
// The rotation bound's design iteration: at most this many multiplicative
// steps, stopped when the largest derivative is within this share of the
// criterion (the optimum's condition); the certificate holds at any step.
constexpr int kBoundIterations = 5000;
constexpr double kBoundTolerance = 1e-4;
constexpr double kSupportShare = 0.01;  // pixels with a larger share are reported

struct Candidate {
  PlannedPose pose;
  Eigen::MatrixXd F;
  bool corner_draw = false;  // drawn near an image corner (not for the naive plan)
};

// z_S along -n, x_S along x_B projected on the plane (else y_B).
Eigen::Matrix3d nominal_R_B_S(const Eigen::Vector3d& n_in) {
  const Eigen::Vector3d n = n_in.normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - n.x() * n;
  if (x.norm() < 0.1) x = Eigen::Vector3d::UnitY() - n.y() * n;
  x.normalize();
  const Eigen::Vector3d z = -n;
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  return R;
}

// The nominal orientation turned about z_S and tilted about a random axis
// perpendicular to z_S.
Eigen::Matrix3d draw_orientation(std::mt19937_64& gen, const PlanOptions& o, double* tilt_deg,
                                 double* turn_deg) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  *turn_deg = (2.0 * u01(gen) - 1.0) * o.turn_max_deg;
  // Uniform over the spherical cap between the tilt limits (not uniform in angle).
  const double c0 = std::cos(o.tilt_min_deg * kDegToRad), c1 = std::cos(o.tilt_max_deg * kDegToRad);
  const double tilt = std::acos(c0 + (c1 - c0) * u01(gen));
  *tilt_deg = tilt * kRadToDeg;
  const double phi = 2.0 * M_PI * u01(gen);
  const Eigen::Vector3d axis(std::cos(phi), std::sin(phi), 0.0);
  return Eigen::AngleAxisd(*turn_deg * kDegToRad, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
         Eigen::AngleAxisd(tilt, axis).toRotationMatrix();
}

bool inside_image(const SensorModel& sensor, const Eigen::Vector2d& uv, double margin) {
  return uv.x() >= margin && uv.y() >= margin && uv.x() <= sensor.image.width - 1 - margin &&
         uv.y() <= sensor.image.height - 1 - margin;
}

// The flange pose's limits and uncertainty; false if outside the limits.
bool admit(const PlanOptions& o, const robot::Kinematics* kin, const Eigen::Vector3d& part_point_B,
           const Eigen::Vector3d& part_normal_B, PlannedPose* pose, Matrix6d* L) {
  const Eigen::Vector3d t = pose->T_B_N.translation();
  if (part_normal_B.normalized().dot(t - part_point_B) < o.min_part_distance_mm) return false;
  if (o.flange_box_B && !o.flange_box_B->contains(t)) return false;
  if (kin != nullptr) {
    const auto q = kin->inverse_nearest(pose->T_B_N, kin->model().q_home);
    if (!q) return false;
    pose->q_rad = Vector6d(*q);
    const ForwardKinematics fk = [kin](const Vector6d& x) { return kin->forward(x); };
    *L = joint_noise_sqrt_cov(fk, *pose->q_rad, o.joint_sigma_deg * kDegToRad);
  } else {
    *L = flange_pose_sqrt_cov(o.flange_rot_sigma_deg * kDegToRad, o.flange_trans_sigma_mm);
  }
  return true;
}

// The predicted T_N_S covariance's criterion of a summed information.
double criterion_of(const Eigen::MatrixXd& F, const PlanOptions& o) {
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(F);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0))
    return std::numeric_limits<double>::infinity();
  const int n = static_cast<int>(F.rows());
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(n, 6);
  E.topRows<6>().setIdentity();
  const Eigen::MatrixXd C = E.transpose() * ldlt.solve(E);  // T_N_S block of F^-1
  if (o.criterion == "D") {
    const Eigen::LLT<Eigen::MatrixXd> llt(C);
    if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    const Eigen::VectorXd d = Eigen::MatrixXd(llt.matrixL()).diagonal();
    return 2.0 * d.array().log().sum();
  }
  double a = 0.0;
  for (int i = 0; i < 3; ++i) a += o.lever_mm * o.lever_mm * C(i, i) + C(3 + i, 3 + i);
  return a;
}

}  // namespace

PosePlan plan_poses(const PlanOptions& o, const SensorModel& sensor, const Transform& T_N_S,
                    const Eigen::Vector3d& p_B, const Transform& T_B_T,
                    const robot::Kinematics* kin) {
  PosePlan plan;
  const bool board = o.method == "board";
  if (!board && o.method != "point") {
    plan.error = "method must be point or board, got '" + o.method + "'";
    return plan;
  }
  if (o.criterion != "A" && o.criterion != "D") {
    plan.error = "criterion must be A or D, got '" + o.criterion + "'";
    return plan;
  }
  if (o.poses < 6 || o.candidates < o.poses) {
    plan.error = "need at least 6 poses and at least as many candidates as poses";
    return plan;
  }
  if (!(o.tilt_min_deg >= 0.0) || !(o.tilt_max_deg >= o.tilt_min_deg) || !(o.tilt_max_deg < 90.0) ||
      !(o.turn_max_deg >= 0.0)) {
    plan.error = "tilt limits must satisfy 0 <= min <= max < 90 deg, turn >= 0";
    return plan;
  }
  if (!(o.sensor_sigma_mm > 0.0) || !(o.pixel_sigma_px > 0.0)) {
    plan.error = "the sensor and pixel noise must be positive";
    return plan;
  }
  std::mt19937_64 gen(o.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const Transform T_S_N = T_N_S.inverse();
  const Transform T_N_K = T_N_S * sensor.T_S_K;
  const std::vector<Eigen::Vector3d> corners_T = o.board.corners_T();
  const Eigen::Vector3d centre_T((o.board.cols - 1) * o.board.square_mm / 2.0,
                                 (o.board.rows - 1) * o.board.square_mm / 2.0, 0.0);
  const Eigen::Vector3d board_normal_B = T_B_T.linear() * Eigen::Vector3d::UnitZ();
  // The board faces the camera with its z_T away from it: the part normal is -z_T.
  const Eigen::Vector3d part_normal_B = board ? Eigen::Vector3d(-board_normal_B) : o.part_normal_B;
  const Eigen::Vector3d part_point_B = board ? Eigen::Vector3d(T_B_T * centre_T) : p_B;
  const Eigen::Matrix3d R_nominal = nominal_R_B_S(o.part_normal_B);

  std::vector<Candidate> cands;
  const double W = sensor.image.width - 1.0, H = sensor.image.height - 1.0;
  while (static_cast<int>(cands.size()) < o.candidates &&
         plan.candidates_tried < kDrawsPerCandidate * o.candidates) {
    ++plan.candidates_tried;
    Candidate c;
    Matrix6d L;
    const Eigen::Matrix3d R_rel = draw_orientation(gen, o, &c.pose.tilt_deg, &c.pose.turn_deg);
    if (!board) {
      Eigen::Vector2d uv;
      const double m = o.image_margin_px;
      c.corner_draw = u01(gen) < kCornerShare;
      if (c.corner_draw) {
        const double du = kCornerZone * W * u01(gen), dv = kCornerZone * H * u01(gen);
        uv = Eigen::Vector2d(u01(gen) < 0.5 ? m + du : W - m - du,
                             u01(gen) < 0.5 ? m + dv : H - m - dv);
      } else {
        uv = Eigen::Vector2d(m + (W - 2 * m) * u01(gen), m + (H - 2 * m) * u01(gen));
      }
      const auto p_S = sensor.triangulate(uv);
      if (!p_S) continue;
      c.pose.p_S = *p_S;
      const Eigen::Matrix3d R_B_S = R_nominal * R_rel;
      Transform T_B_S = Transform::Identity();
      T_B_S.linear() = R_B_S;
      T_B_S.translation() = p_B - R_B_S * *p_S;
      c.pose.T_B_N = T_B_S * T_S_N;
      if (!admit(o, kin, part_point_B, part_normal_B, &c.pose, &L)) continue;
      PointObservation ob;
      ob.T_B_N = c.pose.T_B_N;
      ob.pose_sqrt_cov = L;
      ob.p_S = *p_S;
      ob.sigma_mm = o.sensor_sigma_mm;
      ob.sigma_across_mm = 0.0;
      ob.plane_normal_S = sensor.laser_plane_S.n_S;
      c.F = point_information(ob, T_N_S, p_B);
    } else {
      // The board facing the camera (z_T away from it), then turned and tilted.
      Transform T_K_T = Transform::Identity();
      T_K_T.linear() = R_rel;
      const Eigen::Vector3d p_K0 = sensor.T_S_K.inverse().translation();
      const Eigen::Vector3d where =
          p_K0 + Eigen::Vector3d((2.0 * u01(gen) - 1.0) * o.board_spread_mm.x(),
                                 (2.0 * u01(gen) - 1.0) * o.board_spread_mm.y(),
                                 (2.0 * u01(gen) - 1.0) * o.board_spread_mm.z());
      T_K_T.translation() = where - T_K_T.linear() * centre_T;
      BoardObservation ob;
      bool visible = true;
      for (const auto& p : corners_T) {
        const auto uv = sensor.project_K(T_K_T * p);
        if (!uv || !inside_image(sensor, *uv, o.image_margin_px)) {
          visible = false;
          break;
        }
        ob.uv.push_back(*uv);
      }
      if (!visible) continue;
      c.pose.T_K_T = T_K_T;
      c.pose.T_B_N = T_B_T * T_K_T.inverse() * T_N_K.inverse();
      if (!admit(o, kin, part_point_B, part_normal_B, &c.pose, &L)) continue;
      ob.T_B_N = c.pose.T_B_N;
      ob.pose_sqrt_cov = L;
      ob.p_T = corners_T;
      ob.sigma_px = o.pixel_sigma_px;
      c.F = pose_based_information({ob}, sensor, T_N_S, T_B_T);
    }
    if (!c.F.allFinite()) continue;
    cands.push_back(std::move(c));
  }
  plan.candidates_valid = static_cast<int>(cands.size());
  if (static_cast<int>(cands.size()) < o.poses) {
    plan.error = "only " + std::to_string(cands.size()) + " of " +
                 std::to_string(plan.candidates_tried) +
                 " candidate poses are within the limits (field of view, tilt, joint limits, "
                 "flange box, distance to the part): widen the limits";
    return plan;
  }

  const int dim = static_cast<int>(cands.front().F.rows());
  double mean_trace = 0.0;
  for (const auto& c : cands) mean_trace += c.F.trace();
  mean_trace /= static_cast<double>(cands.size());
  const Eigen::MatrixXd F_reg = kRegularisation * mean_trace * Eigen::MatrixXd::Identity(dim, dim);

  // The naive plan: the first random candidates drawn uniformly (the feature
  // anywhere in the image, not preferably at its corners).
  Eigen::MatrixXd F_naive = Eigen::MatrixXd::Zero(dim, dim);
  for (std::size_t i = 0; i < cands.size() && static_cast<int>(plan.naive.size()) < o.poses; ++i) {
    if (cands[i].corner_draw) continue;
    F_naive += cands[i].F;
    plan.naive.push_back(cands[i].pose);
  }
  plan.naive_predicted = bound_from_information(F_naive);
  plan.naive_criterion = criterion_of(F_naive, o);

  // Greedy forward selection.
  std::vector<int> chosen;
  std::vector<bool> used(cands.size(), false);
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(dim, dim);
  for (int k = 0; k < o.poses; ++k) {
    double best = std::numeric_limits<double>::infinity();
    int best_i = -1;
    for (std::size_t i = 0; i < cands.size(); ++i) {
      if (used[i]) continue;
      const double v = criterion_of(F + F_reg + cands[i].F, o);
      if (v < best) {
        best = v;
        best_i = static_cast<int>(i);
      }
    }
    if (best_i < 0) break;
    used[static_cast<std::size_t>(best_i)] = true;
    chosen.push_back(best_i);
    F += cands[static_cast<std::size_t>(best_i)].F;
  }
  // Exchange passes.
  double current = criterion_of(F, o);
  for (int pass = 0; pass < o.exchange_passes; ++pass) {
    bool improved = false;
    for (std::size_t k = 0; k < chosen.size(); ++k) {
      const Eigen::MatrixXd F_without = F - cands[static_cast<std::size_t>(chosen[k])].F;
      double best = current;
      int best_i = -1;
      for (std::size_t i = 0; i < cands.size(); ++i) {
        if (used[i]) continue;
        const double v = criterion_of(F_without + cands[i].F, o);
        if (v < best - kMinImprovement * std::abs(current)) {
          best = v;
          best_i = static_cast<int>(i);
        }
      }
      if (best_i >= 0) {
        used[static_cast<std::size_t>(chosen[k])] = false;
        used[static_cast<std::size_t>(best_i)] = true;
        chosen[k] = best_i;
        F = F_without + cands[static_cast<std::size_t>(best_i)].F;
        current = best;
        improved = true;
      }
    }
    if (!improved) break;
  }
  for (int i : chosen) plan.poses.push_back(cands[static_cast<std::size_t>(i)].pose);
  plan.predicted = bound_from_information(F);
  plan.criterion = current;
  if (!plan.predicted.ok) {
    plan.error = "the planned set does not determine T_N_S: " + plan.predicted.error;
    return plan;
  }
  plan.ok = true;
  return plan;
}

PointRotationBound point_rotation_bound(const PlanOptions& o, const SensorModel& sensor,
                                        const Transform& T_N_S, double grid_px) {
  PointRotationBound b;
  if (o.poses < 1 || !(grid_px >= 1.0) || !(o.sensor_sigma_mm > 0.0) ||
      !(o.flange_trans_sigma_mm >= 0.0) || !(o.flange_rot_sigma_deg >= 0.0)) {
    b.error = "need poses >= 1, grid >= 1 px, sensor noise > 0 and flange noise >= 0";
    return b;
  }
  // Each pixel's information of [omega; v] with p_B known: the estimator's
  // own per-pose information (point_information) at a flange pose that puts
  // the feature at that pixel, its p_B rows and columns left out (known).
  // The orientation of that pose does not enter the [omega; v] block.
  std::vector<Matrix6d> info;
  std::vector<Eigen::Vector3d> where;
  const double m = o.image_margin_px;
  const double W = sensor.image.width - 1.0, H = sensor.image.height - 1.0;
  PointObservation ob;
  ob.T_B_N = Transform::Identity();
  ob.pose_sqrt_cov =
      flange_pose_sqrt_cov(o.flange_rot_sigma_deg * kDegToRad, o.flange_trans_sigma_mm);
  ob.sigma_mm = o.sensor_sigma_mm;
  ob.sigma_across_mm = 0.0;
  ob.plane_normal_S = sensor.laser_plane_S.n_S;
  // A grid that includes the edges and the corners of the allowed image.
  const int nu = std::max(2, static_cast<int>(std::ceil((W - 2.0 * m) / grid_px)) + 1);
  const int nv = std::max(2, static_cast<int>(std::ceil((H - 2.0 * m) / grid_px)) + 1);
  for (int iv = 0; iv < nv; ++iv) {
    for (int iu = 0; iu < nu; ++iu) {
      const double u = m + (W - 2.0 * m) * iu / (nu - 1.0);
      const double v = m + (H - 2.0 * m) * iv / (nv - 1.0);
      const auto p_S = sensor.triangulate(Eigen::Vector2d(u, v));
      if (!p_S) continue;
      ob.p_S = *p_S;
      const Eigen::MatrixXd F = point_information(ob, T_N_S, T_N_S * *p_S);
      if (!F.allFinite()) continue;
      info.push_back(F.topLeftCorner<6, 6>());
      where.push_back(*p_S);
    }
  }
  b.grid_points = static_cast<int>(info.size());
  if (info.size() < 3) {
    b.error = "fewer than 3 pixels of the image triangulate on the laser plane";
    return b;
  }
  // A-optimal design over the pixels: f(w) = trace of the omega block of
  // (sum w_k F_k)^-1, d_k = trace(F_k Q), Q = F^-1 E E^T F^-1; multiplicative
  // updates w_k <- w_k d_k / f (sum w_k d_k = f).
  const std::size_t n = info.size();
  std::vector<double> w(n, 1.0 / static_cast<double>(n)), d(n, 0.0);
  double f = 0.0, dmax = 0.0, certified = 0.0;
  for (int it = 0; it < kBoundIterations; ++it) {
    Matrix6d F = Matrix6d::Zero();
    for (std::size_t k = 0; k < n; ++k) F += w[k] * info[k];
    const Eigen::LDLT<Matrix6d> ldlt(F);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0)) {
      b.error = "the pixels of the image do not determine the rotation (singular information)";
      return b;
    }
    Eigen::Matrix<double, 6, 3> E = Eigen::Matrix<double, 6, 3>::Zero();
    E.topRows<3>().setIdentity();
    const Eigen::Matrix<double, 6, 3> X = ldlt.solve(E);  // F^-1 E
    const Matrix6d Q = X * X.transpose();
    f = X.topRows<3>().trace();
    dmax = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      d[k] = (info[k].cwiseProduct(Q)).sum();
      dmax = std::max(dmax, d[k]);
    }
    certified = std::max(certified, 2.0 * f - dmax);
    if (dmax <= f * (1.0 + kBoundTolerance)) break;
    for (std::size_t k = 0; k < n; ++k) w[k] *= d[k] / f;
  }
  if (!(certified > 0.0)) {
    b.error = "the design iteration did not certify a positive bound";
    return b;
  }
  // `poses` poses: the information scales with their number.
  const double N = static_cast<double>(o.poses);
  b.rms_rot_deg = std::sqrt(certified / N) * kRadToDeg;
  b.design_rms_rot_deg = std::sqrt(f / N) * kRadToDeg;
  Matrix6d F = Matrix6d::Zero();
  for (std::size_t k = 0; k < n; ++k) F += N * w[k] * info[k];
  const Matrix6d C = F.inverse();
  for (int i = 0; i < 3; ++i) b.sigma_rot_deg[i] = std::sqrt(C(i, i)) * kRadToDeg;
  for (std::size_t k = 0; k < n; ++k) {
    if (w[k] < kSupportShare) continue;
    b.support_p_S.push_back(where[k]);
    b.support_share.push_back(w[k]);
  }
  b.ok = true;
  return b;
}

}  // namespace seamtrack::calib
