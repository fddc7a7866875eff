// Proof of the promise: Pipeline::process() does not touch the heap in
// steady state. This executable replaces the global operator new/delete
// (tests/support/counting_new.hpp) and counts calls between two markers (ASan
// replaces them too: label no_asan).
#include <gtest/gtest.h>

#include <atomic>

#include "../support/counting_new.hpp"
#include "seamtrack/vision/pipeline.hpp"
#include "seamtrack/vision/stripe_steep.hpp"
#include "synthetic.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_news{0};
}  // namespace

void seamtrack::test::on_allocation() noexcept {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
}

namespace seamtrack::vision {
namespace {

cv::Mat fillet_image(const SensorModel& model, const Roi& roi, int type) {
  const auto ex = test::exact_stripe(
      model, roi, [](double y) -> std::optional<double> { return 0.8 - std::abs(y - 0.4); });
  std::vector<std::optional<double>> local(ex.row.size());
  for (std::size_t i = 0; i < ex.row.size(); ++i)
    if (ex.row[i]) local[i] = *ex.row[i] - roi.y;
  test::StripeSpec spec;
  spec.noise = 2.0;
  spec.type = type;
  if (type == CV_16UC1) {
    spec.full_scale = 4095.0;
    spec.peak = 3000.0;
  }
  return test::stripe_image(roi.width, roi.height, local, spec);
}

TEST(NoAllocation, SteadyStateProcessDoesNotAllocate) {
  PipelineConfig cfg;
  cfg.sensor = test::default_sensor();
  cfg.seam.joint = JointType::kFillet;
  for (StripeMethod method :
       {StripeMethod::kCentroid, StripeMethod::kGaussian, StripeMethod::kSteger}) {
    for (int type : {CV_8UC1, CV_16UC1}) {
      cfg.stripe.method = method;
      cfg.stripe.full_scale_16 = 4095.0;
      Pipeline pipeline(cfg);
      PipelineDetail detail(pipeline);
      const Roi full{0, 0, 512, 256}, small{64, 32, 384, 192};
      const cv::Mat a = fillet_image(cfg.sensor, full, type),
                    b = fillet_image(cfg.sensor, small, type);
      const cv::Mat wrong(10, 10, CV_8UC1, cv::Scalar(0));
      // Warm-up call (first-touch effects are allowed), then count.
      SeamMeasurement m = pipeline.process(a, full, &detail);
      ASSERT_EQ(m.status, SeamStatus::kOk) << to_string(method);
      // A search window around the seam (tracking), and a bad one (error path).
      const SeamWindow window{m.p_S.y(), 1.0}, bad_window{0.0, 0.0};
      g_news = 0;
      g_counting = true;
      for (int k = 0; k < 10; ++k) {
        m = pipeline.process(a, full, &detail);
        m = pipeline.process(b, small, &detail);
        m = pipeline.process(b, small);
        m = pipeline.process(wrong, full, &detail);  // the error path too
        m = pipeline.process(a, full, &detail, &window);
        m = pipeline.process(a, full, nullptr, &bad_window);
      }
      g_counting = false;
      EXPECT_EQ(g_news.load(), 0) << "method " << to_string(method) << " type " << type;
    }
  }
}

TEST(NoAllocation, TheSteepFacePassDoesNotAllocate) {
  // A plate line, a steep face whose light is spread (2.5 rows per column,
  // FWHM about 8 rows, a quarter of the plate's peak) and the plate again:
  // the extractor leaves most face columns empty, the pass fills them.
  constexpr int kW = 320, kH = 256;
  std::vector<std::optional<double>> plate(kW), face(kW);
  for (int c = 0; c < kW; ++c) {
    if (c < 140) plate[c] = 60.0;
    if (c >= 180) plate[c] = 160.0;
    if (c >= 140 && c < 180) face[c] = 60.0 + 2.5 * (c - 140 + 0.5);
  }
  test::StripeSpec spec;
  spec.sigma_px = 1.2;
  spec.peak = 200.0;
  spec.noise = 2.0;
  cv::Mat img = test::stripe_image(kW, kH, plate, spec);
  test::add_stripe(img, face, 3.5, 45.0, 255.0);
  StripeExtractor ex(StripeParams{}, kW, kH);
  StripeColumns out(kW);
  const SteepFaceParams steep;
  ASSERT_EQ(ex.extract(img, Roi{0, 0, kW, kH}, out), FrameError::kNone);
  ASSERT_GT(recover_steep_faces(steep, img, 65535.0, out), 0);  // the pass does fill columns
  int filled = 0;
  g_news = 0;
  g_counting = true;
  for (int k = 0; k < 10; ++k) {
    ex.extract(img, Roi{0, 0, kW, kH}, out);
    filled += recover_steep_faces(steep, img, 65535.0, out);
  }
  g_counting = false;
  EXPECT_EQ(g_news.load(), 0);
  EXPECT_GT(filled, 0);
}

TEST(NoAllocation, TheCounterWorks) {
  g_news = 0;
  g_counting = true;
  auto* p = new int(3);
  g_counting = false;
  delete p;
  EXPECT_EQ(g_news.load(), 1);
}

}  // namespace
}  // namespace seamtrack::vision
