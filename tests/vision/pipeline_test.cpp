// The whole pipeline on exact synthetic images (no renderer involved): seam
// point per joint type, ROI handling in full-frame coordinates, bad input.
#include "seamtrack/vision/pipeline.hpp"

#include <gtest/gtest.h>

#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

constexpr double kSeamTolMm = 0.010;  // the seam target, noisy images
constexpr double kAlphaTolRad = 0.1 * M_PI / 180.0;
constexpr double kColumnTolPx = 1.0;  // seam column vs the exact one

struct Case {
  JointType joint;
  test::SurfaceFn z;
  Eigen::Vector2d seam_yz;
  double alpha;
};

cv::Mat image_of(const SensorModel& model, const Roi& roi, const test::SurfaceFn& z, double noise,
                 unsigned seed, test::ExactStripe* ex_out = nullptr) {
  const test::ExactStripe ex = test::exact_stripe(model, roi, z);
  std::vector<std::optional<double>> local(ex.row.size());
  for (std::size_t i = 0; i < ex.row.size(); ++i)
    if (ex.row[i]) local[i] = *ex.row[i] - roi.y;
  test::StripeSpec spec;
  spec.noise = noise;
  spec.seed = seed;
  if (ex_out) *ex_out = ex;
  return test::stripe_image(roi.width, roi.height, local, spec);
}

std::vector<Case> cases() {
  const double t30 = std::tan(30.0 * M_PI / 180.0);
  return {
      {JointType::kButt,
       [](double y) -> std::optional<double> {
         if (y < -0.6) return 0.25;
         if (y > -0.3) return 0.35;
         return std::nullopt;
       },
       {-0.45, 0.30},
       0.0},
      {JointType::kFillet,
       [](double y) -> std::optional<double> { return 1.0 - std::abs(y - 0.7); },
       {0.7, 1.0},
       0.0},
      {JointType::kVGroove,
       [t30](double y) -> std::optional<double> {
         const double r = std::abs(y + 0.2);
         return r > 1.5 * t30 ? -0.5 : -0.5 + 1.5 - r / t30;
       },
       {-0.2, 1.0},
       0.0},
  };
}

TEST(Pipeline, MeasuresEachJointOnNoisySyntheticImages) {
  const SensorModel model = test::default_sensor();
  for (const Case& c : cases()) {
    PipelineConfig cfg;
    cfg.sensor = model;
    cfg.seam.joint = c.joint;
    Pipeline pipeline(cfg);
    PipelineDetail detail(pipeline);
    const Roi full{0, 0, 512, 256};
    const cv::Mat img = image_of(model, full, c.z, 2.0, 3);
    const SeamMeasurement m = pipeline.process(img, full, &detail);
    ASSERT_EQ(m.status, SeamStatus::kOk) << to_string(c.joint) << " quality " << m.quality;
    EXPECT_NEAR(m.p_S.y(), c.seam_yz.x(), kSeamTolMm) << to_string(c.joint);
    EXPECT_NEAR(m.p_S.z(), c.seam_yz.y(), kSeamTolMm) << to_string(c.joint);
    EXPECT_NEAR(m.alpha_rad, c.alpha, kAlphaTolRad) << to_string(c.joint);
    // The seam column is where the exact seam point projects.
    const auto uv = model.project_S(Eigen::Vector3d(0.0, c.seam_yz.x(), c.seam_yz.y()));
    ASSERT_TRUE(uv);
    EXPECT_NEAR(m.column, uv->x(), kColumnTolPx) << to_string(c.joint);
    EXPECT_GT(m.quality, 0.8) << to_string(c.joint);
  }
}

TEST(Pipeline, AnRoiGivesTheSameFullFrameAnswer) {
  const SensorModel model = test::default_sensor();
  const Case c = cases()[1];  // fillet at column ~ 283
  PipelineConfig cfg;
  cfg.sensor = model;
  cfg.seam.joint = c.joint;
  Pipeline pipeline(cfg);
  PipelineDetail detail(pipeline);
  const Roi full{0, 0, 512, 256}, roi{160, 40, 256, 160};
  const cv::Mat a = image_of(model, full, c.z, 0.0, 1);
  const SeamMeasurement ma = pipeline.process(a, full);
  const SeamMeasurement mb =
      pipeline.process(a(cv::Rect(roi.x, roi.y, roi.width, roi.height)), roi, &detail);
  ASSERT_EQ(ma.status, SeamStatus::kOk);
  ASSERT_EQ(mb.status, SeamStatus::kOk);
  EXPECT_NEAR(ma.column, mb.column, 1e-6 + 0.05);
  EXPECT_NEAR((ma.p_S - mb.p_S).norm(), 0.0, 0.002);
  EXPECT_EQ(detail.stripe.full_column(0), roi.x);
}

TEST(Pipeline, DarkImageIsNoLineAndBadInputIsError) {
  const SensorModel model = test::default_sensor();
  PipelineConfig cfg;
  cfg.sensor = model;
  Pipeline pipeline(cfg);
  PipelineDetail detail(pipeline);
  const Roi full{0, 0, 512, 256};
  EXPECT_EQ(pipeline.process(cv::Mat(256, 512, CV_8UC1, cv::Scalar(5)), full).status,
            SeamStatus::kNoLine);
  EXPECT_EQ(pipeline.process(cv::Mat(256, 512, CV_8UC3, cv::Scalar(5)), full, &detail).status,
            SeamStatus::kError);
  EXPECT_EQ(detail.error, FrameError::kBadType);
  EXPECT_EQ(pipeline.process(cv::Mat(200, 512, CV_8UC1, cv::Scalar(5)), full, &detail).status,
            SeamStatus::kError);
  EXPECT_EQ(detail.error, FrameError::kSizeMismatch);
  EXPECT_EQ(pipeline.process(cv::Mat(10, 10, CV_8UC1, cv::Scalar(5)), Roi{510, 0, 10, 10}, &detail)
                .status,
            SeamStatus::kError);
  EXPECT_EQ(detail.error, FrameError::kRoiOutside);
  // A bad search window: error, with its reason, whatever the image.
  const SeamWindow bad{0.0, 0.0};
  EXPECT_EQ(pipeline.process(cv::Mat(256, 512, CV_8UC1, cv::Scalar(5)), full, &detail, &bad).status,
            SeamStatus::kError);
  EXPECT_EQ(detail.error, FrameError::kBadWindow);
  EXPECT_NE(std::string(to_string(detail.error)).find("window"), std::string::npos);
}

TEST(Pipeline, BadConfigurationIsRefusedWithTheReason) {
  PipelineConfig cfg;
  cfg.sensor = test::default_sensor();
  cfg.largest_roi = Roi{0, 0, 600, 256};
  try {
    Pipeline p(cfg);
    FAIL() << "accepted an ROI outside the sensor";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("largest ROI"), std::string::npos);
  }
  cfg.largest_roi = Roi{};
  cfg.seam.quality_threshold = 2.0;
  EXPECT_THROW(Pipeline p(cfg), std::invalid_argument);
}

}  // namespace
}  // namespace seamtrack::vision
