// Issue 4's speed figures in one Google Benchmark run:
//   pipeline/<method>/<roi>   the whole pipeline (extraction + triangulation +
//                             segmentation + seam) per method and ROI size
//   pipeline16/<method>/512x256  the same on a 16-bit frame of 12-bit data
//   baseline_opencv/512x256   a straightforward OpenCV implementation a user
//                             would write: per-column minMaxLoc and centroid,
//                             cv::undistortPoints, per-point plane
//                             intersection, cv::fitLine split segmentation
//   floor_sum/512x256         one pass that reads every pixel (sum); the
//                             faster of a hand-vectorised loop and cv::sum
//   stage/<stage>/512x256     each stage of the pipeline alone (extraction per
//                             method, triangulation, segmentation, seam)
// The frame: a butt joint (0.2 mm gap, 0.05 mm mismatch) with read noise,
// 8-bit, rendered from the exact sensor model (tests/vision/synthetic.hpp).
// At the end the table of medians, ratios and multiples is printed.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "seamtrack/vision/pipeline.hpp"
#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

const SensorModel& sensor() {
  static const SensorModel m = test::default_sensor();
  return m;
}

// The frame as 8-bit, or as 16-bit holding 12-bit data (a Mono12 camera:
// the same stripe and noise, 16 times the 8-bit values).
cv::Mat render_frame(bool twelve_bit) {
  const Roi full{0, 0, 512, 256};
  const auto ex = test::exact_stripe(sensor(), full, [](double y) -> std::optional<double> {
    if (y < -0.1) return -0.025;
    if (y > 0.1) return 0.025;
    return std::nullopt;
  });
  test::StripeSpec spec;
  spec.noise = 2.0;
  spec.seed = 11;
  if (twelve_bit) {
    spec.type = CV_16UC1;
    spec.full_scale = 4095.0;
    spec.peak *= 16.0;
    spec.background *= 16.0;
    spec.noise *= 16.0;
  }
  return test::stripe_image(512, 256, ex.row, spec);
}

const cv::Mat& full_frame_12bit() {
  static const cv::Mat img = render_frame(true);
  return img;
}

const cv::Mat& full_frame() {
  static const cv::Mat img = render_frame(false);
  return img;
}

struct RoiCase {
  const char* name;
  Roi roi;
};
// Each ROI contains the seam (column ~256) and the stripe (row ~128).
const RoiCase kRois[] = {{"512x256", {0, 0, 512, 256}},
                         {"512x64", {0, 96, 512, 64}},
                         {"256x256", {128, 0, 256, 256}},
                         {"128x32", {192, 112, 128, 32}}};

void bm_pipeline(benchmark::State& state, StripeMethod method, int roi_index, bool twelve_bit) {
  PipelineConfig cfg;
  cfg.sensor = sensor();
  cfg.stripe.method = method;
  cfg.stripe.full_scale_16 = 4095.0;
  cfg.seam.joint = JointType::kButt;
  Pipeline pipeline(cfg);
  const Roi roi = kRois[roi_index].roi;
  const cv::Mat& frame = twelve_bit ? full_frame_12bit() : full_frame();
  const cv::Mat img = frame(cv::Rect(roi.x, roi.y, roi.width, roi.height)).clone();
  SeamMeasurement m = pipeline.process(img, roi);
  if (m.status != SeamStatus::kOk)
    state.SkipWithError("the pipeline did not measure the benchmark frame");
  for (auto _ : state) {
    m = pipeline.process(img, roi);
    benchmark::DoNotOptimize(m);
  }
}

// ---- the pipeline's stages on the 512 x 256 frame (where the time goes) ----
enum class Stage { kExtract, kProfile, kSegment, kSeam };

void bm_stage(benchmark::State& state, Stage stage, StripeMethod method) {
  PipelineConfig cfg;
  cfg.sensor = sensor();
  cfg.stripe.method = method;
  cfg.seam.joint = JointType::kButt;
  const Roi roi{0, 0, 512, 256};
  const cv::Mat& img = full_frame();
  StripeExtractor extractor(cfg.stripe, roi.width, roi.height);
  const TriangulationTable table(cfg.sensor, roi);
  Segmenter segmenter(cfg.segments, roi.width);
  StripeColumns stripe(roi.width);
  Profile profile(roi.width);
  SegmentList segments;
  extractor.extract(img, roi, stripe);
  build_profile(stripe, table, profile);
  segmenter.segment(profile, segments);
  for (auto _ : state) {
    switch (stage) {
      case Stage::kExtract:
        benchmark::DoNotOptimize(extractor.extract(img, roi, stripe));
        break;
      case Stage::kProfile:
        benchmark::DoNotOptimize(build_profile(stripe, table, profile));
        break;
      case Stage::kSegment:
        segmenter.segment(profile, segments);
        benchmark::DoNotOptimize(segments.count);
        break;
      case Stage::kSeam: {
        SeamMeasurement m = measure_seam(profile, segments, cfg.sensor.laser_plane_S, cfg.seam);
        benchmark::DoNotOptimize(m);
        break;
      }
    }
    benchmark::ClobberMemory();
  }
}

// ---- the baseline a user would write with OpenCV ----
struct Baseline {
  cv::Mat K, dist, R_S_K;
  cv::Vec3d c_S;
  Baseline() {
    const SensorModel& m = sensor();
    K = (cv::Mat_<double>(3, 3) << m.camera.fx, 0, m.camera.cx, 0, m.camera.fy, m.camera.cy, 0, 0,
         1);
    dist = cv::Mat(1, m.camera.dist_count, CV_64F);
    for (int i = 0; i < m.camera.dist_count; ++i)
      dist.at<double>(0, i) = m.camera.dist[static_cast<std::size_t>(i)];
    R_S_K = cv::Mat(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R_S_K.at<double>(r, c) = m.T_S_K.linear()(r, c);
    c_S =
        cv::Vec3d(m.T_S_K.translation().x(), m.T_S_K.translation().y(), m.T_S_K.translation().z());
  }

  void split(const std::vector<cv::Point2f>& p, int a, int b, std::vector<cv::Vec4f>& lines) const {
    if (b - a + 1 < 6) return;
    std::vector<cv::Point2f> part(p.begin() + a, p.begin() + b + 1);
    cv::Vec4f line;
    cv::fitLine(part, line, cv::DIST_L2, 0, 0.01, 0.01);
    float worst = 0.0f;
    int at = -1;
    for (int i = a; i <= b; ++i) {
      const float d = std::abs((p[static_cast<std::size_t>(i)].x - line[2]) * line[1] -
                               (p[static_cast<std::size_t>(i)].y - line[3]) * line[0]);
      if (d > worst) {
        worst = d;
        at = i;
      }
    }
    if (worst > 0.035f && at > a && at < b) {
      split(p, a, at, lines);
      split(p, at + 1, b, lines);
    } else {
      lines.push_back(line);
    }
  }

  double run(const cv::Mat& img, const Roi& roi) const {
    std::vector<cv::Point2f> px;
    for (int c = 0; c < img.cols; ++c) {
      double mx = 0.0;
      cv::Point loc;
      cv::minMaxLoc(img.col(c), nullptr, &mx, nullptr, &loc);
      if (mx < 25.0) continue;
      double s0 = 0.0, s1 = 0.0;
      for (int r = std::max(0, loc.y - 5); r <= std::min(img.rows - 1, loc.y + 5); ++r) {
        const double v = img.at<std::uint8_t>(r, c);
        s0 += v;
        s1 += v * r;
      }
      px.emplace_back(static_cast<float>(roi.x + c), static_cast<float>(roi.y + s1 / s0));
    }
    if (px.empty()) return 0.0;
    std::vector<cv::Point2f> und;
    cv::undistortPoints(px, und, K, dist);
    std::vector<cv::Point2f> prof;
    prof.reserve(und.size());
    for (const auto& q : und) {
      cv::Mat d = R_S_K * (cv::Mat_<double>(3, 1) << q.x, q.y, 1.0);
      const double s = -c_S[0] / d.at<double>(0);  // plane x_S = 0
      prof.emplace_back(static_cast<float>(c_S[1] + s * d.at<double>(1)),
                        static_cast<float>(c_S[2] + s * d.at<double>(2)));
    }
    std::vector<cv::Vec4f> lines;
    split(prof, 0, static_cast<int>(prof.size()) - 1, lines);
    // Butt seam: the largest gap between consecutive profile points.
    double best = 0.0, seam_y = 0.0;
    for (std::size_t i = 1; i < prof.size(); ++i) {
      const double g = prof[i].x - prof[i - 1].x;
      if (g > best) {
        best = g;
        seam_y = 0.5 * (prof[i].x + prof[i - 1].x);
      }
    }
    return seam_y + 1e-9 * static_cast<double>(lines.size());
  }
};

void bm_baseline(benchmark::State& state) {
  const Baseline b;
  const cv::Mat& img = full_frame();
  for (auto _ : state) {
    double y = b.run(img, Roi{0, 0, 512, 256});
    benchmark::DoNotOptimize(y);
  }
}

using U8x16 = std::uint8_t __attribute__((vector_size(16)));
using U16x16 = std::uint16_t __attribute__((vector_size(32)));

std::uint64_t sum_vectorised(const cv::Mat& img) {
  std::uint64_t total = 0;
  const int w16 = img.cols - img.cols % 16;
  U16x16 acc = {};
  for (int r = 0; r < img.rows; ++r) {
    const std::uint8_t* p = img.ptr<std::uint8_t>(r);
    for (int c = 0; c < w16; c += 16) {
      U8x16 v;
      std::memcpy(&v, p + c, 16);
      acc += __builtin_convertvector(v, U16x16);
    }
    for (int c = w16; c < img.cols; ++c) total += p[c];
    if ((r & 7) == 7 || r + 1 == img.rows) {  // 8 rows x 32 chunks x 255 < 65536
      for (int k = 0; k < 16; ++k) total += acc[k];
      acc = U16x16{};
    }
  }
  return total;
}

void bm_floor_vectorised(benchmark::State& state) {
  const cv::Mat& img = full_frame();
  for (auto _ : state) {
    std::uint64_t s = sum_vectorised(img);
    benchmark::DoNotOptimize(s);
  }
}

void bm_floor_cvsum(benchmark::State& state) {
  const cv::Mat& img = full_frame();
  for (auto _ : state) {
    cv::Scalar s = cv::sum(img);
    benchmark::DoNotOptimize(s);
  }
}

// Captures the medians for the table while printing the usual console output.
class TableReporter : public benchmark::ConsoleReporter {
 public:
  std::map<std::string, double> median_us;  // wall clock
  std::map<std::string, double>
      median_cpu_us;  // CPU time of the thread (the figure on a busy machine)
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median") {
        median_us[r.run_name.str()] = r.GetAdjustedRealTime();
        median_cpu_us[r.run_name.str()] = r.GetAdjustedCPUTime();
      } else if (r.run_type == Run::RT_Iteration && r.repetitions <= 1 &&
                 !median_us.count(r.run_name.str())) {
        median_us[r.run_name.str()] = r.GetAdjustedRealTime();
        median_cpu_us[r.run_name.str()] = r.GetAdjustedCPUTime();
      }
    }
    ConsoleReporter::ReportRuns(runs);
  }
};

void register_all() {
  for (int m = 0; m < kStripeMethodCount; ++m) {
    const auto method = static_cast<StripeMethod>(m);
    for (int r = 0; r < 4; ++r) {
      const std::string name = "pipeline/" + std::string(to_string(method)) + "/" + kRois[r].name;
      benchmark::RegisterBenchmark(name.c_str(), bm_pipeline, method, r, false)
          ->Unit(benchmark::kMicrosecond);
    }
    const std::string name16 = "pipeline16/" + std::string(to_string(method)) + "/512x256";
    benchmark::RegisterBenchmark(name16.c_str(), bm_pipeline, method, 0, true)
        ->Unit(benchmark::kMicrosecond);
  }
  for (int m = 0; m < kStripeMethodCount; ++m) {
    const auto method = static_cast<StripeMethod>(m);
    const std::string name = "stage/extract_" + std::string(to_string(method)) + "/512x256";
    benchmark::RegisterBenchmark(name.c_str(), bm_stage, Stage::kExtract, method)
        ->Unit(benchmark::kMicrosecond);
  }
  benchmark::RegisterBenchmark("stage/triangulate/512x256", bm_stage, Stage::kProfile,
                               StripeMethod::kGaussian)
      ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("stage/segment/512x256", bm_stage, Stage::kSegment,
                               StripeMethod::kGaussian)
      ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("stage/seam/512x256", bm_stage, Stage::kSeam,
                               StripeMethod::kGaussian)
      ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("baseline_opencv/512x256", bm_baseline)
      ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("floor_sum_vectorised/512x256", bm_floor_vectorised)
      ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("floor_sum_cvsum/512x256", bm_floor_cvsum)
      ->Unit(benchmark::kMicrosecond);
}

void print_table(const std::map<std::string, double>& t) {
  auto get = [&](const std::string& k) {
    const auto it = t.find(k);
    return it == t.end() ? std::nan("") : it->second;
  };
  const double pipe = get("pipeline/gaussian/512x256");
  const double base = get("baseline_opencv/512x256");
  const double floor =
      std::min(get("floor_sum_vectorised/512x256"), get("floor_sum_cvsum/512x256"));
  std::printf("\n== issue 4 speed figures (median, one core, 8-bit frame) ==\n");
  std::printf("%-34s %12s  %s\n", "figure", "value", "target");
  std::printf("%-34s %10.2f us  <= 50 us\n", "pipeline gaussian 512x256", pipe);
  std::printf("%-34s %10.2f us\n", "naive OpenCV baseline 512x256", base);
  std::printf("%-34s %10.1f x   >= 20 x\n", "baseline / pipeline", base / pipe);
  std::printf("%-34s %10.2f us   (vectorised %.2f, cv::sum %.2f)\n", "memory floor (sum) 512x256",
              floor, get("floor_sum_vectorised/512x256"), get("floor_sum_cvsum/512x256"));
  std::printf("%-34s %10.1f x   <= 5 x (aim)\n", "pipeline / memory floor", pipe / floor);
  std::printf(
      "\nwhere the time goes (512x256, gaussian): extract %.2f + triangulate %.2f + "
      "segment %.2f + seam %.2f = %.2f us (extract with centroid %.2f, steger %.2f)\n",
      get("stage/extract_gaussian/512x256"), get("stage/triangulate/512x256"),
      get("stage/segment/512x256"), get("stage/seam/512x256"),
      get("stage/extract_gaussian/512x256") + get("stage/triangulate/512x256") +
          get("stage/segment/512x256") + get("stage/seam/512x256"),
      get("stage/extract_centroid/512x256"), get("stage/extract_steger/512x256"));
  std::printf("\n%-10s", "ROI");
  for (int m = 0; m < kStripeMethodCount; ++m)
    std::printf(" %12s", std::string(to_string(static_cast<StripeMethod>(m))).c_str());
  std::printf("   (us, median)\n");
  for (const auto& rc : kRois) {
    std::printf("%-10s", rc.name);
    for (int m = 0; m < kStripeMethodCount; ++m)
      std::printf(
          " %12.2f",
          get("pipeline/" + std::string(to_string(static_cast<StripeMethod>(m))) + "/" + rc.name));
    std::printf("\n");
  }
  std::printf("%-10s", "512x256 16-bit (12-bit data)");
  for (int m = 0; m < kStripeMethodCount; ++m)
    std::printf(" %12.2f", get("pipeline16/" +
                               std::string(to_string(static_cast<StripeMethod>(m))) + "/512x256"));
  std::printf("\n");
}

}  // namespace
}  // namespace seamtrack::vision

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  seamtrack::vision::register_all();
  seamtrack::vision::TableReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  std::printf("\n-- wall-clock medians --");
  seamtrack::vision::print_table(reporter.median_us);
  std::printf(
      "\n-- CPU-time medians (equal to wall clock on an idle core; use these on a shared machine) "
      "--");
  seamtrack::vision::print_table(reporter.median_cpu_us);
  benchmark::Shutdown();
  return 0;
}
