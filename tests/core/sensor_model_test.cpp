#include "seamtrack/core/sensor_model.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <random>
#include <sstream>

namespace seamtrack {
namespace {

constexpr double kProjectionTolPx = 1e-9;  // ours vs OpenCV's projectPoints
constexpr double kRoundTripTolMm = 1e-9;   // project then triangulate
constexpr double kUndistortTol = 1e-13;    // normalised units

const std::string kDefaultSensor = std::string(SEAMTRACK_SOURCE_DIR) + "/testdata/sensor.yaml";

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The default file's text with one substring replaced.
std::string with_replaced(const std::string& from, const std::string& to) {
  std::string text = read_text(kDefaultSensor);
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << "fixture text not found: " << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

void expect_refused(const std::string& text, const std::string& key,
                    const std::string& reason_part) {
  try {
    (void)parse_sensor_model(ConfigNode::parse(text, "bad_sensor.yaml"));
    FAIL() << "expected the model to be refused at key " << key;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(e.reason().find(reason_part), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad_sensor.yaml"), std::string::npos) << e.what();
  }
}

TEST(SensorModel, DefaultModelLoads) {
  const SensorModel m = load_sensor_model(kDefaultSensor);
  EXPECT_EQ(m.image.width, 512);
  EXPECT_EQ(m.image.height, 256);
  EXPECT_EQ(m.roi, (Roi{0, 0, 512, 256}));
  EXPECT_EQ(m.camera.dist_count, 5);
}

TEST(SensorModel, DefaultModelHasThePapersFieldOfView) {
  // The paper's sensor: about 25 um per pixel, 13 mm across, several mm deep.
  const SensorFigures f = compute_sensor_figures(load_sensor_model(kDefaultSensor));
  EXPECT_NEAR(f.mm_per_px_across[0], 0.0254, 0.001);
  EXPECT_NEAR(f.width_centre_mm, 13.0, 0.2);
  EXPECT_GT(f.depth_far_mm - f.depth_near_mm, 6.0);
  EXPECT_LT(f.depth_far_mm - f.depth_near_mm, 12.0);
  EXPECT_NEAR(f.standoff_mm, 100.0, 1e-9);
  EXPECT_NEAR(f.triangulation_angle_deg, 40.0, 1e-9);
  EXPECT_NEAR(f.readout_full_ms, 3.5, 1e-12);
}

TEST(SensorModel, ProjectionMatchesOpenCV) {
  SensorModel m = load_sensor_model(kDefaultSensor);
  // A stronger, full rational model to exercise every term.
  m.camera.dist = {-0.3, 0.9, 0.001, -0.002, -0.5, 0.05, 0.02, 0.01};
  m.camera.dist_count = 8;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(-0.08, 0.08), uz(80.0, 120.0);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < 200; ++i) {
    const double z = uz(rng);
    pts.emplace_back(ux(rng) * z, ux(rng) * z, z);
  }
  const cv::Matx33d K(m.camera.fx, 0, m.camera.cx, 0, m.camera.fy, m.camera.cy, 0, 0, 1);
  std::vector<double> dist(m.camera.dist.begin(), m.camera.dist.end());
  std::vector<cv::Point2d> cv_uv;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, cv_uv);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto uv = m.project_K({pts[i].x, pts[i].y, pts[i].z});
    ASSERT_TRUE(uv);
    EXPECT_NEAR(uv->x(), cv_uv[i].x, kProjectionTolPx);
    EXPECT_NEAR(uv->y(), cv_uv[i].y, kProjectionTolPx);
  }
}

TEST(SensorModel, UndistortInvertsDistort) {
  const SensorModel m = load_sensor_model(kDefaultSensor);
  for (double x = -0.07; x <= 0.07; x += 0.01) {
    for (double y = -0.04; y <= 0.04; y += 0.01) {
      const Eigen::Vector2d xy(x, y);
      const auto back = m.undistort(m.distort(xy));
      ASSERT_TRUE(back);
      EXPECT_NEAR((*back - xy).norm(), 0.0, kUndistortTol);
    }
  }
}

TEST(SensorModel, TriangulationInvertsProjectionOnTheLaserPlane) {
  const SensorModel m = load_sensor_model(kDefaultSensor);
  for (double y = -6.0; y <= 6.0; y += 0.5) {
    for (double z = -4.0; z <= 4.0; z += 0.5) {
      const Eigen::Vector3d p_S(0.0, y, z);
      const auto uv = m.project_S(p_S);
      ASSERT_TRUE(uv);
      const auto back = m.triangulate(*uv);
      ASSERT_TRUE(back);
      EXPECT_LT((*back - p_S).norm(), kRoundTripTolMm) << "y " << y << " z " << z;
    }
  }
}

TEST(SensorModel, ImageAxesFollowTheConvention) {
  // Columns increase with y_S, rows with depth z_S (docs/conventions.md, "The seam point and its
  // angle" and the README's description of the default model).
  const SensorModel m = load_sensor_model(kDefaultSensor);
  const auto centre = m.project_S({0, 0, 0});
  const auto right = m.project_S({0, 1, 0});
  const auto deeper = m.project_S({0, 0, 1});
  ASSERT_TRUE(centre && right && deeper);
  EXPECT_NEAR(centre->x(), m.camera.cx, 1e-9);
  EXPECT_NEAR(centre->y(), m.camera.cy, 1e-9);
  EXPECT_GT(right->x(), centre->x() + 30.0);
  EXPECT_GT(deeper->y(), centre->y() + 20.0);
}

TEST(SensorModel, ReadoutScalesWithTheRoi) {
  const SensorModel m = load_sensor_model(kDefaultSensor);
  EXPECT_EQ(m.readout.readout_ns(Roi{0, 0, 512, 256}), 3'500'000);
  EXPECT_EQ(m.readout.readout_ns(Roi{0, 0, 256, 256}), 1'750'000);
  EXPECT_EQ(m.readout.readout_ns(Roi{0, 0, 512, 32}), 437'500);
  // Column c is sampled at (c + 0.5) * T_ro / W: the middle column of the
  // full frame at 1.75 ms, as in the paper.
  EXPECT_NEAR(m.readout.column_offset_ns(255.5, Roi{0, 0, 512, 256}), 1'750'000.0, 1e-6);
  EXPECT_NEAR(m.readout.column_offset_ns(0.0, Roi{0, 0, 512, 256}), 3417.96875, 1e-6);
}

TEST(SensorModel, SaveLoadRoundTrip) {
  const SensorModel m = load_sensor_model(kDefaultSensor);
  const auto dir =
      std::filesystem::temp_directory_path() / ("seamtrack_core_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto file = dir / "sensor.yaml";
  save_sensor_model(m, file);
  const SensorModel back = load_sensor_model(file);
  EXPECT_EQ(back.camera.fx, m.camera.fx);
  EXPECT_EQ(back.camera.dist, m.camera.dist);
  EXPECT_EQ(back.T_S_K.translation(), m.T_S_K.translation());
  EXPECT_LT(rotation_angle_between(back.T_S_K, m.T_S_K), 1e-15);
  EXPECT_EQ(back.roi, m.roi);
  EXPECT_EQ(back.laser_plane_S.n_S, m.laser_plane_S.n_S);
  std::filesystem::remove_all(dir);
}

// --- every validation error path names the key and the reason -------------

TEST(SensorModelValidation, MissingKeys) {
  expect_refused(with_replaced("  fx: 3937.0\n", ""), "camera.fx", "missing key");
  expect_refused(with_replaced("image: {width: 512, height: 256}\n", ""), "image", "missing key");
  expect_refused(
      with_replaced("laser_plane_S: {n: [1, 0, 0], d_mm: 0}", "laser_plane_S: {n: [1, 0, 0]}"),
      "laser_plane_S.d_mm", "missing key");
}

TEST(SensorModelValidation, WrongTypes) {
  expect_refused(with_replaced("fy: 3937.0", "fy: [3937.0]"), "camera.fy", "expected a scalar");
  expect_refused(with_replaced("cx: 255.5", "cx: centre"), "camera.cx", "expected a number");
  expect_refused(
      with_replaced("width: 512, height: 256}\ncamera", "width: 512.5, height: 256}\ncamera"),
      "image.width", "expected an integer");
}

TEST(SensorModelValidation, NonFiniteNumbers) {
  expect_refused(with_replaced("cy: 127.5", "cy: .nan"), "camera.cy", "finite");
  expect_refused(with_replaced("d_mm: 0", "d_mm: .inf"), "laser_plane_S.d_mm", "finite");
}

TEST(SensorModelValidation, NonUnitNormal) {
  expect_refused(with_replaced("n: [1, 0, 0]", "n: [1, 0.1, 0]"), "laser_plane_S.n", "unit vector");
}

TEST(SensorModelValidation, RoiInconsistentWithImage) {
  expect_refused(with_replaced("roi: {x: 0, y: 0, width: 512, height: 256}",
                               "roi: {x: 100, y: 0, width: 512, height: 256}"),
                 "roi", "does not fit");
  expect_refused(with_replaced("roi: {x: 0, y: 0, width: 512, height: 256}",
                               "roi: {x: 0, y: 0, width: 0, height: 256}"),
                 "roi.width", "out of range");
  expect_refused(with_replaced("roi: {x: 0, y: 0, width: 512, height: 256}",
                               "roi: {x: -1, y: 0, width: 512, height: 256}"),
                 "roi.x", "out of range");
}

TEST(SensorModelValidation, BadCamera) {
  expect_refused(with_replaced("fx: 3937.0", "fx: -3937.0"), "camera.fx", "out of range");
  expect_refused(with_replaced("cx: 255.5", "cx: 900"), "camera.cx", "inside the image");
  expect_refused(
      with_replaced("dist: [-0.12, 0.35, 0.0002, -0.0001, 0.0]", "dist: [-0.12, 0.35, 0.0]"),
      "camera.dist", "expected 4..8 numbers");
  expect_refused(with_replaced("dist: [-0.12, 0.35, 0.0002, -0.0001, 0.0]",
                               "dist: [-0.12, 0.35, 0.0002, -0.0001, 0.0, 0.1]"),
                 "camera.dist", "expected 4, 5 or 8");
  expect_refused(with_replaced("q_wxyz: [0.6644630243886747", "q_wxyz: [0.9644630243886747"),
                 "camera.T_S_K.q_wxyz", "unit quaternion");
  expect_refused(with_replaced("readout: {full_frame_ms: 3.5", "readout: {full_frame_ms: 0"),
                 "readout.full_frame_ms", "out of range");
}

TEST(SensorModelValidation, CameraThatCannotSeeThePlane) {
  // Camera moved into the laser plane: x_S = 0.
  expect_refused(with_replaced("t_mm: [-64.27876096865393", "t_mm: [0.0"), "camera.T_S_K",
                 "within 1 mm of the laser plane");
  // Plane moved behind the camera.
  expect_refused(with_replaced("d_mm: 0", "d_mm: -200"), "camera", "does not see the laser plane");
}

// --- the schema: unknown keys and physical ranges --------------------------

TEST(SensorModelSchema, UnknownKeysAreRefusedNamingTheKnownOnes) {
  // A misspelt optional section must not fall back to its default silently.
  expect_refused(with_replaced("readout: {full_frame_ms: 3.5, columns: 512, rows: 256}",
                               "readot: {full_frame_ms: 10}"),
                 "readot", "unknown key (known here: image, camera, laser_plane_S, readout, roi)");
  expect_refused(with_replaced("  fx: 3937.0\n", "  fx: 3937.0\n  fz: 1.0\n"), "camera.fz",
                 "unknown key (known here: fx, fy, cx, cy, dist, T_S_K)");
  expect_refused(with_replaced("readout: {full_frame_ms: 3.5,", "readout: {ful_frame_ms: 3.5,"),
                 "readout.ful_frame_ms", "unknown key");
}

TEST(SensorModelSchema, NumbersOutsideTheirPhysicalRangeAreRefused) {
  expect_refused(with_replaced("fx: 3937.0", "fx: 1e300"), "camera.fx", "out of range");
  expect_refused(with_replaced("fy: 3937.0", "fy: 1e-3"), "camera.fy", "out of range");
  expect_refused(with_replaced("full_frame_ms: 3.5", "full_frame_ms: 1e9"), "readout.full_frame_ms",
                 "out of range");
  expect_refused(with_replaced("dist: [-0.12,", "dist: [-1e9,"), "camera.dist[0]", "out of range");
  expect_refused(with_replaced("t_mm: [-64.27876096865393", "t_mm: [-1e12"), "camera.T_S_K.t_mm[0]",
                 "out of range");
  expect_refused(with_replaced("d_mm: 0", "d_mm: 1e7"), "laser_plane_S.d_mm", "out of range");
  expect_refused(with_replaced("  fx: 3937.0\n", "  fx:\n"), "camera.fx", "has no value");
}

TEST(SensorModelSchema, EveryKeyOfTheDefaultModelIsInTheSchema) {
  // The schema is complete for what the repository ships: the default model
  // passes, and the model the writer emits passes.
  const SensorModel m = load_sensor_model(kDefaultSensor);
  EXPECT_NO_THROW(
      (void)parse_sensor_model(ConfigNode::parse(sensor_model_to_yaml(m), "written.yaml")));
  const std::string table = sensor_model_schema().markdown_table();
  for (const KeySpec& k : sensor_model_schema().keys())
    EXPECT_NE(table.find("`" + k.path + "`"), std::string::npos) << k.path;
}

TEST(SensorModelSchema, TheManualPrintsTheSchema) {
  // docs/sensor-model.md's table is the schema's own (`seamtrack schema
  // sensor` prints it): every key, kind and range as the reader enforces them.
  const std::string doc = read_text(std::string(SEAMTRACK_SOURCE_DIR) + "/docs/sensor-model.md");
  const std::string table = sensor_model_schema().markdown_table();
  EXPECT_NE(doc.find(table), std::string::npos)
      << "docs/sensor-model.md does not hold the sensor.yaml table; it is:\n"
      << table;
}

TEST(SensorModelSchema, FilesThatAreNotSensorModelsAreNamedAsSuch) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("seamtrack_schema_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  auto reason_of = [](const std::filesystem::path& p) {
    try {
      (void)load_sensor_model(p);
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
      return e.reason();
    }
    return std::string("accepted");
  };
  EXPECT_EQ(reason_of(dir), "is a directory, not a file");
  EXPECT_EQ(reason_of(dir / "missing.yaml"), "no such file");
  std::ofstream(dir / "empty.yaml").close();
  EXPECT_EQ(reason_of(dir / "empty.yaml"), "is empty");
  std::ofstream(dir / "comments.yaml") << "# nothing here\n";
  EXPECT_NE(reason_of(dir / "comments.yaml").find("no YAML document"), std::string::npos);
  std::ofstream(dir / "list.yaml") << "- 1\n- 2\n";
  EXPECT_NE(reason_of(dir / "list.yaml").find("expected a YAML map"), std::string::npos);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace seamtrack
