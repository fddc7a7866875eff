// vision_stripe_digest: one line per (image, view, full scale, method, code
// path: scalar, SIMD without AVX2, SIMD with AVX2 where the CPU has it,
// candidates per column) with a 64-bit FNV-1a digest of every
// StripeColumns field's bits. Speed work on the stripe extractor must not
// change what it computes: run this tool from the build before and after a
// change on the same inputs and compare the outputs (diff or cmp).
//
//   vision_stripe_digest IMAGE... [rand:N]
//
// IMAGE: an 8- or 16-bit image file; rand:N adds N synthetic 512 x 256
// images per bit depth (uniform noise plus random bright blocks: many local
// maxima per column, saturated tops, blocks at the edge rows). Each image is
// also run as a 300 x 150 sub-view at (37, 21) (row stride differs from the
// width). 16-bit images run at full scales 1023, 4095 and 65535.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "seamtrack/vision/stripe.hpp"

namespace {

using seamtrack::Roi;
using seamtrack::vision::FrameError;
using seamtrack::vision::StripeColumns;
using seamtrack::vision::StripeExtractor;
using seamtrack::vision::StripeMethod;
using seamtrack::vision::StripeParams;

constexpr int kWidth = 512;
constexpr int kHeight = 256;
constexpr int kBlocks = 300;  // bright blocks per synthetic image

struct Fnv {
  std::uint64_t h = 1469598103934665603ull;
  void add(std::uint32_t v) { h = (h ^ v) * 1099511628211ull; }
  void add(float f) {
    std::uint32_t u = 0;
    std::memcpy(&u, &f, sizeof u);
    add(u);
  }
};

cv::Mat synthetic(int seed, bool sixteen_bit) {
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  cv::Mat img(kHeight, kWidth, sixteen_bit ? CV_16UC1 : CV_8UC1);
  const int top = sixteen_bit ? (seed % 2 ? 4096 : 65536) : 256;
  rng.fill(img, cv::RNG::UNIFORM, 0, top / (1 + seed % 4));
  for (int i = 0; i < kBlocks; ++i) {
    const int c = rng.uniform(0, kWidth), r = rng.uniform(0, kHeight);
    const int rows = rng.uniform(1, 12), value = rng.uniform(0, top);
    for (int rr = r; rr < std::min(kHeight, r + rows); ++rr) {
      const int c_end = std::min(kWidth, c + rng.uniform(1, 40));
      for (int cc = c; cc < c_end; ++cc) {
        if (sixteen_bit)
          img.at<std::uint16_t>(rr, cc) = static_cast<std::uint16_t>(value);
        else
          img.at<std::uint8_t>(rr, cc) = static_cast<std::uint8_t>(value);
      }
    }
  }
  return img;
}

void digest(const std::string& name, const cv::Mat& img) {
  const bool has_view = img.cols >= 64 && img.rows >= 48;
  const cv::Mat views[] = {img, has_view ? img(cv::Rect(37, 21, std::min(300, img.cols - 37),
                                                        std::min(150, img.rows - 21)))
                                         : img};
  for (int v = 0; v < (has_view ? 2 : 1); ++v) {
    const cv::Mat& m = views[v];
    for (const double full_scale : {1023.0, 4095.0, 65535.0}) {
      if (m.depth() == CV_8U && full_scale != 4095.0) continue;  // not used for 8-bit
      for (int method = 0; method < seamtrack::vision::kStripeMethodCount; ++method) {
        for (const int path : {0, 1, 2}) {  // scalar, SIMD (SSE2/NEON), SIMD with AVX2
          for (const int k : {3, 1, 5}) {
            if (k != 3 && static_cast<StripeMethod>(method) != StripeMethod::kGaussian) continue;
            StripeParams p;
            p.method = static_cast<StripeMethod>(method);
            p.use_simd = path > 0;
            p.use_avx2 = path == 2;
            p.max_candidates = k;
            p.full_scale_16 = full_scale;
            StripeExtractor ex(p, kWidth, kHeight);
            StripeColumns out(kWidth);
            const FrameError e = ex.extract(m, Roi{0, 0, m.cols, m.rows}, out);
            Fnv f;
            for (int i = 0; i < out.count; ++i) {
              const auto u = static_cast<std::size_t>(i);
              f.add(static_cast<std::uint32_t>(out.valid[u]));
              f.add(out.row_px[u]);
              f.add(out.peak[u]);
              f.add(out.width_px[u]);
            }
            std::printf("%s view%d fs%.0f %s %s k%d error%d columns%d valid%d %016llx\n",
                        name.c_str(), v, full_scale,
                        std::string(seamtrack::vision::to_string(p.method)).c_str(),
                        path == 0   ? "scalar"
                        : path == 1 ? "simd"
                                    : "avx2",
                        k, static_cast<int>(e), out.count, out.valid_count,
                        static_cast<unsigned long long>(f.h));
          }
        }
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: vision_stripe_digest IMAGE... [rand:N]\n");
    return 2;
  }
  int failed = 0;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg.rfind("rand:", 0) == 0) {
      const int n = std::atoi(arg.c_str() + 5);
      for (int i = 1; i <= n; ++i) {
        digest("rand" + std::to_string(i) + "_8", synthetic(i, false));
        digest("rand" + std::to_string(i) + "_16", synthetic(i, true));
      }
      continue;
    }
    const cv::Mat img = cv::imread(arg, cv::IMREAD_UNCHANGED);
    if (img.empty() || img.channels() != 1) {
      std::fprintf(stderr, "vision_stripe_digest: %s: not a readable single-channel image\n",
                   arg.c_str());
      ++failed;
      continue;
    }
    digest(arg, img);
  }
  return failed > 0 ? 1 : 0;
}
