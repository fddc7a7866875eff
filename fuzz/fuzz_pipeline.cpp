// libFuzzer target: any bytes as an ROI image into vision::Pipeline::process
// (testdata/sensor.yaml, the full frame as the largest ROI, every joint type
// and stripe method). The answer must be a status, never a crash, undefined
// behaviour or an allocation: process() promises no heap allocation, and the
// status must be one of SeamStatus's, with a finite measurement when ok.
//
// Input layout (little-endian; missing bytes read as 0):
//   0     u8   bit 0: 16-bit image (else 8-bit); bits 1-2: joint type;
//              bits 3-4: stripe method (mod 3); bit 5: pass a PipelineDetail;
//              bit 6: pass a SeamWindow (bytes 9..24); bit 7: the ROI as
//              given, unchecked (else folded into the sensor image)
//   1..8  u16  roi x, y, width, height
//   9..24 f64  window centre_y_mm, half_width_mm (any bits: NaN, inf, ...)
//   25..  the image's pixels, repeated cyclically to fill the ROI (no bytes:
//         a black image)
#include <sanitizer/allocator_interface.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/vision/pipeline.hpp"

namespace {

using namespace seamtrack;

// Counts heap allocations (any malloc, operator new included: the
// sanitizer's allocator hook) made while `armed`: process() must make none.
// Per thread: libFuzzer's own threads (the RSS and timeout watchers) start
// and allocate while the first input runs, and are not process()'s.
thread_local bool g_armed = false;
thread_local std::size_t g_allocations = 0;
void on_malloc(const volatile void*, std::size_t) {
  if (g_armed) ++g_allocations;
}
void on_free(const volatile void*) {}

struct Fixture {
  SensorModel sensor;
  std::shared_ptr<const vision::TriangulationTable> table;
  std::array<std::unique_ptr<vision::Pipeline>, kJointTypeCount * vision::kStripeMethodCount>
      pipelines;
  std::array<std::unique_ptr<vision::PipelineDetail>, kJointTypeCount * vision::kStripeMethodCount>
      details;
  std::vector<std::uint8_t> pixels;  // the ROI image's storage, full-frame 16-bit capacity

  Fixture() {
    sensor =
        load_sensor_model(std::filesystem::path(SEAMTRACK_SOURCE_DIR) / "testdata" / "sensor.yaml");
    const Roi full{0, 0, sensor.image.width, sensor.image.height};
    table = std::make_shared<const vision::TriangulationTable>(sensor, full);
    pixels.assign(static_cast<std::size_t>(full.width) * static_cast<std::size_t>(full.height) * 2,
                  0);
  }

  vision::Pipeline& pipeline(int joint, int method, vision::PipelineDetail** detail) {
    const std::size_t i = static_cast<std::size_t>(joint * vision::kStripeMethodCount + method);
    if (!pipelines[i]) {
      vision::PipelineConfig pc;
      pc.sensor = sensor;
      pc.largest_roi = Roi{0, 0, sensor.image.width, sensor.image.height};
      pc.stripe.method = static_cast<vision::StripeMethod>(method);
      pc.seam.joint = static_cast<JointType>(joint);
      pipelines[i] = std::make_unique<vision::Pipeline>(pc, table);
      details[i] = std::make_unique<vision::PipelineDetail>(*pipelines[i]);
    }
    *detail = details[i].get();
    return *pipelines[i];
  }
};

void require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz_pipeline: property violated: %s\n", what);
    std::abort();
  }
}

std::uint16_t u16_at(const std::uint8_t* d, std::size_t size, std::size_t at) {
  std::uint16_t v = 0;
  for (std::size_t i = 0; i < 2; ++i) {
    if (at + i < size) v = static_cast<std::uint16_t>(v | (d[at + i] << (8 * i)));
  }
  return v;
}

double f64_at(const std::uint8_t* d, std::size_t size, std::size_t at) {
  std::array<std::uint8_t, 8> b{};
  for (std::size_t i = 0; i < 8; ++i) {
    if (at + i < size) b[i] = d[at + i];
  }
  double v = 0.0;
  std::memcpy(&v, b.data(), 8);
  return v;
}

}  // namespace

// The sensor model, the shared triangulation table and every pipeline are
// built once, here, outside libFuzzer's per-input timeout (the table takes
// seconds under ASan).
static Fixture* g_fixture = nullptr;

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  g_fixture = new Fixture();
  vision::PipelineDetail* detail = nullptr;
  for (int j = 0; j < kJointTypeCount; ++j) {
    for (int m = 0; m < vision::kStripeMethodCount; ++m) (void)g_fixture->pipeline(j, m, &detail);
  }
  require(__sanitizer_install_malloc_and_free_hooks(on_malloc, on_free) != 0,
          "cannot install the allocation hook");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Fixture& fx = *g_fixture;
  constexpr std::size_t kPixelsAt = 25;
  const std::uint8_t flags = size > 0 ? data[0] : 0;
  const bool deep = (flags & 1) != 0;
  const int joint = (flags >> 1) & 3;
  const int method = ((flags >> 3) & 3) % vision::kStripeMethodCount;
  const bool with_detail = (flags & 0x20) != 0;
  const bool with_window = (flags & 0x40) != 0;
  const bool raw_roi = (flags & 0x80) != 0;
  const int W = fx.sensor.image.width, H = fx.sensor.image.height;
  Roi roi{u16_at(data, size, 1), u16_at(data, size, 3), u16_at(data, size, 5),
          u16_at(data, size, 7)};
  if (!raw_roi) {
    roi.x %= W;
    roi.y %= H;
    roi.width = 1 + roi.width % (W - roi.x);
    roi.height = 1 + roi.height % (H - roi.y);
  }
  vision::SeamWindow window;
  window.center_y_mm = f64_at(data, size, 9);
  window.half_width_mm = f64_at(data, size, 17);

  // The image: the ROI's size when that fits the storage, else a 1 x 1 image
  // (a size mismatch the pipeline must refuse).
  const int bpp = deep ? 2 : 1;
  const bool fits = roi.width > 0 && roi.height > 0 && roi.width <= W && roi.height <= H;
  const int rows = fits ? roi.height : 1, cols = fits ? roi.width : 1;
  const std::size_t bytes = static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols) *
                            static_cast<std::size_t>(bpp);
  const std::size_t n_src = size > kPixelsAt ? size - kPixelsAt : 0;
  for (std::size_t i = 0; i < bytes; ++i) {
    fx.pixels[i] = n_src == 0 ? 0 : data[kPixelsAt + i % n_src];
  }
  const cv::Mat image(rows, cols, deep ? CV_16UC1 : CV_8UC1, fx.pixels.data());

  vision::PipelineDetail* detail = nullptr;
  vision::Pipeline& p = fx.pipeline(joint, method, &detail);
  g_allocations = 0;
  g_armed = true;
  const SeamMeasurement m =
      p.process(image, roi, with_detail ? detail : nullptr, with_window ? &window : nullptr);
  g_armed = false;
  require(g_allocations == 0, "process() allocated");
  const auto s = static_cast<std::uint8_t>(m.status);
  require(s <= static_cast<std::uint8_t>(SeamStatus::kError), "unknown status");
  if (m.status == SeamStatus::kOk) {
    require(std::isfinite(m.p_S.x()) && std::isfinite(m.p_S.y()) && std::isfinite(m.p_S.z()) &&
                std::isfinite(m.alpha_rad) && std::isfinite(m.column) && m.quality >= 0.0 &&
                m.quality <= 1.0,
            "an ok measurement that is not finite or whose quality is outside 0..1");
    require(m.column >= roi.x - 1.0 && m.column <= roi.x + roi.width,
            "seam column outside the ROI");
  }
  return 0;
}
