// Fast triangulation: full-frame pixel (column u, sub-pixel row v) -> point
// p_S on the laser plane, through per-column tables built once from the exact
// SensorModel::triangulate (OpenCV camera model with distortion, ray-plane
// intersection).
//
// Stripe extraction yields one sub-pixel row per integer column, so the
// tables hold, for each full-frame column u of the region they cover, p_S at
// every integer row v (plus two rows margin each side) and the interpolation is
// a cubic (Catmull-Rom) along v. tests/vision checks the result against the
// exact computation over the whole array (target: within 0.1 um).
//
// Units: mm, full-frame pixels. Frame: S. Memory: the tables (4 floats per
// node: x, y, z and a zero that makes a node one SIMD vector, stored node
// row by node row; about 2.1 MB
// for 512 x 256) are allocated in the constructor; lookup()
// does not allocate and is thread safe (const).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
// lanes4_avx2: x86-64, GCC or Clang (code built for AVX2 by a target
// attribute calls it).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define SEAMTRACK_TRIANGULATION_AVX2 1
#include <immintrin.h>
#else
#define SEAMTRACK_TRIANGULATION_AVX2 0
#endif

#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::vision {

class TriangulationTable {
 public:
  TriangulationTable() = default;
  // Covers full-frame columns [region.x, region.x + region.width) and rows
  // [region.y, region.y + region.height). Throws std::invalid_argument if a
  // pixel of the region has no ray-plane intersection.
  TriangulationTable(const SensorModel& model, const Roi& region);

  // p_S of full-frame column u (integer) at sub-pixel row v. Returns false
  // outside the region (v may go half a pixel beyond its first/last row).
  // Always inlined (GCC/Clang attribute): build_profile() calls it once a
  // column, and as a call it cost a third more (spills around the call).
  [[gnu::always_inline]] bool lookup(int u, double v, Eigen::Vector3d* p_S) const {
    const int iu = u - region_.x;
    const double fv = v - region_.y;
    if (iu < 0 || iu >= region_.width || !(fv >= -0.5) || !(fv <= region_.height - 0.5))
      return false;
    // Node j holds row j - 2 (rows -2 .. height + 1); interpolate between
    // nodes i and i + 1 with i - 1 and i + 2 as the outer support. In float
    // (the nodes are float offsets of a few mm from origin_: ~1 nm
    // resolution), the origin added in double.
    const float t = static_cast<float>(fv) + 2.0f;
    const int i = std::min(static_cast<int>(t), region_.height + 1);  // 1 .. height + 1
    const float f = t - static_cast<float>(i);
    // Catmull-Rom weights for nodes i-1, i, i+1, i+2.
    const float f2 = f * f, f3 = f2 * f;
    const float w0 = -0.5f * f3 + f2 - 0.5f * f;
    const float w1 = 1.5f * f3 - 2.5f * f2 + 1.0f;
    const float w2 = -1.5f * f3 + 2.0f * f2 + 0.5f * f;
    const float w3 = 0.5f * f3 - 0.5f * f2;
    *p_S = interpolate(nodes(iu, i), w0, w1, w2, w3);
    return true;
  }

  // lookup() for the 4 columns u0 .. u0 + 3 at once (rows v[0..3], float):
  // the same arithmetic lane by lane (GCC / Clang vector extension: one
  // SSE2 or NEON register), so the same bits. ok[k]: lookup() would have
  // returned true (v[k] - region.y, exact in float for rows inside the
  // region, as lookup() rounds it).
  using Float4 = float __attribute__((vector_size(16)));
  using Int4 = std::int32_t __attribute__((vector_size(16)));
  struct Lanes4 {
    Float4 w0, w1, w2, w3;
    Int4 node;  // i of lookup()
    Int4 ok;    // -1 where inside the region, else 0
  };
  // The table's geometry and node pointer copied for a hot loop
  // (build_profile): held in a local, its fields stay in registers, where
  // the table's own members are read again after every store to memory
  // that may alias them (a memcpy, an SSE2 store). Valid while the table is.
  class Reader {
   public:
    explicit Reader(const TriangulationTable& t)
        : nodes_(t.nodes_.data()),
          row_stride_(t.row_stride_),
          x0_(t.region_.x),
          width_(t.region_.width),
          y0_(static_cast<float>(t.region_.y)),
          lo_(Float4{} + (static_cast<float>(t.region_.y) - 0.5f)),
          hi_(Float4{} + (static_cast<float>(t.region_.y + t.region_.height) - 0.5f)),
          top_(Int4{} + (t.region_.height + 1)),
          ox_(t.origin_[0]),
          oy_(t.origin_[1]),
          oz_(t.origin_[2]) {}

    [[gnu::always_inline]] void prepare4(int u0, const float* v, Lanes4& out) const {
      Float4 vv;
      std::memcpy(&vv, v, sizeof vv);
      const Int4 iu = Int4{0, 1, 2, 3} + (u0 - x0_);
      out.ok = (iu >= 0) & (iu < width_) & (vv >= lo_) & (vv <= hi_);
      // Lanes outside the region (NaN rows among them) are zeroed before the
      // conversion to int, which is defined only for values in range.
      const auto t = reinterpret_cast<Float4>(reinterpret_cast<Int4>((vv - y0_) + 2.0f) & out.ok);
      Int4 i = __builtin_convertvector(t, Int4);
      const Int4 over = i > top_;
      i = (i & ~over) | (top_ & over);
      out.node = i;
      const Float4 f = t - __builtin_convertvector(i, Float4);
      const Float4 f2 = f * f, f3 = f2 * f;
      out.w0 = -0.5f * f3 + f2 - 0.5f * f;
      out.w1 = 1.5f * f3 - 2.5f * f2 + 1.0f;
      out.w2 = -1.5f * f3 + 2.0f * f2 + 0.5f * f;
      out.w3 = 0.5f * f3 - 0.5f * f2;
    }
    [[gnu::always_inline]] Eigen::Vector3d lane(int u0, const Lanes4& l, int k) const {
      const Float4 r =
          interpolate4(nodes(u0 + k - x0_, l.node[k]), l.w0[k], l.w1[k], l.w2[k], l.w3[k]);
      return Eigen::Vector3d(ox_ + static_cast<double>(r[0]), oy_ + static_cast<double>(r[1]),
                             oz_ + static_cast<double>(r[2]));
    }
    [[gnu::always_inline]] void lanes4(int u0, const Lanes4& l, double* x, double* y,
                                       double* z) const {
      Float4 r[4];
      const float* column = nodes(u0 - x0_, 1);  // node row i - 1 = 0 of column u0
      for (int k = 0; k < 4; ++k)
        r[k] = interpolate4(column + static_cast<std::size_t>(l.node[k] - 1) * row_stride_ + 4 * k,
                            l.w0[k], l.w1[k], l.w2[k], l.w3[k]);
#if defined(__SSE2__)
      // SSE2 intrinsics: GCC widens a vector extension's float pair to double
      // lane by lane through memory.
      const __m128 r0 = reinterpret_cast<__m128>(r[0]), r1 = reinterpret_cast<__m128>(r[1]);
      const __m128 r2 = reinterpret_cast<__m128>(r[2]), r3 = reinterpret_cast<__m128>(r[3]);
      const __m128 xy01 = _mm_unpacklo_ps(r0, r1), xy23 = _mm_unpacklo_ps(r2, r3);  // x0 x1 y0 y1
      const __m128 z01 = _mm_unpackhi_ps(r0, r1), z23 = _mm_unpackhi_ps(r2, r3);    // z0 z1 0 0
      const auto put = [](double* out, __m128 v, double origin) {
        const __m128d o = _mm_set1_pd(origin);
        _mm_storeu_pd(out, _mm_add_pd(o, _mm_cvtps_pd(v)));
        _mm_storeu_pd(out + 2, _mm_add_pd(o, _mm_cvtps_pd(_mm_movehl_ps(v, v))));
      };
      put(x, _mm_movelh_ps(xy01, xy23), ox_);
      put(y, _mm_movehl_ps(xy23, xy01), oy_);
      put(z, _mm_movelh_ps(z01, z23), oz_);
#else
      for (int k = 0; k < 4; ++k) {
        x[k] = ox_ + static_cast<double>(r[k][0]);
        y[k] = oy_ + static_cast<double>(r[k][1]);
        z[k] = oz_ + static_cast<double>(r[k][2]);
      }
#endif
    }

#if SEAMTRACK_TRIANGULATION_AVX2
    // prepare4() of columns u0 .. u0 + 3 (to lo) and u0 + 4 .. u0 + 7 (to
    // hi), rows v[0..7], with AVX2 for a function built for it: the same
    // operations on 8 lanes (no fused multiply-add), so the same bits.
    // Returns the lanes' ok bits (bit k: lane k inside the region).
    [[gnu::target("avx2"), gnu::always_inline]] int prepare8_avx2(int u0, const float* v,
                                                                  Lanes4& lo, Lanes4& hi) const {
      using Float8 = float __attribute__((vector_size(32)));
      using Int8 = std::int32_t __attribute__((vector_size(32)));
      Float8 vv;
      std::memcpy(&vv, v, sizeof vv);
      const Int8 iu = Int8{0, 1, 2, 3, 4, 5, 6, 7} + (u0 - x0_);
      const Int8 ok = (iu >= 0) & (iu < width_) & (vv >= lo_[0]) & (vv <= hi_[0]);
      const auto t = reinterpret_cast<Float8>(reinterpret_cast<Int8>((vv - y0_) + 2.0f) & ok);
      Int8 i = __builtin_convertvector(t, Int8);
      const Int8 top = Int8{} + top_[0];
      const Int8 over = i > top;
      i = (i & ~over) | (top & over);
      const Float8 f = t - __builtin_convertvector(i, Float8);
      const Float8 f2 = f * f, f3 = f2 * f;
      const Float8 w0 = -0.5f * f3 + f2 - 0.5f * f;
      const Float8 w1 = 1.5f * f3 - 2.5f * f2 + 1.0f;
      const Float8 w2 = -1.5f * f3 + 2.0f * f2 + 0.5f * f;
      const Float8 w3 = 0.5f * f3 - 0.5f * f2;
      lo.w0 = low(reinterpret_cast<__m256>(w0)), hi.w0 = high(reinterpret_cast<__m256>(w0));
      lo.w1 = low(reinterpret_cast<__m256>(w1)), hi.w1 = high(reinterpret_cast<__m256>(w1));
      lo.w2 = low(reinterpret_cast<__m256>(w2)), hi.w2 = high(reinterpret_cast<__m256>(w2));
      lo.w3 = low(reinterpret_cast<__m256>(w3)), hi.w3 = high(reinterpret_cast<__m256>(w3));
      lo.node = reinterpret_cast<Int4>(low(reinterpret_cast<__m256>(i)));
      hi.node = reinterpret_cast<Int4>(high(reinterpret_cast<__m256>(i)));
      lo.ok = reinterpret_cast<Int4>(low(reinterpret_cast<__m256>(ok)));
      hi.ok = reinterpret_cast<Int4>(high(reinterpret_cast<__m256>(ok)));
      return _mm256_movemask_ps(reinterpret_cast<__m256>(ok));
    }
    // lanes4() with AVX2, for a function built for it
    // ([[gnu::target("avx2")]]): two lanes' nodes side by side in one
    // 8-float vector, each lane's weights broadcast over its half, the same
    // products and sums in the same order (no fused multiply-add), the
    // results widened to double four at a time: the same bits as lanes4().
    [[gnu::target("avx2"), gnu::always_inline]] void lanes4_avx2(int u0, const Lanes4& l, double* x,
                                                                 double* y, double* z) const {
      const float* column = nodes(u0 - x0_, 1);  // node row i - 1 = 0 of column u0
      const std::size_t rs = row_stride_;
      // The four lanes' node offsets from `column` in one vector (node rows
      // times the stride, plus each lane's column; in int32: the table's
      // floats are far fewer than 2^31).
      const Int4 at = (l.node - 1) * static_cast<std::int32_t>(rs) + Int4{0, 4, 8, 12};
      const float* p0 = column + at[0];
      const float* p1 = column + at[1];
      const float* p2 = column + at[2];
      const float* p3 = column + at[3];
      const __m256 w0 = _mm256_castps128_ps256(reinterpret_cast<__m128>(l.w0));
      const __m256 w1 = _mm256_castps128_ps256(reinterpret_cast<__m128>(l.w1));
      const __m256 w2 = _mm256_castps128_ps256(reinterpret_cast<__m128>(l.w2));
      const __m256 w3 = _mm256_castps128_ps256(reinterpret_cast<__m128>(l.w3));
      const __m256i lanes01 = _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1);
      const __m256i lanes23 = _mm256_setr_epi32(2, 2, 2, 2, 3, 3, 3, 3);
      const __m256 r01 = pair_sum(w0, w1, w2, w3, lanes01, p0, p1);
      const __m256 r23 = pair_sum(w0, w1, w2, w3, lanes23, p2, p3);
      const __m128 r0 = _mm256_castps256_ps128(r01), r1 = _mm256_extractf128_ps(r01, 1);
      const __m128 r2 = _mm256_castps256_ps128(r23), r3 = _mm256_extractf128_ps(r23, 1);
      const __m128 xy01 = _mm_unpacklo_ps(r0, r1), xy23 = _mm_unpacklo_ps(r2, r3);  // x0 x1 y0 y1
      const __m128 z01 = _mm_unpackhi_ps(r0, r1), z23 = _mm_unpackhi_ps(r2, r3);    // z0 z1 0 0
      _mm256_storeu_pd(
          x, _mm256_add_pd(_mm256_set1_pd(ox_), _mm256_cvtps_pd(_mm_movelh_ps(xy01, xy23))));
      _mm256_storeu_pd(
          y, _mm256_add_pd(_mm256_set1_pd(oy_), _mm256_cvtps_pd(_mm_movehl_ps(xy23, xy01))));
      _mm256_storeu_pd(
          z, _mm256_add_pd(_mm256_set1_pd(oz_), _mm256_cvtps_pd(_mm_movelh_ps(z01, z23))));
    }
#endif

   private:
#if SEAMTRACK_TRIANGULATION_AVX2
    // An 8-float vector's low and high 4 floats.
    [[gnu::target("avx2"), gnu::always_inline]] static Float4 low(__m256 x) {
      return reinterpret_cast<Float4>(_mm256_castps256_ps128(x));
    }
    [[gnu::target("avx2"), gnu::always_inline]] static Float4 high(__m256 x) {
      return reinterpret_cast<Float4>(_mm256_extractf128_ps(x, 1));
    }
    // w's lane at `at` over each half, times node na (low half) and nb.
    [[gnu::target("avx2"), gnu::always_inline]] static __m256 term(__m256 w, __m256i at,
                                                                   const float* na,
                                                                   const float* nb) {
      return _mm256_mul_ps(
          _mm256_permutevar8x32_ps(w, at),
          _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(na)), _mm_loadu_ps(nb), 1));
    }
    // interpolate4() of the two lanes whose nodes start at a and b, side by
    // side: lane a's weights (w0 .. w3 at the index in `lanes`) over the
    // low half, lane b's over the high half.
    [[gnu::target("avx2"), gnu::always_inline]] __m256 pair_sum(__m256 w0, __m256 w1, __m256 w2,
                                                                __m256 w3, __m256i lanes,
                                                                const float* a,
                                                                const float* b) const {
      const std::size_t rs = row_stride_;
      __m256 r = term(w0, lanes, a, b);
      r = _mm256_add_ps(r, term(w1, lanes, a + rs, b + rs));
      r = _mm256_add_ps(r, term(w2, lanes, a + 2 * rs, b + 2 * rs));
      return _mm256_add_ps(r, term(w3, lanes, a + 3 * rs, b + 3 * rs));
    }
#endif
    [[gnu::always_inline]] const float* nodes(int iu, int i) const {
      return nodes_ + static_cast<std::size_t>(i - 1) * row_stride_ +
             static_cast<std::size_t>(iu) * 4;
    }
    // The weighted sum of nodes n, n + row_stride_, ... (x, y, z, 0 at once).
    [[gnu::always_inline]] Float4 interpolate4(const float* n, float w0, float w1, float w2,
                                               float w3) const {
      Float4 n0, n1, n2, n3;
      std::memcpy(&n0, n, sizeof n0);
      std::memcpy(&n1, n + row_stride_, sizeof n1);
      std::memcpy(&n2, n + 2 * row_stride_, sizeof n2);
      std::memcpy(&n3, n + 3 * row_stride_, sizeof n3);
      return w0 * n0 + w1 * n1 + w2 * n2 + w3 * n3;
    }

    const float* nodes_;
    std::size_t row_stride_;
    int x0_, width_;
    float y0_;
    Float4 lo_, hi_;
    Int4 top_;
    double ox_, oy_, oz_;
  };
  Reader reader() const {
    return Reader(*this);
  }

  [[gnu::always_inline]] void prepare4(int u0, const float* v, Lanes4& out) const {
    reader().prepare4(u0, v, out);
  }
  // p_S of lane k of prepare4(u0, ...) (where ok[k]).
  [[gnu::always_inline]] Eigen::Vector3d lane(int u0, const Lanes4& l, int k) const {
    return reader().lane(u0, l, k);
  }
  // lookup() of all four lanes of prepare4(u0, ...) (every ok[k] set): x,
  // y and z of lane k to x[k], y[k], z[k]. Each lane's interpolation is
  // lane()'s, in the same order; the four results are then transposed and
  // widened to double two lanes at a time where SSE2 has the instruction
  // (the same bits as lane() either way).
  [[gnu::always_inline]] void lanes4(int u0, const Lanes4& l, double* x, double* y,
                                     double* z) const {
    reader().lanes4(u0, l, x, y, z);
  }

  const Roi& region() const {
    return region_;
  }

 private:
  // Node i - 1 of column iu (table coordinates); nodes i .. i + 2 follow
  // at row_stride_ floats each.
  [[gnu::always_inline]] const float* nodes(int iu, int i) const {
    return nodes_.data() + static_cast<std::size_t>(i - 1) * row_stride_ +
           static_cast<std::size_t>(iu) * 4;
  }
  [[gnu::always_inline]] Eigen::Vector3d interpolate(const float* n, float w0, float w1, float w2,
                                                     float w3) const {
    // x, y, z at once (one 4-float vector per node).
    using Node = Eigen::Map<const Eigen::Array4f>;
    const Eigen::Array4f r = w0 * Node(n) + w1 * Node(n + row_stride_) +
                             w2 * Node(n + 2 * row_stride_) + w3 * Node(n + 3 * row_stride_);
    // Written out (the loop was kept, with r stored and reloaded per pass).
    return Eigen::Vector3d(origin_[0] + static_cast<double>(r[0]),
                           origin_[1] + static_cast<double>(r[1]),
                           origin_[2] + static_cast<double>(r[2]));
  }

  Roi region_;
  int rows_ = 0;                                      // nodes per column: height + 4
  std::size_t row_stride_ = 0;                        // floats per node row: width * 4
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();  // table values are relative to it
  // [node row][column][xyz0], mm relative to origin_: a stripe's
  // neighbouring columns read neighbouring nodes (a few cache lines and
  // pages a frame, where a column-major table touches a page per column).
  std::vector<float> nodes_;
};

}  // namespace seamtrack::vision
