// The vision pipeline's speed figures in one run (bench/run-vision.sh):
//   pipeline/<method>/<roi>   the whole pipeline (extraction + triangulation +
//                             segmentation + seam) per method and ROI size, on
//                             one frame repeated
//   pipeline16/<method>/512x256  the same on a 16-bit frame of 12-bit data
//   baseline_opencv/512x256   a straightforward OpenCV implementation a user
//                             would write: per-column minMaxLoc and centroid,
//                             cv::undistortPoints, per-point plane
//                             intersection, cv::fitLine split segmentation
//   baseline_sobel/512x256    the usual open-source stripe extractor: a 5 x 5
//                             Sobel across the stripe (cv::Sobel, dy), per
//                             column the strongest rising and falling edge,
//                             each refined by a parabola, the centre halfway;
//                             then the same triangulation, segmentation and
//                             seam as baseline_opencv
//   floor_sum/512x256         one pass that reads every pixel (sum); the
//                             faster of a hand-vectorised loop and cv::sum
//   stage/<stage>/512x256     each stage of the pipeline alone (extraction per
//                             method, triangulation, segmentation, seam)
// The single frame: a butt joint (0.2 mm gap, 0.05 mm mismatch) with read
// noise, 8-bit, from the exact sensor model (tests/vision/synthetic.hpp).
// After these, the cycling runner: kCycleFrames distinct rendered frames
// (tests/vision/synthetic.hpp random scenes: every joint, clean, noisy and
// hard), rendered once up front, processed one after the other as a camera
// delivers them, every frame timed on its own; it prints median and p99 per
// frame for the pipeline and both baselines on the same frames, and the
// ratios, then the table of the single-frame medians.
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "cycle_frames.hpp"
#include "seamtrack/sim/render.hpp"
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

  // Stripe centres, full-frame (column, row): per column the brightest
  // pixel and the centroid of +-5 rows around it.
  static void extract_centroid(const cv::Mat& img, const Roi& roi, std::vector<cv::Point2f>& px) {
    px.clear();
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
  }

  // Triangulation (cv::undistortPoints, ray-plane intersection per point),
  // split-and-fit segmentation (cv::fitLine) and the butt seam (the largest
  // gap between consecutive points) of the stripe centres px.
  double downstream(const std::vector<cv::Point2f>& px) const {
    if (px.empty()) return 0.0;
    std::vector<cv::Point2f> und;
    cv::undistortPoints(px, und, K, dist);
    std::vector<cv::Point2f> prof;
    prof.reserve(und.size());
    const cv::Matx33d R(R_S_K);
    for (const auto& q : und) {
      const cv::Vec3d d = R * cv::Vec3d(q.x, q.y, 1.0);
      const double s = -c_S[0] / d[0];  // plane x_S = 0
      prof.emplace_back(static_cast<float>(c_S[1] + s * d[1]),
                        static_cast<float>(c_S[2] + s * d[2]));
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

  double run(const cv::Mat& img, const Roi& roi) const {
    std::vector<cv::Point2f> px;
    extract_centroid(img, roi, px);
    return downstream(px);
  }
};

// ---- the Sobel edge-pair baseline (the usual open-source extractor) ----
// A 5 x 5 Sobel across the stripe (cv::Sobel, d/drow, CV_16S), then per
// column the strongest rising and the strongest falling edge, each refined
// by a parabola through its three samples, the centre halfway between them.
// The per-column maxima are taken row by row (the image's memory order);
// the buffers are kept between frames.
class SobelBaseline {
 public:
  // Edges weaker than this are no stripe: a 5 x 5 Sobel answers a step of h
  // grey levels with 48 h; 25 DN is the naive baseline's threshold.
  static constexpr int kMinEdge = 48 * 25;

  void extract(const cv::Mat& img, const Roi& roi, std::vector<cv::Point2f>& px) {
    cv::Sobel(img, dy_, CV_16S, 0, 1, 5);
    const int w = img.cols;
    rise_.assign(static_cast<std::size_t>(w), 0);
    fall_.assign(static_cast<std::size_t>(w), 0);
    rise_row_.assign(static_cast<std::size_t>(w), -1);
    fall_row_.assign(static_cast<std::size_t>(w), -1);
    for (int r = 0; r < dy_.rows; ++r) {
      const std::int16_t* d = dy_.ptr<std::int16_t>(r);
      for (int c = 0; c < w; ++c) {
        const auto uc = static_cast<std::size_t>(c);
        if (d[c] > rise_[uc]) {
          rise_[uc] = d[c];
          rise_row_[uc] = r;
        }
        if (d[c] < fall_[uc]) {
          fall_[uc] = d[c];
          fall_row_[uc] = r;
        }
      }
    }
    px.clear();
    for (int c = 0; c < w; ++c) {
      const auto uc = static_cast<std::size_t>(c);
      const int a = rise_row_[uc], b = fall_row_[uc];
      if (a < 0 || b < 0 || b <= a || rise_[uc] < kMinEdge || -fall_[uc] < kMinEdge) continue;
      const double centre = 0.5 * (vertex(c, a) + vertex(c, b));
      px.emplace_back(static_cast<float>(roi.x + c), static_cast<float>(roi.y + centre));
    }
  }

 private:
  // The parabola's vertex through rows r - 1, r, r + 1 of column c of dy.
  double vertex(int c, int r) const {
    if (r <= 0 || r + 1 >= dy_.rows) return r;
    const double y0 = dy_.at<std::int16_t>(r - 1, c), y1 = dy_.at<std::int16_t>(r, c),
                 y2 = dy_.at<std::int16_t>(r + 1, c);
    const double den = y0 - 2.0 * y1 + y2;
    return den == 0.0 ? r : r + 0.5 * (y0 - y2) / den;
  }

  cv::Mat dy_;
  std::vector<std::int16_t> rise_, fall_;
  std::vector<int> rise_row_, fall_row_;
};

void bm_baseline(benchmark::State& state) {
  const Baseline b;
  const cv::Mat& img = full_frame();
  for (auto _ : state) {
    double y = b.run(img, Roi{0, 0, 512, 256});
    benchmark::DoNotOptimize(y);
  }
}

void bm_baseline_sobel(benchmark::State& state) {
  const Baseline b;
  SobelBaseline sobel;
  const cv::Mat& img = full_frame();
  const Roi roi{0, 0, 512, 256};
  std::vector<cv::Point2f> px;
  for (auto _ : state) {
    sobel.extract(img, roi, px);
    double y = b.downstream(px);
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
  benchmark::RegisterBenchmark("baseline_sobel/512x256", bm_baseline_sobel)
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
  const double sobel = get("baseline_sobel/512x256");
  const double floor =
      std::min(get("floor_sum_vectorised/512x256"), get("floor_sum_cvsum/512x256"));
  std::printf("\n== one frame repeated: speed figures (median, one core, 8-bit frame) ==\n");
  std::printf("%-34s %12s  %s\n", "figure", "value", "target");
  std::printf("%-34s %10.2f us  <= 50 us\n", "pipeline gaussian 512x256", pipe);
  std::printf("%-34s %10.2f us\n", "naive OpenCV baseline 512x256", base);
  std::printf("%-34s %10.1f x   >= 20 x (one frame), >= 30 x (frames cycling)\n",
              "baseline / pipeline", base / pipe);
  std::printf("%-34s %10.2f us\n", "Sobel edge-pair baseline 512x256", sobel);
  std::printf("%-34s %10.1f x   >= 8 x (frames cycling)\n", "Sobel baseline / pipeline",
              sobel / pipe);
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

// ---- frames as a camera delivers them ----
// kCycleFramesPerCase frames per joint and set (4 x 3 x 9 = 108 distinct
// frames): the accuracy suites' random scenes (butt joints alternate between
// tilted butt joints and pure steps), seed kCycleSeed, rendered once up
// front and put in a fixed shuffled order (joint and set change from frame to
// frame). Each round processes every frame once, one after the other; the
// methods take turns round by round, so a change of the machine's load hits
// them alike. Every frame is timed on its own: CPU time of the thread
// (CLOCK_THREAD_CPUTIME_ID; the figure on a shared machine) and wall clock.
constexpr int kCycleRounds = 20;          // pipeline rounds (SEAMTRACK_BENCH_CYCLE_ROUNDS)
constexpr int kBaselineRoundDivisor = 4;  // the baselines (40 x slower) run every 4th round
constexpr int kRepeatEach = 15;           // "each frame repeated": runs per frame

using bench::CycleFrame;
using bench::kCycleFramesPerCase;
using bench::kCycleSeed;

std::vector<CycleFrame> cycle_frames() {
  return bench::cycle_frames(sensor(), kCycleSeed, kCycleFramesPerCase, true);
}

double thread_cpu_ns() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e9 + static_cast<double>(ts.tv_nsec);
}
double wall_ns() {
  return static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                 std::chrono::steady_clock::now().time_since_epoch())
                                 .count());
}

struct Samples {
  std::vector<double> cpu_us, wall_us;
  static double pct(std::vector<double> v, double p) {
    if (v.empty()) return std::nan("");
    std::sort(v.begin(), v.end());
    const auto k = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(v.size())));
    return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
  }
};

template <class Fn>
void time_frame(Samples& s, Fn&& fn) {
  const double c0 = thread_cpu_ns(), w0 = wall_ns();
  fn();
  const double w1 = wall_ns(), c1 = thread_cpu_ns();
  s.cpu_us.push_back((c1 - c0) * 1e-3);
  s.wall_us.push_back((w1 - w0) * 1e-3);
}

void run_cycle() {
  const char* env = std::getenv("SEAMTRACK_BENCH_CYCLE_ROUNDS");
  const int rounds = env ? std::atoi(env) : kCycleRounds;
  if (rounds <= 0) return;
  cv::setNumThreads(1);  // the baselines on one thread, like the pipeline
  const std::vector<CycleFrame> frames = cycle_frames();
  // One pipeline per joint over one shared table (as one sensor's daemon
  // would have them), gaussian, the whole sensor image.
  std::vector<std::unique_ptr<Pipeline>> pipes;
  std::shared_ptr<const TriangulationTable> table;
  for (int j = 0; j < kJointTypeCount; ++j) {
    PipelineConfig cfg;
    cfg.sensor = sensor();
    cfg.stripe.method = StripeMethod::kGaussian;
    cfg.seam.joint = static_cast<JointType>(j);
    pipes.push_back(table ? std::make_unique<Pipeline>(cfg, table)
                          : std::make_unique<Pipeline>(cfg));
    if (!table) table = pipes.back()->shared_table();
  }
  StripeParams sp;
  sp.method = StripeMethod::kGaussian;
  StripeExtractor extractor(sp, 512, 256);
  StripeColumns columns(512);
  const Baseline naive;
  SobelBaseline sobel;
  std::vector<cv::Point2f> px;
  px.reserve(512);
  // kPipeWarm: the pipeline on an image read just before (untimed): what
  // the frame's own cache misses cost, as against the pipeline's state.
  // kPipeByJoint: the same frames grouped by joint (27 distinct frames of
  // one joint type in a row, as one sensor on one seam sees them): one
  // pipeline's state instead of four taking turns.
  enum { kPipe, kNaive, kSobel, kSobelExtract, kPipeExtract, kPipeWarm, kPipeByJoint, kMethods };
  const char* names[kMethods] = {"pipeline gaussian (whole)", "naive OpenCV baseline",
                                 "Sobel edge-pair baseline",  "Sobel extraction alone",
                                 "pipeline extraction alone", "pipeline, image in cache",
                                 "pipeline, grouped by joint"};
  std::vector<const CycleFrame*> by_joint;
  for (int j = 0; j < kJointTypeCount; ++j)
    for (const CycleFrame& f : frames)
      if (static_cast<int>(f.joint) == j) by_joint.push_back(&f);
  Samples s[kMethods];
  int ok = 0;
  double sink = 0.0;
  const auto run = [&](int m, const CycleFrame& f) {
    switch (m) {
      case kPipe: {
        const SeamMeasurement r = pipes[static_cast<std::size_t>(f.joint)]->process(f.image, f.roi);
        sink += r.p_S.y();
        break;
      }
      case kNaive:
        sink += naive.run(f.image, f.roi);
        break;
      case kSobel:
        sobel.extract(f.image, f.roi, px);
        sink += naive.downstream(px);
        break;
      case kSobelExtract:
        sobel.extract(f.image, f.roi, px);
        sink += static_cast<double>(px.size());
        break;
      case kPipeExtract:
        sink += extractor.extract(f.image, f.roi, columns) == FrameError::kNone ? 1.0 : 0.0;
        break;
      case kPipeByJoint:
      case kPipeWarm: {
        const SeamMeasurement r = pipes[static_cast<std::size_t>(f.joint)]->process(f.image, f.roi);
        sink += r.p_S.y();
        break;
      }
    }
  };
  for (const CycleFrame& f : frames)
    ok +=
        pipes[static_cast<std::size_t>(f.joint)]->process(f.image, f.roi).status == SeamStatus::kOk;
  // SEAMTRACK_BENCH_CYCLE_MODE=cycle: only the pipeline cycling; =extract:
  // only the extraction cycling; =repeat: only each frame repeated (for valgrind --tool=callgrind,
  // whose counts are repeatable where a shared machine's timings are not).
  const char* mode_env = std::getenv("SEAMTRACK_BENCH_CYCLE_MODE");
  const std::string mode = mode_env ? mode_env : "";
  if (mode == "cycle") {
    for (int round = 0; round < rounds; ++round)
      for (const CycleFrame& f : frames) run(kPipe, f);
    std::printf("cycle mode: %d x %zu frames (checksum %.3f)\n", rounds, frames.size(), sink);
    return;
  }
  if (mode == "extract") {
    for (int round = 0; round < rounds; ++round)
      for (const CycleFrame& f : frames) run(kPipeExtract, f);
    std::printf("extract mode: %d x %zu frames (checksum %.3f)\n", rounds, frames.size(), sink);
    return;
  }
  if (mode == "repeat") {
    for (const CycleFrame& f : frames)
      for (int k = 0; k < rounds; ++k) run(kPipe, f);
    std::printf("repeat mode: %zu frames x %d (checksum %.3f)\n", frames.size(), rounds, sink);
    return;
  }
  for (int round = 0; round < rounds; ++round) {
    for (int m = 0; m < kMethods; ++m) {
      const bool baseline = m == kNaive || m == kSobel;
      if (baseline && round % kBaselineRoundDivisor != 0) continue;
      if (m == kPipeByJoint) {
        for (const CycleFrame* f : by_joint) time_frame(s[m], [&] { run(m, *f); });
        continue;
      }
      for (const CycleFrame& f : frames) {
        if (m == kPipeWarm) sink += cv::sum(f.image)[0] * 1e-12;  // untimed: the image in cache
        time_frame(s[m], [&] { run(m, f); });
      }
    }
  }
  // The same frames, each repeated (caches and branch predictors warm on
  // it): per frame the median of kRepeatEach runs; and frame 0 alone repeated.
  std::vector<double> each_median;
  Samples one;
  for (const CycleFrame& f : frames) {
    Samples r;
    for (int k = 0; k < kRepeatEach; ++k) time_frame(r, [&] { run(kPipe, f); });
    each_median.push_back(Samples::pct(r.cpu_us, 50));
  }
  for (int k = 0; k < rounds * 10; ++k) time_frame(one, [&] { run(kPipe, frames[0]); });
  // What a timing costs (two clocks, nothing timed).
  Samples empty;
  for (int k = 0; k < 1000; ++k) time_frame(empty, [] {});

  std::printf("\n== frames cycling as a camera delivers them: per-frame time ==\n");
  std::printf(
      "%zu distinct frames (4 joints x clean/noisy/hard x %d, seed %llu; pipeline ok on %d), "
      "512x256 8-bit, one after the other; %d rounds (baselines every %dth); per-frame time, "
      "us (a timing itself costs %.2f us CPU)\n",
      frames.size(), kCycleFramesPerCase, static_cast<unsigned long long>(kCycleSeed), ok, rounds,
      kBaselineRoundDivisor, Samples::pct(empty.cpu_us, 50));
  std::printf("%-28s %9s %9s %9s %9s   %9s %9s  (frames)\n", "method", "cpu p50", "cpu p90",
              "cpu p99", "cpu max", "wall p50", "wall p99");
  for (int m = 0; m < kMethods; ++m) {
    std::printf("%-28s %9.2f %9.2f %9.2f %9.2f   %9.2f %9.2f  (%zu)\n", names[m],
                Samples::pct(s[m].cpu_us, 50), Samples::pct(s[m].cpu_us, 90),
                Samples::pct(s[m].cpu_us, 99), Samples::pct(s[m].cpu_us, 100),
                Samples::pct(s[m].wall_us, 50), Samples::pct(s[m].wall_us, 99), s[m].cpu_us.size());
  }
  const double p50 = Samples::pct(s[kPipe].cpu_us, 50), p99 = Samples::pct(s[kPipe].cpu_us, 99);
  std::printf("%-44s %8.2f us   <= 25 us\n", "pipeline median per frame (CPU)", p50);
  std::printf("%-44s %8.2f      <= 2\n", "pipeline p99 / median (CPU)", p99 / p50);
  std::printf("%-44s %8.1f x    >= 30 x\n", "naive OpenCV baseline / pipeline (medians)",
              Samples::pct(s[kNaive].cpu_us, 50) / p50);
  std::printf("%-44s %8.1f x    >= 8 x\n", "Sobel edge-pair baseline / pipeline (medians)",
              Samples::pct(s[kSobel].cpu_us, 50) / p50);
  std::printf("%-44s %8.1f x\n", "Sobel extraction / pipeline extraction",
              Samples::pct(s[kSobelExtract].cpu_us, 50) / Samples::pct(s[kPipeExtract].cpu_us, 50));
  std::printf("%-44s %8.2f us (p99 %.2f)\n", "pipeline, frame 0 alone repeated (CPU)",
              Samples::pct(one.cpu_us, 50), Samples::pct(one.cpu_us, 99));
  std::printf("%-44s %8.2f us (p90 %.2f, max %.2f)\n", "pipeline, each frame repeated: median of",
              Samples::pct(each_median, 50), Samples::pct(each_median, 90),
              Samples::pct(each_median, 100));
  std::printf("(checksum %.3f)\n", sink);
}

}  // namespace
}  // namespace seamtrack::vision

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  seamtrack::vision::register_all();
  seamtrack::vision::TableReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  seamtrack::vision::run_cycle();
  std::printf("\n-- wall-clock medians --");
  seamtrack::vision::print_table(reporter.median_us);
  std::printf(
      "\n-- CPU-time medians (equal to wall clock on an idle core; use these on a shared machine) "
      "--");
  seamtrack::vision::print_table(reporter.median_cpu_us);
  benchmark::Shutdown();
  return 0;
}
