// Pose planner (limits kept, predicted error below a naive plan's, the plan
// solved end to end through the simulator and the data-set files) and the
// noise check of the hand-eye estimators (a wrong stated noise warned about,
// good poses not flagged).
#include "seamtrack/calib/planner.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "seamtrack/calib/dataset.hpp"
#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/robot/kinematics.hpp"

namespace seamtrack::calib {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr int kPoses = 20;
// Small candidate pools keep the tests quick; calib_accuracy --plan uses 2000.
constexpr int kCandidates = 400;

SensorModel default_sensor() {
  return load_sensor_model(std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml");
}

const Eigen::Vector3d kFeature_B(750.0, 120.0, 250.0);

Transform board_T_B_T() {
  return make_transform(
      Eigen::Vector3d(700.0, -50.0, 200.0),
      Eigen::Quaterniond(Eigen::Matrix3d(Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal())));
}

PlanOptions point_plan_options(std::uint64_t seed) {
  PlanOptions o;
  o.poses = kPoses;
  o.candidates = kCandidates;
  o.seed = seed;
  o.flange_rot_sigma_deg = 0.007;
  o.flange_trans_sigma_mm = 0.03;
  return o;
}

bool within_3_sigma(const HandEyeResult& r, const Transform& truth) {
  const PoseError e = pose_error_S(r.T_N_S, truth);
  for (int i = 0; i < 3; ++i) {
    if (std::abs(e.t_mm[i]) > 3.0 * r.sigma_t_mm[i]) return false;
    if (std::abs(e.rot_rad[i]) * kRadToDeg > 3.0 * r.sigma_rot_deg[i]) return false;
  }
  return true;
}

// -------------------------------------------------------------- planner ---

TEST(Planner, PointPlanKeepsTheLimitsAndBeatsRandomPoses) {
  // The plan must predict a smaller rotation error than random poses within
  // the same limits (whose draws favour the image corners too):
  // calib_accuracy --plan predicts about 1.5x with 2000 candidates and
  // achieves 2.3x; 1.25x with this small pool leaves room for one plan.
  constexpr double kMinRotationGain = 1.25;
  constexpr double kLimitSlackDeg = 1e-6;
  const SensorModel sensor = default_sensor();
  PlanOptions o = point_plan_options(3);
  o.tilt_min_deg = 5.0;
  o.tilt_max_deg = 40.0;
  o.turn_max_deg = 60.0;
  const Transform T_N_S = synthetic_T_N_S();
  const PosePlan plan = plan_poses(o, sensor, T_N_S, kFeature_B, Transform::Identity());
  ASSERT_TRUE(plan.ok) << plan.error;
  ASSERT_EQ(static_cast<int>(plan.poses.size()), kPoses);
  for (const auto& p : plan.poses) {
    // The feature where the plan says, on the laser plane, inside the image.
    const Eigen::Vector3d p_S = T_N_S.inverse() * (p.T_B_N.inverse() * kFeature_B);
    EXPECT_LT((p_S - p.p_S).norm(), 1e-6);
    EXPECT_LT(std::abs(sensor.laser_plane_S.n_S.dot(p_S) - sensor.laser_plane_S.d_mm), 1e-6);
    const auto uv = sensor.project_S(p_S);
    ASSERT_TRUE(uv);
    EXPECT_GE(uv->x(), o.image_margin_px - 1e-6);
    EXPECT_LE(uv->x(), sensor.image.width - 1 - o.image_margin_px + 1e-6);
    EXPECT_GE(uv->y(), o.image_margin_px - 1e-6);
    EXPECT_LE(uv->y(), sensor.image.height - 1 - o.image_margin_px + 1e-6);
    // Tilt of z_S from straight down, and the flange's distance from the part.
    const Eigen::Vector3d z_S = (p.T_B_N * T_N_S).linear().col(2);
    const double tilt = std::acos(std::clamp(-z_S.z(), -1.0, 1.0)) * kRadToDeg;
    EXPECT_GE(tilt, o.tilt_min_deg - kLimitSlackDeg);
    EXPECT_LE(tilt, o.tilt_max_deg + kLimitSlackDeg);
    EXPECT_NEAR(tilt, p.tilt_deg, 1e-6);
    EXPECT_GE(p.T_B_N.translation().z() - kFeature_B.z(), o.min_part_distance_mm);
  }
  ASSERT_TRUE(plan.naive_predicted.ok);
  EXPECT_GT(plan.naive_predicted.rms_rot_deg / plan.predicted.rms_rot_deg, kMinRotationGain);
  EXPECT_LT(plan.predicted.rms_t_mm, plan.naive_predicted.rms_t_mm);
  // The criterion is what the plan minimised: the exchange never ends above
  // the naive set's value.
  EXPECT_LT(plan.criterion, plan.naive_criterion);
}

TEST(Planner, RotationBoundHoldsForEveryPlanAndThePlanIsAtIt) {
  // No plan within the image can predict a smaller rotation error than the
  // bound; kGridSlack: the bound samples the image every 4 px, a plan's
  // pixel between samples can add a lever of at most 2 px (0.05 mm of
  // 6.5 mm, 0.8 %) to it.
  constexpr double kGridSlack = 0.008;
  // The planner with a 400-candidate pool within 10 % of the bound
  // (calib_accuracy --plan's 2000 candidates: within 2 %).
  constexpr double kMaxPlanOverBound = 1.10;
  // The design puts the feature at the image corners: |y_S| >= 5.5 mm of
  // the 6.5 mm half-width, |z_S| >= 4 mm of the depth range's -4.6..4.8.
  constexpr double kCornerY = 5.5, kCornerZ = 4.0;
  const SensorModel sensor = default_sensor();
  const Transform T_N_S = synthetic_T_N_S();
  const PointRotationBound bound = point_rotation_bound(point_plan_options(1), sensor, T_N_S);
  ASSERT_TRUE(bound.ok) << bound.error;
  EXPECT_GE(bound.design_rms_rot_deg, bound.rms_rot_deg);
  ASSERT_FALSE(bound.support_p_S.empty());
  double share = 0.0;
  for (std::size_t i = 0; i < bound.support_p_S.size(); ++i) {
    EXPECT_GE(std::abs(bound.support_p_S[i].y()), kCornerY);
    EXPECT_GE(std::abs(bound.support_p_S[i].z()), kCornerZ);
    share += bound.support_share[i];
  }
  EXPECT_GT(share, 0.9);
  for (std::uint64_t seed : {1, 2, 3}) {
    PlanOptions o = point_plan_options(seed);
    o.tilt_max_deg = 60.0;  // wider than the default: the bound does not depend on the tilts
    const PosePlan plan = plan_poses(o, sensor, T_N_S, kFeature_B, Transform::Identity());
    ASSERT_TRUE(plan.ok) << plan.error;
    EXPECT_GE(plan.predicted.rms_rot_deg, bound.rms_rot_deg * (1.0 - kGridSlack)) << seed;
    EXPECT_GE(plan.naive_predicted.rms_rot_deg, bound.rms_rot_deg * (1.0 - kGridSlack)) << seed;
    EXPECT_LT(plan.predicted.rms_rot_deg, kMaxPlanOverBound * bound.rms_rot_deg) << seed;
  }
  // Twice the poses: the bound falls by sqrt(2).
  PlanOptions o40 = point_plan_options(1);
  o40.poses = 2 * kPoses;
  const PointRotationBound b40 = point_rotation_bound(o40, sensor, T_N_S);
  ASSERT_TRUE(b40.ok);
  EXPECT_NEAR(b40.rms_rot_deg * std::sqrt(2.0), bound.rms_rot_deg, 1e-3 * bound.rms_rot_deg);
}

TEST(Planner, RobotModelJointLimitsAndFlangeBox) {
  const SensorModel sensor = default_sensor();
  const robot::Kinematics kin(robot::load_robot_model(robot::default_robot_model_path()));
  PlanOptions o = point_plan_options(5);
  o.flange_box_B = Eigen::AlignedBox3d(Eigen::Vector3d(500.0, -200.0, 350.0),
                                       Eigen::Vector3d(1000.0, 400.0, 800.0));
  const Transform T_N_S = synthetic_T_N_S();
  const PosePlan plan = plan_poses(o, sensor, T_N_S, kFeature_B, Transform::Identity(), &kin);
  ASSERT_TRUE(plan.ok) << plan.error;
  for (const auto& p : plan.poses) {
    ASSERT_TRUE(p.q_rad);
    EXPECT_TRUE(kin.within_limits(*p.q_rad));
    const Transform T = kin.forward(*p.q_rad);
    EXPECT_LT((T.translation() - p.T_B_N.translation()).norm(), 1e-6);
    EXPECT_TRUE(o.flange_box_B->contains(p.T_B_N.translation()));
  }
}

TEST(Planner, RefusesLimitsThatLeaveNoPoses) {
  const SensorModel sensor = default_sensor();
  PlanOptions o = point_plan_options(7);
  o.flange_box_B =
      Eigen::AlignedBox3d(Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(10.0, 10.0, 10.0));
  o.candidates = 50;
  const PosePlan plan = plan_poses(o, sensor, synthetic_T_N_S(), kFeature_B, Transform::Identity());
  EXPECT_FALSE(plan.ok);
  EXPECT_NE(plan.error.find("within the limits"), std::string::npos) << plan.error;
}

TEST(Planner, PointPlanSolvedEndToEndThroughTheDataSetFile) {
  // The plan driven through the simulator (observe_point_poses: the robot
  // reports each pose with its noise, the sensor measures the feature), the
  // data set written and read back as `seamtrack calib handeye` does, solved.
  // The error must be within 3 sigma and within 3x the plan's prediction.
  constexpr double kPredictionFactor = 3.0;
  const SensorModel sensor = default_sensor();
  const Transform T_N_S = synthetic_T_N_S();
  const PosePlan plan =
      plan_poses(point_plan_options(11), sensor, T_N_S, kFeature_B, Transform::Identity());
  ASSERT_TRUE(plan.ok) << plan.error;
  std::vector<Transform> T;
  for (const auto& p : plan.poses) T.push_back(p.T_B_N);
  SyntheticOptions so;
  so.flange_rot_sigma_deg = 0.007;
  so.flange_trans_sigma_mm = 0.03;
  so.outliers = 0;
  const auto set = observe_point_poses(T, T_N_S, kFeature_B, 99, so);
  ASSERT_EQ(static_cast<int>(set.observations.size()), kPoses);
  const auto dir = std::filesystem::temp_directory_path() /
                   ("seamtrack_planner_e2e_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  save_point_dataset(set, so, dir / "point_handeye.yaml");
  const HandEyeDataset ds = load_handeye_dataset(dir / "point_handeye.yaml");
  const HandEyeResult r = calibrate_point_based(ds.points);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_TRUE(within_3_sigma(r, T_N_S));
  const PoseError e = pose_error_S(r.T_N_S, T_N_S);
  EXPECT_LT(e.t_mm.norm(), kPredictionFactor * plan.predicted.rms_t_mm);
  EXPECT_LT(e.rot_rad.norm() * kRadToDeg, kPredictionFactor * plan.predicted.rms_rot_deg);
  EXPECT_EQ(r.noise_verdict, "consistent");
}

TEST(Planner, BoardPlanSolvedEndToEnd) {
  constexpr double kPredictionFactor = 3.0;
  const SensorModel sensor = default_sensor();
  const Transform T_N_S = synthetic_T_N_S();
  PlanOptions o = point_plan_options(13);
  o.method = "board";
  o.candidates = 150;
  o.tilt_min_deg = 0.0;
  o.tilt_max_deg = 40.0;
  o.turn_max_deg = 30.0;
  const PosePlan plan = plan_poses(o, sensor, T_N_S, Eigen::Vector3d::Zero(), board_T_B_T());
  ASSERT_TRUE(plan.ok) << plan.error;
  EXPECT_LT(plan.predicted.rms_rot_deg, plan.naive_predicted.rms_rot_deg);
  std::vector<Transform> T;
  for (const auto& p : plan.poses) T.push_back(p.T_B_N);
  SyntheticOptions so;
  so.flange_rot_sigma_deg = 0.007;
  so.flange_trans_sigma_mm = 0.03;
  so.outliers = 0;
  const auto set = observe_board_poses(T, T_N_S, board_T_B_T(), sensor, 98, ChessboardSpec{}, so);
  ASSERT_EQ(static_cast<int>(set.observations.size()), kPoses);
  const HandEyeResult r = calibrate_pose_based(set.observations, sensor);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_TRUE(within_3_sigma(r, T_N_S));
  const PoseError e = pose_error_S(r.T_N_S, T_N_S);
  EXPECT_LT(e.t_mm.norm(), kPredictionFactor * plan.predicted.rms_t_mm);
  EXPECT_LT(e.rot_rad.norm() * kRadToDeg, kPredictionFactor * plan.predicted.rms_rot_deg);
}

// ---------------------------------------------------------- noise check ---

// A point set whose stated noise is `factor` times the true one.
std::vector<PointObservation> stated(const SyntheticPointSet& set, double factor) {
  auto obs = set.observations;
  for (auto& o : obs) {
    o.sigma_mm *= factor;
    o.pose_sqrt_cov *= factor;
  }
  return obs;
}

TEST(NoiseCheck, WarnsWhenTheStatedNoiseIsWrongEitherWay) {
  // Half or twice the true noise: the residual scale is 2 or 0.5, far outside
  // the range a right stated noise gives with 45 degrees of freedom
  // ([0.62, 1.40] at 99.7 %): every trial must warn, none with the right one
  // may (0.3 % false-alarm rate, 8 trials).
  constexpr int kTrials = 8;
  for (int k = 0; k < kTrials; ++k) {
    const auto set = make_point_set(kPoses, 3000 + k);
    const HandEyeResult right = calibrate_point_based(stated(set, 1.0));
    const HandEyeResult small = calibrate_point_based(stated(set, 0.5));
    const HandEyeResult large = calibrate_point_based(stated(set, 2.0));
    ASSERT_TRUE(right.ok) << right.error;
    ASSERT_TRUE(small.ok) << small.error;
    ASSERT_TRUE(large.ok) << large.error;
    EXPECT_EQ(right.noise_verdict, "consistent") << "trial " << k;
    EXPECT_EQ(small.noise_verdict, "stated noise too small") << "trial " << k;
    EXPECT_EQ(large.noise_verdict, "stated noise too large") << "trial " << k;
    EXPECT_GT(small.noise_dof, 40);
    // Outliers are judged against the estimated scale: the two true outliers
    // and no good pose, whatever the stated noise.
    for (const HandEyeResult* r : {&right, &small, &large}) {
      for (std::size_t j = 0; j < set.is_outlier.size(); ++j)
        EXPECT_EQ(r->observations[j].outlier, set.is_outlier[j]) << "trial " << k << " pose " << j;
    }
    // The sigmas follow the estimated scale: the same with any stated noise
    // that the check rejects (to the robust stage's small differences).
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(small.sigma_rot_deg[i], large.sigma_rot_deg[i], 0.05 * large.sigma_rot_deg[i]);
      EXPECT_NEAR(small.sigma_t_mm[i], large.sigma_t_mm[i], 0.05 * large.sigma_t_mm[i]);
    }
  }
}

TEST(NoiseCheck, BoardSetsToo) {
  const SensorModel sensor = default_sensor();
  const auto set = make_board_set(kPoses, 5100, sensor);
  auto obs = set.observations;
  for (auto& o : obs) {
    o.sigma_px *= 0.5;
    o.pose_sqrt_cov *= 0.5;
  }
  const HandEyeResult r = calibrate_pose_based(obs, sensor);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.noise_verdict, "stated noise too small");
  for (std::size_t j = 0; j < set.is_outlier.size(); ++j)
    EXPECT_EQ(r.observations[j].outlier, set.is_outlier[j]) << "pose " << j;
}

}  // namespace
}  // namespace seamtrack::calib
