#include "seamtrack/vision/stripe_steep.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace seamtrack::vision {

std::string SteepFaceParams::validate() const {
  if (min_piece_columns < 1 || min_piece_columns > 64)
    return "steep.min_piece_columns must be in 1..64";
  if (max_gap_columns < 1 || max_gap_columns > 4096)
    return "steep.max_gap_columns must be in 1..4096";
  if (!(min_slope_px > 0.0) || !(max_slope_px >= min_slope_px) || !(max_slope_px <= 20.0))
    return "steep.min_slope_px / max_slope_px must satisfy 0 < min <= max <= 20";
  if (!(slope_step_px >= 0.05) || !(slope_step_px <= 2.0))
    return "steep.slope_step_px must be in 0.05..2";
  if (search_columns < 1 || search_columns > 32) return "steep.search_columns must be in 1..32";
  if (search_half_px < 4 || search_half_px > 40) return "steep.search_half_px must be in 4..40";
  if (!(half_px_per_slope >= 0.0) || !(half_px_per_slope <= 10.0))
    return "steep.half_px_per_slope must be in 0..10";
  if (!(min_peak > 0.0) || !(min_peak < 1.0)) return "steep.min_peak must be in (0, 1)";
  if (!(min_fwhm_px >= 1.0) || !(max_fwhm_px >= min_fwhm_px) ||
      !(max_fwhm_px <= 2.0 * search_half_px))
    return "steep.min_fwhm_px / max_fwhm_px must satisfy 1 <= min <= max <= 2 * search_half_px";
  if (!(max_offset_px > 0.0) || !(max_offset_px <= search_half_px))
    return "steep.max_offset_px must be in (0, search_half_px]";
  if (!(max_offset_fwhm >= 0.0) || !(max_offset_fwhm <= 0.5))
    return "steep.max_offset_fwhm must be in 0..0.5";
  if (bridge_rows < 0 || bridge_rows > 8) return "steep.bridge_rows must be in 0..8";
  if (min_run_columns < 1 || min_run_columns > 64) return "steep.min_run_columns must be in 1..64";
  if (!(retake_dim_ratio >= 0.0) || !(retake_dim_ratio <= 1.0))
    return "steep.retake_dim_ratio must be in 0..1";
  return {};
}

namespace {

constexpr int kMaxSearchHalfPx = 40;  // search_half_px's bound (validate())

struct Ridge {
  float centre = 0.0f;    // ROI row, sub-pixel
  float peak = 0.0f;      // above the background, image units
  float fwhm = 0.0f;      // rows
  float light = 0.0f;     // integrated light above the background in the FWHM window
  double centroid = 0.0;  // the centre before it is rounded to float
};

// Column c of an image: its pixel at ROI row r, by the row stride (an
// integer: 8 or 16 bits).
template <typename T>
struct ColumnView {
  ColumnView(const cv::Mat& img, int c)
      : base(img.ptr<T>(0) + c), stride(img.step[0] / sizeof(T)), rows(img.rows) {}
  ColumnView(const T* column, const cv::Mat& img)
      : base(column), stride(img.step[0] / sizeof(T)), rows(img.rows) {}
  int operator()(int r) const { return base[static_cast<std::size_t>(r) * stride]; }
  static constexpr bool kEightBit = sizeof(T) == 1;
  const T* base;
  std::size_t stride;
  int rows;
};

// std::lround(y) for |y| < 2^31 (halfway cases away from zero), without
// the library call: y less its truncation is exact.
inline int round_row(double y) {
  int i = static_cast<int>(y);
  const double f = y - static_cast<double>(i);
  if (f >= 0.5) ++i;
  if (f <= -0.5) --i;
  return i;
}

// The ridge of a column in the search window about ROI row yc: false where
// there is none that a spread line could be (too dim, too narrow, too
// wide, or cut by the window's or the ROI's edge). Its centre is checked
// against the path by on_path(): the measurement depends on the path's row
// only through yc, so the slope search reuses it for every slope that
// rounds to the same row. Pixels are integers, so the strips' and 3-row
// sums (at most 3 x 65535) are exact in int as in float, in any order; a
// sum is at or above the float half maximum exactly where it is at or
// above its ceiling.
// The search window's half height and FWHM limit on a path of `slope` rows
// per column (half_px_per_slope: a steeper face's ridge is wider).
// reach: the peak search's rows each side of the window's centre (the
// offset tolerance plus a row).
struct Window {
  int half = 0;
  float max_fwhm = 0.0f;
  int reach = 0;
};
inline Window window_for(const SteepFaceParams& p, double slope) {
  int half = p.search_half_px;
  if (p.half_px_per_slope > 0.0)
    half = std::max(half,
                    std::min(kMaxSearchHalfPx,
                             static_cast<int>(std::ceil(p.half_px_per_slope * std::abs(slope)))));
  return {half, static_cast<float>(p.max_fwhm_px * half / p.search_half_px),
          static_cast<int>(std::ceil(p.max_offset_px)) + 1};
}

// The windows of one frame's pass: with half_px_per_slope 0 every slope's
// window is the same one, made once; the slope search's slopes
// (min_slope_px + i slope_step_px, either sign: the window depends on the
// slope's magnitude alone) have theirs made once a frame, the first
// kSearchSlopes of them (the defaults search 37 a sign), as a search first
// needs them (prepare()).
constexpr int kSearchSlopes = 128;
struct Windows {
  explicit Windows(const SteepFaceParams& params)
      : p(params), by_slope(params.half_px_per_slope > 0.0), flat(window_for(params, 0.0)) {}
  Window at(double slope) const { return by_slope ? window_for(p, slope) : flat; }
  // The windows of the search's slopes 0 .. steps made (at most kSearchSlopes).
  void prepare(int steps) {
    const int want = std::min(steps + 1, kSearchSlopes);
    for (; made < want; ++made)
      step[made] = by_slope ? window_for(p, p.min_slope_px + made * p.slope_step_px) : flat;
  }
  // The window of the search's slope i (|slope| = min_slope_px + i slope_step_px).
  Window at_step(int i) const {
    return i < made ? step[i] : at(p.min_slope_px + i * p.slope_step_px);
  }
  const SteepFaceParams& p;
  bool by_slope;
  Window flat;
  int made = 0;  // step[0 .. made) are made
  Window step[kSearchSlopes];
};

// The 3-row sums of one column from ROI row `first` on (follow_face's
// slope search): sum[r - first] = px(r - 1) + px(r) + px(r + 1).
struct SumsView {
  const int* sum = nullptr;
  int first = 0;
};

// Inlined into its two callers (the slope search, measure_ridge): the
// call's register saves and argument reloads were 2 % of the pass. With
// kSums, the 3-row sums (the strips, the peak's, the half-maximum walks')
// are read from `sums`, which holds every row the window's sums need
// (lo + 1 .. hi - 1): the same integers, read once a search instead of
// once a window.
template <typename T, bool kSums = false>
__attribute__((always_inline)) inline bool ridge_at(const ColumnView<T>& px, int yc,
                                                    const SteepFaceParams& p, const Window& win,
                                                    float min_peak, Ridge* out,
                                                    SumsView sums = {}) {
  const int h = px.rows;
  const int H = win.half;
  const int lo = yc - H, hi = yc + H;
  if (lo < 1 || hi > h - 2) return false;
  // S[r - lo - 1]: the sum about row r (lo + 1 .. hi - 1).
  const int* S = kSums ? sums.sum + (lo + 1 - sums.first) : nullptr;
  // Background: the darker of the window's two end strips (3 rows each).
  const int top = kSums ? S[0] : px(lo) + px(lo + 1) + px(lo + 2);
  const int bottom = kSums ? S[hi - 2 - lo] : px(hi) + px(hi - 1) + px(hi - 2);
  const float bg = static_cast<float>(std::min(top, bottom)) / 3.0f;
  // Peak: the brightest 3-row sum within the offset tolerance (plus a row),
  // the first of equal ones: the largest of the keys (sum << 8) + 255 - the
  // row's place in the range (a sum is at most 3 x 65535 < 2^18, the range
  // at most 2 (search_half_px + 1) + 1 < 255 rows: the key holds both, and
  // the larger key is the larger sum, else the earlier row), a maximum
  // without a branch on the data.
  const int reach = win.reach;
  const int r0 = std::max(lo + 1, yc - reach), r1 = std::min(hi - 1, yc + reach);
  int key = -1;  // r0 <= yc <= r1: the range is never empty
  if (kSums && r1 - r0 == 6) {
    const int* q = S + (r0 - lo - 1);
    const int k0 = q[0] * 256 + 255, k1 = q[1] * 256 + 254, k2 = q[2] * 256 + 253,
              k3 = q[3] * 256 + 252, k4 = q[4] * 256 + 251, k5 = q[5] * 256 + 250,
              k6 = q[6] * 256 + 249;
    key = std::max(std::max(std::max(k0, k1), std::max(k2, k3)), std::max(std::max(k4, k5), k6));
  } else if (kSums) {
    for (int r = r0; r <= r1; ++r) key = std::max(key, S[r - lo - 1] * 256 + (255 - (r - r0)));
  } else if (r1 - r0 == 6) {
    // The defaults' range (max_offset_px 2: 3 rows each side), unrolled.
    const T* q = px.base + static_cast<std::size_t>(r0 - 1) * px.stride;
    const std::size_t st = px.stride;
    const int x0 = q[0], x1 = q[st], x2 = q[2 * st], x3 = q[3 * st], x4 = q[4 * st], x5 = q[5 * st],
              x6 = q[6 * st], x7 = q[7 * st], x8 = q[8 * st];
    const int k0 = (x0 + x1 + x2) * 256 + 255, k1 = (x1 + x2 + x3) * 256 + 254,
              k2 = (x2 + x3 + x4) * 256 + 253, k3 = (x3 + x4 + x5) * 256 + 252,
              k4 = (x4 + x5 + x6) * 256 + 251, k5 = (x5 + x6 + x7) * 256 + 250,
              k6 = (x6 + x7 + x8) * 256 + 249;
    key = std::max(std::max(std::max(k0, k1), std::max(k2, k3)), std::max(std::max(k4, k5), k6));
  } else {
    int x0 = px(r0 - 1), x1 = px(r0);
    for (int r = r0; r <= r1; ++r) {
      const int x2 = px(r + 1);
      const int s = x0 + x1 + x2;
      key = std::max(key, s * 256 + (255 - (r - r0)));
      x0 = x1;
      x1 = x2;
    }
  }
  const int best = key >> 8;
  const int pr = r0 + 255 - (key & 255);
  const float peak = static_cast<float>(best) / 3.0f - bg;
  if (peak < min_peak) return false;
  // FWHM on the 3-row sums: the rows around pr at or above half the peak.
  const float half = 1.5f * peak + 3.0f * bg;  // half maximum, as a 3-row sum
  const int at_half = static_cast<int>(std::ceil(half));
  // A dark speckle grain inside a wide ridge takes a few rows below half
  // its peak: the extent goes on across up to bridge_rows 3-row sums below
  // half where the light comes back above it (stopped there, the window
  // would be a part of the ridge, its centroid rows off the face). Each
  // side is one scan of the 3-row sums away from pr: a row at or above half
  // extends the ridge, bridge_rows + 1 rows below half in a row end it.
  const int bridge = p.bridge_rows;
  int a = pr, b = pr;
  const std::size_t st = px.stride;
  if (kSums) {
    // The ridge's core first, four rows a compare where SSE2 is there: while
    // all four sums reach half, the row-by-row scan takes each of them (the
    // extent at the farthest, none below half); the first four that do not
    // all reach it, and the rest, row by row.
    int below = 0;
    int r = pr - 1;
#if defined(__SSE2__)
    const __m128i under = _mm_set1_epi32(at_half - 1);  // sums are integers
    // Whether the sums about rows r_low .. r_low + 3 all reach half.
    const auto all_four = [&](int r_low) {
      const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(S + (r_low - lo - 1)));
      return _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(q, under))) == 0xF;
    };
    for (; r - 3 > lo && all_four(r - 3); r -= 4) a = r - 3;
#endif
    for (; r > lo; --r) {
      if (S[r - lo - 1] >= at_half) {
        a = r;
        below = 0;
      } else if (++below > bridge) {
        break;
      }
    }
    below = 0;
    r = pr + 1;
#if defined(__SSE2__)
    for (; r + 3 < hi && all_four(r); r += 4) b = r + 3;
#endif
    for (; r < hi; ++r) {
      if (S[r - lo - 1] >= at_half) {
        b = r;
        below = 0;
      } else if (++below > bridge) {
        break;
      }
    }
  } else {
    int x1 = px(pr - 1), x2 = px(pr);  // rows r, r + 1 of the sum about r
    int below = 0;
    const T* q = px.base + static_cast<std::size_t>(pr - 2) * st;  // row r - 1
    for (int r = pr - 1; r > lo; --r, q -= st) {
      const int x0 = *q;
      const int s = x0 + x1 + x2;
      x2 = x1;
      x1 = x0;
      if (s >= at_half) {
        a = r;
        below = 0;
      } else if (++below > bridge) {
        break;
      }
    }
  }
  if (!kSums) {
    int x0 = px(pr), x1 = px(pr + 1);  // rows r - 1, r of the sum about r
    int below = 0;
    const T* q = px.base + static_cast<std::size_t>(pr + 2) * st;  // row r + 1
    for (int r = pr + 1; r < hi; ++r, q += st) {
      const int x2 = *q;
      const int s = x0 + x1 + x2;
      x0 = x1;
      x1 = x2;
      if (s >= at_half) {
        b = r;
        below = 0;
      } else if (++below > bridge) {
        break;
      }
    }
  }
  if (a - 1 <= lo || b + 1 >= hi) return false;  // the ridge runs out of the window
  const float fwhm = static_cast<float>(b - a + 1);
  if (fwhm < p.min_fwhm_px || fwhm > win.max_fwhm) return false;
  // Centroid of the light above the background over the FWHM rows.
  double s0 = 0.0, s1 = 0.0;
  int r = a;
#if defined(__SSE2__)
  // 8-bit pixels: bg is 0 or at least 1/3, so every v below is a multiple
  // of 2^-25 under 256; v * r and every partial sum of the at most
  // 2 kMaxSearchHalfPx + 1 terms (rows below kExactRows) then fit a double's 53
  // bits: the sums are exact, the same in any order. Four rows a vector.
  constexpr int kExactRows = 8192;
  if (ColumnView<T>::kEightBit && px.rows <= kExactRows) {
    const __m128 vbg = _mm_set1_ps(bg);
    __m128d v01 = _mm_setzero_pd(), v23 = v01, w01 = v01, w23 = v01;
    __m128d r01 = _mm_setr_pd(r, r + 1), r23 = _mm_setr_pd(r + 2, r + 3);
    const __m128d four = _mm_set1_pd(4.0);
    const T* q = px.base + static_cast<std::size_t>(r) * st;  // row r
    for (; r + 3 <= b; r += 4, q += 4 * st) {
      const __m128 p4 = _mm_cvtepi32_ps(_mm_setr_epi32(q[0], q[st], q[2 * st], q[3 * st]));
      const __m128 v = _mm_max_ps(_mm_sub_ps(p4, vbg), _mm_setzero_ps());  // std::max(0, .)
      const __m128d d01 = _mm_cvtps_pd(v), d23 = _mm_cvtps_pd(_mm_movehl_ps(v, v));
      v01 = _mm_add_pd(v01, d01);
      v23 = _mm_add_pd(v23, d23);
      w01 = _mm_add_pd(w01, _mm_mul_pd(d01, r01));
      w23 = _mm_add_pd(w23, _mm_mul_pd(d23, r23));
      r01 = _mm_add_pd(r01, four);
      r23 = _mm_add_pd(r23, four);
    }
    const __m128d v4 = _mm_add_pd(v01, v23), w4 = _mm_add_pd(w01, w23);
    s0 = _mm_cvtsd_f64(v4) + _mm_cvtsd_f64(_mm_unpackhi_pd(v4, v4));
    s1 = _mm_cvtsd_f64(w4) + _mm_cvtsd_f64(_mm_unpackhi_pd(w4, w4));
  }
#endif
  for (; r <= b; ++r) {
    const double v = std::max(0.0f, static_cast<float>(px(r)) - bg);
    s0 += v;
    s1 += v * r;
  }
  if (!(s0 > 0.0)) return false;
  out->centroid = s1 / s0;
  out->centre = static_cast<float>(out->centroid);
  out->peak = peak;
  out->fwhm = fwhm;
  out->light = static_cast<float>(s0);
  return true;
}

// Whether a ridge's centre lies on the path's row y: within max_offset_px,
// or max_offset_fwhm of the ridge's FWHM where that is more (speckle moves a
// wide ridge's centroid by more; the centre's double value: the centroid
// s1 / s0 before it is stored).
inline bool on_path(const Ridge& rg, double y, const SteepFaceParams& p) {
  const double tol = std::max(p.max_offset_px, p.max_offset_fwhm * rg.fwhm);
  return !(std::abs(rg.centroid - y) > tol);
}

// The ridge of column c near ROI row y, on the path (ridge_at, on_path).
template <typename T>
bool measure_ridge(const cv::Mat& img, int c, double y, double slope, const SteepFaceParams& p,
                   const Windows& wins, float min_peak, Ridge* out) {
  Ridge rg;
  if (!ridge_at<T>(ColumnView<T>(img, c), round_row(y), p, wins.at(slope), min_peak, &rg) ||
      !on_path(rg, y, p))
    return false;
  *out = rg;
  return true;
}

constexpr int kMaxSearch = 32;  // SteepFaceParams::search_columns' bound (validate())

// The slope search's last measurement of a column (follow_face): its
// rounded row and window, the result. The frame's pass holds one array of
// them for all its searches (each search marks its columns empty first).
struct Memo {
  int yc = 0;
  int half = 0;
  bool valid = false;  // a measurement is held
  bool found = false;  // ridge_at's answer
  Ridge rg;
};

// From the piece's end at column `anchor` (ROI row y0) into the empty run
// towards `stop` (exclusive), step dir = +1 or -1: the best slope and the
// columns it accepts, written into cols; returns the number written.
template <typename T>
int follow_face(const cv::Mat& img, const SteepFaceParams& p, Windows& wins, Memo* memo,
                float min_peak, int anchor, double y0, int dir, int stop, StripeColumns& cols) {
  const int span = (stop - anchor) * dir - 1;  // empty columns available
  if (span < p.min_run_columns) return 0;
  const int k_search = std::min({p.search_columns, span, kMaxSearch});
  // The slope search: the most columns accepted over the first k_search
  // columns, then the most light. Within one sign the path's row at column
  // k rises with the slope: each column keeps its last measurement (its
  // rounded row, the result), which the next slope rounding to the same row
  // reuses. The best slope's first column is kept: the follow below
  // measures it again at the same row and window (y0 + s), so it is that
  // measurement, accepted.
  Ridge best_first;
  double best_slope = 0.0;
  int best_n = 0;
  float best_light = 0.0f;
  // The path starts at the anchor's row, the piece's end column's centroid.
  // Where that column is the corner (it holds the plate's line and the
  // face's first light), the centroid lies between the two lines, up to the
  // centroid tolerance (max_offset_px) off the face: a straight path from it
  // meets a face of max_slope_px by the search's last column only at
  // max_offset_px / k_search rows per column more.
  const double search_max_slope = p.max_slope_px + p.max_offset_px / k_search;
  const int steps =
      static_cast<int>(std::floor((search_max_slope - p.min_slope_px) / p.slope_step_px));
  const int need = std::min(p.min_run_columns, k_search);
  wins.prepare(steps);
  std::array<const T*, kMaxSearch + 1> base{};  // column anchor + dir k's pixels
  for (int k = 1; k <= k_search; ++k) base[k] = ColumnView<T>(img, anchor + dir * k).base;
  // The path's rounded row at column k on the search's slope i of `sign`
  // (the search's own expression): within a sign it moves with i one way,
  // so slopes 0 and `steps` bound every row the sign's windows are opened
  // about.
  const auto path_row = [&](int sign, int i, int k) {
    return round_row(y0 + sign * (p.min_slope_px + i * p.slope_step_px) * k);
  };
  // A first column too dark for any ridge: a ridge's peak is at most the
  // brightest pixel of its window less the darkest, so where that span
  // over every window the search could open in the column is below
  // min_peak, no slope accepts a column (the search's outcome, found
  // without it).
  {
    const ColumnView<T> col(img, anchor + dir);
    const double reach = p.min_slope_px + steps * p.slope_step_px;
    const int half = wins.at(reach).half;
    const int r0 = std::max(0, round_row(y0 - reach) - half);
    const int r1 = std::min(img.rows - 1, round_row(y0 + reach) + half);
    // Integer pixels: their span in int is the float one, exactly. The span
    // only grows with the rows read: the scan ends after the first block of
    // kSpanRows rows where it reaches min_peak (a lit column, the common
    // case), with the same answer.
    constexpr int kSpanRows = 8;
    int lo = std::numeric_limits<int>::max(), hi = std::numeric_limits<int>::min();
    bool lit = false;
    for (int r = r0; r <= r1 && !lit;) {
      const int end = std::min(r1, r + kSpanRows - 1);
      for (; r <= end; ++r) {
        const int v = col(r);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      lit = !(static_cast<float>(hi - lo) < min_peak);
    }
    if (r0 > r1 || !lit) return 0;
  }
  // The 3-row sums of search columns need .. kSumColumns (those every
  // slope measures, the first of them for all slopes), made once a search
  // (before it for column need, at its first measurement for the others)
  // over every row a window of the search reads them at: the widest window
  // about the farthest rows either way, where that is at most kSumRows
  // rows. Columns before need are measured for few slopes: from their
  // pixels.
  constexpr int kSumColumns = 4, kSumRows = 256;
  int sum_data[kSumColumns + 1][kSumRows];
  SumsView sums[kSumColumns + 1];
  int sums_last[kSumColumns + 1], lowest[kSumColumns + 1];
  bool tried[kSumColumns + 1] = {}, have[kSumColumns + 1] = {};
  const Window widest = wins.at_step(steps);  // the window grows with the slope
  const auto make_sums = [&](int k) {
    tried[k] = true;
    const int first = std::max(1, path_row(-1, steps, k) - widest.half + 1);
    const int last = std::min(img.rows - 2, path_row(+1, steps, k) + widest.half - 1);
    if (last - first + 1 > kSumRows) return;
    const ColumnView<T> px(base[k], img);
    int* d = sum_data[k];
    int low = std::numeric_limits<int>::max();
    if (first <= last) {
      // The last two rows' pixels kept, one pixel read a row, two sums a
      // step (they share a pair: a + (b + c), (b + c) + e; integers, exact).
      const auto st = static_cast<std::ptrdiff_t>(px.stride);
      int a = px(first), b = px(first + 1);  // rows r - 1 and r of the sum about r
      d[0] = low = px(first - 1) + a + b;
      const T* q = px.base + static_cast<std::ptrdiff_t>(first + 2) * st;  // row r + 1
      // d[1 .. n], the sums about rows first + 1 .. last.
      const int n = last - first;
      int i = 1;
      for (; i + 1 <= n; i += 2, q += 2 * st) {
        const int c = q[0], e = q[st];
        const int bc = b + c;
        const int v0 = a + bc, v1 = bc + e;
        d[i] = v0;
        d[i + 1] = v1;
        low = std::min(low, std::min(v0, v1));
        a = c;
        b = e;
      }
      if (i <= n) {
        d[i] = a + b + q[0];
        low = std::min(low, d[i]);
      }
    }
    sums[k] = {d, first};
    sums_last[k] = last;
    lowest[k] = low;
    have[k] = true;
  };
  const int n_sums = std::min(k_search, kSumColumns);
  const auto summed = [&](int k) {
    if (k < need || k > n_sums) return false;
    if (!tried[k]) make_sums(k);
    return have[k];
  };
  // A sign whose windows find no ridge in column need: none of its slopes
  // accepts `need` columns, so none changes the outcome (a slope with
  // fewer never counts). A ridge's peak is its brightest 3-row sum within
  // `reach` rows of the window's centre less the darker end strip's (a
  // 3-row sum too), each over 3: at most the brightest sum within reach of
  // the sign's rows less the column's lowest (float division and
  // subtraction keep the order). Where neither sign can, the search finds
  // nothing.
  bool dead[2] = {false, false};  // sign -1, +1
  if (summed(need)) {
    const int k = need, first = sums[k].first, last = sums_last[k];
    for (int si = 0; si < 2; ++si) {
      const int sign = si ? 1 : -1;
      const int y_lo = si ? path_row(sign, 0, k) : path_row(sign, steps, k);
      const int y_hi = si ? path_row(sign, steps, k) : path_row(sign, 0, k);
      const int r0 = std::max(first, y_lo - widest.reach);
      const int r1 = std::min(last, y_hi + widest.reach);
      int brightest = std::numeric_limits<int>::min();
      for (int r = r0; r <= r1; ++r) brightest = std::max(brightest, sums[k].sum[r - first]);
      dead[si] =
          r0 > r1 ||
          static_cast<float>(brightest) / 3.0f - static_cast<float>(lowest[k]) / 3.0f < min_peak;
    }
    if (dead[0] && dead[1]) return 0;
  }
  for (int sign = -1; sign <= 1; sign += 2) {
    if (dead[sign > 0]) continue;
    for (int k = 1; k <= k_search; ++k) memo[k].valid = false;
    for (int i = 0; i <= steps; ++i) {
      const double s = sign * (p.min_slope_px + i * p.slope_step_px);
      const Window win = wins.at_step(i);
      // A slope counts only with at least `need` columns accepted (fewer
      // and the search finds no face, whichever slope is best) and replaces
      // the best only with at least best_n: its columns 1 .. P, P the larger
      // of the two. Where P >= 2 its column P (the farthest of them from the
      // piece, where a wrong slope is farthest off the face) is tried first
      // (t = 0), and where it is not accepted, the slope can do neither (the
      // outcome found without its nearer columns; measurements are a
      // column's, row's and window's alone, so the order they are made in
      // changes none). Then columns t = 1, 2, ... as they come.
      const int probe = std::max(best_n, need);
      int n = 0;
      float light = 0.0f;
      bool out = false;
      for (int t = probe >= 2 ? 0 : 1; t <= k_search; ++t) {
        const int k = t == 0 ? probe : t;
        const double y = y0 + s * k;
        const int yc = round_row(y);
        Memo& m = memo[k];
        if (!m.valid || m.yc != yc || m.half != win.half) {
          m.valid = true;
          m.yc = yc;
          m.half = win.half;
          m.found = summed(k)
                        ? ridge_at<T, true>(ColumnView<T>(base[k], img), yc, p, win, min_peak,
                                            &m.rg, sums[k])
                        : ridge_at<T>(ColumnView<T>(base[k], img), yc, p, win, min_peak, &m.rg);
        }
        if (!m.found || !on_path(m.rg, y, p)) {
          out = t == 0;
          break;
        }
        if (t == 0) continue;
        ++n;
        light += m.rg.light;
      }
      if (out) continue;
      if (n > best_n || (n == best_n && light > best_light)) {  // n >= 1: column 1 accepted
        best_n = n;
        best_light = light;
        best_slope = s;
        best_first = memo[1].rg;
      }
    }
  }
  if (best_n < need) return 0;
  // Follow the face: the next row from the last centre at the slope the
  // accepted centres show (the searched slope until three are accepted).
  const float roi_y = static_cast<float>(cols.roi.y);
  double slope = best_slope;
  double first_centre = 0.0, last_centre = y0;
  int n = 0;
  int c = anchor + dir;
  for (; c != stop; c += dir) {
    Ridge rg;
    if (n == 0)
      rg = best_first;
    else if (!measure_ridge<T>(img, c, last_centre + slope, slope, p, wins, min_peak, &rg))
      break;
    const auto i = static_cast<std::size_t>(c);
    cols.row_px[i] = rg.centre + roi_y;
    cols.peak[i] = rg.peak;
    cols.width_px[i] = rg.fwhm;
    cols.valid[i] = 1;
    if (n == 0) first_centre = rg.centre;
    ++n;
    last_centre = rg.centre;
    // The slope must stay a steep face's.
    if (n >= 3) {
      const double s = (last_centre - first_centre) / ((n - 1) * dir);
      if (std::abs(s) < p.min_slope_px * 0.5 || std::abs(s) > p.max_slope_px * 1.5) break;
      slope = s * dir;
    }
  }
  if (n < p.min_run_columns) {
    for (int k = 1; k <= n; ++k) cols.valid[static_cast<std::size_t>(anchor + dir * k)] = 0;
    return 0;
  }
  return n;
}

// SteepFaceParams::through_other_lines: the face followed from the piece's
// end at `anchor` (step dir) through the columns up to `stop` (exclusive,
// at most kMaxThroughColumns), empty ones or held by another line. The face
// takes a held column only where that line lies off its ridge (farther than
// on_path's tolerance: two lights; on the ridge, the extractor's narrower
// line is the face's own and is kept); where it takes none, every column is
// restored (the plain pass's empty runs are not this rule's). Returns
// whether it took one; *filled: the columns it filled that were empty.
constexpr int kMaxThroughColumns = 128;

template <typename T>
bool follow_through(const cv::Mat& img, const SteepFaceParams& p, Windows& wins, Memo* memo,
                    float min_peak, int clip, int anchor, int dir, int stop, StripeColumns& cols,
                    int* filled) {
  const int span = std::min((stop - anchor) * dir - 1, kMaxThroughColumns);
  if (span < p.min_run_columns) return false;
  struct Saved {
    float row, peak, width;
    std::uint8_t valid;
  } saved[kMaxThroughColumns];
  const auto at = [&](int k) { return static_cast<std::size_t>(anchor + dir * k); };
  for (int k = 1; k <= span; ++k)
    saved[k - 1] = {cols.row_px[at(k)], cols.peak[at(k)], cols.width_px[at(k)], cols.valid[at(k)]};
  const auto restore = [&](int k) {
    const Saved& v = saved[k - 1];
    cols.row_px[at(k)] = v.row;
    cols.peak[at(k)] = v.peak;
    cols.width_px[at(k)] = v.width;
    cols.valid[at(k)] = v.valid;
  };
  const float roi_y = static_cast<float>(cols.roi.y);
  const int n = follow_face<T>(img, p, wins, memo, min_peak, anchor,
                               cols.row_px[static_cast<std::size_t>(anchor)] - roi_y, dir,
                               anchor + dir * (span + 1), cols);
  int taken = 0, empty = 0;
  for (int k = 1; k <= span; ++k) {
    const Saved& v = saved[k - 1];
    if (k > n) {
      restore(k);  // beyond the face (follow_face clears a run it drops)
    } else if (!v.valid) {
      ++empty;
    } else if (std::abs(v.row - cols.row_px[at(k)]) <=
               std::max(p.max_offset_px, p.max_offset_fwhm * cols.width_px[at(k)])) {
      restore(k);
    } else {
      ++taken;
    }
  }
  // A taken column whose ridge clips at full scale: its FWHM and centroid
  // are those of a plateau widened by bloom (charge spilled along the
  // column), which near the root merges with the other face's or the wall's
  // light; a found line gives way only to a measured ridge.
  bool clipped = false;
  for (int k = 1; k <= std::min(n, span) && !clipped; ++k) {
    if (!saved[k - 1].valid || cols.valid[at(k)] == 0 || cols.row_px[at(k)] == saved[k - 1].row)
      continue;
    const ColumnView<T> px(img, anchor + dir * k);
    const double centre = cols.row_px[at(k)] - roi_y, half = 0.5 * cols.width_px[at(k)];
    const int r0 = std::max(0, round_row(centre - half)),
              r1 = std::min(img.rows - 1, round_row(centre + half));
    for (int r = r0; r <= r1; ++r)
      if (px(r) >= clip) {
        clipped = true;
        break;
      }
  }
  if (taken == 0 || clipped) {
    for (int k = 1; k <= std::min(n, span); ++k) restore(k);
    return false;
  }
  *filled = empty;
  return true;
}

// The last column of the run of nonzero flags that holds column i (v[i] is
// set), below w: eight flags at a time while none of them is 0.
inline int run_end(const std::uint8_t* v, int i, int w) {
  constexpr std::uint64_t kOnes = 0x0101010101010101ULL, kHighs = 0x8080808080808080ULL;
  while (i + 8 < w) {
    std::uint64_t x;
    std::memcpy(&x, v + i + 1, sizeof x);
    if (((x - kOnes) & ~x & kHighs) != 0) break;  // a 0 among the eight
    i += 8;
  }
  while (i + 1 < w && v[i + 1]) ++i;
  return i;
}

// SteepFaceParams::through_other_lines over the frame's columns after the
// plain pass: at each piece's end whose next line (across one or more
// empty columns: the extractor's own jumps are left to it) starts farther
// from it than a searched face moves over as many columns, the face from
// the piece's end forwards through the next line's columns
// (up to the piece after them), else from the next line's start backwards
// through the piece's (where that line is a piece too). Returns the empty
// columns filled.
template <typename T>
int recover_through(const SteepFaceParams& p, const cv::Mat& img, Windows& wins, Memo* memo,
                    float min_peak, int clip, StripeColumns& cols) {
  const int w = cols.count;
  const std::uint8_t* valid = cols.valid.data();
  const std::uint8_t* cut = cols.cut.data();
  // The farthest a searched face moves per column from the piece's end.
  const double per_column = p.max_slope_px + p.max_offset_px;
  int filled = 0;
  int prev_end = -1;  // the last column of the piece before (-1: none)
  int c = 0;
  while (c < w) {
    if (!valid[c]) {
      ++c;
      continue;
    }
    const int e = run_end(valid, c, w);
    int g = e + 1;
    while (g < w && !valid[g] && !cut[g]) ++g;
    if (g >= w || !valid[g]) {
      prev_end = e;
      c = g;
      continue;
    }
    const auto ie = static_cast<std::size_t>(e), ig = static_cast<std::size_t>(g);
    if (std::abs(cols.row_px[ig] - cols.row_px[ie]) > per_column * (g - e)) {
      const int ne = run_end(valid, g, w);
      int n = 0;
      if (e - c + 1 >= p.min_piece_columns) {
        int h = ne + 1;  // the piece after the next line (or a cut column, the end)
        while (h < w && !valid[h] && !cut[h]) ++h;
        if (follow_through<T>(img, p, wins, memo, min_peak, clip, e, +1, h, cols, &n)) {
          filled += n;
          prev_end = e;
          c = e + 1;
          continue;
        }
      }
      if (ne - g + 1 >= p.min_piece_columns) {
        int h = c - 1;  // the piece before this one (or a cut column, the start)
        while (h > prev_end && !cut[h]) --h;
        if (follow_through<T>(img, p, wins, memo, min_peak, clip, g, -1, h, cols, &n)) filled += n;
      }
    }
    prev_end = e;
    c = g;
  }
  return filled;
}

template <typename T>
int recover(const SteepFaceParams& p, const cv::Mat& img, double full_scale, StripeColumns& cols) {
  const int w = cols.count;
  const std::uint8_t* valid = cols.valid.data();
  const std::uint8_t* cut = cols.cut.data();
  const auto min_peak = static_cast<float>(p.min_peak * full_scale);
  const float roi_y = static_cast<float>(cols.roi.y);
  Windows wins(p);
  Memo memo[kMaxSearch + 1];
  int filled = 0;
  int c = 0;
  while (c < w) {
    // A piece: a run of valid columns.
    if (!valid[c]) {
      ++c;
      continue;
    }
    const int e = run_end(valid, c, w);
    // The empty run after it and the piece after that.
    int g = e + 1;
    while (g < w && !valid[g] && !cut[g]) ++g;
    if (g >= w || !valid[g] || g == e + 1) {
      c = g;
      continue;
    }
    const int ne = run_end(valid, g, w);
    const int gap = g - e - 1;
    if (e - c + 1 >= p.min_piece_columns && ne - g + 1 >= p.min_piece_columns &&
        gap <= p.max_gap_columns) {
      // From the left piece's end forwards, then from the right piece's
      // start backwards over what is left.
      const int left =
          follow_face<T>(img, p, wins, memo, min_peak, e,
                         cols.row_px[static_cast<std::size_t>(e)] - roi_y, +1, g, cols);
      const int right =
          follow_face<T>(img, p, wins, memo, min_peak, g,
                         cols.row_px[static_cast<std::size_t>(g)] - roi_y, -1, e + left, cols);
      filled += left + right;
      // A piece's end column beside a recovered face holds both lines'
      // light: where it is much dimmer than the piece (retake_dim_ratio of
      // its 3 columns before), its row is the fainter line's tail; the
      // face's ridge there, continued from its two recovered columns,
      // takes its place.
      const auto retake_end = [&](int end, int step) {
        // end: the piece's end column; end + step, end + 2 step: recovered.
        const auto i0 = static_cast<std::size_t>(end);
        const auto i1 = static_cast<std::size_t>(end + step);
        const auto i2 = static_cast<std::size_t>(end + 2 * step);
        float ref = 0.0f;
        for (int k = 1; k <= 3; ++k) ref += cols.peak[static_cast<std::size_t>(end - step * k)];
        if (!(cols.peak[i0] < p.retake_dim_ratio * ref / 3.0f)) return;
        const double y1 = cols.row_px[i1] - roi_y, y2 = cols.row_px[i2] - roi_y;
        Ridge rg;
        if (!measure_ridge<T>(img, end, y1 + (y1 - y2), y1 - y2, p, wins, min_peak, &rg)) return;
        cols.row_px[i0] = rg.centre + roi_y;
        cols.peak[i0] = rg.peak;
        cols.width_px[i0] = rg.fwhm;
      };
      if (p.retake_dim_ratio > 0.0 && e - c + 1 >= 4 && ne - g + 1 >= 4 && left + right >= 2) {
        const bool e1 = left >= 2 || (right >= 2 && g - right == e + 1);
        const bool g1 = right >= 2 || (left >= 2 && e + left == g - 1);
        if (e1) retake_end(e, +1);
        if (g1) retake_end(g, -1);
      }
    }
    c = g;
  }
  // Clipped: at the extractor's saturation level (StripeParams::saturation).
  if (p.through_other_lines)
    filled += recover_through<T>(p, img, wins, memo, min_peak,
                                 static_cast<int>(std::ceil(0.995 * full_scale)), cols);
  cols.valid_count += filled;
  return filled;
}

}  // namespace

int recover_steep_faces(const SteepFaceParams& params, const cv::Mat& roi_image,
                        double full_scale_16, StripeColumns& cols) {
  if (cols.count <= 0 || roi_image.cols != cols.count || roi_image.rows != cols.roi.height ||
      roi_image.channels() != 1)
    return 0;
  if (roi_image.depth() == CV_8U) return recover<std::uint8_t>(params, roi_image, 255.0, cols);
  if (roi_image.depth() == CV_16U)
    return recover<std::uint16_t>(params, roi_image, full_scale_16, cols);
  return 0;
}

}  // namespace seamtrack::vision
