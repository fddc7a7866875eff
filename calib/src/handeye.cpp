// Hand-eye calibration (see handeye.hpp): closed-form starts, the Ceres
// errors-in-variables problem, outlier rejection, covariance and the
// observability check.
#include "seamtrack/calib/handeye.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <sstream>

#include "cost_functions.hpp"

namespace seamtrack::calib {
namespace {

using detail::BoardReprojectionCost;
using detail::CameraParams;
using detail::PointHandEyeCost;
using detail::PosePriorCost;

constexpr double kRadToDeg = 180.0 / M_PI;
// Rotation spread (RMS over poses, deg) below which the flange counts as not
// rotating, and the off-axis part below which all rotations share one axis.
constexpr double kNoRotationDeg = 1.0;
constexpr double kSingleAxisDeg = 1.0;
// Spread (1-sigma, mm) of the feature in the sensor below which it counts as
// staying on a line or at a point.
constexpr double kFeatureSpreadMm = 0.2;
// A singular value this small relative to the largest is a null direction.
constexpr double kRelativeNullSingularValue = 1e-9;

std::string fmt(double v, int precision = 3) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(precision);
  os << v;
  return os.str();
}

std::string fmt_vec(const Eigen::Vector3d& v, int precision = 3) {
  // One stream, not "[" + std::string&&: GCC 12 at -O3 warns a false
  // -Wrestrict on that operator+ (and warnings are errors here).
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(precision);
  os << '[' << v.x() << ", " << v.y() << ", " << v.z() << ']';
  return os.str();
}

std::string name_of(const std::string& label, std::size_t index) {
  return label.empty() ? "observation " + std::to_string(index) : label;
}

bool finite_matrix(const Matrix6d& m) {
  return m.allFinite();
}

// Quaternion storage for Ceres (Eigen order x, y, z, w).
struct QuatBlock {
  double v[4] = {0, 0, 0, 1};
  void set(const Eigen::Matrix3d& R) {
    const Eigen::Quaterniond q(R);
    v[0] = q.x();
    v[1] = q.y();
    v[2] = q.z();
    v[3] = q.w();
  }
  Eigen::Matrix3d matrix() const {
    return Eigen::Quaterniond(v[3], v[0], v[1], v[2]).normalized().toRotationMatrix();
  }
};

Transform make_T(const QuatBlock& q, const double* t) {
  Transform T = Transform::Identity();
  T.linear() = q.matrix();
  T.translation() = Eigen::Vector3d(t[0], t[1], t[2]);
  return T;
}

// ------------------------------------------------------------- diagnosis ---

struct MotionFindings {
  double rotation_rms_deg = 0.0;  // RMS rotation of the flange relative to the first pose
  double off_axis_rms_deg = 0.0;  // the part not about the dominant axis
  Eigen::Vector3d axis_N = Eigen::Vector3d::UnitZ();
  bool no_rotation = false;
  bool single_axis = false;
};

MotionFindings analyse_rotations(const std::vector<Transform>& T_B_N) {
  MotionFindings f;
  if (T_B_N.size() < 2) {
    f.no_rotation = true;
    return f;
  }
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  const Eigen::Matrix3d R0t = T_B_N.front().linear().transpose();
  for (const auto& T : T_B_N) {
    const Eigen::AngleAxisd aa(R0t * T.linear());
    const Eigen::Vector3d r = aa.angle() * aa.axis();
    M += r * r.transpose();
  }
  M /= static_cast<double>(T_B_N.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0);
  f.rotation_rms_deg = std::sqrt(ev.sum()) * kRadToDeg;
  f.off_axis_rms_deg = std::sqrt(ev[0] + ev[1]) * kRadToDeg;
  f.axis_N = es.eigenvectors().col(2);
  f.no_rotation = f.rotation_rms_deg < kNoRotationDeg;
  f.single_axis = !f.no_rotation && f.off_axis_rms_deg < kSingleAxisDeg;
  return f;
}

struct SpreadFindings {
  Eigen::Vector3d sigma_mm = Eigen::Vector3d::Zero();  // descending principal spreads
  Eigen::Vector3d main_axis_S = Eigen::Vector3d::UnitY();
  bool on_a_point = false;
  bool on_a_line = false;
};

SpreadFindings analyse_feature_spread(const std::vector<PointObservation>& obs) {
  SpreadFindings f;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& o : obs) mean += o.p_S;
  mean /= static_cast<double>(obs.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& o : obs) C += (o.p_S - mean) * (o.p_S - mean).transpose();
  C /= static_cast<double>(obs.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0);
  f.sigma_mm = Eigen::Vector3d(std::sqrt(ev[2]), std::sqrt(ev[1]), std::sqrt(ev[0]));
  f.main_axis_S = es.eigenvectors().col(2);
  f.on_a_point = f.sigma_mm[0] < kFeatureSpreadMm;
  f.on_a_line = !f.on_a_point && f.sigma_mm[1] < kFeatureSpreadMm;
  return f;
}

std::string describe_rotation_problem(const MotionFindings& m, bool pose_based) {
  if (m.no_rotation) {
    return "the flange hardly rotates between the poses (RMS " + fmt(m.rotation_rms_deg, 2) +
           " deg): the translation of T_N_S is unobservable" +
           std::string(pose_based ? " and its rotation is too" : "") +
           "; rotate the tool by 20-40 deg about at least two different axes between poses";
  }
  if (m.single_axis) {
    return "all rotations between the poses are about one axis (in N: " + fmt_vec(m.axis_N) +
           ", off-axis RMS " + fmt(m.off_axis_rms_deg, 2) +
           " deg): the translation of T_N_S along that axis is unobservable" +
           std::string(pose_based ? " and so is its rotation about it" : "") +
           "; add poses rotated by 20-40 deg about an axis perpendicular to it";
  }
  return {};
}

std::string describe_spread_problem(const SpreadFindings& s) {
  if (s.on_a_point) {
    return "the feature stays at one place in the sensor's view (spread " + fmt(s.sigma_mm[0]) +
           " mm): the rotation of T_N_S is unobservable; move the robot so that the feature "
           "appears across the field of view (along y_S) and in depth (along z_S)";
  }
  if (s.on_a_line) {
    return "the feature stays on one line in the sensor's view (along " + fmt_vec(s.main_axis_S) +
           " in S, spread across it " + fmt(s.sigma_mm[1]) +
           " mm): the rotation of T_N_S about that line is unobservable; place the feature also "
           "at other depths (z_S) or positions across (y_S)";
  }
  return {};
}

// ---------------------------------------------------------- observability ---

Eigen::MatrixXd dense_jacobian(ceres::Problem& problem, const std::vector<double*>& blocks) {
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = blocks;
  eo.apply_loss_function = false;
  ceres::CRSMatrix crs;
  double cost = 0.0;
  problem.Evaluate(eo, &cost, nullptr, nullptr, &crs);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r) {
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) J(r, crs.cols[k]) = crs.values[k];
  }
  return J;
}

// Information matrix of the main parameters (the first `main` tangent
// columns) with the pose corrections marginalised out, in physical
// coordinates theta = A^-1 * tangent.
Eigen::MatrixXd main_information(const Eigen::MatrixXd& J, int main, const Eigen::MatrixXd& A) {
  const Eigen::MatrixXd H = J.transpose() * J;
  const int rest = static_cast<int>(H.cols()) - main;
  Eigen::MatrixXd Hs = H.topLeftCorner(main, main);
  if (rest > 0) {
    const Eigen::MatrixXd Hee = H.bottomRightCorner(rest, rest);
    const Eigen::MatrixXd Hem = H.bottomLeftCorner(rest, main);
    Hs -= Hem.transpose() * Hee.ldlt().solve(Hem);
  }
  return A.transpose() * Hs * A;
}

Observability check_observability(const Eigen::MatrixXd& H_theta,
                                  const std::vector<std::string>& names,
                                  const std::vector<bool>& is_rotation, double covariance_scale,
                                  const HandEyeOptions& options) {
  Observability o;
  o.parameter_names = names;
  const int n = static_cast<int>(H_theta.rows());
  Eigen::VectorXd d(n);
  for (int i = 0; i < n; ++i) d[i] = is_rotation[i] ? 1.0 / options.lever_mm : 1.0;
  const Eigen::MatrixXd Hs = d.asDiagonal() * H_theta * d.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Hs);
  const Eigen::VectorXd ev = es.eigenvalues();
  for (int i = n - 1; i >= 0; --i) o.singular_values.push_back(std::sqrt(std::max(ev[i], 0.0)));
  const double scale = covariance_scale;
  const double lmin = ev[0];
  const double lmax = std::max(ev[n - 1], 1e-300);
  o.weakest_sigma_mm = lmin > kRelativeNullSingularValue * kRelativeNullSingularValue * lmax
                           ? std::sqrt(scale / lmin)
                           : std::numeric_limits<double>::infinity();
  const Eigen::VectorXd w = es.eigenvectors().col(0);
  o.weakest_direction.assign(w.data(), w.data() + n);
  o.degenerate = !(o.weakest_sigma_mm <= options.refuse_sigma_mm);
  o.correlation = Eigen::MatrixXd::Identity(n, n);
  if (std::isfinite(o.weakest_sigma_mm)) {
    const Eigen::MatrixXd C = H_theta.inverse();
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) o.correlation(i, j) = C(i, j) / std::sqrt(C(i, i) * C(j, j));
  }
  // Name the weakest direction by its two largest components.
  std::vector<int> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return std::abs(w[a]) > std::abs(w[b]); });
  std::ostringstream os;
  os << "weakest direction (1-sigma "
     << (std::isfinite(o.weakest_sigma_mm) ? fmt(o.weakest_sigma_mm) + " mm"
                                           : std::string("infinite"))
     << ", rotations at a " << fmt(options.lever_mm, 0) << " mm lever): mostly " << names[idx[0]];
  if (n > 1 && std::abs(w[idx[1]]) > 0.3) os << " with " << names[idx[1]];
  o.diagnosis = os.str();
  return o;
}

void correlation_warnings(const Observability& o, int first_nuisance, const HandEyeOptions& options,
                          std::vector<std::string>* warnings) {
  const int n = static_cast<int>(o.parameter_names.size());
  for (int i = 0; i < first_nuisance; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const double c = o.correlation(i, j);
      if (std::abs(c) > options.warn_correlation) {
        warnings->push_back("parameters " + o.parameter_names[i] + " and " + o.parameter_names[j] +
                            " are strongly correlated (" + fmt(c, 3) +
                            "): the poses hardly separate them; add rotations of the tool");
      }
    }
  }
}

// Covariance of T_N_S in S axes [rot (rad); t (mm)] and of the 3-block after
// it (p_B; nullptr: none) from the marginal information H of the main
// parameters (main_information: the pose corrections and the other unknowns
// marginalised), scaled by sigma^2. The inverse is taken here rather than by
// ceres::Covariance: the same numbers (the pseudo-inverse of J^T J, blocks),
// and no Eigen code of Debian's libceres runs on our allocations (its
// BDCSVD frees with other alignment assumptions than a sanitized build's).
bool covariance_from_information(const Eigen::MatrixXd& H, double sigma2, Matrix6d* cov_S,
                                 Eigen::Matrix3d* cov_extra, std::string* error) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(H);
  const Eigen::VectorXd ev = es.eigenvalues();
  if (es.info() != Eigen::Success ||
      !(ev.minCoeff() > kRelativeNullSingularValue * std::max(ev.maxCoeff(), 1e-300))) {
    *error = "the covariance cannot be computed (the problem is rank deficient)";
    return false;
  }
  const Eigen::MatrixXd C =
      es.eigenvectors() * ev.cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
  *cov_S = sigma2 * C.topLeftCorner<6, 6>();
  if (cov_extra != nullptr) *cov_extra = sigma2 * C.block<3, 3>(6, 6);
  return true;
}

// The noise check (see HandEyeResult::noise_scale): the residual variance of
// the final solve against the stated noise, and the covariance scale.
void check_noise(const HandEyeOptions& options, const char* what, HandEyeResult* r) {
  const int dof = r->residual_count - r->parameter_count;
  r->noise_dof = dof;
  r->noise_scale = std::sqrt(r->residual_variance);
  const double tail = 0.5 * (1.0 - options.noise_check_probability);
  r->noise_scale_low = std::sqrt(std::max(chi2_quantile(dof, tail), 0.0) / dof);
  r->noise_scale_high = std::sqrt(chi2_quantile(dof, 1.0 - tail) / dof);
  const std::string range = "[" + fmt(r->noise_scale_low, 2) + ", " + fmt(r->noise_scale_high, 2) +
                            "] with " + std::to_string(dof) + " degrees of freedom";
  if (r->noise_scale > r->noise_scale_high) {
    r->noise_verdict = "stated noise too small";
    r->covariance_scale = r->residual_variance;
    r->warnings.push_back(
        std::string("the stated noise is too small: the residuals are ") + fmt(r->noise_scale, 2) +
        " times the stated noise (a right stated noise gives " + range +
        "); the sigmas are scaled up by that factor; correct the noise figures (" + what + ")");
  } else if (r->noise_scale < r->noise_scale_low) {
    r->noise_verdict = "stated noise too large";
    r->covariance_scale = r->residual_variance;
    r->warnings.push_back(
        std::string("the stated noise is too large: the residuals are ") + fmt(r->noise_scale, 2) +
        " times the stated noise (a right stated noise gives " + range +
        "); the sigmas are scaled down by that factor, and outliers smaller than the stated "
        "noise implies go unnoticed; correct the noise figures (" +
        what + ")");
  } else {
    r->noise_verdict = "consistent";
    r->covariance_scale = std::max(r->residual_variance, options.min_covariance_scale);
  }
}

// Median-based scale of per-observation chi-squares whose expected
// distribution is chi-square with k_eff degrees of freedom (Wilson-Hilferty
// median k (1 - 2 / (9k))^3): the residuals' scale that outliers cannot
// inflate.
double robust_variance(std::vector<double> chi2, double k_eff) {
  if (chi2.empty() || !(k_eff > 0.0)) return 1.0;
  std::nth_element(chi2.begin(), chi2.begin() + chi2.size() / 2, chi2.end());
  const double med = chi2[chi2.size() / 2];
  const double expected = k_eff * std::pow(1.0 - 2.0 / (9.0 * k_eff), 3);
  return expected > 0.0 ? med / expected : 1.0;
}

void fill_sigmas(HandEyeResult* r) {
  for (int i = 0; i < 3; ++i) {
    r->sigma_rot_deg[i] = std::sqrt(std::max(r->covariance_S(i, i), 0.0)) * kRadToDeg;
    r->sigma_t_mm[i] = std::sqrt(std::max(r->covariance_S(3 + i, 3 + i), 0.0));
  }
}

Vector6d twist_of(const Matrix6d& L, const double* e) {
  return L * Eigen::Map<const Vector6d>(e);
}

void common_guidance(int inliers, const MotionFindings& m, HandEyeResult* r) {
  if (inliers < 12) {
    r->guidance.push_back("only " + std::to_string(inliers) +
                          " usable poses: 15-25 poses reduce the sigmas roughly as 1/sqrt(poses)");
  }
  if (!m.no_rotation && m.rotation_rms_deg < 10.0) {
    r->guidance.push_back("the tool rotates little between poses (RMS " +
                          fmt(m.rotation_rms_deg, 1) +
                          " deg): rotations of 20-40 deg about two or three axes make the "
                          "translation of T_N_S better determined");
  }
}

// ---------------------------------------------------- point-based pieces ---

bool validate_points(const std::vector<PointObservation>& obs, const HandEyeOptions& options,
                     std::string* error) {
  if (static_cast<int>(obs.size()) < options.min_observations) {
    *error = "too few observations: " + std::to_string(obs.size()) + " given, at least " +
             std::to_string(options.min_observations) + " needed (15-25 recommended)";
    return false;
  }
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const auto& o = obs[i];
    const std::string who = name_of(o.label, i);
    if (!is_valid_rigid(o.T_B_N, 1e-6)) {
      *error = who + ": T_B_N is not a finite rigid transform";
      return false;
    }
    if (!o.p_S.allFinite()) {
      *error = who + ": p_S is not finite";
      return false;
    }
    if (!(o.sigma_mm > 0.0) || !std::isfinite(o.sigma_mm)) {
      *error = who + ": the measurement sigma must be a positive number of mm";
      return false;
    }
    if (!std::isfinite(o.sigma_across_mm) || !o.plane_normal_S.allFinite() ||
        !(o.plane_normal_S.norm() > 0.5)) {
      *error = who + ": the across-plane sigma or the plane normal is not finite";
      return false;
    }
    if (!finite_matrix(o.pose_sqrt_cov)) {
      *error = who + ": the pose uncertainty is not finite";
      return false;
    }
  }
  return true;
}

// Linear closed form: with p_S,j = c + sum_i a_ji b_i (principal axes b_i of
// the measured points), R_j (w + sum_i a_ji m_i) - p_B = -t_j is linear in
// w = R c + t, m_i = R b_i and p_B; R follows by orthogonal Procrustes.
bool linear_point_start(const std::vector<PointObservation>& obs, Transform* T_N_S,
                        Eigen::Vector3d* p_B, std::string* error) {
  const int n = static_cast<int>(obs.size());
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& o : obs) c += o.p_S;
  c /= n;
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& o : obs) C += (o.p_S - c) * (o.p_S - c).transpose();
  C /= n;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  std::vector<Eigen::Vector3d> basis;
  for (int i = 2; i >= 0; --i) {
    if (std::sqrt(std::max(es.eigenvalues()[i], 0.0)) >= kFeatureSpreadMm)
      basis.push_back(es.eigenvectors().col(i));
  }
  if (basis.size() < 2) {
    *error = "feature spread";
    return false;
  }
  const int k = static_cast<int>(basis.size());
  const int cols = 6 + 3 * k;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * n, cols);
  Eigen::VectorXd b(3 * n);
  for (int j = 0; j < n; ++j) {
    const Eigen::Matrix3d Rj = obs[j].T_B_N.linear();
    A.block<3, 3>(3 * j, 0) = Rj;
    for (int i = 0; i < k; ++i) A.block<3, 3>(3 * j, 3 + 3 * i) = basis[i].dot(obs[j].p_S - c) * Rj;
    A.block<3, 3>(3 * j, 3 + 3 * k) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * j) = -obs[j].T_B_N.translation();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd s = svd.singularValues();
  if (!(s[s.size() - 1] > 1e-9 * s[0])) {
    *error = "rank";
    return false;
  }
  const Eigen::VectorXd x = svd.solve(b);
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (int i = 0; i < k; ++i) M += x.segment<3>(3 + 3 * i) * basis[i].transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> ps(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (ps.matrixU() * ps.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d R = ps.matrixU() * D * ps.matrixV().transpose();
  *T_N_S = Transform::Identity();
  T_N_S->linear() = R;
  T_N_S->translation() = x.segment<3>(0) - R * c;
  *p_B = x.segment<3>(3 + 3 * k);
  return true;
}

struct PointState {
  QuatBlock q;
  double t[3] = {0, 0, 0};
  double p_B[3] = {0, 0, 0};
  std::vector<std::array<double, 6>> e;
};

void build_point_problem(ceres::Problem* problem, const std::vector<PointObservation>& obs,
                         const std::vector<bool>& inlier, PointState* s, bool robust,
                         double outlier_p, double loss_scale = 1.0) {
  problem->AddParameterBlock(s->q.v, 4, new ceres::EigenQuaternionManifold);
  problem->AddParameterBlock(s->t, 3);
  problem->AddParameterBlock(s->p_B, 3);
  const double a_meas = loss_scale * std::sqrt(chi2_quantile(3, outlier_p));
  const double a_prior = loss_scale * std::sqrt(chi2_quantile(6, outlier_p));
  for (std::size_t j = 0; j < obs.size(); ++j) {
    if (!inlier[j]) continue;
    const auto& o = obs[j];
    auto* cost = new ceres::AutoDiffCostFunction<PointHandEyeCost, 3, 4, 3, 3, 6>(
        new PointHandEyeCost(o.T_B_N, o.pose_sqrt_cov, o.p_S, o.whitening_S()));
    problem->AddResidualBlock(cost, robust ? new ceres::CauchyLoss(a_meas) : nullptr, s->q.v, s->t,
                              s->p_B, s->e[j].data());
    auto* prior = new ceres::AutoDiffCostFunction<PosePriorCost, 6, 6>(new PosePriorCost);
    problem->AddResidualBlock(prior, robust ? new ceres::CauchyLoss(a_prior) : nullptr,
                              s->e[j].data());
  }
}

bool run_solver(ceres::Problem* problem, int max_iterations, std::string* error) {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = 1e-12;
  so.gradient_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem, &summary);
  if (!summary.IsSolutionUsable()) {
    *error = "the solver failed: " + summary.message;
    return false;
  }
  return true;
}

}  // namespace

// ------------------------------------------------------------- utilities ---

Eigen::Matrix3d PointObservation::covariance_S() const {
  if (sigma_across_mm < 0.0) return sigma_mm * sigma_mm * Eigen::Matrix3d::Identity();
  const Eigen::Vector3d n = plane_normal_S.normalized();
  const double sa = std::max(sigma_across_mm, kMinAcrossSigmaMm);
  const Eigen::Matrix3d P = n * n.transpose();
  return sigma_mm * sigma_mm * (Eigen::Matrix3d::Identity() - P) + sa * sa * P;
}

Eigen::Matrix3d PointObservation::whitening_S() const {
  if (sigma_across_mm < 0.0) return Eigen::Matrix3d::Identity() / sigma_mm;
  const Eigen::Vector3d n = plane_normal_S.normalized();
  const double sa = std::max(sigma_across_mm, kMinAcrossSigmaMm);
  const Eigen::Matrix3d P = n * n.transpose();
  return (Eigen::Matrix3d::Identity() - P) / sigma_mm + P / sa;
}

Matrix6d flange_pose_sqrt_cov(double sigma_rot_rad, double sigma_trans_mm) {
  Matrix6d L = Matrix6d::Zero();
  L.topLeftCorner<3, 3>() = sigma_rot_rad * Eigen::Matrix3d::Identity();
  L.bottomRightCorner<3, 3>() = sigma_trans_mm * Eigen::Matrix3d::Identity();
  return L;
}

double chi2_quantile(int dof, double probability) {
  // Acklam-style rational approximation is overkill here: the inverse normal
  // by bisection on erfc, then Wilson-Hilferty.
  double lo = -10.0, hi = 10.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    const double cdf = 0.5 * std::erfc(-mid / std::sqrt(2.0));
    (cdf < probability ? lo : hi) = mid;
  }
  const double z = 0.5 * (lo + hi);
  const double k = dof;
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
}

PoseError pose_error_S(const Transform& T_N_S_est, const Transform& T_N_S_true) {
  const Transform D = T_N_S_est.inverse() * T_N_S_true;
  const Eigen::AngleAxisd aa(D.linear());
  return {D.translation(), aa.angle() * aa.axis()};
}

// ----------------------------------------------------------- point-based ---

HandEyeResult calibrate_point_based(const std::vector<PointObservation>& obs,
                                    const HandEyeOptions& options) {
  HandEyeResult r;
  r.method = "point";
  if (!validate_points(obs, options, &r.error)) return r;

  std::vector<Transform> poses;
  for (const auto& o : obs) poses.push_back(o.T_B_N);
  const MotionFindings motion = analyse_rotations(poses);
  const SpreadFindings spread = analyse_feature_spread(obs);
  auto refuse = [&](const std::string& why) {
    r.ok = false;
    r.error = "degenerate calibration set, refused: " + why;
    return r;
  };
  if (motion.no_rotation || motion.single_axis)
    return refuse(describe_rotation_problem(motion, false));
  if (spread.on_a_point || spread.on_a_line) return refuse(describe_spread_problem(spread));

  Transform T0;
  Eigen::Vector3d p_B0;
  if (options.T_N_S_guess) {
    T0 = *options.T_N_S_guess;
    p_B0 = Eigen::Vector3d::Zero();
    for (const auto& o : obs) p_B0 += o.T_B_N * (T0 * o.p_S);
    p_B0 /= static_cast<double>(obs.size());
  } else {
    std::string why;
    if (!linear_point_start(obs, &T0, &p_B0, &why)) {
      return refuse("the linear solution is singular: the poses do not determine T_N_S (" + why +
                    ")");
    }
    r.closed_form.push_back({"linear", T0, true});
  }

  PointState s;
  s.q.set(T0.linear());
  for (int i = 0; i < 3; ++i) {
    s.t[i] = T0.translation()[i];
    s.p_B[i] = p_B0[i];
  }
  s.e.assign(obs.size(), std::array<double, 6>{});
  std::vector<bool> inlier(obs.size(), true);

  // Stage 1: robust solve and outlier test, judged against the robust scale
  // of the residuals (a stated noise that is wrong must not turn good poses
  // into outliers); solved again with the loss scaled when the scale is off.
  if (options.robust) {
    const double limit = chi2_quantile(3, options.outlier_probability);
    const double k_eff = 3.0 - 9.0 / static_cast<double>(obs.size());
    double loss_scale = 1.0;
    const PointState start = s;
    for (int pass = 0; pass < 2; ++pass) {
      s = start;
      std::fill(inlier.begin(), inlier.end(), true);
      ceres::Problem problem;
      build_point_problem(&problem, obs, inlier, &s, true, options.outlier_probability, loss_scale);
      if (!run_solver(&problem, options.max_iterations, &r.error)) return r;
      std::vector<double> chi2(obs.size());
      for (std::size_t j = 0; j < obs.size(); ++j) {
        PointHandEyeCost c(obs[j].T_B_N, obs[j].pose_sqrt_cov, obs[j].p_S, obs[j].whitening_S());
        double res[3];
        c(s.q.v, s.t, s.p_B, s.e[j].data(), res);
        chi2[j] = 0.0;
        for (double v : res) chi2[j] += v * v;
        for (double v : s.e[j]) chi2[j] += v * v;
      }
      r.robust_scale = std::sqrt(robust_variance(chi2, k_eff));
      for (std::size_t j = 0; j < obs.size(); ++j)
        inlier[j] = chi2[j] <= limit * r.robust_scale * r.robust_scale;
      if (std::abs(std::log(r.robust_scale / loss_scale)) < std::log(1.5)) break;
      loss_scale = r.robust_scale;
    }
  }
  // Stage 2: plain least squares on the inliers.
  const int inliers = static_cast<int>(std::count(inlier.begin(), inlier.end(), true));
  r.outlier_count = static_cast<int>(obs.size()) - inliers;
  if (inliers < options.min_observations ||
      r.outlier_count > options.max_outlier_fraction * static_cast<double>(obs.size())) {
    r.error = std::to_string(r.outlier_count) + " of " + std::to_string(obs.size()) +
              " observations are outliers, " + std::to_string(inliers) +
              " remain: too few to trust a result (check the feature measurements and the poses)";
    return r;
  }
  ceres::Problem problem;
  build_point_problem(&problem, obs, inlier, &s, false, options.outlier_probability);
  if (!run_solver(&problem, options.max_iterations, &r.error)) return r;

  r.T_N_S = make_T(s.q, s.t);
  r.p_B = Eigen::Vector3d(s.p_B[0], s.p_B[1], s.p_B[2]);
  double cost = 0.0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  r.ssr = 2.0 * cost;
  r.residual_count = 9 * inliers;
  r.parameter_count = 9 + 6 * inliers;
  const int dof = r.residual_count - r.parameter_count;
  if (dof <= 0) {
    r.error = "too few observations for a redundant solution";
    return r;
  }
  r.residual_variance = r.ssr / dof;

  // Per-observation residuals (all observations, outliers included).
  double sum_sq = 0.0;
  for (std::size_t j = 0; j < obs.size(); ++j) {
    const auto& o = obs[j];
    ObservationResidual orr;
    orr.label = name_of(o.label, j);
    const Eigen::Vector3d nominal = r.T_N_S.inverse() * (o.T_B_N.inverse() * r.p_B) - o.p_S;
    orr.rms = nominal.norm() / std::sqrt(3.0);
    orr.max = nominal.cwiseAbs().maxCoeff();
    PointHandEyeCost c(o.T_B_N, o.pose_sqrt_cov, o.p_S, o.whitening_S());
    double res[3];
    c(s.q.v, s.t, s.p_B, s.e[j].data(), res);
    const Eigen::Vector3d fitted =
        o.covariance_S().llt().matrixL() * Eigen::Vector3d(res[0], res[1], res[2]);
    orr.rms_fitted = fitted.norm() / std::sqrt(3.0);
    orr.chi2 = res[0] * res[0] + res[1] * res[1] + res[2] * res[2];
    for (double v : s.e[j]) orr.chi2 += v * v;
    const Vector6d xi = twist_of(o.pose_sqrt_cov, s.e[j].data());
    orr.pose_correction_deg = xi.head<3>().norm() * kRadToDeg;
    orr.pose_correction_mm = xi.tail<3>().norm();
    orr.outlier = !inlier[j];
    if (inlier[j]) {
      sum_sq += nominal.squaredNorm();
      r.max_residual = std::max(r.max_residual, orr.max);
    } else {
      r.warnings.push_back(orr.label + ": outlier (residual " + fmt(nominal.norm()) +
                           " mm), left out of the solution; check this measurement and its pose");
    }
    r.observations.push_back(orr);
  }
  r.rms = std::sqrt(sum_sq / (3.0 * inliers));

  // Observability of [rot_S, t_S, p_B] with the pose corrections marginalised.
  std::vector<double*> blocks = {s.q.v, s.t, s.p_B};
  for (std::size_t j = 0; j < obs.size(); ++j)
    if (inlier[j]) blocks.push_back(s.e[j].data());
  const Eigen::MatrixXd J = dense_jacobian(problem, blocks);
  const Eigen::Matrix3d R = r.T_N_S.linear();
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(9, 9);
  A.block<3, 3>(0, 0) = 0.5 * R;
  A.block<3, 3>(3, 3) = R;
  const Eigen::MatrixXd H = main_information(J, 9, A);
  const std::vector<std::string> names = {"T_N_S.rot_x_S", "T_N_S.rot_y_S", "T_N_S.rot_z_S",
                                          "T_N_S.t_x_S",   "T_N_S.t_y_S",   "T_N_S.t_z_S",
                                          "p_B.x",         "p_B.y",         "p_B.z"};
  const std::vector<bool> is_rot = {true, true, true, false, false, false, false, false, false};
  check_noise(options, "sensor_noise_mm, pose_noise or joint_noise_deg", &r);
  r.observability =
      check_observability(H, names, is_rot, std::max(r.covariance_scale, 1.0), options);
  if (r.observability.degenerate) {
    std::string why = r.observability.diagnosis;
    const std::string m = describe_rotation_problem(motion, false);
    const std::string sp = describe_spread_problem(spread);
    if (!m.empty()) why += "; " + m;
    if (!sp.empty()) why += "; " + sp;
    return refuse(why);
  }
  if (r.observability.weakest_sigma_mm > options.warn_sigma_mm) {
    r.warnings.push_back("weakly determined: " + r.observability.diagnosis);
  }
  correlation_warnings(r.observability, 6, options, &r.warnings);

  Eigen::Matrix3d cov_p;
  if (!covariance_from_information(H, r.covariance_scale, &r.covariance_S, &cov_p, &r.error))
    return r;
  fill_sigmas(&r);
  for (int i = 0; i < 3; ++i) r.sigma_p_B_mm[i] = std::sqrt(std::max(cov_p(i, i), 0.0));
  common_guidance(inliers, motion, &r);
  if (spread.sigma_mm[1] < 2.0) {
    r.guidance.push_back("the feature covers little of the field of view (spread " +
                         fmt(spread.sigma_mm[0], 2) + " x " + fmt(spread.sigma_mm[1], 2) +
                         " mm): spreading it across y_S and z_S improves the rotation of T_N_S");
  }
  r.ok = true;
  return r;
}

// ------------------------------------------------------------ pose-based ---

namespace {

bool validate_boards(const std::vector<BoardObservation>& obs, const HandEyeOptions& options,
                     std::string* error) {
  if (static_cast<int>(obs.size()) < options.min_observations) {
    *error = "too few observations: " + std::to_string(obs.size()) + " given, at least " +
             std::to_string(options.min_observations) + " needed (15-25 recommended)";
    return false;
  }
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const auto& o = obs[i];
    const std::string who = name_of(o.label, i);
    if (!is_valid_rigid(o.T_B_N, 1e-6)) {
      *error = who + ": T_B_N is not a finite rigid transform";
      return false;
    }
    if (o.p_T.size() != o.uv.size()) {
      *error = who + ": " + std::to_string(o.p_T.size()) + " board points but " +
               std::to_string(o.uv.size()) + " pixels";
      return false;
    }
    if (o.uv.size() < 4) {
      *error = who + ": at least 4 corners are needed, got " + std::to_string(o.uv.size());
      return false;
    }
    for (std::size_t k = 0; k < o.uv.size(); ++k) {
      if (!o.uv[k].allFinite() || !o.p_T[k].allFinite()) {
        *error = who + ": corner " + std::to_string(k) + " is not finite";
        return false;
      }
    }
    if (!(o.sigma_px > 0.0) || !std::isfinite(o.sigma_px)) {
      *error = who + ": the pixel sigma must be positive";
      return false;
    }
    if (!finite_matrix(o.pose_sqrt_cov)) {
      *error = who + ": the pose uncertainty is not finite";
      return false;
    }
  }
  return true;
}

bool board_pose_in_camera(const BoardObservation& o, const SensorModel& sensor, Transform* T_K_T) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (std::size_t k = 0; k < o.uv.size(); ++k) {
    object.emplace_back(o.p_T[k].x(), o.p_T[k].y(), o.p_T[k].z());
    image.emplace_back(o.uv[k].x(), o.uv[k].y());
  }
  const cv::Matx33d K(sensor.camera.fx, 0, sensor.camera.cx, 0, sensor.camera.fy, sensor.camera.cy,
                      0, 0, 1);
  std::vector<double> dist(sensor.camera.dist.begin(),
                           sensor.camera.dist.begin() + sensor.camera.dist_count);
  cv::Mat rvec, tvec;
  bool planar = true;
  for (const auto& p : o.p_T) planar = planar && std::abs(p.z()) < 1e-9;
  try {
    if (!cv::solvePnP(object, image, K, dist, rvec, tvec, false,
                      planar ? cv::SOLVEPNP_IPPE : cv::SOLVEPNP_ITERATIVE)) {
      return false;
    }
  } catch (const cv::Exception&) {
    return false;
  }
  cv::Mat Rm;
  cv::Rodrigues(rvec, Rm);
  Eigen::Matrix3d R;
  cv::cv2eigen(Rm, R);
  *T_K_T = Transform::Identity();
  T_K_T->linear() = R;
  T_K_T->translation() =
      Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  return true;
}

Transform average_transforms(const std::vector<Transform>& Ts) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (const auto& T : Ts) {
    const Eigen::Quaterniond q(T.linear());
    const Eigen::Vector4d v(q.w(), q.x(), q.y(), q.z());
    M += v * v.transpose();
    t += T.translation();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(M);
  const Eigen::Vector4d v = es.eigenvectors().col(3);
  Transform T = Transform::Identity();
  T.linear() = Eigen::Quaterniond(v[0], v[1], v[2], v[3]).normalized().toRotationMatrix();
  T.translation() = t / static_cast<double>(Ts.size());
  return T;
}

struct BoardState {
  QuatBlock q;
  double t[3] = {0, 0, 0};
  QuatBlock q_B_T;
  double t_B_T[3] = {0, 0, 0};
  std::vector<std::array<double, 6>> e;
};

void build_board_problem(ceres::Problem* problem, const std::vector<BoardObservation>& obs,
                         const SensorModel& sensor, const std::vector<bool>& inlier,
                         const std::vector<std::vector<bool>>& corner_ok, BoardState* s,
                         bool robust, double outlier_p, double loss_scale = 1.0) {
  problem->AddParameterBlock(s->q.v, 4, new ceres::EigenQuaternionManifold);
  problem->AddParameterBlock(s->t, 3);
  problem->AddParameterBlock(s->q_B_T.v, 4, new ceres::EigenQuaternionManifold);
  problem->AddParameterBlock(s->t_B_T, 3);
  const Transform T_K_S = sensor.T_S_K.inverse();
  const CameraParams cam = CameraParams::from(sensor.camera);
  const double a_meas = loss_scale * std::sqrt(chi2_quantile(2, outlier_p));
  const double a_prior = loss_scale * std::sqrt(chi2_quantile(6, outlier_p));
  for (std::size_t j = 0; j < obs.size(); ++j) {
    if (!inlier[j]) continue;
    const auto& o = obs[j];
    for (std::size_t k = 0; k < o.uv.size(); ++k) {
      if (!corner_ok[j][k]) continue;
      auto* cost = new ceres::AutoDiffCostFunction<BoardReprojectionCost, 2, 4, 3, 4, 3, 6>(
          new BoardReprojectionCost(o.T_B_N, o.pose_sqrt_cov, T_K_S, cam, o.p_T[k], o.uv[k],
                                    o.sigma_px));
      problem->AddResidualBlock(cost, robust ? new ceres::CauchyLoss(a_meas) : nullptr, s->q.v,
                                s->t, s->q_B_T.v, s->t_B_T, s->e[j].data());
    }
    auto* prior = new ceres::AutoDiffCostFunction<PosePriorCost, 6, 6>(new PosePriorCost);
    problem->AddResidualBlock(prior, robust ? new ceres::CauchyLoss(a_prior) : nullptr,
                              s->e[j].data());
  }
}

// Squared whitened residuals of one image's corners (with correction e).
std::vector<double> corner_chi2(const BoardObservation& o, const SensorModel& sensor,
                                const BoardState& s, const double* e) {
  const Transform T_K_S = sensor.T_S_K.inverse();
  const CameraParams cam = CameraParams::from(sensor.camera);
  std::vector<double> out;
  for (std::size_t k = 0; k < o.uv.size(); ++k) {
    BoardReprojectionCost c(o.T_B_N, o.pose_sqrt_cov, T_K_S, cam, o.p_T[k], o.uv[k], o.sigma_px);
    double res[2] = {1e6, 1e6};
    c(s.q.v, s.t, s.q_B_T.v, s.t_B_T, e, res);
    out.push_back(res[0] * res[0] + res[1] * res[1]);
  }
  return out;
}

}  // namespace

ClosedFormEstimate closed_form_pose_based(const std::vector<BoardObservation>& obs,
                                          const SensorModel& sensor, const std::string& method) {
  ClosedFormEstimate out;
  out.method = method;
  cv::HandEyeCalibrationMethod m;
  if (method == "PARK") {
    m = cv::CALIB_HAND_EYE_PARK;
  } else if (method == "ANDREFF") {
    m = cv::CALIB_HAND_EYE_ANDREFF;
  } else {
    return out;  // TSAI, HORAUD, DANIILIDIS are not offered (OpenCV 4.6 bug)
  }
  std::vector<cv::Mat> R_B_N, t_B_N, R_K_T, t_K_T;
  for (const auto& o : obs) {
    Transform T_K_T;
    if (!board_pose_in_camera(o, sensor, &T_K_T)) continue;
    cv::Mat R1, t1, R2, t2;
    cv::eigen2cv(Eigen::Matrix3d(o.T_B_N.linear()), R1);
    cv::eigen2cv(Eigen::Vector3d(o.T_B_N.translation()), t1);
    cv::eigen2cv(Eigen::Matrix3d(T_K_T.linear()), R2);
    cv::eigen2cv(Eigen::Vector3d(T_K_T.translation()), t2);
    R_B_N.push_back(R1);
    t_B_N.push_back(t1);
    R_K_T.push_back(R2);
    t_K_T.push_back(t2);
  }
  if (R_B_N.size() < 3) return out;
  cv::Mat R_N_K, t_N_K;
  try {
    cv::calibrateHandEye(R_B_N, t_B_N, R_K_T, t_K_T, R_N_K, t_N_K, m);
  } catch (const cv::Exception&) {
    return out;
  }
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  cv::cv2eigen(R_N_K, R);
  cv::cv2eigen(t_N_K, t);
  if (!R.allFinite() || !t.allFinite()) return out;
  Transform T_N_K = Transform::Identity();
  // Re-orthonormalise (OpenCV returns a rotation to numerical precision).
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  T_N_K.linear() = svd.matrixU() * svd.matrixV().transpose();
  T_N_K.translation() = t;
  if (T_N_K.linear().determinant() < 0) return out;
  out.T_N_S = T_N_K * sensor.T_S_K.inverse();
  out.ok = true;
  return out;
}

HandEyeResult calibrate_pose_based(const std::vector<BoardObservation>& obs,
                                   const SensorModel& sensor, const HandEyeOptions& options) {
  HandEyeResult r;
  r.method = "board";
  if (!validate_boards(obs, options, &r.error)) return r;

  std::vector<Transform> poses;
  for (const auto& o : obs) poses.push_back(o.T_B_N);
  const MotionFindings motion = analyse_rotations(poses);
  auto refuse = [&](const std::string& why) {
    r.ok = false;
    r.error = "degenerate calibration set, refused: " + why;
    return r;
  };
  if (motion.no_rotation || motion.single_axis)
    return refuse(describe_rotation_problem(motion, true));

  // Board poses in the camera (for the start values).
  std::vector<std::optional<Transform>> T_K_T(obs.size());
  for (std::size_t j = 0; j < obs.size(); ++j) {
    Transform T;
    if (board_pose_in_camera(obs[j], sensor, &T)) T_K_T[j] = T;
  }
  auto board_start = [&](const Transform& T_N_S) {
    std::vector<Transform> cands;
    const Transform T_N_K = T_N_S * sensor.T_S_K;
    for (std::size_t j = 0; j < obs.size(); ++j)
      if (T_K_T[j]) cands.push_back(obs[j].T_B_N * T_N_K * *T_K_T[j]);
    return cands.empty() ? Transform::Identity() : average_transforms(cands);
  };

  BoardState s;
  s.e.assign(obs.size(), std::array<double, 6>{});
  std::vector<bool> inlier(obs.size(), true);
  std::vector<std::vector<bool>> corner_ok(obs.size());
  for (std::size_t j = 0; j < obs.size(); ++j) corner_ok[j].assign(obs[j].uv.size(), true);
  auto set_state = [&](const Transform& T_N_S) {
    const Transform T_B_T = board_start(T_N_S);
    s.q.set(T_N_S.linear());
    s.q_B_T.set(T_B_T.linear());
    for (int i = 0; i < 3; ++i) {
      s.t[i] = T_N_S.translation()[i];
      s.t_B_T[i] = T_B_T.translation()[i];
    }
  };
  // Median whitened corner residual of a start (to choose between PARK and ANDREFF).
  auto start_score = [&](const Transform& T_N_S) {
    set_state(T_N_S);
    std::vector<double> all;
    const std::array<double, 6> zero{};
    for (std::size_t j = 0; j < obs.size(); ++j) {
      const auto c = corner_chi2(obs[j], sensor, s, zero.data());
      all.insert(all.end(), c.begin(), c.end());
    }
    std::nth_element(all.begin(), all.begin() + all.size() / 2, all.end());
    return all[all.size() / 2];
  };

  Transform T0 = Transform::Identity();
  if (options.T_N_S_guess) {
    T0 = *options.T_N_S_guess;
  } else {
    double best = std::numeric_limits<double>::infinity();
    for (const char* m : {"PARK", "ANDREFF"}) {
      ClosedFormEstimate cf = closed_form_pose_based(obs, sensor, m);
      r.closed_form.push_back(cf);
      if (!cf.ok) continue;
      const double score = start_score(cf.T_N_S);
      if (score < best) {
        best = score;
        T0 = cf.T_N_S;
      }
    }
    if (!std::isfinite(best)) {
      r.error =
          "neither PARK nor ANDREFF gives a start (too few board poses could be solved by PnP)";
      return r;
    }
  }
  set_state(T0);

  if (options.robust) {
    // Judged against the robust scale of the corner residuals (see the
    // point-based stage 1).
    const double corner_limit = chi2_quantile(2, options.outlier_probability);
    const double prior_limit = chi2_quantile(6, options.outlier_probability);
    std::size_t corners_total = 0;
    for (const auto& o : obs) corners_total += o.uv.size();
    const double k_eff = 2.0 - 12.0 / static_cast<double>(corners_total);
    double loss_scale = 1.0;
    const BoardState start = s;
    for (int pass = 0; pass < 2; ++pass) {
      s = start;
      std::fill(inlier.begin(), inlier.end(), true);
      for (std::size_t j = 0; j < obs.size(); ++j) corner_ok[j].assign(obs[j].uv.size(), true);
      ceres::Problem problem;
      build_board_problem(&problem, obs, sensor, inlier, corner_ok, &s, true,
                          options.outlier_probability, loss_scale);
      if (!run_solver(&problem, options.max_iterations, &r.error)) return r;
      std::vector<std::vector<double>> c(obs.size());
      std::vector<double> all;
      for (std::size_t j = 0; j < obs.size(); ++j) {
        c[j] = corner_chi2(obs[j], sensor, s, s.e[j].data());
        all.insert(all.end(), c[j].begin(), c[j].end());
      }
      r.robust_scale = std::sqrt(robust_variance(all, k_eff));
      const double s2 = r.robust_scale * r.robust_scale;
      for (std::size_t j = 0; j < obs.size(); ++j) {
        int bad = 0;
        for (std::size_t k = 0; k < c[j].size(); ++k) {
          corner_ok[j][k] = c[j][k] <= corner_limit * s2;
          bad += corner_ok[j][k] ? 0 : 1;
        }
        double prior = 0.0;
        for (double v : s.e[j]) prior += v * v;
        inlier[j] = prior <= prior_limit * s2 && bad <= 0.3 * static_cast<double>(c[j].size());
      }
      if (std::abs(std::log(r.robust_scale / loss_scale)) < std::log(1.5)) break;
      loss_scale = r.robust_scale;
    }
  }
  for (auto& e : s.e) e.fill(0.0);

  const int inliers = static_cast<int>(std::count(inlier.begin(), inlier.end(), true));
  r.outlier_count = static_cast<int>(obs.size()) - inliers;
  if (inliers < options.min_observations ||
      r.outlier_count > options.max_outlier_fraction * static_cast<double>(obs.size())) {
    r.error = std::to_string(r.outlier_count) + " of " + std::to_string(obs.size()) +
              " board poses are outliers, " + std::to_string(inliers) +
              " remain: too few to trust a result (check the robot poses and the board detection)";
    return r;
  }
  ceres::Problem problem;
  build_board_problem(&problem, obs, sensor, inlier, corner_ok, &s, false,
                      options.outlier_probability);
  if (!run_solver(&problem, options.max_iterations, &r.error)) return r;

  r.T_N_S = make_T(s.q, s.t);
  r.T_B_T = make_T(s.q_B_T, s.t_B_T);
  double cost = 0.0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  r.ssr = 2.0 * cost;
  int corners = 0;
  for (std::size_t j = 0; j < obs.size(); ++j)
    if (inlier[j])
      corners += static_cast<int>(std::count(corner_ok[j].begin(), corner_ok[j].end(), true));
  r.residual_count = 2 * corners + 6 * inliers;
  r.parameter_count = 12 + 6 * inliers;
  const int dof = r.residual_count - r.parameter_count;
  if (dof <= 0) {
    r.error = "too few corners for a redundant solution";
    return r;
  }
  r.residual_variance = r.ssr / dof;

  double sum_sq = 0.0;
  int sum_n = 0;
  const std::array<double, 6> zero{};
  for (std::size_t j = 0; j < obs.size(); ++j) {
    const auto& o = obs[j];
    ObservationResidual orr;
    orr.label = name_of(o.label, j);
    const auto nominal = corner_chi2(o, sensor, s, zero.data());
    const auto fitted = corner_chi2(o, sensor, s, s.e[j].data());
    double ss_nom = 0.0, ss_fit = 0.0, mx = 0.0, chi2 = 0.0;
    for (std::size_t k = 0; k < nominal.size(); ++k) {
      ss_nom += nominal[k];
      ss_fit += fitted[k];
      mx = std::max(mx, std::sqrt(nominal[k]));
      if (corner_ok[j][k]) chi2 += fitted[k];
      orr.outlier_corners += corner_ok[j][k] ? 0 : 1;
    }
    const double n2 = 2.0 * static_cast<double>(nominal.size());
    orr.rms = o.sigma_px * std::sqrt(ss_nom / n2);
    orr.rms_fitted = o.sigma_px * std::sqrt(ss_fit / n2);
    orr.max = o.sigma_px * mx;
    for (double v : s.e[j]) chi2 += v * v;
    orr.chi2 = chi2;
    const Vector6d xi = twist_of(o.pose_sqrt_cov, s.e[j].data());
    orr.pose_correction_deg = xi.head<3>().norm() * kRadToDeg;
    orr.pose_correction_mm = xi.tail<3>().norm();
    orr.outlier = !inlier[j];
    if (inlier[j]) {
      sum_sq += o.sigma_px * o.sigma_px * ss_fit;
      sum_n += static_cast<int>(n2);
      r.max_residual = std::max(
          r.max_residual, o.sigma_px * std::sqrt(*std::max_element(fitted.begin(), fitted.end())));
      if (orr.outlier_corners > 0) {
        r.warnings.push_back(orr.label + ": " + std::to_string(orr.outlier_corners) +
                             " corner(s) flagged as outliers and left out");
      }
    } else {
      r.warnings.push_back(
          orr.label + ": outlier pose (reprojection RMS " + fmt(orr.rms, 2) +
          " px with the nominal pose), left out; check this robot pose and the board detection");
    }
    r.observations.push_back(orr);
  }
  r.rms = std::sqrt(sum_sq / std::max(sum_n, 1));

  std::vector<double*> blocks = {s.q.v, s.t, s.q_B_T.v, s.t_B_T};
  for (std::size_t j = 0; j < obs.size(); ++j)
    if (inlier[j]) blocks.push_back(s.e[j].data());
  const Eigen::MatrixXd J = dense_jacobian(problem, blocks);
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(12, 12);
  A.block<3, 3>(0, 0) = 0.5 * r.T_N_S.linear();
  A.block<3, 3>(3, 3) = r.T_N_S.linear();
  A.block<3, 3>(6, 6) = 0.5 * Eigen::Matrix3d::Identity();
  const Eigen::MatrixXd H = main_information(J, 12, A);
  const std::vector<std::string> names = {"T_N_S.rot_x_S", "T_N_S.rot_y_S", "T_N_S.rot_z_S",
                                          "T_N_S.t_x_S",   "T_N_S.t_y_S",   "T_N_S.t_z_S",
                                          "T_B_T.rot_x_B", "T_B_T.rot_y_B", "T_B_T.rot_z_B",
                                          "T_B_T.t_x",     "T_B_T.t_y",     "T_B_T.t_z"};
  std::vector<bool> is_rot(12, false);
  for (int i : {0, 1, 2, 6, 7, 8}) is_rot[i] = true;
  check_noise(options, "pixel_noise_px, pose_noise or joint_noise_deg", &r);
  r.observability =
      check_observability(H, names, is_rot, std::max(r.covariance_scale, 1.0), options);
  if (r.observability.degenerate) {
    std::string why = r.observability.diagnosis;
    const std::string m = describe_rotation_problem(motion, true);
    if (!m.empty()) why += "; " + m;
    return refuse(why);
  }
  if (r.observability.weakest_sigma_mm > options.warn_sigma_mm) {
    r.warnings.push_back("weakly determined: " + r.observability.diagnosis);
  }
  correlation_warnings(r.observability, 6, options, &r.warnings);

  if (!covariance_from_information(H, r.covariance_scale, &r.covariance_S, nullptr, &r.error))
    return r;
  fill_sigmas(&r);
  common_guidance(inliers, motion, &r);
  r.ok = true;
  return r;
}

// -------------------------------------------------- Cramer-Rao bounds ---

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return m;
}

// The T_N_S block of the inverse of a Fisher information (first 6 rows).
bool bound_into(const Eigen::MatrixXd& F, CramerRaoBound* b) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(F);
  const double lmax = es.eigenvalues().maxCoeff();
  if (!(es.eigenvalues().minCoeff() > kRelativeNullSingularValue * lmax)) {
    b->error = "the Fisher information is singular: some parameter is unobservable on these poses";
    return false;
  }
  const Eigen::MatrixXd C = es.eigenvectors() * es.eigenvalues().cwiseInverse().asDiagonal() *
                            es.eigenvectors().transpose();
  b->covariance_S = C.topLeftCorner<6, 6>();
  for (int i = 0; i < 3; ++i) {
    b->sigma_rot_deg[i] = std::sqrt(b->covariance_S(i, i)) * kRadToDeg;
    b->sigma_t_mm[i] = std::sqrt(b->covariance_S(3 + i, 3 + i));
  }
  b->rms_rot_deg = std::sqrt(b->covariance_S.topLeftCorner<3, 3>().trace()) * kRadToDeg;
  b->rms_t_mm = std::sqrt(b->covariance_S.bottomRightCorner<3, 3>().trace());
  b->ok = true;
  return true;
}

}  // namespace

CramerRaoBound bound_from_information(const Eigen::MatrixXd& information) {
  CramerRaoBound b;
  bound_into(information, &b);
  return b;
}

Eigen::MatrixXd point_information(const PointObservation& o, const Transform& T_N_S,
                                  const Eigen::Vector3d& p_B, const Eigen::Matrix3d* sensor_cov_S) {
  // Unknowns theta = [omega_S, v_S, p_B] with T_N_S_true = T_N_S * [exp(omega), v].
  // Predicted p_S = exp(-omega) (T_N_S^-1 P(xi)^-1 T_N_B p_B - v): to first order
  //   d p_S = [p_S]x omega - v + R_S_B dp_B + R_S_N ([p_N]x w - u),  xi = [w; u] = L e,
  // so each pose measures A theta with covariance S + G G^T, G = R_S_N [[p_N]x, -I] L.
  // The rotation's inverse from the isometry's own inverse: an assignment from
  // a transpose into a new matrix trips GCC 12's -Wmaybe-uninitialized inside
  // Eigen's aliasing check in the asserting (sanitizer) build.
  const Eigen::Matrix3d R_S_N = T_N_S.inverse().rotation();
  const Transform T_N_B = o.T_B_N.inverse();
  const Eigen::Vector3d p_N = T_N_B * p_B;
  const Eigen::Vector3d p_S = T_N_S.inverse() * p_N;
  Eigen::Matrix<double, 3, 9> A;
  A << skew(p_S), -Eigen::Matrix3d::Identity(), R_S_N * T_N_B.linear();
  Eigen::Matrix<double, 3, 6> D;
  D << skew(p_N), -Eigen::Matrix3d::Identity();
  const Eigen::Matrix<double, 3, 6> G = R_S_N * D * o.pose_sqrt_cov;
  const Eigen::Matrix3d S = sensor_cov_S ? *sensor_cov_S : o.covariance_S();
  const Eigen::Matrix3d Sigma = S + G * G.transpose();
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(Sigma);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0))
    return Eigen::MatrixXd::Constant(9, 9, std::numeric_limits<double>::quiet_NaN());
  return A.transpose() * ldlt.solve(A);
}

CramerRaoBound point_based_crlb(const std::vector<PointObservation>& obs, const Transform& T_N_S,
                                const Eigen::Vector3d& p_B,
                                const std::vector<Eigen::Matrix3d>& sensor_cov_S) {
  CramerRaoBound b;
  if (!sensor_cov_S.empty() && sensor_cov_S.size() != obs.size()) {
    b.error = "sensor_cov_S has " + std::to_string(sensor_cov_S.size()) + " entries for " +
              std::to_string(obs.size()) + " observations";
    return b;
  }
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(9, 9);
  for (std::size_t j = 0; j < obs.size(); ++j) {
    const Eigen::MatrixXd Fj =
        point_information(obs[j], T_N_S, p_B, sensor_cov_S.empty() ? nullptr : &sensor_cov_S[j]);
    if (!Fj.allFinite()) {
      b.error = name_of(obs[j].label, j) + ": the measurement covariance is singular";
      return b;
    }
    F += Fj;
  }
  bound_into(F, &b);
  return b;
}

Eigen::MatrixXd pose_based_information(const std::vector<BoardObservation>& obs,
                                       const SensorModel& sensor, const Transform& T_N_S,
                                       const Transform& T_B_T) {
  // The estimator's own whitened problem evaluated at the given poses: J^T J
  // is the Fisher information of [T_N_S, T_B_T, pose corrections]; the
  // corrections are marginalised (Schur complement), which is the pixel
  // noise plus the propagated flange-pose noise.
  BoardState s;
  s.q.set(T_N_S.linear());
  s.q_B_T.set(T_B_T.linear());
  for (int i = 0; i < 3; ++i) {
    s.t[i] = T_N_S.translation()[i];
    s.t_B_T[i] = T_B_T.translation()[i];
  }
  s.e.assign(obs.size(), std::array<double, 6>{});
  const std::vector<bool> inlier(obs.size(), true);
  std::vector<std::vector<bool>> corner_ok(obs.size());
  for (std::size_t j = 0; j < obs.size(); ++j) corner_ok[j].assign(obs[j].uv.size(), true);
  ceres::Problem problem;
  build_board_problem(&problem, obs, sensor, inlier, corner_ok, &s, false, 0.999);
  std::vector<double*> blocks = {s.q.v, s.t, s.q_B_T.v, s.t_B_T};
  for (auto& e : s.e) blocks.push_back(e.data());
  const Eigen::MatrixXd J = dense_jacobian(problem, blocks);
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(12, 12);
  A.block<3, 3>(0, 0) = 0.5 * T_N_S.linear();
  A.block<3, 3>(3, 3) = T_N_S.linear();
  A.block<3, 3>(6, 6) = 0.5 * Eigen::Matrix3d::Identity();
  return main_information(J, 12, A);
}

CramerRaoBound pose_based_crlb(const std::vector<BoardObservation>& obs, const SensorModel& sensor,
                               const Transform& T_N_S, const Transform& T_B_T) {
  CramerRaoBound b;
  bound_into(pose_based_information(obs, sensor, T_N_S, T_B_T), &b);
  return b;
}

}  // namespace seamtrack::calib
