#include "seamtrack/vision/stripe.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <type_traits>

// The gathered candidate pass (find_candidates_gather): x86-64, GCC or
// Clang, AVX2 chosen at run time; elsewhere the column-by-column pass.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define SEAMTRACK_STRIPE_GATHER 1
#include <immintrin.h>
#define SEAMTRACK_AVX2 __attribute__((target("avx2")))
#else
#define SEAMTRACK_STRIPE_GATHER 0
#endif

namespace seamtrack::vision {

std::string_view to_string(StripeMethod method) {
  switch (method) {
    case StripeMethod::kCentroid:
      return "centroid";
    case StripeMethod::kGaussian:
      return "gaussian";
    case StripeMethod::kSteger:
      return "steger";
  }
  return "unknown";
}

std::optional<StripeMethod> stripe_method_from_string(std::string_view name) {
  for (int i = 0; i < kStripeMethodCount; ++i) {
    const auto m = static_cast<StripeMethod>(i);
    if (to_string(m) == name) return m;
  }
  return std::nullopt;
}

std::string_view to_string(FrameError error) {
  switch (error) {
    case FrameError::kNone:
      return "no error";
    case FrameError::kBadType:
      return "image must be 8-bit or 16-bit single-channel (CV_8UC1 / CV_16UC1)";
    case FrameError::kSizeMismatch:
      return "image size differs from the ROI size";
    case FrameError::kRoiTooLarge:
      return "ROI larger than the largest ROI the pipeline was configured for";
    case FrameError::kRoiOutside:
      return "ROI not inside the sensor image / configured region";
    case FrameError::kBadWindow:
      return "seam search window must be finite with a positive half width (mm)";
  }
  return "unknown error";
}

std::string StripeParams::validate() const {
  auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  if (!in(full_scale_16, 1.0, 65535.0)) return "full_scale_16 must be in 1..65535";
  if (!in(min_peak, 0.0, 1.0)) return "min_peak must be a fraction of full scale in 0..1";
  if (!in(min_contrast, 0.0, 1.0)) return "min_contrast must be a fraction of full scale in 0..1";
  if (!in(saturation, 0.0, 1.0)) return "saturation must be a fraction of full scale in 0..1";
  if (!in(min_width_px, 0.0, 100.0) || !in(max_width_px, min_width_px, 100.0))
    return "min_width_px/max_width_px must satisfy 0 <= min <= max <= 100";
  if (window_half_px < 2 || window_half_px > 30) return "window_half_px must be in 2..30";
  if (!(std::isfinite(edge_margin_fwhm) && edge_margin_fwhm >= 0.0 && edge_margin_fwhm <= 5.0))
    return "edge_margin_fwhm must be in 0..5";
  if (band_rows < 2 || band_rows > 64) return "band_rows must be in 2..64";
  if (max_candidates < 1 || max_candidates > 8) return "max_candidates must be in 1..8";
  if (!in(steger_sigma_px, 0.5, 6.0)) return "steger_sigma_px must be in 0.5..6";
  if (!in(jump_free_px, 0.0, 100.0)) return "jump_free_px must be in 0..100";
  if (!in(jump_cost_per_px, 0.0, 100.0) || !in(jump_cost_max, 0.0, 100.0) ||
      !in(none_cost, 0.0, 100.0))
    return "jump_cost_per_px, jump_cost_max and none_cost must be in 0..100";
  if (!in(spread_ref_fwhm_px, 0.5, 50.0)) return "spread_ref_fwhm_px must be in 0.5..50";
  if (!in(spread_min_ratio, 1.0, 20.0)) return "spread_min_ratio must be in 1..20";
  if (!in(spread_floor, 0.0, 1.0)) return "spread_floor must be in 0..1";
  if (min_run_columns < 1 || min_run_columns > 1000) return "min_run_columns must be in 1..1000";
  if (method == StripeMethod::kSteger &&
      window_half_px < static_cast<int>(std::ceil(3.0 * steger_sigma_px)) + 2)
    return "window_half_px must be at least ceil(3 * steger_sigma_px) + 2 for the Steger method";
  return {};
}

void StripeColumns::reserve(int capacity) {
  const auto n = static_cast<std::size_t>(std::max(capacity, 0));
  row_px.assign(n, 0.0f);
  peak.assign(n, 0.0f);
  width_px.assign(n, 0.0f);
  valid.assign(n, 0);
  cut.assign(n, 0);
}

// ------------------------------------------------------ candidate pass ----
//
// GCC/Clang vector extensions: the same source becomes SSE2 on x86-64 and
// NEON on aarch64; the scalar loop below is the portable reference. Both do
// exact integer maxima, so their results are identical (tested).

namespace {

using U8x16 = std::uint8_t __attribute__((vector_size(16)));
using U16x8 = std::uint16_t __attribute__((vector_size(16)));
using U16x16 = std::uint16_t __attribute__((vector_size(32)));

// The helpers are always inlined: top_bands_wide compiles them (and
// top_bands_k) for AVX2 and its 32-byte vectors, which as arguments or
// results of a function compiled for the baseline would need another ABI
// (GCC's -Wpsabi; no call of that kind remains).
#if defined(__clang__)
#pragma clang diagnostic ignored "-Wunknown-warning-option"
#pragma clang diagnostic ignored "-Wpsabi"
#elif defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif
#define SEAMTRACK_INLINE __attribute__((always_inline)) inline

template <typename V>
SEAMTRACK_INLINE V load(const void* p) {
  V v;
  std::memcpy(&v, p, sizeof(V));
  return v;
}

template <typename V>
SEAMTRACK_INLINE V vmax(V a, V b) {
  return a > b ? a : b;
}

// The maximum over `rows` rows `step` bytes apart, from p (one vector of
// columns). A full band of 8 rows (the default) as a tree of maxima, one
// instruction a row; exact, so any order gives the same result.
template <typename V>
inline V band_vmax(const std::uint8_t* p, std::size_t step, int rows) {
  if (rows == 8) {
    const V m01 = vmax(load<V>(p), load<V>(p + step));
    const V m23 = vmax(load<V>(p + 2 * step), load<V>(p + 3 * step));
    const V m45 = vmax(load<V>(p + 4 * step), load<V>(p + 5 * step));
    const V m67 = vmax(load<V>(p + 6 * step), load<V>(p + 7 * step));
    return vmax(vmax(m01, m23), vmax(m45, m67));
  }
  V acc = load<V>(p);
  for (int r = 1; r < rows; ++r) acc = vmax(acc, load<V>(p + static_cast<std::size_t>(r) * step));
  return acc;
}

// The band passes ask for the next band's rows while they read one: a
// frame as a camera delivers it is not in the cache yet, and a band's
// loads otherwise wait on memory (frames cycling, vision_bench: the
// extraction alone about a tenth faster). A hint: no result depends on it.
struct NextBand {
  const std::uint8_t* row0 = nullptr;  // none after the last band
  std::size_t step = 0;
  int rows = 0;
  NextBand(const cv::Mat& img, int r0, int band_rows) : step(img.step[0]) {
    const int next = r0 + band_rows;
    if (next < img.rows) {
      row0 = img.ptr<std::uint8_t>(next);
      rows = std::min(band_rows, img.rows - next);
    }
  }
  // The cache line `offset` bytes into each of the band's rows.
  void prefetch(std::size_t offset) const {
    for (int i = 0; i < rows; ++i)
      __builtin_prefetch(row0 + static_cast<std::size_t>(i) * step + offset);
  }
};

template <typename T>
void band_max_scalar(const cv::Mat& img, int band_rows, std::uint16_t* out) {
  const int w = img.cols, h = img.rows;
  for (int b = 0, r0 = 0; r0 < h; ++b, r0 += band_rows) {
    const int r1 = std::min(r0 + band_rows, h);
    std::uint16_t* o = out + static_cast<std::size_t>(b) * w;
    const T* first = img.ptr<T>(r0);
    for (int c = 0; c < w; ++c) o[c] = first[c];
    for (int r = r0 + 1; r < r1; ++r) {
      const T* p = img.ptr<T>(r);
      for (int c = 0; c < w; ++c) o[c] = std::max<std::uint16_t>(o[c], p[c]);
    }
  }
}

// O = std::uint8_t keeps the maxima 8-bit (the 8-bit candidate pass),
// std::uint16_t widens them.
template <typename O>
void band_max_simd_u8(const cv::Mat& img, int band_rows, O* out) {
  const int w = img.cols, h = img.rows;
  const int w16 = w - w % 16;
  for (int b = 0, r0 = 0; r0 < h; ++b, r0 += band_rows) {
    const int r1 = std::min(r0 + band_rows, h);
    O* o = out + static_cast<std::size_t>(b) * w;
    const std::uint8_t* row0 = img.ptr<std::uint8_t>(r0);
    const NextBand next(img, r0, band_rows);
    for (int c = 0; c < w16; c += 16) {
      if (c % 64 == 0) next.prefetch(static_cast<std::size_t>(c));
      const U8x16 acc = band_vmax<U8x16>(row0 + c, img.step[0], r1 - r0);
      if constexpr (sizeof(O) == 1) {
        std::memcpy(o + c, &acc, sizeof(acc));
      } else {
        const U16x16 wide = __builtin_convertvector(acc, U16x16);
        std::memcpy(o + c, &wide, sizeof(wide));
      }
    }
    for (int c = w16; c < w; ++c) {
      std::uint8_t m = img.ptr<std::uint8_t>(r0)[c];
      for (int r = r0 + 1; r < r1; ++r) m = std::max(m, img.ptr<std::uint8_t>(r)[c]);
      o[c] = m;
    }
  }
}

void band_max_simd_u16(const cv::Mat& img, int band_rows, std::uint16_t* out) {
  const int w = img.cols, h = img.rows;
  const int w8 = w - w % 8;
  for (int b = 0, r0 = 0; r0 < h; ++b, r0 += band_rows) {
    const int r1 = std::min(r0 + band_rows, h);
    std::uint16_t* o = out + static_cast<std::size_t>(b) * w;
    const auto* row0 = reinterpret_cast<const std::uint8_t*>(img.ptr<std::uint16_t>(r0));
    const NextBand next(img, r0, band_rows);
    for (int c = 0; c < w8; c += 8) {
      if (c % 32 == 0) next.prefetch(static_cast<std::size_t>(c) * sizeof(std::uint16_t));
      const U16x8 acc = band_vmax<U16x8>(row0 + c * sizeof(std::uint16_t), img.step[0], r1 - r0);
      std::memcpy(o + c, &acc, sizeof(acc));
    }
    for (int c = w8; c < w; ++c) {
      std::uint16_t m = img.ptr<std::uint16_t>(r0)[c];
      for (int r = r0 + 1; r < r1; ++r) m = std::max(m, img.ptr<std::uint16_t>(r)[c]);
      o[c] = m;
    }
  }
}

// The gathered candidate pass works on the default 8-row bands (a band and
// the half band after it fit in 12 bits).
constexpr int kGatherBand = 8;
constexpr float kFwhmPerSigma = 2.35482f;  // 2 sqrt(2 ln 2)
// Index of the difference 0 in the 8-bit logarithm table, which covers the
// differences -255..255.
constexpr int kLnLutZero = 255;
// Floats per entry of the lanes' 8-bit fit table (one vector: d, d^2, d^2 ln d, 0).
constexpr int kFitEntry = 4;
// Steger: rows each side of the brightest pixel searched for the zero crossing.
constexpr int kStegerReach = 3;
// Steger on a wide line. A column whose line is wider than kWideLinePx (FWHM,
// rows; the faces' lines are 4-6) holds the light of more than one surface:
// a face's end and the smeared stripe of a root gap's wall beyond it, or a
// corner. Its light is skewed, and the zero crossing at the fixed small
// scale finds its mode, up to half a pixel from its centre (the column's
// light-weighted row). Its row is taken again at the scale of the line,
// sigma = FWHM / (2 sqrt 3): the more the profile is smoothed, the nearer its
// maximum moves to the light's centre (testdata v_groove_clean/002 column
// 201: 0.51 -> 0.38 px off). Only the row: the width (and the peak) stay
// those of the fixed scale, which the line-end logic downstream reads (the
// whole computation at the wide scale cost the V-groove root).
// The centroid there, nearer still on clean frames (0.21 px), cost a wrong
// V root out of sample under speckle.
constexpr float kWideLinePx = 7.0f;
// credit_steep_faces: the least row step to a neighbouring column that makes
// a spread line a steep face's. The peak rows are whole rows and speckle moves
// a wide line's peak by a row or so; a blob's neighbours sit within that.
constexpr double kSteepMinStepPx = 1.5;
constexpr float kWideSigmaPerFwhm = 0.288675f;  // 1 / (2 sqrt 3)
constexpr double kWideSigma0 = 2.0, kWideSigmaStep = 0.1;
constexpr int kWideKernels = 16;    // sigma 2.0 .. 3.5
constexpr int kWideRadiusMax = 11;  // ceil(3 * 3.5)
constexpr int kWideKernelStride = 2 * kWideRadiusMax + 1;

// The + to - zero crossing of samples y[j] >= 0 > y[j + 1] on the cubic
// through (j - 1, j, j + 1, j + 2), as an offset in [0, 1] from j: Newton
// from the linear root (the linear root alone is off by a few hundredths of
// a pixel once the crossing is more than a quarter pixel away).
double cubic_zero_crossing(double y0, double y1, double y2, double y3) {
  auto cubic = [&](double t, double* deriv) {
    // t relative to j.
    const double a = t + 1.0, b = t, c = t - 1.0, d = t - 2.0;
    const double l0 = -b * c * d / 6.0, l1 = a * c * d / 2.0, l2 = -a * b * d / 2.0,
                 l3 = a * b * c / 6.0;
    const double dl0 = -(c * d + b * d + b * c) / 6.0, dl1 = (c * d + a * d + a * c) / 2.0,
                 dl2 = -(b * d + a * d + a * b) / 2.0, dl3 = (b * c + a * c + a * b) / 6.0;
    *deriv = y0 * dl0 + y1 * dl1 + y2 * dl2 + y3 * dl3;
    return y0 * l0 + y1 * l1 + y2 * l2 + y3 * l3;
  };
  double t = y1 / (y1 - y2);
  for (int it = 0; it < 4; ++it) {
    double dv = 0.0;
    const double fv = cubic(t, &dv);
    if (dv == 0.0) break;
    t = std::clamp(t - fv / dv, 0.0, 1.0);
  }
  return t;
}

template <typename T>
inline float px(const cv::Mat& img, int row, int col) {
  return static_cast<float>(*reinterpret_cast<const T*>(img.data +
                                                        static_cast<std::size_t>(row) * img.step +
                                                        static_cast<std::size_t>(col) * sizeof(T)));
}

double gaussian_pdf(double x, double sigma) {
  return std::exp(-0.5 * x * x / (sigma * sigma)) / (sigma * std::sqrt(2.0 * M_PI));
}

// The Gaussian (log-parabola) fit's normal equations, solved: the moments
// s_j = sum w x^j (j = 0..4) and t_j = sum w x^j ln(I - bg) (j = 0..2) of the
// weighted least squares ln(I - bg) = a + b x + c x^2, x relative to the
// peak row. Cramer's rule in double; c = dc / det < 0, the centre
// -b / 2c = -db / 2dc and sigma^2 = -1 / 2c = -det / 2dc: one division.
// False when the system is singular, not a maximum, or the centre lies
// beyond the fit's half window.
template <typename D>
SEAMTRACK_INLINE void log_parabola_determinants(const D& s0, const D& s1, const D& s2, const D& s3,
                                                const D& s4, const D& t0, const D& t1, const D& t2,
                                                D* det, D* db, D* dc) {
  // (By reference: clang refuses 32-byte vectors by value into a function
  // not compiled for AVX.)
  const D m00 = s0, m01 = s1, m02 = s2, m11 = s2, m12 = s3, m22 = s4;
  *det =
      m00 * (m11 * m22 - m12 * m12) - m01 * (m01 * m22 - m12 * m02) + m02 * (m01 * m12 - m11 * m02);
  *db = m00 * (t1 * m22 - m12 * t2) - t0 * (m01 * m22 - m12 * m02) + m02 * (m01 * t2 - t1 * m02);
  *dc = m00 * (m11 * t2 - t1 * m12) - m01 * (m01 * t2 - t1 * m02) + t0 * (m01 * m12 - m11 * m02);
}

// The centre and width from the determinants (s0, s2, s4 the even moments).
bool log_parabola_centre(double s0, double s2, double s4, double det, double db, double dc,
                         int half_fit, float* x, float* width) {
  if (!(std::abs(det) > 1e-12 * (std::abs(s0 * s2 * s4) + 1e-30))) return false;
  if (!(dc * det < 0.0)) return false;
  const double inv = 1.0 / dc;
  const double xc = -0.5 * db * inv;
  if (!(std::abs(xc) <= half_fit)) return false;
  *x = static_cast<float>(xc);
  *width = kFwhmPerSigma * std::sqrt(static_cast<float>(-0.5 * det * inv));
  return true;
}

bool solve_log_parabola(float s0, float s1, float s2, float s3, float s4, float t0, float t1,
                        float t2, int half_fit, float* x, float* width) {
  double det = 0.0, db = 0.0, dc = 0.0;
  log_parabola_determinants<double>(s0, s1, s2, s3, s4, t0, t1, t2, &det, &db, &dc);
  return log_parabola_centre(s0, s2, s4, det, db, dc, half_fit, x, width);
}

// The fit's moments (see log_parabola_determinants), one column (V = float)
// or one per vector lane. The window is symmetric about the peak: the pixels
// at +-k enter the even moments as a sum and the odd ones as a difference
// (half the multiplications of a pixel-by-pixel sum). s0 and t0 start with
// the peak pixel's weight and weighted logarithm.
template <typename V>
struct FitMoments {
  V s0{}, s1{}, s2{}, s3{}, s4{}, t0{}, t1{}, t2{};
  // wp, lp: weight and weighted logarithm at +k; wm, lm: at -k.
  void add_pair(int k, V wp, V lp, V wm, V lm) {
    const auto xk = static_cast<float>(k);
    const float xk2 = xk * xk;
    const V sum_w = wp + wm, dif_w = wp - wm, sum_l = lp + lm, dif_l = lp - lm;
    s0 += sum_w;
    s1 += xk * dif_w;
    s2 += xk2 * sum_w;
    s3 += xk2 * xk * dif_w;
    s4 += xk2 * xk2 * sum_w;
    t0 += sum_l;
    t1 += xk * dif_l;
    t2 += xk2 * sum_l;
  }
  // The same sums with k's powers from a table (PowerLanes below): k, k^2,
  // k^2 k and k^2 k^2 are whole numbers below 2^24, exact either way.
  template <typename P>
  void add_pair(const P& pw, V wp, V lp, V wm, V lm) {
    const V sum_w = wp + wm, dif_w = wp - wm, sum_l = lp + lm, dif_l = lp - lm;
    s0 += sum_w;
    s1 += pw.k * dif_w;
    s2 += pw.k2 * sum_w;
    s3 += pw.k3 * dif_w;
    s4 += pw.k4 * sum_w;
    t0 += sum_l;
    t1 += pw.k * dif_l;
    t2 += pw.k2 * sum_l;
  }
};

// Four columns' Gaussian fits side by side (GCC/Clang vector extensions:
// SSE2 / AVX / NEON from the same source).
constexpr int kLanes = 4;  // gather_gaussian_lanes builds its vectors lane by lane
using F32xL = float __attribute__((vector_size(4 * kLanes)));
using I32xL = std::int32_t __attribute__((vector_size(4 * kLanes)));

// k, k^2, k^2 k, k^2 k^2 in every lane, k = 0..30 (the largest half window).
struct PowerLanes {
  F32xL k, k2, k3, k4;
};
struct PowerTable {
  PowerLanes p[31];
  PowerTable() {
    for (int i = 0; i <= 30; ++i) {
      const auto xk = static_cast<float>(i);
      const float xk2 = xk * xk;
      p[i] = PowerLanes{F32xL{} + xk, F32xL{} + xk2, F32xL{} + xk2 * xk, F32xL{} + xk2 * xk2};
    }
  }
  const PowerLanes& operator[](int i) const { return p[i]; }
};
const PowerTable kPowers;

}  // namespace

void column_band_max(const cv::Mat& img, int band_rows, std::uint16_t* out, bool simd) {
  if (img.depth() == CV_8U) {
    simd ? band_max_simd_u8<std::uint16_t>(img, band_rows, out)
         : band_max_scalar<std::uint8_t>(img, band_rows, out);
  } else {
    simd ? band_max_simd_u16(img, band_rows, out)
         : band_max_scalar<std::uint16_t>(img, band_rows, out);
  }
}

namespace {

using I8x16 = std::int8_t __attribute__((vector_size(16)));
using I16x8 = std::int16_t __attribute__((vector_size(16)));
using I16x16 = std::int16_t __attribute__((vector_size(32)));

// The candidate pass's vectors per band-maximum type: 8-bit images keep 8-bit
// band maxima and 8-bit band numbers (16 columns a vector, up to 127 bands);
// 16-bit images (and taller 8-bit ROIs) 16-bit ones (8 columns a vector).
template <typename U>
struct BandLanes;
template <>
struct BandLanes<std::uint8_t> {
  using Value = U8x16;
  using Index = I8x16;
  static constexpr int kCount = 16;
  static constexpr int kMaxBands = 127;
};
template <>
struct BandLanes<std::uint16_t> {
  using Value = U16x8;
  using Index = I16x8;
  static constexpr int kCount = 8;
  static constexpr int kMaxBands = 32767;
};
// 8-bit band maxima 32 columns a vector (top_bands_wide: AVX2).
using U8x32 = std::uint8_t __attribute__((vector_size(32)));
using I8x32 = std::int8_t __attribute__((vector_size(32)));
struct BandLanes32 {
  using Value = U8x32;
  using Index = I8x32;
  static constexpr int kCount = 32;
  static constexpr int kMaxBands = 127;
};

// A vector with every lane e.
template <typename V, typename E>
SEAMTRACK_INLINE V splat(E e) {
  V v{};
  for (std::size_t i = 0; i < sizeof(V) / sizeof(v[0]); ++i) v[i] = e;
  return v;
}

template <typename M>
SEAMTRACK_INLINE bool any(const M& m) {
  constexpr std::size_t kWords = sizeof(M) / sizeof(std::uint64_t);
  static_assert(kWords == 2 || kWords == 4);
  std::uint64_t q[kWords];
  std::memcpy(q, &m, sizeof q);
  if constexpr (kWords == 2) {
    return (q[0] | q[1]) != 0;
  } else {
    // (The halves' OR first: one vector OR instead of three word moves.)
    using U64x2 = std::uint64_t __attribute__((vector_size(16)));
    U64x2 lo, hi;
    std::memcpy(&lo, &m, sizeof lo);
    std::memcpy(&hi, reinterpret_cast<const unsigned char*>(&m) + sizeof lo, sizeof hi);
    const U64x2 h = lo | hi;
    return (h[0] | h[1]) != 0;
  }
}

// Whether ~a & b has a bit set, for 32-byte vectors: one vptest, its carry flag (inline
// assembly: a function that is inlined into AVX2 code only, compiled without
// AVX2 itself, cannot call the intrinsic). GCC only: Clang checks the
// operand's register size against the file's target, not the function it is
// inlined into (with Clang the callers take any() of a mask: the same result).
#if SEAMTRACK_STRIPE_GATHER && !defined(__clang__)
#define SEAMTRACK_VPTEST_ASM 1
template <typename V>
SEAMTRACK_INLINE bool any_andnot(const V& a, const V& b) {
  static_assert(sizeof(V) == 32);
  bool none;
  asm("vptest %2, %1" : "=@ccc"(none) : "x"(a), "x"(b));
  return !none;
}
#else
#define SEAMTRACK_VPTEST_ASM 0
#endif

// Stores lanes widened to 16 bits.
template <typename V>
SEAMTRACK_INLINE void store16(const V& v, void* out) {
  if constexpr (sizeof(v[0]) == 2) {
    std::memcpy(out, &v, sizeof v);
  } else if constexpr (sizeof v == 32) {
    // Each 16-lane half widened on its own (a 64-byte vector goes through
    // the stack; a half is one widening load of 32 bytes under AVX2).
    const auto lo =
        __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    const auto hi = __builtin_shufflevector(v, v, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27,
                                            28, 29, 30, 31);
    store16(lo, out);
    store16(hi, static_cast<unsigned char*>(out) + 32);
  } else if constexpr (std::is_signed_v<std::remove_cvref_t<decltype(v[0])>>) {
    const I16x16 wide = __builtin_convertvector(v, I16x16);
    std::memcpy(out, &wide, sizeof wide);
  } else {
    const U16x16 wide = __builtin_convertvector(v, U16x16);
    std::memcpy(out, &wide, sizeof wide);
  }
}

// top_bands_k's working form of the band maxima: the lanes' own values,
// but with 32 columns a vector (AVX2, which has signed byte maxima and
// minima) each byte's top bit flipped, as a signed byte: v ^ 0x80 orders
// as v does, so every maximum, minimum and comparison gives the same
// lanes, flipped back before they are stored.
template <typename L>
struct BandWork {
  using Type = typename L::Value;
  static SEAMTRACK_INLINE Type in(const typename L::Value& v) { return v; }
  static SEAMTRACK_INLINE typename L::Value out(const Type& v) { return v; }
};
template <>
struct BandWork<BandLanes32> {
  using Type = I8x32;
  static SEAMTRACK_INLINE Type in(const U8x32& v) {
    return I8x32(v) ^ splat<I8x32>(std::numeric_limits<std::int8_t>::min());
  }
  static SEAMTRACK_INLINE U8x32 out(const Type& v) {
    return U8x32(v ^ splat<I8x32>(std::numeric_limits<std::int8_t>::min()));
  }
};

// Per column: the darkest band's maximum (the column's floor) and the K
// strongest bands that are local maxima of the band profile (greater than the
// band before, at least equal to the band after: a line straddling two bands,
// or a plateau of equal bands, is one candidate), strongest first, ties to the
// earlier band. One pass over the bands with a sorted insertion; vectorised
// over 16 or 8 columns, the scalar loop handles the remainder and is the
// reference (same rule, so both give identical results).
// Always inlined: in top_bands_wide (AVX2) the same source is compiled for
// 32 columns a vector.
template <int K, typename U, typename L = BandLanes<U>>
SEAMTRACK_INLINE void top_bands_k(const U* bm, int nb, int w, std::uint16_t min_value,
                                  std::uint16_t* floor_out, std::int16_t* band_out,
                                  std::uint16_t* val_out, bool simd) {
  using V = typename L::Value;
  using I = typename L::Index;
  using Elem = std::remove_cvref_t<decltype(I{}[0])>;
  // The values the loop compares (WV): with 32 columns a vector (AVX2) the
  // bytes as signed bytes with the top bit flipped (BandWork), whose
  // order is the unsigned bytes' (every test the same); an unsigned byte
  // order test costs two or three instructions there, a signed one one.
  using WV = typename BandWork<L>::Type;
  const int wv = simd && nb <= L::kMaxBands ? w - w % L::kCount : 0;
  const auto row = [&](int b) { return bm + static_cast<std::size_t>(b) * w; };
  // min_value above the type's range: no band is a candidate.
  const bool none = min_value > std::numeric_limits<U>::max();
  for (int c = 0; c < wv; c += L::kCount) {
    WV fl = BandWork<L>::in(load<V>(bm + c));
    WV tv[K];
    I tb[K];
    for (int k = 0; k < K; ++k) {
      tv[k] = BandWork<L>::in(V{});
      tb[k] = I{} - 1;
    }
    WV prev = BandWork<L>::in(V{});
    WV cur = fl;
    const WV min_v = BandWork<L>::in(splat<V>(static_cast<U>(none ? 0 : min_value)));
    // No band a candidate: the floor only.
    const int nb_peaks = none ? 0 : nb;
    for (int b = nb_peaks; b < nb; ++b) {
      const WV v = BandWork<L>::in(load<V>(row(b) + c));
      fl = v < fl ? v : fl;
    }
    for (int b = 0; b < nb_peaks; ++b) {
      const WV next = BandWork<L>::in(b + 1 < nb ? load<V>(row(b + 1) + c) : V{});
      fl = cur < fl ? cur : fl;
      // Most bands change nothing: the test "a peak above the weakest kept
      // band" as cur > max(prev, weakest) and cur >= max(next, min_v), in
      // maxima and equalities (unsigned order tests cost several
      // instructions each on SSE2).
      const WV lower = vmax(prev, tv[K - 1]);
      const WV upper = vmax(next, min_v);
      bool enters_any;
#if SEAMTRACK_VPTEST_ASM
      if constexpr (std::is_same_v<L, BandLanes32>) {
        // (32 columns, AVX2: not upper > cur, and cur > lower, in one
        // vptest of the two signed compares; no mask made of the first.)
        enters_any = any_andnot(I(upper > cur), I(cur > lower));
      } else
#endif
      {
        const I enters = (vmax(cur, upper) == cur) & ~(vmax(cur, lower) == lower);
        enters_any = any(enters);
      }
      if (!enters_any) {
        prev = cur;
        cur = next;
        continue;
      }
      const I peak = (cur > prev) & (cur >= next) & (cur >= min_v);
      const I bi = splat<I>(static_cast<Elem>(b));
      // Insert (cur, b) where it is a peak: from the last slot up.
      const I above = peak & (cur > tv[0]);
      for (int k = K - 1; k > 0; --k) {
        const I gt_k = peak & (cur > tv[k]);
        const I gt_km1 = peak & (cur > tv[k - 1]);
        tv[k] = gt_km1 ? tv[k - 1] : (gt_k ? cur : tv[k]);
        tb[k] = gt_km1 ? tb[k - 1] : (gt_k ? bi : tb[k]);
      }
      tv[0] = above ? cur : tv[0];
      tb[0] = above ? bi : tb[0];
      prev = cur;
      cur = next;
    }
    store16(BandWork<L>::out(fl), floor_out + c);
    for (int k = 0; k < K; ++k) {
      store16(tb[k], band_out + static_cast<std::size_t>(k) * w + c);
      store16(BandWork<L>::out(tv[k]), val_out + static_cast<std::size_t>(k) * w + c);
    }
  }
  for (int c = wv; c < w; ++c) {
    std::uint16_t fl = bm[c];
    std::uint16_t tv[K];
    std::int16_t tb[K];
    for (int k = 0; k < K; ++k) {
      tv[k] = 0;
      tb[k] = -1;
    }
    std::uint16_t prev = 0;
    for (int b = 0; b < nb; ++b) {
      const std::uint16_t cur = row(b)[c];
      const std::uint16_t next = b + 1 < nb ? row(b + 1)[c] : 0;
      fl = std::min(fl, cur);
      if (cur > prev && cur >= next && cur >= min_value) {
        int k = K;
        while (k > 0 && cur > tv[k - 1]) --k;  // insertion slot
        for (int j = K - 1; j > k; --j) {
          tv[j] = tv[j - 1];
          tb[j] = tb[j - 1];
        }
        if (k < K) {
          tv[k] = cur;
          tb[k] = static_cast<std::int16_t>(b);
        }
      }
      prev = cur;
    }
    floor_out[c] = fl;
    for (int k = 0; k < K; ++k) {
      band_out[static_cast<std::size_t>(k) * w + c] = tb[k];
      val_out[static_cast<std::size_t>(k) * w + c] = tv[k];
    }
  }
}

// top_bands_k for k_count slots (1..8; anything else: 8), with lanes L.
// Always inlined: top_bands_wide (AVX2) gets its own 32-column copies.
template <typename U, typename L>
SEAMTRACK_INLINE void top_bands_dispatch(const U* bm, int nb, int w, int k_count,
                                         std::uint16_t min_value, std::uint16_t* floor_out,
                                         std::int16_t* band_out, std::uint16_t* val_out,
                                         bool simd) {
  // (No lambda: its body would be a function of its own, compiled without
  // top_bands_wide's AVX2.)
  switch (k_count) {
    case 1:
      return top_bands_k<1, U, L>(bm, nb, w, min_value, floor_out, band_out, val_out, simd);
    case 2:
      return top_bands_k<2, U, L>(bm, nb, w, min_value, floor_out, band_out, val_out, simd);
    case 3:
      return top_bands_k<3, U, L>(bm, nb, w, min_value, floor_out, band_out, val_out, simd);
    case 4:
      return top_bands_k<4, U, L>(bm, nb, w, min_value, floor_out, band_out, val_out, simd);
    case 5:
      return top_bands_k<5, U, L>(bm, nb, w, min_value, floor_out, band_out, val_out, simd);
    case 6:
      return top_bands_k<6, U, L>(bm, nb, w, min_value, floor_out, band_out, val_out, simd);
    case 7:
      return top_bands_k<7, U, L>(bm, nb, w, min_value, floor_out, band_out, val_out, simd);
    default:
      return top_bands_k<8, U, L>(bm, nb, w, min_value, floor_out, band_out, val_out, simd);
  }
}

// Bands below min_value are never candidates (they fail the peak threshold).
template <typename U>
void top_bands(const U* bm, int nb, int w, int k_count, std::uint16_t min_value,
               std::uint16_t* floor_out, std::int16_t* band_out, std::uint16_t* val_out,
               bool simd) {
  top_bands_dispatch<U, BandLanes<U>>(bm, nb, w, k_count, min_value, floor_out, band_out, val_out,
                                      simd);
}

#if SEAMTRACK_STRIPE_GATHER
// top_bands of 8-bit band maxima (up to 127 bands), 32 columns a vector.
SEAMTRACK_AVX2 void top_bands_wide(const std::uint8_t* bm, int nb, int w, int k_count,
                                   std::uint16_t min_value, std::uint16_t* floor_out,
                                   std::int16_t* band_out, std::uint16_t* val_out) {
  top_bands_dispatch<std::uint8_t, BandLanes32>(bm, nb, w, k_count, min_value, floor_out, band_out,
                                                val_out, true);
}
#endif

// StripeParams::edge_margin_fwhm: a line whose centre (full-frame row)
// lies closer than margin FWHM to the ROI's first or last row (top,
// bottom) is cut by the ROI's edge. Tested where each column's result is
// written (the columns stay with their row, peak and width, invalid).
struct EdgeTest {
  bool on;
  float margin, top, bottom;
  bool cuts(float row, float width) const {
    const float m = margin * width;
    return on && (row - top < m || bottom - row < m);
  }
};

// The continuity DP's costs (see StripeParams), and the reference contrast
// that scales the unary cost; lanes: continuity_forward_lanes where it
// applies (use_simd; false: the column-by-column reference).
struct ContinuityCosts {
  float jump_per_px, jump_max, none_cost, jump_free, ref;
  bool lanes;
};

// std::min(b, a) and std::max(0.0f, x) as the same values (NaN and signed
// zeros alike) in the form the compiler makes minss / maxss of, not a
// branch.
inline float min_of(float a, float b) {
  return a < b ? a : b;
}
inline float max0(float x) {
  // (a scalar x > 0 ? x : 0 became a branch)
  using F32x4 = float __attribute__((vector_size(16)));
  const F32x4 v = {x, 0.0f, 0.0f, 0.0f};
  const F32x4 z = {};
  const F32x4 r = v > z ? v : z;
  return r[0];
}

// The DP's forward pass (Viterbi) over the columns, up to K candidate states
// and the "no line" state K per column: back[c * (K + 1) + s] is the best
// previous state of state s at column c, last[] the last column's costs
// (+inf past its candidate count). Two small cost buffers swap roles per
// column (no per-column index arithmetic into a w x (K + 1) table).
// The one-candidate run's costs per column c, ahead of the DP's chain of
// dependent steps: jump[c] the jump cost from column c - 1's first candidate
// to column c's, unary[c] column c's first candidate's unary cost (the same
// operations as the DP's, four columns a vector; columns without a
// candidate get values that are never read).
template <int K, typename Cand>
SEAMTRACK_INLINE void continuity_run_costs(const Cand* cand, int w, const ContinuityCosts& k,
                                           float* jump, float* unary) {
  using F32x4 = float __attribute__((vector_size(16)));
  using I32x4 = std::int32_t __attribute__((vector_size(16)));
  const F32x4 zero = {};
  const auto max0v = [&](F32x4 x) { return x > zero ? x : zero; };
  const auto row = [cand](int c) { return cand[static_cast<std::size_t>(c) * K].row; };
  const auto str = [cand](int c) { return cand[static_cast<std::size_t>(c) * K].strength; };
  const F32x4 jump_free = zero + k.jump_free, per_px = zero + k.jump_per_px,
              jump_max = zero + k.jump_max, ref = zero + k.ref, one = zero + 1.0f;
  I32x4 before = {};  // lane 3: the row of the column before the four
  int c = 0;
  // A candidate's strength and row (with the struct's padding above it) as
  // one 8-byte load.
  static_assert(offsetof(Cand, strength) + 4 == offsetof(Cand, row) && sizeof(float) == 4);
  using U64x2 = std::uint64_t __attribute__((vector_size(16)));
  const auto pair = [cand](int col) {
    std::uint64_t v;
    std::memcpy(&v, &cand[static_cast<std::size_t>(col) * K].strength, sizeof v);
    return v;
  };
  for (; c + 4 <= w; c += 4) {
    const U64x2 v01 = {pair(c), pair(c + 1)}, v23 = {pair(c + 2), pair(c + 3)};
    const auto f01 = I32x4(v01), f23 = I32x4(v23);  // (the bits)
    const I32x4 r = (__builtin_shufflevector(f01, f23, 1, 3, 5, 7) << 16) >> 16;
    const I32x4 p = __builtin_shufflevector(before, r, 3, 4, 5, 6);
    const F32x4 fd = __builtin_convertvector(r - p, F32x4);  // |d|: as in continuity_forward_lanes
    const auto dist = F32x4(I32x4(fd) & std::numeric_limits<std::int32_t>::max());
    const F32x4 t = per_px * max0v(dist - jump_free);
    const F32x4 jc = t < jump_max ? t : jump_max;
    const I32x4 sb = __builtin_shufflevector(f01, f23, 0, 2, 4, 6);
    const auto sv = F32x4(sb);
    const F32x4 u = max0v(one - sv / ref);
    std::memcpy(jump + c, &jc, sizeof jc);
    std::memcpy(unary + c, &u, sizeof u);
    before = r;
  }
  for (; c < w; ++c) {
    const int prev = c > 0 ? row(c - 1) : 0;
    jump[c] =
        min_of(k.jump_per_px * max0(static_cast<float>(std::abs(row(c) - prev)) - k.jump_free),
               k.jump_max);
    unary[c] = max0(1.0f - str(c) / k.ref);
  }
}

// continuity_forward for 2 to 4 candidates a column: a column with more
// than one candidate (or after one with more than one: clutter, hard
// frames) takes all its states at once, one vector lane a state, and the
// previous column's states in turn (a fixed trip count K), every "better"
// a mask: the same float operations per state in the same order, the same
// strict comparisons in the same order of previous states (a state the
// previous column lacks costs +inf, so it never wins), so the same costs
// and back pointers. The one-candidate runs as in continuity_forward.
// kVex: the instance inlined into continuity_forward3_avx2 (an instantiation
// of its own, compiled for AVX2 there).
template <int K, typename Cand, bool kVex = false>
SEAMTRACK_INLINE void continuity_forward_lanes(const Cand* cand, const std::uint8_t* count, int w,
                                               const ContinuityCosts& k, std::int8_t* back,
                                               float* last, float* jump, float* unary) {
  static_assert(K >= 2 && K <= 4);
  using F32x4 = float __attribute__((vector_size(16)));
  using I32x4 = std::int32_t __attribute__((vector_size(16)));
  // (jump and unary: continuity_run_costs, run by the caller.)
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const F32x4 zero = {}, one = zero + 1.0f, inf = zero + kInf;
  const F32x4 jump_free = zero + k.jump_free, per_px = zero + k.jump_per_px,
              jump_max = zero + k.jump_max, ref = zero + k.ref;
  const I32x4 lane = {0, 1, 2, 3};
  static_assert(offsetof(Cand, strength) + 4 == offsetof(Cand, row) && sizeof(float) == 4);
  using U64x2 = std::uint64_t __attribute__((vector_size(16)));
  const auto pair = [cand](std::size_t slot) {
    std::uint64_t v;
    std::memcpy(&v, &cand[slot].strength, sizeof v);
    return v;
  };
  F32x4 pc = inf;   // the previous column's state costs (+inf: no such state)
  I32x4 pr = {};    // their rows
  float pn = 0.0f;  // its "no line" cost: the first column starts there at no cost
  int pnc = 0;
  for (int c = 0; c < w; ++c) {
    const int nc = count[c];
    if (nc == 1 && pnc == 1) {
      // continuity_forward's one-candidate run.
      float p0 = pc[0];
      do {
        std::int8_t* b = back + static_cast<std::size_t>(c) * (K + 1);
        const float next_none = min_of(p0, pn) + k.none_cost;
        b[K] = static_cast<std::int8_t>(p0 < pn ? 0 : K);
        const float v = p0 + jump[c];
        p0 = min_of(v, pn) + unary[c];
        b[0] = static_cast<std::int8_t>(v < pn ? 0 : K);
        pn = next_none;
        ++c;
      } while (c < w && count[c] == 1);
      pc[0] = p0;
      pr[0] = cand[static_cast<std::size_t>(c - 1) * K].row;
      --c;  // the for loop's ++c
      continue;
    }
    std::int8_t* bk = back + static_cast<std::size_t>(c) * (K + 1);
    // State "no line here": from any previous state without continuity cost.
    float best_none = pn;
    int arg_none = K;
    if (nc == 0) {  // (no candidate: that state alone; after none, from none)
#pragma GCC unroll 4
      for (int p = 0; p < K && pnc > 0; ++p) {
        const float prev_p = pc[p];
        arg_none = prev_p < best_none ? p : arg_none;
        best_none = min_of(prev_p, best_none);
      }
      bk[K] = static_cast<std::int8_t>(arg_none);
      pn = best_none + k.none_cost;
      pc = inf;
      pnc = 0;
      continue;
    }
    // The candidates' rows and strengths (a slot past the count is read,
    // inside the column's K slots, and its lane dropped; lanes from K on
    // are 0): each slot's {strength, row} one 8-byte load, as in
    // continuity_run_costs (the row the low half of the second word).
    const std::size_t c0 = static_cast<std::size_t>(c) * K;
    const U64x2 v01 = {pair(c0), pair(c0 + 1)};
    const U64x2 v23 = {K > 2 ? pair(c0 + 2) : 0, K > 3 ? pair(c0 + 3) : 0};
    const auto f01 = I32x4(v01), f23 = I32x4(v23);  // (the bits)
    const I32x4 rs = (__builtin_shufflevector(f01, f23, 1, 3, 5, 7) << 16) >> 16;
    const auto st = F32x4(__builtin_shufflevector(f01, f23, 0, 2, 4, 6));
    // Each state: from "no line", then from each previous state in turn.
    F32x4 best = zero + pn;
    I32x4 arg = I32x4{} + K;
#pragma GCC unroll 4
    for (int p = 0; p < K; ++p) {
      const float prev_p = pc[p];
      const bool take_none = prev_p < best_none;
      arg_none = take_none ? p : arg_none;
      best_none = min_of(prev_p, best_none);
      // |d| as the float's sign bit cleared (row differences are exact in
      // float: the same value as the integer's absolute value converted).
      const F32x4 fd = __builtin_convertvector(rs - pr[p], F32x4);
      const auto dist = F32x4(I32x4(fd) & std::numeric_limits<std::int32_t>::max());
      const F32x4 over = dist - jump_free;
      const F32x4 t0 = per_px * (over > zero ? over : zero);
      const F32x4 t = t0 < jump_max ? t0 : jump_max;  // std::min(jump_max, t0)
      const F32x4 v = (zero + prev_p) + t;
      const I32x4 take = v < best;
      best = v < best ? v : best;  // (take ? v : best, as a minimum)
      arg = take ? I32x4{} + p : arg;
    }
    const F32x4 q = one - st / ref;
    const F32x4 cur = best + (q > zero ? q : zero);
    pc = lane < nc ? cur : inf;
#if SEAMTRACK_STRIPE_GATHER
    if constexpr (K == 3) {
      // The 4 back pointers (0..3) packed to bytes, one 4-byte store.
      I32x4 b4 = arg;
      b4[3] = arg_none;
      const __m128i w16 = _mm_packs_epi32(__m128i(b4), __m128i(b4));
      const int word = _mm_cvtsi128_si32(_mm_packus_epi16(w16, w16));
      std::memcpy(bk, &word, sizeof word);
    } else
#endif
    {
#pragma GCC unroll 4
      for (int s = 0; s < K; ++s) bk[s] = static_cast<std::int8_t>(arg[s]);
      bk[K] = static_cast<std::int8_t>(arg_none);
    }
    pn = best_none + k.none_cost;
    pr = rs;
    pnc = nc;
  }
  for (int s = 0; s < K; ++s) last[s] = pc[s];
  last[K] = pn;
}

template <int K, typename Cand, bool kVex = false>
SEAMTRACK_INLINE void continuity_forward(const Cand* cand, const std::uint8_t* count, int w,
                                         const ContinuityCosts& k, std::int8_t* back, float* last,
                                         float* jump, float* unary) {
  continuity_run_costs<K>(cand, w, k, jump, unary);
  if constexpr (K >= 2 && K <= 4) {
    if (k.lanes)
      return continuity_forward_lanes<K, Cand, kVex>(cand, count, w, k, back, last, jump, unary);
  }
  float buf_a[K + 1], buf_b[K + 1];
  int rows_a[K], rows_b[K];
  float* prev = buf_a;
  float* cur = buf_b;
  int* prev_row = rows_a;
  int* cur_row = rows_b;
  prev[K] = 0.0f;  // the first column starts from "no line" at no cost
  int pnc = 0;
  for (int c = 0; c < w; ++c) {
    const int nc = count[c];
    const Cand* cc = cand + static_cast<std::size_t>(c) * K;
    std::int8_t* bk = back + static_cast<std::size_t>(c) * (K + 1);
    const float from_none = prev[K];  // from "no line": no continuity cost
    if (nc == 1 && pnc == 1) {
      // The common case, a run of columns with one candidate each after one
      // with one: the loops below with one trip each, written out, the two
      // state costs and the row carried in registers from column to column
      // (no store-to-load round trip on the DP's dependency chain).
      // The jump and unary costs from continuity_run_costs (the previous
      // column's only candidate is its first).
      float p0 = prev[0], pn = from_none;
      do {
        std::int8_t* b = back + static_cast<std::size_t>(c) * (K + 1);
        // Written as minima of values (min_of: no branch)
        const float next_none = min_of(p0, pn) + k.none_cost;
        b[K] = static_cast<std::int8_t>(p0 < pn ? 0 : K);
        const float v = p0 + jump[c];
        p0 = min_of(v, pn) + unary[c];
        b[0] = static_cast<std::int8_t>(v < pn ? 0 : K);
        pn = next_none;
        ++c;
      } while (c < w && count[c] == 1);
      prev[0] = p0;
      prev[K] = pn;
      prev_row[0] = cand[static_cast<std::size_t>(c - 1) * K].row;
      --c;  // the for loop's ++c
      continue;
    }
    {
      // State "no line here": from any previous state without continuity cost.
      float best = from_none;
      int arg = K;
      for (int p = 0; p < pnc; ++p)
        if (prev[p] < best) {
          best = prev[p];
          arg = p;
        }
      cur[K] = best + k.none_cost;
      bk[K] = static_cast<std::int8_t>(arg);
    }
    for (int s = 0; s < nc; ++s) {
      const int row_s = cc[s].row;
      float best = from_none;
      int arg = K;
      for (int p = 0; p < pnc; ++p) {
        const float t = std::min(
            k.jump_max,
            k.jump_per_px *
                std::max(0.0f, static_cast<float>(std::abs(row_s - prev_row[p])) - k.jump_free));
        const float v = prev[p] + t;
        if (v < best) {
          best = v;
          arg = p;
        }
      }
      cur[s] = best + max0(1.0f - cc[s].strength / k.ref);
      cur_row[s] = row_s;
      bk[s] = static_cast<std::int8_t>(arg);
    }
    std::swap(prev, cur);
    std::swap(prev_row, cur_row);
    pnc = nc;
  }
  for (int s = 0; s < K; ++s) last[s] = s < pnc ? prev[s] : std::numeric_limits<float>::infinity();
  last[K] = prev[K];
}

#if SEAMTRACK_STRIPE_GATHER
// continuity_forward with 3 candidates a column compiled for AVX2 (the
// lanes' DP with use_simd): the same operations in three-operand
// instructions (no register copies; the one-candidate run keeps its
// predicted branches, off the chain of dependent float steps that a
// branch-free minimum would lengthen).
template <typename Cand>
SEAMTRACK_AVX2 void continuity_forward3_avx2(const Cand* cand, const std::uint8_t* count, int w,
                                             const ContinuityCosts& k, std::int8_t* back,
                                             float* last, float* jump, float* unary) {
  continuity_forward<3, Cand, true>(cand, count, w, k, back, last, jump, unary);
}
#endif

}  // namespace

#if SEAMTRACK_STRIPE_GATHER
// ---------------------------------------------- gathered candidate pass ----
//
// find_candidates_columns' tests on 8 neighbouring columns at once, every
// lane its own column's candidate band: the pixels a test reads (rows that
// differ from column to column) come in with one gather per row offset, the
// tests are masks, and the arithmetic is the same float and integer
// operations in the same order, so every column gets the same candidates
// (SimdAndScalarExtractionsAreIdentical, vision_stripe_digest). No branch
// on the data but the rare wide line's walk beyond 4 rows and the re-read
// of half-maximum crossings that lie next to a window end. Lanes whose
// slot is empty, or that a test rejected, compute on with rows clamped into
// the image and keep nothing.
namespace {

SEAMTRACK_AVX2 inline __m256i log2_pow2(__m256i p) {
  // lanes holding a power of two 2^0 .. 2^24: the float's exponent
  const __m256 f = _mm256_cvtepi32_ps(p);
  return _mm256_sub_epi32(_mm256_srli_epi32(_mm256_castps_si256(f), 23), _mm256_set1_epi32(127));
}
// std::countr_zero of nonzero lanes below 2^24.
SEAMTRACK_AVX2 inline __m256i ctz8(__m256i x) {
  return log2_pow2(_mm256_and_si256(x, _mm256_sub_epi32(_mm256_setzero_si256(), x)));
}
// std::countr_one of lanes below 2^24 - 1.
SEAMTRACK_AVX2 inline __m256i cto8(__m256i x) {
  return log2_pow2(_mm256_andnot_si256(x, _mm256_add_epi32(x, _mm256_set1_epi32(1))));
}

// The 8-bit pixels of rows r (clamped to 0 .. h - 1) in 8 columns: a 4-byte
// gather at each pixel's address, the low byte kept. kEnding (the image's
// last columns, whose last row's 4 bytes would end beyond the allocation):
// the 4 bytes ending at the pixel, the high byte kept (base then points 3
// bytes before the group's first column, px_cols holds the lanes' offsets
// from there; at least 3 columns lie before the group).
struct GatherImage {
  const int* base;
  __m256i step, cols, last_row, px_cols;
};
template <bool kEnding = false>
SEAMTRACK_AVX2 inline __m256i gather_px(const GatherImage& g, __m256i r) {
  r = _mm256_min_epi32(_mm256_max_epi32(r, _mm256_setzero_si256()), g.last_row);
  if constexpr (kEnding) {
    const __m256i off = _mm256_add_epi32(_mm256_mullo_epi32(r, g.step), g.px_cols);
    return _mm256_srli_epi32(_mm256_i32gather_epi32(g.base, off, 1), 24);
  } else {
    const __m256i off = _mm256_add_epi32(_mm256_mullo_epi32(r, g.step), g.cols);
    return _mm256_and_si256(_mm256_i32gather_epi32(g.base, off, 1), _mm256_set1_epi32(0xff));
  }
}
SEAMTRACK_AVX2 inline __m256i add_i(__m256i a, int b) {
  return _mm256_add_epi32(a, _mm256_set1_epi32(b));
}
SEAMTRACK_AVX2 inline __m256 as_ps(__m256i m) {
  return _mm256_castsi256_ps(m);
}
SEAMTRACK_AVX2 inline __m256i as_si(__m256 m) {
  return _mm256_castps_si256(m);
}
SEAMTRACK_AVX2 inline __m256i lt_ps(__m256 a, __m256 b) {
  return as_si(_mm256_cmp_ps(a, b, _CMP_LT_OQ));
}
SEAMTRACK_AVX2 inline __m256 splat_ps(float v) {
  return _mm256_set1_ps(v);
}

// The candidate pass of 8-bit images in 8-row bands, 32 columns a vector:
// the band maxima (as band_max_simd_u8) and per band and column a word of
// the rows holding the band's maximum, bit i for row 8 b + i: bits 0-7 the
// band's own rows, bits 8-11 the first 4 rows of the next band where its
// maximum is the same (a plateau running on; where the next band's maximum
// is lower no row of it holds this one, and a candidate band is never
// below the next). find_candidates_gather reads the words instead of the
// pixels. Rows past the image's end have no bits. Row-major, as the image
// lies in memory; `masks` (width bytes) carries the band before's bits.
//
// NextBand::prefetch of a band of 8 rows (every band but maybe the last),
// written out. As inline assembly: GCC 12 at -O2 emits none of four or
// more __builtin_prefetch in one loop (most likely its loop distribution
// moves them into a loop of their own and deletes it).
SEAMTRACK_INLINE void prefetch_rows8(const std::uint8_t* p, std::size_t step) {
  // p: the step's first column in the band's first row; the next band's
  // rows 8 .. 15 rows below it. The eight addresses from two bases and the
  // step (scaled by 1, 2 or 4): two address computations, where the
  // compiler made one a row.
  const std::uint8_t* q = p + 8 * step;
  const std::uint8_t* t;
  asm volatile(
      "prefetcht0 (%[q])\n\t"
      "prefetcht0 (%[q],%[s],1)\n\t"
      "prefetcht0 (%[q],%[s],2)\n\t"
      "prefetcht0 (%[q],%[s],4)\n\t"
      "lea (%[q],%[s],2), %[t]\n\t"
      "prefetcht0 (%[t],%[s],1)\n\t"
      "prefetcht0 (%[t],%[s],4)\n\t"
      "lea (%[t],%[s],1), %[t]\n\t"
      "prefetcht0 (%[t],%[s],2)\n\t"
      "prefetcht0 (%[t],%[s],4)"
      : [t] "=&r"(t)
      : [q] "r"(q), [s] "r"(step));
}

// One band of `rows` rows (1..8) from p: its maximum and the bits of its
// rows holding it.
// One step of the band's bits by Horner's scheme: 2 acc + (v == m), a
// compare's all-ones byte being -1.
SEAMTRACK_AVX2 inline __m256i next_row_bit(__m256i acc, __m256i v, __m256i m) {
  return _mm256_sub_epi8(_mm256_add_epi8(acc, acc), _mm256_cmpeq_epi8(v, m));
}
SEAMTRACK_AVX2 inline void band_eq32(const std::uint8_t* p, std::size_t step, int rows,
                                     __m256i* max_out, __m256i* mask_out) {
  const auto row = [p, step](int i) {
    return reinterpret_cast<const __m256i*>(p + static_cast<std::size_t>(i) * step);
  };
  __m256i m;
  if (rows == kGatherBand) {
    const __m256i v0 = _mm256_loadu_si256(row(0)), v1 = _mm256_loadu_si256(row(1));
    const __m256i v2 = _mm256_loadu_si256(row(2)), v3 = _mm256_loadu_si256(row(3));
    const __m256i v4 = _mm256_loadu_si256(row(4)), v5 = _mm256_loadu_si256(row(5));
    const __m256i v6 = _mm256_loadu_si256(row(6)), v7 = _mm256_loadu_si256(row(7));
    m = _mm256_max_epu8(_mm256_max_epu8(_mm256_max_epu8(v0, v1), _mm256_max_epu8(v2, v3)),
                        _mm256_max_epu8(_mm256_max_epu8(v4, v5), _mm256_max_epu8(v6, v7)));
    // The bits from row 7 down (next_row_bit). No constants: one bit
    // constant a row left the rows no room in the 16 registers (they went
    // through the stack).
    __m256i acc = _mm256_sub_epi8(_mm256_setzero_si256(), _mm256_cmpeq_epi8(v7, m));
    acc = next_row_bit(acc, v6, m);
    acc = next_row_bit(acc, v5, m);
    acc = next_row_bit(acc, v4, m);
    acc = next_row_bit(acc, v3, m);
    acc = next_row_bit(acc, v2, m);
    acc = next_row_bit(acc, v1, m);
    *mask_out = next_row_bit(acc, v0, m);
  } else {
    m = _mm256_loadu_si256(row(0));
    for (int i = 1; i < rows; ++i) m = _mm256_max_epu8(m, _mm256_loadu_si256(row(i)));
    __m256i mask = _mm256_setzero_si256();
    for (int i = 0; i < rows; ++i)
      mask =
          _mm256_or_si256(mask, _mm256_and_si256(_mm256_cmpeq_epi8(_mm256_loadu_si256(row(i)), m),
                                                 _mm256_set1_epi8(static_cast<char>(1 << i))));
    *mask_out = mask;
  }
  *max_out = m;
}

// Band b's words of 32 columns from its bits and ext (the next band's
// first 4 rows' bits): the byte pairs (mask, ext) of each 128-bit half.
SEAMTRACK_AVX2 inline void store_eq_words(std::uint16_t* out, __m256i mask, __m256i ext) {
  const __m256i lo = _mm256_unpacklo_epi8(mask, ext);  // columns 0-7, 16-23
  const __m256i hi = _mm256_unpackhi_epi8(mask, ext);  // columns 8-15, 24-31
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out), _mm256_permute2x128_si256(lo, hi, 0x20));
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + 16),
                      _mm256_permute2x128_si256(lo, hi, 0x31));
}

// One band's vectors of 32 columns: its maxima and bits, and the band
// before's words (kPrev). Full bands (kFull: 8 rows, all but maybe the
// last) and the band before as template arguments: no branch in the loop
// (with them there, the compiler put the rows on the stack).
template <bool kFull, bool kPrev>
SEAMTRACK_AVX2 SEAMTRACK_INLINE void band_eq_step(const std::uint8_t* p, std::size_t step, int rows,
                                                  int c, std::size_t uw, std::uint8_t* bm,
                                                  std::uint16_t* prev_words, std::uint8_t* masks) {
  __m256i m, mask;
  band_eq32(p + c, step, kFull ? kGatherBand : rows, &m, &mask);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(bm + c), m);
  auto* mk = reinterpret_cast<__m256i*>(masks + c);
  if constexpr (kPrev) {
    const __m256i prev_max = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(bm - uw + c));
    const __m256i ext = _mm256_and_si256(_mm256_cmpeq_epi8(m, prev_max),
                                         _mm256_and_si256(mask, _mm256_set1_epi8(0x0f)));
    store_eq_words(prev_words + c, _mm256_loadu_si256(mk), ext);
  }
  _mm256_storeu_si256(mk, mask);
}
// (64 columns a step: one cache line of the next band's rows asked for a
// step; kNext8: the next band has 8 rows.)
template <bool kFull, bool kPrev, bool kNext8>
SEAMTRACK_AVX2 inline void band_eq_columns(const std::uint8_t* p, std::size_t step, int rows,
                                           int w32, std::size_t uw, const NextBand& next,
                                           std::uint8_t* bm, std::uint16_t* prev_words,
                                           std::uint8_t* masks) {
  int c = 0;
  for (; c + 64 <= w32; c += 64) {
    if constexpr (kNext8)
      prefetch_rows8(p + c, step);
    else
      next.prefetch(static_cast<std::size_t>(c));
    band_eq_step<kFull, kPrev>(p, step, rows, c, uw, bm, prev_words, masks);
    band_eq_step<kFull, kPrev>(p, step, rows, c + 32, uw, bm, prev_words, masks);
  }
  if (c < w32) {
    next.prefetch(static_cast<std::size_t>(c));
    band_eq_step<kFull, kPrev>(p, step, rows, c, uw, bm, prev_words, masks);
  }
}
// One band's columns: band_eq_columns for its kind of band.
template <bool kPrev>
SEAMTRACK_AVX2 inline void band_eq_band(const std::uint8_t* p, std::size_t step, int rows, int w32,
                                        std::size_t uw, const NextBand& next, std::uint8_t* bm,
                                        std::uint16_t* prev_words, std::uint8_t* masks) {
  if (rows != kGatherBand)  // the last band: none after it
    band_eq_columns<false, kPrev, false>(p, step, rows, w32, uw, next, bm, prev_words, masks);
  else if (next.rows == kGatherBand)
    band_eq_columns<true, kPrev, true>(p, step, rows, w32, uw, next, bm, prev_words, masks);
  else
    band_eq_columns<true, kPrev, false>(p, step, rows, w32, uw, next, bm, prev_words, masks);
}

SEAMTRACK_AVX2 void band_pass_eq8(const cv::Mat& img, std::uint8_t* band_max,
                                  std::uint16_t* eq_word, std::uint8_t* masks) {
  const int w = img.cols, h = img.rows;
  const int nb = (h + kGatherBand - 1) / kGatherBand;
  const std::size_t step = img.step[0];
  const auto uw = static_cast<std::size_t>(w);
  const int w32 = w - w % 32;
  for (int b = 0; b < nb; ++b) {
    const int r0 = b * kGatherBand;
    const int rows = std::min(kGatherBand, h - r0);
    const std::uint8_t* p = img.data + static_cast<std::size_t>(r0) * step;
    std::uint8_t* bm = band_max + static_cast<std::size_t>(b) * uw;
    // The previous band's words (band 0 has none: no pointer before the array).
    std::uint16_t* prev_words = b > 0 ? eq_word + static_cast<std::size_t>(b - 1) * uw : nullptr;
    const NextBand next(img, r0, kGatherBand);
    if (b == 0)
      band_eq_band<false>(p, step, rows, w32, uw, next, bm, prev_words, masks);
    else
      band_eq_band<true>(p, step, rows, w32, uw, next, bm, prev_words, masks);
    for (int c = w32; c < w; ++c) {
      unsigned m = 0, mask = 0;
      for (int i = 0; i < rows; ++i)
        m = std::max<unsigned>(m, p[static_cast<std::size_t>(i) * step + c]);
      for (int i = 0; i < rows; ++i)
        mask |= (p[static_cast<std::size_t>(i) * step + c] == m ? 1u : 0u) << i;
      bm[c] = static_cast<std::uint8_t>(m);
      if (b > 0)
        prev_words[c] = static_cast<std::uint16_t>(
            masks[c] | (m == bm[static_cast<std::ptrdiff_t>(c) - w] ? (mask & 0x0fu) << 8 : 0u));
      masks[c] = static_cast<std::uint8_t>(mask);
    }
  }
  // The last band: no band after it.
  std::uint16_t* last_words = eq_word + static_cast<std::size_t>(nb - 1) * uw;
  for (int c = 0; c < w32; c += 32)
    store_eq_words(last_words + c, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(masks + c)),
                   _mm256_setzero_si256());
  for (int c = w32; c < w; ++c) last_words[c] = masks[c];
}

// The candidate tests' pixels of 8 neighbouring columns, column by column:
// the rows r0 .. r0 + 8 chunks - 1 (each clamped into the image) of columns
// c0 .. c0 + 7, one 8 x 8 transpose of 8-byte row loads per chunk of 8 rows,
// so that buf[l * kColumnRows + i] is the pixel of row r0 + i in column
// c0 + l and a lane's 4 consecutive rows are one 4-byte load (ColumnRows).
// The background's and the walks' pixels of a slot are 12 gathers from the
// image, or 4 such loads a lane from the slot's 4 or 5 chunks: fewer
// cycles, though more instructions (a hardware gather is one instruction of
// many micro-operations). More than 8 chunks (lanes whose bands lie far
// apart) measured slower than the gathers; so did chunks fitted to the
// lanes' rows instead of their bands (the rows are known only after the
// band's word, the bands before it).
constexpr int kColumnRows = 64;  // rows held per column (8 chunks)
// Rows j and j + 8 (8 bytes each) of a pair of chunks, row j in the low
// half: p the row j - j % 4 (rows + 0 .. 3: p, p + step, p + 2 step, p +
// step3), q the row 8 below it.
SEAMTRACK_AVX2 SEAMTRACK_INLINE __m256i rows_pair8(const std::uint8_t* p, const std::uint8_t* q,
                                                   std::size_t step, std::size_t step3, int i) {
  const std::size_t off = i == 0 ? 0 : i == 1 ? step : i == 2 ? 2 * step : step3;
  const __m128i lo = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p + off));
  const __m128i hi = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(q + off));
  return _mm256_inserti128_si256(_mm256_castsi128_si256(lo), hi, 1);
}
SEAMTRACK_AVX2 SEAMTRACK_INLINE void transpose_rows8(const cv::Mat& img, int c0, int r0, int chunks,
                                                     std::uint8_t* buf) {
  const int h = img.rows;
  const std::size_t step = img.step[0];
  const std::uint8_t* col0 = img.data + c0;
  const bool inside = r0 >= 0 && r0 + 8 * chunks <= h;
  int t = 0;
  if (inside) {
    // Two chunks a step, one in each 128-bit half: the unpacks below on
    // 256-bit vectors, each lane's 16 rows one 16-byte store.
    // (Four row pointers 4 rows apart and two multiples of the step: the
    // 16 rows' addresses without a register each.)
    const std::size_t step3 = 3 * step, step16 = 16 * step;
    const std::uint8_t* p0 = col0 + static_cast<std::size_t>(r0) * step;
    const std::uint8_t* p4 = p0 + 4 * step;
    const std::uint8_t* p8 = p0 + 8 * step;
    const std::uint8_t* p12 = p8 + 4 * step;
    for (; t + 2 <= chunks; t += 2, p0 += step16, p4 += step16, p8 += step16, p12 += step16) {
      const __m256i y0 = rows_pair8(p0, p8, step, step3, 0);
      const __m256i y1 = rows_pair8(p0, p8, step, step3, 1);
      const __m256i y2 = rows_pair8(p0, p8, step, step3, 2);
      const __m256i y3 = rows_pair8(p0, p8, step, step3, 3);
      const __m256i y4 = rows_pair8(p4, p12, step, step3, 0);
      const __m256i y5 = rows_pair8(p4, p12, step, step3, 1);
      const __m256i y6 = rows_pair8(p4, p12, step, step3, 2);
      const __m256i y7 = rows_pair8(p4, p12, step, step3, 3);
      const __m256i a0 = _mm256_unpacklo_epi8(y0, y1), a1 = _mm256_unpacklo_epi8(y2, y3);
      const __m256i a2 = _mm256_unpacklo_epi8(y4, y5), a3 = _mm256_unpacklo_epi8(y6, y7);
      const __m256i b0 = _mm256_unpacklo_epi16(a0, a1), b1 = _mm256_unpackhi_epi16(a0, a1);
      const __m256i b2 = _mm256_unpacklo_epi16(a2, a3), b3 = _mm256_unpackhi_epi16(a2, a3);
      // Per half: lanes 2m and 2m + 1, 8 rows each; the halves' lane 2m
      // side by side, then lane 2m + 1's.
      const __m256i d01 = _mm256_permute4x64_epi64(_mm256_unpacklo_epi32(b0, b2), 0xd8);
      const __m256i d23 = _mm256_permute4x64_epi64(_mm256_unpackhi_epi32(b0, b2), 0xd8);
      const __m256i d45 = _mm256_permute4x64_epi64(_mm256_unpacklo_epi32(b1, b3), 0xd8);
      const __m256i d67 = _mm256_permute4x64_epi64(_mm256_unpackhi_epi32(b1, b3), 0xd8);
      std::uint8_t* o = buf + 8 * t;
      const auto out = [o](int l) { return reinterpret_cast<__m128i*>(o + l * kColumnRows); };
      _mm_storeu_si128(out(0), _mm256_castsi256_si128(d01));
      _mm_storeu_si128(out(1), _mm256_extracti128_si256(d01, 1));
      _mm_storeu_si128(out(2), _mm256_castsi256_si128(d23));
      _mm_storeu_si128(out(3), _mm256_extracti128_si256(d23, 1));
      _mm_storeu_si128(out(4), _mm256_castsi256_si128(d45));
      _mm_storeu_si128(out(5), _mm256_extracti128_si256(d45, 1));
      _mm_storeu_si128(out(6), _mm256_castsi256_si128(d67));
      _mm_storeu_si128(out(7), _mm256_extracti128_si256(d67, 1));
    }
  }
  for (; t < chunks; ++t) {
    const int rt = r0 + 8 * t;
    // (Named loads: an array of them went through the stack.)
    // (No pointer formed outside the image: the clamped rows where r0 is.)
    const std::uint8_t* p = inside ? col0 + static_cast<std::size_t>(rt) * step : col0;
    const auto at = [&](int i) {
      const std::uint8_t* q =
          inside ? p + static_cast<std::size_t>(i) * step
                 : col0 + static_cast<std::size_t>(std::clamp(rt + i, 0, h - 1)) * step;
      return reinterpret_cast<const __m128i*>(q);
    };
    const __m128i x0 = _mm_loadl_epi64(at(0)), x1 = _mm_loadl_epi64(at(1));
    const __m128i x2 = _mm_loadl_epi64(at(2)), x3 = _mm_loadl_epi64(at(3));
    const __m128i x4 = _mm_loadl_epi64(at(4)), x5 = _mm_loadl_epi64(at(5));
    const __m128i x6 = _mm_loadl_epi64(at(6)), x7 = _mm_loadl_epi64(at(7));
    const __m128i a0 = _mm_unpacklo_epi8(x0, x1), a1 = _mm_unpacklo_epi8(x2, x3);
    const __m128i a2 = _mm_unpacklo_epi8(x4, x5), a3 = _mm_unpacklo_epi8(x6, x7);
    const __m128i b0 = _mm_unpacklo_epi16(a0, a1), b1 = _mm_unpackhi_epi16(a0, a1);
    const __m128i b2 = _mm_unpacklo_epi16(a2, a3), b3 = _mm_unpackhi_epi16(a2, a3);
    const __m128i d01 = _mm_unpacklo_epi32(b0, b2), d23 = _mm_unpackhi_epi32(b0, b2);
    const __m128i d45 = _mm_unpacklo_epi32(b1, b3), d67 = _mm_unpackhi_epi32(b1, b3);
    double* o = reinterpret_cast<double*>(buf + 8 * t);
    constexpr int kStep = kColumnRows / static_cast<int>(sizeof(double));
    _mm_storel_pd(o, _mm_castsi128_pd(d01));
    _mm_storeh_pd(o + kStep, _mm_castsi128_pd(d01));
    _mm_storel_pd(o + 2 * kStep, _mm_castsi128_pd(d23));
    _mm_storeh_pd(o + 3 * kStep, _mm_castsi128_pd(d23));
    _mm_storel_pd(o + 4 * kStep, _mm_castsi128_pd(d45));
    _mm_storeh_pd(o + 5 * kStep, _mm_castsi128_pd(d45));
    _mm_storel_pd(o + 6 * kStep, _mm_castsi128_pd(d67));
    _mm_storeh_pd(o + 7 * kStep, _mm_castsi128_pd(d67));
  }
}
// Per lane the word of band_pass_eq8 (eq_base) of its band (band, clamped
// to 0 and up) and column (cols); w_v the image's width.
SEAMTRACK_AVX2 SEAMTRACK_INLINE __m256i band_words(const int* eq_base, __m256i band, __m256i w_v,
                                                   __m256i cols) {
  const __m256i word_off =
      _mm256_slli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(band, w_v), cols), 1);
  return _mm256_and_si256(_mm256_i32gather_epi32(eq_base, word_off, 1), _mm256_set1_epi32(0xffff));
}
// Per lane l the 4 bytes of rows r_l .. r_l + 3 from transpose_rows8's
// buffer (row r0 its first; a lane's offset clamped into the rows written,
// which matters only for lanes that keep nothing), row r_l in the low byte.
struct ColumnRows {
  const std::uint8_t* buf;
  __m256i r0, max_off, lane_off;
};
SEAMTRACK_AVX2 SEAMTRACK_INLINE __m256i column_rows4(const ColumnRows& cr, __m256i r) {
  const __m256i off = _mm256_add_epi32(
      _mm256_min_epi32(_mm256_max_epi32(_mm256_sub_epi32(r, cr.r0), _mm256_setzero_si256()),
                       cr.max_off),
      cr.lane_off);
  // (Unsigned: the offsets are not negative, no sign extension.)
  alignas(32) std::uint32_t o[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(o), off);
  int v[8];
  for (int l = 0; l < 8; ++l) std::memcpy(&v[l], cr.buf + o[l], sizeof v[l]);
  return _mm256_setr_epi32(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]);
}
SEAMTRACK_AVX2 SEAMTRACK_INLINE __m256i byte_of(__m256i v, int i) {
  return _mm256_and_si256(_mm256_srli_epi32(v, 8 * i), _mm256_set1_epi32(0xff));
}
// Per 8-bit lane mask: the set lanes' indices first (a permutation that
// packs them to the front), and their count.
struct LaneCompress {
  alignas(8) std::uint8_t order[256][8];
  std::uint8_t count[256];
  LaneCompress() : order{}, count{} {
    for (int m = 0; m < 256; ++m) {
      int n = 0;
      for (int l = 0; l < 8; ++l)
        if ((m >> l) & 1) order[m][n++] = static_cast<std::uint8_t>(l);
      count[m] = static_cast<std::uint8_t>(n);
    }
  }
};
const LaneCompress kLaneCompress;
SEAMTRACK_AVX2 SEAMTRACK_INLINE int min_lane(__m256i v) {
  __m128i x = _mm_min_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  x = _mm_min_epi32(x, _mm_shuffle_epi32(x, 0x4e));
  return _mm_cvtsi128_si32(_mm_min_epi32(x, _mm_shuffle_epi32(x, 0xb1)));
}
SEAMTRACK_AVX2 SEAMTRACK_INLINE int max_lane(__m256i v) {
  __m128i x = _mm_max_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  x = _mm_max_epi32(x, _mm_shuffle_epi32(x, 0x4e));
  return _mm_cvtsi128_si32(_mm_max_epi32(x, _mm_shuffle_epi32(x, 0xb1)));
}

// run()'s pass ahead of its counting sort, 8 columns a step: per column
// its chosen candidate's half window (gaussian_half_fit's float operations:
// 1.2 * width + 1, truncated, clamped to 2 .. hw), or no_fit where the
// column has none, and the candidate's row, background and contrast, the
// candidates' fields gathered at their byte offsets (a column without one
// reads its first candidate's and keeps nothing of it). Returns the columns
// done, a multiple of 8; the rest is run()'s, column by column.
struct ChosenFields {
  const std::uint8_t* cands;  // the candidates, kmax a column
  int cand_bytes, kmax;
  int width_at, row_at, background_at, contrast_at;  // the fields' byte offsets
};
SEAMTRACK_AVX2 int chosen_fields8(const ChosenFields& f, const std::int8_t* choice, int w, int hw,
                                  int no_fit, std::int8_t* half_fit, int* row, float* bg,
                                  float* contrast) {
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i column_bytes = _mm256_set1_epi32(f.kmax * f.cand_bytes);
  const __m256i cand_bytes = _mm256_set1_epi32(f.cand_bytes);
  const __m256 scale = _mm256_set1_ps(1.2f), one = _mm256_set1_ps(1.0f);
  const __m256i lo = _mm256_set1_epi32(2), hi = _mm256_set1_epi32(hw);
  const __m256i none = _mm256_set1_epi32(no_fit);
  const auto* width_p = reinterpret_cast<const float*>(f.cands + f.width_at);
  const auto* row_p = reinterpret_cast<const int*>(f.cands + f.row_at);
  const auto* bg_p = reinterpret_cast<const float*>(f.cands + f.background_at);
  const auto* contrast_p = reinterpret_cast<const float*>(f.cands + f.contrast_at);
  int c = 0;
  for (; c + 8 <= w; c += 8) {
    const __m256i k =
        _mm256_cvtepi8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(choice + c)));
    const __m256i missing = _mm256_cmpgt_epi32(_mm256_setzero_si256(), k);
    const __m256i at = _mm256_add_epi32(
        _mm256_mullo_epi32(_mm256_add_epi32(_mm256_set1_epi32(c), lane), column_bytes),
        _mm256_mullo_epi32(_mm256_max_epi32(k, _mm256_setzero_si256()), cand_bytes));
    const __m256 width = _mm256_i32gather_ps(width_p, at, 1);
    // The row is an int16 (little-endian: the low half of the 4 bytes read).
    const __m256i row16 = _mm256_i32gather_epi32(row_p, at, 1);
    const __m256i r = _mm256_srai_epi32(_mm256_slli_epi32(row16, 16), 16);
    const __m256i fit = _mm256_min_epi32(
        _mm256_max_epi32(_mm256_cvttps_epi32(_mm256_add_ps(_mm256_mul_ps(scale, width), one)), lo),
        hi);
    const __m256i hf = _mm256_blendv_epi8(fit, none, missing);
    const __m128i h16 =
        _mm_packs_epi32(_mm256_castsi256_si128(hf), _mm256_extracti128_si256(hf, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(half_fit + c), _mm_packs_epi16(h16, h16));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(row + c), r);
    _mm256_storeu_ps(bg + c, _mm256_i32gather_ps(bg_p, at, 1));
    _mm256_storeu_ps(contrast + c, _mm256_i32gather_ps(contrast_p, at, 1));
  }
  return c;
}

}  // namespace

template <bool kEnding>
SEAMTRACK_AVX2 int StripeExtractor::gather_columns(const cv::Mat& img, const CandidateLimits& lim,
                                                   int* strongest_out, int begin, int end) {
  constexpr int kLanes8 = 8;
  constexpr int kWalk = 4;
  constexpr int kNoRow = -1000;  // an accepted row that is none (duplicate test)
  const int w = img.cols, h = img.rows;
  const auto step = static_cast<std::ptrdiff_t>(img.step[0]);
  const auto uw = static_cast<std::size_t>(w);
  const int kmax = kmax_;
  const __m256i zero = _mm256_setzero_si256();
  const __m256i one = _mm256_set1_epi32(1);
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i h_v = _mm256_set1_epi32(h);
  const __m256i w_v = _mm256_set1_epi32(w);
  const auto* eq_base = reinterpret_cast<const int*>(band_eq_.data());
  GatherImage g{reinterpret_cast<const int*>(kEnding ? img.data + (begin - 3) : img.data),
                _mm256_set1_epi32(static_cast<int>(step)), zero, _mm256_set1_epi32(h - 1), zero};
  // transpose_rows8's buffer; the rows each side of a band the tests read.
  alignas(32) std::uint8_t column_buf[kLanes8 * kColumnRows];
  constexpr int kNoBand = std::numeric_limits<int>::max();
  const int reach = std::max(lim.hw, kWalk);
  const __m256i lane_off = _mm256_mullo_epi32(lane, _mm256_set1_epi32(kColumnRows));
  int strongest_count = *strongest_out;
  // (Locals: the byte stores of the counts may alias any member.)
  Candidate* cands = cand_.data();
  std::uint8_t* cand_count = cand_count_.data();
  float* strongest_arr = strongest_.data();
  const std::uint16_t* floor_arr = floor_.data();
  const std::uint16_t* top_val = top_val_.data();
  const std::int16_t* top_band = top_band_.data();
  for (int c0 = begin; c0 < end; c0 += kLanes8) {
    g.cols = _mm256_add_epi32(_mm256_set1_epi32(c0), lane);
    if constexpr (kEnding) g.px_cols = _mm256_add_epi32(_mm256_set1_epi32(c0 - begin), lane);
    const __m256 column_floor = _mm256_cvtepi32_ps(
        _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(floor_arr + c0))));
    __m256i count = zero;
    // Each lane's next slot in cand_, in bytes: its column's first plus
    // count_bytes.
    const __m256i slot_base =
        _mm256_mullo_epi32(g.cols, _mm256_set1_epi32(kmax * static_cast<int>(sizeof(Candidate))));
    __m256i count_bytes = zero;
    __m256 strongest = _mm256_setzero_ps();
    __m256i accepted_row[8];
    __m256i next_eq = zero;  // the next slot's band words, where next_gathered
    bool next_gathered = false;
    for (int k = 0; k < kmax; ++k) {
      const std::size_t idx = static_cast<std::size_t>(k) * uw + static_cast<std::size_t>(c0);
      const __m256i band_value =
          _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(top_val + idx)));
      const __m256i band_index =
          _mm256_cvtepi16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(top_band + idx)));
      const __m256 best = _mm256_cvtepi32_ps(band_value);
      // A column stops at its first slot below the peak threshold or empty;
      // the slots are sorted, so a lane that stops stays stopped.
      const __m256i live =
          _mm256_andnot_si256(lt_ps(best, splat_ps(lim.thr_peak_low)),
                              _mm256_cmpgt_epi32(band_index, _mm256_set1_epi32(-1)));
      if (_mm256_movemask_ps(as_ps(live)) == 0) break;
      const __m256i low_spread = _mm256_and_si256(
          lt_ps(best, splat_ps(lim.thr_peak)),
          lt_ps(_mm256_sub_ps(best, column_floor), splat_ps(lim.thr_contrast_low)));
      __m256i ok = _mm256_andnot_si256(low_spread, live);
      // Peak row: the rows of the band and the half band after it holding
      // the band's maximum, a bit each (band_pass_eq8's word).
      const __m256i band_c = _mm256_max_epi32(band_index, zero);
      const __m256i r0 = _mm256_slli_epi32(band_c, 3);
      const __m256i eq = next_gathered ? next_eq : band_words(eq_base, band_c, w_v, g.cols);
      // The next slot's words asked for now where it has a live lane: its
      // gather no longer waits for this slot's tests, whose branches on the
      // weaker slots' irregular lanes are often mispredicted (hard frames
      // 0.7 us faster; a slot no lane reaches costs its two loads).
      next_gathered = false;
      if (k + 1 < kmax) {
        const std::size_t next_idx = idx + uw;
        const __m256i next_value = _mm256_cvtepu16_epi32(
            _mm_loadu_si128(reinterpret_cast<const __m128i*>(top_val + next_idx)));
        const __m256i next_index = _mm256_cvtepi16_epi32(
            _mm_loadu_si128(reinterpret_cast<const __m128i*>(top_band + next_idx)));
        const __m256i next_live =
            _mm256_andnot_si256(lt_ps(_mm256_cvtepi32_ps(next_value), splat_ps(lim.thr_peak_low)),
                                _mm256_cmpgt_epi32(next_index, _mm256_set1_epi32(-1)));
        if (_mm256_movemask_ps(as_ps(next_live)) != 0) {
          next_eq = band_words(eq_base, _mm256_max_epi32(next_index, zero), w_v, g.cols);
          next_gathered = true;
        }
      }
      // The band holds its maximum; bit kGatherBand keeps a stopped lane's
      // first row inside the window.
      const __m256i in_band = _mm256_or_si256(_mm256_and_si256(eq, _mm256_set1_epi32(0xff)),
                                              _mm256_set1_epi32(1 << kGatherBand));
      const __m256i f = ctz8(in_band);
      const __m256i first = _mm256_add_epi32(r0, f);
      const __m256i last =
          _mm256_sub_epi32(_mm256_add_epi32(first, cto8(_mm256_srlv_epi32(eq, f))), one);
      const __m256i row = _mm256_srai_epi32(_mm256_add_epi32(first, last), 1);
      __m256i dup = zero;
      for (int j = 0; j < k; ++j)
        dup = _mm256_or_si256(
            dup, _mm256_cmpgt_epi32(_mm256_set1_epi32(3),
                                    _mm256_abs_epi32(_mm256_sub_epi32(accepted_row[j], row))));
      ok = _mm256_andnot_si256(dup, ok);
      // No lane keeps a candidate in this slot: nothing of it is kept (a
      // lane's slot is written only to be kept where it passes), so the
      // tests below, their gathers and the writes are skipped.
      if (_mm256_movemask_ps(as_ps(ok)) == 0) {
        accepted_row[k] = _mm256_set1_epi32(kNoRow);
        continue;
      }
      // The pixels the tests below read: of a kept lane with band b, rows
      // lo .. hi + 2 (hi - 1's 4 bytes) and first - 4 .. last + 4, all within
      // 8 b - reach .. 8 b + reach + 11 (8 b <= first <= row <= first + 5,
      // last <= 8 b + 11). In the first slot from the kept lanes' bands' rows
      // transposed (transpose_rows8) where these span at most kColumnRows
      // rows, else gathered from the image. The other slots always gather:
      // their lanes hold what is left of a column beside its strongest line
      // (spatter, a ghost line, a dim second surface), rows apart from lane
      // to lane and few of them kept (most fail the contrast test, next),
      // where the chunks cost more than the gathers (hard frames, whose
      // columns test a second band in over half: 0.5 us a frame less).
      bool transposed = false;
      int span_rows = 0, band_lo = 0;
      if (k == 0) {
        band_lo = min_lane(_mm256_blendv_epi8(_mm256_set1_epi32(kNoBand), band_c, ok));
        const int band_hi = max_lane(_mm256_blendv_epi8(_mm256_set1_epi32(-1), band_c, ok));
        span_rows = kGatherBand * (band_hi - band_lo) + 2 * reach + 12;
        transposed = span_rows <= kColumnRows;
      }
      ColumnRows cr{};
      if (transposed) {
        const int chunks = (span_rows + 7) / 8;
        const int first_row = kGatherBand * band_lo - reach;
        transpose_rows8(img, c0, first_row, chunks, column_buf);
        cr = ColumnRows{column_buf, _mm256_set1_epi32(first_row), _mm256_set1_epi32(8 * chunks - 4),
                        lane_off};
      }
      // Local background: the lower of the two window ends (mean of 2 pixels).
      const __m256i lo = _mm256_max_epi32(zero, add_i(row, -lim.hw));
      const __m256i hi = _mm256_min_epi32(g.last_row, add_i(row, lim.hw));
      __m256i sum_lo, sum_hi;
      if (transposed) {
        const __m256i at_lo = column_rows4(cr, lo), at_hi = column_rows4(cr, add_i(hi, -1));
        sum_lo = _mm256_add_epi32(byte_of(at_lo, 0), byte_of(at_lo, 1));
        sum_hi = _mm256_add_epi32(byte_of(at_hi, 1), byte_of(at_hi, 0));
      } else {
        sum_lo = _mm256_add_epi32(gather_px<kEnding>(g, lo), gather_px<kEnding>(g, add_i(lo, 1)));
        sum_hi = _mm256_add_epi32(gather_px<kEnding>(g, hi), gather_px<kEnding>(g, add_i(hi, -1)));
      }
      const __m256 bg = _mm256_cvtepi32_ps(_mm256_srai_epi32(_mm256_min_epi32(sum_lo, sum_hi), 1));
      const __m256 contrast = _mm256_sub_ps(best, bg);
      ok = _mm256_andnot_si256(lt_ps(contrast, splat_ps(lim.thr_contrast_low)), ok);
      if (_mm256_movemask_ps(as_ps(ok)) == 0) {  // (as above)
        accepted_row[k] = _mm256_set1_epi32(kNoRow);
        continue;
      }
      const __m256 half =
          _mm256_mul_ps(splat_ps(0.5f), _mm256_add_ps(best, _mm256_min_ps(column_floor, bg)));
      const __m256i half_ceil =
          _mm256_srai_epi32(add_i(_mm256_cvttps_epi32(_mm256_mul_ps(splat_ps(4.0f), half)), 3), 2);
      const __m256i below_half = add_i(half_ceil, -1);  // p >= half_ceil: p > half_ceil - 1
      __m256i down = zero, up = zero;
      // Rows first - 1 - j, last + 1 + j: gathered, clamped to lo and hi;
      // transposed, the 4 rows each side unclamped: a row beyond lo or hi
      // is a walk's step beyond room_lo or room_hi, which the steps below
      // do not take, and its pixel is used below only where need_a0 or
      // need_b1 reads the row past the walk's end again from the image. (So
      // rows 3 and 4 come with rows 1 and 2, where gathered they come only
      // where a lane's walk passed 2: the same steps.)
      __m256i px_down[kWalk], px_up[kWalk];
      // Transposed: rows first - 4 .. first - 1 (px_down[3 - i] in byte i)
      // and last + 1 .. last + 4 (px_up[i] in byte i).
      __m256i below = zero, above = zero;
      if (transposed) {
        below = column_rows4(cr, add_i(first, -kWalk));
        above = column_rows4(cr, add_i(last, 1));
        // A row reaches half where its byte p >= half_ceil (0 .. 255, as
        // the pixels: half is at most the band's maximum), all 4 bytes of a
        // lane at once (max(p, h) == p); each byte's mask keeps its bit of
        // down (up) and the bytes' sum (no carries) is the lane's bits.
        const __m256i hc_bytes = _mm256_shuffle_epi8(
            half_ceil, _mm256_setr_epi8(0, 0, 0, 0, 4, 4, 4, 4, 8, 8, 8, 8, 12, 12, 12, 12, 0, 0, 0,
                                        0, 4, 4, 4, 4, 8, 8, 8, 8, 12, 12, 12, 12));
        const __m256i reach_dn = _mm256_cmpeq_epi8(_mm256_max_epu8(below, hc_bytes), below);
        const __m256i reach_up = _mm256_cmpeq_epi8(_mm256_max_epu8(above, hc_bytes), above);
        const __m256i byte_sum = _mm256_set1_epi32(0x01010101);
        down = _mm256_srli_epi32(
            _mm256_mullo_epi32(_mm256_and_si256(reach_dn, _mm256_set1_epi32(0x01020408)), byte_sum),
            24);
        up = _mm256_srli_epi32(
            _mm256_mullo_epi32(_mm256_and_si256(reach_up, _mm256_set1_epi32(0x08040201)), byte_sum),
            24);
      }
      for (int j = 0; j < kWalk && !transposed; ++j) {
        if (j == 2) {
          // Rows 3 and 4 each side only where a kept lane's walk passed the
          // first 2 (else every kept lane's walk ends within 2 rows whatever
          // they hold).
          const __m256i three = _mm256_set1_epi32(3);
          const __m256i walk_on = _mm256_and_si256(
              ok, _mm256_or_si256(_mm256_cmpeq_epi32(_mm256_and_si256(down, three), three),
                                  _mm256_cmpeq_epi32(_mm256_and_si256(up, three), three)));
          if (_mm256_movemask_ps(as_ps(walk_on)) == 0) {
            px_down[2] = px_down[3] = px_down[1];
            px_up[2] = px_up[3] = px_up[1];
            break;
          }
        }
        const __m256i ra = _mm256_max_epi32(add_i(first, -1 - j), lo);
        const __m256i rb = _mm256_min_epi32(add_i(last, 1 + j), hi);
        const __m256i bit = _mm256_set1_epi32(1 << j);
        px_down[j] = gather_px<kEnding>(g, ra);
        px_up[j] = gather_px<kEnding>(g, rb);
        down = _mm256_or_si256(down,
                               _mm256_and_si256(_mm256_cmpgt_epi32(px_down[j], below_half), bit));
        up = _mm256_or_si256(up, _mm256_and_si256(_mm256_cmpgt_epi32(px_up[j], below_half), bit));
      }
      const __m256i room_lo = _mm256_max_epi32(zero, _mm256_sub_epi32(first, lo));
      const __m256i room_hi = _mm256_max_epi32(zero, _mm256_sub_epi32(hi, last));
      const __m256i step_lo = _mm256_min_epi32(cto8(down), room_lo);
      const __m256i step_hi = _mm256_min_epi32(cto8(up), room_hi);
      __m256i a = _mm256_sub_epi32(first, step_lo);
      __m256i b = _mm256_add_epi32(last, step_hi);
      // A wide line (all 4 rows reach half): the walk on, row by row (rare).
      const __m256i wide =
          _mm256_and_si256(ok, _mm256_or_si256(_mm256_cmpeq_epi32(a, add_i(first, -kWalk)),
                                               _mm256_cmpeq_epi32(b, add_i(last, kWalk))));
      if (_mm256_movemask_ps(as_ps(wide)) != 0) {
        // Every lane still walking one row a step, both sides at once, one
        // gather a side: the same rows as a walk lane by lane, whose loop
        // ends (a branch each, per lane and side) were mispredicted on the
        // spatter and wide lines of hard frames (1.3 us a frame).
        __m256i walk_dn =
            _mm256_and_si256(_mm256_and_si256(wide, _mm256_cmpeq_epi32(a, add_i(first, -kWalk))),
                             _mm256_cmpgt_epi32(a, lo));
        __m256i walk_up =
            _mm256_and_si256(_mm256_and_si256(wide, _mm256_cmpeq_epi32(b, add_i(last, kWalk))),
                             _mm256_cmpgt_epi32(hi, b));
        while (_mm256_movemask_ps(as_ps(_mm256_or_si256(walk_dn, walk_up))) != 0) {
          // (p >= half_ceil as p > below_half; a step's mask is -1)
          walk_dn = _mm256_and_si256(
              walk_dn, _mm256_cmpgt_epi32(gather_px<kEnding>(g, add_i(a, -1)), below_half));
          walk_up = _mm256_and_si256(
              walk_up, _mm256_cmpgt_epi32(gather_px<kEnding>(g, add_i(b, 1)), below_half));
          a = _mm256_add_epi32(a, walk_dn);
          b = _mm256_sub_epi32(b, walk_up);
          walk_dn = _mm256_and_si256(walk_dn, _mm256_cmpgt_epi32(a, lo));
          walk_up = _mm256_and_si256(walk_up, _mm256_cmpgt_epi32(hi, b));
        }
      }
      // Half-maximum crossings, linearly interpolated. The pixels at the
      // crossings are the walk's: row first - n (n = step_lo) is px_down[n - 1]
      // or, at n = 0, a row holding the band's maximum (best); row
      // first - n - 1 is px_down[n] while n < 4 and the walk did not stop at
      // lo (the same on the other side). Only the wide lanes (moved on
      // beyond the walk) and the lanes whose crossing lies next to a window
      // end read the image again.
      __m256i pa1, pa0, pb0, pb1;
      {
        if (transposed) {
          // The same pixels from the rows' bytes, shifted by the steps:
          // pa1 = px_down[step_lo - 1] (byte 4 - step_lo), pa0 =
          // px_down[step_lo % 4] (byte 3 - step_lo % 4), pb0 =
          // px_up[step_hi - 1], pb1 = px_up[step_hi % 4]; at a step of 0
          // pa1 and pb0 are the band's maximum (the shift of 32 or more
          // gives 0 there).
          const __m256i ff = _mm256_set1_epi32(0xff), three = _mm256_set1_epi32(3);
          const __m256i lo8 = _mm256_slli_epi32(step_lo, 3), hi8 = _mm256_slli_epi32(step_hi, 3);
          pa1 = _mm256_blendv_epi8(
              _mm256_and_si256(
                  _mm256_srlv_epi32(below, _mm256_sub_epi32(_mm256_set1_epi32(32), lo8)), ff),
              band_value, _mm256_cmpeq_epi32(step_lo, zero));
          pa0 = _mm256_and_si256(
              _mm256_srlv_epi32(
                  below, _mm256_sub_epi32(_mm256_set1_epi32(24),
                                          _mm256_slli_epi32(_mm256_and_si256(step_lo, three), 3))),
              ff);
          pb0 = _mm256_blendv_epi8(_mm256_and_si256(_mm256_srlv_epi32(above, add_i(hi8, -8)), ff),
                                   band_value, _mm256_cmpeq_epi32(step_hi, zero));
          pb1 = _mm256_and_si256(
              _mm256_srlv_epi32(above, _mm256_slli_epi32(_mm256_and_si256(step_hi, three), 3)), ff);
        } else {
          pa1 = band_value;
          pb0 = band_value;
          pa0 = px_down[0];
          pb1 = px_up[0];
#pragma GCC unroll 4
          for (int j = 1; j <= kWalk; ++j) {
            const __m256i at_lo = _mm256_cmpeq_epi32(step_lo, _mm256_set1_epi32(j));
            const __m256i at_hi = _mm256_cmpeq_epi32(step_hi, _mm256_set1_epi32(j));
            pa1 = _mm256_blendv_epi8(pa1, px_down[j - 1], at_lo);
            pb0 = _mm256_blendv_epi8(pb0, px_up[j - 1], at_hi);
            if (j < kWalk) {
              pa0 = _mm256_blendv_epi8(pa0, px_down[j], at_lo);
              pb1 = _mm256_blendv_epi8(pb1, px_up[j], at_hi);
            }
          }
        }
        // a - 1 outside the walk's rows: the walk stopped at lo (a = lo) or
        // ran all 4 rows (wide; a may have moved on). Only where the value
        // is used: a > 0 (use_lo), b + 1 < h (use_hi), ok.
        const __m256i four = _mm256_set1_epi32(kWalk);
        const __m256i need_a0 =
            _mm256_and_si256(_mm256_and_si256(ok, _mm256_cmpgt_epi32(a, zero)),
                             _mm256_or_si256(_mm256_or_si256(_mm256_cmpeq_epi32(step_lo, room_lo),
                                                             _mm256_cmpeq_epi32(step_lo, four)),
                                             wide));
        const __m256i need_b1 =
            _mm256_and_si256(_mm256_and_si256(ok, _mm256_cmpgt_epi32(h_v, add_i(b, 1))),
                             _mm256_or_si256(_mm256_or_si256(_mm256_cmpeq_epi32(step_hi, room_hi),
                                                             _mm256_cmpeq_epi32(step_hi, four)),
                                             wide));
        if (_mm256_movemask_ps(as_ps(wide)) != 0) {
          pa1 = gather_px<kEnding>(g, a);
          pb0 = gather_px<kEnding>(g, b);
        }
        if (_mm256_movemask_ps(as_ps(need_a0)) != 0) pa0 = gather_px<kEnding>(g, add_i(a, -1));
        if (_mm256_movemask_ps(as_ps(need_b1)) != 0) pb1 = gather_px<kEnding>(g, add_i(b, 1));
      }
      const __m256 a_f = _mm256_cvtepi32_ps(a), b_f = _mm256_cvtepi32_ps(b);
      const __m256 va0 = _mm256_cvtepi32_ps(pa0);
      const __m256 va1 = _mm256_cvtepi32_ps(pa1);
      const __m256 vb0 = _mm256_cvtepi32_ps(pb0);
      const __m256 vb1 = _mm256_cvtepi32_ps(pb1);
      const __m256i use_lo = _mm256_and_si256(_mm256_cmpgt_epi32(a, zero), lt_ps(va0, va1));
      const __m256i use_hi =
          _mm256_and_si256(_mm256_cmpgt_epi32(h_v, add_i(b, 1)), lt_ps(vb1, vb0));
      const __m256 x_lo = _mm256_blendv_ps(
          _mm256_sub_ps(a_f, splat_ps(0.5f)),
          _mm256_add_ps(_mm256_cvtepi32_ps(add_i(a, -1)),
                        _mm256_div_ps(_mm256_sub_ps(half, va0), _mm256_sub_ps(va1, va0))),
          as_ps(use_lo));
      const __m256 x_hi = _mm256_blendv_ps(
          _mm256_add_ps(b_f, splat_ps(0.5f)),
          _mm256_add_ps(b_f, _mm256_div_ps(_mm256_sub_ps(vb0, half), _mm256_sub_ps(vb0, vb1))),
          as_ps(use_hi));
      const __m256 fwhm = _mm256_sub_ps(x_hi, x_lo);
      ok = _mm256_andnot_si256(_mm256_or_si256(lt_ps(fwhm, splat_ps(lim.min_width)),
                                               lt_ps(splat_ps(lim.max_width), fwhm)),
                               ok);
      // Spread lines pass on their integrated light (find_candidates_columns).
      const __m256 spread = _mm256_mul_ps(fwhm, splat_ps(lim.inv_ref_fwhm));
      const __m256i spread_line =
          as_si(_mm256_cmp_ps(spread, splat_ps(lim.spread_min), _CMP_GE_OQ));
      const __m256i weak = _mm256_or_si256(lt_ps(contrast, splat_ps(lim.thr_contrast)),
                                           lt_ps(best, splat_ps(lim.thr_peak)));
      const __m256i short_light = _mm256_or_si256(
          _mm256_or_si256(_mm256_xor_si256(spread_line, _mm256_set1_epi32(-1)),
                          lt_ps(_mm256_mul_ps(contrast, spread), splat_ps(lim.thr_contrast))),
          lt_ps(_mm256_mul_ps(best, spread), splat_ps(lim.thr_peak)));
      ok = _mm256_andnot_si256(_mm256_and_si256(weak, short_light), ok);
      const __m256 strength =
          _mm256_blendv_ps(contrast, _mm256_mul_ps(contrast, spread), as_ps(spread_line));
      accepted_row[k] = _mm256_blendv_epi8(_mm256_set1_epi32(kNoRow), row, ok);
      strongest = _mm256_blendv_ps(strongest, _mm256_max_ps(contrast, strongest), as_ps(ok));
      // Each lane's candidate into its column's next slot (written always;
      // kept where ok: the count moves on).
      // The lanes' candidates transposed in registers: lane l's fields
      // {peak_value, contrast, width_px, background} in one 16-byte store,
      // {strength, row} (the row as 32 bits: its low half the int16 field,
      // the high half on the struct's padding) in one 8-byte store.
      static_assert(sizeof(Candidate) == 24 && offsetof(Candidate, strength) == 16 &&
                    offsetof(Candidate, row) == 20);
      const __m256 t0 = _mm256_unpacklo_ps(best, contrast);  // b0 c0 b1 c1 | b4 c4 b5 c5
      const __m256 t1 = _mm256_unpackhi_ps(best, contrast);  // b2 c2 b3 c3 | b6 c6 b7 c7
      const __m256 t2 = _mm256_unpacklo_ps(fwhm, bg);
      const __m256 t3 = _mm256_unpackhi_ps(fwhm, bg);
      const __m256 q0 = _mm256_shuffle_ps(t0, t2, 0x44);              // lanes 0 | 4
      const __m256 q1 = _mm256_shuffle_ps(t0, t2, 0xee);              // lanes 1 | 5
      const __m256 q2 = _mm256_shuffle_ps(t1, t3, 0x44);              // lanes 2 | 6
      const __m256 q3 = _mm256_shuffle_ps(t1, t3, 0xee);              // lanes 3 | 7
      const __m256 sr_lo = _mm256_unpacklo_ps(strength, as_ps(row));  // lanes 0, 1 | 4, 5
      const __m256 sr_hi = _mm256_unpackhi_ps(strength, as_ps(row));  // lanes 2, 3 | 6, 7
      // (Byte offsets, unsigned: no sign extension or scaling a lane.)
      alignas(32) std::uint32_t slot[8];
      _mm256_store_si256(reinterpret_cast<__m256i*>(slot),
                         _mm256_add_epi32(slot_base, count_bytes));
      const auto at = [cands, &slot](int l) {
        return reinterpret_cast<float*>(reinterpret_cast<unsigned char*>(cands) + slot[l]);
      };
      const __m128 sr_lo4 = _mm256_extractf128_ps(sr_lo, 1);
      const __m128 sr_hi4 = _mm256_extractf128_ps(sr_hi, 1);
      _mm_storeu_ps(at(0), _mm256_castps256_ps128(q0));
      _mm_storel_pi(reinterpret_cast<__m64*>(at(0) + 4), _mm256_castps256_ps128(sr_lo));
      _mm_storeu_ps(at(1), _mm256_castps256_ps128(q1));
      _mm_storeh_pi(reinterpret_cast<__m64*>(at(1) + 4), _mm256_castps256_ps128(sr_lo));
      _mm_storeu_ps(at(2), _mm256_castps256_ps128(q2));
      _mm_storel_pi(reinterpret_cast<__m64*>(at(2) + 4), _mm256_castps256_ps128(sr_hi));
      _mm_storeu_ps(at(3), _mm256_castps256_ps128(q3));
      _mm_storeh_pi(reinterpret_cast<__m64*>(at(3) + 4), _mm256_castps256_ps128(sr_hi));
      _mm_storeu_ps(at(4), _mm256_extractf128_ps(q0, 1));
      _mm_storel_pi(reinterpret_cast<__m64*>(at(4) + 4), sr_lo4);
      _mm_storeu_ps(at(5), _mm256_extractf128_ps(q1, 1));
      _mm_storeh_pi(reinterpret_cast<__m64*>(at(5) + 4), sr_lo4);
      _mm_storeu_ps(at(6), _mm256_extractf128_ps(q2, 1));
      _mm_storel_pi(reinterpret_cast<__m64*>(at(6) + 4), sr_hi4);
      _mm_storeu_ps(at(7), _mm256_extractf128_ps(q3, 1));
      _mm_storeh_pi(reinterpret_cast<__m64*>(at(7) + 4), sr_hi4);
      count = _mm256_sub_epi32(count, ok);
      count_bytes = _mm256_add_epi32(
          count_bytes,
          _mm256_and_si256(ok, _mm256_set1_epi32(static_cast<int>(sizeof(Candidate)))));
    }
    // The counts (0..8) as bytes in one store; each column with a
    // candidate appends its strongest contrast (written always, kept where
    // the column has one).
    const __m128i count16 =
        _mm_packs_epi32(_mm256_castsi256_si128(count), _mm256_extracti128_si256(count, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(cand_count + c0),
                     _mm_packus_epi16(count16, count16));
    // (The lanes with one moved to the front by a permutation: 8 floats
    // stored at the count, which is at most c0.)
    const auto has =
        static_cast<unsigned>(_mm256_movemask_ps(as_ps(_mm256_cmpgt_epi32(count, zero))));
    const __m256i order = _mm256_cvtepu8_epi32(
        _mm_loadl_epi64(reinterpret_cast<const __m128i*>(kLaneCompress.order[has])));
    _mm256_storeu_ps(strongest_arr + strongest_count, _mm256_permutevar8x32_ps(strongest, order));
    strongest_count += kLaneCompress.count[has];
  }
  *strongest_out = strongest_count;
  return end;
}
SEAMTRACK_AVX2 int StripeExtractor::find_candidates_gather(const cv::Mat& img,
                                                           const CandidateLimits& lim,
                                                           int* strongest_out) {
  const int w = img.cols, h = img.rows;
  const auto step = static_cast<std::ptrdiff_t>(img.step[0]);
  // Every gather reads 4 bytes from a pixel's address: only groups of
  // columns whose last row's reads end inside the image's allocation, and
  // offsets that fit 32 bits; then one group of the last columns with the
  // 4 bytes that end at each pixel (kEnding), the rest column by column.
  const std::ptrdiff_t last_row_off = static_cast<std::ptrdiff_t>(h - 1) * step;
  if (last_row_off + w + 3 > std::numeric_limits<std::int32_t>::max()) return 0;
  const std::ptrdiff_t room = img.datalimit - (img.data + last_row_off);
  const int safe_cols = static_cast<int>(std::clamp<std::ptrdiff_t>(room - 3, 0, w));
  const int end = safe_cols / 8 * 8;
  int done = gather_columns<false>(img, lim, strongest_out, 0, end);
  if (end >= 8 && end + 8 <= w) done = gather_columns<true>(img, lim, strongest_out, end, end + 8);
  return done;
}

#endif  // SEAMTRACK_STRIPE_GATHER

// ------------------------------------------------------------ extractor ----

StripeExtractor::StripeExtractor(const StripeParams& params, int max_width, int max_height)
    : params_(params), max_width_(max_width), max_height_(max_height) {
  if (const std::string e = params.validate(); !e.empty())
    throw std::invalid_argument("stripe parameters: " + e);
  if (max_width < 1 || max_height < 2 || max_height > 32767)
    throw std::invalid_argument(
        "stripe extractor: the largest ROI must be at least 1 x 2 and at most 32767 rows");
#if SEAMTRACK_STRIPE_GATHER
  gather_ = params.use_avx2 && __builtin_cpu_supports("avx2") != 0;
#endif
  max_bands_ = (max_height + params.band_rows - 1) / params.band_rows;
  kmax_ = params.max_candidates;
  const auto w = static_cast<std::size_t>(max_width);
  band_max_.assign(static_cast<std::size_t>(max_bands_) * w, 0);
  band_max8_.assign(static_cast<std::size_t>(max_bands_) * w, 0);
  // + 2: the gathers read 4 bytes at the last word
  if (gather_) {
    band_eq_.assign(static_cast<std::size_t>(max_bands_) * w + 2, 0);
    band_mask_.assign(w, 0);
  }
  cand_.assign(w * static_cast<std::size_t>(kmax_), Candidate{});
  cand_count_.assign(w, 0);
  floor_.assign(w, 0);
  top_band_.assign(w * static_cast<std::size_t>(kmax_), 0);
  top_val_.assign(w * static_cast<std::size_t>(kmax_), 0);
  strongest_.assign(w, 0.0f);
  dp_back_.assign(w * static_cast<std::size_t>(kmax_ + 1), 0);
  dp_run_.assign(2 * w, 0.0f);
  choice_.assign(w + 64, -1);  // (+ 64: select_by_continuity reads 64 a step)
  half_fit_.assign(w, 0);
  chosen_row_.assign(w, 0);
  chosen_bg_.assign(w, 0.0f);
  chosen_contrast_.assign(w, 0.0f);
  // (Padded: gather_gaussian_lanes8 loads 8 entries from a group's first.)
  lane_order_.assign(w + 8, 0);
  lane_row_.assign(w + 8, 0);
  lane_bg_.assign(w + 8, 0.0f);
  lane_contrast_.assign(w + 8, 0.0f);
  // Groups of lanes: at most one partly filled group per half window.
  lane_fit_.assign(w / kLanes + 31, LaneFit{});
  // 16-bit images: I - bg is a multiple of 0.5 (bg is the mean of two
  // pixels); up to 14-bit full scale a table of ln(k / 2) replaces the
  // logarithm (128 KB at most).
  if (params.full_scale_16 <= 16383.0) {
    ln_half_lut_.assign(static_cast<std::size_t>(2.0 * params.full_scale_16) + 1, 0.0f);
    for (std::size_t k = 1; k < ln_half_lut_.size(); ++k)
      ln_half_lut_[k] = static_cast<float>(std::log(0.5 * static_cast<double>(k)));
  }
  // ln(k) for k = 1..255 at index 255 + k; 0 (= ln 1) for k = -255..0, the
  // differences of pixels below the background (their weight is 0).
  ln_lut_.assign(2 * kLnLutZero + 1, 0.0f);
  for (int k = 1; k <= 255; ++k)
    ln_lut_[static_cast<std::size_t>(kLnLutZero + k)] = static_cast<float>(std::log(k));
  // The lanes' fit (8-bit): per difference k = -255..255 the entry {k, k^2,
  // k^2 ln k, 0}, the same float operations the column-by-column fit does
  // per pixel (k^2 is exact; k^2 ln k one float multiplication of the two).
  fit_lut8_.assign(static_cast<std::size_t>(kFitEntry * (2 * kLnLutZero + 1)), 0.0f);
  for (int k = -kLnLutZero; k <= kLnLutZero; ++k) {
    float* e = fit_lut8_.data() + static_cast<std::size_t>(kFitEntry * (kLnLutZero + k));
    const auto d = static_cast<float>(k);
    const float d2 = d * d;
    e[0] = d;
    e[1] = d2;
    e[2] = d2 * ln_lut_[static_cast<std::size_t>(kLnLutZero + k)];
  }
  // gather_gaussian_lanes8's entries: {k |k|, k^2 ln k} (8 bytes: the
  // pixel's index scales in the address).
  fit_lut8w_.assign(static_cast<std::size_t>(2 * (2 * kLnLutZero + 1)), 0.0f);
  for (int k = -kLnLutZero; k <= kLnLutZero; ++k) {
    const float* e = fit_lut8_.data() + static_cast<std::size_t>(kFitEntry * (kLnLutZero + k));
    float* q = fit_lut8w_.data() + static_cast<std::size_t>(2 * (kLnLutZero + k));
    q[0] = k < 0 ? -e[1] : e[1];
    q[1] = e[2];
  }
  // Pixel-integrated derivative-of-Gaussian kernels (Steger 1998): weight of
  // the pixel at offset k in the first / second derivative of the smoothed
  // profile at offset 0.
  const double s = params.steger_sigma_px;
  steger_radius_ = static_cast<int>(std::ceil(3.0 * s));
  steger_k1_.assign(static_cast<std::size_t>(2 * steger_radius_ + 1), 0.0f);
  steger_k2_.assign(steger_k1_.size(), 0.0f);
  auto dg = [s](double x) { return -x / (s * s) * gaussian_pdf(x, s); };
  for (int k = -steger_radius_; k <= steger_radius_; ++k) {
    steger_k1_[static_cast<std::size_t>(k + steger_radius_)] =
        static_cast<float>(gaussian_pdf(k - 0.5, s) - gaussian_pdf(k + 0.5, s));
    steger_k2_[static_cast<std::size_t>(k + steger_radius_)] =
        static_cast<float>(dg(k + 0.5) - dg(k - 0.5));
  }
  wide_k1_.assign(static_cast<std::size_t>(kWideKernels * kWideKernelStride), 0.0f);
  for (int i = 0; i < kWideKernels; ++i) {
    const double sw = kWideSigma0 + i * kWideSigmaStep;
    const int rad = static_cast<int>(std::ceil(3.0 * sw - 1e-9));
    float* k1 = wide_k1_.data() + static_cast<std::size_t>(i * kWideKernelStride + kWideRadiusMax);
    for (int k = -rad; k <= rad; ++k)
      k1[k] = static_cast<float>(gaussian_pdf(k - 0.5, sw) - gaussian_pdf(k + 0.5, sw));
  }
}

FrameError StripeExtractor::extract(const cv::Mat& img, const Roi& roi, StripeColumns& out) {
  out.count = 0;
  out.valid_count = 0;
  out.cut_count = 0;
  out.roi = roi;
  if (img.type() != CV_8UC1 && img.type() != CV_16UC1) return FrameError::kBadType;
  if (img.cols != roi.width || img.rows != roi.height) return FrameError::kSizeMismatch;
  if (roi.width > max_width_ || roi.height > max_height_ || roi.width > out.capacity() ||
      roi.height < 2)
    return FrameError::kRoiTooLarge;
  if (img.depth() == CV_8U) {
    run<std::uint8_t>(img, out);
  } else {
    run<std::uint16_t>(img, out);
  }
  return FrameError::kNone;
}

inline int StripeExtractor::gaussian_half_fit(const Candidate& cand) const {
  // 1.2 FWHM + 1. On an ideal Gaussian line every pixel above the fit's 15 %
  // floor lies within 0.83 FWHM, but speckle makes the measured FWHM short:
  // 0.9 FWHM + 1 measured v_groove noisy 13.2 -> 17.9 um in z.
  return std::clamp(static_cast<int>(1.2f * cand.width_px + 1.0f), 2, params_.window_half_px);
}

template <typename T>
void StripeExtractor::run(const cv::Mat& img, StripeColumns& out) {
  const int w = img.cols;
  const double scale = sizeof(T) == 1 ? 255.0 : params_.full_scale_16;
  // Same threshold as find_candidates' lowest peak test, a spread line's
  // floor (integer values: >= ceil).
  const auto min_band = static_cast<std::uint16_t>(std::min(
      65535.0,
      std::ceil(static_cast<double>(static_cast<float>(
          (params_.spread_lines ? params_.spread_floor : 1.0) * params_.min_peak * scale)))));
  const int nb = (img.rows + params_.band_rows - 1) / params_.band_rows;
  // The gathered candidate pass (x86-64 with AVX2, 8-bit, default bands).
  bool gathered = false;
#if SEAMTRACK_STRIPE_GATHER
  gathered = sizeof(T) == 1 && gather_ && params_.use_simd && params_.band_rows == kGatherBand &&
             nb <= BandLanes<std::uint8_t>::kMaxBands;
#endif
  if (gathered) {
#if SEAMTRACK_STRIPE_GATHER
    band_pass_eq8(img, band_max8_.data(), band_eq_.data(), band_mask_.data());
    top_bands_wide(band_max8_.data(), nb, w, kmax_, min_band, floor_.data(), top_band_.data(),
                   top_val_.data());
#endif
  } else if (sizeof(T) == 1 && params_.use_simd && nb <= BandLanes<std::uint8_t>::kMaxBands) {
    band_max_simd_u8<std::uint8_t>(img, params_.band_rows, band_max8_.data());
    top_bands(band_max8_.data(), nb, w, kmax_, min_band, floor_.data(), top_band_.data(),
              top_val_.data(), true);
  } else {
    column_band_max(img, params_.band_rows, band_max_.data(), params_.use_simd);
    top_bands(band_max_.data(), nb, w, kmax_, min_band, floor_.data(), top_band_.data(),
              top_val_.data(), params_.use_simd);
  }
  find_candidates<T>(img, scale, gathered);
  if (params_.spread_lines) credit_steep_faces(w);
  select_by_continuity(w, sizeof(T) == 1);

  out.count = w;
  const bool lanes = params_.use_simd && params_.method == StripeMethod::kGaussian;
  // Gaussian fits in lanes: the chosen columns grouped by their fit's half
  // window (a counting sort), then kLanes columns of a group at a time.
  // Neighbouring columns mostly share their half window, so one table of
  // counts would make a chain of store-to-load round trips through memory
  // (one increment of the same entry per column); kSortTables tables, the
  // column's number modulo kSortTables picking one, break the chain without
  // a branch per column (a branch on "same half window as the column
  // before" was mispredicted wherever speckle changes the width). A group
  // is its tables' ranges one after the other; the order of the columns
  // in a group does not change any column's result.
  constexpr int kSortTables = 4;
  constexpr int kHalfFits = 31;
  // With AVX2 the columns without a line go to a bucket of their own after
  // every group (kNoFit: no branch per column; the fits never read it).
  constexpr int kNoFit = kHalfFits;
  int group_count[kHalfFits + 1][kSortTables] = {};
  std::fill_n(out.valid.begin(), w, std::uint8_t{0});
  std::fill_n(out.cut.begin(), w, std::uint8_t{0});
  std::fill_n(out.row_px.begin(), w, 0.0f);
  std::fill_n(out.peak.begin(), w, 0.0f);
  std::fill_n(out.width_px.begin(), w, 0.0f);
  const EdgeTest edge{params_.edge_margin_fwhm > 0.0, static_cast<float>(params_.edge_margin_fwhm),
                      static_cast<float>(out.roi.y), static_cast<float>(out.roi.y + img.rows - 1)};
  // With AVX2: each column's half window and its candidate's row,
  // background and contrast from one vectorised pass (chosen_fields8), the
  // counts and the placement without a branch per column.
  bool sort8 = false;
#if SEAMTRACK_STRIPE_GATHER
  sort8 = lanes && gather_;
  if (sort8) {
    const ChosenFields f{reinterpret_cast<const std::uint8_t*>(cand_.data()),
                         static_cast<int>(sizeof(Candidate)),
                         kmax_,
                         static_cast<int>(offsetof(Candidate, width_px)),
                         static_cast<int>(offsetof(Candidate, row)),
                         static_cast<int>(offsetof(Candidate, background)),
                         static_cast<int>(offsetof(Candidate, contrast))};
    const std::int8_t* choice = choice_.data();
    std::int8_t* half_fit = half_fit_.data();
    int* row = chosen_row_.data();
    float* bg = chosen_bg_.data();
    float* contrast = chosen_contrast_.data();
    const int hw = params_.window_half_px;
    for (int c = chosen_fields8(f, choice, w, hw, kNoFit, half_fit, row, bg, contrast); c < w;
         ++c) {
      const int k = choice[c];
      const Candidate& cand = cand_[static_cast<std::size_t>(c * kmax_ + std::max(k, 0))];
      half_fit[c] = static_cast<std::int8_t>(
          k < 0 ? kNoFit : std::clamp(static_cast<int>(1.2f * cand.width_px + 1.0f), 2, hw));
      row[c] = cand.row;
      bg[c] = cand.background;
      contrast[c] = cand.contrast;
    }
    // kSortTables columns a step: each its own table (c % kSortTables).
    static_assert(kSortTables == 4);
    int c = 0;
    for (; c + 4 <= w; c += 4) {
      ++group_count[half_fit[c]][0];
      ++group_count[half_fit[c + 1]][1];
      ++group_count[half_fit[c + 2]][2];
      ++group_count[half_fit[c + 3]][3];
    }
    for (; c < w; ++c) ++group_count[half_fit[c]][c % kSortTables];
  }
#endif
  if (lanes && !sort8) {
    // (Locals: a store of an 8-bit half window may alias any member, which
    // the compiler would load again for every column.)
    const std::int8_t* choice = choice_.data();
    const Candidate* cands = cand_.data();
    std::int8_t* half_fit = half_fit_.data();
    const int kmax = kmax_;
    const int hw = params_.window_half_px;
    for (int c = 0; c < w; ++c) {
      const int k = choice[c];
      if (k < 0) continue;
      // gaussian_half_fit()
      const float width = cands[static_cast<std::size_t>(c * kmax + k)].width_px;
      const int hf = std::clamp(static_cast<int>(1.2f * width + 1.0f), 2, hw);
      half_fit[c] = static_cast<std::int8_t>(hf);
      ++group_count[hf][c % kSortTables];
    }
  }
  for (int c = 0; c < w && !lanes; ++c) {
    const int k = choice_[static_cast<std::size_t>(c)];
    if (k < 0) continue;
    const Candidate& cand = cand_[static_cast<std::size_t>(c * kmax_ + k)];
    float row = 0.0f, width = 0.0f;
    if (!refine<T>(img, c, cand, scale, &row, &width)) continue;
    const float row_full = row + static_cast<float>(out.roi.y);
    const bool cut = edge.cuts(row_full, width);
    out.valid[static_cast<std::size_t>(c)] = cut ? 0 : 1;
    out.cut[static_cast<std::size_t>(c)] = cut ? 1 : 0;
    out.cut_count += cut ? 1 : 0;
    out.row_px[static_cast<std::size_t>(c)] = row_full;
    out.peak[static_cast<std::size_t>(c)] = cand.contrast;
    out.width_px[static_cast<std::size_t>(c)] = width;
  }
  if (lanes) {
    int group_start[kHalfFits + 1];
    int fill[kHalfFits + 1][kSortTables];
    int pos = 0;
    for (int g = 0; g < kHalfFits; ++g) {
      group_start[g] = pos;
      for (int t = 0; t < kSortTables; ++t) {
        fill[g][t] = pos;
        pos += group_count[g][t];
      }
    }
    group_start[kHalfFits] = pos;
    for (int t = 0; t < kSortTables; ++t) {
      fill[kNoFit][t] = pos;
      pos += group_count[kNoFit][t];
    }
    if (sort8) {
      // Every column placed (those without a line in kNoFit, after the
      // groups), its fields from chosen_fields8's arrays.
      const std::int8_t* half_fit = half_fit_.data();
      const int* row = chosen_row_.data();
      const float* bg = chosen_bg_.data();
      const float* contrast = chosen_contrast_.data();
      int* order = lane_order_.data();
      int* order_row = lane_row_.data();
      float* order_bg = lane_bg_.data();
      float* order_contrast = lane_contrast_.data();
      const auto place = [&](int c, int t) {
        const int at = fill[half_fit[c]][t]++;
        order[at] = c;
        order_row[at] = row[c];
        order_bg[at] = bg[c];
        order_contrast[at] = contrast[c];
      };
      int c = 0;
      for (; c + 4 <= w; c += 4) {
        place(c, 0);
        place(c + 1, 1);
        place(c + 2, 2);
        place(c + 3, 3);
      }
      for (; c < w; ++c) place(c, c % kSortTables);
    } else {
      // (Locals: the stores of the columns may alias the members.) With
      // each column its chosen candidate's row, background and contrast in
      // the same place: the 8-lane fit loads them a vector at a time
      // instead of looking up 8 candidates one by one.
      const std::int8_t* choice = choice_.data();
      const std::int8_t* half_fit = half_fit_.data();
      const Candidate* cands = cand_.data();
      const int kmax = kmax_;
      int* order = lane_order_.data();
      int* order_row = lane_row_.data();
      float* order_bg = lane_bg_.data();
      float* order_contrast = lane_contrast_.data();
      for (int c = 0; c < w; ++c) {
        const int k = choice[c];
        if (k < 0) continue;
        const int at = fill[half_fit[c]][c % kSortTables]++;
        const Candidate& cand = cands[static_cast<std::size_t>(c * kmax + k)];
        order[at] = c;
        order_row[at] = cand.row;
        order_bg[at] = cand.background;
        order_contrast[at] = cand.contrast;
      }
    }
    int n = 0;
    bool grouped = false;
#if SEAMTRACK_STRIPE_GATHER
    // With AVX2 (8-bit): two groups of lanes a call where more than one is
    // left of the half window.
    if (sizeof(T) == 1 && gather_) {
      n = gather_groups8(img, group_start, kHalfFits, scale);
      grouped = true;
    }
#endif
    for (int g = 0; g < kHalfFits && !grouped; ++g) {
      for (int i = group_start[g]; i < group_start[g + 1];) {
        const int left = group_start[g + 1] - i;
        gather_gaussian_lanes<T>(img, lane_order_.data() + i, std::min(kLanes, left), g, scale,
                                 lane_fit_[static_cast<std::size_t>(n++)]);
        i += kLanes;
      }
    }
#if SEAMTRACK_STRIPE_GATHER
    if (sizeof(T) == 1 && gather_) {
      solve_finish_groups8(img, n, out);
    } else
#endif
    {
      for (int i = 0; i < n; ++i) {
        solve_gaussian_lanes(lane_fit_[static_cast<std::size_t>(i)]);
        finish_gaussian_lanes<T>(img, lane_fit_[static_cast<std::size_t>(i)], out);
      }
    }
  }
  // Drop short isolated runs (spatter specks, hot pixels that got through;
  // the lines the ROI's edge rows cut are already invalid), counting the
  // valid columns run by run. Inside a run, 16 columns a step while all are
  // valid (valid is 0 or 1).
  constexpr int kRunStep = 16;
  std::uint8_t* valid = out.valid.data();
  int n = 0;
  for (int c = 0; c < w;) {
    if (!valid[c]) {
      ++c;
      continue;
    }
    const int run_start = c;
    while (c + kRunStep <= w && !any(load<U8x16>(valid + c) != 1)) c += kRunStep;
    while (c < w && valid[c]) ++c;
    if (c - run_start < params_.min_run_columns) {
      std::fill(valid + run_start, valid + c, std::uint8_t{0});
    } else {
      n += c - run_start;
    }
  }
  out.valid_count = n;
}

StripeExtractor::CandidateLimits StripeExtractor::candidate_limits(double scale) const {
  CandidateLimits lim{};
  lim.thr_peak = static_cast<float>(params_.min_peak * scale);
  lim.thr_contrast = static_cast<float>(std::max(params_.min_contrast * scale, 1.0));
  const auto spread_floor = static_cast<float>(params_.spread_lines ? params_.spread_floor : 1.0);
  lim.thr_peak_low = spread_floor * lim.thr_peak;
  lim.thr_contrast_low = spread_floor * lim.thr_contrast;
  lim.inv_ref_fwhm = static_cast<float>(1.0 / params_.spread_ref_fwhm_px);
  lim.spread_min = params_.spread_lines ? static_cast<float>(params_.spread_min_ratio)
                                        : std::numeric_limits<float>::infinity();
  lim.hw = params_.window_half_px;
  lim.min_width = static_cast<float>(params_.min_width_px);
  lim.max_width = static_cast<float>(params_.max_width_px);
  return lim;
}

template <typename T>
void StripeExtractor::find_candidates(const cv::Mat& img, double scale, bool gathered) {
  const CandidateLimits lim = candidate_limits(scale);
  int strongest_count = 0;
  int col = 0;
#if SEAMTRACK_STRIPE_GATHER
  if (gathered) col = find_candidates_gather(img, lim, &strongest_count);
#else
  (void)gathered;
#endif
  find_candidates_columns<T>(img, lim, col, &strongest_count);
  strongest_count_ = strongest_count;
}

template <typename T>
void StripeExtractor::find_candidates_columns(const cv::Mat& img, const CandidateLimits& lim,
                                              int col_begin, int* strongest_out) {
  const int w = img.cols, h = img.rows;
  const int band = params_.band_rows;
  const float thr_peak = lim.thr_peak;
  const float thr_contrast = lim.thr_contrast;
  const float thr_peak_low = lim.thr_peak_low;
  const float thr_contrast_low = lim.thr_contrast_low;
  const float inv_ref_fwhm = lim.inv_ref_fwhm;
  const float spread_min = lim.spread_min;
  const int hw = lim.hw;
  const float min_width = lim.min_width;
  const float max_width = lim.max_width;
  const std::size_t stride = img.step[0] / sizeof(T);
  const auto uw = static_cast<std::size_t>(w);
  int strongest_count = *strongest_out;
  for (int col = col_begin; col < w; ++col) {
    const auto ucol = static_cast<std::size_t>(col);
    Candidate* cands = cand_.data() + ucol * static_cast<std::size_t>(kmax_);
    int count = 0;
    float strongest = 0.0f;  // the strongest candidate's contrast
    const auto column_floor = static_cast<float>(floor_[ucol]);
    const T* colp = reinterpret_cast<const T*>(img.data) + col;
    // A pointer to the column's pixel at row r (the walks below step it).
    const auto row_ptr = [&](int r) { return colp + static_cast<std::size_t>(r) * stride; };
    // The strongest bands first; they stop at the first one below the peak
    // threshold (or an empty slot).
    for (int k = 0; k < kmax_; ++k) {
      const std::size_t idx = static_cast<std::size_t>(k) * uw + ucol;
      const std::uint16_t band_value = top_val_[idx];
      const int band_index = top_band_[idx];
      if (band_value < thr_peak_low || band_index < 0) break;
      // Below the peak threshold only a spread line can pass: its contrast
      // above the column's floor must reach the spread floor (a cheap test
      // before any pixel is read).
      if (band_value < thr_peak && static_cast<float>(band_value) - column_floor < thr_contrast_low)
        continue;
      // Peak row: the first maximum of the band (the band is a local maximum
      // of the band profile, so neither neighbour band holds an earlier or a
      // higher pixel); a plateau of equal values (a saturated top) may run on
      // into the next half band and gives its middle. The band's maximum is
      // known (band_value, exact): the first row holding it, scanned from
      // the band's end without branches.
      const int r0 = band_index * band;
      const int r_end = std::min(h, r0 + band);
      const int r1 = std::min(h, r0 + band + band / 2);
      const auto best_t = static_cast<T>(band_value);
      const T* q = colp + static_cast<std::size_t>(r0) * stride;
      int first = r0, last = r0;
      if (band == 8 && r1 - r0 == 12) {
        // The default band, full: one bit per row r0 .. r0 + 11 holding the
        // band's maximum, set without branches (which rows hold it follows
        // the image: a branch per row was mispredicted about once a
        // candidate). The first row is the band's lowest set bit; the
        // plateau runs on over the following set bits.
        // (x ^ best) - 1 has its top bit set exactly when x == best (pixels
        // are below 2^16): arithmetic, which the compiler does not turn
        // back into a branch per row as it did a comparison.
        unsigned eq = 0;
        const auto best_u = static_cast<unsigned>(best_t);
#pragma GCC unroll 12
        for (int i = 0; i < 12; ++i)
          eq |= (((static_cast<unsigned>(q[static_cast<std::size_t>(i) * stride]) ^ best_u) - 1u) >>
                 31)
                << i;
        const int f = std::countr_zero(eq & 0xffu);  // the band holds its maximum: eq & 0xff != 0
        first = r0 + f;
        last = first + std::countr_one(eq >> f) - 1;
      } else {
        for (int r = r_end - 1; r >= r0; --r)
          first = q[static_cast<std::size_t>(r - r0) * stride] == best_t ? r : first;
        last = first;
        for (const T* q_last = row_ptr(first); last + 1 < r1 && q_last[stride] == best_t;
             q_last += stride)
          ++last;
      }
      const float best = static_cast<float>(best_t);
      const int row = (first + last) / 2;
      // Every slot, not only the filled ones (a fixed trip count; the
      // slots past `count` are masked out).
      bool duplicate = false;
      for (int j = 0; j < kmax_; ++j)
        duplicate = duplicate | ((j < count) & (std::abs(cands[j].row - row) <= 2));
      if (duplicate) continue;

      // Local background: the lower of the two window ends (mean of 2 pixels).
      const int lo = std::max(0, row - hw), hi = std::min(h - 1, row + hw);
      // Integer sums (exact); 8-bit: the mean rounded down. Rows lo + 1 and
      // hi - 1 lie inside the image: h >= 2 and hw >= 2 (lo < row - 1 or
      // lo = 0; hi > row + 1 or hi = h - 1).
      const T* q_lo = row_ptr(lo);
      const T* q_hi = row_ptr(hi);
      const int sum_lo = static_cast<int>(q_lo[0]) + static_cast<int>(q_lo[stride]);
      const int sum_hi = static_cast<int>(q_hi[0]) + static_cast<int>(*(q_hi - stride));
      const int sum_bg = std::min(sum_lo, sum_hi);
      const float bg =
          sizeof(T) == 1 ? static_cast<float>(sum_bg >> 1) : 0.5f * static_cast<float>(sum_bg);
      const float contrast = best - bg;
      if (contrast < thr_contrast_low) continue;

      // Half-maximum crossings, linearly interpolated, against the lower of
      // the local and the column's background: a wide blob fills the window
      // and would otherwise look narrow.
      const float half = 0.5f * (best + std::min(bg, column_floor));
      // A pixel (a whole number) reaches half (a multiple of 1/4, >= 0)
      // exactly when it reaches ceil(half): the walks compare integers.
      const int half_ceil = (static_cast<int>(4.0f * half) + 3) >> 2;
      // The walks outwards from the plateau while pixels reach half: the
      // first kWalk rows each side tested without branches (rows clamped
      // to the window; a bit per row at or above half, the walk's length
      // its run of set bits), a scalar walk on only where all of them reach
      // half (a wide line: rare). A line's half-maximum lies one or two
      // rows from its peak: a branch per row was mispredicted at its end.
      constexpr int kWalk = 4;
      unsigned up = 0, down = 0;
#pragma GCC unroll 4
      for (int j = 0; j < kWalk; ++j) {
        const int ra = std::max(first - 1 - j, lo), rb = std::min(last + 1 + j, hi);
        down |= static_cast<unsigned>(static_cast<int>(*row_ptr(ra)) >= half_ceil) << j;
        up |= static_cast<unsigned>(static_cast<int>(*row_ptr(rb)) >= half_ceil) << j;
      }
      int a = first - std::min(std::countr_one(down), std::max(0, first - lo));
      int b = last + std::min(std::countr_one(up), std::max(0, hi - last));
      const T* q_a = row_ptr(a);
      const T* q_b = row_ptr(b);
      if (a == first - kWalk)
        for (; a > lo && static_cast<int>(*(q_a - stride)) >= half_ceil; q_a -= stride) --a;
      if (b == last + kWalk)
        for (; b < hi && static_cast<int>(q_b[stride]) >= half_ceil; q_b += stride) ++b;
      float x_lo = static_cast<float>(a) - 0.5f, x_hi = static_cast<float>(b) + 0.5f;
      if (a > 0) {
        const auto v0 = static_cast<float>(*(q_a - stride)), v1 = static_cast<float>(*q_a);
        if (v1 > v0) x_lo = static_cast<float>(a - 1) + (half - v0) / (v1 - v0);
      }
      if (b + 1 < h) {
        const auto v0 = static_cast<float>(*q_b), v1 = static_cast<float>(q_b[stride]);
        if (v0 > v1) x_hi = static_cast<float>(b) + (v0 - half) / (v0 - v1);
      }
      const float fwhm = x_hi - x_lo;
      if (fwhm < min_width || fwhm > max_width) continue;
      // A spread line (FWHM at least spread_min_ratio times the flat line's)
      // is scored by its integrated light, any other by its contrast; only a
      // spread line may pass below the peak thresholds.
      const float spread = fwhm * inv_ref_fwhm;
      const bool spread_line = spread >= spread_min;
      if ((contrast < thr_contrast || best < thr_peak) &&
          (!spread_line || contrast * spread < thr_contrast || best * spread < thr_peak))
        continue;
      const float strength = spread_line ? contrast * spread : contrast;
      cands[count++] =
          Candidate{best, contrast, fwhm, bg, strength, static_cast<std::int16_t>(row)};
      strongest = std::max(strongest, contrast);
    }
    cand_count_[ucol] = static_cast<std::uint8_t>(count);
    if (count > 0) strongest_[static_cast<std::size_t>(strongest_count++)] = strongest;
  }
  *strongest_out = strongest_count;
}

void StripeExtractor::credit_steep_faces(int w) {
  // A face steep in the image at s rows per column spreads each column's
  // light over several rows and moves its line by s rows from one column to
  // the next: a spread line of a face has a neighbour at least
  // kSteepMinStepPx rows and at most its own FWHM away. A spatter blob or a
  // glow is wide but does not move from column to column (its neighbours
  // sit at its row, or it has none): it keeps its contrast as its score.
  // Only the neighbours' rows are read (the credit is taken away, never
  // given), so the order of the columns does not matter.
  const auto min_step = static_cast<float>(kSteepMinStepPx);
  const std::size_t k = static_cast<std::size_t>(kmax_);
  for (int col = 0; col < w; ++col) {
    const auto ucol = static_cast<std::size_t>(col);
    Candidate* cc = cand_.data() + ucol * k;
    for (int j = 0; j < cand_count_[ucol]; ++j) {
      Candidate& c = cc[j];
      if (!(c.strength > c.contrast)) continue;  // not credited
      bool steep = false;
      for (const int nb : {col - 1, col + 1}) {
        if (nb < 0 || nb >= w) continue;
        const auto unb = static_cast<std::size_t>(nb);
        const Candidate* nc = cand_.data() + unb * k;
        for (int i = 0; i < cand_count_[unb]; ++i) {
          const float step = std::abs(static_cast<float>(nc[i].row - c.row));
          steep = steep || (step >= min_step && step <= c.width_px);
        }
      }
      if (!steep) c.strength = c.contrast;
    }
  }
}

void StripeExtractor::select_by_continuity(int w, bool integer_contrast) {
  // Reference contrast: the median over columns of the strongest candidate,
  // so one blinding spatter blob does not set the scale.
  float ref = 0.0f;
  {
    // strongest_[0..n): each column's strongest candidate, from find_candidates.
    const int n = strongest_count_;
    if (n == 0) {
      std::fill(choice_.begin(), choice_.begin() + w, static_cast<std::int8_t>(-1));
      return;
    }
    float median = 0.0f;
    if (integer_contrast) {
      // 8-bit contrasts are whole numbers 0..255: the median by counting
      // (std::nth_element's partitioning mispredicts a branch per element).
      // Neighbouring columns often have the same contrast: two tables,
      // one per column modulo 2, so that equal values in a row do not make
      // one chain of increments through memory (store-to-load forwarding).
      constexpr int kTables = 2;
      int count[kTables][256] = {};
      int i = 0;
      for (; i + kTables <= n; i += kTables)
        for (int t = 0; t < kTables; ++t)
          ++count[t][static_cast<int>(strongest_[static_cast<std::size_t>(i + t)])];
      for (; i < n; ++i) ++count[0][static_cast<int>(strongest_[static_cast<std::size_t>(i)])];
      const auto at = [&](int v) { return count[0][v] + count[1][v]; };
      int v = 0;
      for (int below = at(0); below <= n / 2; below += at(++v)) {
      }
      median = static_cast<float>(v);
    } else {
      std::nth_element(strongest_.begin(), strongest_.begin() + n / 2, strongest_.begin() + n);
      median = strongest_[static_cast<std::size_t>(n / 2)];
    }
    ref = std::max(median, 1.0f);
  }
  const int stride = kmax_ + 1;
  const float jump_free = static_cast<float>(params_.jump_free_px);
  const ContinuityCosts costs{static_cast<float>(params_.jump_cost_per_px),
                              static_cast<float>(params_.jump_cost_max),
                              static_cast<float>(params_.none_cost),
                              jump_free,
                              ref,
                              params_.use_simd};
  float last[9];  // the last column's state costs
  float* jump = dp_run_.data();
  float* unary = dp_run_.data() + w;
  switch (kmax_) {
    case 1:
      continuity_forward<1>(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last, jump,
                            unary);
      break;
    case 2:
      continuity_forward<2>(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last, jump,
                            unary);
      break;
    case 3:
#if SEAMTRACK_STRIPE_GATHER
      if (gather_ && costs.lanes) {
        continuity_forward3_avx2(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last,
                                 jump, unary);
        break;
      }
#endif
      continuity_forward<3>(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last, jump,
                            unary);
      break;
    case 4:
      continuity_forward<4>(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last, jump,
                            unary);
      break;
    case 5:
      continuity_forward<5>(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last, jump,
                            unary);
      break;
    case 6:
      continuity_forward<6>(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last, jump,
                            unary);
      break;
    case 7:
      continuity_forward<7>(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last, jump,
                            unary);
      break;
    default:
      continuity_forward<8>(cand_.data(), cand_count_.data(), w, costs, dp_back_.data(), last, jump,
                            unary);
      break;
  }
  auto row_of = [&](int c, int k) { return cand_[static_cast<std::size_t>(c * kmax_ + k)].row; };
  // Backtrack from the cheapest final state.
  int s = kmax_;
  for (int k = 0; k < kmax_; ++k)
    if (last[k] < last[s]) s = k;
  // Each step's state is loaded from the one before: a chain of dependent
  // loads. Along a line the state stays 0 (the strongest candidate) from
  // column to column: there the inner loop only tests that the back
  // pointer is 0 again, so the next column's load need not wait for this
  // one (the branch predicts the test).
  // (Locals: the byte stores of the choices may alias any member.)
  // With 3 candidates (the default: 4 bytes a column) the test runs on
  // 4 columns' back pointers to state 0 at once, one 16-byte load, and
  // their 4 choices are one store.
  const std::int8_t* back = dp_back_.data();
  std::int8_t* choice = choice_.data();
  const int none = kmax_;
  for (int c = w - 1; c >= 0;) {
    if (s == 0) {
      if (stride == 4) {
        while (c >= 3) {
          std::uint64_t b4[2];  // columns c - 3 .. c, state 0 at bytes 0 and 4 of each word
          std::memcpy(b4, back + static_cast<std::size_t>(c - 3) * 4, sizeof b4);
          if (((b4[0] | b4[1]) & 0x000000ff000000ffULL) != 0) break;
          std::memset(choice + c - 3, 0, 4);
          c -= 4;
        }
      }
      while (c >= 0 && back[static_cast<std::size_t>(c) * stride] == 0) choice[c--] = 0;
      if (c < 0) break;
    }
    choice[c] = static_cast<std::int8_t>(s == none ? -1 : s);
    s = back[static_cast<std::size_t>(c) * stride + static_cast<std::size_t>(s)];
    --c;
  }
  constexpr float kFillMinContrastRatio = 0.6f;
  constexpr float kFillMaxWidthRatio = 1.4f;
  constexpr int kFillRun = 4;
  // A step in the profile (a lap or butt plate edge): the DP pays the
  // capped jump or, cheaper, leaves the column at the step empty ("none"
  // restarts without continuity cost), so the last column of one plate was
  // always lost, and with it the plate edge's position. A one-column hole
  // between two chosen columns that differ by more than the free jump gets
  // back its candidate that continues one of them (within jump_free_px,
  // the nearer one when both do).
  // The one-column holes (a column without a line between two with one)
  // as bits, 64 columns a word from the choices' sign bits, each hole then
  // in column order: on frames with spatter and dropouts many columns have
  // no line, and a branch per column on that was mispredicted (a fill
  // changes only a hole, never a neighbour of another, so the holes are
  // those of the choices before any fill). (choice_ is padded by 64.)
  const auto empty_bits = [this](int base) {
    const std::int8_t* ch = choice_.data() + static_cast<std::size_t>(base);
    std::uint64_t m = 0;
#if SEAMTRACK_STRIPE_GATHER
    for (int i = 0; i < 64; i += 16) {
      const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(ch + i));
      m |= static_cast<std::uint64_t>(static_cast<unsigned>(_mm_movemask_epi8(v))) << i;
    }
#else
    for (int i = 0; i < 64; ++i) m |= static_cast<std::uint64_t>(ch[i] < 0 ? 1 : 0) << i;
#endif
    return m;
  };
  const auto fill_hole = [&](int c) {
    const int kl = choice_[static_cast<std::size_t>(c - 1)];
    const int kr = choice_[static_cast<std::size_t>(c + 1)];
    const int row_l = row_of(c - 1, kl), row_r = row_of(c + 1, kr);
    if (static_cast<float>(std::abs(row_l - row_r)) <= jump_free) return;
    // Both sides must be lines: kFillRun continuous chosen columns each.
    const auto run_ok = [&](int from, int step) {
      for (int i = 0; i + 1 < kFillRun; ++i) {
        const int c0 = from + i * step, c1 = c0 + step;
        if (c1 < 0 || c1 >= w) return false;
        const int k0 = choice_[static_cast<std::size_t>(c0)],
                  k1 = choice_[static_cast<std::size_t>(c1)];
        if (k0 < 0 || k1 < 0 ||
            static_cast<float>(std::abs(row_of(c0, k0) - row_of(c1, k1))) > jump_free)
          return false;
      }
      return true;
    };
    if (!run_ok(c - 1, -1) || !run_ok(c + 1, 1)) return;
    // The line each side as its run's mean contrast and width (one
    // column's width varies by a third under speckle).
    const auto run_mean = [&](int from, int step, float Candidate::*field) {
      float sum = 0.0f;
      for (int i = 0; i < kFillRun; ++i) {
        const int ci = from + i * step;
        sum += cand_[static_cast<std::size_t>(ci * kmax_ + choice_[static_cast<std::size_t>(ci)])].*
               field;
      }
      return sum / static_cast<float>(kFillRun);
    };
    int best = -1;
    float best_d = jump_free;
    for (int k = 0; k < cand_count_[static_cast<std::size_t>(c)]; ++k) {
      const int dl = std::abs(row_of(c, k) - row_l), dr = std::abs(row_of(c, k) - row_r);
      // Only a candidate as strong and as narrow as the line it continues
      // (a dim, wide one is a steep face or noise, never a plate's end).
      const Candidate& q = cand_[static_cast<std::size_t>(c * kmax_ + k)];
      const int from = dl <= dr ? c - 1 : c + 1, step = dl <= dr ? -1 : 1;
      if (q.contrast < kFillMinContrastRatio * run_mean(from, step, &Candidate::contrast) ||
          q.width_px > kFillMaxWidthRatio * run_mean(from, step, &Candidate::width_px))
        continue;
      const auto d = static_cast<float>(std::min(dl, dr));
      if (d <= best_d) {
        best_d = d;
        best = k;
      }
    }
    if (best >= 0) choice_[static_cast<std::size_t>(c)] = static_cast<std::int8_t>(best);
  };
  for (int base = 0; params_.fill_step_holes && base < w; base += 64) {
    // Columns 1 .. w - 2 only (a hole has both neighbours); past w none.
    const std::uint64_t in =
        (base + 64 <= w - 1 ? ~std::uint64_t{0} : (std::uint64_t{1} << (w - 1 - base)) - 1) &
        (base == 0 ? ~std::uint64_t{1} : ~std::uint64_t{0});
    const std::uint64_t empty = empty_bits(base);
    const std::uint64_t left =
        (empty << 1) | (base > 0 && choice_[static_cast<std::size_t>(base - 1)] < 0 ? 1u : 0u);
    const std::uint64_t right =
        (empty >> 1) |
        (base + 64 < w && choice_[static_cast<std::size_t>(base + 64)] < 0 ? std::uint64_t{1} << 63
                                                                           : 0);
    for (std::uint64_t holes = empty & ~left & ~right & in; holes != 0; holes &= holes - 1)
      fill_hole(base + std::countr_zero(holes));
  }
}

float StripeExtractor::ln_diff16(float d) const {
  // d >= 1 (the fit's floor); beyond the table (data above the configured
  // full scale) the logarithm itself.
  const float twice = 2.0f * d;
  if (twice < static_cast<float>(ln_half_lut_.size()))
    return ln_half_lut_[static_cast<std::size_t>(twice)];
  return std::log(d);
}

// The lanes' Gaussian fits run in two passes over all groups of lanes
// (run() below): gather and moments; then solve and results. One group's
// fit is a long chain of dependent steps (pixels -> moments -> 3 x 3 solve
// -> centre -> square root -> store), too long for the processor to
// overlap with the next group's when one call did all of it; each pass's
// groups are independent of each other. (Three passes, the solves apart
// from the results, measured 0.4 us a frame slower.)
template <typename T>
void StripeExtractor::gather_gaussian_lanes(const cv::Mat& img, const int* cols, int lanes,
                                            int half_fit, double scale, LaneFit& fit) const {
  // Per lane (column): its candidate and gathered window of rows
  // row - half_fit .. row + half_fit (edge rows replicated); every lane has
  // this half window (the caller groups the columns by it: the loops have
  // one trip count per group, which the branch predictor learns). Unused
  // lanes repeat lane 0; their results are dropped.
  static_assert(kLanes == 4 && sizeof(fit.used) == sizeof(I32xL));
  const int h = img.rows;
  const int hmax = half_fit;
  const std::size_t stride = img.step[0] / sizeof(T);
  const T* base = reinterpret_cast<const T*>(img.data);
  const Candidate* cand[kLanes];
  int col[kLanes];
  float bg_l[kLanes], floor_l[kLanes];
  const T* at[kLanes];
  int bg_int[kLanes];
  bool inside = true;
  fit.cols = cols;
  fit.lanes = lanes;
  fit.half_fit = half_fit;
  // Written out per lane (constant indices: the compiler keeps the lanes'
  // values in registers).
  const auto setup = [&](int l) {
    col[l] = cols[l < lanes ? l : 0];
    cand[l] = &cand_[static_cast<std::size_t>(col[l] * kmax_ +
                                              choice_[static_cast<std::size_t>(col[l])])];
    bg_l[l] = cand[l]->background;
    floor_l[l] = std::max(0.15f * cand[l]->contrast, 1.0f);
    at[l] =
        base + static_cast<std::size_t>(cand[l]->row) * stride + static_cast<std::size_t>(col[l]);
    inside = inside && cand[l]->row - hmax >= 0 && cand[l]->row + hmax < h;
    bg_int[l] = static_cast<int>(cand[l]->background);
    fit.cand_row[l] = static_cast<float>(cand[l]->row);
    fit.contrast[l] = cand[l]->contrast;
  };
  setup(0);
  setup(1);
  setup(2);
  setup(3);
  const F32xL bg = {bg_l[0], bg_l[1], bg_l[2], bg_l[3]};
  const F32xL floor_v = {floor_l[0], floor_l[1], floor_l[2], floor_l[3]};
  // Per row k of the window (index hmax + k), all lanes: the fit's weight
  // w = (I - bg)^2 and weighted logarithm wl (0 for a saturated pixel or
  // one below the floor), computed as the pixels are gathered; the moments
  // are summed from them afterwards (fewer live vectors in either loop: no
  // spills on SSE2's 16 registers). One array of both: one base register
  // for the stores.
  struct RowLanes {
    F32xL w, wl;
  };
  RowLanes g[2 * 30 + 1];
  // 8-bit: per lane the entry table (fit_lut8_) shifted by its background
  // (0..255), so fit_l + kFitEntry * pixel holds {d, d^2, d^2 ln d, 0} of
  // d = pixel - bg: one vector load per lane and a 4 x 4 transpose replace
  // building the pixel vector, its conversion, a scalar table load per lane
  // and two multiplications.
  const float* fit0 = nullptr;
  const float* fit1 = nullptr;
  const float* fit2 = nullptr;
  const float* fit3 = nullptr;
  if constexpr (sizeof(T) == 1) {
    const float* lut = fit_lut8_.data() + kFitEntry * kLnLutZero;
    fit0 = lut - kFitEntry * bg_int[0];
    fit1 = lut - kFitEntry * bg_int[1];
    fit2 = lut - kFitEntry * bg_int[2];
    fit3 = lut - kFitEntry * bg_int[3];
  }
  const F32xL sat = F32xL{} + static_cast<float>(params_.saturation * scale);
  I32xL used = {}, saturated = {};
  // Vectors built in registers (element stores then a vector load would
  // stall on store forwarding).
  const auto put = [&](int k, unsigned p0, unsigned p1, unsigned p2, unsigned p3) {
    F32xL v, d, w, wl;
    I32xL use;
    if constexpr (sizeof(T) == 1) {
      // 8-bit: the background is a whole number, so d = pixel - background
      // (-255..255) is exact and picks the entry; v = d + bg is the pixel,
      // exact too. An unused lane's weight and weighted logarithm are +0,
      // as the column-by-column fit's w = +0 and +0 * ln(1).
      const F32xL e0 = load<F32xL>(fit0 + kFitEntry * std::size_t{p0});
      const F32xL e1 = load<F32xL>(fit1 + kFitEntry * std::size_t{p1});
      const F32xL e2 = load<F32xL>(fit2 + kFitEntry * std::size_t{p2});
      const F32xL e3 = load<F32xL>(fit3 + kFitEntry * std::size_t{p3});
      const F32xL lo01 = __builtin_shufflevector(e0, e1, 0, 4, 1, 5);  // d0 d1 q0 q1
      const F32xL lo23 = __builtin_shufflevector(e2, e3, 0, 4, 1, 5);  // d2 d3 q2 q3
      const F32xL hi01 = __builtin_shufflevector(e0, e1, 2, 6, 3, 7);  // l0 l1 0 0
      const F32xL hi23 = __builtin_shufflevector(e2, e3, 2, 6, 3, 7);  // l2 l3 0 0
      d = __builtin_shufflevector(lo01, lo23, 0, 1, 4, 5);
      v = d + bg;
      const I32xL sat_k = v >= sat;
      use = ~sat_k & (d >= floor_v);
      saturated |= sat_k;
      // (F32xL(...): clang types a shuffle of const vectors const, and its
      // vector conditional wants both operands of one type.)
      w = use ? F32xL(__builtin_shufflevector(lo01, lo23, 2, 3, 6, 7)) : F32xL{};
      wl = use ? F32xL(__builtin_shufflevector(hi01, hi23, 0, 1, 4, 5)) : F32xL{};
    } else {
      v = __builtin_convertvector(
          (I32xL{static_cast<std::int32_t>(p0), static_cast<std::int32_t>(p1),
                 static_cast<std::int32_t>(p2), static_cast<std::int32_t>(p3)}),
          F32xL);
      d = v - bg;
      const I32xL sat_k = v >= sat;
      use = ~sat_k & (d >= floor_v);
      saturated |= sat_k;
      const F32xL lnd = F32xL{ln_diff16(use[0] ? d[0] : 1.0f), ln_diff16(use[1] ? d[1] : 1.0f),
                              ln_diff16(use[2] ? d[2] : 1.0f), ln_diff16(use[3] ? d[3] : 1.0f)};
      w = use ? d * d : F32xL{};
      wl = w * lnd;
    }
    used -= use;  // a true mask is -1
    g[hmax + k] = RowLanes{w, wl};
  };
  if (inside) {
    for (int k = -hmax; k <= hmax; ++k) {
      const std::ptrdiff_t off =
          static_cast<std::ptrdiff_t>(k) * static_cast<std::ptrdiff_t>(stride);
      put(k, at[0][off], at[1][off], at[2][off], at[3][off]);
    }
  } else {
    for (int k = -hmax; k <= hmax; ++k) {
      unsigned px[kLanes];
      for (int l = 0; l < kLanes; ++l)
        px[l] = base[static_cast<std::size_t>(std::clamp(cand[l]->row + k, 0, h - 1)) * stride +
                     static_cast<std::size_t>(col[l])];
      put(k, px[0], px[1], px[2], px[3]);
    }
  }

  FitMoments<F32xL> m;
  m.s0 = g[hmax].w;
  m.t0 = g[hmax].wl;
  for (int k = 1; k <= hmax; ++k)
    m.add_pair(kPowers[k], g[hmax + k].w, g[hmax + k].wl, g[hmax - k].w, g[hmax - k].wl);
  const F32xL moments[8] = {m.s0, m.s1, m.s2, m.s3, m.s4, m.t0, m.t1, m.t2};
  static_assert(sizeof moments == sizeof fit.moments);
  std::memcpy(fit.moments, moments, sizeof moments);
  std::memcpy(fit.used, &used, sizeof used);
  std::memcpy(fit.saturated, &saturated, sizeof saturated);
}

#if SEAMTRACK_STRIPE_GATHER
namespace {
using F32x8 = float __attribute__((vector_size(32)));
using I32x8 = std::int32_t __attribute__((vector_size(32)));
// kPowers in 8 lanes (gather_gaussian_lanes8's sums take them from memory).
struct PowerLanes8 {
  F32x8 k, k2, k3, k4;
};
struct PowerTable8 {
  PowerLanes8 p[31];
  PowerTable8() {
    for (int i = 0; i <= 30; ++i) {
      const PowerLanes& q = kPowers[i];
      for (int l = 0; l < 8; ++l) {
        p[i].k[l] = q.k[l % kLanes];
        p[i].k2[l] = q.k2[l % kLanes];
        p[i].k3[l] = q.k3[l % kLanes];
        p[i].k4[l] = q.k4[l % kLanes];
      }
    }
  }
};
const PowerTable8 kPowers8;
// A vector's 128-bit halves to a and b (4 lanes each, float or int32).
SEAMTRACK_AVX2 SEAMTRACK_INLINE void store_halves(__m256 v, void* a, void* b) {
  _mm_storeu_ps(static_cast<float*>(a), _mm256_castps256_ps128(v));
  _mm_storeu_ps(static_cast<float*>(b), _mm256_extractf128_ps(v, 1));
}
}  // namespace

// gather_gaussian_lanes of 8-bit images for two groups of lanes at once
// (AVX2): lanes 0-3 into fit_a, 4 .. lanes - 1 (lanes 5..8) into fit_b,
// every lane the same moments as there, each 128-bit half of a vector one
// group's. A pixel's entry is 8 bytes, {d |d|, d^2 ln d} of d = pixel -
// background (fit_lut8w_): the background is a whole number, so the pixel is
// saturated where d |d| reaches s |s| of s = ceil(saturation level) -
// background, and reaches the fit's floor where d |d| reaches ceil(floor)^2
// (d |d| grows with d; all these whole numbers are exact in float); the
// weight d^2 is then d |d|. A window that reaches past the image's first or
// last row (rare) takes the two 4-lane calls.
SEAMTRACK_AVX2 SEAMTRACK_INLINE void StripeExtractor::gather_gaussian_lanes8(
    const cv::Mat& img, const int* cols, int lanes, int half_fit, double scale, LaneFit& fit_a,
    LaneFit& fit_b) const {
  constexpr int kLanes8 = 2 * kLanes;
  const int h = img.rows;
  const int hmax = half_fit;
  const std::size_t stride = img.step[0];
  const std::uint8_t* base = img.data;
  const std::uint8_t* at[kLanes8];
  const float* fit[kLanes8];
  alignas(32) std::int32_t offset_l[kLanes8], bg_l[kLanes8];
  const float* lut = fit_lut8w_.data() + 2 * kLnLutZero;
  // The lanes' columns and candidates (run() wrote them in lane_order_'s
  // order), 8 at a time; unused lanes of fit_b repeat its lane 0, as
  // gather_gaussian_lanes'.
  const std::size_t first = static_cast<std::size_t>(cols - lane_order_.data());
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i pick = _mm256_blendv_epi8(lane, _mm256_set1_epi32(kLanes),
                                          _mm256_cmpgt_epi32(lane, _mm256_set1_epi32(lanes - 1)));
#define seamtrack_load8(p) \
  _mm256_permutevar8x32_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)), pick)
  const __m256i col_v = seamtrack_load8(cols);
  const __m256i row_v = seamtrack_load8(lane_row_.data() + first);
  const __m256 bg = _mm256_castsi256_ps(seamtrack_load8(lane_bg_.data() + first));
  const __m256 contrast = _mm256_castsi256_ps(seamtrack_load8(lane_contrast_.data() + first));
#undef seamtrack_load8
  // The window inside the image in every lane; the pixels' offsets (row *
  // stride + column) in 32 bits where every row's are.
  const __m256i hmax_v = _mm256_set1_epi32(hmax);
  const bool inside =
      _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_or_si256(
          _mm256_cmpgt_epi32(hmax_v, row_v),
          _mm256_cmpgt_epi32(_mm256_add_epi32(row_v, hmax_v), _mm256_set1_epi32(h - 1))))) == 0;
  const __m256i bg_int = _mm256_cvttps_epi32(bg);
  // (A background that is not a whole number, which 8-bit candidates never
  // have: the 4-lane calls, which do not assume it.)
  const bool whole =
      _mm256_movemask_ps(_mm256_cmp_ps(_mm256_cvtepi32_ps(bg_int), bg, _CMP_NEQ_UQ)) == 0;
  // A window past the image's first or last row (inside false) reads its
  // rows clamped into the image, as gather_gaussian_lanes' replicated edge
  // rows (the loop's second form below).
  const bool offsets32 =
      static_cast<std::size_t>(h) * stride <= std::size_t{std::numeric_limits<std::int32_t>::max()};
  if (!offsets32 || !whole) {
    gather_gaussian_lanes<std::uint8_t>(img, cols, kLanes, half_fit, scale, fit_a);
    gather_gaussian_lanes<std::uint8_t>(img, cols + kLanes, lanes - kLanes, half_fit, scale, fit_b);
    return;
  }
  _mm256_store_si256(
      reinterpret_cast<__m256i*>(offset_l),
      _mm256_add_epi32(_mm256_mullo_epi32(row_v, _mm256_set1_epi32(static_cast<int>(stride))),
                       col_v));
  _mm256_store_si256(reinterpret_cast<__m256i*>(bg_l), bg_int);
  for (int l = 0; l < kLanes8; ++l) {
    at[l] = base + offset_l[l];
    fit[l] = lut - 2 * bg_l[l];
  }
  // std::max(0.15f * contrast, 1.0f): maxps gives its second operand unless
  // the first is greater.
  const __m256 floor_v =
      _mm256_max_ps(_mm256_set1_ps(1.0f), _mm256_mul_ps(_mm256_set1_ps(0.15f), contrast));
  const __m256 floor_ceil = _mm256_ceil_ps(floor_v);
  const F32x8 floor_sq = F32x8(_mm256_mul_ps(floor_ceil, floor_ceil));
  // The pixels p >= sat (as float) are p >= ceil(sat), 0 .. 256 (256: none).
  const auto sat = static_cast<float>(params_.saturation * scale);
  const int sat_px = sat <= 0.0f ? 0 : sat > 256.0f ? 256 : static_cast<int>(std::ceil(sat));
  const __m256i sat_d = _mm256_sub_epi32(_mm256_set1_epi32(sat_px), bg_int);
  const F32x8 sat_sq =
      F32x8(_mm256_cvtepi32_ps(_mm256_mullo_epi32(sat_d, _mm256_abs_epi32(sat_d))));
  I32x8 used = {}, saturated = {};
  // Lane l's entry at row offset off; lanes l and l + 1 in one 128-bit
  // half, lanes 0-3 in the low halves. (Written out: a loop over an array
  // of entries became stores and vector loads across them, which store
  // forwarding does not serve.)
  const auto pair = [&](int l, std::ptrdiff_t off) {
    const __m128 lo = _mm_castsi128_ps(
        _mm_loadl_epi64(reinterpret_cast<const __m128i*>(fit[l] + 2 * std::size_t{at[l][off]})));
    return _mm_loadh_pi(
        lo, reinterpret_cast<const __m64*>(fit[l + 1] + 2 * std::size_t{at[l + 1][off]}));
  };
  // Row k's weights w and weighted logarithms wl, all lanes (0 for a
  // saturated pixel or one below the floor). (A macro: a lambda's body
  // would be compiled without this function's AVX2.)
#define seamtrack_row_lanes(off, w_out, wl_out)                                                    \
  do {                                                                                             \
    const __m256 a_ = _mm256_insertf128_ps(_mm256_castps128_ps256(pair(0, off)), pair(4, off), 1); \
    const __m256 b_ = _mm256_insertf128_ps(_mm256_castps128_ps256(pair(2, off)), pair(6, off), 1); \
    seamtrack_row_weights(a_, b_, w_out, wl_out);                                                  \
  } while (false)
  // The same from a row's entries, lanes 0, 1, 4, 5 in a, 2, 3, 6, 7 in b.
#define seamtrack_row_weights(a_, b_, w_out, wl_out)                         \
  do {                                                                       \
    const F32x8 dd_ = F32x8(_mm256_shuffle_ps(a_, b_, 0x88)); /* d |d| */    \
    const F32x8 dl_ = F32x8(_mm256_shuffle_ps(a_, b_, 0xdd)); /* d^2 ln d */ \
    const I32x8 sat_k_ = dd_ >= sat_sq;                                      \
    const I32x8 use_ = ~sat_k_ & (dd_ >= floor_sq);                          \
    saturated |= sat_k_;                                                     \
    used -= use_;                                                            \
    w_out = use_ ? dd_ : F32x8{};                                            \
    wl_out = use_ ? dl_ : F32x8{};                                           \
  } while (false)
  // FitMoments' sums, the same order: the centre row, then rows +k and -k
  // together (their weights summed as they are made: no row array).
  F32x8 s0, s1 = {}, s2 = {}, s3 = {}, s4 = {}, t0, t1 = {}, t2 = {};
  seamtrack_row_lanes(0, s0, t0);
  // (The loop on the powers' entry and the row offset: no counter of its
  // own, which would live in memory.)
  // Rows +k and -k's entries (lanes 0, 1, 4, 5 in ap, am; 2, 3, 6, 7 in
  // bp, bm) into the sums, with pw the powers' entry of k.
#define seamtrack_row_sums(ap, bp, am, bm)                    \
  do {                                                        \
    F32x8 wp, lp, wm, lm;                                     \
    seamtrack_row_weights(ap, bp, wp, lp);                    \
    seamtrack_row_weights(am, bm, wm, lm);                    \
    const PowerLanes8& p = *pw;                               \
    const F32x8 pk = p.k, pk2 = p.k2, pk3 = p.k3, pk4 = p.k4; \
    const F32x8 sum_w = wp + wm, dif_w = wp - wm;             \
    const F32x8 sum_l = lp + lm, dif_l = lp - lm;             \
    s0 += sum_w;                                              \
    s1 += pk * dif_w;                                         \
    s2 += pk2 * sum_w;                                        \
    s3 += pk3 * dif_w;                                        \
    s4 += pk4 * sum_w;                                        \
    t0 += sum_l;                                              \
    t1 += pk * dif_l;                                         \
    t2 += pk2 * sum_l;                                        \
  } while (false)
#define seamtrack_halves(lo, hi) _mm256_insertf128_ps(_mm256_castps128_ps256(lo), hi, 1)
  const PowerLanes8* const powers_end = kPowers8.p + hmax + 1;
  if (inside) {
    std::ptrdiff_t off = 0;
    for (const PowerLanes8* pw = kPowers8.p + 1; pw != powers_end; ++pw) {
      off += static_cast<std::ptrdiff_t>(stride);
      // Rows +k and -k a lane pair at a time (each pair's pixel and table
      // pointers read once for both rows).
      const __m128 p01 = pair(0, off), m01 = pair(0, -off);
      const __m128 p23 = pair(2, off), m23 = pair(2, -off);
      const __m128 p45 = pair(4, off), m45 = pair(4, -off);
      const __m128 p67 = pair(6, off), m67 = pair(6, -off);
      seamtrack_row_sums(seamtrack_halves(p01, p45), seamtrack_halves(p23, p67),
                         seamtrack_halves(m01, m45), seamtrack_halves(m23, m67));
    }
  } else {
    // Each lane's rows +k and -k clamped into the image, their pixels'
    // offsets per row (the same pixels as gather_gaussian_lanes').
    const __m256i stride_v = _mm256_set1_epi32(static_cast<int>(stride));
    const __m256i last_row = _mm256_set1_epi32(h - 1);
    alignas(32) std::int32_t off_p[kLanes8], off_m[kLanes8];
    const auto pair_at = [&](int l, const std::int32_t* offs) {
      const __m128 lo = _mm_castsi128_ps(_mm_loadl_epi64(
          reinterpret_cast<const __m128i*>(fit[l] + 2 * std::size_t{base[offs[l]]})));
      return _mm_loadh_pi(
          lo, reinterpret_cast<const __m64*>(fit[l + 1] + 2 * std::size_t{base[offs[l + 1]]}));
    };
    __m256i k_v = _mm256_setzero_si256();
    for (const PowerLanes8* pw = kPowers8.p + 1; pw != powers_end; ++pw) {
      k_v = _mm256_add_epi32(k_v, _mm256_set1_epi32(1));
      const __m256i rp = _mm256_min_epi32(_mm256_add_epi32(row_v, k_v), last_row);
      const __m256i rm = _mm256_max_epi32(_mm256_sub_epi32(row_v, k_v), _mm256_setzero_si256());
      _mm256_store_si256(reinterpret_cast<__m256i*>(off_p),
                         _mm256_add_epi32(_mm256_mullo_epi32(rp, stride_v), col_v));
      _mm256_store_si256(reinterpret_cast<__m256i*>(off_m),
                         _mm256_add_epi32(_mm256_mullo_epi32(rm, stride_v), col_v));
      seamtrack_row_sums(seamtrack_halves(pair_at(0, off_p), pair_at(4, off_p)),
                         seamtrack_halves(pair_at(2, off_p), pair_at(6, off_p)),
                         seamtrack_halves(pair_at(0, off_m), pair_at(4, off_m)),
                         seamtrack_halves(pair_at(2, off_m), pair_at(6, off_m)));
    }
  }
#undef seamtrack_halves
#undef seamtrack_row_sums
#undef seamtrack_row_lanes
#undef seamtrack_row_weights
  // Each vector's halves stored straight into the two groups (an array of
  // the vectors went through the stack and was copied from there).
  store_halves(__m256(s0), fit_a.moments[0], fit_b.moments[0]);
  store_halves(__m256(s1), fit_a.moments[1], fit_b.moments[1]);
  store_halves(__m256(s2), fit_a.moments[2], fit_b.moments[2]);
  store_halves(__m256(s3), fit_a.moments[3], fit_b.moments[3]);
  store_halves(__m256(s4), fit_a.moments[4], fit_b.moments[4]);
  store_halves(__m256(t0), fit_a.moments[5], fit_b.moments[5]);
  store_halves(__m256(t1), fit_a.moments[6], fit_b.moments[6]);
  store_halves(__m256(t2), fit_a.moments[7], fit_b.moments[7]);
  store_halves(__m256(used), fit_a.used, fit_b.used);
  store_halves(__m256(saturated), fit_a.saturated, fit_b.saturated);
  store_halves(_mm256_cvtepi32_ps(row_v), fit_a.cand_row, fit_b.cand_row);
  store_halves(contrast, fit_a.contrast, fit_b.contrast);
  fit_a.cols = cols;
  fit_a.lanes = kLanes;
  fit_a.half_fit = half_fit;
  fit_b.cols = cols + kLanes;
  fit_b.lanes = lanes - kLanes;
  fit_b.half_fit = half_fit;
}

SEAMTRACK_AVX2 int StripeExtractor::gather_groups8(const cv::Mat& img, const int* group_start,
                                                   int groups, double scale) {
  LaneFit* fits = lane_fit_.data();
  const int* order = lane_order_.data();
  int n = 0;
  for (int g = 0; g < groups; ++g) {
    for (int i = group_start[g]; i < group_start[g + 1];) {
      const int left = group_start[g + 1] - i;
      if (left > kLanes) {
        const int pair = std::min(2 * kLanes, left);
        gather_gaussian_lanes8(img, order + i, pair, g, scale, fits[n], fits[n + 1]);
        n += 2;
        i += pair;
        continue;
      }
      gather_gaussian_lanes<std::uint8_t>(img, order + i, left, g, scale, fits[n++]);
      i += kLanes;
    }
  }
  return n;
}

namespace {
// The results of a group of 4 lanes (8-bit, AVX2: solve_finish_lanes8):
// per lane where `found` (and the lane is in the group) its row, the
// candidate's row plus x, and the FWHM width, unless the row lies outside
// the image; the edge test (EdgeTest::cuts) on the full-frame row. The same
// float operations per lane as finish_gaussian_lanes.
template <typename Fit>
SEAMTRACK_AVX2 SEAMTRACK_INLINE void write_lanes8(const Fit& fit, int h, double edge_margin_fwhm,
                                                  __m128 x, __m128 width, __m128 found,
                                                  StripeColumns& out) {
  // The candidates' rows and contrasts (from the gather).
  const __m128 cand_row = _mm_load_ps(fit.cand_row);
  const __m128 row = _mm_add_ps(cand_row, x);
  const __m128 keep =
      _mm_and_ps(found, _mm_and_ps(_mm_cmpge_ps(row, _mm_set1_ps(-0.5f)),
                                   _mm_cmple_ps(row, _mm_set1_ps(static_cast<float>(h) - 0.5f))));
  const __m128 row_full = _mm_add_ps(row, _mm_set1_ps(static_cast<float>(out.roi.y)));
  // EdgeTest::cuts
  const bool edge_on = edge_margin_fwhm > 0.0;
  const __m128 m = _mm_mul_ps(_mm_set1_ps(static_cast<float>(edge_margin_fwhm)), width);
  const __m128 cut = _mm_or_ps(
      _mm_cmplt_ps(_mm_sub_ps(row_full, _mm_set1_ps(static_cast<float>(out.roi.y))), m),
      _mm_cmplt_ps(_mm_sub_ps(_mm_set1_ps(static_cast<float>(out.roi.y + h - 1)), row_full), m));
  const unsigned keep_bits =
      static_cast<unsigned>(_mm_movemask_ps(keep)) & ((1u << fit.lanes) - 1u);
  const unsigned cut_bits = edge_on ? static_cast<unsigned>(_mm_movemask_ps(cut)) : 0u;
  alignas(16) float row_l[kLanes], width_l[kLanes];
  _mm_store_ps(row_l, row_full);
  _mm_store_ps(width_l, width);
  std::uint8_t* valid = out.valid.data();
  std::uint8_t* cut_out = out.cut.data();
  float* row_px = out.row_px.data();
  float* peak = out.peak.data();
  float* width_px = out.width_px.data();
  if (fit.lanes == kLanes) {
    // A full group (most): every lane written, a lane not kept as the
    // zeros run() filled in (masks, no branch on the lane's outcome).
    const __m128 kept_cut = _mm_and_ps(keep, edge_on ? cut : _mm_setzero_ps());
    const __m128i one = _mm_set1_epi32(1);
    const __m128i valid_v =
        _mm_andnot_si128(_mm_castps_si128(kept_cut), _mm_and_si128(_mm_castps_si128(keep), one));
    const __m128i cut_v = _mm_and_si128(_mm_castps_si128(kept_cut), one);
    alignas(16) float peak_l[kLanes];
    alignas(16) std::int32_t valid_l[kLanes], cut_l[kLanes];
    _mm_store_ps(row_l, _mm_and_ps(keep, row_full));
    _mm_store_ps(width_l, _mm_and_ps(keep, width));
    _mm_store_ps(peak_l, _mm_and_ps(keep, _mm_load_ps(fit.contrast)));
    _mm_store_si128(reinterpret_cast<__m128i*>(valid_l), valid_v);
    _mm_store_si128(reinterpret_cast<__m128i*>(cut_l), cut_v);
    const int* col = fit.cols;
#pragma GCC unroll 4
    for (int l = 0; l < kLanes; ++l) {
      const auto c = static_cast<std::size_t>(col[l]);
      valid[c] = static_cast<std::uint8_t>(valid_l[l]);
      cut_out[c] = static_cast<std::uint8_t>(cut_l[l]);
      row_px[c] = row_l[l];
      peak[c] = peak_l[l];
      width_px[c] = width_l[l];
    }
    out.cut_count += std::popcount(static_cast<unsigned>(_mm_movemask_ps(kept_cut)));
    return;
  }
  // A group in part: the lanes' columns (unused lanes repeat lane 0;
  // nothing of theirs is kept).
  int col[kLanes];
#pragma GCC unroll 4
  for (int l = 0; l < kLanes; ++l) col[l] = fit.cols[l < fit.lanes ? l : 0];
  int cut_count = out.cut_count;
#pragma GCC unroll 4
  for (int l = 0; l < kLanes; ++l) {
    if (!((keep_bits >> l) & 1u)) continue;
    const auto c = static_cast<std::size_t>(col[l]);
    const unsigned is_cut = (cut_bits >> l) & 1u;
    valid[c] = static_cast<std::uint8_t>(is_cut ^ 1u);
    cut_out[c] = static_cast<std::uint8_t>(is_cut);
    cut_count += static_cast<int>(is_cut);
    row_px[c] = row_l[l];
    peak[c] = fit.contrast[l];
    width_px[c] = width_l[l];
  }
  out.cut_count = cut_count;
}
}  // namespace

// A group of 4 lanes (8-bit, AVX2) with a saturated lane whose flank fit
// failed (a flat top wider than the window leaves too few unsaturated
// pixels: the overexposed stripes of hard frames, in most of their
// groups): such a lane takes its plateau's centroid, as
// finish_gaussian_lanes does, four lanes a vector: per row k = -hf .. hf of
// a lane's window (edge rows replicated) the weight max(0, I - background)
// into c0 and weight * k into c1, the same float operations in the same
// order per lane; its offset c1 / c0 where c0 > 0, its width the
// candidate's. Not inlined: solve_finish_lanes8's common path keeps its
// registers.
SEAMTRACK_AVX2 __attribute__((noinline)) void StripeExtractor::plateau_finish_lanes8(
    const cv::Mat& img, const LaneFit& fit, StripeColumns& out) const {
  const int h = img.rows;
  const int hf = fit.half_fit;
  const std::size_t step = img.step[0];
  int row[kLanes];
  float bg_l[kLanes], cand_width[kLanes];
  const std::uint8_t* colp[kLanes];
  bool inside = true;
  for (int l = 0; l < kLanes; ++l) {
    const int col = fit.cols[l < fit.lanes ? l : 0];  // (unused lanes: lane 0's column)
    const Candidate& cand =
        cand_[static_cast<std::size_t>(col * kmax_ + choice_[static_cast<std::size_t>(col)])];
    row[l] = cand.row;
    bg_l[l] = cand.background;
    cand_width[l] = cand.width_px;
    colp[l] = img.data + col;
    inside = inside && cand.row - hf >= 0 && cand.row + hf < h;
  }
  const __m128 bg = _mm_loadu_ps(bg_l);
  __m128 c0 = _mm_setzero_ps(), c1 = _mm_setzero_ps();
  const auto add_row = [&](int k, int p0, int p1, int p2, int p3) {
    const __m128 v = _mm_cvtepi32_ps(_mm_setr_epi32(p0, p1, p2, p3));
    // std::max(0.0f, v - bg): maxps gives its second operand unless the
    // first is greater.
    const __m128 wgt = _mm_max_ps(_mm_sub_ps(v, bg), _mm_setzero_ps());
    c0 = _mm_add_ps(c0, wgt);
    c1 = _mm_add_ps(c1, _mm_mul_ps(wgt, _mm_set1_ps(static_cast<float>(k))));
  };
  // Whole-number backgrounds (every 8-bit candidate's: half a sum of two
  // pixels, rounded down): each weight max(0, I - bg) is a whole number
  // 0..255 and each weight * k one of at most 30 * 255, so every partial sum
  // of c0 and c1 (at most 61 terms) is a whole number below 2^24, exact in
  // float and the same in any order: summed in int32 and converted once,
  // they are add_row's sums bit for bit, in fewer instructions a row (the
  // overexposed stripes of hard frames send most of their groups here).
  const __m128i bg_int = _mm_cvttps_epi32(bg);
  const bool whole = _mm_movemask_ps(_mm_cmpneq_ps(_mm_cvtepi32_ps(bg_int), bg)) == 0;
  if (inside) {
    // (One offset for the four lanes' pointers at row -hf.)
    const std::uint8_t* q0 = colp[0] + static_cast<std::size_t>(row[0] - hf) * step;
    const std::uint8_t* q1 = colp[1] + static_cast<std::size_t>(row[1] - hf) * step;
    const std::uint8_t* q2 = colp[2] + static_cast<std::size_t>(row[2] - hf) * step;
    const std::uint8_t* q3 = colp[3] + static_cast<std::size_t>(row[3] - hf) * step;
    std::size_t off = 0;
    if (whole) {
      // Per row j = k + hf (0 .. n - 1, n = 2 hf + 1): s0 += weight, then
      // acc += s0, so acc = sum (n - j) weight_j = (hf + 1) s0 - sum k
      // weight: c1 without a multiply a row.
      __m128i s0 = _mm_setzero_si128(), acc = _mm_setzero_si128();
      const int n = 2 * hf + 1;
      for (int j = 0; j < n; ++j, off += step) {
        // Each pixel into the low byte of its lane (the others zero).
        __m128i v = _mm_cvtsi32_si128(q0[off]);
        v = _mm_insert_epi8(v, q1[off], 4);
        v = _mm_insert_epi8(v, q2[off], 8);
        v = _mm_insert_epi8(v, q3[off], 12);
        s0 = _mm_add_epi32(s0, _mm_max_epi32(_mm_sub_epi32(v, bg_int), _mm_setzero_si128()));
        acc = _mm_add_epi32(acc, s0);
      }
      c0 = _mm_cvtepi32_ps(s0);
      c1 = _mm_cvtepi32_ps(_mm_sub_epi32(_mm_mullo_epi32(s0, _mm_set1_epi32(hf + 1)), acc));
    } else {
      for (int k = -hf; k <= hf; ++k, off += step) add_row(k, q0[off], q1[off], q2[off], q3[off]);
    }
  } else {
    for (int k = -hf; k <= hf; ++k) {
      const auto at = [&](int l) {
        return colp[l][static_cast<std::size_t>(std::clamp(row[l] + k, 0, h - 1)) * step];
      };
      add_row(k, at(0), at(1), at(2), at(3));
    }
  }
  // The fit's results as solve_finish_lanes8 has them (the same
  // conversions): ok = used >= 3 and the solve's tests.
  const __m256i centre_ok = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(fit.centre_ok));
  const __m128 fit_ok = _mm_and_ps(
      _mm256_castps256_ps128(_mm256_permutevar8x32_ps(_mm256_castsi256_ps(centre_ok),
                                                      _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6))),
      _mm_castsi128_ps(_mm_cmpgt_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(fit.used)),
                                       _mm_set1_epi32(2))));
  const __m128 x = _mm256_cvtpd_ps(_mm256_loadu_pd(fit.xc));
  const __m128 width = _mm_mul_ps(_mm_set1_ps(kFwhmPerSigma),
                                  _mm_sqrt_ps(_mm256_cvtpd_ps(_mm256_loadu_pd(fit.sig2))));
  const __m128 saturated =
      _mm_castsi128_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(fit.saturated)));
  const __m128 plateau =
      _mm_and_ps(_mm_andnot_ps(fit_ok, saturated), _mm_cmpgt_ps(c0, _mm_setzero_ps()));
  const __m128 found = _mm_or_ps(fit_ok, plateau);
  const __m128 xf = _mm_and_ps(found, _mm_blendv_ps(x, _mm_div_ps(c1, c0), plateau));
  write_lanes8(fit, h, params_.edge_margin_fwhm, xf,
               _mm_blendv_ps(width, _mm_loadu_ps(cand_width), plateau), found, out);
}

// solve_gaussian_lanes and finish_gaussian_lanes of a group of 8-bit
// lanes with AVX2: the solves four lanes a vector in double, the results
// four lanes a vector in float, the same operations per lane in the same
// order (so the same bits); a group with a saturated pixel in a lane's
// window takes finish_gaussian_lanes (its censored fit or plateau
// centroid: rare).
SEAMTRACK_AVX2 SEAMTRACK_INLINE void StripeExtractor::solve_finish_lanes8(
    const cv::Mat& img, LaneFit& fit, StripeColumns& out) const {
  using F64x4 = double __attribute__((vector_size(32)));
#define mom(j) _mm256_cvtps_pd(_mm_loadu_ps(fit.moments[j])) /* exact */
  const F64x4 s0 = F64x4(mom(0)), s2 = F64x4(mom(2)), s4 = F64x4(mom(4));
  F64x4 de, db, dc;
  log_parabola_determinants<F64x4>(s0, F64x4(mom(1)), s2, F64x4(mom(3)), s4, F64x4(mom(5)),
                                   F64x4(mom(6)), F64x4(mom(7)), &de, &db, &dc);
#undef mom
  const __m256d abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
  const __m256d regular = _mm256_cmp_pd(
      _mm256_and_pd(__m256d(de), abs_mask),
      __m256d(1e-12 * (F64x4(_mm256_and_pd(__m256d(s0 * s2 * s4), abs_mask)) + 1e-30)), _CMP_GT_OQ);
  const __m256d maximum = _mm256_cmp_pd(__m256d(dc * de), _mm256_setzero_pd(), _CMP_LT_OQ);
  const F64x4 inv = 1.0 / dc;
  const F64x4 x = -0.5 * db * inv;
  const __m256d inside_fit =
      _mm256_cmp_pd(_mm256_and_pd(__m256d(x), abs_mask),
                    _mm256_set1_pd(static_cast<double>(fit.half_fit)), _CMP_LE_OQ);
  const F64x4 s2_sigma = -0.5 * de * inv;
  const __m256d centre_ok = _mm256_and_pd(_mm256_and_pd(regular, maximum), inside_fit);
  // finish_gaussian_lanes: ok = used >= 3 and the solve's tests; the
  // centre and FWHM in float.
  const __m128 centre_ok4 = _mm256_castps256_ps128(_mm256_permutevar8x32_ps(
      _mm256_castpd_ps(centre_ok), _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6)));
  const __m128 ok = _mm_and_ps(
      centre_ok4,
      _mm_castsi128_ps(_mm_cmpgt_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(fit.used)),
                                       _mm_set1_epi32(2))));
  // A lane with saturated pixels that the censored fit takes, or that
  // falls back to the plateau centroid: the group takes
  // finish_gaussian_lanes (rare).
  const __m128i sat_lanes = _mm_loadu_si128(reinterpret_cast<const __m128i*>(fit.saturated));
  const __m128i in_group = _mm_cmpgt_epi32(_mm_set1_epi32(fit.lanes), _mm_setr_epi32(0, 1, 2, 3));
  const __m128i special =
      params_.censored_fit ? sat_lanes : _mm_andnot_si128(_mm_castps_si128(ok), sat_lanes);
  const __m128 width =
      _mm_mul_ps(_mm_set1_ps(kFwhmPerSigma), _mm_sqrt_ps(_mm256_cvtpd_ps(__m256d(s2_sigma))));
  if (!_mm_testz_si128(special, in_group)) {
    std::memcpy(fit.centre_ok, &centre_ok, sizeof fit.centre_ok);
    std::memcpy(fit.xc, &x, sizeof fit.xc);
    std::memcpy(fit.sig2, &s2_sigma, sizeof fit.sig2);
    // The censored fit column by column; a saturated lane whose fit failed
    // takes its plateau's centroid.
    if (params_.censored_fit)
      finish_gaussian_lanes<std::uint8_t>(img, fit, out);
    else
      plateau_finish_lanes8(img, fit, out);
    return;
  }
  write_lanes8(fit, img.rows, params_.edge_margin_fwhm, _mm_and_ps(ok, _mm256_cvtpd_ps(__m256d(x))),
               width, ok, out);
}
SEAMTRACK_AVX2 void StripeExtractor::solve_finish_groups8(const cv::Mat& img, int groups,
                                                          StripeColumns& out) {
  LaneFit* fits = lane_fit_.data();
  for (int i = 0; i < groups; ++i) solve_finish_lanes8(img, fits[i], out);
}
#endif  // SEAMTRACK_STRIPE_GATHER

// The 3 x 3 solves and log_parabola_centre() two lanes at a time in double:
// the same operations per lane, every test as a mask; the float square root
// per lane in finish_gaussian_lanes(), for the lanes that pass.
void StripeExtractor::solve_gaussian_lanes(LaneFit& fit) {
  using F64x2 = double __attribute__((vector_size(16)));
  using I64x2 = std::int64_t __attribute__((vector_size(16)));
  const auto fabs2 = [](F64x2 v) {
    I64x2 bits;
    std::memcpy(&bits, &v, sizeof v);
    bits &= I64x2{} + std::numeric_limits<std::int64_t>::max();
    std::memcpy(&v, &bits, sizeof v);
    return v;
  };
  for (int l = 0; l < kLanes; l += 2) {
    const auto d2 = [&fit, l](int j) { return F64x2{fit.moments[j][l], fit.moments[j][l + 1]}; };
    const F64x2 s0 = d2(0), s2 = d2(2), s4 = d2(4);
    F64x2 de, b, c;
    log_parabola_determinants<F64x2>(s0, d2(1), s2, d2(3), s4, d2(5), d2(6), d2(7), &de, &b, &c);
    const I64x2 regular = fabs2(de) > 1e-12 * (fabs2(s0 * s2 * s4) + 1e-30);
    const I64x2 maximum = c * de < 0.0;
    const F64x2 inv = 1.0 / c;
    const F64x2 x = -0.5 * b * inv;
    const I64x2 inside_fit = fabs2(x) <= static_cast<double>(fit.half_fit);
    const I64x2 ok = regular & maximum & inside_fit;
    const F64x2 s2_sigma = -0.5 * de * inv;
    std::memcpy(fit.centre_ok + l, &ok, sizeof ok);
    std::memcpy(fit.xc + l, &x, sizeof x);
    std::memcpy(fit.sig2 + l, &s2_sigma, sizeof s2_sigma);
  }
}

template <typename T>
void StripeExtractor::finish_gaussian_lanes(const cv::Mat& img, const LaneFit& fit,
                                            StripeColumns& out) const {
  const int h = img.rows;
  const EdgeTest edge{params_.edge_margin_fwhm > 0.0, static_cast<float>(params_.edge_margin_fwhm),
                      static_cast<float>(out.roi.y), static_cast<float>(out.roi.y + h - 1)};
  const int hf = fit.half_fit;
  // The members and the outputs' arrays as locals: the stores through the
  // output pointers would otherwise make the compiler load them again for
  // every lane.
  const Candidate* cands = cand_.data();
  const std::int8_t* choice = choice_.data();
  const int kmax = kmax_;
  const bool censored = params_.censored_fit;
  const auto roi_y = static_cast<float>(out.roi.y);
  std::uint8_t* valid = out.valid.data();
  std::uint8_t* cut_out = out.cut.data();
  float* row_px = out.row_px.data();
  float* peak = out.peak.data();
  float* width_px = out.width_px.data();
  int cut_count = out.cut_count;
  for (int l = 0; l < fit.lanes; ++l) {
    const int col = fit.cols[l];
    const Candidate& cand = cands[static_cast<std::size_t>(col * kmax + choice[col])];
    float x = 0.0f, width = cand.width_px;
    bool ok = fit.used[l] >= 3 && fit.centre_ok[l] != 0;
    if (ok) {
      x = static_cast<float>(fit.xc[l]);
      width = kFwhmPerSigma * std::sqrt(static_cast<float>(fit.sig2[l]));
    }
    if (censored && fit.saturated[l]) {  // the setting first: predictable
      // The same scalar fit as refine()'s (rare: clipped columns only).
      float cx = 0.0f, cw = 0.0f;
      if (censored_gaussian<T>(img, col, cand, sizeof(T) == 1 ? 255.0 : params_.full_scale_16, &cx,
                               &cw)) {
        x = cx;
        ok = true;
      }
    }
    if (!ok && fit.saturated[l]) {
      // The plateau's centroid, as refine() falls back to (the window's
      // pixels read again: rare).
      const std::size_t stride = img.step[0] / sizeof(T);
      const T* colp = reinterpret_cast<const T*>(img.data) + col;
      float c0 = 0.0f, c1 = 0.0f;
      for (int k = -hf; k <= hf; ++k) {
        const auto v = static_cast<float>(
            colp[static_cast<std::size_t>(std::clamp(cand.row + k, 0, h - 1)) * stride]);
        const float wgt = std::max(0.0f, v - cand.background);
        c0 += wgt;
        c1 += wgt * static_cast<float>(k);
      }
      if (c0 > 0.0f) {
        x = c1 / c0;
        ok = true;
      }
    }
    const float row = static_cast<float>(cand.row) + x;
    if (!ok || !(row >= -0.5f && row <= static_cast<float>(h) - 0.5f)) continue;
    const auto c = static_cast<std::size_t>(col);
    const float row_full = row + roi_y;
    const bool cut = edge.cuts(row_full, width);
    valid[c] = cut ? 0 : 1;
    cut_out[c] = cut ? 1 : 0;
    cut_count += cut ? 1 : 0;
    row_px[c] = row_full;
    peak[c] = cand.contrast;
    width_px[c] = width;
  }
  out.cut_count = cut_count;
}

template <typename T>
bool StripeExtractor::wide_line_row(const cv::Mat& img, int col, int row0, float x0, float fwhm,
                                    double scale, float* x) const {
  // A crossing farther than this from the fixed scale's is another line's.
  constexpr float kMaxShiftPx = 1.5f;
  const int i = std::clamp(
      static_cast<int>(std::lround((fwhm * kWideSigmaPerFwhm - kWideSigma0) / kWideSigmaStep)), 0,
      kWideKernels - 1);
  const double sw = kWideSigma0 + i * kWideSigmaStep;
  const int rad = static_cast<int>(std::ceil(3.0 * sw - 1e-9));
  const float* k1 =
      wide_k1_.data() + static_cast<std::size_t>(i * kWideKernelStride + kWideRadiusMax);
  const int h = img.rows;
  const T* colp = reinterpret_cast<const T*>(img.data) + col;
  const std::size_t stride = img.step[0] / sizeof(T);
  const int c = row0 + static_cast<int>(std::lround(x0));
  // Rows c - reach - 1 - rad .. c + reach + 2 + rad (edge rows replicated).
  constexpr int reach = kStegerReach;
  constexpr int kRows = 2 * (reach + kWideRadiusMax) + 4;
  float v[kRows];
  const int first = c - reach - 1 - rad, n = 2 * (reach + rad) + 4;
  const float sat = static_cast<float>(params_.saturation * scale);
  for (int r = 0; r < n; ++r) {
    v[r] = static_cast<float>(
        colp[static_cast<std::size_t>(std::clamp(first + r, 0, h - 1)) * stride]);
    if (v[r] >= sat) return false;
  }
  // r' at offsets d = -reach - 1 .. reach + 2 from c: index d + reach + 1.
  constexpr int kSamples = 2 * reach + 4;
  float r1[kSamples];
  for (int s = 0; s < kSamples; ++s) {
    float acc = 0.0f;
    for (int k = -rad; k <= rad; ++k) acc += k1[k] * v[s + rad + k];
    r1[s] = acc;
  }
  // The + to - crossing nearest to x0.
  const float rel = x0 - static_cast<float>(c - row0);
  float best = 0.0f, best_dist = kMaxShiftPx;
  bool found = false;
  for (int s = 1; s + 2 < kSamples; ++s) {
    if (!(r1[s] >= 0.0f && r1[s + 1] < 0.0f)) continue;
    const auto t = static_cast<float>(cubic_zero_crossing(r1[s - 1], r1[s], r1[s + 1], r1[s + 2]));
    const float at = static_cast<float>(s - reach - 1) + t;
    if (std::abs(at - rel) <= best_dist) {
      best_dist = std::abs(at - rel);
      best = at;
      found = true;
    }
  }
  if (!found) return false;
  *x = static_cast<float>(c - row0) + best;
  return true;
}

// The censored Gaussian fit of a clipped column. A saturated pixel carries
// only "at least the saturation level": the line's top above it is unknown,
// and the log-parabola on the flanks alone (the unsaturated pixels) rests
// on the few pixels each side between the plateau and the floor. Here the
// model bg + A exp(-(r - mu)^2 / 2 s^2) is fitted by least squares in
// intensity to every unsaturated pixel of the window, and to each saturated
// one only where the model falls below its value (a one-sided residual: a
// model above it agrees with the datum); Gauss-Newton with Levenberg-
// Marquardt damping on (A, mu, s), bg the candidate's background. The
// window (+-window_half_px rows) is centred on the saturated run, not on
// the candidate's row (a plateau the candidate pass cut at its band's end
// puts that row off the line's middle).
template <typename T>
bool StripeExtractor::censored_gaussian(const cv::Mat& img, int col, const Candidate& cand,
                                        double scale, float* x_out, float* width_out) const {
  constexpr int kIterations = 30;
  constexpr double kStepTolPx = 1e-5;  // converged when mu and s move less than this
  constexpr double kMinSigmaPx = 0.3, kMaxSigmaPx = 30.0;
  const int h = img.rows;
  const int hw = params_.window_half_px;
  const T* colp = reinterpret_cast<const T*>(img.data) + col;
  const std::size_t stride = img.step[0] / sizeof(T);
  const auto at = [&](int r) {
    return static_cast<double>(colp[static_cast<std::size_t>(std::clamp(r, 0, h - 1)) * stride]);
  };
  const double sat = static_cast<float>(params_.saturation * scale);
  // The saturated run through (or nearest to) the candidate's row.
  int s_first = -1, s_last = -1;
  for (int k = -hw; k <= hw; ++k) {
    const int r = cand.row + k;
    if (r < 0 || r >= h || at(r) < sat) continue;
    if (s_first < 0) s_first = r;
    s_last = r;
  }
  if (s_first < 0) return false;
  while (s_first > 0 && at(s_first - 1) >= sat) --s_first;
  while (s_last + 1 < h && at(s_last + 1) >= sat) ++s_last;
  const int centre = (s_first + s_last) / 2;
  const double bg = cand.background;
  const double level = sat - bg;  // a saturated pixel's value above bg is at least this
  if (!(level > 0.0)) return false;
  double d[2 * 30 + 1];
  bool censored[2 * 30 + 1];
  int n = 0;
  for (int k = -hw; k <= hw; ++k, ++n) {
    const int r = centre + k;
    const double v = at(r);
    // Rows past the image's edge are not data.
    censored[n] = v >= sat;
    d[n] = (r < 0 || r >= h) ? std::numeric_limits<double>::quiet_NaN() : v - bg;
  }
  // Start: mu at the plateau's middle; s and A from the plateau's half
  // length l (A g(l) = level) and the half-maximum half width hm (A g(hm) =
  // level / 2, the candidate's FWHM is measured against the plateau):
  // s^2 = (hm^2 - l^2) / (2 ln 2).
  double mu = 0.5 * (s_first + s_last) - centre;
  const double l = 0.5 * (s_last - s_first + 1);
  const double hm = std::max(0.5 * cand.width_px, l + 0.5);
  double sg = std::sqrt(std::max((hm * hm - l * l) / (2.0 * std::log(2.0)), 0.25));
  double amp = level * std::exp(0.5 * l * l / (sg * sg));
  const auto cost_of = [&](double a, double m, double sgm) {
    double c = 0.0;
    for (int i = 0; i < n; ++i) {
      if (std::isnan(d[i])) continue;
      const double xr = (i - hw) - m;
      const double model = a * std::exp(-0.5 * xr * xr / (sgm * sgm));
      const double res = censored[i] ? std::min(0.0, model - level) : model - d[i];
      c += res * res;
    }
    return c;
  };
  double cost = cost_of(amp, mu, sg);
  double lambda = 1e-3;
  bool converged = false;
  for (int it = 0; it < kIterations && !converged; ++it) {
    // Normal equations J^T J p = -J^T r over the active residuals.
    double jtj[3][3] = {}, jtr[3] = {};
    for (int i = 0; i < n; ++i) {
      if (std::isnan(d[i])) continue;
      const double xr = (i - hw) - mu;
      const double g = std::exp(-0.5 * xr * xr / (sg * sg));
      const double model = amp * g;
      double res = model - d[i];
      if (censored[i]) {
        if (model >= level) continue;  // inactive: the model agrees with "at least"
        res = model - level;
      }
      const double j[3] = {g, model * xr / (sg * sg), model * xr * xr / (sg * sg * sg)};
      for (int a = 0; a < 3; ++a) {
        jtr[a] += j[a] * res;
        for (int b = 0; b < 3; ++b) jtj[a][b] += j[a] * j[b];
      }
    }
    bool improved = false;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      double m[3][3];
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) m[a][b] = jtj[a][b] + (a == b ? lambda * jtj[a][a] : 0.0);
      const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                         m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
      if (!(std::abs(det) > 0.0)) return false;
      // Cramer's rule for m p = -jtr.
      const double r0 = -jtr[0], r1 = -jtr[1], r2 = -jtr[2];
      const double p0 =
          (r0 * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (r1 * m[2][2] - m[1][2] * r2) +
           m[0][2] * (r1 * m[2][1] - m[1][1] * r2)) /
          det;
      const double p1 =
          (m[0][0] * (r1 * m[2][2] - m[1][2] * r2) - r0 * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * r2 - r1 * m[2][0])) /
          det;
      const double p2 =
          (m[0][0] * (m[1][1] * r2 - r1 * m[2][1]) - m[0][1] * (m[1][0] * r2 - r1 * m[2][0]) +
           r0 * (m[1][0] * m[2][1] - m[1][1] * m[2][0])) /
          det;
      const double na = amp + p0, nm = mu + p1, ns = sg + p2;
      if (na > 0.0 && ns >= kMinSigmaPx && ns <= kMaxSigmaPx && std::abs(nm) <= hw) {
        const double nc = cost_of(na, nm, ns);
        if (nc <= cost) {
          converged = std::abs(p1) < kStepTolPx && std::abs(p2) < kStepTolPx;
          amp = na;
          mu = nm;
          sg = ns;
          cost = nc;
          lambda = std::max(lambda * 0.3, 1e-9);
          improved = true;
          continue;
        }
      }
      lambda *= 10.0;
    }
    if (!improved) converged = true;  // no step lowers the cost: at the minimum
  }
  if (!(amp >= level)) return false;  // a clipped line's top is above the clip
  // Only a column that is a clipped Gaussian: the residuals' rms (over the
  // active ones) within kMaxResidual of the clip level. Spatter, a shiny
  // wall's smeared light or two surfaces in one column are not; their rows
  // stay the flank fit's or the plateau's centroid (the quality downstream
  // was measured on those).
  constexpr double kMaxResidual = 0.06;
  {
    double c = 0.0;
    int active = 0;
    for (int i = 0; i < n; ++i) {
      if (std::isnan(d[i])) continue;
      const double xr = (i - hw) - mu;
      const double model = amp * std::exp(-0.5 * xr * xr / (sg * sg));
      if (censored[i] && model >= level) continue;
      const double res = censored[i] ? model - level : model - d[i];
      c += res * res;
      ++active;
    }
    if (active < 3 || !(std::sqrt(c / active) <= kMaxResidual * level)) return false;
  }
  *x_out = static_cast<float>(centre - cand.row + mu);
  *width_out = static_cast<float>(kFwhmPerSigma * sg);
  return true;
}

template <typename T>
bool StripeExtractor::refine(const cv::Mat& img, int col, const Candidate& cand, double scale,
                             float* row_out, float* width_out) {
  const int h = img.rows;
  const int hw = params_.window_half_px;
  const T* colp = reinterpret_cast<const T*>(img.data) + col;
  const std::size_t stride = img.step[0] / sizeof(T);
  // Rows each side used by the fit: +-1.5 FWHM for the centroid, and for
  // the Gaussian fit gaussian_half_fit().
  const int half_fit = params_.method == StripeMethod::kGaussian
                           ? gaussian_half_fit(cand)
                           : std::clamp(static_cast<int>(1.5f * cand.width_px + 0.5f), 2, hw);
  // Gather the window (replicating the image's edge rows) as floats: +-hw
  // rows for Steger, +-half_fit for the others.
  float v[2 * 30 + 1];
  const int n = 2 * hw + 1;
  const int p = hw;  // index of the peak in v
  const int r0 = cand.row - hw;
  {
    const int g0 = params_.method == StripeMethod::kSteger ? 0 : p - half_fit;
    const int g1 = params_.method == StripeMethod::kSteger ? n - 1 : p + half_fit;
    if (r0 + g0 >= 0 && r0 + g1 < h) {
      const T* q = colp + static_cast<std::size_t>(r0 + g0) * stride;
      for (int i = g0; i <= g1; ++i, q += stride) v[i] = static_cast<float>(*q);
    } else {
      for (int i = g0; i <= g1; ++i)
        v[i] = static_cast<float>(
            colp[static_cast<std::size_t>(std::clamp(r0 + i, 0, h - 1)) * stride]);
    }
  }
  const float bg = cand.background;
  const float contrast = cand.contrast;

  auto centroid = [&](float* x) {
    float s0 = 0.0f, s1 = 0.0f;
    for (int i = p - half_fit; i <= p + half_fit; ++i) {
      const float wgt = std::max(0.0f, v[i] - bg);
      s0 += wgt;
      s1 += wgt * static_cast<float>(i - p);
    }
    if (!(s0 > 0.0f)) return false;
    *x = s1 / s0;
    return true;
  };

  float x = 0.0f;
  float width = cand.width_px;
  switch (params_.method) {
    case StripeMethod::kCentroid:
      if (!centroid(&x)) return false;
      break;
    case StripeMethod::kGaussian: {
      // Weighted least squares of ln(I - bg) = a + b x + c x^2 over the
      // unsaturated pixels above 15% of the contrast; weights (I - bg)^2
      // make each term's variance about equal. Sums in float (window of at
      // most 61 rows, x relative to the peak), the 3 x 3 solve in double.
      const float sat = static_cast<float>(params_.saturation * scale);
      const float floor_v = std::max(0.15f * contrast, 1.0f);
      int used = 0;
      bool saturated = false;
      // Branch-free: every pixel of the window is accumulated with weight 0
      // when it is saturated or below the floor (no mispredicted branches at
      // the flanks). Per pixel the weight w = (I - bg)^2 and w ln(I - bg).
      const auto weigh = [&](int i, float* w, float* wl) {
        const float d = v[i] - bg;
        const bool sat_i = v[i] >= sat;
        const bool use = !sat_i && d >= floor_v;
        saturated = saturated || sat_i;
        const float lnd =
            sizeof(T) == 1
                ? ln_lut_[static_cast<std::size_t>(kLnLutZero + (use ? static_cast<int>(d) : 1))]
                : ln_diff16(use ? d : 1.0f);
        *w = use ? d * d : 0.0f;
        *wl = *w * lnd;
        used += use ? 1 : 0;
      };
      FitMoments<float> m;
      weigh(p, &m.s0, &m.t0);
      for (int k = 1; k <= half_fit; ++k) {
        float wp = 0, lp = 0, wm = 0, lm = 0;
        weigh(p + k, &wp, &lp);
        weigh(p - k, &wm, &lm);
        m.add_pair(k, wp, lp, wm, lm);
      }
      bool ok = used >= 3 && solve_log_parabola(m.s0, m.s1, m.s2, m.s3, m.s4, m.t0, m.t1, m.t2,
                                                half_fit, &x, &width);
      // A clipped column: the censored fit's row (only the row; the width
      // stays the flank fit's, or the candidate's half-maximum width, which
      // the line-end logic downstream reads).
      if (saturated && params_.censored_fit) {
        float cx = 0.0f, cw = 0.0f;
        if (censored_gaussian<T>(img, col, cand, scale, &cx, &cw)) {
          x = cx;
          ok = true;
        }
      }
      if (!ok) {
        // A flat saturated top with too few unsaturated flank pixels: the
        // centroid of the plateau is the best estimate left.
        if (!saturated || !centroid(&x)) return false;
      }
      break;
    }
    case StripeMethod::kSteger: {
      const int rad = steger_radius_;
      const float* k1 = steger_k1_.data() + rad;
      const float* k2 = steger_k2_.data() + rad;
      auto conv = [&](const float* k, int i) {
        float acc = 0.0f;
        for (int j = -rad; j <= rad; ++j) acc += k[j] * v[std::clamp(i + j, 0, n - 1)];
        return acc;
      };
      // r' at the integer rows around the peak; its + to - zero crossing,
      // located on the cubic through the four nearest samples (the plain
      // Taylor step -r'/r'' is off by a few hundredths of a pixel once the
      // crossing is more than a quarter pixel away).
      const int reach = std::min(hw - 1, rad + 3);
      float r1v[2 * 30 + 1];
      for (int i = p - reach; i <= p + reach; ++i) r1v[i - (p - reach)] = conv(k1, i);
      const int nr = 2 * reach + 1;
      const int pc = reach;  // index of the peak in r1v
      // The nearest crossing to the brightest pixel, up to kStegerReach rows
      // away (speckle or a saturated flat top puts the brightest pixel a row
      // or two off the smoothed line's centre).
      int j = -1;
      for (int d = 0; d < kStegerReach && j < 0; ++d) {
        for (int cand_j : {pc - 1 - d, pc + d}) {
          if (cand_j >= 1 && cand_j + 2 < nr && r1v[cand_j] >= 0.0f && r1v[cand_j + 1] < 0.0f) {
            j = cand_j;
            break;
          }
        }
      }
      if (j < 0 || !(conv(k2, p - reach + j) + conv(k2, p - reach + j + 1) < 0.0f)) return false;
      const double t = cubic_zero_crossing(r1v[j - 1], r1v[j], r1v[j + 1], r1v[j + 2]);
      const int ic = t < 0.5 ? j : j + 1;
      x = static_cast<float>(j - pc + t);
      // Width: the first derivative's extremes lie at +-sqrt(s^2 + sigma^2)
      // for a Gaussian line of standard deviation s; remove the smoothing.
      int imax = 0, imin = nr - 1;
      for (int i = 0; i <= ic; ++i)
        if (r1v[i] > r1v[imax]) imax = i;
      for (int i = ic; i < nr; ++i)
        if (r1v[i] < r1v[imin]) imin = i;
      auto vertex = [&](int i) {
        if (i <= 0 || i >= nr - 1) return static_cast<float>(i);
        const float a = r1v[i - 1], b = r1v[i], c = r1v[i + 1];
        const float den = a - 2.0f * b + c;
        return den != 0.0f ? static_cast<float>(i) + 0.5f * (a - c) / den : static_cast<float>(i);
      };
      const float e = 0.5f * (vertex(imin) - vertex(imax));
      const float sig = static_cast<float>(params_.steger_sigma_px);
      const float s2 = e * e - sig * sig;
      width = kFwhmPerSigma * std::sqrt(std::max(s2, 0.0f));
      if (width > kWideLinePx) {
        float wide_x = 0.0f;
        if (wide_line_row<T>(img, col, cand.row, x, width, scale, &wide_x)) x = wide_x;
      }
      break;
    }
  }
  const float row = static_cast<float>(cand.row) + x;
  if (!(row >= -0.5f && row <= static_cast<float>(h) - 0.5f)) return false;
  *row_out = row;
  *width_out = width;
  return true;
}

}  // namespace seamtrack::vision
