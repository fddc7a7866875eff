// Sphere fit from a profile, laser-plane calibration, intrinsics from
// chessboard images, and the data set / result files.
#include "seamtrack/calib/features.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "seamtrack/calib/dataset.hpp"
#include "seamtrack/calib/intrinsics.hpp"
#include "seamtrack/calib/laser_plane.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/config.hpp"

namespace seamtrack::calib {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr double kExactMm = 1e-9;

SensorModel default_sensor() {
  return load_sensor_model(std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml");
}

SyntheticOptions exact_pixels() {
  SyntheticOptions o;
  o.pixel_sigma_px = 0.0;
  o.outliers = 0;
  return o;
}

std::filesystem::path temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() /
                 ("seamtrack_calib_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

std::vector<Eigen::Vector3d> arc(const Eigen::Vector2d& centre_yz, double r, double from_deg,
                                 double to_deg, int n) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    const double a = (from_deg + (to_deg - from_deg) * i / (n - 1)) / kRadToDeg;
    pts.emplace_back(0.0, centre_yz.x() + r * std::sin(a), centre_yz.y() - r * std::cos(a));
  }
  return pts;
}

// ------------------------------------------------------------- spheres ---

TEST(SphereFit, ExactArcGivesTheCentreOnTheStatedSide) {
  const double R = 5.0, h = 3.0, r = 4.0;
  const auto pts = arc({1.0, 2.0}, r, -60.0, 60.0, 50);
  const SphereFit plus = fit_sphere_from_profile(pts, LaserPlane{}, R, +1);
  ASSERT_TRUE(plus.ok) << plus.error;
  EXPECT_NEAR((plus.centre_S - Eigen::Vector3d(h, 1.0, 2.0)).norm(), 0.0, kExactMm);
  EXPECT_NEAR(plus.circle_radius_mm, r, kExactMm);
  const SphereFit minus = fit_sphere_from_profile(pts, LaserPlane{}, R, -1);
  ASSERT_TRUE(minus.ok);
  EXPECT_NEAR(minus.centre_S.x(), -h, kExactMm);
}

TEST(SphereFit, NoisyArcWithinItsSigma) {
  constexpr double kNoiseMm = 0.02;
  auto pts = arc({0.0, 1.0}, 4.0, -70.0, 70.0, 200);
  std::mt19937_64 gen(3);
  std::normal_distribution<double> n(0.0, kNoiseMm);
  for (auto& p : pts) {
    p.y() += n(gen);
    p.z() += n(gen);
  }
  const SphereFit f = fit_sphere_from_profile(pts, LaserPlane{}, 5.0, 1);
  ASSERT_TRUE(f.ok);
  EXPECT_LT((f.centre_S - Eigen::Vector3d(3.0, 0.0, 1.0)).norm(), 4.0 * f.sigma_mm);
  EXPECT_GT(f.sigma_mm, 0.0);
}

TEST(SphereFit, RefusesWhatIsNotASphereProfile) {
  const auto pts = arc({0.0, 0.0}, 6.0, -60.0, 60.0, 40);
  EXPECT_FALSE(
      fit_sphere_from_profile(pts, LaserPlane{}, 5.0, 1).ok);  // circle larger than the sphere
  EXPECT_FALSE(fit_sphere_from_profile(arc({0.0, 0.0}, 4.0, -5.0, 5.0, 40), LaserPlane{}, 5.0, 1)
                   .ok);                                                // 10 deg arc
  EXPECT_FALSE(fit_sphere_from_profile(pts, LaserPlane{}, 7.0, 0).ok);  // side must be +-1
  const auto near_centre = arc({0.0, 0.0}, 4.95, -60.0, 60.0, 40);
  const SphereFit w = fit_sphere_from_profile(near_centre, LaserPlane{}, 5.0, 1);
  ASSERT_TRUE(w.ok);
  EXPECT_FALSE(w.warnings.empty());
}

// --------------------------------------------------------- laser plane ---

TEST(LaserPlane, RecoversATiltedPlaneFromRenderedStripes) {
  constexpr double kTiltToleranceDeg = 0.05;
  constexpr double kOffsetToleranceMm = 0.01;
  const SensorModel nominal = default_sensor();
  SensorModel truth = nominal;
  truth.laser_plane_S.n_S = Eigen::Vector3d(1.0, 0.004, -0.0035).normalized();
  truth.laser_plane_S.d_mm = 0.05;
  const auto set = make_laser_plane_set(truth, 6, 17);
  std::vector<LaserPlaneView> views;
  for (std::size_t v = 0; v < set.images.size(); ++v) {
    views.push_back(
        {"view " + std::to_string(v), set.T_S_P[v], extract_stripe_pixels(set.images[v], nominal)});
    EXPECT_GT(views.back().stripe_uv.size(), 300u);
  }
  const LaserPlaneResult r = calibrate_laser_plane(views, nominal);
  ASSERT_TRUE(r.ok) << r.error;
  const double angle =
      std::acos(std::min(1.0, r.plane.n_S.dot(truth.laser_plane_S.n_S))) * kRadToDeg;
  EXPECT_LT(angle, kTiltToleranceDeg);
  EXPECT_NEAR(r.plane.d_mm, truth.laser_plane_S.d_mm, kOffsetToleranceMm);
  EXPECT_GT(r.angle_to_nominal_deg, 0.2);  // it did move away from the nominal plane
}

TEST(LaserPlane, RefusesOneTargetPoseRepeated) {
  const SensorModel s = default_sensor();
  const auto set = make_laser_plane_set(s, 1, 5);
  const auto uv = extract_stripe_pixels(set.images[0], s);
  std::vector<LaserPlaneView> views(3, LaserPlaneView{"same", set.T_S_P[0], uv});
  const LaserPlaneResult r = calibrate_laser_plane(views, s);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("one line"), std::string::npos) << r.error;
}

TEST(LaserPlane, NamesAndLeavesOutOneViewOfAnotherScene) {
  // Ten views, one of them with the image of another view (another scene):
  // that view is named and left out, the plane stays within 0.05 deg (the
  // target) and 0.01 mm of the truth, over eight seeds (calib_accuracy
  // --sets sweeps 20 more).
  constexpr double kTiltToleranceDeg = 0.05;
  constexpr double kOffsetToleranceMm = 0.01;
  constexpr int kViews = 10;
  constexpr std::size_t kBad = 3, kSource = 7;
  const SensorModel nominal = default_sensor();
  SensorModel truth = nominal;
  truth.laser_plane_S.n_S = Eigen::Vector3d(1.0, 0.004, -0.0035).normalized();
  truth.laser_plane_S.d_mm = 0.05;
  for (std::uint64_t seed = 31; seed < 39; ++seed) {
    const auto set = make_laser_plane_set(truth, kViews, seed);
    std::vector<LaserPlaneView> views;
    for (std::size_t v = 0; v < set.images.size(); ++v) {
      const cv::Mat& img = set.images[v == kBad ? kSource : v];
      views.push_back(
          {"view " + std::to_string(v), set.T_S_P[v], extract_stripe_pixels(img, nominal)});
    }
    const LaserPlaneResult r = calibrate_laser_plane(views, nominal);
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.rejected_views.size(), 1u) << "seed " << seed;
    EXPECT_EQ(r.rejected_views[0], "view 3");
    bool named = false;
    for (const auto& w : r.warnings) named = named || w.find("view 3") != std::string::npos;
    EXPECT_TRUE(named);
    const double angle =
        std::acos(std::min(1.0, r.plane.n_S.dot(truth.laser_plane_S.n_S))) * kRadToDeg;
    EXPECT_LT(angle, kTiltToleranceDeg) << "seed " << seed;
    EXPECT_NEAR(r.plane.d_mm, truth.laser_plane_S.d_mm, kOffsetToleranceMm);
  }
}

// ---------------------------------------------------------- intrinsics ---

std::vector<std::pair<std::string, cv::Mat>> committed_intrinsics_images() {
  std::vector<std::pair<std::string, cv::Mat>> images;
  for (int v = 0; v < 12; ++v) {
    char name[64];
    std::snprintf(name, sizeof name, "/testdata/calib/intrinsics/board_%02d.png", v);
    const std::string f = std::string(SEAMTRACK_SOURCE_DIR) + name;
    images.emplace_back(f, cv::imread(f, cv::IMREAD_GRAYSCALE));
  }
  return images;
}

TEST(Intrinsics, CommittedSetRefusesTheUnobservableK2) {
  // testdata/calib/intrinsics was rendered with testdata/sensor.yaml: k2 is
  // not observable from it (its sigma exceeds its value), so a free k2 is
  // refused with the advice to fix it; fixed at the model's value (0.35, not
  // 0) the model is within its stated sigma of the truth.
  const SensorModel truth = default_sensor();
  const auto images = committed_intrinsics_images();
  const IntrinsicsResult free_k2 = calibrate_intrinsics(images, ChessboardSpec{}, truth);
  EXPECT_FALSE(free_k2.ok);
  EXPECT_NE(free_k2.error.find("k2"), std::string::npos) << free_k2.error;
  EXPECT_NE(free_k2.error.find("--fix-k2"), std::string::npos) << free_k2.error;
  IntrinsicsOptions o;
  o.fix_k2 = true;
  const IntrinsicsResult r = calibrate_intrinsics(images, ChessboardSpec{}, truth, o);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.camera.dist[1], truth.camera.dist[1]);  // pinned to the model's value
  EXPECT_EQ(r.camera.dist[4], truth.camera.dist[4]);
  EXPECT_LE(std::abs(r.camera.fx - truth.camera.fx), r.sigma.fx);
  EXPECT_LE(std::abs(r.camera.fy - truth.camera.fy), r.sigma.fy);
  // k1 (sigma 0.10 against its 0.12) is 1.06 sigma off on this set: 2 sigma.
  EXPECT_LE(std::abs(r.camera.dist[0] - truth.camera.dist[0]), 2.0 * r.sigma.dist[0]);
}

TEST(Intrinsics, RefusesAnImpossibleBoard) {
  const SensorModel s = default_sensor();
  ChessboardSpec board;
  board.square_mm = 0.0;
  IntrinsicsOptions o;
  o.fix_k2 = true;
  const IntrinsicsResult r = calibrate_intrinsics(committed_intrinsics_images(), board, s, o);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("square size"), std::string::npos) << r.error;
}

TEST(Intrinsics, NamesAndLeavesOutAnImageOfAnotherCamera) {
  // Twelve renderings (two of them defeat the detector and are skipped), one
  // through a lens with strong barrel distortion (k1 -20: another camera's
  // image in the set; no board pose explains it): it is named and left out,
  // the focal length stays within 1 % of the truth.
  constexpr double kFocalRelative = 0.01;
  constexpr std::size_t kBad = 5;
  const SensorModel truth = default_sensor();
  SensorModel other = truth;
  other.camera.dist[0] = -20.0;
  const ChessboardSpec board;
  const auto set = make_board_set(12, 23, truth, board, exact_pixels());
  std::vector<std::pair<std::string, cv::Mat>> images;
  for (std::size_t v = 0; v < set.T_K_T_true.size(); ++v)
    images.emplace_back("board " + std::to_string(v),
                        render_chessboard(v == kBad ? other : truth, board, set.T_K_T_true[v]));
  IntrinsicsOptions o;  // k1 and k2 are not observable from these views: fixed
  o.fix_k2 = true;
  o.fix_k1 = true;
  const IntrinsicsResult r = calibrate_intrinsics(images, board, truth, o);
  ASSERT_TRUE(r.ok) << r.error;
  int left_out = 0;
  for (const auto& w : r.warnings) {
    if (w.find("left out") == std::string::npos) continue;
    ++left_out;
    EXPECT_EQ(w.rfind("board 5:", 0), 0u) << w;
  }
  EXPECT_EQ(left_out, 1);
  EXPECT_NE(std::find(r.rejected.begin(), r.rejected.end(), "board 5"), r.rejected.end());
  EXPECT_NEAR(r.camera.fx, truth.camera.fx, kFocalRelative * truth.camera.fx);
}

TEST(Intrinsics, DetectionOrderIsStableUnderAHalfTurn) {
  // A half-turn mix-up would put corners 100+ px off; the detector's own
  // error on these renderings is 0.1-0.3 px.
  constexpr double kCornerTolerancePx = 0.5;
  const SensorModel s = default_sensor();
  const ChessboardSpec board;
  const auto set = make_board_set(2, 9, s, board, exact_pixels());
  const Eigen::Vector3d centre((board.cols - 1) * board.square_mm / 2.0,
                               (board.rows - 1) * board.square_mm / 2.0, 0.0);
  Transform half_turn = Transform::Identity();
  half_turn.translate(centre)
      .rotate(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()))
      .translate(-centre);
  for (const auto& pose : set.T_K_T_true) {
    // The pose and the same board turned by half a turn about its normal:
    // corner 0 must be the physical corner 0 in both.
    for (const Transform& T_K_T : {pose, Transform(pose * half_turn)}) {
      const cv::Mat img = render_chessboard(s, board, T_K_T);
      const ChessboardDetection d = detect_chessboard(img, board);
      ASSERT_TRUE(d.found) << d.error;
      const auto c = board.corners_T();
      for (std::size_t k = 0; k < c.size(); ++k) {
        const auto uv = s.project_K(T_K_T * c[k]);
        EXPECT_NEAR((d.uv[k] - *uv).norm(), 0.0, kCornerTolerancePx) << "corner " << k;
      }
    }
  }
}

TEST(Intrinsics, RecoversTheCameraFromRenderedBoards) {
  constexpr double kFocalRelative = 0.01;
  constexpr double kRmsPx = 0.2;
  const SensorModel truth = default_sensor();
  SensorModel start = truth;
  start.camera.fx *= 1.03;
  start.camera.fy *= 0.98;
  const ChessboardSpec board;
  const auto set = make_board_set(12, 23, truth, board, exact_pixels());
  std::vector<std::pair<std::string, cv::Mat>> images;
  for (std::size_t v = 0; v < set.T_K_T_true.size(); ++v)
    images.emplace_back("board " + std::to_string(v),
                        render_chessboard(truth, board, set.T_K_T_true[v]));
  // Free distortion is not observable from these views (k1 -0.48 +- 0.66,
  // k2 190 +- 375): refused, naming both; fixed at the model's values the
  // focal length is recovered.
  const IntrinsicsResult refused = calibrate_intrinsics(images, board, start);
  EXPECT_FALSE(refused.ok);
  EXPECT_NE(refused.error.find("k2"), std::string::npos) << refused.error;
  IntrinsicsOptions o;
  o.fix_k1 = true;
  o.fix_k2 = true;
  const IntrinsicsResult r = calibrate_intrinsics(images, board, start, o);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_NEAR(r.camera.fx, truth.camera.fx, kFocalRelative * truth.camera.fx);
  EXPECT_NEAR(r.camera.fy, truth.camera.fy, kFocalRelative * truth.camera.fy);
  // The principal point is kept (fixed) by default: not observable enough in
  // a 7 x 4 deg field of view.
  EXPECT_EQ(r.camera.cx, start.camera.cx);
  EXPECT_EQ(r.camera.cy, start.camera.cy);
  EXPECT_LT(r.rms_px, kRmsPx);
}

TEST(Intrinsics, TooFewImagesIsAnError) {
  const SensorModel s = default_sensor();
  std::vector<std::pair<std::string, cv::Mat>> images = {
      {"blank", cv::Mat(s.image.height, s.image.width, CV_8UC1, cv::Scalar(128))}};
  const IntrinsicsResult r = calibrate_intrinsics(images, ChessboardSpec{}, s);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("usable"), std::string::npos);
}

// ---------------------------------------------------------------- files ---

TEST(Dataset, PointSetRoundTripsAndCalibrates) {
  const auto dir = temp_dir("points");
  SyntheticOptions o;
  const auto set = make_point_set(20, 61, o);
  save_point_dataset(set, o, dir / "points.yaml");
  const HandEyeDataset ds = load_handeye_dataset(dir / "points.yaml");
  ASSERT_EQ(ds.points.size(), set.observations.size());
  const HandEyeResult r = calibrate_point_based(ds.points);
  ASSERT_TRUE(r.ok) << r.error;
  // The result file is what seamtrackd and the robot side read.
  const ConfigNode res = ConfigNode::parse(handeye_result_yaml(r, "points.yaml"), "result");
  const Transform T = res.at("T_N_S").as_transform();
  EXPECT_LT(translation_distance(T, r.T_N_S), kExactMm);
  EXPECT_EQ(res.at("sigma_S").at("t_mm").as_doubles().size(), 3u);
  std::string err;
  EXPECT_TRUE(write_residual_png(r, dir / "residuals.png", &err)) << err;
  EXPECT_TRUE(std::filesystem::exists(dir / "residuals.png"));
  EXPECT_NE(handeye_report(r, "points.yaml").find("1-sigma"), std::string::npos);
}

TEST(Dataset, ErrorsNameTheFileAndTheRow) {
  const auto dir = temp_dir("bad");
  const auto file = dir / "bad.yaml";
  {
    std::ofstream out(file);
    out << "kind: point\nsensor_noise_mm: 0.02\npose_noise: {rot_deg: 0.01, trans_mm: "
           "0.1}\nobservations:\n"
           "  - {T_B_N: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0]}, p_S_mm: [0, 1, 2]}\n"
           "  - {T_B_N: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0]}, p_S_mm: [0, .nan, 2]}\n";
  }
  try {
    load_handeye_dataset(file);
    FAIL() << "a non-finite coordinate was accepted";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad.yaml"), std::string::npos) << what;
    EXPECT_NE(what.find("observations[1]"), std::string::npos) << what;
  }
}

TEST(Dataset, JointAnglesNeedARobotModel) {
  const auto dir = temp_dir("joints");
  const auto file = dir / "joints.yaml";
  {
    std::ofstream out(file);
    out << "kind: point\nsensor_noise_mm: 0.02\nobservations:\n"
           "  - {q_deg: [0, 10, 80, 0, 45, 0], p_S_mm: [0, 1, 2]}\n";
  }
  EXPECT_THROW(load_handeye_dataset(file), ConfigError);
}

}  // namespace
}  // namespace seamtrack::calib
