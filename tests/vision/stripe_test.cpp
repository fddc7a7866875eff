// Stripe extraction on synthetic Gaussian stripes with known centres.
#include "seamtrack/vision/stripe.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <utility>

#include "synthetic.hpp"

namespace seamtrack::vision {
namespace {

using test::stripe_image;
using test::StripeSpec;

constexpr double kNoiseFreeTolPx = 0.02;  // max error, noise-free, Gaussian and Steger
constexpr double kNoisyRmsTolPx = 0.05;   // the noisy-image target (README, "Measured figures")
constexpr double kCentroidTolPx = 0.06;   // centroid, noise-free (window truncation)
constexpr double kSaturatedTolPx = 0.05;  // flat saturated tops, Gaussian
constexpr double kSaturatedStegerTolPx =
    0.07;                              // Steger keeps a known bias on clipped tops (README)
constexpr double kWidthTolRel = 0.10;  // FWHM estimate, relative

std::vector<std::optional<double>> wavy_centres(int w, double base, double amp, double period) {
  std::vector<std::optional<double>> c(static_cast<std::size_t>(w));
  for (int i = 0; i < w; ++i)
    c[static_cast<std::size_t>(i)] = base + amp * std::sin(2.0 * M_PI * i / period) + 0.37 * i / w;
  return c;
}

struct Errors {
  double rms = 0.0, max = 0.0;
  int valid = 0, missing = 0;
};

Errors compare(const StripeColumns& out, const std::vector<std::optional<double>>& truth,
               int roi_y) {
  Errors e;
  double s2 = 0.0;
  for (int i = 0; i < out.count; ++i) {
    const auto& t = truth[static_cast<std::size_t>(i)];
    if (!t) continue;
    if (!out.valid[static_cast<std::size_t>(i)]) {
      ++e.missing;
      continue;
    }
    const double d = out.row_px[static_cast<std::size_t>(i)] - (*t + roi_y);
    s2 += d * d;
    e.max = std::max(e.max, std::abs(d));
    ++e.valid;
  }
  e.rms = e.valid ? std::sqrt(s2 / e.valid) : 0.0;
  return e;
}

class MethodTest : public ::testing::TestWithParam<StripeMethod> {};

TEST_P(MethodTest, NoiseFreeCentresAreExactToAFewHundredthsOfAPixel) {
  const int w = 512, h = 256;
  const auto centres = wavy_centres(w, 120.0, 40.0, 173.0);
  StripeParams p;
  p.method = GetParam();
  StripeExtractor ex(p, w, h);
  StripeColumns out(w);
  for (int type : {CV_8UC1, CV_16UC1}) {
    StripeSpec spec;
    spec.type = type;
    if (type == CV_16UC1) {
      spec.full_scale = 4095.0;
      spec.peak = 3000.0;
      spec.background = 100.0;
    }
    StripeParams p16 = p;
    p16.full_scale_16 = 4095.0;
    StripeExtractor ex16(p16, w, h);
    const cv::Mat img = stripe_image(w, h, centres, spec);
    const Roi roi{0, 0, w, h};
    ASSERT_EQ((type == CV_8UC1 ? ex : ex16).extract(img, roi, out), FrameError::kNone);
    const Errors e = compare(out, centres, 0);
    std::printf("[stripe] %s %s noise-free: rms %.4f px max %.4f px valid %d missing %d\n",
                std::string(to_string(p.method)).c_str(), type == CV_8UC1 ? "8-bit" : "16-bit",
                e.rms, e.max, e.valid, e.missing);
    EXPECT_EQ(e.missing, 0);
    EXPECT_LT(e.max, p.method == StripeMethod::kCentroid ? kCentroidTolPx : kNoiseFreeTolPx);
    // Width: FWHM of the pixel-integrated Gaussian ~ 2.355 * sqrt(sigma^2 + 1/12).
    const double fwhm = 2.35482 * std::sqrt(1.3 * 1.3 + 1.0 / 12.0);
    double wsum = 0.0;
    for (int i = 0; i < w; ++i) wsum += out.width_px[static_cast<std::size_t>(i)];
    EXPECT_NEAR(wsum / w, fwhm, kWidthTolRel * fwhm);
  }
}

TEST_P(MethodTest, NoisyCentresMeetTheTarget) {
  if (GetParam() == StripeMethod::kCentroid)
    GTEST_SKIP() << "the 0.05 px target is for Gaussian and Steger";
  const int w = 512, h = 256;
  const auto centres = wavy_centres(w, 100.0, 30.0, 211.0);
  StripeSpec spec;
  spec.noise = 2.0;  // DN rms at a 190 DN peak
  spec.seed = 7;
  StripeParams p;
  p.method = GetParam();
  StripeExtractor ex(p, w, h);
  StripeColumns out(w);
  const cv::Mat img = stripe_image(w, h, centres, spec);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, w, h}, out), FrameError::kNone);
  const Errors e = compare(out, centres, 0);
  std::printf("[stripe] %s noisy (2 DN): rms %.4f px max %.4f px\n",
              std::string(to_string(p.method)).c_str(), e.rms, e.max);
  EXPECT_EQ(e.missing, 0);
  EXPECT_LT(e.rms, kNoisyRmsTolPx);
  EXPECT_LT(e.max, 0.5);
}

TEST_P(MethodTest, SaturatedFlatTopsKeepTheCentre) {
  const int w = 256, h = 128;
  const auto centres = wavy_centres(w, 60.0, 10.0, 97.0);
  StripeSpec spec;
  spec.peak = 600.0;  // clips at 255 over ~3 rows
  spec.sigma_px = 1.6;
  StripeParams p;
  p.method = GetParam();
  p.max_width_px = 14.0;
  StripeExtractor ex(p, w, h);
  StripeColumns out(w);
  const cv::Mat img = stripe_image(w, h, centres, spec);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, w, h}, out), FrameError::kNone);
  const Errors e = compare(out, centres, 0);
  std::printf("[stripe] %s saturated: rms %.4f px max %.4f px\n",
              std::string(to_string(p.method)).c_str(), e.rms, e.max);
  EXPECT_EQ(e.missing, 0);
  EXPECT_LT(e.rms, p.method == StripeMethod::kCentroid ? kCentroidTolPx
                   : p.method == StripeMethod::kSteger ? kSaturatedStegerTolPx
                                                       : kSaturatedTolPx);
}

INSTANTIATE_TEST_SUITE_P(AllMethods, MethodTest,
                         ::testing::Values(StripeMethod::kCentroid, StripeMethod::kGaussian,
                                           StripeMethod::kSteger),
                         [](const ::testing::TestParamInfo<StripeMethod>& pinfo) {
                           return std::string(to_string(pinfo.param));
                         });

TEST(Stripe, RowsAndColumnsAreFullFrameForAnRoi) {
  const Roi roi{100, 60, 200, 64};
  std::vector<std::optional<double>> centres(static_cast<std::size_t>(roi.width), 30.25);
  const cv::Mat img = stripe_image(roi.width, roi.height, centres, StripeSpec{});
  StripeExtractor ex(StripeParams{}, 512, 256);
  StripeColumns out(512);
  ASSERT_EQ(ex.extract(img, roi, out), FrameError::kNone);
  ASSERT_EQ(out.count, roi.width);
  EXPECT_EQ(out.full_column(0), 100);
  EXPECT_NEAR(out.row_px[10], 90.25, kNoiseFreeTolPx);
}

// A line running off the ROI's last row: where the edge cuts it, its
// centre would be pulled inwards, so those columns are invalid; every
// column kept is exact. With the margin off they are kept, biased.
TEST(Stripe, ALineTheRoiEdgeCutsIsInvalidNotBiased) {
  constexpr int kW = 200, kH = 64;
  constexpr double kSlopePxPerCol = 0.065;  // from row 50 to row 63 over the ROI
  std::vector<std::optional<double>> centres;
  for (int c = 0; c < kW; ++c) centres.emplace_back(50.0 + kSlopePxPerCol * c);
  StripeSpec spec;
  spec.sigma_px = 1.3;  // FWHM 3.06 rows
  const cv::Mat img = stripe_image(kW, kH, centres, spec);
  for (const StripeMethod method : {StripeMethod::kGaussian, StripeMethod::kSteger}) {
    StripeParams params;
    params.method = method;
    StripeExtractor ex(params, kW, kH);
    StripeColumns out(kW);
    ASSERT_EQ(ex.extract(img, Roi{0, 0, kW, kH}, out), FrameError::kNone);
    int kept = 0;
    for (int c = 0; c < kW; ++c) {
      if (!out.valid[static_cast<std::size_t>(c)]) continue;
      ++kept;
      EXPECT_NEAR(out.row_px[static_cast<std::size_t>(c)], *centres[static_cast<std::size_t>(c)],
                  kNoiseFreeTolPx)
          << "column " << c;
      // Within one FWHM of the last row: never kept.
      EXPECT_GE(kH - 1 - *centres[static_cast<std::size_t>(c)], 3.0) << "column " << c;
    }
    EXPECT_GT(kept, kW / 2);
    params.edge_margin_fwhm = 0.0;
    StripeExtractor all(params, kW, kH);
    ASSERT_EQ(all.extract(img, Roi{0, 0, kW, kH}, out), FrameError::kNone);
    double worst = 0.0;
    for (int c = 0; c < kW; ++c)
      if (out.valid[static_cast<std::size_t>(c)])
        worst = std::max(worst, std::abs(out.row_px[static_cast<std::size_t>(c)] -
                                         *centres[static_cast<std::size_t>(c)]));
    EXPECT_GT(worst, 5.0 * kNoiseFreeTolPx) << "the cut line is biased without the margin";
  }
}

// Speckle can make a pixel two rows off the line's centre the brightest of
// its column: Steger looks for the zero crossing that far from it, so the
// column keeps its line (a run of such columns was a 4-column hole that a
// butt joint took for its gap, out of sample).
TEST(Stripe, StegerKeepsAColumnWhoseBrightestPixelIsTwoRowsOff) {
  constexpr int kW = 64, kH = 64;
  constexpr double kCentre = 30.0;
  constexpr double kOffCentreTolPx = 1.0;  // on the line (the raised pixel moves its centre)
  std::vector<std::optional<double>> centres(kW, kCentre);
  StripeSpec spec;
  spec.sigma_px = 1.6;
  cv::Mat img = stripe_image(kW, kH, centres, spec);
  for (int c = 20; c < 24; ++c) img.at<std::uint8_t>(32, c) = 240;  // brighter than the centre
  StripeParams params;
  params.method = StripeMethod::kSteger;
  StripeExtractor ex(params, kW, kH);
  StripeColumns out(kW);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, kW, kH}, out), FrameError::kNone);
  for (int c = 20; c < 24; ++c) {
    ASSERT_TRUE(out.valid[static_cast<std::size_t>(c)]) << "column " << c;
    EXPECT_NEAR(out.row_px[static_cast<std::size_t>(c)], kCentre, kOffCentreTolPx) << c;
  }
}

// A column that holds a face's end and, below it, the dimmer smeared stripe
// of the surface beyond (a V root gap's wall seen end-on) shows one wide,
// skewed line. Its centre is the light-weighted row (the ground truth's
// definition); Steger at the fixed small scale finds the mode instead. The
// skewed columns here carry the pixels of testdata
// images/v_groove_clean/002.png column 201 (rows 129..145), which was 0.51 px
// off its true row at the fixed scale; at the line's own scale the row is
// within kSkewedTolPx of the pixels' light-weighted row.
TEST(Stripe, StegerTakesTheCentreOfAWideSkewedLine) {
  constexpr int kW = 64, kH = 64;
  constexpr int kTop = 23;  // row of the first pixel below
  constexpr std::uint8_t kSkewed[] = {6,  10, 14, 21, 29, 38, 46, 51, 51,
                                      48, 42, 35, 28, 22, 17, 12, 9};
  constexpr double kFaceRow = 30.0, kFaceSigma = 2.6, kFacePeak = 86.0;
  constexpr double kSkewedTolPx = 0.30;  // 0.25 measured; 0.38 at the fixed scale
  constexpr int kC0 = 28, kC1 = 36;      // the skewed columns
  cv::Mat img(kH, kW, CV_8UC1, cv::Scalar(0));
  for (int c = 0; c < kW; ++c) {
    for (int r = 0; r < kH; ++r) {
      const double d = (r - kFaceRow) / kFaceSigma;
      img.at<std::uint8_t>(r, c) =
          cv::saturate_cast<std::uint8_t>(kFacePeak * std::exp(-0.5 * d * d));
    }
    if (c < kC0 || c > kC1) continue;
    for (int r = 0; r < kH; ++r) img.at<std::uint8_t>(r, c) = 0;
    for (std::size_t k = 0; k < std::size(kSkewed); ++k)
      img.at<std::uint8_t>(kTop + static_cast<int>(k), c) = kSkewed[k];
  }
  double s0 = 0.0, s1 = 0.0;
  for (std::size_t k = 0; k < std::size(kSkewed); ++k) {
    s0 += kSkewed[k];
    s1 += kSkewed[k] * static_cast<double>(kTop + static_cast<int>(k));
  }
  const double centre = s1 / s0;
  StripeParams params;
  params.method = StripeMethod::kSteger;
  StripeExtractor ex(params, kW, kH);
  StripeColumns out(kW);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, kW, kH}, out), FrameError::kNone);
  for (int c = kC0; c <= kC1; ++c) {
    const auto i = static_cast<std::size_t>(c);
    ASSERT_TRUE(out.valid[i]) << "column " << c;
    EXPECT_NEAR(out.row_px[i], centre, kSkewedTolPx) << "column " << c;
  }
  // The plain line's columns keep the fixed scale's row.
  EXPECT_NEAR(out.row_px[10], kFaceRow, kNoiseFreeTolPx);
}

TEST(Stripe, ChoosesTheContinuousLineOverABrighterShortReflection) {
  const int w = 300, h = 128;
  std::vector<std::optional<double>> line(static_cast<std::size_t>(w), 50.0),
      ghost(static_cast<std::size_t>(w));
  for (int i = 140; i < 152; ++i)
    ghost[static_cast<std::size_t>(i)] = 90.0;  // 12 columns, brighter
  StripeSpec spec;
  spec.peak = 120.0;
  cv::Mat img = stripe_image(w, h, line, spec);
  test::add_stripe(img, ghost, 1.3, 200.0, 255.0);
  StripeExtractor ex(StripeParams{}, w, h);
  StripeColumns out(w);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, w, h}, out), FrameError::kNone);
  for (int i = 135; i < 157; ++i) {
    ASSERT_TRUE(out.valid[static_cast<std::size_t>(i)]) << i;
    EXPECT_NEAR(out.row_px[static_cast<std::size_t>(i)], 50.0, kNoiseFreeTolPx) << i;
  }
}

TEST(Stripe, RejectsWideSpatterBlobsAndReportsGaps) {
  const int w = 200, h = 128;
  std::vector<std::optional<double>> line(static_cast<std::size_t>(w), 64.0);
  for (int i = 80; i < 100; ++i) line[static_cast<std::size_t>(i)].reset();  // a gap
  cv::Mat img = stripe_image(w, h, line, StripeSpec{});
  // A wide blob in the gap (spatter): sigma 6 px rows -> FWHM 14 px > max.
  std::vector<std::optional<double>> blob(static_cast<std::size_t>(w));
  for (int i = 85; i < 95; ++i) blob[static_cast<std::size_t>(i)] = 40.0;
  test::add_stripe(img, blob, 6.0, 220.0, 255.0);
  StripeExtractor ex(StripeParams{}, w, h);
  StripeColumns out(w);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, w, h}, out), FrameError::kNone);
  for (int i = 80; i < 100; ++i) EXPECT_FALSE(out.valid[static_cast<std::size_t>(i)]) << i;
  EXPECT_TRUE(out.valid[70]);
  EXPECT_TRUE(out.valid[110]);
  EXPECT_EQ(out.valid_count, w - 20);
}

// A face steep in the image (3.3 rows per column, a tilted V-groove face):
// the column's light is spread over a FWHM of about 10 rows, its peak 0.047
// of full scale above the background, below min_contrast (0.06) and, with the
// background, below min_peak (0.10). Its integrated light is that of a flat
// line of 0.16 contrast: it is found. A narrow line as dim is not.
TEST(Stripe, FindsASteepFaceOnItsIntegratedLightNotANarrowDimLine) {
  const int w = 240, h = 160;
  constexpr double kSlope = 3.3;        // rows per column on the face
  constexpr double kFlatSigmaPx = 1.3;  // StripeSpec's line
  // 8-bit rounding of a line only 12 levels high moves the fit by up to 0.1 px
  constexpr double kSpreadTolPx = 0.15;
  const double face_sigma = kFlatSigmaPx * std::sqrt(1.0 + kSlope * kSlope);  // 4.5 rows
  std::vector<std::optional<double>> flat(static_cast<std::size_t>(w)),
      face(static_cast<std::size_t>(w)), dim(static_cast<std::size_t>(w));
  for (int i = 0; i < 100; ++i) flat[static_cast<std::size_t>(i)] = 20.0;
  for (int i = 100; i < 130; ++i) face[static_cast<std::size_t>(i)] = 20.0 + kSlope * (i - 99);
  for (int i = 130; i < 180; ++i) flat[static_cast<std::size_t>(i)] = 20.0 + kSlope * 31.0;
  for (int i = 190; i < 230; ++i) dim[static_cast<std::size_t>(i)] = 60.0;
  StripeSpec spec;
  spec.peak = 60.0;  // a plate's line of 0.2 full scale: the face holds 0.8 of its light
  cv::Mat img = stripe_image(w, h, flat, spec);
  const double dim_peak = 12.0;  // 0.047 of full scale above the background
  test::add_stripe(img, face, face_sigma, dim_peak, 255.0);
  test::add_stripe(img, dim, kFlatSigmaPx, dim_peak, 255.0);
  StripeParams params;
  params.spread_lines = true;
  params.spread_floor = 0.5;  // below the thresholds: the floor halves them
  StripeExtractor ex(params, w, h);
  StripeColumns out(w);
  ASSERT_EQ(ex.extract(img, Roi{0, 0, w, h}, out), FrameError::kNone);
  for (int i = 101; i < 129; ++i) {
    ASSERT_TRUE(out.valid[static_cast<std::size_t>(i)]) << i;
    EXPECT_NEAR(out.row_px[static_cast<std::size_t>(i)], *face[static_cast<std::size_t>(i)],
                kSpreadTolPx)
        << i;
    EXPECT_LT(out.peak[static_cast<std::size_t>(i)], 0.06 * 255.0) << i;
  }
  for (int i = 190; i < 230; ++i) EXPECT_FALSE(out.valid[static_cast<std::size_t>(i)]) << i;
}

// Stripes clipped hard (peak 2-4 times full scale, broad: the top is a
// plateau of 4-10 rows), drawn at random from documented ranges with a fixed
// seed (in sample) and another one (held out; SEAMTRACK_VISION_SEED picks
// it). The Gaussian method fits such columns as censored data; it must be at
// least as good as Steger there, and better than the flanks-only fit.
struct ClippedFigures {
  double rms = 0.0;
  int used = 0, columns = 0;
};
ClippedFigures clipped_rms(const StripeParams& params, unsigned seed, double sigma_lo,
                           double sigma_hi) {
  // The ranges (uniform): sigma of the line (sigma_lo..sigma_hi), its peak
  // as a multiple of full scale, the row and the waviness of the line.
  constexpr double kPeakLo = 2.0, kPeakHi = 4.0;
  constexpr double kNoiseDn = 2.0;  // read noise, DN rms
  constexpr int kFrames = 12;
  constexpr double kWithinPx = 2.0;  // the figure: rms of the errors within 2 px
  const int w = 256, h = 160;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto draw = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  StripeExtractor ex(params, w, h);
  StripeColumns out(w);
  ClippedFigures f;
  double s2 = 0.0;
  for (int frame = 0; frame < kFrames; ++frame) {
    StripeSpec spec;
    spec.sigma_px = draw(sigma_lo, sigma_hi);
    spec.peak = draw(kPeakLo, kPeakHi) * spec.full_scale;
    spec.noise = kNoiseDn;
    spec.seed = static_cast<unsigned>(rng());
    const double base = draw(40.0, 120.0), amp = draw(2.0, 15.0), period = draw(60.0, 250.0),
                 slope = draw(-0.05, 0.05);
    std::vector<std::optional<double>> c(static_cast<std::size_t>(w));
    for (int i = 0; i < w; ++i)
      c[static_cast<std::size_t>(i)] = base + amp * std::sin(2.0 * M_PI * i / period) + slope * i;
    const cv::Mat img = stripe_image(w, h, c, spec);
    EXPECT_EQ(ex.extract(img, Roi{0, 0, w, h}, out), FrameError::kNone);
    for (int i = 0; i < w; ++i) {
      ++f.columns;
      if (!out.valid[static_cast<std::size_t>(i)]) continue;
      const double d = out.row_px[static_cast<std::size_t>(i)] - *c[static_cast<std::size_t>(i)];
      if (std::abs(d) > kWithinPx) continue;
      s2 += d * d;
      ++f.used;
    }
  }
  f.rms = f.used ? std::sqrt(s2 / f.used) : 0.0;
  return f;
}

TEST(Stripe, GaussianFitsClippedColumnsAsCensoredDataAtLeastAsWellAsSteger) {
  constexpr unsigned kInSampleSeed = 31;
  const char* env = std::getenv("SEAMTRACK_VISION_SEED");
  const unsigned held_out = env ? static_cast<unsigned>(std::strtoul(env, nullptr, 10)) : 32;
  // Every column is found and within 2 px (the line is bright and alone).
  constexpr double kMinUsedFraction = 0.99;
  // The censored fit on 2 DN noise: 8-bit rounding and noise on the flanks.
  constexpr double kCensoredRmsTolPx = 0.05;
  StripeParams gauss, flanks, steger;
  gauss.censored_fit = true;
  flanks.censored_fit = false;
  steger.method = StripeMethod::kSteger;
  // Broad lines (sigma 1.4-2.4 px: a plateau of 4-10 rows) and narrow ones
  // (0.8-1.4 px: one or two unsaturated pixels a flank).
  struct Range {
    const char* name;
    double lo, hi;
  };
  for (const Range& range : {Range{"broad", 1.4, 2.4}, Range{"narrow", 0.8, 1.4}})
    for (const unsigned seed : {kInSampleSeed, held_out}) {
      const ClippedFigures g = clipped_rms(gauss, seed, range.lo, range.hi),
                           fl = clipped_rms(flanks, seed, range.lo, range.hi),
                           st = clipped_rms(steger, seed, range.lo, range.hi);
      std::printf(
          "[stripe-clipped] %s sigma %.1f-%.1f px, peak 2-4 x full scale, %s (seed %u): rms within "
          "2 px: gaussian censored %.4f px (%d/%d), gaussian flanks only %.4f px (%d/%d), steger "
          "%.4f px (%d/%d)\n",
          range.name, range.lo, range.hi, seed == kInSampleSeed ? "in sample" : "held out", seed,
          g.rms, g.used, g.columns, fl.rms, fl.used, fl.columns, st.rms, st.used, st.columns);
      EXPECT_GE(g.used, kMinUsedFraction * g.columns);
      EXPECT_LE(g.rms, st.rms);
      EXPECT_LE(g.rms, fl.rms);
      EXPECT_LT(g.rms, kCensoredRmsTolPx);
    }
}

// A plate edge: the line steps by 40 rows between two columns (a lap or
// butt joint). The continuity DP alone left the first column after the step
// empty (cheaper than paying the capped jump), losing the plate edge's last
// column; both columns at the step must be measured.
TEST(Stripe, KeepsBothColumnsAtARowStep) {
  const int w = 200, h = 128;
  constexpr int kStep = 100;  // first column of the lower plate
  std::vector<std::optional<double>> line(static_cast<std::size_t>(w));
  for (int i = 0; i < w; ++i) line[static_cast<std::size_t>(i)] = i < kStep ? 40.3 : 80.6;
  const cv::Mat img = stripe_image(w, h, line, StripeSpec{});
  for (const bool fill : {true, false}) {
    StripeParams params;
    params.fill_step_holes = fill;
    StripeExtractor ex(params, w, h);
    StripeColumns out(w);
    ASSERT_EQ(ex.extract(img, Roi{0, 0, w, h}, out), FrameError::kNone);
    if (!fill) {
      // What the DP alone does (guards that this test sees the case).
      EXPECT_EQ(out.valid_count, w - 1);
      continue;
    }
    EXPECT_EQ(out.valid_count, w);
    for (int i = kStep - 1; i <= kStep; ++i) {
      ASSERT_TRUE(out.valid[static_cast<std::size_t>(i)]) << i;
      EXPECT_NEAR(out.row_px[static_cast<std::size_t>(i)], *line[static_cast<std::size_t>(i)],
                  kNoiseFreeTolPx)
          << i;
    }
  }
}

TEST(Stripe, SimdAndScalarCandidatePassesAreIdentical) {
  for (int type : {CV_8UC1, CV_16UC1}) {
    for (int w : {512, 131, 7}) {
      cv::Mat img(37, w, type);
      cv::randu(img, 0, type == CV_8UC1 ? 256 : 65536);
      const int bands = (37 + 7) / 8;
      std::vector<std::uint16_t> a(static_cast<std::size_t>(bands * w)), b(a.size());
      column_band_max(img, 8, a.data(), true);
      column_band_max(img, 8, b.data(), false);
      EXPECT_EQ(a, b) << "type " << type << " width " << w;
      // And both are the true band maxima.
      for (int c = 0; c < w; c += 13) {
        double mx = 0.0;
        cv::minMaxLoc(img(cv::Rect(c, 32, 1, 5)), nullptr, &mx);
        EXPECT_EQ(a[static_cast<std::size_t>(4 * w + c)], static_cast<std::uint16_t>(mx));
      }
    }
  }
}

TEST(Stripe, BadInputIsReportedNotThrown) {
  StripeExtractor ex(StripeParams{}, 64, 32);
  StripeColumns out(64);
  EXPECT_EQ(ex.extract(cv::Mat(32, 64, CV_32F, cv::Scalar(0)), Roi{0, 0, 64, 32}, out),
            FrameError::kBadType);
  EXPECT_EQ(ex.extract(cv::Mat(32, 64, CV_8UC3, cv::Scalar(0)), Roi{0, 0, 64, 32}, out),
            FrameError::kBadType);
  EXPECT_EQ(ex.extract(cv::Mat(32, 60, CV_8UC1, cv::Scalar(0)), Roi{0, 0, 64, 32}, out),
            FrameError::kSizeMismatch);
  EXPECT_EQ(ex.extract(cv::Mat(32, 80, CV_8UC1, cv::Scalar(0)), Roi{0, 0, 80, 32}, out),
            FrameError::kRoiTooLarge);
  EXPECT_EQ(ex.extract(cv::Mat(32, 64, CV_8UC1, cv::Scalar(0)), Roi{0, 0, 64, 32}, out),
            FrameError::kNone);
  EXPECT_EQ(out.valid_count, 0);
}

TEST(Stripe, InvalidParametersAreRefusedWithTheFieldName) {
  StripeParams p;
  p.window_half_px = 1;
  EXPECT_NE(p.validate().find("window_half_px"), std::string::npos);
  EXPECT_THROW(StripeExtractor(p, 10, 10), std::invalid_argument);
  EXPECT_EQ(stripe_method_from_string("steger"), StripeMethod::kSteger);
  EXPECT_FALSE(stripe_method_from_string("magic"));
}

}  // namespace
}  // namespace seamtrack::vision

namespace seamtrack::vision {
namespace {

// The whole extraction (band maxima and the vectorised band selection) gives
// identical columns on the SIMD and the scalar path: random images (many
// local maxima per column) and a line with a brighter short reflection, at
// widths that leave a scalar remainder, 8 and 16 bit.
// use_simd switches the vectorised candidate pass (8-bit band maxima up to
// 127 bands, 16-bit ones beyond and for 16-bit images) and the Gaussian fit
// of 4 columns at once against the column-by-column reference: the same
// result to the last bit, on noise, a line with reflections, and a
// saturated line (the fit's plateau fallback), near the image's edge rows.
TEST(Stripe, SimdAndScalarExtractionsAreIdentical) {
  for (int type : {CV_8UC1, CV_16UC1}) {
    for (const cv::Size size :
         {cv::Size(512, 61), cv::Size(131, 61), cv::Size(7, 61), cv::Size(97, 1100)}) {
      const int w = size.width, h = size.height;
      cv::Mat noise(h, w, type);
      cv::randu(noise, 0, type == CV_8UC1 ? 256 : 4096);
      std::vector<std::optional<double>> line(static_cast<std::size_t>(w)),
          reflection(static_cast<std::size_t>(w)), edge(static_cast<std::size_t>(w));
      for (int c = 0; c < w; ++c) {
        line[static_cast<std::size_t>(c)] = 20.0 + 0.13 * c - 0.0004 * c * c;
        if (c % 50 < 9) reflection[static_cast<std::size_t>(c)] = 45.0 - 0.05 * c;
        edge[static_cast<std::size_t>(c)] = c % 2 ? 1.2 : h - 2.3;  // fit windows past the edge
      }
      StripeSpec spec;
      spec.type = type;
      spec.full_scale = type == CV_8UC1 ? 255.0 : 4095.0;
      spec.peak = 0.6 * spec.full_scale;
      spec.noise = 0.01 * spec.full_scale;
      cv::Mat lined = stripe_image(w, h, line, spec);
      test::add_stripe(lined, reflection, 1.1, 0.8 * spec.full_scale, spec.full_scale);
      StripeSpec clipped = spec;
      clipped.peak = 1.8 * spec.full_scale;
      const cv::Mat saturated = stripe_image(w, h, line, clipped);
      const cv::Mat at_edge = stripe_image(w, h, edge, spec);
      for (const cv::Mat* img :
           {&std::as_const(noise), &std::as_const(lined), &saturated, &at_edge}) {
        StripeColumns a(w), b(w);
        for (int k : {1, 3, 5})
          for (bool censored : {false, true})
            for (bool avx2 : {true, false}) {  // false: the SSE2 path
              StripeParams p;
              p.full_scale_16 = 4095.0;
              p.max_candidates = k;
              p.censored_fit = censored;
              p.use_simd = true;
              p.use_avx2 = avx2;
              StripeExtractor ea(p, w, h);
              p.use_simd = false;
              StripeExtractor eb(p, w, h);
              ASSERT_EQ(ea.extract(*img, Roi{0, 0, w, h}, a), FrameError::kNone);
              ASSERT_EQ(eb.extract(*img, Roi{0, 0, w, h}, b), FrameError::kNone);
              EXPECT_EQ(a.valid, b.valid) << "type " << type << " width " << w << " k " << k;
              EXPECT_EQ(a.row_px, b.row_px) << "type " << type << " width " << w << " k " << k
                                            << " censored " << censored << " avx2 " << avx2;
              EXPECT_EQ(a.width_px, b.width_px);
              EXPECT_EQ(a.peak, b.peak);
            }
        if ((img == &lined || img == &saturated) && w == 512) {
          EXPECT_GT(a.valid_count, w / 2);  // the line is found
        }
        if (img == &saturated) {
          // The censored fit runs here (the comparison above covers it).
          StripeParams p;
          p.full_scale_16 = 4095.0;
          StripeExtractor off(p, w, h);
          p.censored_fit = true;
          StripeExtractor on(p, w, h);
          ASSERT_EQ(off.extract(*img, Roi{0, 0, w, h}, a), FrameError::kNone);
          ASSERT_EQ(on.extract(*img, Roi{0, 0, w, h}, b), FrameError::kNone);
          if (w >= 97) {
            EXPECT_NE(a.row_px, b.row_px) << "type " << type << " width " << w;
          }
        }
      }
    }
  }
}

}  // namespace
}  // namespace seamtrack::vision

namespace seamtrack::vision {
namespace {

// The candidate pass of 8 columns at once (gathered pixels, where the
// processor has AVX2) and the band selection 32 columns a vector against the
// column-by-column reference (use_simd = false), on what they branch on
// least often: 8-bit noise with bright blocks of 1-12 rows (plateaus that run
// on into the next band, wide lines whose half-maximum walk goes past 4
// rows, blocks on the edge rows), every window_half_px range end and the
// spread-line test, heights that leave a partial last band, and views into
// a larger image whose last columns and rows are its own (the gathers' reads
// at the allocation's end). Every field of every column must be the same.
TEST(Stripe, GatheredCandidatePassMatchesTheReference) {
  constexpr int kImages = 6;
  constexpr int kBlocks = 300;
  constexpr std::uint64_t kSeed = 20;  // fixed: the images are drawn once
  std::mt19937_64 rng(kSeed);
  for (int i = 0; i < kImages; ++i) {
    const int h = i % 2 ? 61 : 256, w = i % 3 ? 512 : 203;
    cv::Mat parent(h + 5, w + 9, CV_8UC1);
    cv::randu(parent, 0, 40 + 40 * i);
    for (int b = 0; b < kBlocks; ++b) {
      const int c = static_cast<int>(rng() % static_cast<std::uint64_t>(parent.cols));
      const int r = static_cast<int>(rng() % static_cast<std::uint64_t>(parent.rows));
      const int rows = 1 + static_cast<int>(rng() % 12), cols = 1 + static_cast<int>(rng() % 40);
      const int value = static_cast<int>(rng() % 256);
      parent(cv::Rect(c, r, std::min(cols, parent.cols - c), std::min(rows, parent.rows - r)))
          .setTo(value);
    }
    // The whole image, and a view at its bottom-right corner (stride > width,
    // the view's last pixel the allocation's last).
    const cv::Mat whole = parent(cv::Rect(0, 0, w, h)).clone();
    const cv::Mat corner = parent(cv::Rect(parent.cols - w, parent.rows - h, w, h));
    for (const cv::Mat* img : {&whole, &corner}) {
      for (int hw : {2, 8, 30})
        for (bool spread : {false, true}) {
          StripeParams p;
          p.window_half_px = hw;
          p.spread_lines = spread;
          p.max_candidates = 1 + i % 4;
          p.use_simd = true;
          StripeExtractor fast(p, w, h);
          p.use_avx2 = false;
          StripeExtractor sse2(p, w, h);
          p.use_simd = false;
          StripeExtractor reference(p, w, h);
          StripeColumns a(w), b(w), c(w);
          ASSERT_EQ(fast.extract(*img, Roi{0, 0, w, h}, a), FrameError::kNone);
          ASSERT_EQ(reference.extract(*img, Roi{0, 0, w, h}, b), FrameError::kNone);
          ASSERT_EQ(sse2.extract(*img, Roi{0, 0, w, h}, c), FrameError::kNone);
          EXPECT_EQ(c.row_px, b.row_px) << "SSE2 path";
          EXPECT_EQ(c.valid, b.valid) << "SSE2 path";
          const std::string what = "image " + std::to_string(i) + " view " +
                                   std::to_string(img == &corner) + " hw " + std::to_string(hw) +
                                   " spread " + std::to_string(spread);
          EXPECT_EQ(a.valid, b.valid) << what;
          EXPECT_EQ(a.cut, b.cut) << what;
          EXPECT_EQ(a.row_px, b.row_px) << what;
          EXPECT_EQ(a.width_px, b.width_px) << what;
          EXPECT_EQ(a.peak, b.peak) << what;
          EXPECT_EQ(a.valid_count, b.valid_count) << what;
          EXPECT_GT(b.valid_count, 0) << what;  // the images hold lines to compare
        }
    }
  }
}

// The gathered pass at the peak threshold (its band pass, band selection and
// candidate tests each compare with it): lines whose peak lies just below,
// at and just above the threshold (26 of 255 at the default min_peak), one
// block of 32 columns each, over a background below it, straddling band
// boundaries, beside blocks without light: the same columns as the
// column-by-column reference.
TEST(Stripe, GatheredPassOnLinesAtThePeakThresholdMatchesTheReference) {
  constexpr int w = 512, h = 256;
  std::mt19937_64 rng(20);
  cv::Mat img(h, w, CV_8UC1);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) img.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(rng() % 10);
  const int peaks[] = {24, 25, 26, 27, 28, 40};
  for (int block = 0; block < w / 32; ++block) {
    if (block % 4 == 3) continue;  // a block without light
    const int peak = peaks[block % 6];
    for (int c = 32 * block; c < 32 * block + 32; ++c) {
      // Rows drifting across band boundaries (8 rows a band).
      const double centre = 40.0 + 9.0 * block + 0.37 * (c % 32);
      // (Its brightest pixel exactly the peak.)
      const long top = std::lround(centre);
      for (int r = 0; r < h; ++r) {
        const double d = r - centre;
        const int v =
            r == top ? peak
                     : static_cast<int>(std::lround(peak * std::exp(-d * d / (2.0 * 1.3 * 1.3))));
        auto& px = img.at<std::uint8_t>(r, c);
        px = static_cast<std::uint8_t>(std::max<int>(px, v));
      }
    }
  }
  StripeParams p;
  p.use_simd = true;
  StripeExtractor fast(p, w, h);
  p.use_simd = false;
  StripeExtractor reference(p, w, h);
  StripeColumns a(w), b(w);
  ASSERT_EQ(fast.extract(img, Roi{0, 0, w, h}, a), FrameError::kNone);
  ASSERT_EQ(reference.extract(img, Roi{0, 0, w, h}, b), FrameError::kNone);
  EXPECT_EQ(a.valid, b.valid);
  EXPECT_EQ(a.row_px, b.row_px);
  EXPECT_EQ(a.width_px, b.width_px);
  EXPECT_EQ(a.peak, b.peak);
  // The lines at and above the threshold are found (their blocks hold
  // lines to compare), those below it are not.
  int at_threshold = 0, below = 0;
  for (int c = 0; c < w; ++c) {
    const int block = c / 32;
    if (block % 4 == 3) continue;
    if (peaks[block % 6] == 26) at_threshold += b.valid[static_cast<std::size_t>(c)];
    if (peaks[block % 6] < 26) below += b.valid[static_cast<std::size_t>(c)];
  }
  EXPECT_GT(at_threshold, 16);
  EXPECT_EQ(below, 0);
}

}  // namespace
}  // namespace seamtrack::vision
