// Hand-eye calibration: gradient checks of every cost functor, recovery of
// synthetic ground truth, honest sigmas, outlier flags and the refusal of
// degenerate sets.
#include "seamtrack/calib/handeye.hpp"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "cost_functions.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace seamtrack::calib {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
// Gradient checks: the automatic Jacobian within 1e-6 of the largest entry
// of its column of central differences (Richardson-extrapolated, steps of
// 1e-3 x max(1, |x|): truncation ~1e-12 relative, rounding ~1e-13).
constexpr double kGradientRelativePrecision = 1e-6;
constexpr double kDifferenceStep = 1e-3;
constexpr double kNoiseFreeTranslationMm = 1e-6;
constexpr double kNoiseFreeRotationDeg = 1e-6;
// Accuracy with the issue's noise (0.01 deg joints, 0.02 mm points, 0.1 px):
// bounds about 1.5x the RMS measured by calib_accuracy over 100 trials.
constexpr double kPointTranslationRmsMm = 0.15;
constexpr double kPointRotationRmsDeg = 1.5;
constexpr double kBoardTranslationMedianMm = 0.2;
constexpr double kBoardRotationMedianDeg = 0.07;
// The refinement must beat the closed form by this factor where the data
// carry the information (no robot noise), and never be worse with it.
constexpr double kRefinementGain = 2.0;
constexpr double kMinCoverage = 0.9;  // fraction of trials within 3 sigma (small sample)
constexpr int kPointTrials = 12;
constexpr int kBoardTrials = 6;
constexpr int kPoses = 20;

SensorModel default_sensor() {
  return load_sensor_model(std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml");
}

bool within_3_sigma(const HandEyeResult& r, const Transform& truth) {
  const PoseError e = pose_error_S(r.T_N_S, truth);
  for (int i = 0; i < 3; ++i) {
    if (std::abs(e.t_mm[i]) > 3.0 * r.sigma_t_mm[i]) return false;
    if (std::abs(e.rot_rad[i]) * kRadToDeg > 3.0 * r.sigma_rot_deg[i]) return false;
  }
  return true;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// ------------------------------------------------------- gradient checks ---

// The automatic Jacobian of a cost in its ambient parameters (4 quaternion
// components, not the manifold's 3) against our own central differences
// with one Richardson step (error O(h^4)). Not ceres::GradientChecker: its
// results are Eigen objects allocated inside Debian's unsanitized libceres
// and freed here, which the sanitized build reports as a mismatch.
void expect_gradients_ok(const ceres::CostFunction& cost,
                         const std::vector<const double*>& params) {
  const std::vector<std::int32_t>& sizes = cost.parameter_block_sizes();
  ASSERT_EQ(sizes.size(), params.size());
  const int m = cost.num_residuals();
  std::vector<std::vector<double>> x(sizes.size()), J(sizes.size());
  std::vector<const double*> xp;
  std::vector<double*> jp;
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    x[b].assign(params[b], params[b] + sizes[b]);
    J[b].assign(static_cast<std::size_t>(m * sizes[b]), 0.0);
  }
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    xp.push_back(x[b].data());
    jp.push_back(J[b].data());
  }
  std::vector<double> r(static_cast<std::size_t>(m));
  ASSERT_TRUE(cost.Evaluate(xp.data(), r.data(), jp.data()));
  const auto central = [&](std::size_t b, int k, double h) {
    std::vector<double> plus(r.size()), minus(r.size()), d(r.size());
    const double x0 = x[b][static_cast<std::size_t>(k)];
    x[b][static_cast<std::size_t>(k)] = x0 + h;
    EXPECT_TRUE(cost.Evaluate(xp.data(), plus.data(), nullptr));
    x[b][static_cast<std::size_t>(k)] = x0 - h;
    EXPECT_TRUE(cost.Evaluate(xp.data(), minus.data(), nullptr));
    x[b][static_cast<std::size_t>(k)] = x0;
    for (std::size_t i = 0; i < r.size(); ++i) d[i] = (plus[i] - minus[i]) / (2.0 * h);
    return d;
  };
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    for (int k = 0; k < sizes[b]; ++k) {
      const double h = kDifferenceStep * std::max(1.0, std::abs(x[b][static_cast<std::size_t>(k)]));
      const auto d1 = central(b, k, h), d2 = central(b, k, h / 2.0);
      double scale = 1.0;
      for (int i = 0; i < m; ++i)
        scale = std::max(scale, std::abs(J[b][static_cast<std::size_t>(i * sizes[b] + k)]));
      for (int i = 0; i < m; ++i) {
        const double numeric =
            (4.0 * d2[static_cast<std::size_t>(i)] - d1[static_cast<std::size_t>(i)]) / 3.0;
        EXPECT_NEAR(J[b][static_cast<std::size_t>(i * sizes[b] + k)], numeric,
                    kGradientRelativePrecision * scale)
            << "block " << b << ", parameter " << k << ", residual " << i;
      }
    }
  }
}

TEST(CostFunctionGradients, PointHandEye) {
  const Transform T_B_N =
      make_transform(Eigen::Vector3d(700, 100, 500), Eigen::Quaterniond(0.2, 0.9, -0.3, 0.1));
  Matrix6d L = flange_pose_sqrt_cov(2e-4, 0.1);
  L(3, 0) = 0.03;       // a full (non-diagonal) square root
  PointObservation ob;  // in-plane and across-plane noise, a tilted plane: a full whitening
  ob.sigma_mm = 0.02;
  ob.sigma_across_mm = 0.005;
  ob.plane_normal_S = Eigen::Vector3d(1.0, 0.05, -0.03).normalized();
  auto* functor =
      new detail::PointHandEyeCost(T_B_N, L, Eigen::Vector3d(0.0, 1.5, -2.0), ob.whitening_S());
  ceres::AutoDiffCostFunction<detail::PointHandEyeCost, 3, 4, 3, 3, 6> cost(functor);
  const Eigen::Quaterniond q = Eigen::Quaterniond(0.7, 0.1, -0.2, 0.6).normalized();
  const double q_N_S[4] = {q.x(), q.y(), q.z(), q.w()};
  const double t_N_S[3] = {55, -8, 185};
  const double p_B[3] = {750, 120, 250};
  const double e[6] = {0.3, -1.2, 0.5, 0.8, -0.1, 2.0};
  expect_gradients_ok(cost, {q_N_S, t_N_S, p_B, e});
}

TEST(CostFunctionGradients, PosePrior) {
  ceres::AutoDiffCostFunction<detail::PosePriorCost, 6, 6> cost(new detail::PosePriorCost);
  const double e[6] = {0.3, -1.2, 0.5, 0.8, -0.1, 2.0};
  expect_gradients_ok(cost, {e});
}

TEST(CostFunctionGradients, BoardReprojection) {
  const SensorModel sensor = default_sensor();
  const auto set = make_board_set(1, 7, sensor);
  ASSERT_EQ(set.observations.size(), 1u);
  const auto& o = set.observations[0];
  auto* functor = new detail::BoardReprojectionCost(
      o.T_B_N, o.pose_sqrt_cov, sensor.T_S_K.inverse(), detail::CameraParams::from(sensor.camera),
      o.p_T[5], o.uv[5], o.sigma_px);
  ceres::AutoDiffCostFunction<detail::BoardReprojectionCost, 2, 4, 3, 4, 3, 6> cost(functor);
  const Eigen::Quaterniond q(set.T_N_S_true.linear());
  const Eigen::Quaterniond qb(set.T_B_T_true.linear());
  const double q_N_S[4] = {q.x(), q.y(), q.z(), q.w()};
  const double q_B_T[4] = {qb.x(), qb.y(), qb.z(), qb.w()};
  const Eigen::Vector3d t = set.T_N_S_true.translation(), tb = set.T_B_T_true.translation();
  const double e[6] = {0.3, -1.2, 0.5, 0.8, -0.1, 2.0};
  expect_gradients_ok(cost, {q_N_S, t.data(), q_B_T, tb.data(), e});
}

TEST(CameraModel, TemplatedProjectionEqualsSensorModel) {
  constexpr double kPixelTolerance = 1e-9;
  const SensorModel sensor = default_sensor();
  const detail::CameraParams cam = detail::CameraParams::from(sensor.camera);
  for (const Eigen::Vector3d& p_K :
       {Eigen::Vector3d(0.5, -0.3, 100.0), Eigen::Vector3d(-4.0, 2.0, 95.0),
        Eigen::Vector3d(6.0, 3.0, 110.0)}) {
    const auto expected = sensor.project_K(p_K);
    ASSERT_TRUE(expected);
    EXPECT_NEAR((cam.project<double>(p_K) - *expected).norm(), 0.0, kPixelTolerance);
  }
}

TEST(Chi2Quantile, MatchesTables) {
  constexpr double kRelative = 0.025;  // Wilson-Hilferty at p = 0.999
  EXPECT_NEAR(chi2_quantile(3, 0.999), 16.266, 16.266 * kRelative);
  EXPECT_NEAR(chi2_quantile(6, 0.999), 22.458, 22.458 * kRelative);
  EXPECT_NEAR(chi2_quantile(2, 0.99), 9.210, 9.210 * kRelative);
}

// ---------------------------------------------------------- point-based ---

TEST(PointBased, RecoversTruthWithoutNoise) {
  SyntheticOptions o;
  o.joint_sigma_deg = 0.0;
  o.point_sigma_mm = 0.0;
  o.outliers = 0;
  auto set = make_point_set(kPoses, 11, o);
  for (auto& ob : set.observations) ob.sigma_mm = 0.02;  // stated noise must stay positive
  const HandEyeResult r = calibrate_point_based(set.observations);
  ASSERT_TRUE(r.ok) << r.error;
  const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
  EXPECT_LT(e.t_mm.norm(), kNoiseFreeTranslationMm);
  EXPECT_LT(e.rot_rad.norm() * kRadToDeg, kNoiseFreeRotationDeg);
  EXPECT_LT((r.p_B - set.p_B_true).norm(), kNoiseFreeTranslationMm);
}

TEST(PointBased, AccuracyHonestSigmaAndOutlierFlags) {
  std::vector<double> et, er;
  int covered = 0;
  for (int k = 0; k < kPointTrials; ++k) {
    const auto set = make_point_set(kPoses, 1000 + k);
    const HandEyeResult r = calibrate_point_based(set.observations);
    ASSERT_TRUE(r.ok) << r.error;
    const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
    et.push_back(e.t_mm.squaredNorm());
    er.push_back(std::pow(e.rot_rad.norm() * kRadToDeg, 2));
    covered += within_3_sigma(r, set.T_N_S_true) ? 1 : 0;
    for (std::size_t j = 0; j < set.is_outlier.size(); ++j) {
      EXPECT_EQ(r.observations[j].outlier, set.is_outlier[j])
          << "trial " << k << " " << r.observations[j].label;
    }
    EXPECT_EQ(r.outlier_count, 2);
  }
  const double rms_t = std::sqrt(std::accumulate(et.begin(), et.end(), 0.0) / et.size());
  const double rms_r = std::sqrt(std::accumulate(er.begin(), er.end(), 0.0) / er.size());
  EXPECT_LT(rms_t, kPointTranslationRmsMm);
  EXPECT_LT(rms_r, kPointRotationRmsDeg);
  EXPECT_GE(covered, kMinCoverage * kPointTrials);
}

TEST(PointBased, SphereCentresFromProfiles) {
  SyntheticOptions o;
  o.sphere = true;
  const auto set = make_point_set(kPoses, 21, o);
  ASSERT_EQ(static_cast<int>(set.observations.size()), kPoses);
  const HandEyeResult r = calibrate_point_based(set.observations);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_TRUE(within_3_sigma(r, set.T_N_S_true));
}

TEST(PointBased, JointAnglesThroughTheRobotModel) {
  const robot::Kinematics kin(robot::load_robot_model(robot::default_robot_model_path()));
  SyntheticOptions o;
  o.fk = [&](const Vector6d& q) { return kin.forward(q); };
  o.ik = [&](const Transform& T, const Vector6d& seed) -> std::optional<Vector6d> {
    const auto q = kin.inverse_nearest(T, seed);
    if (!q) return std::nullopt;
    return Vector6d(*q);
  };
  o.q_seed = kin.model().q_home;
  const auto set = make_point_set(kPoses, 31, o);
  ASSERT_EQ(static_cast<int>(set.observations.size()), kPoses);
  const HandEyeResult r = calibrate_point_based(set.observations);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_TRUE(within_3_sigma(r, set.T_N_S_true));
}

TEST(PointBased, RefusesRotationsAboutOneAxis) {
  SyntheticOptions o;
  o.rotate_about_one_axis = true;
  o.outliers = 0;
  const HandEyeResult r = calibrate_point_based(make_point_set(kPoses, 41, o).observations);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("degenerate"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("about one axis"), std::string::npos) << r.error;
}

TEST(PointBased, RefusesPureTranslations) {
  SyntheticOptions o;
  o.no_rotation = true;
  o.outliers = 0;
  const HandEyeResult r = calibrate_point_based(make_point_set(kPoses, 42, o).observations);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("hardly rotates"), std::string::npos) << r.error;
}

TEST(PointBased, RefusesFeatureOnOneLine) {
  SyntheticOptions o;
  o.feature_on_a_line = true;
  o.outliers = 0;
  o.point_sigma_mm = 0.0;
  auto obs = make_point_set(kPoses, 43, o).observations;
  for (auto& ob : obs) ob.sigma_mm = 0.02;
  const HandEyeResult r = calibrate_point_based(obs);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("one line"), std::string::npos) << r.error;
}

TEST(PointBased, RefusesTooFewAndNamesBadObservation) {
  auto set = make_point_set(4, 44);
  HandEyeResult r = calibrate_point_based(set.observations);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("too few"), std::string::npos) << r.error;

  set = make_point_set(kPoses, 45);
  set.observations[7].p_S.y() = std::nan("");
  r = calibrate_point_based(set.observations);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("pose 7"), std::string::npos) << r.error;
}

// ------------------------------------------------- Cramer-Rao bound ---

// The inliers of a synthetic set and the generator's sensor covariance (a
// corner on the laser line: noise in y_S and z_S only).
std::vector<PointObservation> point_inliers(const SyntheticPointSet& set,
                                            std::vector<Eigen::Matrix3d>* cov) {
  std::vector<PointObservation> out;
  for (std::size_t j = 0; j < set.observations.size(); ++j) {
    if (set.is_outlier[j]) continue;
    out.push_back(set.observations[j]);
    const double s2 = std::pow(set.observations[j].sigma_mm, 2);
    cov->push_back(Eigen::Vector3d(0.0, s2, s2).asDiagonal());
  }
  return out;
}

// Monte-Carlo RMS of the estimator against the bound's sqrt(mean trace): an
// efficient estimator is at ratio 1; the sample of trials allows this much.
constexpr double kBoundRatioMin = 0.75;
constexpr double kBoundRatioMax = 1.3;
constexpr double kBoardBoundRatioMin = 0.6;
constexpr double kBoardBoundRatioMax = 1.5;
constexpr int kBoundPointTrials = 30;
constexpr int kBoundBoardTrials = 8;

TEST(CramerRao, PointBasedEstimatorReachesTheBound) {
  double sum_bt = 0, sum_br = 0, sum_et = 0, sum_er = 0;
  for (int k = 0; k < kBoundPointTrials; ++k) {
    const auto set = make_point_set(kPoses, 2000 + k);
    std::vector<Eigen::Matrix3d> cov;
    const CramerRaoBound b =
        point_based_crlb(point_inliers(set, &cov), set.T_N_S_true, set.p_B_true, cov);
    ASSERT_TRUE(b.ok) << b.error;
    const HandEyeResult r = calibrate_point_based(set.observations);
    ASSERT_TRUE(r.ok) << r.error;
    const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
    sum_bt += b.rms_t_mm * b.rms_t_mm;
    sum_br += std::pow(b.rms_rot_deg, 2);
    sum_et += e.t_mm.squaredNorm();
    sum_er += std::pow(e.rot_rad.norm() * kRadToDeg, 2);
  }
  const double ratio_t = std::sqrt(sum_et / sum_bt), ratio_r = std::sqrt(sum_er / sum_br);
  EXPECT_GT(ratio_t, kBoundRatioMin);
  EXPECT_LT(ratio_t, kBoundRatioMax);
  EXPECT_GT(ratio_r, kBoundRatioMin);
  EXPECT_LT(ratio_r, kBoundRatioMax);
}

// A point set without noise that states the issue's noise (0.02 mm points,
// 0.01 deg joints as the equivalent flange-pose noise).
std::vector<PointObservation> noise_free_points(std::uint64_t seed, SyntheticOptions o,
                                                SyntheticPointSet* set) {
  constexpr double kJointSigmaRad = 0.01 / kRadToDeg;
  constexpr double kLeverMm = 650.0;
  o.joint_sigma_deg = 0.0;
  o.point_sigma_mm = 0.0;
  o.outliers = 0;
  *set = make_point_set(kPoses, seed, o);
  auto obs = set->observations;
  for (auto& ob : obs) {
    ob.sigma_mm = 0.02;
    ob.pose_sqrt_cov =
        flange_pose_sqrt_cov(std::sqrt(2.0) * kJointSigmaRad, kJointSigmaRad * kLeverMm);
  }
  return obs;
}

TEST(CramerRao, PointBasedBoundEqualsTheEstimatorsCovarianceModel) {
  // With the estimator's own noise model (sigma on all three coordinates) the
  // bound is the inverse information the estimator computes at its solution:
  // its reported covariance divided by the residual variance. Noise-free data
  // put the solution at the truth (the bound's point).
  constexpr double kRelative = 1e-4;
  SyntheticPointSet set;
  const auto obs = noise_free_points(2100, SyntheticOptions{}, &set);
  HandEyeOptions literal;  // the covariance scaled by the residual variance alone
  literal.min_covariance_scale = 0.0;
  const HandEyeResult r = calibrate_point_based(obs, literal);
  ASSERT_TRUE(r.ok) << r.error;
  ASSERT_GT(r.residual_variance, 0.0);
  const CramerRaoBound b = point_based_crlb(obs, set.T_N_S_true, set.p_B_true);
  ASSERT_TRUE(b.ok) << b.error;
  const Matrix6d model = r.covariance_S / r.residual_variance;
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(b.covariance_S(i, j), model(i, j),
                  kRelative * std::sqrt(model(i, i) * model(j, j)))
          << "component " << i << ", " << j;
    }
  }
}

TEST(CramerRao, CovarianceScaleFloorKeepsTheStatedNoise) {
  // Data with noise at 0.85 of the stated: the noise check finds it
  // consistent (20 poses: 45 degrees of freedom), and where the residual
  // variance falls below 1 the floor keeps the sigmas at those the stated
  // noise implies: the literal ones (scaled by the residual variance) divided
  // by its square root.
  constexpr double kRelative = 1e-6;
  constexpr double kNoiseFraction = 0.85;
  SyntheticOptions o;
  o.outliers = 0;
  o.joint_sigma_deg = 0.01 * kNoiseFraction;
  o.point_sigma_mm = 0.02 * kNoiseFraction;
  HandEyeOptions no_floor;
  no_floor.min_covariance_scale = 0.0;
  int checked = 0;
  for (std::uint64_t seed = 2150; seed < 2160; ++seed) {
    auto set = make_point_set(kPoses, seed, o);
    auto obs = set.observations;
    constexpr double kJointSigmaRad = 0.01 / kRadToDeg;
    constexpr double kLeverMm = 650.0;
    for (auto& ob : obs) {
      ob.sigma_mm = 0.02;
      ob.pose_sqrt_cov =
          flange_pose_sqrt_cov(std::sqrt(2.0) * kJointSigmaRad, kJointSigmaRad * kLeverMm);
    }
    const HandEyeResult floored = calibrate_point_based(obs);
    const HandEyeResult literal = calibrate_point_based(obs, no_floor);
    ASSERT_TRUE(floored.ok) << floored.error;
    ASSERT_TRUE(literal.ok) << literal.error;
    if (floored.noise_verdict != "consistent" || floored.residual_variance >= 1.0) continue;
    ++checked;
    EXPECT_DOUBLE_EQ(floored.covariance_scale, 1.0);
    const double f = 1.0 / std::sqrt(literal.residual_variance);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(floored.sigma_rot_deg[i], f * literal.sigma_rot_deg[i],
                  kRelative * floored.sigma_rot_deg[i]);
      EXPECT_NEAR(floored.sigma_t_mm[i], f * literal.sigma_t_mm[i],
                  kRelative * floored.sigma_t_mm[i]);
    }
  }
  EXPECT_GE(checked, 3);
  // Noise-free data: the residual variance is ~0, far below what the stated
  // noise gives: the check says the stated noise is too large and the
  // covariance takes the estimated scale (the floor does not hide it).
  SyntheticPointSet set;
  const auto obs = noise_free_points(2150, SyntheticOptions{}, &set);
  const HandEyeResult r = calibrate_point_based(obs);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.noise_verdict, "stated noise too large");
  constexpr double kNoiseFreeSigmaMm = 1e-4;
  EXPECT_LT(r.sigma_t_mm.maxCoeff(), kNoiseFreeSigmaMm);
  bool warned = false;
  for (const auto& w : r.warnings) warned = warned || w.find("too large") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(CramerRao, CornersOfTheFieldOfViewLowerTheRotationBound) {
  // The rotation of T_N_S is seen through the feature's lever arm in the
  // view: the corners of the field of view beat a uniform spread.
  constexpr double kMinGain = 1.5;
  constexpr int kSets = 10;
  SyntheticOptions corners;
  corners.fov_corners = true;
  double uniform_r = 0, corner_r = 0, uniform_t = 0, corner_t = 0;
  for (int k = 0; k < kSets; ++k) {
    for (const bool at_corners : {false, true}) {
      const auto set = make_point_set(kPoses, 2200 + k, at_corners ? corners : SyntheticOptions{});
      std::vector<Eigen::Matrix3d> cov;
      const CramerRaoBound b =
          point_based_crlb(point_inliers(set, &cov), set.T_N_S_true, set.p_B_true, cov);
      ASSERT_TRUE(b.ok) << b.error;
      (at_corners ? corner_r : uniform_r) += std::pow(b.rms_rot_deg, 2);
      (at_corners ? corner_t : uniform_t) += std::pow(b.rms_t_mm, 2);
    }
  }
  EXPECT_GT(std::sqrt(uniform_r / corner_r), kMinGain);
  EXPECT_LE(corner_t, uniform_t * 1.05);  // and the translation does not suffer
}

TEST(CramerRao, SingularWhereTheSetIsDegenerate) {
  // The feature exactly on one line of the view: the rotation about it is
  // unobservable, whatever the noise.
  SyntheticOptions o;
  o.feature_on_a_line = true;
  SyntheticPointSet set;
  const auto obs = noise_free_points(2300, o, &set);
  const CramerRaoBound b = point_based_crlb(obs, set.T_N_S_true, set.p_B_true);
  EXPECT_FALSE(b.ok);
  EXPECT_NE(b.error.find("singular"), std::string::npos) << b.error;

  const CramerRaoBound c =
      point_based_crlb(obs, set.T_N_S_true, set.p_B_true, {Eigen::Matrix3d::Identity()});
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.error.find("entries"), std::string::npos) << c.error;
}

TEST(CramerRao, PoseBasedEstimatorReachesTheBound) {
  const SensorModel sensor = default_sensor();
  double sum_bt = 0, sum_br = 0, sum_et = 0, sum_er = 0;
  for (int k = 0; k < kBoundBoardTrials; ++k) {
    const auto set = make_board_set(kPoses, 7000 + k, sensor);
    std::vector<BoardObservation> inliers;
    for (std::size_t j = 0; j < set.observations.size(); ++j)
      if (!set.is_outlier[j]) inliers.push_back(set.observations[j]);
    const CramerRaoBound b = pose_based_crlb(inliers, sensor, set.T_N_S_true, set.T_B_T_true);
    ASSERT_TRUE(b.ok) << b.error;
    const HandEyeResult r = calibrate_pose_based(set.observations, sensor);
    ASSERT_TRUE(r.ok) << r.error;
    const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
    sum_bt += b.rms_t_mm * b.rms_t_mm;
    sum_br += std::pow(b.rms_rot_deg, 2);
    sum_et += e.t_mm.squaredNorm();
    sum_er += std::pow(e.rot_rad.norm() * kRadToDeg, 2);
  }
  const double ratio_t = std::sqrt(sum_et / sum_bt), ratio_r = std::sqrt(sum_er / sum_br);
  EXPECT_GT(ratio_t, kBoardBoundRatioMin);
  EXPECT_LT(ratio_t, kBoardBoundRatioMax);
  EXPECT_GT(ratio_r, kBoardBoundRatioMin);
  EXPECT_LT(ratio_r, kBoardBoundRatioMax);
}

// ----------------------------------------------------------- pose-based ---

struct BoardTrial {
  double refined_t, refined_r, closed_t, closed_r;
  bool covered;
};

BoardTrial board_trial(const SensorModel& sensor, std::uint64_t seed, const SyntheticOptions& o) {
  const auto set = make_board_set(kPoses, seed, sensor, ChessboardSpec{}, o);
  const HandEyeResult r = calibrate_pose_based(set.observations, sensor);
  EXPECT_TRUE(r.ok) << r.error;
  BoardTrial t{};
  const PoseError e = pose_error_S(r.T_N_S, set.T_N_S_true);
  t.refined_t = e.t_mm.norm();
  t.refined_r = e.rot_rad.norm() * kRadToDeg;
  t.closed_t = t.closed_r = INFINITY;
  for (const auto& cf : r.closed_form) {
    if (!cf.ok) continue;
    const PoseError c = pose_error_S(cf.T_N_S, set.T_N_S_true);
    t.closed_t = std::min(t.closed_t, c.t_mm.norm());
    t.closed_r = std::min(t.closed_r, c.rot_rad.norm() * kRadToDeg);
  }
  t.covered = within_3_sigma(r, set.T_N_S_true);
  for (std::size_t j = 0; j < set.is_outlier.size(); ++j) {
    if (set.is_outlier[j]) {
      EXPECT_TRUE(r.observations[j].outlier) << "seed " << seed << " pose " << j;
    }
  }
  return t;
}

TEST(PoseBased, RefinementBeatsClosedFormWhereTheDataAllow) {
  const SensorModel sensor = default_sensor();
  SyntheticOptions o;
  o.joint_sigma_deg = 0.0;  // the camera limits: the refinement uses all pixels jointly
  o.outliers = 0;
  std::vector<double> rt, rr, ct, cr;
  for (int k = 0; k < kBoardTrials; ++k) {
    const BoardTrial t = board_trial(sensor, 5000 + k, o);
    rt.push_back(t.refined_t);
    rr.push_back(t.refined_r);
    ct.push_back(t.closed_t);
    cr.push_back(t.closed_r);
  }
  EXPECT_GE(median(ct) / median(rt), kRefinementGain);
  EXPECT_GE(median(cr) / median(rr), kRefinementGain);
}

TEST(PoseBased, IssueNoiseAccuracyHonestSigmaAndOutliers) {
  const SensorModel sensor = default_sensor();
  std::vector<double> rt, rr, ct, cr;
  int covered = 0;
  for (int k = 0; k < kBoardTrials; ++k) {
    const BoardTrial t = board_trial(sensor, 6000 + k, SyntheticOptions{});
    rt.push_back(t.refined_t);
    rr.push_back(t.refined_r);
    ct.push_back(t.closed_t);
    cr.push_back(t.closed_r);
    covered += t.covered ? 1 : 0;
  }
  EXPECT_LT(median(rt), kBoardTranslationMedianMm);
  EXPECT_LT(median(rr), kBoardRotationMedianDeg);
  EXPECT_LE(median(rt), median(ct));
  EXPECT_LE(median(rr), median(cr));
  EXPECT_GE(covered, kMinCoverage * kBoardTrials);
}

TEST(PoseBased, RefusesRotationsAboutOneAxis) {
  const SensorModel sensor = default_sensor();
  SyntheticOptions o;
  o.rotate_about_one_axis = true;
  o.outliers = 0;
  const HandEyeResult r =
      calibrate_pose_based(make_board_set(kPoses, 51, sensor, {}, o).observations, sensor);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("about one axis"), std::string::npos) << r.error;
}

TEST(PoseBased, RefusesMismatchedCorners) {
  const SensorModel sensor = default_sensor();
  auto set = make_board_set(kPoses, 52, sensor);
  set.observations[3].uv.pop_back();
  const HandEyeResult r = calibrate_pose_based(set.observations, sensor);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("pose 3"), std::string::npos) << r.error;
}

}  // namespace
}  // namespace seamtrack::calib
