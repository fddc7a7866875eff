// One triangulation table per sensor: pipelines built on a shared table give
// exactly the results of a pipeline that builds its own, a table of another
// sensor or one too small is refused naming why, and the daemon's pipelines
// (every joint type and stripe method) hold one table between them.
#include <gtest/gtest.h>

#include <memory>

#include "seamtrack/firmware/daemon.hpp"
#include "seamtrack/sim/render.hpp"
#include "seamtrack/sim/workpiece.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

constexpr double kSeamYMm = 0.7;      // y_S of the rendered butt joint's seam
constexpr double kSeamGapMm = 0.2;    // its gap
constexpr double kSeamYTolMm = 0.05;  // vision's accuracy on a clean frame, with margin
// A focal length 0.5 % off: a table built for it is 10 to 30 um off at the
// image's corners, far beyond Pipeline::kSharedTableToleranceMm.
constexpr double kOtherSensorFocalScale = 1.005;

SensorModel test_sensor() {
  return config_from_yaml("network: {port: 0}\ncamera: {backend: sim}\n").sensor;
}

cv::Mat render_butt(const SensorModel& sensor) {
  sim::Scenario sc;
  sc.name = "shared_table";
  sc.workpiece.joint = JointType::kButt;
  sc.workpiece.gap_mm = kSeamGapMm;
  sc.placement.T_B_W =
      sim::place_seam_T_S_W(sc.workpiece, Eigen::Vector3d(0.0, kSeamYMm, 0.0), 0.0);
  return sim::render(sensor, sc).image;
}

vision::PipelineConfig butt_config(const SensorModel& sensor, vision::StripeMethod method) {
  vision::PipelineConfig pc;
  pc.sensor = sensor;
  pc.stripe.method = method;
  pc.seam.joint = JointType::kButt;
  return pc;
}

TEST(SharedTable, PipelinesOnOneTableMeasureExactlyAsWithTheirOwn) {
  // Given the sensor's full-frame table, built once,
  const SensorModel sensor = test_sensor();
  const Roi full{0, 0, sensor.image.width, sensor.image.height};
  const auto table = std::make_shared<const vision::TriangulationTable>(sensor, full);
  // when two pipelines of different stripe methods share it and one builds its own,
  vision::Pipeline a(butt_config(sensor, vision::StripeMethod::kGaussian), table);
  vision::Pipeline b(butt_config(sensor, vision::StripeMethod::kSteger), table);
  vision::Pipeline own(butt_config(sensor, vision::StripeMethod::kGaussian));
  // then the shared ones hold that very table (no copy), the other its own,
  EXPECT_EQ(&a.table(), table.get());
  EXPECT_EQ(&b.table(), table.get());
  EXPECT_EQ(table.use_count(), 3);  // here, a and b
  EXPECT_NE(&own.table(), table.get());
  // and on a rendered butt joint (full frame and a smaller ROI) the pipeline
  // on the shared table gives bit for bit what the one with its own table
  // gives, the seam where it was rendered.
  const cv::Mat image = render_butt(sensor);
  const Roi band{0, 96, sensor.image.width, 64};
  const cv::Mat band_image = image(cv::Rect(band.x, band.y, band.width, band.height)).clone();
  for (const auto& [img, roi] : {std::pair{&image, full}, std::pair{&band_image, band}}) {
    const SeamMeasurement ma = a.process(*img, roi);
    const SeamMeasurement mo = own.process(*img, roi);
    const SeamMeasurement mb = b.process(*img, roi);
    ASSERT_EQ(ma.status, SeamStatus::kOk) << "roi y " << roi.y;
    ASSERT_EQ(mo.status, SeamStatus::kOk) << "roi y " << roi.y;
    ASSERT_EQ(mb.status, SeamStatus::kOk) << "roi y " << roi.y;
    EXPECT_EQ(ma.p_S, mo.p_S);
    EXPECT_EQ(ma.alpha_rad, mo.alpha_rad);
    EXPECT_EQ(ma.gap_mm, mo.gap_mm);
    EXPECT_EQ(ma.column, mo.column);
    EXPECT_NEAR(ma.p_S.y(), kSeamYMm, kSeamYTolMm);
    EXPECT_NEAR(mb.p_S.y(), kSeamYMm, kSeamYTolMm);
  }
}

TEST(SharedTable, ATableOfAnotherSensorOrTooSmallIsRefused) {
  const SensorModel sensor = test_sensor();
  SensorModel other = sensor;
  other.camera.fx *= kOtherSensorFocalScale;
  other.camera.fy *= kOtherSensorFocalScale;
  const Roi band{0, 96, sensor.image.width, 64};
  const auto config = butt_config(sensor, vision::StripeMethod::kGaussian);
  // Another sensor's table: refused, naming the pixel where it disagrees.
  const auto other_table = std::make_shared<const vision::TriangulationTable>(other, band);
  vision::PipelineConfig band_config = config;
  band_config.largest_roi = band;
  try {
    vision::Pipeline p(band_config, other_table);
    ADD_FAILURE() << "a table of another sensor was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("disagrees with the sensor model at pixel (0, 96)"),
              std::string::npos)
        << e.what();
  }
  // A table of this sensor that does not cover the largest ROI (full frame).
  const auto band_table = std::make_shared<const vision::TriangulationTable>(sensor, band);
  try {
    vision::Pipeline p(config, band_table);
    ADD_FAILURE() << "a table smaller than the largest ROI was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("does not cover the largest ROI"), std::string::npos)
        << e.what();
  }
  // No table at all.
  EXPECT_THROW(vision::Pipeline(config, nullptr), std::invalid_argument);
  // The band's own table serves a pipeline whose largest ROI is the band.
  EXPECT_NO_THROW(vision::Pipeline(band_config, band_table));
}

TEST(SharedTable, TheDaemonBuildsOneTableForAllItsPipelines) {
  Daemon d(
      config_from_yaml("network: {bind_address: 127.0.0.1, port: 0}\n"
                       "realtime: {policy: off}\n"
                       "camera: {backend: sim, sim: {pace: virtual}}\n"));
  EXPECT_EQ(d.pipeline_count(),
            static_cast<std::size_t>(kJointTypeCount * vision::kStripeMethodCount));
  EXPECT_EQ(d.triangulation_table_count(), 1u);
}

}  // namespace
}  // namespace seamtrack::firmware::test
