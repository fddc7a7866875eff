#include "seamtrack/vision/profile.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <type_traits>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#endif

// The running sums' AVX2 loop (fit_sums_avx2): x86-64, GCC or Clang, chosen
// at run time (SegmentParams::use_avx2); elsewhere the SSE2 / NEON one.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define SEAMTRACK_SEGMENT_AVX2 1
#else
#define SEAMTRACK_SEGMENT_AVX2 0
#endif

namespace seamtrack::vision {

void Profile::reserve(int capacity) {
  const auto n = static_cast<std::size_t>(std::max(capacity, 0));
  x_mm.assign(n, 0.0);
  y_mm.assign(n, 0.0);
  z_mm.assign(n, 0.0);
  column.assign(n, 0.0f);
  row_px.assign(n, 0.0f);
  peak.assign(n, 0.0f);
  width_px.assign(n, 0.0f);
  roi_cut.assign(n, 0);
  reflection.assign(n, 0);
  count = 0;
}

#if SEAMTRACK_SEGMENT_AVX2 && SEAMTRACK_TRIANGULATION_AVX2
namespace {
// build_profile's arrays, for its AVX2 loop.
struct ProfileArrays {
  const std::uint8_t* valid;
  const float* row_px;
  const float* peak;
  const float* width;
  double* x_mm;
  double* y_mm;
  double* z_mm;
  float* column;
  float* out_row;
  float* out_peak;
  float* out_width;
};
// build_profile's blocks of four columns that all have a point, from
// column c (point n) on, with AVX2 (TriangulationTable::Reader::lanes4_avx2:
// the same bits as lanes4; two blocks a step through prepare8_avx2 while
// both are such blocks), the same stores; returns the first column of
// the first block that is not such a block or would not fit (its points
// follow from point n + the columns done).
[[gnu::target("avx2")]] int full_blocks_avx2(const TriangulationTable::Reader& reader,
                                             const ProfileArrays& arrays, int roi_x, int c,
                                             int count, int n, int cap) {
  // Local copies: the loop's stores may alias what the references point
  // to, so through them every field was read again after each store.
  const TriangulationTable::Reader tr = reader;
  const ProfileArrays a = arrays;
  TriangulationTable::Lanes4 lanes, lanes_hi;
  // Eight columns a step while all eight have a point (one prepare, one
  // test of their valid bytes and region bits), then four.
  for (; c + 8 <= count && n + 8 <= cap; c += 8, n += 8) {
    const __m128i valid8 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(a.valid + c));
    if ((_mm_movemask_epi8(_mm_cmpeq_epi8(valid8, _mm_setzero_si128())) & 0xFF) != 0) break;
    const int u0 = roi_x + c;
    if (tr.prepare8_avx2(u0, a.row_px + c, lanes, lanes_hi) != 0xFF) break;
    const auto k = static_cast<std::size_t>(n);
    tr.lanes4_avx2(u0, lanes, a.x_mm + k, a.y_mm + k, a.z_mm + k);
    tr.lanes4_avx2(u0 + 4, lanes_hi, a.x_mm + k + 4, a.y_mm + k + 4, a.z_mm + k + 4);
    const __m256 cols =
        _mm256_add_ps(_mm256_set1_ps(static_cast<float>(u0)),
                      _mm256_setr_ps(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f));
    _mm256_storeu_ps(a.column + k, cols);
    std::memcpy(a.out_row + k, a.row_px + c, 8 * sizeof(float));
    std::memcpy(a.out_peak + k, a.peak + c, 8 * sizeof(float));
    std::memcpy(a.out_width + k, a.width + c, 8 * sizeof(float));
  }
  for (; c + 4 <= count && n + 4 <= cap; c += 4, n += 4) {
    if (!(a.valid[c] && a.valid[c + 1] && a.valid[c + 2] && a.valid[c + 3])) break;
    const int u0 = roi_x + c;
    tr.prepare4(u0, a.row_px + c, lanes);
    if ((lanes.ok[0] & lanes.ok[1] & lanes.ok[2] & lanes.ok[3]) == 0) break;
    const auto k = static_cast<std::size_t>(n);
    tr.lanes4_avx2(u0, lanes, a.x_mm + k, a.y_mm + k, a.z_mm + k);
    const auto cf = static_cast<float>(u0);
    const float cols[4] = {cf, cf + 1.0f, cf + 2.0f, cf + 3.0f};
    std::memcpy(a.column + k, cols, sizeof cols);
    std::memcpy(a.out_row + k, a.row_px + c, 4 * sizeof(float));
    std::memcpy(a.out_peak + k, a.peak + c, 4 * sizeof(float));
    std::memcpy(a.out_width + k, a.width + c, 4 * sizeof(float));
  }
  return c;
}
}  // namespace
#endif

int build_profile(const StripeColumns& stripe, const TriangulationTable& table, Profile& profile) {
  // The arrays' data pointers held in locals: the loop's stores then need
  // no reload of them, and lookup() is inlined.
  const std::uint8_t* valid = stripe.valid.data();
  const std::uint8_t* cut = stripe.cut.data();
  const float* row_px = stripe.row_px.data();
  const float* peak = stripe.peak.data();
  const float* width = stripe.width_px.data();
  double* x_mm = profile.x_mm.data();
  double* y_mm = profile.y_mm.data();
  double* z_mm = profile.z_mm.data();
  float* column = profile.column.data();
  float* out_row = profile.row_px.data();
  float* out_peak = profile.peak.data();
  float* out_width = profile.width_px.data();
  std::uint8_t* out_cut = profile.roi_cut.data();
  int n = 0;
  const int cap = profile.capacity();
  const auto put = [&](int i, int u, const Eigen::Vector3d& p) {
    const auto s = static_cast<std::size_t>(i);
    const auto k = static_cast<std::size_t>(n++);
    x_mm[k] = p.x();
    y_mm[k] = p.y();
    z_mm[k] = p.z();
    column[k] = static_cast<float>(u);
    out_row[k] = row_px[s];
    out_peak[k] = peak[s];
    out_width[k] = width[s];
  };
  // Four columns at a time through the table's vector lanes (the same
  // arithmetic as lookup()), the rest one by one.
  const int count = stripe.count;
  int c = 0;
  TriangulationTable::Lanes4 lanes;
  const TriangulationTable::Reader tr = table.reader();  // in registers across the stores
#if SEAMTRACK_SEGMENT_AVX2 && SEAMTRACK_TRIANGULATION_AVX2
  static const bool avx2 = __builtin_cpu_supports("avx2") != 0;
  const ProfileArrays arrays{valid, row_px, peak,    width,    x_mm,     y_mm,
                             z_mm,  column, out_row, out_peak, out_width};
#endif
  for (; c + 4 <= count && n < cap; c += 4) {
#if SEAMTRACK_SEGMENT_AVX2 && SEAMTRACK_TRIANGULATION_AVX2
    // The blocks whose four columns all have a point with AVX2, up to the
    // next block that is not one (handled below).
    // (Only from a block whose four columns hold a point: on a sparse
    // stripe each call would cost more than its blocks save.)
    if (avx2 && valid[c] && valid[c + 1] && valid[c + 2] && valid[c + 3]) {
      const int done = full_blocks_avx2(tr, arrays, stripe.roi.x, c, count, n, cap);
      n += done - c;
      c = done;
      if (!(c + 4 <= count && n < cap)) break;
    }
#endif
    const int u0 = stripe.full_column(c);
    tr.prepare4(u0, row_px + c, lanes);
    // Most columns: all four have a point, stored as one block.
    if (n + 4 <= cap && valid[c] && valid[c + 1] && valid[c + 2] && valid[c + 3] &&
        (lanes.ok[0] & lanes.ok[1] & lanes.ok[2] & lanes.ok[3]) != 0) {
      const auto k = static_cast<std::size_t>(n);
      tr.lanes4(u0, lanes, x_mm + k, y_mm + k, z_mm + k);
      const auto cf = static_cast<float>(u0);
      const float cols[4] = {cf, cf + 1.0f, cf + 2.0f, cf + 3.0f};
      std::memcpy(column + k, cols, sizeof cols);
      std::memcpy(out_row + k, row_px + c, 4 * sizeof(float));
      std::memcpy(out_peak + k, peak + c, 4 * sizeof(float));
      std::memcpy(out_width + k, width + c, 4 * sizeof(float));
      n += 4;
      continue;
    }
    for (int k = 0; k < 4 && n < cap; ++k)
      if (valid[c + k] && lanes.ok[k]) put(c + k, u0 + k, tr.lane(u0, lanes, k));
  }
  for (; c < count && n < cap; ++c) {
    if (!valid[c]) continue;
    Eigen::Vector3d p;
    const int u = stripe.full_column(c);
    if (table.lookup(u, row_px[c], &p)) put(c, u, p);
  }
  profile.count = n;
  if (static_cast<int>(profile.reflection.size()) >= n)
    std::fill(profile.reflection.begin(), profile.reflection.begin() + n, std::uint8_t{0});
  std::fill(out_cut, out_cut + n, std::uint8_t{0});
  if (stripe.cut_count == 0) return n;  // most frames
  // A cut line in a neighbouring column continues a point's line if its row
  // lies within Profile::kCutRowsPerColumn per column of the point's (a line
  // seen through a gap, far below, is another surface's). From each cut
  // column to the points within kCutReach columns of it (the points are in
  // column order; the few cut columns found eight at a time).
  const int roi_x = stripe.roi.x;
  const auto index_of = [&](int k) { return static_cast<int>(column[k]) - roi_x; };
  int k0 = 0;  // the first point not before the current cut column's reach
  for (int j = 0; j < stripe.count; ++j) {
    if (j + 8 <= stripe.count) {
      std::uint64_t eight;
      std::memcpy(&eight, cut + j, sizeof eight);
      if (eight == 0) {
        j += 7;
        continue;
      }
    }
    if (!cut[j]) continue;
    while (k0 < n && index_of(k0) < j - Profile::kCutReach) ++k0;
    for (int k = k0; k < n && index_of(k) <= j + Profile::kCutReach; ++k) {
      const int d = index_of(k) - j;  // the cut column lies d columns before point k
      if (d == 0) continue;
      const float reach = Profile::kCutRowsPerColumn * static_cast<float>(std::abs(d));
      if (std::abs(row_px[static_cast<std::size_t>(j)] - out_row[k]) <= reach)
        out_cut[k] |= d > 0 ? Profile::kCutBefore : Profile::kCutAfter;
    }
  }
  return n;
}

std::string SegmentParams::validate() const {
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!pos(split_tol_mm)) return "split_tol_mm must be positive";
  if (!pos(merge_rms_mm) || !pos(merge_max_mm))
    return "merge_rms_mm and merge_max_mm must be positive";
  if (!(std::isfinite(merge_rms_ratio) && merge_rms_ratio >= 1.0))
    return "merge_rms_ratio must be at least 1";
  if (!(std::isfinite(merge_rms_floor_mm) && merge_rms_floor_mm >= 0.0))
    return "merge_rms_floor_mm must not be negative";
  if (min_points < 2) return "min_points must be at least 2";
  if (!pos(max_jump_mm)) return "max_jump_mm must be positive";
  if (!(std::isfinite(steep_jump_mm) && steep_jump_mm >= 0.0))
    return "steep_jump_mm must not be negative";
  if (!(std::isfinite(steep_course_px) && steep_course_px >= 0.0))
    return "steep_course_px must not be negative";
  if (!(std::isfinite(steep_step_ratio) && (steep_step_ratio == 0.0 || steep_step_ratio >= 1.0)))
    return "steep_step_ratio must be 0 or at least 1";
  if (max_gap_columns < 0) return "max_gap_columns must not be negative";
  if (refine_iterations < 0 || refine_iterations > 20) return "refine_iterations must be in 0..20";
  return {};
}

namespace {

// TLS fit over the points of [first, last] whose mask is set (all if null).
// The points visited in order, eight inliers in a row (mask bytes are 0 or
// 1) without a test a point: the same sums in the same order.
Segment fit_masked(const Profile& pr, int first, int last, const std::uint8_t* mask) {
  constexpr std::uint64_t kEightInliers = 0x0101010101010101ULL;
  const auto eight_inliers = [mask](int i) {
    std::uint64_t eight;
    std::memcpy(&eight, mask + i, sizeof eight);
    return eight == kEightInliers;
  };
  Segment s;
  s.first = first;
  s.last = last;
  const TlsFit f = tls_fit(pr, [&](auto&& visit) {
    int i = first;
    if (mask) {
      for (; i + 8 <= last + 1; i += 8) {
        if (eight_inliers(i)) {
#pragma GCC unroll 8
          for (int k = 0; k < 8; ++k) visit(i + k);
        } else {
          for (int k = i; k < i + 8; ++k)
            if (mask[k]) visit(k);
        }
      }
    }
    for (; i <= last; ++i)
      if (!mask || mask[i]) visit(i);
  });
  if (f.n == 0) return s;
  s.centroid = f.centroid;
  s.dir = f.dir;
  if (s.dir.dot(pr.yz(last) - pr.yz(first)) < 0.0) s.dir = -s.dir;
  s.rms_mm = f.rms_mm;
  // The largest |distance| (Segment::distance's arithmetic) over the
  // inliers: a maximum, whatever the order (std::max(md, d) keeps md where d
  // is NaN, as the lanes' d > md ? d : md), two points a vector where eight
  // in a row are inliers.
  using Lanes2 = double __attribute__((vector_size(16)));
  using LaneMask = std::int64_t __attribute__((vector_size(16)));
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  const double cy = s.centroid.x(), cz = s.centroid.y(), dx = s.dir.x(), dy = s.dir.y();
  const auto dist = [&](int k) { return std::abs(dx * (z[k] - cz) - dy * (y[k] - cy)); };
  const Lanes2 vcy = {cy, cy}, vcz = {cz, cz}, vdx = {dx, dx}, vdy = {dy, dy};
  const LaneMask magnitude = {INT64_MAX, INT64_MAX};  // all but the sign bit
  Lanes2 md2 = {0.0, 0.0};
  double md = 0.0;
  int i = first;
  for (; i + 8 <= last + 1; i += 8) {
    if (!mask || eight_inliers(i)) {
      for (int k = i; k < i + 8; k += 2) {
        Lanes2 vy, vz;
        std::memcpy(&vy, y + k, sizeof vy);
        std::memcpy(&vz, z + k, sizeof vz);
        const Lanes2 d = reinterpret_cast<Lanes2>(
            reinterpret_cast<LaneMask>(vdx * (vz - vcz) - vdy * (vy - vcy)) & magnitude);
        md2 = d > md2 ? d : md2;
      }
    } else {
      for (int k = i; k < i + 8; ++k)
        if (mask[k]) md = std::max(md, dist(k));
    }
  }
  for (; i <= last; ++i)
    if (!mask || mask[i]) md = std::max(md, dist(i));
  md = std::max(std::max(md, md2[0]), md2[1]);
  int lo = first, hi = last;
  if (mask) {
    while (!mask[lo]) ++lo;
    while (!mask[hi]) --hi;
  }
  s.max_dev_mm = md;
  s.start = s.project(pr.yz(lo));
  s.end = s.project(pr.yz(hi));
  return s;
}

// The RMS residual of two lines together (each weighted by its points).
double pooled_rms(const Segment& a, const Segment& b) {
  const double na = a.points(), nb = b.points();
  return std::sqrt((na * a.rms_mm * a.rms_mm + nb * b.rms_mm * b.rms_mm) / (na + nb));
}

// Whether one of s's inlier points lies farther than limit from its line
// (Segment::distance's arithmetic; the first such point ends the pass).
// Four points at a time where all four are inliers (whether any point is
// that far does not depend on the order), point by point elsewhere.
bool any_farther(const Profile& pr, const Segment& s, const std::uint8_t* mask, double limit) {
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  const double cy = s.centroid.x(), cz = s.centroid.y(), dx = s.dir.x(), dy = s.dir.y();
  const auto far = [&](int k) { return std::abs(dx * (z[k] - cz) - dy * (y[k] - cy)) > limit; };
  using Lanes2 = double __attribute__((vector_size(16)));
  using LaneMask = std::int64_t __attribute__((vector_size(16)));
  const Lanes2 vcy = {cy, cy}, vcz = {cz, cz}, vdx = {dx, dx}, vdy = {dy, dy},
               vlimit = {limit, limit};
  const LaneMask magnitude = {INT64_MAX, INT64_MAX};  // all but the sign bit
  const auto far2 = [&](int k) {
    Lanes2 vy, vz;
    std::memcpy(&vy, y + k, sizeof vy);
    std::memcpy(&vz, z + k, sizeof vz);
    const Lanes2 c = vdx * (vz - vcz) - vdy * (vy - vcy);
    return reinterpret_cast<Lanes2>(reinterpret_cast<LaneMask>(c) & magnitude) > vlimit;
  };
  constexpr std::uint32_t kAllFour = 0x01010101u;  // four mask bytes of 1
  int i = s.first;
  for (; i + 3 <= s.last; i += 4) {
    std::uint32_t four;
    std::memcpy(&four, mask + i, sizeof four);
    if (four == kAllFour) {
      const LaneMask f = far2(i) | far2(i + 2);
      if (f[0] | f[1]) return true;
    } else {
      for (int k = i; k < i + 4; ++k)
        if (mask[k] && far(k)) return true;
    }
  }
  for (; i <= s.last; ++i)
    if (mask[i] && far(i)) return true;
  return false;
}

}  // namespace

Segment fit_segment(const Profile& profile, int first, int last) {
  return fit_masked(profile, first, last, nullptr);
}

namespace {

// Every running sum starts at kSumBias, far above any sum of the profile's
// terms (mm and mm^2 about a profile point, within a metre): each addition
// then meets the precondition of Dekker's fast two-sum (the running sum is
// the larger), so sum + x is exactly the new sum plus its rounding error,
// which goes to err; lane by lane. A range's sum, the difference of two
// running sums near kSumBias, is exact (Sterbenz), and the errors' sums
// carry the rest. (The type of Segmenter::Pair.)
constexpr double kSumBias = 4294967296.0;  // 2^32
using Lanes = double __attribute__((vector_size(16)));
// Two floats from p widened to double: SSE2's instruction where there is
// one (GCC widens a vector extension's float pair lane by lane through
// memory), the same values either way.
[[gnu::always_inline]] inline Lanes widen2(const float* p) {
#if defined(__SSE2__)
  return reinterpret_cast<Lanes>(
      _mm_cvtps_pd(_mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)))));
#else
  using Floats2 = float __attribute__((vector_size(8)));
  Floats2 f;
  std::memcpy(&f, p, sizeof f);
  return __builtin_convertvector(f, Lanes);
#endif
}
[[gnu::always_inline]] inline void fast_two_sum(Lanes& sum, Lanes& err, Lanes x) {
  const Lanes t = sum + x;
  err += x - (t - sum);
  sum = t;
}

// |d x (p_k - pa)| (2-D cross product) for points k, k + 1 (the scalar
// form's operations in segment(), lane by lane).
struct CrossLanes {
  using LaneMask = std::int64_t __attribute__((vector_size(16)));
  CrossLanes(const double* y_, const double* z_, const Eigen::Vector2d& pa,
             const Eigen::Vector2d& d)
      : y(y_), z(z_), ya{pa.x(), pa.x()}, za{pa.y(), pa.y()}, dx{d.x(), d.x()}, dy{d.y(), d.y()} {}
  [[gnu::always_inline]] Lanes operator()(int k) const {
    Lanes vy, vz;
    std::memcpy(&vy, y + k, sizeof vy);
    std::memcpy(&vz, z + k, sizeof vz);
    const Lanes c = dx * (vz - za) - dy * (vy - ya);
    return reinterpret_cast<Lanes>(reinterpret_cast<LaneMask>(c) & magnitude);
  }
  const double* y;
  const double* z;
  Lanes ya, za, dx, dy;
  LaneMask magnitude = {INT64_MAX, INT64_MAX};  // all but the sign bit
};

// The largest cross product over points k in [k0, k1), at least -1 (the
// scalar scan's start; a NaN never wins): two lanes at a time, two lane
// pairs in flight. The largest of a set of numbers is one number whatever
// the order it is sought in.
double max_cross(const double* y, const double* z, int k0, int k1, const Eigen::Vector2d& pa,
                 const Eigen::Vector2d& d) {
  const CrossLanes cross(y, z, pa, d);
  Lanes m0 = {-1.0, -1.0}, m1 = m0;
  int k = k0;
  for (; k + 4 <= k1; k += 4) {
    const Lanes c0 = cross(k), c1 = cross(k + 2);
    m0 = c0 > m0 ? c0 : m0;
    m1 = c1 > m1 ? c1 : m1;
  }
  double worst = std::max({m0[0], m0[1], m1[0], m1[1]});
  for (; k < k1; ++k) {
    const double c = std::abs(d.x() * (z[k] - pa.y()) - d.y() * (y[k] - pa.x()));
    if (c > worst) worst = c;
  }
  return worst;
}

// The first k in [k0, k1 - 1) whose cross product equals worst, else k1 - 1
// (the scalar search's answer): four points at a time to the first four
// that hold it, then point by point.
int first_cross_at(const double* y, const double* z, int k0, int k1, const Eigen::Vector2d& pa,
                   const Eigen::Vector2d& d, double worst) {
  const CrossLanes cross(y, z, pa, d);
  const Lanes w = {worst, worst};
  int k = k0;
  for (; k + 4 < k1; k += 4) {
    const CrossLanes::LaneMask hit = (cross(k) == w) | (cross(k + 2) == w);
    if (hit[0] | hit[1]) break;
  }
  while (k + 1 < k1 && !(std::abs(d.x() * (z[k] - pa.y()) - d.y() * (y[k] - pa.x())) == worst)) ++k;
  return k;
}

}  // namespace

#if SEAMTRACK_SEGMENT_AVX2
namespace {
// Points at .. at + 3's terms for fit_sums_avx2 (add()'s (y, z, y^2, z^2)
// in x4[k], y z in lane k of *yz4; the same operations lane by lane): the
// differences and products of four points at a time, each point's four
// terms from a transpose.
[[gnu::target("avx2"), gnu::always_inline]] inline void fit_terms4(const double* y, const double* z,
                                                                   int at, __m256d vry, __m256d vrz,
                                                                   __m256d* x4, __m256d* yz4) {
  const __m256d dy4 = _mm256_sub_pd(_mm256_loadu_pd(y + at), vry);
  const __m256d dz4 = _mm256_sub_pd(_mm256_loadu_pd(z + at), vrz);
  const __m256d yy4 = _mm256_mul_pd(dy4, dy4), zz4 = _mm256_mul_pd(dz4, dz4);
  *yz4 = _mm256_mul_pd(dy4, dz4);
  const __m256d a = _mm256_unpacklo_pd(dy4, dz4), b = _mm256_unpackhi_pd(dy4, dz4);
  const __m256d c = _mm256_unpacklo_pd(yy4, zz4), d = _mm256_unpackhi_pd(yy4, zz4);
  x4[0] = _mm256_permute2f128_pd(a, c, 0x20);
  x4[1] = _mm256_permute2f128_pd(b, d, 0x20);
  x4[2] = _mm256_permute2f128_pd(a, c, 0x31);
  x4[3] = _mm256_permute2f128_pd(b, d, 0x31);
}

// build_fit_sums' loop with AVX2: the pairs (y, z) and (y^2, z^2) side by
// side in one 4-lane vector, their sums and errors stored as the two Pairs
// they are (FitSums: sum[0], sum[1] adjacent, err[0], err[1] too). The same
// operations lane by lane, so the same bits; fewer instructions (three
// operands, no register copies; two lane pairs an operation).
[[gnu::target("avx2")]] void fit_sums_avx2(const std::uint8_t* mask, const double* y,
                                           const double* z, int n, double ry, double rz,
                                           double* out, int* count) {
  using Quad = double __attribute__((vector_size(32)));
  constexpr std::size_t kStride = 12;  // doubles per FitSums
  Quad s01 = {kSumBias, kSumBias, kSumBias, kSumBias}, e01 = {0.0, 0.0, 0.0, 0.0};
  // The third pair's lane 0 alone (y z; fast_two_sum's operations): its
  // lane 1 adds only zeros and is never read (fit_from_sums), so it is not
  // stored.
  double s2 = kSumBias, e2 = 0.0;
  int kept = 0;
  const auto add = [&](int i) {
    const Lanes d = {y[i] - ry, z[i] - rz};
    const Lanes dd = d * d;
    const Quad x = {d[0], d[1], dd[0], dd[1]};
    const Quad t = s01 + x;
    e01 += x - (t - s01);
    s01 = t;
    const double yz = d[0] * d[1];
    const double t2 = s2 + yz;
    e2 += yz - (t2 - s2);
    s2 = t2;
  };
  const auto store = [&](int i) {
    double* o = out + static_cast<std::size_t>(i + 1) * kStride;
    std::memcpy(o, &s01, sizeof s01);
    std::memcpy(o + 4, &s2, sizeof s2);
    std::memcpy(o + 6, &e01, sizeof e01);
    std::memcpy(o + 10, &e2, sizeof e2);
  };
  constexpr std::uint64_t kEightInliers = 0x0101010101010101ULL;  // mask bytes are 0 or 1
  const __m256d vry = _mm256_set1_pd(ry), vrz = _mm256_set1_pd(rz);
  __m256d x4[4], yz4;  // fit_terms4's
  const auto add_term = [&](int k) {
    const Quad x = Quad(x4[k]);
    const Quad t = s01 + x;
    e01 += x - (t - s01);
    s01 = t;
    const double yz = Quad(yz4)[k];
    const double t2 = s2 + yz;
    e2 += yz - (t2 - s2);
    s2 = t2;
  };
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t eight;
    std::memcpy(&eight, mask + i, sizeof eight);
    if (eight == kEightInliers) {
      // Eight inliers (most of a profile): no test a point, and the eight
      // counts one store.
#pragma GCC unroll 2
      for (int h = 0; h < 8; h += 4) {
        fit_terms4(y, z, i + h, vry, vrz, x4, &yz4);
#pragma GCC unroll 4
        for (int k = 0; k < 4; ++k) {
          add_term(k);
          store(i + h + k);
        }
      }
      _mm256_storeu_si256(
          reinterpret_cast<__m256i*>(count + i + 1),
          _mm256_add_epi32(_mm256_set1_epi32(kept), _mm256_setr_epi32(1, 2, 3, 4, 5, 6, 7, 8)));
      kept += 8;
    } else {
      // Eight points with an outlier among them: the same terms, an
      // outlier's made 0 (no branch). Adding 0 leaves every sum's bits as
      // they are: a sum (near kSumBias) plus 0 is itself, so its error term
      // adds 0 - 0, and an error sum is never -0 (it starts at +0, and a
      // sum is -0 only where both addends are).
#pragma GCC unroll 2
      for (int h = 0; h < 8; h += 4) {
        fit_terms4(y, z, i + h, vry, vrz, x4, &yz4);
        std::uint32_t four;
        std::memcpy(&four, mask + i + h, sizeof four);
        const __m256i in4 =
            _mm256_cmpgt_epi64(_mm256_cvtepu8_epi64(_mm_cvtsi32_si128(static_cast<int>(four))),
                               _mm256_setzero_si256());
        yz4 = _mm256_and_pd(yz4, _mm256_castsi256_pd(in4));
        x4[0] = _mm256_and_pd(x4[0], _mm256_castsi256_pd(_mm256_permute4x64_epi64(in4, 0x00)));
        x4[1] = _mm256_and_pd(x4[1], _mm256_castsi256_pd(_mm256_permute4x64_epi64(in4, 0x55)));
        x4[2] = _mm256_and_pd(x4[2], _mm256_castsi256_pd(_mm256_permute4x64_epi64(in4, 0xAA)));
        x4[3] = _mm256_and_pd(x4[3], _mm256_castsi256_pd(_mm256_permute4x64_epi64(in4, 0xFF)));
#pragma GCC unroll 4
        for (int k = 0; k < 4; ++k) {
          add_term(k);
          store(i + h + k);
          kept += mask[i + h + k];
          count[i + h + k + 1] = kept;
        }
      }
    }
  }
  for (; i < n; ++i) {
    if (mask[i]) add(i);
    store(i);
    kept += mask[i];
    count[i + 1] = kept;
  }
}

// stripe_sums' pass over a segment whose points are all inliers, with AVX2:
// four points a vector from point i while four are left up to `last`, the
// sums (exact: floats summed in double, so in any order) and the largest
// distance (Segment::distance's arithmetic, lane by lane) folded into the
// caller's two lanes; returns the first point not done.
[[gnu::target("avx2")]] int stripe_sums_quads(const float* peak, const float* width,
                                              const double* y, const double* z, int i, int last,
                                              const Eigen::Vector2d& centroid,
                                              const Eigen::Vector2d& dir, bool deviation, Lanes* p,
                                              Lanes* w, Lanes* md) {
  using Quad = double __attribute__((vector_size(32)));
  using QuadMask = std::int64_t __attribute__((vector_size(32)));
  const Quad cy = Quad{} + centroid.x(), cz = Quad{} + centroid.y(), dx = Quad{} + dir.x(),
             dy = Quad{} + dir.y();
  const QuadMask magnitude = {INT64_MAX, INT64_MAX, INT64_MAX, INT64_MAX};
  Quad qp = {}, qw = {}, qmd = {};
  for (; i + 3 <= last; i += 4) {
    qp += reinterpret_cast<Quad>(_mm256_cvtps_pd(_mm_loadu_ps(peak + i)));
    qw += reinterpret_cast<Quad>(_mm256_cvtps_pd(_mm_loadu_ps(width + i)));
    if (deviation) {
      Quad vy, vz;
      std::memcpy(&vy, y + i, sizeof vy);
      std::memcpy(&vz, z + i, sizeof vz);
      const Quad c = reinterpret_cast<Quad>(
          reinterpret_cast<QuadMask>(dx * (vz - cz) - dy * (vy - cy)) & magnitude);
      qmd = qmd < c ? c : qmd;
    }
  }
  *p += Lanes{qp[0], qp[1]} + Lanes{qp[2], qp[3]};
  *w += Lanes{qw[0], qw[1]} + Lanes{qw[2], qw[3]};
  const Lanes lo = {qmd[0], qmd[1]}, hi = {qmd[2], qmd[3]};
  *md = lo < hi ? hi : lo;
  return i;
}

// max_cross and first_cross_at with AVX2: four points a vector (the same
// operations lane by lane, no fused multiply-add: the same cross products,
// so the same largest one and the same first point that has it). The
// maximum by VMAXPD, which is (c > m ? c : m) lane by lane.
using Quad = double __attribute__((vector_size(32)));
using QuadMask = std::int64_t __attribute__((vector_size(32)));
struct CrossQuads {
  [[gnu::target("avx2"), gnu::always_inline]] CrossQuads(const double* y_, const double* z_,
                                                         const Eigen::Vector2d& pa,
                                                         const Eigen::Vector2d& d)
      : y(y_),
        z(z_),
        ya{pa.x(), pa.x(), pa.x(), pa.x()},
        za{pa.y(), pa.y(), pa.y(), pa.y()},
        dx{d.x(), d.x(), d.x(), d.x()},
        dy{d.y(), d.y(), d.y(), d.y()} {}
  [[gnu::target("avx2"), gnu::always_inline]] Quad operator()(int k) const {
    Quad vy, vz;
    std::memcpy(&vy, y + k, sizeof vy);
    std::memcpy(&vz, z + k, sizeof vz);
    const Quad c = dx * (vz - za) - dy * (vy - ya);
    return reinterpret_cast<Quad>(reinterpret_cast<QuadMask>(c) & magnitude);
  }
  const double* y;
  const double* z;
  Quad ya, za, dx, dy;
  QuadMask magnitude = {INT64_MAX, INT64_MAX, INT64_MAX, INT64_MAX};
};

// max_cross_avx2 also stores each point's cross product at cross_out[k]
// (every point of [k0, k1), some twice: the same value), for
// first_cross_at_avx2 to compare instead of computing them again.
[[gnu::target("avx2")]] double max_cross_avx2(const double* y, const double* z, int k0, int k1,
                                              const Eigen::Vector2d& pa, const Eigen::Vector2d& d,
                                              double* cross_out) {
  const CrossQuads cross(y, z, pa, d);
  Quad m0 = {-1.0, -1.0, -1.0, -1.0}, m1 = m0;
  // By reference: a lambda is not compiled for AVX2, and clang refuses a
  // 256-bit vector passed to it by value (it changes the ABI).
  const auto put = [cross_out](int k, const Quad& c) { std::memcpy(cross_out + k, &c, sizeof c); };
  int k = k0;
  for (; k + 8 <= k1; k += 8) {
    const Quad c0 = cross(k), c1 = cross(k + 4);
    put(k, c0);
    put(k + 4, c1);
    m0 = reinterpret_cast<Quad>(
        _mm256_max_pd(reinterpret_cast<__m256d>(c0), reinterpret_cast<__m256d>(m0)));
    m1 = reinterpret_cast<Quad>(
        _mm256_max_pd(reinterpret_cast<__m256d>(c1), reinterpret_cast<__m256d>(m1)));
  }
  if (k + 4 <= k1) {
    const Quad c0 = cross(k);
    put(k, c0);
    m0 = reinterpret_cast<Quad>(
        _mm256_max_pd(reinterpret_cast<__m256d>(c0), reinterpret_cast<__m256d>(m0)));
    k += 4;
  }
  // The last 1-3 points as the range's last four (a maximum taken again
  // over points it has is the same maximum): no loop of unknown length.
  if (k < k1 && k1 - k0 >= 4) {
    const Quad c1 = cross(k1 - 4);
    put(k1 - 4, c1);
    m1 = reinterpret_cast<Quad>(
        _mm256_max_pd(reinterpret_cast<__m256d>(c1), reinterpret_cast<__m256d>(m1)));
    k = k1;
  }
  double worst = std::max({m0[0], m0[1], m0[2], m0[3], m1[0], m1[1], m1[2], m1[3]});
  for (; k < k1; ++k) {
    const double c = std::abs(d.x() * (z[k] - pa.y()) - d.y() * (y[k] - pa.x()));
    cross_out[k] = c;
    if (c > worst) worst = c;
  }
  return worst;
}

// The first k in [k0, k1 - 1) whose cross product (stored by
// max_cross_avx2) equals worst, else k1 - 1: four points a compare.
[[gnu::target("avx2")]] int first_cross_at_avx2(const double* cross, int k0, int k1, double worst) {
  const Quad w = {worst, worst, worst, worst};
  int k = k0;
  for (; k + 4 < k1; k += 4) {
    Quad c;
    std::memcpy(&c, cross + k, sizeof c);
    const int hit = _mm256_movemask_pd(reinterpret_cast<__m256d>(c == w));
    if (hit != 0) return k + __builtin_ctz(static_cast<unsigned>(hit));  // the block's first
  }
  while (k + 1 < k1 && !(cross[k] == worst)) ++k;
  return k;
}

// The chain cut's test eight points at a time with AVX2 (four_hold(i) and
// four_hold(i + 4) in segment(): the same squared jumps and column steps,
// lane by lane): from point i, past every eight points none of which
// breaks for certain; returns the first i where that fails or fewer than
// eight points are left.
// The squared jumps from points k - 1 .. k + 2 to points k .. k + 3.
[[gnu::target("avx2"), gnu::always_inline]] inline Quad squared_steps(const double* y,
                                                                      const double* z, int k) {
  Quad y1, y0, z1, z0;
  std::memcpy(&y1, y + k, sizeof y1);
  std::memcpy(&y0, y + k - 1, sizeof y0);
  std::memcpy(&z1, z + k, sizeof z1);
  std::memcpy(&z0, z + k - 1, sizeof z0);
  const Quad dy = y1 - y0, dz = z1 - z0;
  return dy * dy + dz * dz;
}
[[gnu::target("avx2")]] int skip_eight_holding(const double* y, const double* z,
                                               const float* column, int i, int n, double jump_sq_lo,
                                               float max_gap) {
  using Floats8 = float __attribute__((vector_size(32)));
  using Ints8 = std::int32_t __attribute__((vector_size(32)));
  const Quad lo = {jump_sq_lo, jump_sq_lo, jump_sq_lo, jump_sq_lo};
  const Floats8 gap = Floats8{} + max_gap;
  for (; i + 7 < n; i += 8) {
    const QuadMask near = (squared_steps(y, z, i) < lo) & (squared_steps(y, z, i + 4) < lo);
    Floats8 c1, c0;
    std::memcpy(&c1, column + i, sizeof c1);
    std::memcpy(&c0, column + i - 1, sizeof c0);
    const Ints8 steps = (c1 - c0) <= gap;
    if ((_mm256_movemask_pd(reinterpret_cast<__m256d>(near)) |
         _mm256_movemask_ps(reinterpret_cast<__m256>(steps)) << 4) != 0xFFF)
      break;
  }
  return i;
}

// The step split's search over a segment whose points are all inliers
// (segment()'s loop: left holds points 0 .. k0 - 2, all every point; the
// split at k leaves points 0 .. k - 1 on the left), with AVX2: two splits a
// vector (lanes: left and right of split k, then of k + 1), the same
// prefix sums in the same order and the same arithmetic lane by lane.
// Returns the first k in k0 .. k1 of the least cost, -1 if none.
[[gnu::target("avx2")]] int best_step_split_avx2(const double* res, int len, int k0, int k1,
                                                 Lanes left, Lanes all) {
  const __m256d all2 = _mm256_insertf128_pd(_mm256_castpd128_pd256(all), all, 1);
  const __m256d zero = _mm256_setzero_pd();
  const __m256d step = _mm256_setr_pd(2.0, -2.0, 2.0, -2.0);
  int best_k = -1;
  double best = 0.0;
  int k = k0;
  __m256d cnt = _mm256_setr_pd(k, len - k, k + 1, len - k - 1);
  // The least cost and its split per lane pair, without a branch: lanes 0
  // and 1 the splits k0, k0 + 2, ..., lanes 2 and 3 k0 + 1, k0 + 3, ...
  // A cost is never NaN (each side's term is masked to v > 0, so 0 .. inf):
  // "not >=" against a NaN start takes each lane pair's first split, then
  // is "<" (a lane pair's first least cost); the two pairs' bests then
  // compare by cost, then split: the first split of the least cost.
  __m256d lane_best = _mm256_set1_pd(std::numeric_limits<double>::quiet_NaN());
  __m256d lane_k = _mm256_set1_pd(-1.0);
  __m256d split_k = _mm256_setr_pd(k, k, k + 1, k + 1);
  const __m256d two = _mm256_set1_pd(2.0);
  for (; k + 1 <= k1;
       k += 2, cnt = _mm256_add_pd(cnt, step), split_k = _mm256_add_pd(split_k, two)) {
    const double d0 = res[k - 1], d1 = res[k];
    const Lanes l0 = left + Lanes{d0, d0} * Lanes{1.0, d0};  // segment()'s moments()
    const Lanes l1 = l0 + Lanes{d1, d1} * Lanes{1.0, d1};
    left = l1;
    const __m256d q = _mm256_insertf128_pd(_mm256_castpd128_pd256(l0), l1, 1);
    const __m256d r = _mm256_sub_pd(all2, q);
    const __m256d sum = _mm256_unpacklo_pd(q, r), sum_sq = _mm256_unpackhi_pd(q, r);
    const __m256d v =
        _mm256_sub_pd(sum_sq, _mm256_div_pd(_mm256_mul_pd(sum, sum), cnt));  // sse_both
    const __m256d both = _mm256_and_pd(v, _mm256_cmp_pd(v, zero, _CMP_GT_OQ));
    const __m256d cost = _mm256_hadd_pd(both, both);  // lanes 0 and 2: the two splits'
    const __m256d take = _mm256_cmp_pd(cost, lane_best, _CMP_NGE_UQ);
    lane_best = _mm256_blendv_pd(lane_best, cost, take);
    lane_k = _mm256_blendv_pd(lane_k, split_k, take);
  }
  if (k > k0) {
    const double b0 = _mm256_cvtsd_f64(lane_best);
    const double b1 = _mm_cvtsd_f64(_mm256_extractf128_pd(lane_best, 1));
    const int s0 = static_cast<int>(_mm256_cvtsd_f64(lane_k));
    const int s1 = static_cast<int>(_mm_cvtsd_f64(_mm256_extractf128_pd(lane_k, 1)));
    const bool second = b1 < b0 || (b1 == b0 && s1 < s0);
    best = second ? b1 : b0;
    best_k = second ? s1 : s0;
  }
  for (; k <= k1; ++k) {
    const double d = res[k - 1];
    left += Lanes{d, d} * Lanes{1.0, d};
    const Lanes right = all - left;
    const Lanes c = {static_cast<double>(k), static_cast<double>(len - k)};
    const Lanes sum = {left[0], right[0]}, sum_sq = {left[1], right[1]};
    const Lanes v = sum_sq - sum * sum / c;
    const Lanes both =
        reinterpret_cast<Lanes>(reinterpret_cast<CrossLanes::LaneMask>(v) & (v > Lanes{0.0, 0.0}));
    const double cost = both[0] + both[1];
    if (best_k < 0 || cost < best) {
      best = cost;
      best_k = k;
    }
  }
  return best_k;
}
}  // namespace
#endif

namespace {
// The chord split's largest cross product over [k0, k1) and the first point
// that has it: with AVX2 where the segmenter uses it.
// (With AVX2 the cross products go through `scratch`, one double a point.)
double chord_max_cross(bool avx2, const double* y, const double* z, int k0, int k1,
                       const Eigen::Vector2d& pa, const Eigen::Vector2d& d, double* scratch) {
#if SEAMTRACK_SEGMENT_AVX2
  if (avx2) return max_cross_avx2(y, z, k0, k1, pa, d, scratch);
#endif
  (void)avx2;
  (void)scratch;
  return max_cross(y, z, k0, k1, pa, d);
}
int chord_first_cross_at(bool avx2, const double* y, const double* z, int k0, int k1,
                         const Eigen::Vector2d& pa, const Eigen::Vector2d& d, double worst,
                         const double* scratch) {
#if SEAMTRACK_SEGMENT_AVX2
  if (avx2) return first_cross_at_avx2(scratch, k0, k1, worst);
#endif
  (void)avx2;
  (void)scratch;
  return first_cross_at(y, z, k0, k1, pa, d, worst);
}
}  // namespace

void Segmenter::build_fit_sums(const Profile& pr, int n) {
  ref_ = pr.yz(n / 2);
  const std::uint8_t* mask = mask_.data();
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  FitSums* out = fit_sums_.data();
  int* count = count_.data();
  const double ry = ref_.x(), rz = ref_.y();
  Pair s0 = {kSumBias, kSumBias}, s1 = s0, s2 = s0, e0 = {0.0, 0.0}, e1 = e0, e2 = e0;
  out[0] = FitSums{{s0, s1, s2}, {e0, e1, e2}};
  count[0] = 0;
#if SEAMTRACK_SEGMENT_AVX2
  static_assert(sizeof(FitSums) == 12 * sizeof(double) && offsetof(FitSums, err) == 48);
  if (avx2_) {
    fit_sums_avx2(mask, y, z, n, ry, rz, reinterpret_cast<double*>(out), count);
    return;
  }
#endif
  int kept = 0;
  for (int i = 0; i < n; ++i) {
    if (mask[i]) {
      const Pair d = {y[i] - ry, z[i] - rz};
      fast_two_sum(s0, e0, d);
      fast_two_sum(s1, e1, d * d);
      fast_two_sum(s2, e2, Pair{d[0] * d[1], 0.0});
    }
    out[i + 1] = FitSums{{s0, s1, s2}, {e0, e1, e2}};
    kept += mask[i];
    count[i + 1] = kept;  // from a register, not a chain through memory
  }
}

// The total-least-squares line of tls_fit() (the same formulas) from the
// range's moments; max_dev_mm is left 0 (the caller computes it where it
// decides).
Segment Segmenter::fit_from_sums(const Profile& pr, int first, int last) const {
  Segment s;
  s.first = first;
  s.last = last;
  const int cnt = inliers(first, last);
  if (cnt == 0) return s;
  const FitSums& lo_sums = fit_sums_[static_cast<std::size_t>(first)];
  const FitSums& hi_sums = fit_sums_[static_cast<std::size_t>(last) + 1];
  const auto range = [&](int m) -> Pair {
    return (hi_sums.sum[m] - lo_sums.sum[m]) + (hi_sums.err[m] - lo_sums.err[m]);
  };
  const Pair first_moments = range(0), squares = range(1);
  const double sy = first_moments[0], sz = first_moments[1];
  const double my = sy / cnt, mz = sz / cnt;
  const double syy = squares[0] - sy * my, szz = squares[1] - sz * mz, syz = range(2)[0] - sy * mz;
  s.centroid = {ref_.x() + my, ref_.y() + mz};
  // theta = atan2(2 syz, syy - szz) / 2 (tls_fit's) without trigonometry:
  // cos 2 theta = c2, sin 2 theta = s2, and the half angle from whichever
  // of cos and sin is the larger (no cancellation).
  const double half_tr = 0.5 * (syy + szz);
  const double disc = std::sqrt(0.25 * (syy - szz) * (syy - szz) + syz * syz);
  if (disc > 0.0) {
    const double c2 = 0.5 * (syy - szz) / disc, s2 = syz / disc;
    if (c2 >= 0.0) {
      const double c = std::sqrt(0.5 * (1.0 + c2));
      s.dir = {c, 0.5 * s2 / c};
    } else {
      const double sn = std::copysign(std::sqrt(0.5 * (1.0 - c2)), s2);
      s.dir = {0.5 * s2 / sn, sn};
    }
  }
  s.rms_mm = std::sqrt(std::max(0.0, half_tr - disc) / cnt);
  if (s.dir.dot(pr.yz(last) - pr.yz(first)) < 0.0) s.dir = -s.dir;
  const std::uint8_t* mask = mask_.data();
  int lo = first, hi = last;
  while (!mask[lo]) ++lo;
  while (!mask[hi]) --hi;
  s.start = s.project(pr.yz(lo));
  s.end = s.project(pr.yz(hi));
  return s;
}

Segmenter::StripeSums Segmenter::stripe_sums(const Profile& pr, const Segment& s, double* max_dev,
                                             bool all_in) const {
  // The sums are exact and the largest distance is one number whatever the
  // order, so the inliers are taken run by run: each run of inliers two
  // points a vector (four with AVX2) without the mask, lane 0 the even
  // offsets from the run's start, lane 1 the odd; points off the mask are
  // passed over eight at a time where all eight are.
  const std::uint8_t* mask = mask_.data();
  const float* peak = pr.peak.data();
  const float* width = pr.width_px.data();
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  const double cy = s.centroid.x(), cz = s.centroid.y(), dx = s.dir.x(), dy = s.dir.y();
  using LaneMask = std::int64_t __attribute__((vector_size(16)));
  const Lanes vcy = {cy, cy}, vcz = {cz, cz}, vdx = {dx, dx}, vdy = {dy, dy};
  const LaneMask magnitude = {INT64_MAX, INT64_MAX};  // all but the sign bit
  Lanes vp = {0.0, 0.0}, vw = vp, vmd = vp;
  int n = 0;
  // Points i .. last, every one an inlier.
  const auto run = [&](int i, int last) {
    n += last - i + 1;
#if SEAMTRACK_SEGMENT_AVX2
    if (avx2_) {
      Lanes qmd;
      i = stripe_sums_quads(peak, width, y, z, i, last, s.centroid, s.dir, max_dev != nullptr, &vp,
                            &vw, &qmd);
      vmd = vmd < qmd ? qmd : vmd;
    }
#endif
    for (; i + 1 <= last; i += 2) {
      vp += widen2(peak + i);
      vw += widen2(width + i);
      if (max_dev) {
        Lanes vy, vz;
        std::memcpy(&vy, y + i, sizeof vy);
        std::memcpy(&vz, z + i, sizeof vz);
        // Segment::distance's arithmetic.
        const Lanes c = reinterpret_cast<Lanes>(
            reinterpret_cast<LaneMask>(vdx * (vz - vcz) - vdy * (vy - vcy)) & magnitude);
        vmd = vmd < c ? c : vmd;  // std::max's comparison, lane by lane
      }
    }
    if (i == last) {
      vp[0] += static_cast<double>(peak[i]);
      vw[0] += static_cast<double>(width[i]);
      if (max_dev) vmd[0] = std::max(vmd[0], std::abs(dx * (z[i] - cz) - dy * (y[i] - cy)));
    }
  };
  if (all_in) {
    run(s.first, s.last);
  } else {
    constexpr std::uint64_t kEightOff = 0;                     // eight mask bytes of 0
    constexpr std::uint64_t kEightIn = 0x0101010101010101ULL;  // mask bytes are 0 or 1
    const auto eight = [mask](int i) {
      std::uint64_t e;
      std::memcpy(&e, mask + i, sizeof e);
      return e;
    };
    int i = s.first;
    while (i <= s.last) {
      while (i + 8 <= s.last + 1 && eight(i) == kEightOff) i += 8;
      while (i <= s.last && !mask[i]) ++i;
      if (i > s.last) break;
      int j = i;
      while (j + 8 <= s.last + 1 && eight(j) == kEightIn) j += 8;
      while (j <= s.last && mask[j]) ++j;
      run(i, j - 1);
      i = j;
    }
  }
  if (max_dev) *max_dev = std::max(vmd[0], vmd[1]);
  StripeSums t;
  t.peak = vp[0] + vp[1];
  t.width = vw[0] + vw[1];
  t.n = n;
  return t;
}

namespace {

// Whether point k (an end of s, or just beyond it) looks like the first
// point of a steep face rather than of s's line: its stripe much dimmer and
// wider than the mean over s's other inliers (`sums`: over all of s's
// inliers; unknown peak / width, 0, never does).
bool stripe_like_face(const Profile& pr, const Segment& s, const std::uint8_t* mask, int k,
                      double sum_peak, double sum_width, int n) {
  constexpr float kFacePeakRatio = 0.5f;   // dimmer than half the line's mean contrast...
  constexpr float kFaceWidthRatio = 1.6f;  // ...and wider than 1.6 times its mean width
  if (k >= s.first && k <= s.last && mask[k]) {
    sum_peak -= pr.peak[static_cast<std::size_t>(k)];
    sum_width -= pr.width_px[static_cast<std::size_t>(k)];
    --n;
  }
  if (n == 0 || !(sum_peak > 0.0) || !(sum_width > 0.0)) return false;
  const auto mean_peak = static_cast<float>(sum_peak / n),
             mean_width = static_cast<float>(sum_width / n);
  const float peak = pr.peak[static_cast<std::size_t>(k)];
  // A steep face's end far dimmer still is the next surface (a root gap's
  // wall lit at grazing incidence), whatever width the method measures
  // there (Steger's stays narrow on a wall's smeared stripe).
  constexpr float kWallPeakRatio = 0.5f;
  constexpr double kSteepSin = 0.342;  // sin 20 deg: lines steeper than this are faces
  if (std::abs(s.dir.y()) > kSteepSin && peak < kWallPeakRatio * mean_peak) return true;
  return peak < kFacePeakRatio * mean_peak &&
         pr.width_px[static_cast<std::size_t>(k)] > kFaceWidthRatio * mean_width;
}

}  // namespace

Segmenter::Segmenter(const SegmentParams& params, int capacity) : params_(params) {
  if (const std::string e = params.validate(); !e.empty())
    throw std::invalid_argument("segment parameters: " + e);
#if SEAMTRACK_SEGMENT_AVX2
  avx2_ = params.use_avx2 && __builtin_cpu_supports("avx2") != 0;
#endif
  stack_.assign(static_cast<std::size_t>(std::max(capacity, 1)) * 2 + 8, {0, 0});
  const auto cap = static_cast<std::size_t>(std::max(capacity, 1));
  mask_.assign(cap, 1);
  fit_sums_.assign(cap + 1, FitSums{});
  count_.assign(cap + 1, 0);
  resid_.assign(cap, 0.0);
}

int Segmenter::segment(const Profile& pr, SegmentList& out) {
  out.count = 0;
  const int n = pr.count;
  if (n < params_.min_points) return 0;
  std::uint8_t* mask = mask_.data();
  std::fill(mask, mask + n, static_cast<std::uint8_t>(1));
  const double tol = params_.split_tol_mm;

  // 1-2. Chains, each split recursively at the point farthest from the chord.
  const float* column = pr.column.data();
  const float max_gap = static_cast<float>(params_.max_gap_columns + 1);
  // Whether point i lies farther than max_jump_mm from point i - 1: the
  // squared distance against the squared limit, the square root only
  // within a relative 1e-9 of it (so the answer is exactly the distance's).
  const double max_jump = params_.max_jump_mm;
  const double jump_sq_lo = max_jump * max_jump * (1.0 - 1e-9),
               jump_sq_hi = max_jump * max_jump * (1.0 + 1e-9);
  const auto jumps = [&](int i) {
    const double q = (pr.yz(i) - pr.yz(i - 1)).squaredNorm();
    if (q > jump_sq_hi) return true;
    if (q < jump_sq_lo) return false;
    return std::sqrt(q) > max_jump;
  };
  int chain = 0;
  int chain_start = 0;
  // A step beyond max_jump_mm that a steep face's chain may take
  // (SegmentParams::steep_jump_mm): within steep_jump_mm, and the chain's
  // last points (from chain_start, at most kCoursePoints) running at least
  // steep_course_px rows per column, or the chain holds one point; and per
  // column it crosses, at most steep_step_ratio times as far as those last
  // points step per column (a face steps along its own course: its step
  // per column changes only as its slope does, which the steep-face pass
  // follows column by column; a step several times the chain's own is the
  // light leaving the face for another surface, such as the root gap's
  // floor or wall between the faces).
  constexpr int kCoursePoints = 4;
  const double steep_jump_sq = params_.steep_jump_mm * params_.steep_jump_mm;
  const double step_ratio_sq = params_.steep_step_ratio * params_.steep_step_ratio;
  const auto steep_continues = [&](int i) {
    if (!(params_.steep_jump_mm > max_jump)) return false;
    const double step_sq = (pr.yz(i) - pr.yz(i - 1)).squaredNorm();
    if (step_sq > steep_jump_sq) return false;
    const int k = i - 1, j = std::max(chain_start, i - kCoursePoints);
    if (j == k) return true;
    const float rows =
        std::abs(pr.row_px[static_cast<std::size_t>(k)] - pr.row_px[static_cast<std::size_t>(j)]);
    const float cols = column[k] - column[j];
    if (!(rows >= static_cast<float>(params_.steep_course_px) * cols)) return false;
    if (!(params_.steep_step_ratio > 0.0)) return true;
    // Both per column, squared: step / crossed <= ratio * own / cols.
    const double crossed = column[i] - column[k];
    const double own_sq = (pr.yz(k) - pr.yz(j)).squaredNorm();
    return step_sq * static_cast<double>(cols) * static_cast<double>(cols) <=
           step_ratio_sq * own_sq * crossed * crossed;
  };
  // Two points at a time where neither breaks for certain (the common
  // case): both squared jumps below jump_sq_lo (where jumps() says no: the
  // distance is then below max_jump whatever the last bit of the square),
  // both column steps within max_gap.
  const double* py = pr.y_mm.data();
  const double* pz = pr.z_mm.data();
  // The squared jumps from points k - 1 and k to points k and k + 1.
  const auto squares = [&](int k) {
    Lanes y1, y0, z1, z0;
    std::memcpy(&y1, py + k, sizeof y1);
    std::memcpy(&y0, py + k - 1, sizeof y0);
    std::memcpy(&z1, pz + k, sizeof z1);
    std::memcpy(&z0, pz + k - 1, sizeof z0);
    const Lanes dy = y1 - y0, dz = z1 - z0;
    return dy * dy + dz * dz;
  };
  const auto two_hold = [&](int i) {
    const Lanes q = squares(i);
    return q[0] < jump_sq_lo && q[1] < jump_sq_lo && column[i] - column[i - 1] <= max_gap &&
           column[i + 1] - column[i] <= max_gap;
  };
  // Four points at a time first (two_hold(i) and two_hold(i + 2), the
  // same tests lane by lane).
  using LaneMask = std::int64_t __attribute__((vector_size(16)));
  using Floats4 = float __attribute__((vector_size(16)));
  using Ints4 = std::int32_t __attribute__((vector_size(16)));
  const Lanes jump_lo2 = {jump_sq_lo, jump_sq_lo};
  const Floats4 max_gap4 = {max_gap, max_gap, max_gap, max_gap};
  const auto four_hold = [&](int i) {
    const LaneMask near = (squares(i) < jump_lo2) & (squares(i + 2) < jump_lo2);
    Floats4 c1, c0;
    std::memcpy(&c1, column + i, sizeof c1);
    std::memcpy(&c0, column + i - 1, sizeof c0);
    const Ints4 steps = (c1 - c0) <= max_gap4;
#if defined(__SSE2__)
    // The lanes' sign bits at once (GCC takes the lanes out one by one).
    return (_mm_movemask_pd(reinterpret_cast<__m128d>(near)) << 4 |
            _mm_movemask_ps(reinterpret_cast<__m128>(steps))) == 0x3F;
#else
    return (near[0] & near[1] & steps[0] & steps[1] & steps[2] & steps[3]) != 0;
#endif
  };
  for (int i = 1; i <= n; ++i) {
#if SEAMTRACK_SEGMENT_AVX2
    if (avx2_) i = skip_eight_holding(py, pz, column, i, n, jump_sq_lo, max_gap);
#endif
    while (i + 3 < n && four_hold(i)) i += 4;
    while (i + 1 < n && two_hold(i)) i += 2;
    const bool breaks =
        i == n || column[i] - column[i - 1] > max_gap || (jumps(i) && !steep_continues(i));
    if (!breaks) continue;
    const int a0 = chain_start, b0 = i - 1;
    chain_start = i;
    if (b0 - a0 + 1 < params_.min_points) {
      for (int k = a0; k <= b0; ++k) mask[k] = 0;
      continue;
    }
    std::size_t top = 0;
    stack_[top++] = {a0, b0};
    int next_first = a0;
    while (top > 0) {
      const auto [a, b] = stack_[--top];
      int split = -1;
      if (b - a >= 2) {
        const Eigen::Vector2d pa = pr.yz(a), pb = pr.yz(b);
        const Eigen::Vector2d d = pb - pa;
        const double len = d.norm();
        if (len > 0.0) {
          // The farthest point by its cross product with the chord (the
          // distance times len: one division for the range, not one per
          // point), four points at a time; the first point that has it.
          const double* y = pr.y_mm.data();
          const double* z = pr.z_mm.data();
          double* cross = resid_.data();  // free until step 3b
          const double worst = chord_max_cross(avx2_, y, z, a + 1, b, pa, d, cross);
          if (worst / len > tol)
            split = chord_first_cross_at(avx2_, y, z, a + 1, b, pa, d, worst, cross);
        } else {
          double worst = tol;
          for (int k = a + 1; k < b; ++k) {
            const double dist = (pr.yz(k) - pa).norm();
            if (dist > worst) {
              worst = dist;
              split = k;
            }
          }
        }
      }
      if (split >= 0 && top + 2 <= stack_.size()) {
        stack_[top++] = {split, b};
        stack_[top++] = {a, split};
        continue;
      }
      // A final piece: [next_first, b] (pieces share split points; the left one keeps it).
      if (b >= next_first && out.count < kMaxSegments) {
        Segment s;
        s.first = next_first;
        s.last = b;
        s.chain = chain;
        out.seg[static_cast<std::size_t>(out.count++)] = s;
      }
      next_first = b + 1;
    }
    ++chain;
  }

  // 3. Small pieces are outliers; then merge neighbours of one chain.
  int m = 0;
  for (int i = 0; i < out.count; ++i) {
    Segment& s = out.seg[static_cast<std::size_t>(i)];
    if (s.points() < params_.min_points) {
      for (int k = s.first; k <= s.last; ++k) mask[k] = 0;
      continue;
    }
    out.seg[static_cast<std::size_t>(m++)] = s;
  }
  out.count = m;
  // The mask holds still from here to the end of step 4: every line there
  // comes from the running sums in O(1).
  build_fit_sums(pr, n);
  for (int i = 0; i < out.count; ++i) {
    const int c = out.seg[static_cast<std::size_t>(i)].chain;
    out.seg[static_cast<std::size_t>(i)] = fit_from_sums(
        pr, out.seg[static_cast<std::size_t>(i)].first, out.seg[static_cast<std::size_t>(i)].last);
    out.seg[static_cast<std::size_t>(i)].chain = c;
  }
  // A pair that failed the merge test fails it again until one of its two
  // segments changes: failed[i] is pair (i, i + 1)'s last outcome.
  std::array<bool, kMaxSegments> failed{};
  bool merged = true;
  while (merged) {
    merged = false;
    for (int i = 0; i + 1 < out.count; ++i) {
      if (failed[static_cast<std::size_t>(i)]) continue;
      const Segment& a = out.seg[static_cast<std::size_t>(i)];
      const Segment& b = out.seg[static_cast<std::size_t>(i + 1)];
      const auto merge_fails = [&] {
        // Neighbours of one chain, or pieces that only a few dropped outlier
        // points separate (not a gap of missing columns: that may be the seam).
        if (a.chain != b.chain) {
          const float col_gap = pr.column[static_cast<std::size_t>(b.first)] -
                                pr.column[static_cast<std::size_t>(a.last)];
          if (b.first - a.last < 2 || col_gap > static_cast<float>(params_.max_gap_columns + 3))
            return true;
        }
        Segment u = fit_from_sums(pr, a.first, b.last);
        if (u.rms_mm > params_.merge_rms_mm) return true;
        // One line must fit about as well as the two pieces do alone.
        if (u.rms_mm >
            std::max(params_.merge_rms_ratio * pooled_rms(a, b), params_.merge_rms_floor_mm))
          return true;
        // The one test that needs a pass (the merged line's max_dev_mm,
        // like every line's, is taken in step 5).
        if (any_farther(pr, u, mask, params_.merge_max_mm)) return true;
        u.chain = a.chain;
        out.seg[static_cast<std::size_t>(i)] = u;
        return false;
      };
      if (merge_fails()) {
        failed[static_cast<std::size_t>(i)] = true;
        continue;
      }
      for (int k = i + 1; k + 1 < out.count; ++k) {
        out.seg[static_cast<std::size_t>(k)] = out.seg[static_cast<std::size_t>(k + 1)];
        failed[static_cast<std::size_t>(k)] = failed[static_cast<std::size_t>(k + 1)];
      }
      --out.count;
      failed[static_cast<std::size_t>(i)] = false;  // the merged line and its next neighbour
      if (i > 0) failed[static_cast<std::size_t>(i - 1)] = false;
      merged = true;
    }
  }

  // 3b. A step below split_tol_mm (a narrow butt gap's mismatch of 0.04 mm;
  // the chord test cannot see it under a few columns of hole):
  // split a segment at its best two-line split where the two sides, each
  // at least min_points inliers, fit far better apart (the merge test
  // above, the other way round).
  for (int i = 0; i < out.count && out.count < kMaxSegments; ++i) {
    const Segment s = out.seg[static_cast<std::size_t>(i)];
    const int len = s.last - s.first + 1;
    // A line fitting within the floor is never split.
    if (len < 2 * params_.min_points || s.rms_mm <= params_.merge_rms_floor_mm) continue;
    // The split is found with the line's own normal for both sides (a
    // step's two sides are parallel): the residuals' variance on each side,
    // from running sums (n, sum, sum of squares); the two sides' own lines
    // then decide.
    double* res = resid_.data();
    // Each side's sum of squared deviations from its mean, max(0, ss - s^2 /
    // n), both sides at once (lane 0 left, lane 1 right: one division for
    // the two; both sides hold at least min_points where it is evaluated).
    using Pair2 = double __attribute__((vector_size(16)));
    using Mask2 = std::int64_t __attribute__((vector_size(16)));
    const auto sse_both = [](Pair2 cnt, Pair2 sum, Pair2 sum_sq) {
      const Pair2 v = sum_sq - sum * sum / cnt;
      const Mask2 positive = v > Pair2{0.0, 0.0};
      return reinterpret_cast<Pair2>(reinterpret_cast<Mask2>(v) & positive);
    };
    int best_k = -1;
    double best = 0.0;
    const int min_pts = params_.min_points;
    const double cy = s.centroid.x(), cz = s.centroid.y(), dx = s.dir.x(), dy = s.dir.y();
    const double* seg_y = pr.y_mm.data() + s.first;
    const double* seg_z = pr.z_mm.data() + s.first;
    if (inliers(s.first, s.last) == len) {
      // Every point an inlier (most segments): the same sums in the same
      // order, without the mask; left_n = k, right_n = len - k.
      // The sum and the sum of squares side by side: (s, ss) += (d, d) *
      // (1, d), the same additions and products lane by lane (d * 1 is d).
      // The residuals two at a time (Segment::distance's arithmetic).
      // The whole line's sums (moments() of every residual in order) as
      // the residuals are made: the same additions and products (d * 1 is
      // d).
      const Pair2 vcy = {cy, cy}, vcz = {cz, cz}, vdx = {dx, dx}, vdy = {dy, dy};
      double all_s = 0.0, all_ss = 0.0;
      int k = 0;
      for (; k + 2 <= len; k += 2) {
        Pair2 vy, vz;
        std::memcpy(&vy, seg_y + k, sizeof vy);
        std::memcpy(&vz, seg_z + k, sizeof vz);
        const Pair2 d = vdx * (vz - vcz) - vdy * (vy - vcy);
        std::memcpy(res + k, &d, sizeof d);
        all_s += d[0];
        all_ss += d[0] * d[0];
        all_s += d[1];
        all_ss += d[1] * d[1];
      }
      for (; k < len; ++k) {
        res[k] = dx * (seg_z[k] - cz) - dy * (seg_y[k] - cy);
        all_s += res[k];
        all_ss += res[k] * res[k];
      }
      const auto moments = [](double d) { return Pair2{d, d} * Pair2{1.0, d}; };
      const Pair2 all = {all_s, all_ss};
      Pair2 left = {0.0, 0.0};
      for (k = 1; k < min_pts; ++k) left += moments(res[k - 1]);  // too few to evaluate
#if SEAMTRACK_SEGMENT_AVX2
      if (avx2_) {
        const int kb = best_step_split_avx2(res, len, k, len - min_pts, left, all);
        if (kb >= 0) best_k = s.first + kb - 1;
      }
#endif
      Pair2 cnt = {static_cast<double>(k), static_cast<double>(len - k)};
      for (; !avx2_ && k <= len - min_pts; ++k, cnt += Pair2{1.0, -1.0}) {
        left += moments(res[k - 1]);  // left: points 0 .. k - 1
        const Pair2 right = all - left;
        const Pair2 both = sse_both(cnt, Pair2{left[0], right[0]}, Pair2{left[1], right[1]});
        const double cost = both[0] + both[1];
        if (best_k < 0 || cost < best) {
          best = cost;
          best_k = s.first + k - 1;
        }
      }
#if SEAMTRACK_SEGMENT_AVX2
    } else if (avx2_) {
      // With AVX2: the inliers' residuals packed, then the all-inlier
      // search over them. A split after an outlier has the sums of the split
      // before it and never wins (a strict "<"), so the best split is after
      // the kb-th inlier, kb the packed search's best: the same sums in the
      // same order, the same split.
      // The residuals (Segment::distance's arithmetic) two at a time where
      // eight points in a row are inliers (mask bytes are 0 or 1), point by
      // point elsewhere; the sums in the points' order either way.
      constexpr std::uint64_t kEightInliers = 0x0101010101010101ULL;
      const std::uint8_t* seg_mask = mask + s.first;
      const Pair2 vcy = {cy, cy}, vcz = {cz, cz}, vdx = {dx, dx}, vdy = {dy, dy};
      int all_n = 0;
      double all_s = 0.0, all_ss = 0.0;
      const auto one = [&](int k) {
        const double d = dx * (seg_z[k] - cz) - dy * (seg_y[k] - cy);
        res[all_n++] = d;
        all_s += d;
        all_ss += d * d;
      };
      int k = 0;
      for (; k + 8 <= len; k += 8) {
        std::uint64_t eight;
        std::memcpy(&eight, seg_mask + k, sizeof eight);
        if (eight != kEightInliers) {
          for (int h = k; h < k + 8; ++h)
            if (seg_mask[h]) one(h);
          continue;
        }
        for (int h = k; h < k + 8; h += 2) {
          Pair2 vy, vz;
          std::memcpy(&vy, seg_y + h, sizeof vy);
          std::memcpy(&vz, seg_z + h, sizeof vz);
          const Pair2 d = vdx * (vz - vcz) - vdy * (vy - vcy);
          std::memcpy(res + all_n, &d, sizeof d);
          all_n += 2;
          all_s += d[0];
          all_ss += d[0] * d[0];
          all_s += d[1];
          all_ss += d[1] * d[1];
        }
      }
      for (; k < len; ++k)
        if (seg_mask[k]) one(k);
      const auto moments = [](double d) { return Pair2{d, d} * Pair2{1.0, d}; };
      Pair2 left = {0.0, 0.0};
      for (k = 1; k < min_pts; ++k) left += moments(res[k - 1]);
      const int kb = all_n >= 2 * min_pts
                         ? best_step_split_avx2(res, all_n, min_pts, all_n - min_pts, left,
                                                Pair2{all_s, all_ss})
                         : -1;
      if (kb >= 0) {
        // The kb-th inlier: the point where the running inlier count
        // (count_, the mask of this step) reaches kb past the line's first.
        const int* count = count_.data();
        best_k = static_cast<int>(std::lower_bound(count + s.first + 1, count + s.last + 2,
                                                   count[s.first] + kb) -
                                  count) -
                 1;
      }
#endif
    } else {
      int all_n = 0;
      double all_s = 0.0, all_ss = 0.0;
      for (int k = 0; k < len; ++k) {
        if (!mask[s.first + k]) continue;
        const double d = s.distance(pr.yz(s.first + k));
        res[k] = d;
        ++all_n;
        all_s += d;
        all_ss += d * d;
      }
      int left_n = 0;
      double left_s = 0.0, left_ss = 0.0;
      for (int k = 1; k < len; ++k) {  // left: points 0 .. k - 1
        if (mask[s.first + k - 1]) {
          const double d = res[k - 1];
          ++left_n;
          left_s += d;
          left_ss += d * d;
        }
        const int right_n = all_n - left_n;
        if (left_n < min_pts || right_n < min_pts) continue;
        const Pair2 both =
            sse_both(Pair2{static_cast<double>(left_n), static_cast<double>(right_n)},
                     Pair2{left_s, all_s - left_s}, Pair2{left_ss, all_ss - left_ss});
        const double cost = both[0] + both[1];
        if (best_k < 0 || cost < best) {
          best = cost;
          best_k = s.first + k - 1;
        }
      }
    }
    if (best_k < 0) continue;
    Segment a = fit_from_sums(pr, s.first, best_k);
    Segment b = fit_from_sums(pr, best_k + 1, s.last);
    const double whole_rms = s.rms_mm;
    if (whole_rms <= params_.merge_rms_ratio * pooled_rms(a, b)) continue;
    // A step, not a bend: where they meet, the two lines stand apart by more
    // than the whole line's RMS (a bowed plate's halves meet; its bow is for
    // q_fit to see).
    const double offset = 0.5 * (std::abs(b.distance(a.end)) + std::abs(a.distance(b.start)));
    if (offset < whole_rms) continue;
    a.chain = s.chain;
    b.chain = s.chain;
    for (int k = out.count; k > i + 1; --k)
      out.seg[static_cast<std::size_t>(k)] = out.seg[static_cast<std::size_t>(k - 1)];
    out.seg[static_cast<std::size_t>(i)] = a;
    out.seg[static_cast<std::size_t>(i + 1)] = b;
    ++out.count;
    --i;  // either part may hold another step
  }

  // 4. Move each boundary between neighbours of one chain to where the two
  // lines explain the points best, refit, repeat.
  const int reach = 2 * params_.min_points;
  // The ranges the squared distances are taken for at once (at the default
  // min_points of 6: 25 points at most).
  constexpr int kRefineRange = 64;
  // Every line here is fit_from_sums of its range under a mask that holds
  // still, so a pair's outcome is a function of its two ranges alone: a
  // pair whose ranges are those it was last weighed with keeps its
  // boundary, and is not weighed again (passed[i]: pair (i, i + 1)'s
  // ranges then; the count of segments holds still in this step).
  std::array<std::array<int, 4>, kMaxSegments> passed;
  for (int i = 0; i < out.count; ++i) passed[static_cast<std::size_t>(i)] = {-1, -1, -1, -1};
  for (int it = 0; it < params_.refine_iterations; ++it) {
    for (int i = 0; i + 1 < out.count; ++i) {
      Segment& a = out.seg[static_cast<std::size_t>(i)];
      Segment& b = out.seg[static_cast<std::size_t>(i + 1)];
      if (a.chain != b.chain) continue;
      const std::array<int, 4> ranges = {a.first, a.last, b.first, b.last};
      if (passed[static_cast<std::size_t>(i)] == ranges) continue;
      passed[static_cast<std::size_t>(i)] = ranges;
      const int lo = std::max(a.first + params_.min_points - 1, a.last - reach);
      const int hi = std::min(b.last - params_.min_points + 1, b.first + reach);
      if (lo > hi) continue;
      // cost(k): points lo..k to a, k+1..hi to b.
      double best = 0.0;
      int best_k = a.last;
      double cost_b_all = 0.0;
      double ca = 0.0, cb = 0.0;
      bool first_k = true;
      const auto consider = [&](int k) {
        const double total = ca + cb;
        if (first_k || total < best) {
          best = total;
          best_k = k;
          first_k = false;
        }
      };
      if (hi - lo < kRefineRange) {
        // Both lines' squared distances of each point first (Segment::
        // distance's arithmetic; two points a vector, a's in sq_a, b's in
        // sq_b), then the same sums in the same order; without the mask
        // where every point of lo .. hi is an inlier.
        using Lanes2 = double __attribute__((vector_size(16)));
        const Lanes2 acy = Lanes2{} + a.centroid.x(), acz = Lanes2{} + a.centroid.y(),
                     adx = Lanes2{} + a.dir.x(), ady = Lanes2{} + a.dir.y();
        const Lanes2 bcy = Lanes2{} + b.centroid.x(), bcz = Lanes2{} + b.centroid.y(),
                     bdx = Lanes2{} + b.dir.x(), bdy = Lanes2{} + b.dir.y();
        std::array<double, kRefineRange + 1> sq_a, sq_b;  // one beyond: a pair's second lane
        for (int k = lo; k <= hi; k += 2) {
          Lanes2 vy, vz;
          if (k < hi) {
            std::memcpy(&vy, py + k, sizeof vy);
            std::memcpy(&vz, pz + k, sizeof vz);
          } else {
            vy = Lanes2{py[k], py[k]};
            vz = Lanes2{pz[k], pz[k]};
          }
          const Lanes2 da = adx * (vz - acz) - ady * (vy - acy);
          const Lanes2 db = bdx * (vz - bcz) - bdy * (vy - bcy);
          const Lanes2 qa = da * da, qb = db * db;
          std::memcpy(sq_a.data() + (k - lo), &qa, sizeof qa);
          std::memcpy(sq_b.data() + (k - lo), &qb, sizeof qb);
        }
        const int span = hi - lo + 1;
        const double* qa = sq_a.data();
        const double* qb = sq_b.data();
        if (inliers(lo, hi) == span) {
          for (int j = 0; j < span; ++j) cost_b_all += qb[j];
          cb = cost_b_all;
          for (int j = 0; j < span; ++j) {
            ca += qa[j];
            cb -= qb[j];
            consider(lo + j);
          }
        } else {
          for (int j = 0; j < span; ++j)
            if (mask[lo + j]) cost_b_all += qb[j];
          cb = cost_b_all;
          for (int j = 0; j < span; ++j) {
            if (mask[lo + j]) {
              ca += qa[j];
              cb -= qb[j];
            }
            consider(lo + j);
          }
        }
      } else {
        for (int k = lo; k <= hi; ++k)
          if (mask[k]) cost_b_all += b.distance(pr.yz(k)) * b.distance(pr.yz(k));
        cb = cost_b_all;
        for (int k = lo; k <= hi; ++k) {
          if (mask[k]) {
            const double da = a.distance(pr.yz(k)), db = b.distance(pr.yz(k));
            ca += da * da;
            cb -= db * db;
          }
          consider(k);
        }
      }
      if (best_k >= b.last || best_k < a.first) continue;
      const int chain_id = a.chain;
      if (inliers(a.first, best_k) < 2 || inliers(best_k + 1, b.last) < 2) continue;
      // The same two ranges: the same two lines.
      if (best_k == a.last && b.first == best_k + 1) continue;
      const int b_last = b.last;
      a = fit_from_sums(pr, a.first, best_k);
      b = fit_from_sums(pr, best_k + 1, b_last);
      a.chain = chain_id;
      b.chain = chain_id;
    }
  }
  // Steps 5 and 6 change the mask: their lines are fitted point by point
  // (fit_masked), and a segment's inlier count and stripe sums are taken
  // when it comes up (then updated along with the mask).

  // 5. Ends: a segment's first or last points that leave its line (a steep
  // face's first points merged into a plate or wall within split_tol_mm:
  // the land below a V-groove wall, a step face) are dropped while they lie
  // farther than kTrimSigmas times the RMS of the rest, and farther than
  // kTrimFloorMm, from the line through the rest; at most kMaxTrim per end.
  constexpr double kTrimSigmas = 3.0;
  constexpr double kTrimFloorMm = 0.003;
  constexpr int kMaxTrim = 3;
  for (int i = 0; i < out.count; ++i) {
    Segment& s = out.seg[static_cast<std::size_t>(i)];
    const int chain_id = s.chain;
    // Its maximum deviation (the mask in its range is still step 4's) and
    // its stripe sums in one pass.
    StripeSums sums = stripe_sums(pr, s, &s.max_dev_mm, inliers(s.first, s.last) == s.points());
    for (int end = 0; end < 2; ++end) {
      for (int t = 0; t < kMaxTrim; ++t) {
        if (sums.n <= params_.min_points) break;
        int k = end == 0 ? s.first : s.last;
        while (!mask[k]) k += end == 0 ? 1 : -1;
        // A dim, wide end point is the first of a steep face (its stripe
        // spreads over rows), whatever its residual.
        const bool faint = stripe_like_face(pr, s, mask, k, sums.peak, sums.width, sums.n);
        // Cheap screen against the line through all points (the end point
        // pulls that line towards itself, so this never trims more); the
        // refit without it decides.
        if (!faint &&
            std::abs(s.distance(pr.yz(k))) <= std::max(kTrimSigmas * s.rms_mm, kTrimFloorMm))
          break;
        const Segment rest =
            end == 0 ? fit_masked(pr, k + 1, s.last, mask) : fit_masked(pr, s.first, k - 1, mask);
        const double r = std::abs(rest.distance(pr.yz(k)));
        if (!faint && r <= std::max(kTrimSigmas * rest.rms_mm, kTrimFloorMm)) break;
        mask[k] = 0;
        sums.peak -= pr.peak[static_cast<std::size_t>(k)];
        sums.width -= pr.width_px[static_cast<std::size_t>(k)];
        --sums.n;
        s = rest;
        s.chain = chain_id;
      }
    }
  }
  // 6. Ends, the other way: points just beyond a segment's end that step 3
  // dropped with a short piece (a plate's last columns cut off together
  // with a few points of a steep face, under speckle) come back while they
  // lie within kGrowSigmas times the segment's RMS (at least kTrimFloorMm)
  // of its line; never past a missing column run that starts a new chain
  // or into a neighbour's points; only on lines within kGrowMaxTiltDeg of
  // the y_S axis.
  constexpr double kGrowSigmas = 3.0;
  constexpr double kGrowMaxTiltDeg = 20.0;
  for (int i = 0; i < out.count; ++i) {
    Segment& s = out.seg[static_cast<std::size_t>(i)];
    // Only plates facing the sensor: a steep wall's end meets its land or
    // root face at a shallow angle, whose first points lie within noise of
    // the wall's line.
    if (std::abs(s.dir.y()) > std::sin(kGrowMaxTiltDeg * M_PI / 180.0)) continue;
    const int chain_id = s.chain;
    // Up to the neighbours' first / last inlier (their ranges may hold
    // points step 5 left out).
    int limit_hi = i + 1 < out.count ? out.seg[static_cast<std::size_t>(i + 1)].first : n;
    while (limit_hi < n && !mask[limit_hi]) ++limit_hi;
    int limit_lo = i > 0 ? out.seg[static_cast<std::size_t>(i - 1)].last : -1;
    while (limit_lo >= 0 && !mask[limit_lo]) --limit_lo;
    const double grow_tol = std::max(kGrowSigmas * s.rms_mm, kTrimFloorMm);
    // From the first / last inlier (step 5 may have left the range's ends out).
    // A neighbour grown before may own the start of this range now.
    int last = std::min(s.last, limit_hi - 1), first = std::max(s.first, limit_lo + 1);
    while (last > first && !mask[last]) --last;
    while (first < last && !mask[first]) ++first;
    const int inlier_first = first, inlier_last = last;
    // s and the mask hold still while it grows: its stripe sums are taken
    // once, when a point beyond it first comes into question.
    StripeSums sums;
    bool have_sums = false;
    const auto face = [&](int k) {
      if (!have_sums) {
        sums = stripe_sums(pr, s);
        have_sums = true;
      }
      return stripe_like_face(pr, s, mask, k, sums.peak, sums.width, sums.n);
    };
    while (last + 1 < limit_hi && !mask[last + 1] &&
           pr.column[static_cast<std::size_t>(last + 1)] -
                   pr.column[static_cast<std::size_t>(last)] <=
               static_cast<float>(params_.max_gap_columns + 1) &&
           std::abs(s.distance(pr.yz(last + 1))) <= grow_tol && !face(last + 1))
      ++last;
    while (first - 1 > limit_lo && !mask[first - 1] &&
           pr.column[static_cast<std::size_t>(first)] -
                   pr.column[static_cast<std::size_t>(first - 1)] <=
               static_cast<float>(params_.max_gap_columns + 1) &&
           std::abs(s.distance(pr.yz(first - 1))) <= grow_tol && !face(first - 1))
      --first;
    if (last == inlier_last && first == inlier_first) continue;
    for (int k = first; k < inlier_first; ++k) mask[k] = 1;
    for (int k = inlier_last + 1; k <= last; ++k) mask[k] = 1;
    s = fit_masked(pr, first, last, mask);
    s.chain = chain_id;
  }
  return out.count;
}

namespace {

// The ROI image's value at full-frame (row, col), summed over rows row-1 ..
// row+1 (speckle and noise move a single pixel's peak by a row); < 0
// outside the image.
double column_sum3(const cv::Mat& img, const Roi& roi, int row, int col) {
  const int c = col - roi.x, r = row - roi.y;
  if (c < 0 || c >= img.cols || r < 1 || r + 1 >= img.rows) return -1.0;
  double s = 0.0;
  for (int k = r - 1; k <= r + 1; ++k)
    s += img.type() == CV_8UC1 ? static_cast<double>(img.at<std::uint8_t>(k, c))
                               : static_cast<double>(img.at<std::uint16_t>(k, c));
  return s;
}

// Column col (full frame) of the ROI image as its 3-row sums at full-frame
// rows: each the exact integer column_sum3 gives (pixels are integers, at
// most 3 x 65535 in int), read from the column's pixels without a check a
// pixel. A column outside the image has no sums.
template <typename T>
struct ColumnSums3 {
  ColumnSums3(const cv::Mat& img, const Roi& roi, int col)
      : stride(static_cast<std::ptrdiff_t>(img.step1())), y0(roi.y) {
    const int c = col - roi.x;
    if (c >= 0 && c < img.cols && img.rows >= 3) {
      base = img.ptr<T>(0) + c;
      rows = img.rows;
    }
  }
  // The first and last full-frame rows with a sum (first > last: none).
  int first() const { return y0 + 1; }
  int last() const { return y0 + rows - 2; }
  bool has(int r) const { return r >= first() && r <= last(); }
  // The sum about row r (has(r)).
  int operator()(int r) const {
    const T* q = base + (r - y0) * stride;
    return static_cast<int>(q[-stride]) + q[0] + q[stride];
  }
  // column_sum3's value: the sum, or -1 where there is none.
  double at(int r) const { return has(r) ? static_cast<double>((*this)(r)) : -1.0; }
  // The lowest sum about rows r0 .. r1 (has() for both, r0 <= r1): the
  // last two rows' pixels kept, one pixel read a row, two rows a step
  // (their sums share a pair: a + (b + c), (b + c) + d; integers, exact).
  int lowest(int r0, int r1) const {
    const T* q = base + (r0 - y0) * stride;  // row r0
    int low = static_cast<int>(q[-stride]) + q[0] + q[stride];
    int a = q[0], b = q[stride];  // rows r - 1 and r of the next sum, about r
    q += 2 * stride;              // row r + 1
    int r = r0 + 1;
    for (; r + 1 <= r1; r += 2, q += 2 * stride) {
      const int c = q[0], d = q[stride];
      const int bc = b + c;
      low = std::min(low, std::min(a + bc, bc + d));
      a = c;
      b = d;
    }
    if (r <= r1) low = std::min(low, a + b + q[0]);
    return low;
  }
  const T* base = nullptr;
  std::ptrdiff_t stride;
  int y0;
  int rows = 0;
};

// Whether column c (full frame) holds a line apart from the row it is read
// at: a local maximum of the 3-row sums (column_sum3) at least apart_px from
// row_px whose contrast over the column's lowest 3-row sum, per row, reaches
// threshold. The column's sums are made once into `sums` (rows up to
// kMaxSumRows; taller ROIs read column_sum3 row by row, as do columns
// outside the image), each the same exact integer sum column_sum3 gives,
// one sliding sum down the column that keeps the lowest as it goes. The
// contrast test is the same in integers: (v - lowest) / 3 >= threshold
// rises with the integer v - lowest, so it holds from the least integer
// that passes it (kept only when passing it).
constexpr int kMaxSumRows = 4096;
// The least integer contrast sum d (of 3-row sums over a lowest one) with
// d / 3 >= threshold: a sum passes the test exactly when it is at least the
// lowest + d (beyond any sum where threshold exceeds full scale).
int least_contrast_sum(double threshold) {
  constexpr int kBeyond = 3 * 65535 + 1;
  int d_min = kBeyond;
  if (threshold <= 65536.0) {
    d_min = std::max(0, static_cast<int>(std::ceil(3.0 * threshold)));
    while (d_min > 0 && (d_min - 1) / 3.0 >= threshold) --d_min;
    while (d_min < kBeyond && !(d_min / 3.0 >= threshold)) ++d_min;
  }
  return d_min;
}
template <typename T>
bool other_line_lit(const cv::Mat& img, const Roi& roi, int c, float row_px, double apart_px,
                    double threshold, std::array<int, kMaxSumRows>& sums) {
  const int cl = c - roi.x;
  const auto near = [&](int r) { return std::abs(r + roi.y - row_px) < apart_px; };
  if (cl < 0 || cl >= img.cols || img.rows > kMaxSumRows) {
    double lowest = -1.0;
    for (int r = roi.y + 1; r + 1 < roi.y + img.rows; ++r) {
      const double v = column_sum3(img, roi, r, c);
      if (v >= 0.0 && (lowest < 0.0 || v < lowest)) lowest = v;
    }
    for (int r = roi.y + 2; r + 2 < roi.y + img.rows; ++r) {
      if (std::abs(r - row_px) < apart_px) continue;
      const double v = column_sum3(img, roi, r, c);
      if (v >= column_sum3(img, roi, r - 1, c) && v >= column_sum3(img, roi, r + 1, c) &&
          (v - lowest) / 3.0 >= threshold)
        return true;
    }
    return false;
  }
  const int h = img.rows;
  if (h < 5) return false;  // no row 2 .. h - 3 to test
  const int d_min = least_contrast_sum(threshold);
  int* sm = sums.data();
  const T* px = img.ptr<T>(0) + cl;
  const auto st = static_cast<std::ptrdiff_t>(img.step1());
  int v = static_cast<int>(px[0]) + px[st] + px[2 * st];  // about row 1
  sm[1] = v;
  int lowest = v;
  const T* in = px + 3 * st;  // row r + 1, for r = 2
  const T* out = px;          // row r - 2
  for (int r = 2; r + 1 < h; ++r, in += st, out += st) {
    v += static_cast<int>(*in) - static_cast<int>(*out);
    sm[r] = v;
    lowest = std::min(lowest, v);
  }
  // The rows near row_px: one interval (the distance rises with r), about
  // the row nearest row_px (apart_px >= kApartMinPx: that row is in it).
  const int rc = static_cast<int>(std::lround(row_px)) - roi.y;
  if (!near(rc)) {
    for (int r = 2; r + 2 < h; ++r)
      if (!near(r) && sm[r] - lowest >= d_min && sm[r] >= sm[r - 1] && sm[r] >= sm[r + 1])
        return true;
    return false;
  }
  int ex_lo = rc, ex_hi = rc;
  while (ex_lo >= 2 && near(ex_lo - 1)) --ex_lo;
  while (ex_hi + 2 < h && near(ex_hi + 1)) ++ex_hi;
  // A row's contrast test as sm[r] >= lowest + d_min (< 2^19: no overflow),
  // four rows a compare where SSE2 is there; the rows passing it are then
  // tested in full.
  const int at_least = lowest + d_min;
  const auto lit = [&](int r0, int r1) {  // rows r0 .. r1 - 1
    int r = r0;
#if defined(__SSE2__)
    const __m128i below = _mm_set1_epi32(at_least - 1);
    for (; r + 4 <= r1; r += 4) {
      const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(sm + r));
      if (_mm_movemask_epi8(_mm_cmpgt_epi32(q, below)) == 0) continue;
      for (int k = r; k < r + 4; ++k)
        if (sm[k] >= at_least && sm[k] >= sm[k - 1] && sm[k] >= sm[k + 1]) return true;
    }
#endif
    for (; r < r1; ++r)
      if (sm[r] >= at_least && sm[r] >= sm[r - 1] && sm[r] >= sm[r + 1]) return true;
    return false;
  };
  return lit(2, std::min(ex_lo, h - 2)) || lit(std::max(ex_hi + 1, 2), h - 2);
}

// The 3-row sums of kBlockColumns neighbouring columns of the ROI image
// over all its rows, each the exact integer column_sum3 gives, made in one
// pass down the rows (a row's columns side by side: 8-bit columns 16 a
// vector where SSE2 is there, their sums in 16 bits: at most 765), with
// each column's lowest; and, for a least sum per column, the rows (roi.y + 2
// .. roi.y + rows - 3, other_line_lit's) whose sum reaches it, per column in
// rising order: few, a line's brightest rows. The tests of a run's columns (other_line_lit, the
// twins' reread) read them from one block: a column's test costs its bright rows, not a pass of its
// own down the column. For images kBlockColumns or more columns wide with 5 .. kBlockMaxRows rows
// (fits()); 32 KB for 8-bit images, 48 KB for 16-bit ones (on the stack of a caller: no
// allocation).
constexpr int kBlockColumns = 16, kBlockMaxRows = 512;
template <typename T>
class SumBlock {
 public:
  static bool fits(const cv::Mat& img) {
    return img.cols >= kBlockColumns && img.rows >= 5 && img.rows <= kBlockMaxRows;
  }
  // Whether full-frame column c has been made (build) and its index k.
  bool holds(int c) const { return rows_ > 0 && c >= c0_ && c < c0_ + kBlockColumns; }
  int index(int c) const { return c - c0_; }
  // The columns from full-frame column c on (fits(img)), from the image's
  // first column where c lies before it, from kBlockColumns before the
  // image's end where c lies nearer to it.
  void build(const cv::Mat& img, const Roi& roi, int c) {
    const int cl = std::max(0, std::min(c - roi.x, img.cols - kBlockColumns));
    c0_ = roi.x + cl;
    y0_ = roi.y;
    rows_ = img.rows;
    const T* px = img.ptr<T>(0) + cl;
    const auto st = static_cast<std::ptrdiff_t>(img.step1());
    Sum* out = sum_.data();
#if defined(__SSE2__)
    if constexpr (sizeof(T) == 1) {
      // Sums of 3 8-bit pixels fit 16 bits (at most 765: signed compares).
      const __m128i z = _mm_setzero_si128();
      const auto lo = [&](__m128i v) { return _mm_unpacklo_epi8(v, z); };
      const auto hi = [&](__m128i v) { return _mm_unpackhi_epi8(v, z); };
      const auto row = [&](int r) {
        return _mm_loadu_si128(reinterpret_cast<const __m128i*>(px + r * st));
      };
      // Kept: the last row (b) and the last two rows' sum (ab); a row c
      // gives the sum ab + c and the next pair b + c.
      const __m128i a = row(0), b = row(1);
      __m128i b_lo = lo(b), b_hi = hi(b);
      __m128i ab_lo = _mm_add_epi16(lo(a), b_lo), ab_hi = _mm_add_epi16(hi(a), b_hi);
      __m128i low_lo = _mm_set1_epi16(0x7fff), low_hi = low_lo;
      const int last = rows_ - 2;  // local rows 1 .. last
      for (int r = 1; r <= last; ++r, out += kBlockColumns) {
        const __m128i c3 = row(r + 1);
        const __m128i c_lo = lo(c3), c_hi = hi(c3);
        const __m128i s_lo = _mm_add_epi16(ab_lo, c_lo), s_hi = _mm_add_epi16(ab_hi, c_hi);
        low_lo = _mm_min_epi16(low_lo, s_lo);
        low_hi = _mm_min_epi16(low_hi, s_hi);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out), s_lo);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 8), s_hi);
        ab_lo = _mm_add_epi16(b_lo, c_lo);
        ab_hi = _mm_add_epi16(b_hi, c_hi);
        b_lo = c_lo;
        b_hi = c_hi;
      }
      alignas(16) std::int16_t low[kBlockColumns];
      _mm_store_si128(reinterpret_cast<__m128i*>(low), low_lo);
      _mm_store_si128(reinterpret_cast<__m128i*>(low + 8), low_hi);
      for (int k = 0; k < kBlockColumns; ++k) lowest_[static_cast<std::size_t>(k)] = low[k];
      return;
    }
#endif
    lowest_.fill(std::numeric_limits<int>::max());
    for (int r = 1; r + 1 < rows_; ++r, out += kBlockColumns) {
      const T* q = px + r * st;
      for (int k = 0; k < kBlockColumns; ++k) {
        const int v = static_cast<int>(q[k - st]) + q[k] + q[k + st];
        out[k] = static_cast<Sum>(v);
        lowest_[static_cast<std::size_t>(k)] = std::min(lowest_[static_cast<std::size_t>(k)], v);
      }
    }
  }
  // The sum about full-frame row r (roi.y + 1 .. roi.y + rows - 2), column k.
  int at(int r, int k) const {
    return sum_[static_cast<std::size_t>((r - y0_ - 1) * kBlockColumns + k)];
  }
  int lowest(int k) const {
    return lowest_[static_cast<std::size_t>(k)];
  }
  // The bright rows for least sums at_least[0 .. kBlockColumns).
  void bright(const int* at_least) {
    count_.fill(0);
    const int r0 = 2, r1 = rows_ - 3;  // local rows
    const Sum* q = sum_.data() + (r0 - 1) * kBlockColumns;
#if defined(__SSE2__)
    if constexpr (sizeof(Sum) == 2) {
      // A least sum above 765 (none reaches it) as one above every sum in
      // 16 bits.
      alignas(16) std::int16_t below[kBlockColumns];
      for (int k = 0; k < kBlockColumns; ++k)
        below[k] = static_cast<std::int16_t>(std::min(at_least[k], 0x7fff) - 1);
      const __m128i t0 = _mm_load_si128(reinterpret_cast<const __m128i*>(below));
      const __m128i t1 = _mm_load_si128(reinterpret_cast<const __m128i*>(below + 8));
      for (int r = r0; r <= r1; ++r, q += kBlockColumns) {
        const __m128i g0 =
            _mm_cmpgt_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(q)), t0);
        const __m128i g1 =
            _mm_cmpgt_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(q + 8)), t1);
        unsigned m = static_cast<unsigned>(_mm_movemask_epi8(_mm_packs_epi16(g0, g1)));
        for (; m != 0; m &= m - 1) push(__builtin_ctz(m), r);
      }
      return;
    }
#endif
    for (int r = r0; r <= r1; ++r, q += kBlockColumns)
      for (int k = 0; k < kBlockColumns; ++k)
        if (q[k] >= at_least[k]) push(k, r);
  }
  // Column k's bright rows (full frame), rising.
  int bright_count(int k) const {
    return count_[static_cast<std::size_t>(k)];
  }
  int bright_row(int k, int j) const {
    return y0_ + list_[static_cast<std::size_t>(k * kBlockMaxRows + j)];
  }

 private:
  void push(int k, int r) {
    list_[static_cast<std::size_t>(k * kBlockMaxRows + count_[static_cast<std::size_t>(k)]++)] =
        static_cast<std::int16_t>(r);
  }
  // 8-bit pixels' sums in 16 bits, 16-bit pixels' in 32.
  using Sum = std::conditional_t<sizeof(T) == 1, std::int16_t, int>;
  std::array<Sum, kBlockColumns * kBlockMaxRows> sum_;            // [local row - 1][column]
  std::array<std::int16_t, kBlockColumns * kBlockMaxRows> list_;  // [column][bright row], local
  std::array<int, kBlockColumns> lowest_, count_;
  int c0_ = 0, y0_ = 0, rows_ = 0;
};

// Whether a run of profile points a .. b lies in a dark stretch: in at least
// half of its columns no other line (other_line_lit: a local maximum at
// least kApartFwhm of the point's FWHM, and kApartMinPx, from its row, as
// bright as the run: contrast `bright`) is lit. Decided once half the
// columns are dark, or once the rest cannot make half; the columns read from
// blocks where the image fits one (the same test, the same sums).
template <typename T>
bool run_in_dark_stretch(const Profile& pr, const cv::Mat& img, const Roi& roi, int a, int b,
                         double bright, std::array<int, kMaxSumRows>& sums3, SumBlock<T>& block) {
  constexpr double kApartFwhm = 0.75, kApartMinPx = 3.0;
  const bool blocks = SumBlock<T>::fits(img);
  const int d_min = least_contrast_sum(bright);
  bool made = false;  // a block made for this run
  const int len = b - a + 1;
  int dark = 0;
  for (int i = a; i <= b && 2 * dark < len && 2 * (dark + b - i + 1) >= len; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const int c = static_cast<int>(std::lround(pr.column[ui]));
    const float row_px = pr.row_px[ui];
    const double apart_px = std::max(kApartMinPx, kApartFwhm * pr.width_px[ui]);
    bool lit = false;
    if (blocks && c - roi.x >= 0 && c - roi.x < img.cols) {
      const bool rebuilt = !block.holds(c);
      if (rebuilt) block.build(img, roi, c);
      if (!made || rebuilt) {
        std::array<int, kBlockColumns> at_least;
        for (int k = 0; k < kBlockColumns; ++k)
          at_least[static_cast<std::size_t>(k)] = block.lowest(k) + d_min;
        block.bright(at_least.data());
        made = true;
      }
      const int k = block.index(c);
      for (int j = 0; j < block.bright_count(k) && !lit; ++j) {
        const int r = block.bright_row(k, j);
        const int v = block.at(r, k);
        lit =
            std::abs(r - row_px) >= apart_px && v >= block.at(r - 1, k) && v >= block.at(r + 1, k);
      }
    } else {
      lit = other_line_lit<T>(img, roi, c, row_px, apart_px, bright, sums3);
    }
    if (!lit) ++dark;
  }
  return 2 * dark >= len;
}

// The median of v[0 .. n) (reordered).
float median_of(float* v, int n) {
  if (n <= 0) return 0.0f;
  std::nth_element(v, v + n / 2, v + n);
  return v[n / 2];
}

}  // namespace

// A secondary reflection (a groove wall's or a face's mirror image) is a
// dimmer, wider copy of the stripe displaced from it: where the stripe is
// lit, a second line beside it in the same columns; in a dropout the stripe
// is dark, its reflection need not be, and the extractor takes the
// reflection's light for the stripe there. Such a run of profile points is
// recognised from the frame alone, whatever the reflection's offset or
// mirror relation:
//  - runs: consecutive points at most kRunGapColumns apart whose rows step
//    at most kRunStepPx per column or kRunStepFwhm of the wider FWHM (a wide
//    dim line's centre wanders by a fraction of its width);
//  - the twin: from each end of the run, along its course (a line through
//    its last kFitPoints points, then through the second line's rows as
//    they are found), into the columns beside it where the profile has its
//    own point (the stripe): a local maximum of the image within tol rows
//    of the course, at least kApartFwhm of that point's FWHM (and
//    kApartMinPx) from its row with a dip between them (kProminence of its
//    contrast: two lines, not one line's flank), its contrast at least the
//    extractor's weakest and at most kDimmer of the stripe's peak there (a
//    reflection loses light). Up to kMaxMissed such columns in a row may
//    lack it (speckle fills the dip now and then); the twin relation holds
//    when the second line is found in as many lit columns as the run has
//    points (at least kMinTwinColumns, at most kMaxTwinColumns are asked)
//    and the run itself is as dim (its median peak at most kDimmer of the
//    stripe's there);
//  - a dark stretch: in at least half of the run's columns no other line
//    (a local maximum apart from the run's row, as bright as the run) is
//    lit: where the stripe or a lit wall shows beside the run, the section
//    is seen there and the run is light the seam rules weigh.
// Where the stripe is clipped the second line is as bright as it and no
// run is marked. No allocation (fixed arrays; at most kMaxRuns runs are
// marked).
namespace {

// The reflection tests' runs (mark_runs, mark_twin_runs): from point a, the
// last point of its run, consecutive points at most kRunGapColumns apart
// whose rows step at most kRunStepPx per column (beyond the steepest face
// the extractor follows, 3 rows a column) or kRunStepFwhm of the wider FWHM;
// the run's point count (of its first kMaxRunPoints points); run_medians:
// their median peak and FWHM.
constexpr int kMaxRunPoints = 64;
struct PointRun {
  int last, points;
  float peak = 0.0f, width = 0.0f;
};
PointRun point_run(const Profile& pr, int a) {
  constexpr float kRunStepPx = 4.0f, kRunStepFwhm = 0.4f, kRunGapColumns = 3.0f;
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  const auto row = [&](int i) { return pr.row_px[static_cast<std::size_t>(i)]; };
  const auto width = [&](int i) { return pr.width_px[static_cast<std::size_t>(i)]; };
  int b = a;
  // Eight steps at a time while all of them join the run (the same float
  // operations lane by lane: std::max(x, y) is x < y ? y : x, std::abs
  // clears the sign bit); the step that ends it, and the rest, one by one.
  using Floats4 = float __attribute__((vector_size(16)));
  using Ints4 = std::int32_t __attribute__((vector_size(16)));
  const auto ends4 = [&pr](int i) {
    Floats4 c0, c1, r0, r1, w0, w1;
    std::memcpy(&c0, pr.column.data() + i, sizeof c0);
    std::memcpy(&c1, pr.column.data() + i + 1, sizeof c1);
    std::memcpy(&r0, pr.row_px.data() + i, sizeof r0);
    std::memcpy(&r1, pr.row_px.data() + i + 1, sizeof r1);
    std::memcpy(&w0, pr.width_px.data() + i, sizeof w0);
    std::memcpy(&w1, pr.width_px.data() + i + 1, sizeof w1);
    const Floats4 one = {1.0f, 1.0f, 1.0f, 1.0f};
    const Floats4 dc = c1 - c0;
    const Floats4 wmax = w0 < w1 ? w1 : w0;
    const Floats4 dc1 = dc < one ? one : dc;
    const Floats4 by_step = kRunStepPx * dc1, by_width = kRunStepFwhm * wmax;
    const Floats4 limit = by_step < by_width ? by_width : by_step;
    const Ints4 magnitude = {0x7fffffff, 0x7fffffff, 0x7fffffff, 0x7fffffff};
    const Floats4 dr = reinterpret_cast<Floats4>(reinterpret_cast<Ints4>(r1 - r0) & magnitude);
    return (dc > kRunGapColumns) | (dr > limit);
  };
  const auto none = [](Ints4 m) {
#if defined(__SSE2__)
    return _mm_movemask_ps(reinterpret_cast<__m128>(m)) == 0;
#else
    return (m[0] | m[1] | m[2] | m[3]) == 0;
#endif
  };
  while (b + 8 < pr.count && none(ends4(b) | ends4(b + 4))) b += 8;
  while (b + 1 < pr.count) {
    const float dc = col(b + 1) - col(b);
    const float wmax = std::max(width(b), width(b + 1));
    if (dc > kRunGapColumns || std::abs(row(b + 1) - row(b)) >
                                   std::max(kRunStepPx * std::max(dc, 1.0f), kRunStepFwhm * wmax))
      break;
    ++b;
  }
  return {b, std::min(b - a + 1, kMaxRunPoints)};
}
void run_medians(const Profile& pr, int a, PointRun* run) {
  float pk[kMaxRunPoints], wd[kMaxRunPoints];
  for (int m = 0; m < run->points; ++m) {
    pk[m] = pr.peak[static_cast<std::size_t>(a + m)];
    wd[m] = pr.width_px[static_cast<std::size_t>(a + m)];
  }
  run->peak = median_of(pk, run->points);
  run->width = median_of(wd, run->points);
}

// A reflection walk's course (mark_runs, mark_twin_runs): least squares of
// row on column through the run's last kFitPoints points from its end, then
// through the second line's rows as the walk finds them; its row at a
// column, continued from the last point it went through at its slope.
class WalkCourse {
 public:
  WalkCourse(const Profile& pr, int a, int b, int end, int dir)
      : last_c_(pr.column[static_cast<std::size_t>(end)]),
        last_r_(pr.row_px[static_cast<std::size_t>(end)]) {
    constexpr int kFitPoints = 6;
    for (int k = 0; k < kFitPoints; ++k) {
      const int i = end - dir * k;
      if (i < a || i > b) break;
      add(pr.column[static_cast<std::size_t>(i)], pr.row_px[static_cast<std::size_t>(i)]);
    }
  }
  double row_at(int c) const {
    const double den = nf_ * scc_ - sc_ * sc_;
    const double slope = nf_ >= 2 && den > 1e-9 ? (nf_ * scr_ - sc_ * sr_) / den : 0.0;
    return last_r_ + slope * (c - last_c_);
  }
  void through(int c, int r) {
    add(c, r);
    last_c_ = c;
    last_r_ = r;
  }

 private:
  void add(double c, double r) { sc_ += c, sr_ += r, scc_ += c * c, scr_ += c * r, ++nf_; }
  double sc_ = 0, sr_ = 0, scc_ = 0, scr_ = 0;
  int nf_ = 0;
  double last_c_, last_r_;
};

// The second line beside the stripe in a walked column (mark_runs,
// mark_twins): the brightest local maximum of the column's 3-row sums within
// tol rows of the course's row pred, at least kApartFwhm of the stripe
// point's FWHM (and kApartMinPx) from its row (checked first: along the
// stripe's own course the maximum is the stripe, and the walk ends
// cheaply), its contrast over the lowest sum within 3 FWHM + 2 rows (one
// sliding sum; best has a sum, so the range holds one) at least the
// extractor's weakest and at most max_contrast, with a dip between it and
// the stripe of kProminence of that contrast: the rows from best towards
// the stripe's, up to the first whose sum is low enough (the lowest only
// falls) or the image's edge (no sums beyond). Its row, or -1.
template <typename T>
int second_line_row(const ColumnSums3<T>& sums, double pred, double tol, float p_row, float p_width,
                    float run_width, double detect_peak, double max_contrast) {
  constexpr double kApartFwhm = 0.75, kApartMinPx = 3.0, kProminence = 0.05;
  int best = -1;
  double best_s = -1.0;
  {
    // Rows without a sum (at() -1) are no maximum and below any
    // neighbour: the rows with one, each sum made once (prev, v, next
    // slide down the rows; -1 past the column's ends).
    const int w0 = static_cast<int>(std::floor(pred - tol));
    const int w1 = static_cast<int>(std::ceil(pred + tol));
    const int r0 = std::max(w0, sums.first()), r1 = std::min(w1, sums.last());
    if (r0 <= r1) {
      int prev = sums.has(r0 - 1) ? sums(r0 - 1) : -1, v = sums(r0);
      int best_v = -1;
      for (int r = r0; r <= r1; ++r) {
        const int next = sums.has(r + 1) ? sums(r + 1) : -1;
        if (v > best_v && v >= prev && v >= next) {
          best_v = v;
          best = r;
        }
        prev = v;
        v = next;
      }
      best_s = best_v;
    }
  }
  if (best < 0 || std::abs(best - p_row) < std::max(kApartMinPx, kApartFwhm * p_width)) return -1;
  const int reach = static_cast<int>(std::ceil(3.0 * std::max(run_width, p_width))) + 2;
  const double bg =
      std::min(best_s, static_cast<double>(sums.lowest(std::max(best - reach, sums.first()),
                                                       std::min(best + reach, sums.last()))));
  const double contrast = (best_s - bg) / 3.0;
  if (!(contrast <= max_contrast && contrast >= detect_peak)) return -1;
  double dip = best_s;
  bool prominent = (best_s - dip) / 3.0 >= kProminence * contrast;
  const int stripe_r = static_cast<int>(std::lround(p_row));
  const int step = stripe_r > best ? 1 : -1;
  for (int r = best; !prominent && r != stripe_r && sums.has(r); r += step) {
    const double v = sums(r);
    if (v < dip) {
      dip = v;
      prominent = (best_s - dip) / 3.0 >= kProminence * contrast;
    }
  }
  return prominent ? best : -1;
}

template <typename T>
int mark_runs(Profile& pr, const cv::Mat& img, const Roi& roi) {
  const int n = pr.count;
  constexpr int kWalkColumns = 12;
  constexpr int kMinTwinColumns = 3, kMaxTwinColumns = 8;
  constexpr int kMaxMissed = 2;
  constexpr double kDimmer = 0.7;
  constexpr double kTolFwhm = 0.4,
                   kTolMinPx = 2.5;  // the course's tolerance: the run's centre noise
  constexpr int kMaxRuns = 128;
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  const auto row = [&](int i) { return pr.row_px[static_cast<std::size_t>(i)]; };
  const auto peak = [&](int i) { return pr.peak[static_cast<std::size_t>(i)]; };
  const auto width = [&](int i) { return pr.width_px[static_cast<std::size_t>(i)]; };
  int runs[kMaxRuns][2];
  int run_count = 0;
  std::array<int, kMaxSumRows> sums3;
  SumBlock<T> block;
  for (int a = 0; a < n;) {
    PointRun run = point_run(pr, a);
    const int b = run.last, m = run.points;
    // The run's median peak and FWHM (run_medians: two selections), made
    // when a walk first needs them: runs whose walks the profile alone
    // rules out (below) never do.
    bool medians = false;
    float run_peak = 0.0f, run_width = 0.0f;
    double tol = 0.0;
    bool twin = false;
    for (int dir = -1; dir <= 1 && !twin; dir += 2) {
      const int end = dir > 0 ? b : a;
      const int c_end = static_cast<int>(std::lround(col(end)));
      const int need = std::clamp(m, kMinTwinColumns, kMaxTwinColumns);
      // The stripe's points the walk can meet (as it meets them, one a
      // column, each bright enough for a second line beside it): the twin
      // relation needs `need` of them, and the run at most kDimmer of the
      // median of their peaks, so at most kDimmer of the brightest. Where
      // it cannot hold, the walk need not read the image.
      {
        int avail = 0;
        float brightest = 0.0f;
        int j = end + dir;
        for (int k = 1; k <= kWalkColumns; ++k) {
          const int c = c_end + dir * k;
          while (j >= 0 && j < n && (dir > 0 ? col(j) < c - 0.5f : col(j) > c + 0.5f)) j += dir;
          if (j < 0 || j >= n) break;
          if (std::abs(col(j) - c) > 0.5f || !(kDimmer * peak(j) >= pr.detect_peak)) continue;
          ++avail;
          brightest = std::max(brightest, peak(j));
        }
        if (avail < need) continue;
        // The median peak (the element points / 2 of the run's first
        // points' peaks in rising order) is at most x exactly when more
        // than points / 2 of them are: the test below without the
        // selection, where no peak is NaN (no order: run_medians decides).
        if (!medians) {
          const double x = kDimmer * brightest;
          int at_most = 0;
          bool ordered = true;
          for (int k = 0; k < m; ++k) {
            const float v = peak(a + k);
            ordered = ordered && v == v;
            at_most += static_cast<double>(v) <= x;
          }
          if (ordered && at_most < m / 2 + 1) continue;
        }
        if (!medians) {
          run_medians(pr, a, &run);
          medians = true;
          run_peak = run.peak;
          run_width = run.width;
          tol = std::max(kTolMinPx, kTolFwhm * run_width);
        }
        if (!(run_peak <= kDimmer * brightest)) continue;
      }
      WalkCourse course(pr, a, b, end, dir);
      int found = 0, missed = 0;
      float lit_peak[kWalkColumns];
      int j = end + dir;  // the profile point in the walked column
      for (int k = 1; k <= kWalkColumns; ++k) {
        // Each column finds the second line at most once: the walk's
        // outcome is fixed once the columns left cannot make `need`.
        if (found + kWalkColumns - k + 1 < need) break;
        const int c = c_end + dir * k;
        while (j >= 0 && j < n && (dir > 0 ? col(j) < c - 0.5f : col(j) > c + 0.5f)) j += dir;
        if (j < 0 || j >= n) break;
        if (std::abs(col(j) - c) > 0.5f) continue;  // no point in this column
        const float p_row = row(j), p_peak = peak(j), p_width = width(j);
        // A second line's contrast is at least the extractor's weakest and
        // at most kDimmer of the stripe's peak: beside a stripe dimmer than
        // that allows, no line read from the image counts.
        if (!(kDimmer * p_peak >= pr.detect_peak)) {
          if (++missed > kMaxMissed) break;
          continue;
        }
        const ColumnSums3<T> sums(img, roi, c);
        const double pred = course.row_at(c);
        const int best = second_line_row(sums, pred, tol, p_row, p_width, run_width, pr.detect_peak,
                                         kDimmer * p_peak);
        const bool second = best >= 0;
        if (!second) {
          if (++missed > kMaxMissed) break;
          continue;
        }
        missed = 0;
        lit_peak[found++] = p_peak;
        course.through(c, best);
      }
      twin = found >= need && run_peak <= kDimmer * median_of(lit_peak, found);
    }
    if (twin)
      twin = run_in_dark_stretch<T>(pr, img, roi, a, b,
                                    std::max(pr.detect_peak, static_cast<double>(run_peak)), sums3,
                                    block);
    if (twin && run_count < kMaxRuns) {
      runs[run_count][0] = a;
      runs[run_count][1] = b;
      ++run_count;
    }
    a = b + 1;
  }
  int marked = 0;
  for (int k = 0; k < run_count; ++k) {
    for (int i = runs[k][0]; i <= runs[k][1]; ++i) pr.reflection[static_cast<std::size_t>(i)] = 1;
    marked += runs[k][1] - runs[k][0] + 1;
  }
  return marked;
}

}  // namespace

int mark_reflection_runs(Profile& pr, const cv::Mat& img, const Roi& roi) {
  const int n = pr.count;
  if (static_cast<int>(pr.reflection.size()) < n) return 0;
  std::fill(pr.reflection.begin(), pr.reflection.begin() + n, std::uint8_t{0});
  if (img.empty() || (img.type() != CV_8UC1 && img.type() != CV_16UC1) || n < 2) return 0;
  return img.type() == CV_8UC1 ? mark_runs<std::uint8_t>(pr, img, roi)
                               : mark_runs<std::uint16_t>(pr, img, roi);
}

}  // namespace seamtrack::vision

namespace seamtrack::vision {

// A reflection's geometric twin. A secondary reflection off the other plate
// or face is a displaced copy of the stripe whatever its brightness: on a
// clipped (saturated) shiny plate it is as bright as the stripe and as wide,
// so the photometric tests of mark_reflection_runs (dimmer, wider) do not
// see it. Its course is the stripe's, mirrored about a column (the mirror
// image of the other side: rows r(c) = S(2 c0 - c) + d) or translated
// (r(c) = S(c + t) + d). Over a straight stretch of the stripe (a plate) the
// mirror's column, the shift and the offset cannot be told apart, only what
// they leave: the copy is a straight line whose slope is the stripe's, or
// its negative (mirrored); both are read from the frame's lit columns, never
// from a renderer's numbers. So a run of profile points is a twin's when:
//  - runs: as mark_reflection_runs cuts them (light that steps like one
//    line);
//  - from one end of the run, along its course, the columns beside it where
//    the profile has its own point (the stripe) hold a second line, a local
//    maximum within tol rows of the course, at least kApartFwhm of that
//    point's FWHM (and kApartMinPx) from its row with a dip between them
//    (kProminence of its contrast: two lines, not one line's flank), its
//    contrast at least the extractor's weakest; up to kMaxMissed such
//    columns in a row may lack it; found in at least kMinTwinColumns lit
//    columns (enough for its slope to be measured: over 8 columns a
//    centre's 1-row noise leaves about 0.1 row per column; kWalkColumns at
//    most);
//  - the copy: over those columns the second line's least-squares slope
//    equals the stripe's, or its negative, within kSlopeSigmas of the two
//    fits' standard errors (their residuals, at least kCentreNoisePx) plus
//    kSlopeFloorPx (a plate's stripe is not exactly straight: speckle,
//    curvature);
//  - a dark stretch: in at least half of the run's columns no other line
//    (a local maximum apart from the run's row, as bright as the run) is
//    lit, as mark_reflection_runs asks: the stripe is dark there and the
//    light is the twin's, not the section's.
// Light in two lines over 8+ lit columns, one a straight copy of the other,
// is no single section of the workpiece (a butt step's column or a wall
// holds two rows in a column or two, not a line beside a plate). No
// allocation.
namespace {

template <typename T>
int mark_twins(const Profile& pr, const cv::Mat& img, const Roi& roi, std::uint8_t* marks) {
  const int n = pr.count;
  constexpr int kWalkColumns = 24, kMinTwinColumns = 8, kMaxMissed = 2;
  constexpr double kTolFwhm = 0.4, kTolMinPx = 2.5;
  constexpr double kSlopeSigmas = 3.0, kCentreNoisePx = 0.3, kSlopeFloorPx = 0.03;
  constexpr int kMinRunPoints = 3;
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  const auto row = [&](int i) { return pr.row_px[static_cast<std::size_t>(i)]; };
  const auto width = [&](int i) { return pr.width_px[static_cast<std::size_t>(i)]; };
  std::array<int, kMaxSumRows> sums3;
  SumBlock<T> block;
  int marked = 0;
  for (int a = 0; a < n;) {
    PointRun run = point_run(pr, a);
    const int b = run.last, m = run.points;
    // (A run of under kMinRunPoints has no slope of its own to compare; one
    // of over kWalkColumns points, more than the walk can find as evidence.)
    const bool walked = m >= kMinRunPoints && m <= kWalkColumns;
    if (walked) run_medians(pr, a, &run);
    const float run_peak = run.peak, run_width = run.width;
    const double tol = std::max(kTolMinPx, kTolFwhm * run_width);
    bool twin = false;
    const int need = std::max(kMinTwinColumns, m);
    for (int dir = -1; dir <= 1 && !twin && walked; dir += 2) {
      const int end = dir > 0 ? b : a;
      WalkCourse course(pr, a, b, end, dir);
      int found = 0, missed = 0;
      double wc[kWalkColumns], w2[kWalkColumns], ws[kWalkColumns];
      int j = end + dir;
      const int c_end = static_cast<int>(std::lround(col(end)));
      for (int k = 1; k <= kWalkColumns; ++k) {
        // Each column finds the second line at most once: the walk's
        // outcome is fixed once the columns left cannot make `need`.
        if (found + kWalkColumns - k + 1 < need) break;
        const int c = c_end + dir * k;
        while (j >= 0 && j < n && (dir > 0 ? col(j) < c - 0.5f : col(j) > c + 0.5f)) j += dir;
        if (j < 0 || j >= n) break;
        if (std::abs(col(j) - c) > 0.5f) continue;  // no point in this column
        const double pred = course.row_at(c);
        const int best =
            second_line_row(ColumnSums3<T>(img, roi, c), pred, tol, row(j), width(j), run_width,
                            pr.detect_peak, std::numeric_limits<double>::infinity());
        const bool second = best >= 0;
        if (!second) {
          if (++missed > kMaxMissed) break;
          continue;
        }
        missed = 0;
        wc[found] = c;
        w2[found] = best;
        ws[found] = row(j);
        ++found;
        course.through(c, best);
      }
      // The evidence at least as long as the run (a long run is more likely
      // the section whose course only crosses a copy beside the other plate).
      if (found < need) continue;
      // The two lines' slopes and their standard errors.
      double mc = 0.0;
      for (int k = 0; k < found; ++k) mc += wc[k];
      mc /= found;
      double sxx = 0.0, s2 = 0.0, ss = 0.0, m2 = 0.0, ms = 0.0;
      for (int k = 0; k < found; ++k) {
        sxx += (wc[k] - mc) * (wc[k] - mc);
        m2 += w2[k];
        ms += ws[k];
      }
      m2 /= found;
      ms /= found;
      for (int k = 0; k < found; ++k) {
        s2 += (wc[k] - mc) * (w2[k] - m2);
        ss += (wc[k] - mc) * (ws[k] - ms);
      }
      if (sxx <= 0.0) continue;
      const double b2 = s2 / sxx, bs = ss / sxx;
      double e2 = 0.0, es = 0.0;
      for (int k = 0; k < found; ++k) {
        const double d2 = w2[k] - m2 - b2 * (wc[k] - mc), ds = ws[k] - ms - bs * (wc[k] - mc);
        e2 += d2 * d2;
        es += ds * ds;
      }
      const double dof = std::max(found - 2, 1);
      const double sig2 = std::max(std::sqrt(e2 / dof), kCentreNoisePx) / std::sqrt(sxx);
      const double sigs = std::max(std::sqrt(es / dof), kCentreNoisePx) / std::sqrt(sxx);
      const double slope_tol = kSlopeSigmas * std::hypot(sig2, sigs) + kSlopeFloorPx;
      twin = std::abs(b2 - bs) <= slope_tol || std::abs(b2 + bs) <= slope_tol;
      // The run continues the copy: its own slope is the second line's
      // (a plate's run whose course only crosses the copy beside the other
      // plate runs on at its own slope; a mirrored copy's is the negative).
      if (twin) {
        double rc = 0.0, rr = 0.0;
        for (int i = a; i <= b; ++i) rc += col(i), rr += row(i);
        const int len = b - a + 1;
        rc /= len;
        rr /= len;
        double rxx = 0.0, rxy = 0.0;
        for (int i = a; i <= b; ++i) {
          rxx += (col(i) - rc) * (col(i) - rc);
          rxy += (col(i) - rc) * (row(i) - rr);
        }
        if (rxx <= 0.0) {
          twin = false;
        } else {
          const double br = rxy / rxx;
          double er = 0.0;
          for (int i = a; i <= b; ++i) {
            const double d = row(i) - rr - br * (col(i) - rc);
            er += d * d;
          }
          const double sigr =
              std::max(std::sqrt(er / std::max(len - 2, 1)), kCentreNoisePx) / std::sqrt(rxx);
          twin = std::abs(br - b2) <= kSlopeSigmas * std::hypot(sigr, sig2) + kSlopeFloorPx;
        }
      }
    }
    if (twin)
      twin = run_in_dark_stretch<T>(pr, img, roi, a, b,
                                    std::max(pr.detect_peak, static_cast<double>(run_peak)), sums3,
                                    block);
    if (twin) {
      std::fill(marks + a, marks + b + 1, std::uint8_t{1});
      marked += b - a + 1;
    }
    a = b + 1;
  }
  return marked;
}

}  // namespace

int mark_twin_runs(const Profile& pr, const cv::Mat& img, const Roi& roi, std::uint8_t* marks) {
  const int n = pr.count;
  if (marks == nullptr || n <= 0) return 0;
  std::fill(marks, marks + n, std::uint8_t{0});
  if (img.empty() || (img.type() != CV_8UC1 && img.type() != CV_16UC1) || n < 2) return 0;
  return img.type() == CV_8UC1 ? mark_twins<std::uint8_t>(pr, img, roi, marks)
                               : mark_twins<std::uint16_t>(pr, img, roi, marks);
}

// In a twin's run, a column that also holds another line holds the section's
// light (the stripe beside its copy, which the extractor passed over: on a
// clipped plate the wider copy holds more light): the point is read again
// from the line nearest the stripe's course there (the row between the
// unmarked points on either side of the run, or of the nearer one), its
// centre the middle of its half-maximum crossings, and kept (marks cleared).
// Returns the points read again.
namespace {

// Point i read again from the line about row best of column cc (its sum
// best_v, the column's lowest sum lowest): its centre the middle of the 3-row
// sums' half-maximum crossings about it. False where the table has no point
// there (the point stays as it is).
template <typename T>
bool reread_at(Profile& pr, int i, const ColumnSums3<T>& sums, const TriangulationTable& table,
               int cc, int best, double best_v, double lowest, int rows) {
  const auto ui = static_cast<std::size_t>(i);
  const double half = lowest + 0.5 * (best_v - lowest);
  const auto crossing = [&](int dir) {
    int r = best;
    double v0 = best_v;
    for (int k = 0; k < rows; ++k) {
      const double v1 = sums.at(r + dir);
      if (v1 < 0.0) return static_cast<double>(r);
      if (v1 < half) return r + dir * (v0 - half) / std::max(1e-9, v0 - v1);
      r += dir;
      v0 = v1;
    }
    return static_cast<double>(r);
  };
  const double r_lo = crossing(-1), r_hi = crossing(1);
  const double centre = 0.5 * (r_lo + r_hi);
  Eigen::Vector3d p;
  if (!table.lookup(cc, centre, &p)) return false;
  pr.x_mm[ui] = p.x();
  pr.y_mm[ui] = p.y();
  pr.z_mm[ui] = p.z();
  pr.row_px[ui] = static_cast<float>(centre);
  pr.peak[ui] = static_cast<float>((best_v - lowest) / 3.0);
  pr.width_px[ui] = static_cast<float>(r_hi - r_lo);
  return true;
}

template <typename T>
int reread_twins(Profile& pr, const cv::Mat& img, const Roi& roi, const TriangulationTable& table,
                 std::uint8_t* marks) {
  constexpr double kApartFwhm = 0.75, kApartMinPx = 3.0;
  const int n = pr.count;
  int reread = 0;
  // A column's 3-row sums, made once a point (rows first .. last of the
  // column's ColumnSums3, at index r - first), where the ROI fits; where a
  // block fits (SumBlock), the run's columns from blocks instead, each
  // column's bright rows for its point's contrast (`owner`: the point
  // whose contrast they are for; a column with two points reads the
  // second's one by one).
  std::array<int, kMaxSumRows> tab;
  const bool blocks = SumBlock<T>::fits(img);
  SumBlock<T> block;
  std::array<int, kBlockColumns> owner;
  const auto bright_of = [&](int i) {
    return std::max(pr.detect_peak, static_cast<double>(pr.peak[static_cast<std::size_t>(i)]));
  };
  for (int a = 0; a < n;) {
    if (!marks[a]) {
      ++a;
      continue;
    }
    int b = a;
    while (b + 1 < n && marks[b + 1]) ++b;
    const int lo = a - 1, hi = b + 1;  // unmarked neighbours (if any)
    bool made = false;                 // a block made for this run
    for (int i = a; i <= b; ++i) {
      const auto ui = static_cast<std::size_t>(i);
      const float c = pr.column[ui];
      double course = 0.0;
      if (lo >= 0 && hi < n) {
        const double t = (c - pr.column[static_cast<std::size_t>(lo)]) /
                         std::max(1e-3f, pr.column[static_cast<std::size_t>(hi)] -
                                             pr.column[static_cast<std::size_t>(lo)]);
        course = (1 - t) * pr.row_px[static_cast<std::size_t>(lo)] +
                 t * pr.row_px[static_cast<std::size_t>(hi)];
      } else if (lo >= 0) {
        course = pr.row_px[static_cast<std::size_t>(lo)];
      } else if (hi < n) {
        course = pr.row_px[static_cast<std::size_t>(hi)];
      } else {
        continue;
      }
      const int cc = static_cast<int>(std::lround(c));
      const ColumnSums3<T> sums(img, roi, cc);
      const double apart = std::max(kApartMinPx, kApartFwhm * pr.width_px[ui]);
      if (!sums.has(sums.first())) continue;
      const int first = sums.first(), last = sums.last();
      // The local maximum apart from the point's row, as bright, nearest the
      // course (of two as near, the upper), over rows r_min .. r_max (both
      // neighbours have sums).
      const double bright = bright_of(i);
      const int r_min = roi.y + 2, r_max = roi.y + img.rows - 3;
      int best = -1;
      double best_d = 0.0;
      if (blocks && cc - roi.x >= 0 && cc - roi.x < img.cols) {
        // From the block: its bright rows are the rows as bright; of them
        // the local maxima apart from the point's row, in rising order.
        const bool rebuilt = !block.holds(cc);
        if (rebuilt) block.build(img, roi, cc);
        if (!made || rebuilt) {
          owner.fill(-1);
          std::array<int, kBlockColumns> at_least;
          at_least.fill(std::numeric_limits<int>::max());
          for (int j = i; j <= b; ++j) {
            const int cj = static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(j)]));
            if (!block.holds(cj)) continue;
            const auto kj = static_cast<std::size_t>(block.index(cj));
            // (A NaN contrast passes every row in the test below: such a
            // point reads its column one by one.)
            if (owner[kj] >= 0 || std::isnan(bright_of(j))) continue;
            owner[kj] = j;
            at_least[kj] = block.lowest(block.index(cj)) + least_contrast_sum(bright_of(j));
          }
          block.bright(at_least.data());
          made = true;
        }
        const int k = block.index(cc);
        if (owner[static_cast<std::size_t>(k)] == i) {
          for (int j = 0; j < block.bright_count(k); ++j) {
            const int r = block.bright_row(k, j);
            const int v = block.at(r, k);
            if (v < block.at(r - 1, k) || v < block.at(r + 1, k)) continue;
            if (std::abs(r - pr.row_px[ui]) < apart) continue;
            const double d = std::abs(r - course);
            if (best < 0 || d < best_d) {
              best = r;
              best_d = d;
            }
          }
          if (best < 0) continue;
          const double best_v = block.at(best, k);
          const double lowest = block.lowest(k);
          if (reread_at(pr, i, sums, table, cc, best, best_v, lowest, img.rows)) {
            marks[i] = 0;
            ++reread;
          }
          continue;
        }
      }
      const bool tabled = last - first + 1 <= kMaxSumRows;
      double lowest, highest = std::numeric_limits<double>::infinity();
      if (tabled) {
        int low = sums(first), high = low;
        for (int r = first; r <= last; ++r) {
          const int v = sums(r);
          tab[static_cast<std::size_t>(r - first)] = v;
          low = std::min(low, v);
          high = std::max(high, v);
        }
        lowest = low;
        highest = high;
      } else {
        lowest = sums.lowest(first, last);
      }
      const auto sum_at = [&](int r) {
        return tabled ? static_cast<double>(tab[static_cast<std::size_t>(r - first)]) : sums.at(r);
      };
      // One pass down the column, a row's local maximum test first (most
      // rows fail it). (No row can be as bright where the column's
      // brightest is not.)
      if ((highest - lowest) / 3.0 < bright) continue;
      for (int r = r_min; r <= r_max; ++r) {
        const double v = sum_at(r);
        if (v < sum_at(r - 1) || v < sum_at(r + 1)) continue;
        if (std::abs(r - pr.row_px[ui]) < apart) continue;
        if ((v - lowest) / 3.0 < bright) continue;  // as bright
        const double d = std::abs(r - course);
        if (best < 0 || d < best_d) {
          best = r;
          best_d = d;
        }
      }
      if (best < 0) continue;
      if (reread_at(pr, i, sums, table, cc, best, sum_at(best), lowest, img.rows)) {
        marks[i] = 0;
        ++reread;
      }
    }
    a = b + 1;
  }
  return reread;
}

}  // namespace

int reread_twin_columns(Profile& pr, const cv::Mat& img, const Roi& roi,
                        const TriangulationTable& table, std::uint8_t* marks) {
  if (marks == nullptr || img.empty() || (img.type() != CV_8UC1 && img.type() != CV_16UC1))
    return 0;
  return img.type() == CV_8UC1 ? reread_twins<std::uint8_t>(pr, img, roi, table, marks)
                               : reread_twins<std::uint16_t>(pr, img, roi, table, marks);
}

int drop_marked_points(Profile& pr, const std::uint8_t* marks) {
  if (marks == nullptr) return 0;
  const bool refl = static_cast<int>(pr.reflection.size()) >= pr.count;
  const bool cut = static_cast<int>(pr.roi_cut.size()) >= pr.count;
  int k = 0;
  for (int i = 0; i < pr.count; ++i) {
    if (marks[i]) continue;
    if (k != i) {
      const auto s = static_cast<std::size_t>(i), t = static_cast<std::size_t>(k);
      pr.x_mm[t] = pr.x_mm[s];
      pr.y_mm[t] = pr.y_mm[s];
      pr.z_mm[t] = pr.z_mm[s];
      pr.column[t] = pr.column[s];
      pr.row_px[t] = pr.row_px[s];
      pr.peak[t] = pr.peak[s];
      pr.width_px[t] = pr.width_px[s];
      if (cut) pr.roi_cut[t] = pr.roi_cut[s];
      if (refl) pr.reflection[t] = pr.reflection[s];
    }
    ++k;
  }
  const int dropped = pr.count - k;
  pr.count = k;
  return dropped;
}

}  // namespace seamtrack::vision
