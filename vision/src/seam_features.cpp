#include "seamtrack/vision/seam_features.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <limits>
#include <opencv2/core/mat.hpp>
#include <optional>

namespace seamtrack::vision {

std::string SeamParams::validate() const {
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!pos(min_length_mm)) return "min_length_mm must be positive";
  if (!pos(parallel_tol_deg) || parallel_tol_deg >= 90.0)
    return "parallel_tol_deg must be in (0, 90)";
  if (!pos(min_face_angle_deg) || min_face_angle_deg >= 90.0)
    return "min_face_angle_deg must be in (0, 90)";
  if (!pos(min_step_mm)) return "min_step_mm must be positive";
  if (!pos(root_gap_min_mm)) return "root_gap_min_mm must be positive";
  if (!pos(max_corner_reach_mm)) return "max_corner_reach_mm must be positive";
  if (!pos(noise_ref_mm)) return "noise_ref_mm must be positive";
  if (!(std::isfinite(fit_scatter_factor) && fit_scatter_factor >= 0.0))
    return "fit_scatter_factor must not be negative";
  if (support_columns < 1) return "support_columns must be at least 1";
  if (!pos(max_end_asymmetry_mm) || !pos(end_depth_tol_mm))
    return "max_end_asymmetry_mm and end_depth_tol_mm must be positive";
  if (!(min_coverage >= 0.0 && min_coverage < full_coverage && full_coverage <= 1.0))
    return "coverage limits must satisfy 0 <= min_coverage < full_coverage <= 1";
  if (!laser_origin_yz_mm.allFinite()) return "laser_origin_yz_mm must be finite";
  if (!pos(max_face_mm)) return "max_face_mm must be positive";
  if (!pos(max_gap_mm)) return "max_gap_mm must be positive";
  if (!pos(alpha_noise_ref_deg)) return "alpha_noise_ref_deg must be positive";
  if (!(std::isfinite(collinear_tol_deg) && collinear_tol_deg >= 0.0 && collinear_tol_deg < 45.0))
    return "collinear_tol_deg must be in 0..45";
  if (!pos(max_edge_missing_columns)) return "max_edge_missing_columns must be positive";
  if (max_gap_clutter_points < 0) return "max_gap_clutter_points must not be negative";
  if (!(quality_threshold >= 0.0 && quality_threshold <= 1.0))
    return "quality_threshold must be in 0..1";
  return {};
}

std::string SeamWindow::validate() const {
  if (!std::isfinite(center_y_mm)) return "search window centre y_S must be finite";
  if (!(std::isfinite(half_width_mm) && half_width_mm > 0.0))
    return "search window half width must be finite and positive (mm)";
  if (!std::isfinite(expected_gap_mm)) return "search window's expected gap must be finite (mm)";
  if (!(std::isfinite(center_sigma_mm) && center_sigma_mm >= 0.0))
    return "search window's centre sigma must be finite and not negative (mm)";
  if (!std::isfinite(expected_root_height_mm))
    return "search window's expected root height must be finite (mm)";
  if (!(std::isfinite(root_height_sigma_mm) && root_height_sigma_mm >= 0.0))
    return "search window's root height sigma must be finite and not negative (mm)";
  if (!(std::isfinite(frame_root_sigma_mm) && frame_root_sigma_mm >= 0.0))
    return "search window's frame root height sigma must be finite and not negative (mm)";
  return {};
}

namespace {
double column_beyond_y(const Profile& pr, double y);
// Whether the profile's pair (i, i + 1) brackets y_S = y, and the column
// where it reaches y (linear in y).
bool pair_brackets_y(const double* py, int i, double y) {
  const double y0 = py[i], y1 = py[i + 1];
  return (y0 <= y && y <= y1) || (y1 <= y && y <= y0);
}
double column_on_pair(const Profile& pr, int i, double y) {
  const double y0 = pr.y_mm[static_cast<std::size_t>(i)],
               y1 = pr.y_mm[static_cast<std::size_t>(i + 1)];
  const double f = y1 != y0 ? (y - y0) / (y1 - y0) : 0.0;
  return pr.column[static_cast<std::size_t>(i)] +
         f * (pr.column[static_cast<std::size_t>(i + 1)] - pr.column[static_cast<std::size_t>(i)]);
}
}  // namespace

double column_at_y(const Profile& pr, double y) {
  const int n = pr.count;
  if (n == 0) return 0.0;
  if (n == 1) return pr.column[0];
  // Profiles run along +y_S with the column; find the bracketing pair nearest in column order.
  // Four pairs at a time (the same comparisons per pair, two lanes a vector)
  // to the first four that hold one, then pair by pair.
  const double* py = pr.y_mm.data();
  int at = 0;
  {
    using Lanes = double __attribute__((vector_size(16)));
    using LaneMask = std::int64_t __attribute__((vector_size(16)));
    const Lanes yy = {y, y};
    const auto brackets = [&](int k) {
      Lanes y0, y1;
      std::memcpy(&y0, py + k, sizeof y0);
      std::memcpy(&y1, py + k + 1, sizeof y1);
      const LaneMask m = ((y0 <= yy) & (yy <= y1)) | ((y1 <= yy) & (yy <= y0));
      return m[0] | m[1];
    };
    while (at + 4 < n && !(brackets(at) | brackets(at + 2))) at += 4;
  }
  for (int i = at; i + 1 < n; ++i)
    if (pair_brackets_y(py, i, y)) return column_on_pair(pr, i, y);
  return column_beyond_y(pr, y);
}

namespace {

// column_at_y() for a y outside every pair (no pair brackets it, n >= 2).
double column_beyond_y(const Profile& pr, double y) {
  const int n = pr.count;
  // Outside the profile: extrapolate from the nearer end.
  const bool low_end =
      std::abs(y - pr.y_mm[0]) < std::abs(y - pr.y_mm[static_cast<std::size_t>(n - 1)]);
  const int i = low_end ? 0 : n - 2;
  const double y0 = pr.y_mm[static_cast<std::size_t>(i)],
               y1 = pr.y_mm[static_cast<std::size_t>(i + 1)];
  const double f = y1 != y0 ? (y - y0) / (y1 - y0) : 0.0;
  return pr.column[static_cast<std::size_t>(i)] +
         f * (pr.column[static_cast<std::size_t>(i + 1)] - pr.column[static_cast<std::size_t>(i)]);
}

constexpr double kDegToRad = M_PI / 180.0;

// How many lanes of a comparison's mask (-1 or 0 a lane) are set, as bits:
// the lanes' sign bits at once with SSE2 (GCC takes the lanes out one by one).
using LaneMask2 = std::int64_t __attribute__((vector_size(16)));
[[gnu::always_inline]] inline int lane_bits(LaneMask2 m) {
#if defined(__SSE2__)
  return _mm_movemask_pd(reinterpret_cast<__m128d>(m));
#else
  return (m[0] != 0 ? 1 : 0) | (m[1] != 0 ? 2 : 0);
#endif
}

// Whether the profile's y_S never falls from one point to the next (a NaN:
// no), two pairs a vector.
bool y_non_decreasing(const Profile& pr) {
  using Lanes = double __attribute__((vector_size(16)));
  using LaneMask = std::int64_t __attribute__((vector_size(16)));
  const double* y = pr.y_mm.data();
  const int n = pr.count;
  int i = 0;
  for (; i + 2 < n; i += 2) {
    Lanes a, b;
    std::memcpy(&a, y + i, sizeof a);
    std::memcpy(&b, y + i + 1, sizeof b);
    const LaneMask up = a <= b;
    if (lane_bits(up) != 3) return false;
  }
  for (; i + 1 < n; ++i)
    if (!(y[i] <= y[i + 1])) return false;
  return true;
}

// column_at_y() where y_S never falls (non_decreasing, y_non_decreasing()):
// the first bracketing pair is the one before the first point at or above y
// (bisection), the same pair and the same arithmetic as column_at_y()'s scan.
double column_at_y_rising(const Profile& pr, double y, bool non_decreasing) {
  const int n = pr.count;
  if (!non_decreasing || n < 2 || std::isnan(y)) return column_at_y(pr, y);
  const double* py = pr.y_mm.data();
  const auto j = static_cast<int>(std::lower_bound(py, py + n, y) - py);
  const int i = j == 0 ? (py[0] == y ? 0 : -1) : (j < n ? j - 1 : -1);
  if (i < 0) return column_at_y(pr, y);  // outside the profile: the scan's extrapolation
  return column_on_pair(pr, i, y);
}

// column_at_y() for several y on one profile whose y_S falls somewhere (no
// bisection): each block of kYBlockPairs pairs keeps its points' lowest and
// highest y_S (a NaN left out: it brackets nothing), made as a query first
// reaches it; a query scans, pair by pair, only the blocks whose range holds
// y. The first bracketing pair is the scan's, and so is the arithmetic.
constexpr int kYBlockPairs = 16, kMaxYBlocks = 256;
struct YBlocks {
  int made = 0;  // blocks 0 .. made - 1 hold their range
  std::array<double, kMaxYBlocks> lo, hi;
};
double column_at_y_blocks(const Profile& pr, YBlocks& b, double y) {
  const int pairs = pr.count - 1;
  if (pairs < 1 || pairs > kYBlockPairs * kMaxYBlocks) return column_at_y(pr, y);
  const double* py = pr.y_mm.data();
  for (int k = 0, first = 0; first < pairs; ++k, first += kYBlockPairs) {
    const int end = std::min(first + kYBlockPairs, pairs);  // its pairs' last point
    const auto kk = static_cast<std::size_t>(k);
    if (k == b.made) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (int i = first; i <= end; ++i) {
        if (py[i] < lo) lo = py[i];
        if (py[i] > hi) hi = py[i];
      }
      b.lo[kk] = lo;
      b.hi[kk] = hi;
      ++b.made;
    }
    if (!(b.lo[kk] <= y && y <= b.hi[kk])) continue;
    for (int i = first; i < end; ++i)
      if (pair_brackets_y(py, i, y)) return column_on_pair(pr, i, y);
  }
  return column_beyond_y(pr, y);
}

Eigen::Vector2d plus_y(const Eigen::Vector2d& d) {
  return d.x() < 0.0 ? Eigen::Vector2d(-d) : d;
}

// Unit normal of a line direction, pointing towards the sensor (-z_S).
Eigen::Vector2d normal_to_sensor(const Eigen::Vector2d& d) {
  Eigen::Vector2d n(-d.y(), d.x());
  if (n.y() > 0.0) n = -n;
  return n;
}

double alpha_of(const Eigen::Vector2d& n_yz) {
  return std::atan2(n_yz.x(), -n_yz.y());
}

double angle_between(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return std::acos(std::clamp(std::abs(a.dot(b)), 0.0, 1.0));
}

bool intersect(const Eigen::Vector2d& p1, const Eigen::Vector2d& d1, const Eigen::Vector2d& p2,
               const Eigen::Vector2d& d2, Eigen::Vector2d* x) {
  const double cross = d1.x() * d2.y() - d1.y() * d2.x();
  if (std::abs(cross) < 1e-9) return false;
  const Eigen::Vector2d r = p2 - p1;
  const double s = (r.x() * d2.y() - r.y() * d2.x()) / cross;
  *x = p1 + s * d1;
  return true;
}

struct Choice {
  bool found = false;
  int a = -1, b = -1, c = -1, d = -1;  // segment indices (c, d: top plates of a V-groove)
  double score = 0.0, runner_up = 0.0;
};

bool usable(const Segment& s, const SeamParams& p) {
  return s.length_mm() >= p.min_length_mm;
}

// A line's true end lies between its last sampled column and the next one:
// half a column beyond the last point on average (the first / last point
// alone would bias every edge half a column into the material).
double column_pitch_mm(const Profile& pr, const Segment& s) {
  const double cols =
      pr.column[static_cast<std::size_t>(s.last)] - pr.column[static_cast<std::size_t>(s.first)];
  return cols > 0.0 ? s.length_mm() / cols : 0.0;
}

// The stripe's light in profile point i's column: peak x width (speckle
// averages over its rows, less than in the peak alone).
double stripe_light(const Profile& pr, int i) {
  return static_cast<double>(pr.peak[static_cast<std::size_t>(i)]) *
         static_cast<double>(pr.width_px[static_cast<std::size_t>(i)]);
}

// The light in full-frame column `col` of the profile's image between rows
// lo and hi (inclusive, clamped to the image) above the lower of the two
// pixels just outside them (the local background); < 0 where the image is
// not known or the column lies outside it.
double column_light(const Profile& pr, int col, int lo, int hi) {
  const cv::Mat* img = pr.image;
  if (!img || img->empty() || col < 0 || col >= img->cols) return -1.0;
  if (img->type() != CV_8UC1 && img->type() != CV_16UC1) return -1.0;
  lo = std::max(lo, 1);
  hi = std::min(hi, img->rows - 2);
  if (hi < lo) return -1.0;
  const auto at = [&](int r) {
    return img->type() == CV_8UC1 ? static_cast<double>(img->at<std::uint8_t>(r, col))
                                  : static_cast<double>(img->at<std::uint16_t>(r, col));
  };
  const double bg = std::min(at(lo - 1), at(hi + 1));
  double sum = 0.0;
  for (int r = lo; r <= hi; ++r) sum += std::max(0.0, at(r) - bg);
  return sum;
}

// A butt step's column: the extractor left the column between the upper
// plate's last point u and the lower plate's first point l empty. At a
// step (gap 0) it holds both plates' light, at their two rows, together
// about one full column's; at a gap it is dark (what lies in it is less
// than the extractor sees). The fraction of a full column's light (a
// Gaussian line's sum over its rows is 1.064 peak x FWHM) found there at
// the two lines' rows, each extended by one column, +- kBandFwhm FWHM
// (one band where the two overlap); < 0 where the image is not known.
double step_column_fraction(const Profile& pr, int u, int u_prev, int l, int l_next, int k,
                            int missing) {
  constexpr float kBandFwhm = 1.0f;
  const auto row = [&](int i) { return pr.row_px[static_cast<std::size_t>(i)]; };
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  const float c = col(u) + static_cast<float>(k) * (col(l) > col(u) ? 1.0f : -1.0f);
  const float r_u = row(u) + static_cast<float>(k) * (row(u) - row(u_prev)),
              r_l = row(l) + static_cast<float>(missing + 1 - k) * (row(l) - row(l_next));
  const float fwhm =
      std::max(pr.width_px[static_cast<std::size_t>(u)], pr.width_px[static_cast<std::size_t>(l)]);
  const double full = 1.064 * 0.5 * (stripe_light(pr, u) + stripe_light(pr, l));
  if (!(full > 0.0) || !(fwhm > 0.0f)) return -1.0;
  // Each line's band, +- kBandFwhm; where the two overlap, one band.
  const float lo_r = std::min(r_u, r_l), hi_r = std::max(r_u, r_l);
  const int cc = static_cast<int>(std::lround(c));
  const auto band = [&](float a, float b) {
    return column_light(pr, cc, static_cast<int>(std::floor(a - kBandFwhm * fwhm)),
                        static_cast<int>(std::ceil(b + kBandFwhm * fwhm)));
  };
  double light;
  if (hi_r - lo_r <= 2.0f * kBandFwhm * fwhm) {
    light = band(lo_r, hi_r);
  } else {
    const double l1 = band(lo_r, lo_r), l2 = band(hi_r, hi_r);
    light = l1 < 0.0 || l2 < 0.0 ? -1.0 : l1 + l2;
  }
  return light < 0.0 ? -1.0 : light / full;
}

// A gap's column may hold a lit gap wall seen in it, one column wide, its
// light spread over many rows: light deeper than both plates (beyond the
// lower plate's row, away from the upper plate's), which a step cannot show
// (at gap 0 the plates' faces touch below the lower plate's surface). A
// step's own face, steep in the image, spreads its light over rows too, but
// about its middle between the two rows: as far beyond the upper plate's row
// as beyond the lower's. The light from kBeyondFromFwhm to kBeyondToFwhm FWHM
// beyond the lower plate's row less the light as far beyond the upper's, as a
// fraction of a full column's (the rows of both lines extended into the
// missing column k as step_column_fraction; the FWHM and the full column's
// light those of the plates' full columns before their end columns, whose
// width holds the wall's smear); NaN where the image or which way is deeper
// is not known.
double wall_below_step_fraction(const Profile& pr, int u, int u_prev, int l, int l_next, int k,
                                int missing) {
  constexpr float kBeyondFromFwhm = 1.0f, kBeyondToFwhm = 3.0f;
  constexpr float kMinRowOffsetPx = 1.0f;  // rows nearer than this: which way is deeper is unknown
  constexpr double kUnknown = std::numeric_limits<double>::quiet_NaN();
  const auto row = [&](int i) { return pr.row_px[static_cast<std::size_t>(i)]; };
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  const float c = col(u) + static_cast<float>(k) * (col(l) > col(u) ? 1.0f : -1.0f);
  const float r_u = row(u) + static_cast<float>(k) * (row(u) - row(u_prev)),
              r_l = row(l) + static_cast<float>(missing + 1 - k) * (row(l) - row(l_next));
  if (std::abs(r_l - r_u) < kMinRowOffsetPx) return kUnknown;
  const float fwhm = std::max(pr.width_px[static_cast<std::size_t>(u_prev)],
                              pr.width_px[static_cast<std::size_t>(l_next)]);
  const double full = 1.064 * 0.5 * (stripe_light(pr, u_prev) + stripe_light(pr, l_next));
  if (!(full > 0.0) || !(fwhm > 0.0f)) return kUnknown;
  const float deeper = r_l > r_u ? 1.0f : -1.0f;
  const int cc = static_cast<int>(std::lround(c));
  const auto beyond = [&](float r, float away) {
    const float a = r + away * kBeyondFromFwhm * fwhm, b = r + away * kBeyondToFwhm * fwhm;
    return column_light(pr, cc, static_cast<int>(std::ceil(std::min(a, b))),
                        static_cast<int>(std::floor(std::max(a, b))));
  };
  const double below = beyond(r_l, deeper), above = beyond(r_u, -deeper);
  if (below < 0.0 || above < 0.0) return kUnknown;
  return (below - above) / full;
}

// Where a line ends, along it, and how far either way the true end may lie.
// A pixel integrates its whole width, so the column in which a face ends
// shows the covered part of its width, dimmed by that fraction f (its light
// against the mean of the kEndRefPoints columns before it). The end then
// lies f columns beyond the column's start: 0.5 + f beyond the full column
// before it (that point's projection onto the line: the end column's own
// point lies at the covered part's row, off the line on a sloped stripe).
// After a full end column, the next column holds less of the face than the
// extractor can see (Profile::detect_peak against the line's peak): the end
// lies within that fraction beyond the full column's edge. The reference
// columns' scatter of light (speckle) sets how well f is known: what counts
// as a full column and how far the end may lie either way.
struct LineEnd {
  Eigen::Vector2d point = Eigen::Vector2d::Zero();
  double spread_mm = 0.0;  // the true end within +- this along the line
};
LineEnd line_end(const Profile& pr, const Segment& s, int side /* +1: end, -1: start */) {
  constexpr int kEndRefPoints = 4;
  // A column at least this bright is full: 1 - kFullSigmas sigma of the
  // light's scatter, within [kFullCoverageMin, kFullCoverageMax].
  constexpr double kFullSigmas = 2.5, kFullCoverageMin = 0.85, kFullCoverageMax = 0.97;
  // The covered fraction's uncertainty: kSpreadSigmas times the scatter,
  // within [kSpreadMin, kSpreadMax] columns.
  constexpr double kSpreadSigmas = 1.5, kSpreadMin = 0.05, kSpreadMax = 0.3;
  const double pitch = column_pitch_mm(pr, s);
  const Eigen::Vector2d dir = side > 0 ? s.dir : Eigen::Vector2d(-s.dir);
  const Eigen::Vector2d last = side > 0 ? s.end : s.start;
  LineEnd e{last + 0.5 * pitch * dir, 0.5 * pitch};
  const int k = side > 0 ? s.last : s.first;
  if (s.points() < kEndRefPoints + 2 || !(pitch > 0.0)) return e;
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  const auto light = [&](int i) { return stripe_light(pr, i); };
  double ref = 0.0, ref2 = 0.0, ref_peak = 0.0, ref_width = 0.0, ref_width2 = 0.0;
  for (int j = 1; j <= kEndRefPoints; ++j) {
    const int i = k - side * j;
    if (std::abs(col(i) - col(k)) != static_cast<float>(j)) return e;  // not adjacent columns
    const double w = pr.width_px[static_cast<std::size_t>(i)];
    ref += light(i);
    ref2 += light(i) * light(i);
    ref_peak += pr.peak[static_cast<std::size_t>(i)];
    ref_width += w;
    ref_width2 += w * w;
  }
  // Mean, and the sample standard deviation relative to it, from the sums.
  const auto mean_and_relative_sd = [](double* sum, double sum2) {
    const double n = kEndRefPoints, mean = *sum / n;
    *sum = mean;
    return mean > 0.0 ? std::sqrt(std::max(0.0, (sum2 - n * mean * mean) / (n - 1.0))) / mean : 0.0;
  };
  const double sigma_f = mean_and_relative_sd(&ref, ref2);
  const double sigma_w = mean_and_relative_sd(&ref_width, ref_width2);
  ref_peak /= kEndRefPoints;
  if (!(ref > 0.0) || !(ref_peak > 0.0) || !(ref_width > 0.0)) return e;
  // A column wider than the line holds light of another surface too (a root
  // gap's wall seen beyond the end smears its stripe below the face's): its
  // light overstates the face's part, and the peak alone, less so, is taken
  // where it is lower. Wider means beyond kSmearWidthRatio and beyond the
  // reference widths' own scatter (speckle varies them).
  constexpr double kSmearWidthRatio = 1.15, kSmearWidthSigmas = 4.0;
  const double smear_ratio = std::max(kSmearWidthRatio, 1.0 + kSmearWidthSigmas * sigma_w);
  const double full = std::clamp(1.0 - kFullSigmas * sigma_f, kFullCoverageMin, kFullCoverageMax);
  const double spread = std::clamp(kSpreadSigmas * sigma_f, kSpreadMin, kSpreadMax) * pitch;
  // The covered fraction of point i's column.
  const auto covered = [&](int i) {
    const double fl = light(i) / ref;
    if (pr.width_px[static_cast<std::size_t>(i)] <= smear_ratio * ref_width) return fl;
    return std::min(fl, pr.peak[static_cast<std::size_t>(i)] / ref_peak);
  };
  const double f = covered(k);
  if (f < full) {
    const Eigen::Vector2d prev = s.project(pr.yz(k - side));
    return {prev + (0.5 + f) * pitch * dir, spread};
  }
  // The last point is a full column. The next profile point may be the
  // face's partial end column that the segmentation left out (a dim end of
  // a steep line: see profile.cpp, stripe_like_face): it is, if it lies in
  // the next column, dimmer, at the row the line reaches at the covered
  // part's middle (a root gap's wall beyond the end smears its stripe over
  // many rows below it).
  constexpr float kPartialRowTolPx = 0.75f;
  const int kn = k + side;
  const bool next_column = kn >= 0 && kn < pr.count && col(kn) == col(k) + side;
  if (!next_column) {
    // Nothing seen in the next column: it held less than the extractor's
    // threshold of this line.
    if (!(pr.detect_peak > 0.0)) return e;
    const double f_max = std::min(1.0, pr.detect_peak / ref_peak);
    return {last + (0.5 + 0.5 * f_max) * pitch * dir, 0.5 * f_max * pitch + spread};
  }
  const double fn = covered(kn);
  if (!(fn > 0.0) || fn >= full) return e;
  const auto row = [&](int i) { return pr.row_px[static_cast<std::size_t>(i)]; };
  const float slope = row(k) - row(k - side);  // rows per column, towards the end
  const float expect = row(k) + slope * static_cast<float>(0.5 + 0.5 * fn);
  if (std::abs(row(kn) - expect) > kPartialRowTolPx) return e;
  return {s.project(pr.yz(k)) + (0.5 + fn) * pitch * dir, spread};
}
Eigen::Vector2d end_edge(const Profile& pr, const Segment& s) {
  return line_end(pr, s, +1).point;
}
Eigen::Vector2d start_edge(const Profile& pr, const Segment& s) {
  return line_end(pr, s, -1).point;
}

// Whether the line whose end (side +1) or start (-1) is profile point k
// stops where the ROI's edge cut the stripe (Profile::roi_cut).
bool ends_at_roi_edge(const Profile& pr, int k, int side) {
  if (k < 0 || static_cast<std::size_t>(k) >= pr.roi_cut.size()) return false;
  return (pr.roi_cut[static_cast<std::size_t>(k)] &
          (side > 0 ? Profile::kCutAfter : Profile::kCutBefore)) != 0;
}

// A point lies on a face's line within this many times the line's RMS
// residual (at least kOnLineFloorMm): grow_to_seam, trim_outliers.
constexpr double kOnLineSigmas = 3.0, kOnLineFloorMm = 0.004;

// Makes point k the segment's end on `side` (its last point for side > 0,
// else its first), growing or shrinking its range; the fitted line stays.
void set_end_point(const Profile& pr, Segment& s, int side, int k) {
  if (side > 0) {
    s.last = k;
    s.end = s.project(pr.yz(k));
  } else {
    s.first = k;
    s.start = s.project(pr.yz(k));
  }
}

// A face's seam-side end may lie in a short piece of its own line that the
// segmentation split off (a dim or partly covered column at the end bent that
// piece's fit): the points beyond the end, in consecutive columns up to the
// first that leaves the face's line (kOnLineSigmas times its RMS), join it,
// never past `limit` (the other face's first point beyond it). side +1 grows
// the end, -1 the start.
Segment grow_to_seam(const Profile& pr, Segment s, int side, int limit) {
  // A point with less than this fraction of the end's light is the face's
  // partly covered last column, or speckle: it may join only as the last.
  constexpr double kDimRatio = 0.5;
  constexpr int kRefPoints = 4;
  const double tol = std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  const auto light = [&](int i) { return stripe_light(pr, i); };
  const int end = side > 0 ? s.last : s.first;
  const int n_ref = std::min(kRefPoints, s.points());
  double ref = 0.0;
  for (int j = 0; j < n_ref; ++j) ref += light(end - side * j);
  ref /= n_ref;
  for (int k = end + side; side > 0 ? k < limit : k > limit; k += side) {
    const float dc =
        pr.column[static_cast<std::size_t>(k)] - pr.column[static_cast<std::size_t>(k - side)];
    if (std::abs(dc) != 1.0f || std::abs(s.distance(pr.yz(k))) > tol) break;
    set_end_point(pr, s, side, k);
    if (light(k) < kDimRatio * ref) break;
  }
  return s;
}

// A segment's range may begin or end with points that its line does not fit
// (the segmentation's outliers: another face's last columns that the split
// put at its end, out of sample a V face's two end columns in the other
// face's range, which kept the face from growing to its end: root 48 um
// off). Up to kMaxTrim such points beyond kOnLineSigmas times its RMS leave the
// range at that end (side +1: the end, -1: the start).
Segment trim_outliers(const Profile& pr, Segment s, int side) {
  constexpr int kMaxTrim = 3, kMinKept = 4;
  const double tol = std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  for (int n = 0; n < kMaxTrim && s.points() > kMinKept; ++n) {
    const int k = side > 0 ? s.last : s.first;
    if (std::abs(s.distance(pr.yz(k))) <= tol) break;
    set_end_point(pr, s, side, k - side);
  }
  return s;
}

// Butt: a lit gap wall of a narrow gap spans a few columns (a 0.1 mm gap
// and its mismatch: 3-5), and the segmentation may keep them at the start
// of the next plate's range. The wall runs from the upper plate's edge down
// past the lower plate's level, so it crosses the lower plate's line: the
// point nearest the crossing lies on that line, and trim_outliers, which
// stops at the first point on the line, keeps the wall's points beyond it
// (the gap's columns then look like a step's lit face: gap 0, 47 um off).
// From the range's seam-side end before trimming (`outer`), points in
// consecutive columns on one line at least kWallMinAngleDeg off the plate's
// (within the plate's on-line tolerance of it; at least kMinWallPoints)
// that cross the plate's line (beyond its tolerance on both sides) and
// whose line meets the other plate's near its end (the wall's top edge) are
// a wall, not the plate, when kOnRunPoints consecutive points on the
// plate's line follow within kMaxBetween columns (the plate's first column
// may be lost, or partly covered and blurred by the wall's light). Returns
// the plate's seam-side end point: the first of that run, else the end as
// it is. side +1: the range's end, -1: its start.
constexpr double kWallMinAngleDeg = 60.0;
int end_past_wall_run(const Profile& pr, const Segment& s, int side, int outer,
                      const Segment& other, int other_end) {
  constexpr int kMinWallPoints = 3, kMaxWallPoints = 12, kOnRunPoints = 2, kMinKept = 4;
  constexpr float kMaxBetween = 2.0f;
  constexpr double kWallTopColumns = 2.0;
  const int end = side > 0 ? s.last : s.first;
  const int inner_end = side > 0 ? s.first : s.last;
  const auto inside = [&](int i) { return side > 0 ? i >= inner_end : i <= inner_end; };
  const double tol = std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  const auto on = [&](int i) { return std::abs(s.distance(pr.yz(i))) <= tol; };
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  // The wall's line through points outer .. last (last: its innermost point).
  const auto fit = [&](int last) {
    return fit_segment(pr, std::min(outer, last), std::max(outer, last));
  };
  int last = outer - side * (kMinWallPoints - 1);
  if (!inside(last)) return end;
  for (int i = outer - side; i != last - side; i -= side)
    if (std::abs(col(i) - col(i + side)) != 1.0f) return end;
  Segment wall = fit(last);
  if (wall.rms_mm > tol || angle_between(wall.dir, s.dir) < kWallMinAngleDeg * M_PI / 180.0)
    return end;
  while (std::abs(last - outer) + 1 < kMaxWallPoints && inside(last - side) &&
         std::abs(col(last - side) - col(last)) == 1.0f &&
         std::abs(wall.distance(pr.yz(last - side))) <= tol) {
    last -= side;
    wall = fit(last);
  }
  if (angle_between(wall.dir, s.dir) < kWallMinAngleDeg * M_PI / 180.0) return end;
  // It crosses the plate's line: points beyond the tolerance on both sides
  // (a pure step's lit face ends on the lower plate's line, above it).
  double above = 0.0, below = 0.0;
  for (int i = outer; i != last - side; i -= side) {
    const double d = s.distance(pr.yz(i));
    above = std::max(above, d);
    below = std::min(below, d);
  }
  if (!(above > tol && below < -tol)) return end;
  // A wall starts at its plate's top edge: its line meets the other plate's
  // within kWallTopColumns columns of that plate's seam-side end (a smear or
  // a ghost's streak at a plate's end runs elsewhere).
  Eigen::Vector2d top;
  const double pitch = column_pitch_mm(pr, other);
  if (!(pitch > 0.0) || !intersect(wall.centroid, wall.dir, other.centroid, other.dir, &top) ||
      std::abs(other.dir.dot(top - other.project(pr.yz(other_end)))) > kWallTopColumns * pitch)
    return end;
  // The plate's run on its line, within kMaxBetween columns past the wall.
  for (int j = last - side; inside(j - side * kOnRunPoints); j -= side) {
    if (std::abs(col(j) - col(last)) > 1.0f + kMaxBetween) return end;
    bool run_on = true;
    for (int r = 0; r < kOnRunPoints; ++r)
      run_on = run_on && on(j - side * r) &&
               (r == 0 || std::abs(col(j - side * r) - col(j - side * (r - 1))) == 1.0f);
    if (!run_on) continue;
    const int kept = std::abs(inner_end - j) + 1;
    if (kept < kMinKept) return end;
    // Only a move inwards of the trimmed end.
    return (side > 0 ? j < end : j > end) ? j : end;
  }
  return end;
}

// Butt: how far along a plate's line its seam-side points (side +1: its
// last, -1: its first) still lie off that line after trim_outliers, which
// gives up at most three: the plate's end is somewhere along them (seven
// columns of the upper plate's level, 0.15-0.2 mm off the lower plate's
// line, began its range on a tilted pure step: 0.19 mm off at q 0.78).
double off_line_end_mm(const Profile& pr, const Segment& s, int side) {
  const double tol = std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  const int end = side > 0 ? s.last : s.first;
  int k = end;
  while (k >= s.first && k <= s.last && std::abs(s.distance(pr.yz(k))) > tol) k -= side;
  if (k == end) return 0.0;
  if (k < s.first || k > s.last) return s.length_mm();
  return std::abs(s.dir.dot(pr.yz(end) - pr.yz(k)));
}

// Butt: a run of light at a plate's seam-side end that comes and goes on its
// own. Laser light on a plate is cut only where the plate ends (one column
// partly covered: line_end) or where the stripe is lost (a dropout's columns,
// speckle's dark grain), so its light stays at the plate's level up to the
// cut. A run that starts under kFadedEndDim of the plate's light (the
// median peak of its kFadedEndPoints seam-side points), rises to kFadedEndFull
// of it and fades under kFadedEndDim again before a lost column, past which
// the line goes on, is a spot on the plate's line by chance (spatter's blob,
// a ghost's end) that may cover the plate's end or lie in the gap beyond it
// (a blob in a 0.38 mm gap, 35 um off the far plate's line, read as its
// first 10 columns: the gap 0.13 mm, 0.13 mm off at q 0.61, JointsAndMethods
// butt hard rendered-29 of SEAMTRACK_VISION_FIRST_FRAME=400). The edge lies
// at either end of the run: the run's length along the line (0: none), the
// end's doubt (end_doubt). Over the butt sweeps' frames reported ok
// (AccuracyRandom butt-tilt and pure-step, seeds 20-45, frames 0-71, and
// JointsAndMethods butt at frames 400-471) no other plate end has such a run.
constexpr int kFadedEndPoints = 64;
constexpr int kFadedEndMaxRun = 24;
constexpr float kFadedEndDim = 0.5f;
constexpr float kFadedEndFull = 0.8f;
double faded_end_run_mm(const Profile& pr, const Segment& s, int side) {
  const int n = std::min(kFadedEndPoints, s.last - s.first + 1);
  if (n < 8) return 0.0;
  const int end = side > 0 ? s.last : s.first;
  std::array<float, kFadedEndPoints> v{};
  for (int j = 0; j < n; ++j)
    v[static_cast<std::size_t>(j)] = pr.peak[static_cast<std::size_t>(end - side * j)];
  std::array<float, kFadedEndPoints> sorted = v;
  std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.begin() + n);
  const float level = sorted[static_cast<std::size_t>(n / 2)];
  if (!(level > 0.0f) || !(v[0] < kFadedEndDim * level)) return 0.0;
  float top = v[0];
  for (int j = 1; j < std::min(n, kFadedEndMaxRun); ++j) {
    const int i = end - side * j;
    const float step = std::abs(pr.column[static_cast<std::size_t>(i)] -
                                pr.column[static_cast<std::size_t>(i + side)]);
    if (step > 1.5f) {
      if (top >= kFadedEndFull * level && v[static_cast<std::size_t>(j - 1)] < kFadedEndDim * level)
        return std::abs(s.dir.dot(pr.yz(i) - pr.yz(end)));
      return 0.0;
    }
    top = std::max(top, v[static_cast<std::size_t>(j)]);
  }
  return 0.0;
}

// Butt: the segmentation's split between two plates may lie columns away
// from the plates' junction, one plate's last points at the start of the
// other's range (out of sample five columns of the upper plate and the
// step face's two in the lower plate's range on a noisy pure step: 41 um
// off). Where the two ranges abut, the seam-side points of one range that
// lie off its own line (kOnLineSigmas times its RMS) and on the other's
// pass to the other, one by one in column order; kMinKept points stay.
void hand_over_split(const Profile& pr, Segment& a, Segment& b) {
  constexpr int kMinKept = 4;
  const auto tol = [](const Segment& s) {
    return std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  };
  const auto on = [&](const Segment& s, int i) { return std::abs(s.distance(pr.yz(i))) <= tol(s); };
  for (bool moved = true; moved && a.last + 1 == b.first;) {
    moved = false;
    while (b.points() > kMinKept && !on(b, b.first) && on(a, b.first)) {
      a.last = b.first++;
      moved = true;
    }
    while (a.points() > kMinKept && !on(a, a.last) && on(b, a.last)) {
      b.first = a.last--;
      moved = true;
    }
  }
}

// Butt: two plates' ranges that overlap (the segmentation's refit may start
// a plate's range a few points before the other's ends) cannot share
// points: an overlapping point on one plate's line and off the other's
// (kOnLineSigmas times its RMS) leaves the other's range, from the
// overlap's ends inwards; kMinKept points stay. (Out of sample, a noisy
// pure step's upper plate kept the lower plate's last point past
// trim_outliers' three: its edge a column early, the step's missing-column
// count -1, the seam 0.10 mm off at q 0.99.)
void resolve_overlap(const Profile& pr, Segment& a, Segment& b) {
  constexpr int kMinKept = 4;
  const auto tol = [](const Segment& s) {
    return std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  };
  const auto on = [&](const Segment& s, int i) { return std::abs(s.distance(pr.yz(i))) <= tol(s); };
  for (bool moved = true; moved && b.first <= a.last;) {
    moved = false;
    if (b.points() > kMinKept && on(a, b.first) && !on(b, b.first)) {
      ++b.first;
      b.start = b.project(pr.yz(b.first));
      moved = true;
    }
    if (b.first <= a.last && a.points() > kMinKept && on(b, a.last) && !on(a, a.last)) {
      --a.last;
      a.end = a.project(pr.yz(a.last));
      moved = true;
    }
  }
}

// Butt: a plate's end columns beyond a stray point or two (columns that
// speckle, whose grain spans about 2 columns, or a smeared neighbour moved
// off the line) are still the plate's: points on its line (kOnLineSigmas
// times its RMS) beyond its end, past runs of at most kMaxStray points off
// it or lost columns, join it while at least half the columns taken back
// lie on it, never past `limit` (out of sample, a plate's last five
// columns beyond a stray point were read as points at the plates' level
// inside the gap, the frame refused with the gap 0.14 mm too wide; on hard
// frames speckle scatters a plate's first 25 columns so that the
// segmentation keeps none of them). side +1 grows the end, -1 the start.
Segment reclaim_end(const Profile& pr, Segment s, int side, int limit) {
  constexpr int kMaxStray = 2;
  const double tol = std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  int end = side > 0 ? s.last : s.first;
  int run = 0, on = 0, off = 0;  // strays since the last point on the line; counts
  for (int k = end + side; side > 0 ? k < limit : k > limit; k += side) {
    const float dc = std::abs(pr.column[static_cast<std::size_t>(k)] -
                              pr.column[static_cast<std::size_t>(k - side)]);
    // A lost column counts as a stray (speckle's grain darkens one or two).
    const int lost = static_cast<int>(std::lround(dc)) - 1;
    run += lost;
    off += lost;
    if (run > kMaxStray) break;
    if (std::abs(s.distance(pr.yz(k))) > tol) {
      ++off;
      if (++run > kMaxStray) break;
      continue;
    }
    run = 0;
    ++on;
    // The columns taken back are the plate's where most of them lie on its line.
    if (on >= off) end = k;
  }
  set_end_point(pr, s, side, end);
  return s;
}

// Butt: a lit wall hanging from a plate's edge (a shiny edge face as bright
// as the plate) starts at the edge, so the plate's last columns hold its top's
// light too, just beyond the plate's row on the deeper side (away from the
// sensor): their centres move deeper and their stripes widen, and the plate
// loses columns it covers (its edge read up to three columns short, the gap
// too wide: two noisy frames out of sample 32-34 um off). The wall adds light
// only deeper; the plate's own light stays whole on the sensor's side of its
// row. A point beyond the end, in the next column, off the line only deeper
// (its depth offset beyond the line's tolerance), the line's row inside its
// light (within half its FWHM of its centre), at the plate's full peak
// (kFullPeakRatio of the end's) and with the plate's light on the sensor's
// side of the line's row (from the row to kHalfBandFwhm FWHM out) at least
// kHalfLightRatio of the end columns' own, is the plate's. A column past the
// edge holds the wall's top only, its light starting at the edge's row and
// spreading deeper: less there (0.60-0.76 on TrackingHard seed 25's frames,
// where at 0.75 such a column joined its plate, the edge a column into the
// gap; the noisy frames' plate columns under their wall's light read
// 0.87-1.02). Points on the line join
// as grow_to_seam's. Never past `limit`; `other_end` is the other plate's
// seam-side point. side +1 grows the end, -1 the start.
Segment grow_under_own_wall(const Profile& pr, Segment s, int side, int limit, int other_end) {
  constexpr int kRefPoints = 4;
  constexpr double kFullPeakRatio = 0.8, kHalfLightRatio = 0.85;
  constexpr float kHalfBandFwhm = 1.0f;
  if (s.points() < kRefPoints + 1) return s;
  const double tol = std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  const Eigen::Vector2d n = normal_to_sensor(s.dir);
  const auto depth = [&](int i) { return -n.dot(pr.yz(i) - s.project(pr.yz(i))); };
  const auto row = [&](int i) { return pr.row_px[static_cast<std::size_t>(i)]; };
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  const auto width = [&](int i) { return pr.width_px[static_cast<std::size_t>(i)]; };
  const int end = side > 0 ? s.last : s.first;
  const int first_ref = end - side * (kRefPoints - 1);
  if (std::abs(col(end) - col(first_ref)) != static_cast<float>(kRefPoints - 1)) return s;
  double ref_peak = 0.0;
  float ref_fwhm = 0.0f;
  for (int j = 0; j < kRefPoints; ++j) {
    ref_peak += pr.peak[static_cast<std::size_t>(end - side * j)];
    ref_fwhm += width(end - side * j);
  }
  ref_peak /= kRefPoints;
  ref_fwhm /= static_cast<float>(kRefPoints);
  // The line's row per column, from its end points' rows.
  const float slope = (row(end) - row(first_ref)) / (col(end) - col(first_ref));
  const auto line_row = [&](float c) { return row(end) + slope * (c - col(end)); };
  // The other plate's row, from its seam-side points (other_end onwards): where
  // it lies within kOtherApartFwhm FWHM of this line's row, a point's deeper
  // light may be the other plate's (a small step), not a wall's.
  constexpr float kOtherApartFwhm = 2.0f;
  const int o_ref = other_end + side * (kRefPoints - 1);
  if (o_ref < 0 || o_ref >= pr.count ||
      std::abs(col(other_end) - col(o_ref)) != static_cast<float>(kRefPoints - 1))
    return s;
  const float o_slope = (row(o_ref) - row(other_end)) / (col(o_ref) - col(other_end));
  const auto other_row = [&](float c) { return row(other_end) + o_slope * (c - col(other_end)); };
  // The light from a row to kHalfBandFwhm FWHM towards the sensor (toward:
  // the image's row direction that goes nearer); < 0 where unknown.
  const auto half_light = [&](float c, float r, float toward) {
    const float a = r, b = r + toward * kHalfBandFwhm * ref_fwhm;
    return column_light(pr, static_cast<int>(std::lround(c)),
                        static_cast<int>(std::lround(std::min(a, b))),
                        static_cast<int>(std::lround(std::max(a, b))));
  };
  int k = end + side;
  for (; side > 0 ? k < limit : k > limit; k += side) {
    if (std::abs(col(k) - col(k - side)) != 1.0f) break;
    const double d = depth(k);
    if (std::abs(d) <= tol) {
      set_end_point(pr, s, side, k);
      continue;
    }
    if (d < 0.0) break;  // nearer the sensor: not a wall's light below the plate
    const float lr = line_row(col(k));
    if (std::abs(row(k) - lr) > 0.5f * width(k)) break;
    if (std::abs(other_row(col(k)) - lr) < kOtherApartFwhm * ref_fwhm) break;
    if (pr.peak[static_cast<std::size_t>(k)] < kFullPeakRatio * ref_peak) break;
    // Rows towards the sensor: away from where the deeper point's centre moved.
    const float toward = row(k) > lr ? -1.0f : 1.0f;
    double ref_half = 0.0;
    bool known = true;
    for (int j = 0; j < kRefPoints && known; ++j) {
      const int i = end - side * j;
      const double h = half_light(col(i), row(i), toward);
      known = h > 0.0;
      ref_half += h;
    }
    const double own = half_light(col(k), lr, toward);
    if (!known || own < 0.0 || own < kHalfLightRatio * ref_half / kRefPoints) break;
    set_end_point(pr, s, side, k);
  }
  return s;
}

// How many profile points lie within tol of at least one of lines[0 ..
// N - 1] (Segment::distance's arithmetic): two points at a time, every
// line tested (the same answer as stopping at the first line that holds).
template <int N>
int count_near_lines_n(const Profile& pr, const Segment* const* lines, double tol) {
  using Lanes = double __attribute__((vector_size(16)));
  using LaneMask = std::int64_t __attribute__((vector_size(16)));
  Lanes cy[N], cz[N], dx[N], dy[N];
  for (int k = 0; k < N; ++k) {
    const Segment& s = *lines[k];
    cy[k] = Lanes{} + s.centroid.x();
    cz[k] = Lanes{} + s.centroid.y();
    dx[k] = Lanes{} + s.dir.x();
    dy[k] = Lanes{} + s.dir.y();
  }
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  const Lanes tol2 = Lanes{} + tol;
  const LaneMask magnitude = {INT64_MAX, INT64_MAX};  // all but the sign bit
  LaneMask near_count = {0, 0};
  int i = 0;
  for (; i + 2 <= pr.count; i += 2) {
    Lanes vy, vz;
    std::memcpy(&vy, y + i, sizeof vy);
    std::memcpy(&vz, z + i, sizeof vz);
    LaneMask on = {0, 0};
    for (int k = 0; k < N; ++k) {
      const Lanes d = dx[k] * (vz - cz[k]) - dy[k] * (vy - cy[k]);
      on |= reinterpret_cast<Lanes>(reinterpret_cast<LaneMask>(d) & magnitude) <= tol2;
    }
    near_count -= on;  // -1 per lane that is near a line
  }
  int covered = static_cast<int>(near_count[0] + near_count[1]);
  for (; i < pr.count; ++i) {
    const Eigen::Vector2d q = pr.yz(i);
    bool on = false;
    for (int k = 0; k < N && !on; ++k) on = std::abs(lines[k]->distance(q)) <= tol;
    covered += on ? 1 : 0;
  }
  return covered;
}
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define SEAMTRACK_SEAM_AVX2 1
// count_near_lines_n with AVX2 (where the CPU has it): four points a
// vector, the same operations lane by lane (no fused multiply-add), so the
// same answer.
template <int N>
[[gnu::target("avx2")]] int count_near_lines_avx2(const Profile& pr, const Segment* const* lines,
                                                  double tol) {
  using Quad = double __attribute__((vector_size(32)));
  using QuadMask = std::int64_t __attribute__((vector_size(32)));
  Quad cy[N], cz[N], dx[N], dy[N];
  for (int k = 0; k < N; ++k) {
    const Segment& s = *lines[k];
    cy[k] = Quad{} + s.centroid.x();
    cz[k] = Quad{} + s.centroid.y();
    dx[k] = Quad{} + s.dir.x();
    dy[k] = Quad{} + s.dir.y();
  }
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  const Quad tol4 = Quad{} + tol;
  const QuadMask magnitude = {INT64_MAX, INT64_MAX, INT64_MAX, INT64_MAX};
  QuadMask near_count = {0, 0, 0, 0};
  int i = 0;
  for (; i + 4 <= pr.count; i += 4) {
    Quad vy, vz;
    std::memcpy(&vy, y + i, sizeof vy);
    std::memcpy(&vz, z + i, sizeof vz);
    QuadMask on = {0, 0, 0, 0};
    for (int k = 0; k < N; ++k) {
      const Quad d = dx[k] * (vz - cz[k]) - dy[k] * (vy - cy[k]);
      on |= reinterpret_cast<Quad>(reinterpret_cast<QuadMask>(d) & magnitude) <= tol4;
    }
    near_count -= on;  // -1 per lane that is near a line
  }
  int covered = static_cast<int>(near_count[0] + near_count[1] + near_count[2] + near_count[3]);
  for (; i < pr.count; ++i) {
    const Eigen::Vector2d q = pr.yz(i);
    bool on = false;
    for (int k = 0; k < N && !on; ++k) on = std::abs(lines[k]->distance(q)) <= tol;
    covered += on ? 1 : 0;
  }
  return covered;
}
#else
#define SEAMTRACK_SEAM_AVX2 0
#endif
template <int N>
int count_near_lines_any(const Profile& pr, const Segment* const* lines, double tol) {
#if SEAMTRACK_SEAM_AVX2
  static const bool avx2 = __builtin_cpu_supports("avx2") != 0;
  if (avx2) return count_near_lines_avx2<N>(pr, lines, tol);
#endif
  return count_near_lines_n<N>(pr, lines, tol);
}
int count_near_lines(const Profile& pr, const Segment* const* lines, int count, double tol) {
  switch (count) {
    case 1:
      return count_near_lines_any<1>(pr, lines, tol);
    case 2:
      return count_near_lines_any<2>(pr, lines, tol);
    case 3:
      return count_near_lines_any<3>(pr, lines, tol);
    case 4:
      return count_near_lines_any<4>(pr, lines, tol);
    default:
      return 0;
  }
}

#if SEAMTRACK_SEAM_AVX2
// local_scatter_mm's pass with AVX2 (where the CPU has it) from point i
// (its predecessor i - 1 in the segment) while four points are left up to
// `last`: each point's residual and its predecessor's (Segment::distance's
// arithmetic lane by lane, no fused multiply-add), a pair's squared step
// where both lie within clip_mm, else +0.0 (which leaves the sum's bits),
// added to *sum one point after the other as the scalar loop does; *n:
// the pairs counted. Returns the first point not done.
[[gnu::target("avx2")]] int local_scatter_quads(const double* y, const double* z, int i, int last,
                                                const Segment& s, double clip_mm, double* sum,
                                                int* n) {
  using Quad = double __attribute__((vector_size(32)));
  const Quad cy = Quad{} + s.centroid.x(), cz = Quad{} + s.centroid.y(), dx = Quad{} + s.dir.x(),
             dy = Quad{} + s.dir.y();
  const __m256d clip = _mm256_set1_pd(clip_mm);
  const __m256d magnitude = _mm256_castsi256_pd(_mm256_set1_epi64x(INT64_MAX));
  double total = *sum;
  int pairs = 0;
  for (; i + 3 <= last; i += 4) {
    Quad vy, vz, py, pz;
    std::memcpy(&vy, y + i, sizeof vy);
    std::memcpy(&vz, z + i, sizeof vz);
    std::memcpy(&py, y + i - 1, sizeof py);
    std::memcpy(&pz, z + i - 1, sizeof pz);
    const auto r = reinterpret_cast<__m256d>(dx * (vz - cz) - dy * (vy - cy));
    const auto r_prev = reinterpret_cast<__m256d>(dx * (pz - cz) - dy * (py - cy));
    // Within clip_mm: !(|r| > clip_mm), as the scalar loop tests it.
    const __m256d in = _mm256_cmp_pd(_mm256_and_pd(r, magnitude), clip, _CMP_NGT_UQ);
    const __m256d in_prev = _mm256_cmp_pd(_mm256_and_pd(r_prev, magnitude), clip, _CMP_NGT_UQ);
    const __m256d both = _mm256_and_pd(in, in_prev);
    const __m256d d = _mm256_sub_pd(r, r_prev);
    const Quad v = reinterpret_cast<Quad>(_mm256_and_pd(_mm256_mul_pd(d, d), both));
    total += v[0];
    total += v[1];
    total += v[2];
    total += v[3];
    pairs += __builtin_popcount(static_cast<unsigned>(_mm256_movemask_pd(both)));
  }
  *sum = total;
  *n += pairs;
  return i;
}
#endif

// Scatter of a line's points from point to point: sqrt(mean((r_i -
// r_{i-1})^2) / 2) over consecutive profile points of s whose residuals r
// both lie within `clip_mm` of the line (a stray outlier does not count as
// scatter). Equals the residual RMS for independent noise; less for noise
// correlated over neighbouring columns; near 0 for a smooth misfit.
double local_scatter_mm(const Profile& pr, const Segment& s, double clip_mm) {
  double sum = 0.0;
  int n = 0;
  double prev = 0.0;
  bool have_prev = false;
  int i = s.first;
#if SEAMTRACK_SEAM_AVX2
  static const bool avx2 = __builtin_cpu_supports("avx2") != 0;
  if (avx2 && s.last - s.first >= 4) {
    i = local_scatter_quads(pr.y_mm.data(), pr.z_mm.data(), s.first + 1, s.last, s, clip_mm, &sum,
                            &n);
    // The scalar loop goes on with point i - 1 as its predecessor.
    prev = s.distance(pr.yz(i - 1));
    have_prev = !(std::abs(prev) > clip_mm);
  }
#endif
  for (; i <= s.last; ++i) {
    const double r = s.distance(pr.yz(i));
    if (std::abs(r) > clip_mm) {
      have_prev = false;
      continue;
    }
    if (have_prev) {
      sum += (r - prev) * (r - prev);
      ++n;
    }
    prev = r;
    have_prev = true;
  }
  return n > 0 ? std::sqrt(0.5 * sum / n) : 0.0;
}

// TLS line through every point of the index ranges [first[k], last[k]],
// its direction on the side of `ref`'s. False when fewer than 2 points.
bool fit_ranges(const Profile& pr, const int* first, const int* last, int ranges,
                const Segment& ref, Eigen::Vector2d* centroid, Eigen::Vector2d* dir,
                double* rms_mm) {
  const TlsFit f = tls_fit(pr, [&](auto&& visit) {
    for (int k = 0; k < ranges; ++k)
      for (int i = first[k]; i <= last[k]; ++i) visit(i);
  });
  if (f.n < 2) return false;
  *centroid = f.centroid;
  *dir = f.dir.dot(ref.dir) < 0.0 ? Eigen::Vector2d(-f.dir) : f.dir;
  *rms_mm = f.rms_mm;
  return true;
}

// The profile index ranges of a feature line's pieces (the seam-side one first).
struct PieceRanges {
  static constexpr int kMax = 6;
  int count = 0;
  int first[kMax] = {0}, last[kMax] = {0};
};

// A feature line with the other pieces of the same straight face or plate
// farther from the seam (side -1: before it in the list, +1: after): a
// dropout, a ghost or spatter on a face cuts it into collinear pieces, and
// the piece at the seam alone gives a poor direction (alpha) and corner. A
// piece joins when it is nearly parallel (within collinear_tol_deg) and the
// line through both fits it about as well as each alone. The returned line
// keeps the seam-side piece's ends (projected onto the new line), index
// range and RMS; its centroid and direction come from all pieces.
Segment extend_collinear(const Profile& pr, const SegmentList& sl, int idx, int side,
                         const SeamParams& p, double* sigma_dir_rad, PieceRanges* ranges = nullptr,
                         bool both_sides = false) {
  const Segment& s0 = sl.seg[static_cast<std::size_t>(idx)];
  constexpr int kMaxPieces = PieceRanges::kMax;
  int first[kMaxPieces] = {s0.first}, last[kMaxPieces] = {s0.last}, piece_index[kMaxPieces] = {idx};
  int pieces = 1;
  Segment line = s0;
  const double tol = 3.0 * p.noise_ref_mm;
  const double max_angle = p.collinear_tol_deg * M_PI / 180.0;
  for (int pass = 0; pass < (both_sides ? 2 : 1); ++pass) {
    if (pass == 1) side = -side;  // both_sides: then the pieces on the other side
    for (int j = idx + side;
         p.collinear_tol_deg > 0.0 && j >= 0 && j < sl.count && pieces < kMaxPieces; j += side) {
      const Segment& o = sl.seg[static_cast<std::size_t>(j)];
      if (o.length_mm() < p.min_length_mm) continue;
      if (std::acos(std::clamp(std::abs(o.dir.dot(line.dir)), 0.0, 1.0)) > max_angle) continue;
      first[pieces] = o.first;
      last[pieces] = o.last;
      piece_index[pieces] = j;
      Eigen::Vector2d c, d;
      double rms = 0.0;
      // One line through all pieces (every point of their ranges) must fit
      // about as well as each piece alone, and pass through both.
      if (!fit_ranges(pr, first, last, pieces + 1, line, &c, &d, &rms) ||
          rms > 1.25 * std::max(line.rms_mm, o.rms_mm) + 0.002)
        continue;
      Segment joined = line;
      joined.centroid = c;
      joined.dir = d;
      if (std::abs(joined.distance(o.centroid)) > tol ||
          std::abs(joined.distance(s0.centroid)) > tol)
        continue;
      ++pieces;
      line.centroid = c;
      line.dir = d;
    }
  }
  Segment out = s0;
  out.centroid = line.centroid;
  out.dir = line.dir;
  out.start = out.project(s0.start);
  out.end = out.project(s0.end);
  // Direction uncertainty of the line (rad): a TLS line through n evenly
  // spread points of RMS r over a length L has sigma = r / (L sqrt(n / 12));
  // speckle moves about kCorrelatedColumns neighbouring points together,
  // so n counts them once.
  constexpr double kCorrelatedColumns = 3.0;
  int n = 0;
  double lo = 0.0, hi = 0.0;
  for (int k = 0; k < pieces; ++k) {
    // The pieces' end points, projected: their extent along the line.
    const Segment& piece = k == 0 ? s0 : sl.seg[static_cast<std::size_t>(piece_index[k])];
    const double t0 = out.dir.dot(piece.start - out.centroid),
                 t1 = out.dir.dot(piece.end - out.centroid);
    lo = k == 0 ? std::min(t0, t1) : std::min({lo, t0, t1});
    hi = k == 0 ? std::max(t0, t1) : std::max({hi, t0, t1});
    n += last[k] - first[k] + 1;
  }
  if (ranges) {
    ranges->count = pieces;
    for (int k = 0; k < pieces; ++k) {
      ranges->first[k] = first[k];
      ranges->last[k] = last[k];
    }
  }
  const double length = hi - lo, n_eff = n / kCorrelatedColumns;
  if (sigma_dir_rad)
    *sigma_dir_rad = length > 0.0 && n_eff > 0.0 ? std::max(s0.rms_mm, p.noise_ref_mm / 3.0) /
                                                       (length * std::sqrt(n_eff / 12.0))
                                                 : M_PI;
  return out;
}

// Consecutive usable segments (i before j, no usable segment between).
template <typename F>
void for_each_neighbour_pair(const SegmentList& sl, const SeamParams& p, F&& f) {
  int prev = -1;
  for (int i = 0; i < sl.count; ++i) {
    if (!usable(sl.seg[static_cast<std::size_t>(i)], p)) continue;
    if (prev >= 0) f(prev, i);
    prev = i;
  }
}

// Butt: lines between two parallel plates are the gap's lit wall (a
// plate's edge face, which the laser lights and the camera sees once the
// seam normal is tilted; speckle may cut it into up to kMaxWallPieces
// pieces) when each runs across the plates (a square edge; at least
// kWallMinAngleDeg off them: a sheared edge leans a few degrees), lies in
// the gap (along the plates between the two plates' ends, within two
// columns) and behind the plates' surface (deeper than the nearer plate,
// within 3 noise_ref), and one of them, extended, meets a plate's line at
// that plate's end (wall_meets): a wall starts at its plate's top edge. A
// reflection or spatter across a gap (the silent wrong answer on the hard
// set that kept butt plates from pairing across any line) lies in front of
// the plates or along them.
// A gap wall's lean from square that the gap clutter allows, and the least
// depth below the plates of a backing strip seen through the gap (a
// plate's thickness: sheet of 1 mm and more).
constexpr double kWallLeanDeg = 10.0;
constexpr double kBackingMinDepthMm = 1.0;
constexpr int kMaxWallPieces = 3;
// The largest seam error a hidden lower butt edge may cause in a result
// that is not refused (see measure_seam).
constexpr double kHiddenSeamMaxMm = 0.1;
// Whether wall piece w, extended, meets plate's line at the plate's end
// (plate_end); edge: the meeting point. The corner's columns hold two
// stripes (the plate's, and the steep wall's spread over many rows; a
// saturated stripe merges them), so the wall's top columns or the plate's
// first ones may be lost there: the meeting point lies within two columns
// of the plate's end along the plate, however much of the wall's top is
// lost (a diffuse wall lit at grazing incidence is dim: out of sample, a
// wall seen only 1.0-1.5 mm below its plate's edge, its line meeting the
// edge within a column, left the frame without a junction), or the hole
// at the corner (the plate's lost columns before its end plus the wall's
// after that end) spans at most kMaxCornerHoleColumns columns (measured: up to
// 6 on the noisy tilted butt frames). Which end of w is next to the plate
// follows from where the plate starts: the plate may have taken the
// corner's point that the wall starts with.
constexpr double kMaxCornerHoleColumns = 8.0;
// A wall whose top reaches the plate's line itself (its top end within
// kWallReachColumns columns of where the two lines meet, counted along the
// image's columns: the corner's column holds the plate's light too and
// moves the wall's end point; the light runs from the gap's depth up to
// the plate's surface) starts at that plate's top edge
// however far the plate's first seen column lies beyond it: the columns
// between are that plate's, lost to a dropout or covered by a reflection's
// brighter light (hard frames: a bright wall's ghost over a plate's first
// 1.2 mm). They do not widen the gap, nor count as gap clutter or missing
// support.
// Such a wall stands square on its plate (at least kWallReachMinAngleDeg
// off it): a spatter streak that runs into a plate's line at a slant
// (70 deg off it, out of sample, 0.13 mm off at q 0.55) is not one.
constexpr double kWallReachColumns = 2.0;
constexpr double kWallReachMinAngleDeg = 80.0;
bool wall_reaches_plate(const Segment& plate, const Segment& w, double near_columns) {
  return near_columns <= kWallReachColumns &&
         angle_between(plate.dir, w.dir) >= kWallReachMinAngleDeg * M_PI / 180.0;
}
bool wall_meets(const Profile& pr, const Segment& plate, const Segment& w,
                const Eigen::Vector2d& plate_end, Eigen::Vector2d* edge = nullptr) {
  const double pitch = column_pitch_mm(pr, plate), tol_s = 2.0 * pitch;
  if (!(pitch > 0.0)) return false;
  Eigen::Vector2d x;
  if (!intersect(w.centroid, w.dir, plate.centroid, plate.dir, &x)) return false;
  // The wall's end next to the plate in the profile (its top: a wall runs
  // from its plate's edge into the gap); the other end, deep in the gap,
  // may lie next to the other plate's end when the gap is narrow.
  const Eigen::Vector2d& adjacent = plate.first < w.first ? w.start : w.end;
  const Eigen::Vector2d& other = plate.first < w.first ? w.end : w.start;
  const Eigen::Vector2d n = normal_to_sensor(plate.dir);
  if (n.dot(adjacent) < n.dot(other)) return false;  // that end is the wall's bottom
  const double near = (adjacent - x).norm();
  // Along the plate, positive into the plate from its end.
  const Eigen::Vector2d into =
      plate.dir * (plate.dir.dot(plate.centroid - plate_end) >= 0.0 ? 1.0 : -1.0);
  const double along = into.dot(x - plate_end);
  if (along > tol_s) return false;
  const bool at_end = along >= -tol_s;
  const double pitch_y = pitch * std::max(std::abs(plate.dir.x()), 1e-3);
  const double near_columns = near * std::abs(w.dir.x()) / pitch_y;
  const double hole_columns = -along / pitch + near_columns;
  if (!at_end && !(hole_columns <= kMaxCornerHoleColumns) &&
      !wall_reaches_plate(plate, w, near_columns))
    return false;
  if (edge) *edge = x;
  return true;
}
bool wall_piece_in_gap(const Profile& pr, const Segment& a, const Segment& w, const Segment& b,
                       const SeamParams& p) {
  if (angle_between(a.dir, w.dir) < kWallMinAngleDeg * M_PI / 180.0) return false;
  if (w.length_mm() > p.max_face_mm) return false;
  const Eigen::Vector2d t = plus_y(plus_y(a.dir) + plus_y(b.dir)).normalized();
  const Eigen::Vector2d n = normal_to_sensor(t);
  const double tol_s = 2.0 * std::max(column_pitch_mm(pr, a), column_pitch_mm(pr, b));
  const double tol_h = 3.0 * p.noise_ref_mm;
  const double s_a = t.dot(a.end), s_b = t.dot(b.start);
  // The nearer plate's surface (n points to the sensor).
  const double top = std::max(n.dot(a.centroid), n.dot(b.centroid));
  for (int i = w.first; i <= w.last; ++i) {
    const Eigen::Vector2d q = pr.yz(i);
    const double si = t.dot(q);
    if (si < s_a - tol_s || si > s_b + tol_s) return false;
    // A line's end columns carry the neighbour's light too (the corner's
    // column holds the plate's stripe and the wall's): twice the tolerance.
    if (n.dot(q) > top + (i == w.first || i == w.last ? 2.0 : 1.0) * tol_h) return false;
  }
  return true;
}

// Butt: a lit wall on one plate (the wall's plate, its edge wall_edge) is
// lit down to where the laser's rays past the other plate's edge reach it,
// and seen down to where the camera's do: its deepest seen point lies on
// the ray past that edge from one of the two, the one that cuts it off
// higher. So the other plate's edge lies where the ray through the deepest
// point meets that plate's line, for the origin that puts it farther from
// the wall (the other origin's ray through the true edge reaches deeper).
// Returns how far the other plate's seen edge (other_edge) lies beyond that
// (mm along the plates t, positive away from the wall): positive where the
// wall's deep end went unseen (dim, or dropped by the extractor) or the wall
// ends at the plate's underside (a shallower deepest point puts the ray's
// edge nearer the wall; right frames +0.26 to +0.53 mm), plus the width of a
// dropout that took the other plate's first columns; negative where the
// rays put the edge beyond the seen one (the geometry does not hold: a
// reflection read as the wall); NaN when no ray meets the other plate
// between its origin and the wall.
double wall_ray_edge_mm(const SeamParams& p, const Eigen::Vector2d& t, const Segment& wall_plate,
                        const Segment& other, const Eigen::Vector2d& wall_edge,
                        const Eigen::Vector2d& other_edge, const Eigen::Vector2d& deepest) {
  const double away = t.dot(other.centroid - wall_plate.centroid) >= 0.0 ? 1.0 : -1.0;
  double s_pred = -std::numeric_limits<double>::infinity();
  for (const Eigen::Vector2d& origin : {p.laser_origin_yz_mm, p.camera_yz_mm}) {
    Eigen::Vector2d x;
    const Eigen::Vector2d ray = deepest - origin;
    if (!intersect(origin, ray, other.centroid, other.dir, &x)) continue;
    const double at = (x - origin).dot(ray) / ray.squaredNorm();
    if (!(at > 0.0 && at < 1.0)) continue;  // the ray passes the plate before the wall
    s_pred = std::max(s_pred, away * t.dot(x - wall_edge));
  }
  if (!std::isfinite(s_pred)) return std::numeric_limits<double>::quiet_NaN();
  return away * t.dot(other_edge - wall_edge) - s_pred;
}

// A plate's stripe FWHM (rows) by its seam-side end: the median over the
// kEndWidthPoints points before its end point (side +1: its end, -1: its
// start; the end column's own width holds a wall's smear); 0: too short.
constexpr int kEndWidthPoints = 8;
double median_width_px(const Profile& pr, const Segment& s, int side) {
  std::array<float, kEndWidthPoints> w{};
  const int k = side > 0 ? s.last : s.first;
  if (s.points() < kEndWidthPoints + 1) return 0.0;
  for (int j = 1; j <= kEndWidthPoints; ++j)
    w[static_cast<std::size_t>(j - 1)] = pr.width_px[static_cast<std::size_t>(k - side * j)];
  std::nth_element(w.begin(), w.begin() + kEndWidthPoints / 2, w.end());
  return w[kEndWidthPoints / 2];
}
// Butt: a lit wall steep in the image spreads each column's light over
// many rows at a low peak, and the extractor drops its deeper columns (a
// hard frame: the wall's profile points reach 0.6 mm below its plate, the
// rays past the other edge light it down to about 1.4 mm, its image too). Its
// light still lies along its course, straight in the image as in the laser
// plane. From the wall piece's deepest profile point it is followed in the
// image, column by column away from its plate and short of the other
// plate's end column: a column holds it where its light within
// kWallTraceRowsFwhm of the plates' FWHM of the course's row peaks at least
// the extractor's weakest contrast above the window's darker end
// (Profile::detect_peak) and the light's centre about that peak lies within
// kWallTraceOnLineFwhm of the FWHM of the course's row. The course is the
// least-squares line of row against column through the piece's points and
// the columns held so far; it must stay as steep (kWallTraceMinRowsPerColumn,
// the same way): a ghost or a reflection crossing the window runs along
// another. The trace stops at the first column that fails (a dropout's
// columns hold no light at all). The last column held, placed on the wall's
// line in the laser plane by the piece's points (their position along the
// line against their column: locally linear), is the wall's deepest seen
// point, no deeper than the image shows (the end column's light may reach
// half a column farther). nullopt: nothing held, or the image or the fits
// not known.
constexpr double kWallTraceRowsFwhm = 1.0;
constexpr double kWallTraceOnLineFwhm = 0.5;
constexpr double kWallTraceMinRowsPerColumn = 1.0;  // steep in the image: what the extractor drops
std::optional<Eigen::Vector2d> wall_traced_deepest(const Profile& pr, const Segment& wall,
                                                   int deepest, int stop_column, double fwhm_px) {
  const cv::Mat* img = pr.image;
  if (!img || img->empty() || (img->type() != CV_8UC1 && img->type() != CV_16UC1)) return {};
  if (!(pr.detect_peak > 0.0) || !(fwhm_px > 0.0) || wall.last - wall.first < 2) return {};
  // Row and position along the line against the column, least squares
  // (the row's fit also through the columns the trace holds).
  double n = 0.0, sc = 0.0, sr = 0.0, su = 0.0, scc = 0.0, scr = 0.0, scu = 0.0;
  const auto add = [&](double c, double r) {
    n += 1.0;
    sc += c;
    sr += r;
    scc += c * c;
    scr += c * r;
  };
  for (int i = wall.first; i <= wall.last; ++i) {
    const double c = pr.column[static_cast<std::size_t>(i)];
    const double u = wall.dir.dot(pr.yz(i) - wall.centroid);
    add(c, pr.row_px[static_cast<std::size_t>(i)]);
    su += u;
    scu += c * u;
  }
  const double var_wall = scc - sc * sc / n;
  if (!(var_wall > 0.0)) return {};
  const double u_per_col = (scu - sc * su / n) / var_wall, c_wall = sc / n, u_mean = su / n;
  const auto rows_per_col = [&] { return (scr - sc * sr / n) / (scc - sc * sc / n); };
  const double slope0 = rows_per_col();
  if (!(std::abs(slope0) >= kWallTraceMinRowsPerColumn)) return {};
  const auto at = [&](int r, int c) {
    return img->type() == CV_8UC1 ? static_cast<double>(img->at<std::uint8_t>(r, c))
                                  : static_cast<double>(img->at<std::uint16_t>(r, c));
  };
  const int c0 = static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(deepest)]));
  const int step = stop_column > c0 ? 1 : -1;
  const int half = static_cast<int>(std::ceil(kWallTraceRowsFwhm * fwhm_px));
  const int core = static_cast<int>(std::ceil(0.5 * fwhm_px));
  int held = c0;
  for (int c = c0 + step; step * (stop_column - c) >= 1; c += step) {
    if (c < 0 || c >= img->cols) break;
    const double slope = rows_per_col();
    // Still the wall's course: as steep, the same way.
    if (!(slope * slope0 > 0.0) || !(std::abs(slope) >= kWallTraceMinRowsPerColumn)) break;
    const double r_exact = sr / n + slope * (c - sc / n);
    const int r_line = static_cast<int>(std::lround(r_exact));
    const int lo = r_line - half, hi = r_line + half;
    if (lo < 1 || hi > img->rows - 2) break;
    // The wall's peak: the brightest row within half a FWHM of its course
    // that is a local maximum of the column. A ghost or spatter crossing the
    // window puts brighter light beside the course, with a dip between; the
    // wall's own light still peaks on it (where the two merge, the centre
    // test below stops the trace).
    int r_peak = -1;
    for (int r = std::max(lo, r_line - core); r <= std::min(hi, r_line + core); ++r)
      if (at(r, c) >= at(r - 1, c) && at(r, c) >= at(r + 1, c) &&
          (r_peak < 0 || at(r, c) > at(r_peak, c)))
        r_peak = r;
    if (r_peak < 0) {
      r_peak = lo;
      for (int r = lo; r <= hi; ++r)
        if (at(r, c) > at(r_peak, c)) r_peak = r;
    }
    const double bg = std::min(at(lo - 1, c), at(hi + 1, c));
    if (at(r_peak, c) - bg < pr.detect_peak) break;
    // The light's centre about its peak lies on the wall's course (a ghost
    // or a reflection crossing the window runs along another).
    double sum = 0.0, sum_r = 0.0;
    for (int r = std::max(lo, r_peak - core); r <= std::min(hi, r_peak + core); ++r) {
      const double v = std::max(0.0, at(r, c) - bg);
      sum += v;
      sum_r += v * r;
    }
    if (!(sum > 0.0) || std::abs(sum_r / sum - r_exact) > kWallTraceOnLineFwhm * fwhm_px) break;
    add(c, sum_r / sum);
    held = c;
  }
  if (held == c0) return {};
  return Eigen::Vector2d(wall.centroid + wall.dir * (u_mean + u_per_col * (held - c_wall)));
}

// image_wall_deepest's probes of one image column: its pixels (the pixel type
// decided once a column, not once a pixel), the probe's window and peak, and
// the light's centre about the peak. The light's sums are integers (exact as
// doubles in any order).
template <typename Pixel>
struct WallColumn {
  const Pixel* top;     // the column's pixel in row 0
  std::ptrdiff_t step;  // elements from a row to the next
  int operator()(int r) const { return top[r * step]; }
};
// Image column c (8- or 16-bit, one channel) as a WallColumn, handed to f
// (a generic callable: both pixel types give it the same result type).
template <class F>
auto in_wall_column(const cv::Mat& img, int c, const F& f) {
  const auto step = static_cast<std::ptrdiff_t>(img.step1());
  if (img.type() == CV_8UC1) return f(WallColumn<std::uint8_t>{img.ptr<std::uint8_t>(0) + c, step});
  return f(WallColumn<std::uint16_t>{img.ptr<std::uint16_t>(0) + c, step});
}
// Its fields are set by wall_window, then the peak (r_peak, v_peak), then
// wall_peak_stands (bg), in that order.
struct WallProbe {
  double r_exact, rows;  // the course's row; the rows a line of the FWHM spans
  int lo, hi, core;      // the window's rows; half the line's rows
  int peak_lo, peak_hi;  // the rows the peak is looked for in
  int r_peak, v_peak, bg;
};
// The rows a line of the plates' FWHM spans across it at `slope` rows per
// column, fwhm_px sqrt(1 + slope^2): the window's half (rounded up), and half
// of them (the rows about the course the peak is looked for in, and about
// the peak the centre's light).
struct WallSpan {
  double rows;
  int half, core;
};
WallSpan wall_span(double slope, double fwhm_px) {
  const double rows = fwhm_px * std::sqrt(1.0 + slope * slope);
  return {rows, static_cast<int>(std::ceil(rows)), static_cast<int>(std::ceil(0.5 * rows))};
}
// The window of the span's rows either side of the course's row r_exact, and
// the rows within its core of the course where the peak is looked for.
// False: the window leaves the image.
// std::lround(y) for |y| < 2^31 (halfway cases away from zero), without the
// library call (the slope search rounds 140 rows a call): y less its
// truncation is exact.
inline int round_half_away(double y) {
  int i = static_cast<int>(y);
  const double f = y - static_cast<double>(i);
  if (f >= 0.5) ++i;
  if (f <= -0.5) --i;
  return i;
}
[[gnu::always_inline]] inline bool wall_window(double r_exact, const WallSpan& span, int image_rows,
                                               WallProbe* pb) {
  pb->r_exact = r_exact;
  pb->rows = span.rows;
  pb->core = span.core;
  // (A row beyond int's range leaves any image: lround's value there is
  // not needed.)
  if (!(std::abs(r_exact) < 1e9)) return false;
  const int r_line = round_half_away(r_exact);
  pb->lo = r_line - span.half;
  pb->hi = r_line + span.half;
  if (pb->lo < 1 || pb->hi > image_rows - 2) return false;
  pb->peak_lo = std::max(pb->lo, r_line - pb->core);
  pb->peak_hi = std::min(pb->hi, r_line + pb->core);
  return true;
}
// The window's first brightest local maximum (a row brighter than the best
// so far is tested against its neighbours only then), row by row.
template <typename Pixel>
void wall_first_peak(const WallColumn<Pixel>& px, WallProbe* pb) {
  int r_peak = -1, v_peak = 0;
  int prev = px(pb->peak_lo - 1), v = px(pb->peak_lo);
  for (int r = pb->peak_lo; r <= pb->peak_hi; ++r) {
    const int next = px(r + 1);
    if ((r_peak < 0 || v > v_peak) && v >= prev && v >= next) {
      r_peak = r;
      v_peak = v;
    }
    prev = v;
    v = next;
  }
  pb->r_peak = r_peak;
  pb->v_peak = v_peak;
}
// The same peak for many windows of one column (the slope search's): each of
// the column's rows first..first + n - 1 keyed by its light and then the
// earlier row (-1: no local maximum), and the keys' maximum per block of
// kWallPeakBlock rows; a window's peak is its rows' greatest key.
constexpr int kWallPeakRows = 512;  // the most rows a column's windows span together
constexpr int kWallPeakBlock = 8;
constexpr int kWallPeakRowBits = 10;  // a row's place in the key: 2^10 > kWallPeakRows
struct WallPeakTable {
  std::array<int, kWallPeakRows> key;
  std::array<int, kWallPeakRows / kWallPeakBlock> block;
  int first = 0, n = 0;
  template <typename Pixel>
  void build(const WallColumn<Pixel>& px, int first_row, int last_row) {
    first = first_row;
    n = last_row - first_row + 1;
    int prev = px(first - 1), v = px(first);
    for (int i = 0; i < n; ++i) {
      const int next = px(first + i + 1);
      key[static_cast<std::size_t>(i)] =
          v >= prev && v >= next ? (v << kWallPeakRowBits) | ((1 << kWallPeakRowBits) - 1 - i) : -1;
      prev = v;
      v = next;
    }
    for (int b = 0; b * kWallPeakBlock < n; ++b) {
      int m = -1;
      for (int i = b * kWallPeakBlock; i < std::min(n, (b + 1) * kWallPeakBlock); ++i)
        m = std::max(m, key[static_cast<std::size_t>(i)]);
      block[static_cast<std::size_t>(b)] = m;
    }
  }
  [[gnu::always_inline]] void peak(WallProbe* pb) const {
    const int i0 = pb->peak_lo - first, i1 = pb->peak_hi - first;
    int m = -1, i = i0;
    const int b0 = (i0 + kWallPeakBlock - 1) / kWallPeakBlock, b1 = (i1 + 1) / kWallPeakBlock;
    if (b0 < b1) {
      for (; i < b0 * kWallPeakBlock; ++i) m = std::max(m, key[static_cast<std::size_t>(i)]);
      for (int b = b0; b < b1; ++b) m = std::max(m, block[static_cast<std::size_t>(b)]);
      i = b1 * kWallPeakBlock;
    }
    for (; i <= i1; ++i) m = std::max(m, key[static_cast<std::size_t>(i)]);
    pb->r_peak =
        m < 0 ? -1 : first + ((1 << kWallPeakRowBits) - 1 - (m & ((1 << kWallPeakRowBits) - 1)));
    pb->v_peak = m < 0 ? 0 : m >> kWallPeakRowBits;
  }
};
// The window's darker end (bg); false where no peak was found or it stands
// less than the extractor's weakest contrast (detect_peak) above bg.
template <typename Pixel>
[[gnu::always_inline]] inline bool wall_peak_stands(const WallColumn<Pixel>& px, double detect_peak,
                                                    WallProbe* pb) {
  if (pb->r_peak < 0) return false;
  pb->bg = std::min(px(pb->lo - 1), px(pb->hi + 1));
  return !(static_cast<double>(pb->v_peak - pb->bg) < detect_peak);
}
// The light's centre about the probe's peak (its rows within half the line's
// rows of the peak, above bg): *centre, where it lies within half the line's
// rows of the course.
template <typename Pixel>
bool wall_centre_at(const WallColumn<Pixel>& px, const WallProbe& pb, double* centre) {
  std::int64_t sum_i = 0, sum_r_i = 0;
  const int a = std::max(pb.lo, pb.r_peak - pb.core), b = std::min(pb.hi, pb.r_peak + pb.core);
  for (int r = a; r <= b; ++r) {
    const int v = std::max(0, px(r) - pb.bg);
    sum_i += v;
    sum_r_i += static_cast<std::int64_t>(v) * r;
  }
  const double sum = static_cast<double>(sum_i), sum_r = static_cast<double>(sum_r_i);
  if (!(sum > 0.0) || std::abs(sum_r / sum - pb.r_exact) > 0.5 * pb.rows) return false;
  *centre = sum_r / sum;
  return true;
}

// Butt: a lit gap wall that left the profile no line. Steep in the image, its
// columns' light spreads over many rows at a low peak; the extractor's
// continuity path takes a few of them and drops them as short isolated runs,
// and where the wall reaches the ROI's edge rows the cut columns hide the rest
// (hard frames refused for the dropout room: no wall piece in 45 of 69). The
// wall still starts at its plate's top edge and runs deeper, straight in the
// image as in the laser plane. From the plate's seam-side end column (side
// +1: its end, -1: its start) towards the other plate's (stop_column,
// exclusive), the slope (kImageWallMinRowsPerColumn ..
// kImageWallMaxRowsPerColumn rows per column, deeper) whose straight path
// holds all of the first kImageWallSearchColumns columns (the most light
// among those) is followed as wall_traced_deepest follows a wall piece (its
// course refitted through the plate's end point and the columns held, as
// steep, the same way; the first column that fails ends it: a dropout's
// columns hold no light), each column's light measured over the rows a line
// of the plates' FWHM (fwhm_px, across it) spans at that slope: fwhm_px
// sqrt(1 + slope^2). At least kImageWallMinColumns columns must hold it, and
// the columns, triangulated (Profile::table), must lie on one line that is a
// gap wall: >= kWallMinAngleDeg off the plate, meeting the plate's line
// within two columns of its end, in the gap (short of the other plate's end,
// behind the nearer plate's surface within 3 noise_ref). Returns the wall's
// deepest held point on that line (laser plane, mm); nullopt where none
// holds or the image, the table or the contrast is not known.
constexpr double kImageWallMinRowsPerColumn = 1.5;  // the steep-face pass's flattest
constexpr double kImageWallMaxRowsPerColumn = 10.0;
constexpr double kImageWallSlopeStep = 0.25;
constexpr int kImageWallSearchColumns = 4;
constexpr int kImageWallMinColumns = 4;
std::optional<Eigen::Vector2d> image_wall_deepest(const Profile& pr, const Segment& plate, int side,
                                                  const Segment& other, int stop_column,
                                                  double fwhm_px, const Eigen::Vector2d& n_yz,
                                                  const SeamParams& p) {
  const cv::Mat* img = pr.image;
  const TriangulationTable* table = pr.table;
  if (!img || !table || img->empty() || (img->type() != CV_8UC1 && img->type() != CV_16UC1))
    return {};
  if (!(pr.detect_peak > 0.0) || !(fwhm_px > 0.0)) return {};
  const int e = side > 0 ? plate.last : plate.first;
  const int c_e = static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(e)]));
  const double r_e = pr.row_px[static_cast<std::size_t>(e)];
  const int step = stop_column > c_e ? 1 : -1;
  if (step * (stop_column - c_e) <= kImageWallMinColumns) return {};
  const auto yz_at = [&](double c, double r, Eigen::Vector2d* q) {
    Eigen::Vector3d x;
    if (!table->lookup(static_cast<int>(std::lround(c)), r, &x)) return false;
    *q = Eigen::Vector2d(x.y(), x.z());
    return true;
  };
  // Which way the rows go deeper (away from the sensor) in this column.
  Eigen::Vector2d q0, q1;
  if (!yz_at(c_e, r_e, &q0) || !yz_at(c_e, r_e + 4.0, &q1)) return {};
  const double deeper = n_yz.dot(q1) < n_yz.dot(q0) ? 1.0 : -1.0;
  // Column c's light on a course through row r_exact at `slope` rows per
  // column: its centre (the light about the brightest local maximum within
  // half the line's rows of the course, above the darker end of the rows it
  // spans) within half those rows of the course; light: its peak. In two
  // parts: the peak above the darker end, then the centre (wall_centre_at),
  // which the slope search needs only for a slope that could win.
  const auto in_column = [&](int c, const auto& f) { return in_wall_column(*img, c, f); };
  const auto peak_at = [&](int c, double r_exact, double slope, WallProbe* pb) {
    if (c < 0 || c >= img->cols || !wall_window(r_exact, wall_span(slope, fwhm_px), img->rows, pb))
      return false;
    return in_column(c, [&](const auto& px) {
      wall_first_peak(px, pb);
      return wall_peak_stands(px, pr.detect_peak, pb);
    });
  };
  const auto centre_at = [&](int c, const WallProbe& pb, double* centre) {
    return in_column(c, [&](const auto& px) { return wall_centre_at(px, pb, centre); });
  };
  // The slope search over the first columns, column by column: a slope
  // stays while its path's peaks hold every column so far (one that fails a
  // column cannot be followed); each column's peaks from one WallPeakTable
  // over the rows its slopes' windows span. Of the slopes whose peaks hold
  // all the columns, the first with the most light whose centres hold them
  // too is followed: the slope with the most light among those whose path
  // holds all the columns, the first on a tie.
  // 35 slopes: (kImageWallMaxRowsPerColumn - kImageWallMinRowsPerColumn) / step + 1.
  constexpr int kMaxSlopes = 40;
  std::array<double, kMaxSlopes> slopes;
  int n_slopes = 0;
  for (double s = kImageWallMinRowsPerColumn;
       s <= kImageWallMaxRowsPerColumn + 1e-9 && n_slopes < kMaxSlopes; s += kImageWallSlopeStep)
    slopes[static_cast<std::size_t>(n_slopes++)] = s;
  std::array<WallSpan, kMaxSlopes> spans;
  for (int j = 0; j < n_slopes; ++j)
    spans[static_cast<std::size_t>(j)] = wall_span(slopes[static_cast<std::size_t>(j)], fwhm_px);
  std::array<std::array<WallProbe, kImageWallSearchColumns>, kMaxSlopes> probes;
  std::array<double, kMaxSlopes> light;
  std::array<bool, kMaxSlopes> alive;
  light.fill(0.0);
  alive.fill(true);
  WallPeakTable peaks;
  for (int k = 1; k <= kImageWallSearchColumns; ++k) {
    const int c = c_e + step * k;
    const auto kk = static_cast<std::size_t>(k - 1);
    int first = img->rows, last = -1;
    for (int j = 0; j < n_slopes; ++j) {
      const auto jj = static_cast<std::size_t>(j);
      if (!alive[jj]) continue;
      const double s = slopes[jj];
      WallProbe& pb = probes[jj][kk];
      alive[jj] =
          c >= 0 && c < img->cols && wall_window(r_e + deeper * s * k, spans[jj], img->rows, &pb);
      if (!alive[jj]) continue;
      first = std::min(first, pb.peak_lo);
      last = std::max(last, pb.peak_hi);
    }
    if (last < first) break;
    in_column(c, [&](const auto& px) {
      // More rows than the table holds (a frame taller than the sensor's
      // with a wide line): each window's rows read one by one, the same peak.
      const bool by_table = last - first + 1 <= kWallPeakRows;
      if (by_table) peaks.build(px, first, last);
      for (int j = 0; j < n_slopes; ++j) {
        const auto jj = static_cast<std::size_t>(j);
        if (!alive[jj]) continue;
        WallProbe& pb = probes[jj][kk];
        if (by_table)
          peaks.peak(&pb);
        else
          wall_first_peak(px, &pb);
        alive[jj] = wall_peak_stands(px, pr.detect_peak, &pb);
        if (alive[jj]) light[jj] += static_cast<double>(pb.v_peak - pb.bg);
      }
      return 0;
    });
  }
  // Tested in that order (the most light first, then the earlier slope):
  // the first whose centres hold.
  std::array<int, kMaxSlopes> order;
  int n_order = 0;
  for (int j = 0; j < n_slopes; ++j)
    if (alive[static_cast<std::size_t>(j)]) order[static_cast<std::size_t>(n_order++)] = j;
  std::sort(order.begin(), order.begin() + n_order, [&](int x, int y) {
    const double lx = light[static_cast<std::size_t>(x)], ly = light[static_cast<std::size_t>(y)];
    return lx > ly || (lx == ly && x < y);
  });
  double best_slope = 0.0;
  bool found = false;
  for (int o = 0; o < n_order && !found; ++o) {
    const auto jj = static_cast<std::size_t>(order[static_cast<std::size_t>(o)]);
    found = true;
    for (int k = 1; k <= kImageWallSearchColumns && found; ++k) {
      double centre = 0.0;
      found = centre_at(c_e + step * k, probes[jj][static_cast<std::size_t>(k - 1)], &centre);
    }
    if (found) best_slope = deeper * slopes[jj];
  }
  if (!found) return {};
  // Follow it: the course is the least-squares line of row against the
  // columns crossed (k) through the plate's end point and the columns held.
  double n = 1.0, sk = 0.0, sr = r_e, skk = 0.0, skr = 0.0;
  constexpr int kMaxWallColumns = 128;
  std::array<Eigen::Vector2d, kMaxWallColumns> pts;
  int n_pts = 0;
  for (int k = 1; step * (stop_column - (c_e + step * k)) >= 1 && n_pts < kMaxWallColumns; ++k) {
    const double var = skk - sk * sk / n;
    const double slope = n >= 3.0 && var > 0.0 ? (skr - sk * sr / n) / var : best_slope;
    // Still the wall's course: as steep, the same way.
    if (!(slope * best_slope > 0.0) || !(std::abs(slope) >= kWallTraceMinRowsPerColumn)) break;
    const double r_exact = sr / n + slope * (k - sk / n);
    double centre = 0.0;
    const int c = c_e + step * k;
    WallProbe pb;
    if (!peak_at(c, r_exact, slope, &pb) || !centre_at(c, pb, &centre)) break;
    Eigen::Vector2d q;
    if (!yz_at(c, centre, &q)) break;
    pts[static_cast<std::size_t>(n_pts++)] = q;
    n += 1.0;
    sk += k;
    sr += centre;
    skk += double(k) * k;
    skr += k * centre;
  }
  if (n_pts < kImageWallMinColumns) return {};
  // The held columns' line in the laser plane (total least squares).
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (int i = 0; i < n_pts; ++i) m += pts[static_cast<std::size_t>(i)];
  m /= n_pts;
  double syy = 0.0, szz = 0.0, syz = 0.0;
  for (int i = 0; i < n_pts; ++i) {
    const Eigen::Vector2d d = pts[static_cast<std::size_t>(i)] - m;
    syy += d.x() * d.x();
    szz += d.y() * d.y();
    syz += d.x() * d.y();
  }
  const double theta = 0.5 * std::atan2(2.0 * syz, syy - szz);
  const Eigen::Vector2d dir(std::cos(theta), std::sin(theta));
  if (angle_between(dir, plate.dir) < kWallMinAngleDeg * M_PI / 180.0) return {};
  // It meets the plate's line within two columns of the plate's end.
  const double pitch = column_pitch_mm(pr, plate);
  Eigen::Vector2d x;
  if (!(pitch > 0.0) || !intersect(m, dir, plate.centroid, plate.dir, &x)) return {};
  const Eigen::Vector2d& plate_end = side > 0 ? plate.end : plate.start;
  if ((x - plate_end).norm() > 2.0 * pitch) return {};
  // In the gap: behind the nearer plate's surface, short of the other
  // plate's end along the plates.
  const Eigen::Vector2d t = plus_y(plus_y(plate.dir) + plus_y(other.dir)).normalized();
  const double top = std::max(n_yz.dot(plate.centroid), n_yz.dot(other.centroid));
  const double tol_h = 3.0 * p.noise_ref_mm;
  const Eigen::Vector2d& other_end = side > 0 ? other.start : other.end;
  const double towards = t.dot(other_end - plate_end) >= 0.0 ? 1.0 : -1.0;
  int deepest = 0;
  for (int i = 0; i < n_pts; ++i) {
    const Eigen::Vector2d& q = pts[static_cast<std::size_t>(i)];
    if (n_yz.dot(q) > top + tol_h) return {};
    if (towards * t.dot(q - other_end) > 2.0 * pitch) return {};
    if (n_yz.dot(q) < n_yz.dot(pts[static_cast<std::size_t>(deepest)])) deepest = i;
  }
  return Eigen::Vector2d(m + dir * dir.dot(pts[static_cast<std::size_t>(deepest)] - m));
}

// Butt: a lit wall piece's course read again in the image where its trace
// (wall_traced_deepest) leaves room for a dropout. A line of FWHM w crossing
// a column at s rows per column spreads its light over w sqrt(1 + s^2) rows
// (wall_span: 2.2 w at 2 rows per column), a shiny wall's clipped at full
// scale over many of them. The trace's window and its centre's tolerance,
// the plates' FWHM, lose the course where the light runs on: the trace
// stops short and the rays through its end leave the other plate's first
// columns as room for a dropout (ButtTilt hard: right answers refused with
// 0.07-0.4 mm of room). From the piece's deepest point towards the other
// plate's end column (stop_column, exclusive; away from the wall's plate,
// whose end column is plate_column) the course (row against column, least
// squares through the piece's points and the columns held) is followed as
// image_wall_deepest follows a wall: each column's peak within half the
// line's rows of the course standing the extractor's weakest contrast above
// the window's darker end, its light's centre within half those rows of the
// course, the course as steep the same way; the first column that fails
// ends it (a dropout's columns hold no light). Each held column's centre,
// triangulated (Profile::table), must lie on the piece's line in the laser
// plane within kWallRereadOffLineColumns column pitches: a face is straight
// there, and a ghost or spatter crossing the window lies off it. Returns the
// last held column's point on the piece's line; nullopt: no column held
// beyond the piece, or the image, the table or the contrast is not known.
constexpr double kWallRereadOffLineColumns = 2.0;
std::optional<Eigen::Vector2d> wall_reread_deepest(const Profile& pr, const Segment& wall,
                                                   int deepest, int plate_column, int stop_column,
                                                   double fwhm_px, double pitch_mm) {
  const cv::Mat* img = pr.image;
  const TriangulationTable* table = pr.table;
  if (!img || !table || img->empty() || (img->type() != CV_8UC1 && img->type() != CV_16UC1))
    return {};
  if (!(pr.detect_peak > 0.0) || !(fwhm_px > 0.0) || !(pitch_mm > 0.0) ||
      wall.last - wall.first < 2)
    return {};
  double n = 0.0, sc = 0.0, sr = 0.0, scc = 0.0, scr = 0.0;
  const auto add = [&](double c, double r) {
    n += 1.0;
    sc += c;
    sr += r;
    scc += c * c;
    scr += c * r;
  };
  for (int i = wall.first; i <= wall.last; ++i)
    add(pr.column[static_cast<std::size_t>(i)], pr.row_px[static_cast<std::size_t>(i)]);
  const auto rows_per_col = [&] {
    const double var = scc - sc * sc / n;
    return var > 0.0 ? (scr - sc * sr / n) / var : 0.0;
  };
  const double slope0 = rows_per_col();
  if (!(std::abs(slope0) >= kWallTraceMinRowsPerColumn)) return {};
  const auto in_column = [&](int c, const auto& f) { return in_wall_column(*img, c, f); };
  const int c0 = static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(deepest)]));
  const int step = stop_column > c0 ? 1 : -1;
  // Away from the wall's plate (its end column plate_column) only.
  if ((stop_column > plate_column ? 1 : -1) != step) return {};
  std::optional<Eigen::Vector2d> held;
  for (int c = c0 + step; step * (stop_column - c) >= 1; c += step) {
    if (c < 0 || c >= img->cols) break;
    const double slope = rows_per_col();
    if (!(slope * slope0 > 0.0) || !(std::abs(slope) >= kWallTraceMinRowsPerColumn)) break;
    const double r_exact = sr / n + slope * (c - sc / n);
    WallProbe pb;
    if (!wall_window(r_exact, wall_span(slope, fwhm_px), img->rows, &pb)) break;
    double centre = 0.0;
    const bool lit = in_column(c, [&](const auto& px) {
      wall_first_peak(px, &pb);
      return wall_peak_stands(px, pr.detect_peak, &pb) && wall_centre_at(px, pb, &centre);
    });
    if (!lit) break;
    Eigen::Vector3d x;
    if (!table->lookup(c, centre, &x)) break;
    const Eigen::Vector2d q(x.y(), x.z());
    const Eigen::Vector2d off = q - wall.centroid;
    if (std::abs(off.dot(Eigen::Vector2d(-wall.dir.y(), wall.dir.x()))) >
        kWallRereadOffLineColumns * pitch_mm)
      break;
    add(c, centre);
    held = Eigen::Vector2d(wall.centroid + wall.dir * wall.dir.dot(off));
  }
  return held;
}

// Butt: how strongly a plate's own stripe runs on into image column c: the
// plate's course in the image (least-squares row against column through its
// kPlateCoursePoints seam-side profile points; side +1: its end, -1: its
// start) gives the row; the light within kWallTraceRowsFwhm of the plates'
// FWHM of that row, its peak over the window's darker end, in units of the
// extractor's weakest contrast (Profile::detect_peak), where the light's
// centre about that peak lies within kWallTraceOnLineFwhm of the FWHM of the
// course's row and the column darkens between it and the point's row
// (point_row) to kPlateLightValley of its peak (else 0: light of another
// course, or a steep wall's spread over the rows). *row: the course's row.
// 0 also where the image, the contrast or the FWHM is not known.
constexpr int kPlateCoursePoints = 16;
constexpr double kPlateLightEndColumns = 2.0;
constexpr double kPlateLightValley = 0.5;  // the dip between the two, of the plate light's peak
double plate_light_contrast(const Profile& pr, const Segment& plate, int side, int c,
                            double point_row, double fwhm_px, double* row) {
  const cv::Mat* img = pr.image;
  if (!img || img->empty() || (img->type() != CV_8UC1 && img->type() != CV_16UC1)) return 0.0;
  if (!(pr.detect_peak > 0.0) || !(fwhm_px > 0.0) || c < 0 || c >= img->cols) return 0.0;
  const int n_pts = std::min(kPlateCoursePoints, plate.last - plate.first + 1);
  if (n_pts < 3) return 0.0;
  double n = 0.0, sc = 0.0, sr = 0.0, scc = 0.0, scr = 0.0;
  for (int j = 0; j < n_pts; ++j) {
    const auto i = static_cast<std::size_t>(side > 0 ? plate.last - j : plate.first + j);
    const double ci = pr.column[i], ri = pr.row_px[i];
    n += 1.0;
    sc += ci;
    sr += ri;
    scc += ci * ci;
    scr += ci * ri;
  }
  const double var = scc - sc * sc / n;
  if (!(var > 0.0)) return 0.0;
  const double r_exact = sr / n + (scr - sc * sr / n) / var * (c - sc / n);
  *row = r_exact;
  const int r_line = static_cast<int>(std::lround(r_exact));
  const int half = static_cast<int>(std::ceil(kWallTraceRowsFwhm * fwhm_px));
  const int core = static_cast<int>(std::ceil(0.5 * fwhm_px));
  const int lo = r_line - half, hi = r_line + half;
  if (lo < 1 || hi > img->rows - 2) return 0.0;
  const auto at = [&](int r) {
    return img->type() == CV_8UC1 ? static_cast<double>(img->at<std::uint8_t>(r, c))
                                  : static_cast<double>(img->at<std::uint16_t>(r, c));
  };
  int r_peak = lo;
  for (int r = lo; r <= hi; ++r)
    if (at(r) > at(r_peak)) r_peak = r;
  const double bg = std::min(at(lo - 1), at(hi + 1));
  double sum = 0.0, sum_r = 0.0;
  for (int r = std::max(lo, r_peak - core); r <= std::min(hi, r_peak + core); ++r) {
    const double v = std::max(0.0, at(r) - bg);
    sum += v;
    sum_r += v * r;
  }
  if (!(sum > 0.0) || std::abs(sum_r / sum - r_exact) > kWallTraceOnLineFwhm * fwhm_px) return 0.0;
  // Apart from the point's light: the column darkens between the two
  // (a steep wall's light runs on over the rows from its top down).
  const int r_point = static_cast<int>(std::lround(point_row));
  const int dir = r_point > r_peak ? 1 : -1;
  double valley = at(r_peak);
  for (int r = r_peak + dir; dir * (r_point - r) > 0; r += dir) valley = std::min(valley, at(r));
  if (valley - bg > kPlateLightValley * (at(r_peak) - bg)) return 0.0;
  return (at(r_peak) - bg) / pr.detect_peak;
}

// Butt: a hole without a step whose side face the tilt would light and
// show. Once the plates' normal is tilted, the laser lights one of a gap's
// two side faces and the camera, beside the laser's origin, sees that one:
// the fan's light on it lies in the gap's own image columns (the face seen
// through the opening). A Lambertian face takes the light at the ray's
// angle theta from the plates' normal, about tan(theta) of the plate's: from
// kUnlitHoleMinDeg on, every diffuse wall of the sweep (butt-tilt clean and
// noisy, seeds 20-45, frames 0-71) lit its stretch's columns 33-135 image
// units over their mean (the detection contrast: 25.5), below 8 deg some
// did not (20-24). A dropout blackens whole columns, the face's light with
// its plate's. A stretch whose columns hold no light at the detection
// contrast under such a tilt lost its wall to a dropout (kUnlitHoleLitColumns
// may: a plate's partly covered end column left out of its line), and the
// seam may lie anywhere in it: the dropout-room gate weighs it
// (SeamFeatures::unlit_hole; a 0.28 mm dropout on a plate read as the gap,
// the real gap of 0.03 mm elsewhere: 3.3 mm off at q 0.82, AccuracyRandom
// butt-tilt hard seed 20 frame 68).
constexpr double kUnlitHoleMinDeg = 10.0;
constexpr int kUnlitHoleLitColumns = 1;
// The angle (rad) from the plates' normal (n, towards the sensor; t along
// them) of the rays from the laser's origin and the camera to the top of
// the gap face both light and see (the smaller of the two; the better face
// of the two, the one at lo facing +t, at hi facing -t); <= 0: neither face
// is both lit and seen.
double lit_face_angle(const SeamParams& p, const Eigen::Vector2d& t, const Eigen::Vector2d& n,
                      const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) {
  double best = -M_PI;
  for (int face = 0; face < 2; ++face) {
    const Eigen::Vector2d& top = face == 0 ? lo : hi;
    double worst = M_PI;
    for (const Eigen::Vector2d& origin : {p.laser_origin_yz_mm, p.camera_yz_mm}) {
      const double open_side = (face == 0 ? 1.0 : -1.0) * t.dot(origin - top);
      worst = std::min(worst, std::atan2(open_side, n.dot(origin - top)));
    }
    best = std::max(best, worst);
  }
  return best;
}
// The image columns strictly between profile points i and j, and how many
// of them hold light at the detection contrast (the brightest pixel over
// the column's mean by Profile::detect_peak: a dark column's noise stays
// far below it). Columns -1: the image or the contrast is not known.
struct LitColumns {
  int columns = -1, lit = 0;
};
LitColumns lit_columns_between(const Profile& pr, int i, int j) {
  LitColumns out;
  const cv::Mat* img = pr.image;
  if (!img || img->empty() || (img->type() != CV_8UC1 && img->type() != CV_16UC1)) return out;
  if (!(pr.detect_peak > 0.0) || img->rows < 1) return out;
  const int ci = static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(i)]));
  const int cj = static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(j)]));
  const int lo = std::max(0, std::min(ci, cj) + 1),
            hi = std::min(img->cols - 1, std::max(ci, cj) - 1);
  out.columns = 0;
  const bool u8 = img->type() == CV_8UC1;
  for (int c = lo; c <= hi; ++c) {
    double sum = 0.0;
    int top = 0;
    for (int r = 0; r < img->rows; ++r) {
      const int v = u8 ? img->ptr<std::uint8_t>(r)[c] : img->ptr<std::uint16_t>(r)[c];
      sum += v;
      top = std::max(top, v);
    }
    ++out.columns;
    if (top - sum / img->rows >= pr.detect_peak) ++out.lit;
  }
  return out;
}

// Butt, a junction without a lit wall: light in every image column
// from one plate's last point to the other's first, some of it between the
// two edges along the plates. A gap's columns hold its lit wall (or are
// dark); a wall of a few points, too short to be read as one, and the lower
// plate's own light with other light over it (a reflection, the bright step
// face beside it: its centre pulled off the plate's line, the plate's first
// columns then read off its line and its edge placed past them) fill those
// columns alike, that light no deeper beyond the lower plate's line than
// the step's height (the plate's light with other light over it is pulled
// by at most the step; a wall seen through a gap runs on down into it). The
// lower plate may then reach the upper plate's edge: the frame cannot tell
// gap 0 from the gap read (pure steps read with a 0.21 and a 0.20 mm gap,
// 0.10-0.11 mm off at q 0.85 and 0.63). Returns that gap (mm) for
// SeamFeatures::hidden_gap_mm, 0 where a column between is lost, fewer
// than kLitStretchMinPoints lie between the edges, or one lies deeper.
constexpr int kLitStretchMinPoints = 2;
double lit_stretch_gap_mm(const Profile& pr, const Segment& a, const Segment& b,
                          const Eigen::Vector2d& edge_a, const Eigen::Vector2d& edge_b,
                          const Eigen::Vector2d& t, const Eigen::Vector2d& n) {
  const double s_a = t.dot(edge_a), s_b = t.dot(edge_b);
  // n points towards the sensor: the lower plate lies on its negative side.
  const double step = std::abs(n.dot(a.centroid - b.centroid));
  const Segment& lower = n.dot(a.centroid - b.centroid) > 0.0 ? b : a;
  const double pitch = std::max(column_pitch_mm(pr, a), column_pitch_mm(pr, b));
  // A gap of a column or less is a partly covered end column's.
  if (!(pitch > 0.0) || s_b - s_a < 2.0 * pitch) return 0.0;
  int between = 0, i0 = -1, i1 = -1;
  for (int i = std::max(0, a.first); i <= std::min(pr.count - 1, b.last); ++i) {
    const double si = t.dot(pr.yz(i));
    if (si <= s_a || si >= s_b) continue;
    if (n.dot(lower.project(pr.yz(i)) - pr.yz(i)) > step) return 0.0;  // deeper: a wall's
    if (i0 < 0) i0 = i;
    i1 = i;
    ++between;
  }
  if (between < kLitStretchMinPoints || i0 < 1 || i1 + 1 >= pr.count) return 0.0;
  // Every column lit from the point before the first to the one after the last.
  for (int i = i0; i <= i1 + 1; ++i)
    if (std::abs(pr.column[static_cast<std::size_t>(i)] -
                 pr.column[static_cast<std::size_t>(i - 1)]) > 1.5f)
      return 0.0;
  return s_b - s_a;
}

// Butt: how much of the seam's dark stretch (dark, mm) a dropout may take
// beside the gap. A lit wall's edge is seen (wall_meets); the other edge
// lies between where the rays past it reach the wall's deepest seen point
// and where that plate's light begins (wall_ray_edge_mm): a dropout can
// hide only that stretch. Without a wall, or where the wall's rays put the
// other edge beyond the seen one by more than kWallRayTolColumns (the
// geometry does not hold: a reflection read as the wall), the whole stretch.
constexpr double kWallRayTolColumns = 2.0;
// Whether a lit wall's rays give the room (else the whole stretch).
bool wall_bounds_room(const SeamFeatures& f, double pitch) {
  const double r = f.wall_ray_edge_mm;
  return std::isfinite(r) && r >= -kWallRayTolColumns * pitch;
}
double dropout_room_mm(const SeamFeatures& f, double dark, double pitch) {
  if (!wall_bounds_room(f, pitch)) return dark;
  return std::clamp(f.wall_ray_edge_mm, 0.0, dark);
}

// Butt / lap: the plate pairs, neighbours, and also across lines between
// them: for lap one lit step face seen as its own line (steeper than the
// plates by more than parallel_tol and shorter than max_face_mm), for butt
// a lit gap wall (wall_piece_in_gap, wall_meets).
template <typename F>
void for_each_plate_pair(const Profile& pr, const SegmentList& sl, const SeamParams& p, F&& f) {
  const double parallel_tol = p.parallel_tol_deg * M_PI / 180.0;
  const int max_between = p.joint == JointType::kLap ? 1 : kMaxWallPieces;
  int recent[kMaxWallPieces + 1];  // the last usable segments, newest first
  int n_recent = 0;
  for (int i = 0; i < sl.count; ++i) {
    const Segment& s = sl.seg[static_cast<std::size_t>(i)];
    if (!usable(s, p)) continue;
    if (n_recent > 0) f(recent[0], i);
    for (int k = 1; k <= max_between && k < n_recent; ++k) {
      const int ai = recent[k];
      const Segment& a = sl.seg[static_cast<std::size_t>(ai)];
      if (angle_between(a.dir, s.dir) > parallel_tol) continue;
      bool across = true, meets = false;
      for (int m = 0; m < k && across; ++m) {
        const Segment& face = sl.seg[static_cast<std::size_t>(recent[m])];
        across = angle_between(a.dir, face.dir) > parallel_tol && face.length_mm() <= p.max_face_mm;
        if (p.joint == JointType::kButt) {
          across = across && wall_piece_in_gap(pr, a, face, s, p);
          meets = meets || wall_meets(pr, a, face, a.end) || wall_meets(pr, s, face, s.start);
        }
      }
      if (across && (p.joint == JointType::kLap || meets)) f(ai, i);
      break;  // only the nearest plate before the wall
    }
    for (int k = std::min(n_recent, kMaxWallPieces); k > 0; --k) recent[k] = recent[k - 1];
    recent[0] = i;
    n_recent = std::min(n_recent + 1, kMaxWallPieces + 1);
  }
}

// Butt: two parallel plate pieces with only other lines between them that
// for_each_plate_pair does not pair (lines that are not a lit gap wall:
// spatter or a ghost reflection in the gap or beside it, a dropout's stray
// points): such lines are not plates, and the plates still meet across
// them. i and the first parallel usable piece after it pair, with 1 to
// kMaxAcrossLines lines between; what those lines' points show is judged
// like any other point in the gap (max_gap_clutter_points), the pair
// competes like any other junction. Pairs for_each_plate_pair forms are
// left out (a pair formed twice would be its own runner-up).
constexpr int kMaxAcrossLines = 8;
// Each usable piece i with the first usable piece j after it that is
// parallel to it (within parallel_tol_deg), where 1 to max_between usable
// lines lie between the two: f(i, j).
template <typename F>
void for_each_parallel_across(const SegmentList& sl, const SeamParams& p, int max_between, F&& f) {
  const double parallel_tol = p.parallel_tol_deg * kDegToRad;
  for (int i = 0; i < sl.count; ++i) {
    const Segment& a = sl.seg[static_cast<std::size_t>(i)];
    if (!usable(a, p)) continue;
    int between = 0;
    for (int j = i + 1; j < sl.count; ++j) {
      const Segment& b = sl.seg[static_cast<std::size_t>(j)];
      if (!usable(b, p)) continue;
      if (angle_between(a.dir, b.dir) <= parallel_tol) {
        if (between > 0) f(i, j);
        break;
      }
      if (++between > max_between) break;
    }
  }
}
template <typename F>
void for_each_pair_across_clutter(const Profile& pr, const SegmentList& sl, const SeamParams& p,
                                  F&& f) {
  std::array<std::pair<int, int>, 2 * kMaxSegments> formed{};
  int n_formed = 0;
  for_each_plate_pair(pr, sl, p, [&](int i, int j) {
    if (n_formed < static_cast<int>(formed.size()))
      formed[static_cast<std::size_t>(n_formed++)] = {i, j};
  });
  for_each_parallel_across(sl, p, kMaxAcrossLines, [&](int i, int j) {
    bool seen = false;
    for (int k = 0; k < n_formed && !seen; ++k)
      seen = formed[static_cast<std::size_t>(k)] == std::pair<int, int>{i, j};
    if (!seen) f(i, j);
  });
}

// A V-groove's top, as the height above the faces' intersection x (along
// the groove's normal n_yz, towards the sensor) of the higher of the faces'
// far ends, where they meet the top plates: a (-y face) starts there, b
// (+y face) ends there.
double v_groove_top_height_mm(const Segment& a, const Segment& b, const Eigen::Vector2d& x,
                              const Eigen::Vector2d& n_yz) {
  return std::max(n_yz.dot(a.start - x), n_yz.dot(b.end - x));
}

// A point between a V-groove's face ends that is a face's own light: within
// 3 of that face's RMS residuals (at least tol_h) of its line (d: its
// distance from it), or in_band (in_face_band: its light holds the face's
// stripe), on the face's side of its edge (s: across the groove;
// s_own the face's edge, s_other the other's; tol_s along) and not below
// the root (below_root). Speckle scatters a hard frame's face ends by 2-3
// noise_ref, and the grown face stops at the first point beyond its
// tolerance: the points after it are that face's, and the root lies at the
// other face's end, deeper (otherwise they lie below the root and stay
// clutter).
bool own_face_light(const Segment& face, double d, double s_own, double s_other, double s,
                    double below_root, double tol_h, double tol_s, bool in_band) {
  const double tol = std::max(tol_h, 3.0 * face.rms_mm);
  const bool face_side = s_other > s_own ? s <= s_own + tol_s : s >= s_own - tol_s;
  return (in_band || std::abs(d) <= tol) && face_side && below_root <= tol_h;
}

// A face's stripe in the image: the laser plane maps to the image by a
// homography, so a straight face is a straight line there, row = r0 + k (c -
// c0) (least squares over its points' columns and rows); fwhm: the mean
// stripe FWHM (rows) of its kEndPoints points by its root end.
struct ImageLine {
  double c0 = 0.0, r0 = 0.0, k = 0.0, fwhm = 0.0;
  bool ok = false;
  double row(double c) const { return r0 + k * (c - c0); }
};
ImageLine image_line(const Profile& pr, const Segment& s, int root_side) {
  constexpr int kEndPoints = 15;
  ImageLine l;
  const int n = s.points();
  if (n < 2 || pr.width_px.size() < static_cast<std::size_t>(pr.count)) return l;
  double sw = 0.0, sc = 0.0, sr = 0.0;
  const int m = std::min(n, kEndPoints);
  for (int j = 0; j < m; ++j)
    sw += pr.width_px[static_cast<std::size_t>(root_side > 0 ? s.last - j : s.first + j)];
  for (int i = s.first; i <= s.last; ++i) {
    sc += pr.column[static_cast<std::size_t>(i)];
    sr += pr.row_px[static_cast<std::size_t>(i)];
  }
  l.fwhm = sw / m;
  l.c0 = sc / n;
  l.r0 = sr / n;
  double scc = 0.0, scr = 0.0;
  for (int i = s.first; i <= s.last; ++i) {
    const double dc = pr.column[static_cast<std::size_t>(i)] - l.c0;
    scc += dc * dc;
    scr += dc * (pr.row_px[static_cast<std::size_t>(i)] - l.r0);
  }
  if (!(scc > 0.0) || !(l.fwhm > 0.0)) return l;
  l.k = scr / scc;
  l.ok = true;
  return l;
}

// Whether point i's light holds its face's stripe: the face's line crosses
// the point's column within half the point's FWHM of its centre. Speckle is
// multiplicative on the stripe's own light: a dark grain moves the centre of
// a column's light within the band that light covers, never beyond it, so a
// point this near its face's line is that stripe's light however far speckle
// moved it (hard frames: 1-2 of the face's 3-RMS tolerance, the stripe wide
// and dim by the root), not another surface's. Light that widens a face's
// end column behind the face (deeper) is the root gap's wall below it
// (line_end); widened in front of it (d > 0: towards the groove's open
// space) it holds other light, spatter on the face: there the band is the
// face's own FWHM at most. Only where each point's width is its own light's
// FWHM (Profile::own_fwhm: not with spread_lines, whose candidates' widths
// span the light they integrate, a steep face's and what lies beside it).
bool in_face_band(const Profile& pr, const ImageLine& l, int i, double d) {
  if (!l.ok || !pr.own_fwhm) return false;
  const auto k = static_cast<std::size_t>(i);
  const double w = d > 0.0 ? std::min<double>(pr.width_px[k], l.fwhm) : pr.width_px[k];
  return std::abs(pr.row_px[k] - l.row(pr.column[k])) <= 0.5 * w;
}

// A V face grown to the seam (grow_to_seam) stops at the first point off
// its line. Speckle moves one column's point off the line on its own; the
// face's light goes on to its root edge, and the points after it lie on the
// face's line again. A land's lit wall below the edge bends away from the
// face and never returns to its line (noisy tilted grooves, one face
// shallow: its end read 4-5 columns short, the root 0.12-0.16 mm high at
// q 0.56-1.0). Where the point after the end is off the line and the next
// kRejoin, in consecutive columns, lie on it again (within kOnLineSigmas of
// its RMS), the face goes on through them and grows again (the off point
// stays in its range, its fit unchanged). side +1 grows the end, -1 the
// start; never past `limit`.
Segment v_groove_grow_past_speckle(const Profile& pr, Segment s, int side, int limit) {
  constexpr int kRejoin = 2, kMaxSkips = 2;
  const double tol = std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  const auto consecutive = [&](int k) {
    return std::abs(pr.column[static_cast<std::size_t>(k)] -
                    pr.column[static_cast<std::size_t>(k - side)]) == 1.0f;
  };
  for (int skip = 0; skip < kMaxSkips; ++skip) {
    const int off = (side > 0 ? s.last : s.first) + side;
    const int rejoin = off + kRejoin * side;
    if (side > 0 ? rejoin >= limit : rejoin <= limit) break;
    if (std::abs(s.distance(pr.yz(off))) <= tol) break;  // stopped for another reason
    bool back = true;
    for (int k = off; k != rejoin + side && back; k += side)
      back = consecutive(k) && (k == off || std::abs(s.distance(pr.yz(k))) <= tol);
    if (!back) break;
    set_end_point(pr, s, side, rejoin);
    s = grow_to_seam(pr, s, side, limit);
  }
  return s;
}

// A steep, dim V face loses columns to speckle (its light spread over
// many rows at a low peak), and a run of them can cut its last columns at
// the root off its body: they are a piece of their own, bent by its few
// points, that neither extend_collinear (farther pieces only) nor
// grow_to_seam (consecutive columns) joins, and the face's end is read at
// the hole, short of the root (a hard tilted frame: eleven columns lost,
// the root taken from the other face's end read short, 0.11 mm off,
// reported ok). Where the face's end is followed by up to kMaxLostColumns
// lost columns and then kRejoin points in consecutive columns on its line
// (within kOnLineSigmas of its RMS), never reaching `limit`, the face goes
// on through them and grows again.
Segment v_groove_grow_across_lost(const Profile& pr, Segment s, int side, int limit) {
  constexpr int kRejoin = 4;
  constexpr float kMaxLostColumns = 16.0f;
  const double tol = std::max(kOnLineSigmas * s.rms_mm, kOnLineFloorMm);
  const auto col = [&](int i) { return pr.column[static_cast<std::size_t>(i)]; };
  const int end = side > 0 ? s.last : s.first;
  const int first = end + side, rejoin = end + kRejoin * side;
  if (side > 0 ? rejoin >= limit : rejoin <= limit) return s;
  const float lost = std::abs(col(first) - col(end)) - 1.0f;
  if (lost < 1.0f || lost > kMaxLostColumns) return s;
  for (int k = first; k != rejoin + side; k += side) {
    if (k != first && std::abs(col(k) - col(k - side)) != 1.0f) return s;
    if (std::abs(s.distance(pr.yz(k))) > tol) return s;
  }
  set_end_point(pr, s, side, rejoin);
  return grow_to_seam(pr, s, side, limit);
}

// A V face's land wall: below a root edge the land's side wall, lit and
// seen, continues the face's chain rootwards, bent away from the face and
// behind its line (farther from the sensor, in the groove's material side).
// At the corner the wall's first columns (smeared by both lights) still lie
// within the face's tolerance of its line, and grow_to_seam takes them: the
// face's end is then read one to three columns down the wall, the root up to
// 0.12 mm too deep (noisy tilted grooves: a wall over 5-10 columns after a
// face, reported ok). The run of points beyond the grown end (side +1: after
// it, -1: before it; consecutive columns or up to kWallMaxLost lost ones,
// never reaching `limit`) is that wall when at least kWallMinPoints of them
// fit one line (RMS within kWallRmsRefs noise_ref) at least
// min_face_angle_deg off the face, all behind the face's line and going
// deeper along the run. The grown points (beyond `own_end`, the face's own
// range) past the corner where the wall's line meets the face's leave the
// face, from its end inwards (nearer the corner both lines fit a point: a
// face's own last columns there stay).
Segment v_groove_leave_wall(const Profile& pr, Segment s, int own_end, int side, int limit,
                            const Eigen::Vector2d& n_groove, const SeamParams& p) {
  constexpr int kWallMinPoints = 4, kWallMaxPoints = 10, kWallMaxLost = 2;
  constexpr double kWallRmsRefs = 2.0;
  const int end = side > 0 ? s.last : s.first;
  if (end == own_end) return s;  // nothing grown
  int run[kWallMaxPoints];
  int n = 0;
  for (int k = end + side; (side > 0 ? k < limit : k > limit) && n < kWallMaxPoints; k += side) {
    const int prev = n == 0 ? end : run[n - 1];
    const double dc = std::abs(pr.column[static_cast<std::size_t>(k)] -
                               pr.column[static_cast<std::size_t>(prev)]);
    if (dc > kWallMaxLost + 1.0) break;
    run[n++] = k;
  }
  // A short wall the growth took whole (a face whose wide tolerance, a hard
  // frame's speckle, covers it): the grown points themselves, from the
  // innermost to the end.
  bool grown_run = false;
  if (n < kWallMinPoints) {
    n = 0;
    for (int k = own_end + side; k != end + side && n < kWallMaxPoints; k += side) run[n++] = k;
    if (n < kWallMinPoints) return s;
    grown_run = true;
  }
  const TlsFit w = tls_fit(pr, [&](auto&& visit) {
    for (int j = 0; j < n; ++j) visit(run[j]);
  });
  if (w.rms_mm > kWallRmsRefs * p.noise_ref_mm) return s;
  if (angle_between(w.dir, s.dir) < p.min_face_angle_deg * kDegToRad) return s;
  const Eigen::Vector2d n_face = normal_to_sensor(s.dir);
  // Behind the face's line: every point beyond the end; of a grown run
  // (within the face's tolerance) its last.
  for (int j = grown_run ? n - 1 : 0; j < n; ++j)
    if (n_face.dot(pr.yz(run[j]) - s.centroid) >= 0.0) return s;
  if (n_groove.dot(pr.yz(run[n - 1]) - pr.yz(run[0])) >= 0.0) return s;  // not going deeper
  // The corner: where the wall's line meets the face's. Grown points past
  // it (along the face, rootwards) are the wall's.
  Eigen::Vector2d corner;
  if (!intersect(s.centroid, s.dir, w.centroid, w.dir, &corner)) return s;
  const double out = s.dir.dot(pr.yz(end) - s.centroid) >= 0.0 ? 1.0 : -1.0;
  for (int k = end; k != own_end; k -= side) {
    if (out * s.dir.dot(pr.yz(k) - corner) <= 0.0) break;
    set_end_point(pr, s, side, k - side);
  }
  return s;
}

// The other land's gap wall at a face's root end: a steep face steps far
// in depth from column to column, and the segmenter's jump limit for V
// grooves (pipeline.hpp, steep_face_jumps) then also chains the root gap's
// wall below the other face's edge (lit and seen, consecutive columns) into
// this face's segment, within its tolerance where the wall runs about
// parallel to it: the face's end is then read on the wall, the root too deep
// (noisy tilted grooves: 0.13 mm off, reported ok). From the end (side +1:
// s.last, -1: s.first) inwards, such a wall is a run of at least
// kGapWallMinPoints points in consecutive columns (or one lost), each more
// than kGapWallStepRefs noise_ref deeper along n_groove than the one before
// (a face's own points go the other way, shallower inwards; a lone deep
// speckle point is no run), and the face's own root end, the next point,
// lies more than kGapWallTurnRefs noise_ref above the wall's bottom. The run
// leaves the face; its line stays.
Segment v_groove_leave_gap_wall(const Profile& pr, Segment s, int side,
                                const Eigen::Vector2d& n_groove, const SeamParams& p,
                                int other_end) {
  constexpr int kGapWallMinPoints = 2, kGapWallMaxPoints = 10;
  constexpr double kGapWallStepRefs = 2.0, kGapWallTurnRefs = 4.0;
  const double step = kGapWallStepRefs * p.noise_ref_mm;
  const int end = side > 0 ? s.last : s.first, other = side > 0 ? s.first : s.last;
  const auto depth = [&](int k) { return -n_groove.dot(pr.yz(k)); };
  const auto col = [&](int k) { return pr.column[static_cast<std::size_t>(k)]; };
  int k = end, n = 1;
  while (n < kGapWallMaxPoints && k - side != other) {
    const int next = k - side;
    if (std::abs(col(next) - col(k)) > 2.0f || !(depth(next) - depth(k) > step)) break;
    k = next;
    ++n;
  }
  const int face = k - side;
  // The run may begin outside the segment: from the other face's end
  // (other_end; -1: unknown) the wall goes down in consecutive columns
  // between the faces to this face's end, which the outlier trim left with
  // the wall's last point alone (noisy seed 22 frame 4 with the wider
  // steep-face search: 3 wall points between the faces, the fourth the
  // steep face's end, 0.31 mm below its next point). Only a run that
  // starts at the other face's end counts: a face's lone end point beside
  // other light between the faces is no wall.
  int n_out = 0;
  if (other_end >= 0) {
    int j = end;
    while (n + n_out < kGapWallMaxPoints && j + side != other_end) {
      const int next = j + side;
      if (next < 0 || next >= pr.count || std::abs(col(next) - col(j)) > 2.0f ||
          !(depth(j) - depth(next) > step))
        break;
      j = next;
      ++n_out;
    }
    if (n_out > 0 && (j + side != other_end || std::abs(col(other_end) - col(j)) > 2.0f)) n_out = 0;
  }
  if (n + n_out < kGapWallMinPoints) return s;
  if (std::abs(other - face) + 1 < 2 * n) return s;
  if (!(depth(k) - depth(face) > kGapWallTurnRefs * p.noise_ref_mm)) return s;
  set_end_point(pr, s, side, face);
  return s;
}

// Whether segment `inner` continues segment `outer` of one face side
// towards the root: the next piece of the same chain (no column between
// them), not collinear with it (a bend, not speckle).
bool root_side_piece(const SegmentList& sl, int outer, int inner, double collinear_tol) {
  const Segment& o = sl.seg[static_cast<std::size_t>(outer)];
  const Segment& n = sl.seg[static_cast<std::size_t>(inner)];
  if (o.chain != n.chain) return false;
  const bool adjacent = inner > outer ? n.first == o.last + 1 : o.first == n.last + 1;
  return adjacent && angle_between(o.dir, n.dir) > collinear_tol;
}

// A point's clutter weight from its score (how many tolerances deep it lies
// in an impossible region): the hard rule "counts beyond 1 tolerance" made
// continuous, 0 up to 0.5 tolerances, 1 from 1.5 on, linear in between (a
// point at a tolerance's edge must not flip the decision with the last bits
// of its position).
double impossible_weight(double score) {
  return std::clamp(score - 0.5, 0.0, 1.0);
}
// q_geometry's clutter factor: 1 without clutter, 0 from
// max_gap_clutter_points + 1 points on (linear in between).
double clutter_factor(double clutter, const SeamParams& p) {
  return std::clamp(1.0 - clutter / (p.max_gap_clutter_points + 1.0), 0.0, 1.0);
}

void keep_best(Choice& ch, double score, int a, int b) {
  if (!ch.found || score > ch.score) {
    if (ch.found) ch.runner_up = std::max(ch.runner_up, ch.score);
    ch.found = true;
    ch.score = score;
    ch.a = a;
    ch.b = b;
  } else {
    ch.runner_up = std::max(ch.runner_up, score);
  }
}

// Butt: the light below the plates in one edge's wall band (gap clutter,
// measure_seam): a wall runs down along the plates' normal, so its points
// reach farther down than across. A run that spreads across more than down
// (a ghost's or spatter's flat streak deep in the gap beside an edge: on a
// tilted hard frame a ghost 0.55-0.8 mm under the plates over the plate's
// first 8 columns, read as 0.25 mm more gap, 0.12 mm off at q 0.73) is no
// wall: each of its points scores the excess across in units of 2
// noise_ref (as the V-groove's root wall test).
struct WallRun {
  double s_lo = std::numeric_limits<double>::infinity(), s_hi = -s_lo, h_lo = s_lo, h_hi = -s_lo;
  void add(double s, double h) {
    s_lo = std::min(s_lo, s);
    s_hi = std::max(s_hi, s);
    h_lo = std::min(h_lo, h);
    h_hi = std::max(h_hi, h);
  }
  double excess(double tol) const {
    if (!(s_hi >= s_lo)) return 0.0;
    return ((s_hi - s_lo) - (h_hi - h_lo)) / tol;
  }
};

// ---- butt: which junctions compete with the seam ----
// The offset of two plate lines at their junction, along the plates'
// normal, and its uncertainty: each line's predicted position at the
// junction (a TLS line of n points of RMS r over length L, predicted at
// distance d from its centroid: r sqrt(1 / n_eff + 12 d^2 / (n_eff L^2)),
// speckle moving kJunctionCorrelatedColumns neighbours together).
constexpr double kJunctionCorrelatedColumns = 3.0;
// A junction whose offset is below this (or below kStepSigmas of its
// uncertainty) shows no step: a hole in one plate (a dropout) looks the
// same. The butt mismatch the suites draw is uniform in +-0.5 mm: about
// one frame in ten has less.
constexpr double kHoleStepMaxMm = 0.05;
// A hole this wide or wider is a dropout (lost columns), not speckle's
// lost column or two: it can shift a seam point by half the wrong-answer
// bound (0.1 mm) when it lies beside the gap.
constexpr double kDropoutEvidenceMm = 0.1;
// Fillet: columns lost around the corner beyond which it is not seen (the
// accuracy suites flag a frame whose stripe is dark over more than 4 of the
// 9 columns around the seam).
constexpr double kMaxCornerLostColumns = 8.0;
// Fillet: whether faces a and b cross instead of meeting at their corner:
// more than kCornerMergedColumns points of one lie behind the other's line
// (farther from the sensor, by more than tol). The camera cannot see a
// surface behind a solid face, so such a line is a mirror image of the
// stripe in a shiny face (a reflection appears behind its mirror), not the
// other face; pairing it puts the corner on the image's line, past the
// real corner (hard tilted fillets: 0.5 mm off, 21 deg). The corner's
// columns hold both faces' stripes; merged, their point lies between the
// two, behind either line: the corner column and one beside it.
constexpr int kCornerMergedColumns = 2;
bool fillet_faces_cross(const Profile& pr, const Segment& a, const Segment& b, double tol) {
  const auto behind = [&](const Segment& line, const Segment& face) {
    const Eigen::Vector2d n = normal_to_sensor(line.dir);
    int count = 0;
    for (int i = face.first; i <= face.last; ++i)
      if (n.dot(pr.yz(i) - line.centroid) < -tol) ++count;
    return count > kCornerMergedColumns;
  };
  return behind(a, b) || behind(b, a);
}
// The seam error a possible dropout in the seam's dark stretch may cause
// in a result that is not refused: q_geometry falls from 1 at half this to
// 0 at it. The dark stretch itself (no lit wall bounds it) is what the
// frame sees: the bound a hidden lower edge has (kHiddenSeamMaxMm), both
// doubts one stretch the frame cannot see into, so an ok frame is at most
// 0.075 mm off from this cause (a wrong answer is one over 0.1 mm off).
// A lit wall's room (wall_ray_edge_mm) is inferred through the wall's
// trace and the rays past the other edge, and light near the wall's course
// misleads it (a ghost followed as the wall left 0.06 mm of room where
// 0.17 mm of the other plate were lost: ButtTilt hard seed 45 k 41, 77 um
// off): half the bound, at most 0.0375 mm off from this cause.
constexpr double kDropoutSeamMaxMm = kHiddenSeamMaxMm;
constexpr double kWallRoomSeamMaxMm = 0.5 * kHiddenSeamMaxMm;
// Butt: whether a lit wall places both edges: its own plate's where its
// piece's line meets the plate (gap_wall: the intersection, not the plate's
// end column), the other's where the rays past that plate's corner cut the
// wall (wall_ray_edge_mm), the seen edge within the room the dropout-room
// gate passes whole (kWallRoomSeamMaxMm). Not a wall followed in the image
// from a plate's end (gap_wall_image): it starts at that end column, which a
// ghost's line run on from the plate moves (ButtTilt hard seed 28 frame 25:
// the plate's end 0.56 mm short at the ghost's end, its wall's rays leaving
// no room). Light in front of both plates' surface (spatter in the air
// between the sensor and the work) then neither makes nor hides either edge:
// the wall and the other plate's corner lie behind that surface, and a column
// it darkens would show as room beyond the rays' corner. Lying in front is
// then no clutter (the other scores of such a point stand).
bool wall_fixes_edges(const SeamFeatures& f, double pitch) {
  return f.gap_wall && wall_bounds_room(f, pitch) && f.wall_ray_edge_mm <= kWallRoomSeamMaxMm;
}
constexpr double kStepSigmas = 4.0;
// An inner step (inner_step_mm) counts from this many sigmas of its noise
// (the residuals' spread, the step itself included).
constexpr double kInnerStepSigmas = 3.0;
double line_sigma_at(const Segment& s, const Eigen::Vector2d& x, const SeamParams& p) {
  const double n_eff = std::max(1.0, s.points() / kJunctionCorrelatedColumns);
  const double len = std::max(s.length_mm(), 1e-6), d = s.dir.dot(x - s.centroid);
  const double r = std::max(s.rms_mm, p.noise_ref_mm / 3.0);
  return r * std::sqrt(1.0 / n_eff + 12.0 * d * d / (n_eff * len * len));
}
// One stripe running on from one line into the next (one chain, no column
// between, the lines adjacent or sharing points): one bent or speckled
// surface the segmenter split, or a seam whose gap columns the walls'
// light fills.
bool contiguous(const Profile& pr, const Segment& a, const Segment& b) {
  return a.chain == b.chain && b.first <= a.last + 1 &&
         std::abs(pr.column[static_cast<std::size_t>(b.first)] -
                  pr.column[static_cast<std::size_t>(a.last)]) <= 1.5;
}
// The two lines' offset along the plates' normal where they meet.
double junction_offset_mm(const Profile& pr, const Segment& a, const Segment& b) {
  const Eigen::Vector2d t = plus_y(plus_y(a.dir) + plus_y(b.dir)).normalized();
  const Eigen::Vector2d nrm = normal_to_sensor(t);
  const Eigen::Vector2d mid = 0.5 * (end_edge(pr, a) + start_edge(pr, b));
  return std::abs(nrm.dot(b.project(mid) - a.project(mid)));
}
bool junction_stepped(const Profile& pr, const Segment& a, const Segment& b, const SeamParams& p) {
  // A contiguous split shows no step of its own (a 0.08 mm "step" under
  // spatter, 1.55 mm from the seam, out of sample).
  if (contiguous(pr, a, b)) return false;
  const Eigen::Vector2d mid = 0.5 * (end_edge(pr, a) + start_edge(pr, b));
  const double offset = junction_offset_mm(pr, a, b);
  const double sigma = std::hypot(line_sigma_at(a, mid, p), line_sigma_at(b, mid, p));
  return offset >= std::max(kHoleStepMaxMm, kStepSigmas * sigma);
}
// A candidate pair (i, j) shows the seam's signature: a step, or a lit
// gap wall between the two plates.
bool butt_junction_stepped(const Profile& pr, const Segment& a, const Segment& b,
                           const std::array<bool, kMaxSegments>& wall_piece, int i, int j,
                           const SeamParams& p) {
  for (int k = i + 1; k < j; ++k)
    if (wall_piece[static_cast<std::size_t>(k)]) return true;
  return junction_stepped(pr, a, b, p);
}
// Butt: a point in the seam's dark stretch that lies farther than
// kReflectionMinMm from both plates' surfaces, in front of them (nothing of
// the workpiece is there: spatter in the air, a reflection's image) or
// behind them (deeper than a backing strip may lie, kBackingMinDepthMm: in a
// plate's material, a ghost's image of the lit wall: on hard frames a ghost
// brighter than a dim wall takes its columns). Where the track's prior
// confirms the stretch as the gap (measure_seam) such light says nothing
// about it and is not gap clutter; points near the plates' levels still
// are (a stretch of plate that lost columns). Without the prior it is
// clutter even where the plates' lines step across the stretch: a dropout
// beside the gap may hold it, the ghost there the frame's only cue (a
// tilted hard frame out of sample, 0.17 mm off at q 0.53 when stepped lines
// sufficed).
constexpr double kReflectionMinMm = kBackingMinDepthMm;
bool reflection_off_plates(const Eigen::Vector2d& q, const Segment& a, const Segment& b,
                           const Eigen::Vector2d& n_yz) {
  const double ha = n_yz.dot(q - a.centroid), hb = n_yz.dot(q - b.centroid);
  return std::min(std::abs(ha), std::abs(hb)) > kReflectionMinMm;
}

// Butt: a lit wall among the lines between plates a and b that
// for_each_pair_across_clutter paired (other lines, a reflection or
// spatter, lie between them too): in the gap and meeting a plate's line at
// its end or reaching it (wall_meets).
bool wall_across_clutter(const Profile& pr, const SegmentList& sl, const Segment& a,
                         const Segment& b, int i, int j, const SeamParams& p) {
  for (int k = i + 1; k < j; ++k) {
    const Segment& w = sl.seg[static_cast<std::size_t>(k)];
    if (usable(w, p) && wall_piece_in_gap(pr, a, w, b, p) &&
        (wall_meets(pr, a, w, a.end) || wall_meets(pr, b, w, b.start)))
      return true;
  }
  return false;
}

// Junctions the candidate search does not form but that may be the seam
// as well, each a runner-up of the chosen one: two parallel plate pieces
// with only other lines between them (a reflection or spatter in the gap,
// or in a dropout's hole; on hard frames the real gap, 1.4 mm wide with a
// 0.4 mm mismatch behind a ghost, lost to a dropout's hole 3.5 mm away at
// q 0.56). Pairs that overlap the chosen one are the chosen junction.
// only_stepped: hole-like pairs do not compete (see measure_seam).
// At most kMaxHiddenBetween lines between the two (a spatter cloud over
// the seam cut it into six on a hard frame).
constexpr int kMaxHiddenBetween = 8;
template <typename InWindow>
void add_hidden_competitors(const Profile& pr, const SegmentList& sl, const SeamParams& p,
                            const InWindow& in_window, bool only_stepped, Choice& ch) {
  // The first parallel piece after i: its neighbour pair is a candidate
  // already; across other lines (walls or not: a wall's pair is a candidate
  // too, counted once more changes nothing) it may be hidden.
  for_each_parallel_across(sl, p, kMaxHiddenBetween, [&](int i, int j) {
    if (!(j <= ch.a || i >= ch.b)) return;
    const Segment& a = sl.seg[static_cast<std::size_t>(i)];
    const Segment& b = sl.seg[static_cast<std::size_t>(j)];
    const Eigen::Vector2d t = plus_y(plus_y(a.dir) + plus_y(b.dir)).normalized();
    const Eigen::Vector2d nrm = normal_to_sensor(t);
    const Eigen::Vector2d ea = end_edge(pr, a), eb = start_edge(pr, b);
    const double along = (eb - ea).dot(t);
    const double step = std::abs(nrm.dot(b.centroid - a.centroid));
    const double score = std::max(along, step);
    if (along >= -0.1 && score >= p.min_step_mm && in_window(0.5 * (ea.x() + eb.x())) &&
        (!only_stepped || junction_stepped(pr, a, b, p)))
      ch.runner_up = std::max(ch.runner_up, score);
  });
}

// The largest step inside a plate's line (its pieces' points, in profile
// order) that the segmentation did not cut: the difference of the mean
// offsets of kInnerStepWindow points on either side of a point, the
// line's kInnerStepEndPoints end points left out (an end column carries
// the neighbour's light). 0 unless beyond kStepSigmas of the noise of that
// difference and min_step_mm (a gap of a column or two with a 0.04 mm
// mismatch, merged into one line by the segmentation, lost to a speckle
// break 0.8 mm away at q 0.63 on a noisy frame).
constexpr int kInnerStepWindow = 24;
constexpr int kInnerStepEndPoints = 4;
// A line's points through its pieces (ranges r) in profile order, the
// first and last kInnerStepEndPoints left out: positions lo..hi-1 of them
// (inner_step_mm, inner_step_long_mm).
struct InnerPoints {
  int order[PieceRanges::kMax];
  int lo = kInnerStepEndPoints, hi = 0;
  explicit InnerPoints(const PieceRanges& r) {
    int n = 0;
    for (int k = 0; k < r.count; ++k) {
      int at = k;
      for (; at > 0 && r.first[order[at - 1]] > r.first[k]; --at) order[at] = order[at - 1];
      order[at] = k;
      n += r.last[k] - r.first[k] + 1;
    }
    hi = n - kInnerStepEndPoints;
  }
  // visit(i) for the profile index i of every used position, in order
  // (each piece's positions clipped to [lo, hi) before its loop).
  template <class F>
  void for_each(const PieceRanges& r, F&& visit) const {
    for_each_run(r, [&](int i, int n) {
      for (const int end = i + n; i < end; ++i) visit(i);
    });
  }
  // The same positions as runs of consecutive profile indices: run(i, n)
  // for the n indices from i (n > 0), in order.
  template <class F>
  void for_each_run(const PieceRanges& r, F&& run) const {
    int pos = 0;
    for (int k = 0; k < r.count; ++k) {
      const int q = order[k];
      const int count = std::max(0, r.last[q] - r.first[q] + 1);
      const int from = std::max(pos, lo), to = std::min(pos + count, hi);
      if (to > from) run(r.first[q] + (from - pos), to - from);
      pos += count;
    }
  }
};

double inner_step_mm(const Profile& pr, const Segment& line, const PieceRanges& r,
                     const SeamParams& p) {
  constexpr int W = kInnerStepWindow;
  const InnerPoints ip(r);
  const int lo = ip.lo, hi = ip.hi;  // positions used
  if (hi - lo < 2 * W) return 0.0;
  const double clip = 4.0 * p.noise_ref_mm;
  // Segment::distance's arithmetic on the arrays (the same bits).
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  const double cy = line.centroid.x(), cz = line.centroid.y(), dx = line.dir.x(), dy = line.dir.y();
  const auto value = [&](int i) {
    return std::clamp(dx * (z[i] - cz) - dy * (y[i] - cy), -clip, clip);
  };
  // One pass: the values' sums (for their spread) and, in a ring holding at
  // least the last 2W values (a power of two: the index a mask), left: the
  // W before the split, right: the W after. Three loops, one per stage of
  // the ring (filling right, filling left, full), instead of tests at every
  // point; best is the largest |right - left|, divided by W once at the end
  // (a correctly rounded division by W > 0 keeps the order: the same bits).
  constexpr int kRing = 64;
  static_assert(kRing >= 2 * W && (kRing & (kRing - 1)) == 0);
  std::array<double, kRing> ring{};
  double s2 = 0.0, s1 = 0.0;
  double left = 0.0, right = 0.0, best = 0.0;
  int count = 0;
  ip.for_each_run(r, [&](int i, int n) {
    const int end = i + n;
    for (; i < end && count < W; ++i, ++count) {
      const double v = value(i);
      s1 += v;
      s2 += v * v;
      right += v;
      ring[static_cast<std::size_t>(count & (kRing - 1))] = v;
    }
    for (; i < end && count < 2 * W; ++i) {
      const double v = value(i);
      s1 += v;
      s2 += v * v;
      right += v;
      const double moved = ring[static_cast<std::size_t>((count - W) & (kRing - 1))];
      right -= moved;
      left += moved;
      ring[static_cast<std::size_t>(count & (kRing - 1))] = v;
      if (++count == 2 * W) best = std::max(best, std::abs(right - left));
    }
    for (; i < end; ++i, ++count) {
      const double v = value(i);
      s1 += v;
      s2 += v * v;
      right += v;
      const double moved = ring[static_cast<std::size_t>((count - W) & (kRing - 1))];
      right -= moved;
      left += moved;
      left -= ring[static_cast<std::size_t>((count - 2 * W) & (kRing - 1))];
      ring[static_cast<std::size_t>(count & (kRing - 1))] = v;
      best = std::max(best, std::abs(right - left));
    }
  });
  best /= W;
  const int m = hi - lo;
  const double sd = std::sqrt(std::max(0.0, s2 / m - (s1 / m) * (s1 / m)));
  const double sigma = sd * std::sqrt(2.0 * kJunctionCorrelatedColumns / W);
  return best >= std::max(p.min_step_mm, kInnerStepSigmas * sigma) ? best : 0.0;
}

// The largest seam error a V-groove root that the frame may hide can
// cause in a result that is not refused (the accuracy suites' "wrong":
// farther off than 0.1 mm).
constexpr double kHiddenRootMaxMm = 0.1;

// The factor for a root that may lie up to h_mm from where it is read: 1
// up to half kHiddenRootMaxMm, 0 at it.
double hidden_root_depth_factor(double h_mm) {
  return std::clamp((kHiddenRootMaxMm - h_mm) / (0.5 * kHiddenRootMaxMm), 0.0, 1.0);
}

// A V-groove's root may be hidden. Where no land wall is seen at the
// root's edges (wall_seen false: fewer than kEdgeWallMinPoints points below the
// root within kWallAtEdgeRefs noise_ref across of one edge), a
// dropout over the root cuts both faces just as a root gap's edges do: the
// faces' ends are where the light stopped, and the root lies anywhere from
// their height down to the faces' intersection. Light between the ends that
// is no wall at an edge (a ghost in the dropout's columns lying flat or off
// both edges, spatter, a face's own light) does not show where the root is.
// One frame tells the two apart only by what it shows elsewhere: a frame
// whose top plates lost a stretch of columns (a hole of kDropoutEvidenceMm
// or more inside one, the plate continuing beyond it) may have lost the
// root's too.
// There the seam point's uncertainty is the remaining depth (h_root, the
// root's height above the intersection; the narrower the true gap, the
// deeper its root), and the factor on q_geometry falls with it as the butt
// path's hidden edge: 1 up to half kHiddenRootMaxMm, 0 at it (an ok frame
// is then at most 0.075 mm off from this cause). A root height the track
// confirms (root_from_track) is not hidden.
double v_groove_hidden_root_factor(bool wall_seen, double hole_mm, double h_root,
                                   bool root_from_track) {
  if (wall_seen || root_from_track || h_root <= 0.0 || hole_mm < kDropoutEvidenceMm) return 1.0;
  return hidden_root_depth_factor(h_root);
}

// Spatter glows on its own. A hot particle in flight is a round spot of
// light wherever it lies in the view: in each column it crosses, its light
// is centred on the spot's centre row, and its peak rises and falls within
// those columns, its extent across them (at half its peak) about its width
// down them (a round spot; clipping widens both). Laser light lies on a
// surface and runs on along it: its row follows the surface, its peak held
// column after column (speckle grains only dent it). A spot says nothing of
// the root: it is no reflection of a face a dropout hides, nor a wall.
// Whether point i (first <= i <= last, the points between a V-groove's face
// ends) lies in such a spot: the run of points through it in consecutive
// columns whose rows lie within kSpotRowPx of its row (a bright spot's
// centre: read noise moves it by under 0.1 px), kSpotMinColumns or more,
// its first and last peaks at most kSpotEdgeFraction of its highest, and the
// columns at half that peak or more between kSpotRound[0] and kSpotRound[1]
// times its mean FWHM (rows).
constexpr float kSpotRowPx = 0.3f;
constexpr int kSpotMinColumns = 3;
constexpr float kSpotEdgeFraction = 0.6f;
constexpr double kSpotRound[2] = {0.4, 2.5};
bool in_spatter_spot(const Profile& pr, int first, int last, int i) {
  if (pr.peak.size() < static_cast<std::size_t>(pr.count) ||
      pr.width_px.size() < static_cast<std::size_t>(pr.count))
    return false;
  const auto at = [](int k) { return static_cast<std::size_t>(k); };
  const float r0 = pr.row_px[at(i)];
  const auto joins = [&](int k, int toward) {
    return pr.column[at(toward)] - pr.column[at(k)] == 1.0f &&
           std::abs(pr.row_px[at(toward)] - r0) <= kSpotRowPx;
  };
  int lo = i, hi = i;
  while (lo > first && joins(lo - 1, lo)) --lo;
  while (hi < last && joins(hi, hi + 1)) ++hi;
  if (hi - lo + 1 < kSpotMinColumns) return false;
  float top = 0.0f;
  double width = 0.0;
  for (int k = lo; k <= hi; ++k) {
    top = std::max(top, pr.peak[at(k)]);
    width += pr.width_px[at(k)];
  }
  width /= hi - lo + 1;
  if (!(top > 0.0f) || !(width > 0.0) || pr.peak[at(lo)] > kSpotEdgeFraction * top ||
      pr.peak[at(hi)] > kSpotEdgeFraction * top)
    return false;
  int bright = 0;
  for (int k = lo; k <= hi; ++k) bright += pr.peak[at(k)] >= 0.5f * top ? 1 : 0;
  return bright >= kSpotRound[0] * width && bright <= kSpotRound[1] * width;
}

// A land's side wall hangs from its root edge along the groove's normal:
// its light lies at the edge's position across the groove, whatever its
// depth (the noisy and hard sets' walls: within 0.035 mm of the edge down to
// 1 mm below the root). A ghost of a face in a dropout's columns lies
// 0.05-0.13 mm off the edge it is next to (hard tilted grooves, reported ok
// 0.17-0.22 mm off the root on a dropout).
constexpr double kWallAtEdgeRefs = 3.0;  // noise_ref: the profile's across tolerance
// A wall is a run: one point at an edge is no wall (a ghost's last point
// beside the edge, hard seed 26 frame 2: 0.22 mm off at q 0.87).
constexpr int kEdgeWallMinPoints = 2;
// A wall that shows where its edge is: a run of this many points at the
// edge (4 consecutive columns, as a traced wall's in the butt path). Two
// let a ghost's pair beside an edge pass (hard seed 39 frame 7, flagged:
// 0.275 mm off); 3 to 5 keep the same frames.
constexpr int kEdgeSeenWallPoints = 4;

// Whether point q (across the groove si, below_root under the root along
// its normal) is a land wall's light: below the root by more than tol_h and
// within kWallAtEdgeRefs noise_ref across of one edge (s_lo, s_hi).
bool v_groove_wall_at_edge(double si, double below_root, double s_lo, double s_hi, double tol_h,
                           const SeamParams& p) {
  return below_root > tol_h &&
         std::min(std::abs(si - s_lo), std::abs(si - s_hi)) <= kWallAtEdgeRefs * p.noise_ref_mm;
}

// Light at a root edge is a land wall only where it runs down the wall: a
// land's side wall hangs along the groove's normal, and its points at the
// edge reach farther down the groove (d_min..d_max below the root) than
// across it (s_min..s_max), as the other walls' runs here
// (v_groove_wall_beyond_edge_mm, v_groove_wall_under_closed_root). A ghost
// of a face or a plate in a dropout's columns lies across the view and
// crosses the edge's band only where it passes it, at about one depth: hard
// tilted grooves, 2-4 points 0.005-0.03 mm apart in depth, farther across,
// read as a wall, let the root stand at the faces' ends 0.09-0.17 mm too
// shallow, reported ok (AccuracyRandom tilted V-groove hard, seeds 20-55,
// frames 0-143: 6 of 25 wrong frames refused, 2 right ones, 0.025 and
// 0.089 mm off).
bool v_groove_wall_runs_down(double d_min, double d_max, double s_min, double s_max) {
  return d_max - d_min > s_max - s_min;
}
// Light at a root edge is a land wall only where some of it leaves its
// face's own course. A land's side wall hangs from the edge along the
// groove's normal: below the edge it leaves the face's stripe in the image
// (row on column, image_line) as it leaves the face's line in the laser
// plane. Light that lies in every one of its columns within half the face's
// FWHM of that course (and within half its own: a centre speckle moves
// stays inside its light) and is as bright as the face's root end (at least
// kCourseLightPeak of its mean peak: the stripe's light changes slowly along
// a face, a wall lit at another angle differs) is the face's own stripe going
// on past the end the profile gave it: another surface's reflection crossing
// the face's last columns widened the stripe and pulled its centres off the
// face's line (deeper, by up to 5 noise_ref), and the face stopped short.
// Those points lie below the root its end gives, at its edge, and read as a
// wall there; they show no edge, and the face's end, the root, lies farther
// down (AccuracyRandom tilted V-groove hard, seed 30 frame 104: 4 such
// points 0.08-0.19 mm below the root, read 0.17 mm too shallow at q 1.0).
// Whether every point between from and to in the band of edge `edge` (0:
// s_lo, 1: s_hi; v_groove_wall_at_edge, the nearer edge) is such light of
// `face` (root_side +1: its end, face.last, is at the root); false where
// none lies there, the widths are no own light's (Profile::own_fwhm) or the
// face's course is not known.
constexpr int kCourseEndPoints = 15;  // the face's root-end points (as image_line's FWHM)
constexpr double kCourseLightPeak = 0.5;
bool v_groove_edge_light_on_face_course(const Profile& pr, const Segment& face, int root_side,
                                        int from, int to, const Eigen::Vector2d& t,
                                        const Eigen::Vector2d& n_yz, const Eigen::Vector2d& x,
                                        double h_root, double s_lo, double s_hi, int edge,
                                        double tol_h, const SeamParams& p) {
  if (!pr.own_fwhm || pr.peak.size() < static_cast<std::size_t>(pr.count)) return false;
  const ImageLine l = image_line(pr, face, root_side);
  if (!l.ok) return false;
  double peak = 0.0;
  const int m = std::min(face.points(), kCourseEndPoints);
  for (int j = 0; j < m; ++j)
    peak += pr.peak[static_cast<std::size_t>(root_side > 0 ? face.last - j : face.first + j)];
  peak /= m;
  int n = 0;
  for (int i = from; i <= to; ++i) {
    const Eigen::Vector2d q = pr.yz(i);
    const double si = t.dot(q), below = h_root - n_yz.dot(q - x);
    if (!v_groove_wall_at_edge(si, below, s_lo, s_hi, tol_h, p)) continue;
    if ((std::abs(si - s_lo) <= std::abs(si - s_hi) ? 0 : 1) != edge) continue;
    const auto k = static_cast<std::size_t>(i);
    const double band = 0.5 * std::min<double>(pr.width_px[k], l.fwhm);
    if (std::abs(pr.row_px[k] - l.row(pr.column[k])) > band) return false;
    if (pr.peak[k] < kCourseLightPeak * peak) return false;
    ++n;
  }
  return n > 0;
}

// Light at a root edge is a land wall only where it is laser light on a
// surface. The laser line images at its own width wherever it lies on the
// workpiece: the face's stripe has it, and a wall lit at another angle and
// seen steeper in the image spreads its light over more rows, never fewer.
// A spatter streak (a glowing particle's track in flight) is as narrow as
// the particle's blur, over its whole length. Light whose every point at
// the edge (v_groove_wall_at_edge, the nearer edge) is narrower than
// kStreakFwhmFraction of the face's FWHM (its root-end points, image_line)
// is such a streak: no wall, and it shows no edge (AccuracyRandom tilted
// V-groove hard, seed 20 frame 83, flagged: a streak of FWHM 2.1-2.5 px
// beside faces of 5-11 px crossed the -y edge's band 1.7 mm below the
// root, read as its land wall, and a dropout over the root stood at the
// faces' ends, 0.30 mm too shallow at q 1.0; the narrowest walls that
// decide an ok frame, seeds 20-65, frames 0-143, average about 0.6 of their
// face's FWHM).
// Only where each point's width is its own light's FWHM (Profile::own_fwhm).
// Arguments as v_groove_edge_light_on_face_course.
constexpr double kStreakFwhmFraction = 0.5;
bool v_groove_edge_light_streak(const Profile& pr, const Segment& face, int root_side, int from,
                                int to, const Eigen::Vector2d& t, const Eigen::Vector2d& n_yz,
                                const Eigen::Vector2d& x, double h_root, double s_lo, double s_hi,
                                int edge, double tol_h, const SeamParams& p) {
  if (!pr.own_fwhm || pr.width_px.size() < static_cast<std::size_t>(pr.count)) return false;
  const ImageLine l = image_line(pr, face, root_side);
  if (!l.ok) return false;
  int n = 0;
  for (int i = from; i <= to; ++i) {
    const Eigen::Vector2d q = pr.yz(i);
    const double si = t.dot(q), below = h_root - n_yz.dot(q - x);
    if (!v_groove_wall_at_edge(si, below, s_lo, s_hi, tol_h, p)) continue;
    if ((std::abs(si - s_lo) <= std::abs(si - s_hi) ? 0 : 1) != edge) continue;
    const double w = pr.width_px[static_cast<std::size_t>(i)];
    if (!(w > 0.0) || w >= kStreakFwhmFraction * l.fwhm) return false;
    ++n;
  }
  return n > 0;
}

// A wall that shows its edge is the wall's own light. A reflection is not
// darkened by a dropout (mark_reflection_runs): points that continue a
// reflection's second line (Profile::reflection) are the copy of a surface
// seen elsewhere, read where the stripe is dark, and say nothing of the
// land at this edge. The points of edge `edge`'s band (as
// v_groove_edge_light_streak) so marked: they do not count towards the
// kEdgeSeenWallPoints by which both root edges are seen (AccuracyRandom
// tilted V-groove hard, seed 60 frame 94, flagged: a dropout over the root,
// its reflection's 5 marked points at the +y edge read as that land's
// wall, the 5.5 clutter points between the ends set aside, the root 0.20 mm
// too shallow at q 0.95). They stay light at the edge otherwise (a wall's
// run for v_groove_hidden_root_factor, clutter as before).
int v_groove_edge_reflection_points(const Profile& pr, int from, int to, const Eigen::Vector2d& t,
                                    const Eigen::Vector2d& n_yz, const Eigen::Vector2d& x,
                                    double h_root, double s_lo, double s_hi, int edge, double tol_h,
                                    const SeamParams& p) {
  if (pr.reflection.size() < static_cast<std::size_t>(pr.count)) return 0;
  int n = 0;
  for (int i = from; i <= to; ++i) {
    if (!pr.reflection[static_cast<std::size_t>(i)]) continue;
    const Eigen::Vector2d q = pr.yz(i);
    const double si = t.dot(q), below = h_root - n_yz.dot(q - x);
    if (!v_groove_wall_at_edge(si, below, s_lo, s_hi, tol_h, p)) continue;
    if ((std::abs(si - s_lo) <= std::abs(si - s_hi) ? 0 : 1) == edge) ++n;
  }
  return n;
}

// A run of points' extent across the groove (s) and down it (d).
struct RunExtent {
  int n = 0;
  double s_min = 0.0, s_max = 0.0, d_min = 0.0, d_max = 0.0;
  void add(double s, double d) {
    if (n++ == 0) {
      s_min = s_max = s;
      d_min = d_max = d;
      return;
    }
    s_min = std::min(s_min, s);
    s_max = std::max(s_max, s);
    d_min = std::min(d_min, d);
    d_max = std::max(d_max, d);
  }
  // kEdgeWallMinPoints or more, reaching farther down than across.
  bool wall() const {
    return n >= kEdgeWallMinPoints && v_groove_wall_runs_down(d_min, d_max, s_min, s_max);
  }
};

// A land's side wall hangs from its root edge along the groove's normal,
// at the edge's position across the groove (v_groove_wall_at_edge: within
// kWallAtEdgeRefs noise_ref). Light below the root beyond an edge, away
// from the other, lies inside that edge's land if the edge is where the
// face's end put it: a run of it that reaches farther down the groove than
// across (kEdgeWallMinPoints or more points) is that land's wall, and its
// edge lies out there. The face's end came short of it: a steep face's
// last columns hold, lower in the same columns, the light of the wall the
// root gap shows; their centres lie on the face's line extended (a centre
// moved down a steep stripe stays within its line's tolerance), the face
// grows onto them, and the deeper end sets the root: too deep, the gap too
// narrow (noisy seed 44 frame 66: a wall of 4 points 0.090 mm beyond the
// other edge, the root 0.18 mm off at q 0.92). An edge is known to the
// band plus kWallBeyondEdgeColumns of its face's columns across the groove
// (the face's end lies in its last column or the next, and a steep face's
// column spans more of the groove's width). Measured (AccuracyRandom
// v_groove frames 0-71, seeds 20-45): on the frames reported ok the walls'
// mean offsets stay 0.021 mm or more inside that tolerance, the frame above
// 0.014 mm beyond it; a 2-point run 0.056 mm beyond (seed 29 frame 63,
// 0.12 mm off) lies as close as right frames' walls and is not told apart.
// Returns the largest excess of such a run's mean offset over the
// tolerance (mm; 0: none). Points from..to (between the faces' ends); s_lo,
// s_hi the edges across (t . p), col_lo, col_hi their faces' column
// pitches across.
constexpr double kWallBeyondEdgeColumns = 2.0;
double v_groove_wall_beyond_edge_mm(const Profile& pr, int from, int to, const Eigen::Vector2d& t,
                                    const Eigen::Vector2d& n_yz, const Eigen::Vector2d& x,
                                    double h_root, double s_lo, double s_hi, double col_lo,
                                    double col_hi, double tol_h, const SeamParams& p) {
  double worst = 0.0;
  for (const int side : {-1, +1}) {
    const double edge = side < 0 ? s_lo : s_hi;
    const double band = kWallAtEdgeRefs * p.noise_ref_mm;
    const double tol = band + kWallBeyondEdgeColumns * (side < 0 ? col_lo : col_hi);
    RunExtent run;
    double s_sum = 0.0;
    for (int i = from; i <= to; ++i) {
      const Eigen::Vector2d q = pr.yz(i);
      const double below = h_root - n_yz.dot(q - x);
      const double out = side * (t.dot(q) - edge);  // > 0: beyond this edge, away from the other
      if (below <= tol_h || out <= band) continue;
      run.add(out, below);
      s_sum += out;
    }
    if (!run.wall()) continue;
    worst = std::max(worst, s_sum / run.n - tol);
  }
  return worst;
}

// A root read without a gap (the faces' ends within root_gap_min_mm) is a
// closed groove: both lands' material lies below it, and no light can. A
// run below it by more than tol_h (kEdgeWallMinPoints or more points
// reaching farther down the groove than across) is a land wall seen through
// a gap the faces' ends did not show: their last columns hold that wall's
// light, the faces grew onto it, and the root was read at the faces'
// intersection, too deep (noisy seed 29 frame 63: a 0.15 mm gap read as
// none, a wall of 2 points 0.18-0.32 mm below, 0.12 mm off at q 0.69).
// Points from..to (between the faces' ends).
bool v_groove_wall_under_closed_root(const Profile& pr, int from, int to, const Eigen::Vector2d& t,
                                     const Eigen::Vector2d& n_yz, const Eigen::Vector2d& x,
                                     double h_root, double tol_h) {
  RunExtent run;
  for (int i = from; i <= to; ++i) {
    const Eigen::Vector2d q = pr.yz(i);
    const double below = h_root - n_yz.dot(q - x);
    if (below > tol_h) run.add(t.dot(q), below);
  }
  return run.wall();
}

// A root read without a gap whose faces took in, as their own last points,
// the light of a land wall seen through the gap: a steep face's end columns
// hold the other land's wall, lit below the gap's edge in the same columns,
// near the face's line extended, and the face grew onto it past the faces'
// intersection x (noisy tilted grooves: a 0.13-0.22 mm gap read as none, the
// root at x 0.12-0.20 mm too deep at q 0.6-0.8; the wall's points lie inside
// the faces' ranges, where v_groove_wall_under_closed_root does not look). A
// closed groove has the lands' material under x: light below it by more
// than tol_h (from..to: the faces' points and those between them), a run on
// one side of the groove's axis reaching farther down than across
// (RunExtent::wall), is such a wall. It hangs along the groove's normal from
// its edge, so its position across the groove is the edge's: on that side's
// face line, at the run's mean position across, the edge lies this high
// above x (along n_yz), and so may the root. Returns the larger side's
// height (0: no such run). AccuracyRandom tilted V-groove, seeds 20-65,
// frames 0-143: 3 noisy wrong answers refused (walls' edges 0.12-0.21 mm up),
// and 6 noisy, 1 hard ok frames 0.046-0.091 mm off (their edges 0.07-0.10).
double v_groove_wall_edge_height_mm(const Profile& pr, int from, int to, const Segment& a,
                                    const Segment& b, const Eigen::Vector2d& t,
                                    const Eigen::Vector2d& n_yz, const Eigen::Vector2d& x,
                                    double tol_h) {
  double h = 0.0;
  const bool a_plus = t.dot(a.centroid - x) > 0.0;  // face a lies on the +t side
  for (const int side : {-1, +1}) {
    RunExtent run;
    double d_sum = 0.0;
    for (int i = from; i <= to; ++i) {
      const Eigen::Vector2d q = pr.yz(i);
      const double below = -n_yz.dot(q - x), d = t.dot(q - x);
      if (below <= tol_h || side * d <= 0.0) continue;
      run.add(d, below);
      d_sum += d;
    }
    if (!run.wall()) continue;
    const Eigen::Vector2d& dir = (side > 0) == a_plus ? a.dir : b.dir;
    const double across = t.dot(dir);
    if (std::abs(across) < 1e-9) continue;
    h = std::max(h, std::abs(n_yz.dot(dir) * (d_sum / run.n) / across));
  }
  return h;
}

// A V root read without a gap (the faces' ends within root_gap_min_mm)
// whose faces' root-side columns hold a lit gap wall's light: a root gap
// the frame does not resolve. A wall seen through a narrow gap smears the
// stripe of the faces' last columns over many rows (their FWHM over
// kRootSmearRatio times the face's median; a face's own speckled widths
// stay under it but for single columns), and the faces' light runs on
// across the gap's columns without a lost one. The gap's edges lie
// somewhere along the smeared run: the root up to the height above the
// faces' intersection x (along n_yz) of the run's innermost point on that
// face. Returns the larger of the two faces' heights (0: fewer than
// kRootSmearRun smeared columns at both ends).
constexpr double kRootSmearRatio = 1.5;
constexpr int kRootSmearRun = 3;
double v_groove_smeared_root_mm(const Profile& pr, const Segment& a, const Segment& b,
                                const Eigen::Vector2d& x, const Eigen::Vector2d& n_yz) {
  double h = 0.0;
  for (const int side : {+1, -1}) {
    const Segment& s = side > 0 ? a : b;
    std::array<float, 64> w{};
    int n = 0;
    for (int i = s.first; i <= s.last && n < static_cast<int>(w.size()); ++i)
      w[static_cast<std::size_t>(n++)] = pr.width_px[static_cast<std::size_t>(i)];
    if (n < 2 * kRootSmearRun) continue;
    std::nth_element(w.begin(), w.begin() + n / 2, w.begin() + n);
    const double wide = kRootSmearRatio * w[static_cast<std::size_t>(n / 2)];
    const int end = side > 0 ? s.last : s.first, other = side > 0 ? s.first : s.last;
    int k = end, run = 0;
    while (k != other && pr.width_px[static_cast<std::size_t>(k)] > wide) {
      k -= side;
      ++run;
    }
    if (run < kRootSmearRun) continue;
    h = std::max(h, n_yz.dot(pr.yz(k + side) - x));
  }
  return h;
}

// A V root set below one face's end (the ends' heights differ beyond
// end_depth_tol_mm, and the root is taken at the deeper one's: a face that
// lost its last columns does not drag the root up its side). Whether the
// higher face lost them, the image says: were its surface to run on down to
// the root, its stripe would light the columns between its last point and
// the root's point on it (e_root) along its course (ImageLine: its row on
// column; within one FWHM of that row). A noisy frame has no dropout and
// speckle dims a column's light by a quarter or so, not to a fifth: a
// course that holds, over kCourseMinColumns or more such columns, under
// kCourseDarkFraction of the light the face's own last columns hold there
// (the median of its kCourseRefPoints points before its end), is where the
// face's surface ended: its end is its root edge, and the deeper face grew
// past its own edge onto a wall's light below (noisy tilted grooves, a
// 0.32-0.55 mm gap read 0.15-0.18 mm narrow, the root 0.13-0.20 mm too deep
// at q 0.55-0.93; the face's course 0.01-0.03 of its light; ok frames' 0.24
// or more). The root then lies up to that end's height. A hard frame's
// dropout over the root darkens the course too, and its deeper end may be
// right: not where the frame shows a dropout elsewhere (a top plate's hole,
// a face's dark top edge: v_groove_hidden_root_factor's evidence) and the
// course's own columns may hold one (v_groove_course_dropout). Seeds
// 20-65, frames 0-143 (AccuracyRandom tilted V-groove): refused 2 noisy
// wrong answers and 5 hard ok frames (of 1147), none noisy or clean; without
// that condition also 4 hard wrong answers, 7 hard ok frames. side +1: the
// face's end is its last point (the -y face), -1 its first. Returns the
// mean fraction over those columns (< 0: fewer columns, or no image).
constexpr double kCourseDarkFraction = 0.2;
constexpr int kCourseRefPoints = 8;
constexpr int kCourseMinColumns = 2;
double v_groove_course_light(const Profile& pr, const Segment& face, int side,
                             const Eigen::Vector2d& e_root) {
  const int end = side > 0 ? face.last : face.first;
  if (face.points() < kCourseRefPoints + 2) return -1.0;
  const ImageLine l = image_line(pr, face, side);
  if (!l.ok) return -1.0;
  const auto col = [&](int i) {
    return static_cast<double>(pr.column[static_cast<std::size_t>(i)]);
  };
  const auto band = [&](double c) {
    const double r = l.row(c);
    return column_light(pr, static_cast<int>(std::lround(c)),
                        static_cast<int>(std::floor(r - l.fwhm)),
                        static_cast<int>(std::ceil(r + l.fwhm)));
  };
  std::array<double, kCourseRefPoints> ref{};
  for (int j = 1; j <= kCourseRefPoints; ++j) {
    const double v = band(col(end - side * j));
    if (v < 0.0) return -1.0;
    ref[static_cast<std::size_t>(j - 1)] = v;
  }
  std::nth_element(ref.begin(), ref.begin() + kCourseRefPoints / 2, ref.end());
  const double full = ref[kCourseRefPoints / 2];
  if (!(full > 0.0)) return -1.0;
  // The root point's column: along the face's line, at the columns per mm
  // of its kCourseRefPoints last points.
  const int ref_i = end - side * kCourseRefPoints;
  const double ds = face.dir.dot(pr.yz(end) - pr.yz(ref_i));
  if (std::abs(ds) < 1e-9) return -1.0;
  const double c_root = col(end) + (col(end) - col(ref_i)) / ds * face.dir.dot(e_root - pr.yz(end));
  double sum = 0.0;
  int n = 0;
  for (double c = col(end) + side; side * (c_root - c) >= 0.5; c += side) {
    const double v = band(c);
    if (v < 0.0) return -1.0;
    sum += v / full;
    ++n;
  }
  return n >= kCourseMinColumns ? sum / n : -1.0;
}

// Whether a dropout may lie on the course v_groove_course_light reads (the
// columns from the face's end to the root's column): kDropoutEvidenceMm or
// more of them dark in a row (the width of lost columns that counts as a
// dropout in a top plate, v_hole), or all of them where the course is
// shorter. A dropout darkens its whole columns, every row: a column in it
// holds no profile point and no stripe's light (its brightest pixel within
// detect_peak of the column's median: what the extractor sees as no line).
// A face whose surface ended at its root edge leaves its course's band dark
// while the same columns hold the gap wall's or the deeper face's light
// below it (hard shiny frames: 255), or a column dark where the gap opens:
// no dropout's stretch. The dropout the frame shows elsewhere does not
// darken this course then, and a dark course is evidence the root is hidden
// (hard seeds 20-65, frames 0-143: 4 wrong answers refused and 2 ok frames
// of 1144; standing down on no dropout at all measures the same there).
// Where the image is not known, a dropout may lie there.
bool v_groove_course_dropout(const Profile& pr, const Segment& face, int side,
                             const Eigen::Vector2d& e_root) {
  const cv::Mat* img = pr.image;
  if (!img || img->empty() || (img->type() != CV_8UC1 && img->type() != CV_16UC1)) return true;
  const int end = side > 0 ? face.last : face.first;
  if (face.points() < kCourseRefPoints + 2 || !(pr.detect_peak > 0.0)) return true;
  const auto col = [&](int i) {
    return static_cast<double>(pr.column[static_cast<std::size_t>(i)]);
  };
  const int ref_i = end - side * kCourseRefPoints;
  const double ds = face.dir.dot(pr.yz(end) - pr.yz(ref_i));
  const double dc = col(end) - col(ref_i);
  if (std::abs(ds) < 1e-9 || std::abs(dc) < 1e-9) return true;
  // Lateral mm per column along the face's last points.
  const double mm_per_col =
      std::abs(pr.y_mm[static_cast<std::size_t>(end)] - pr.y_mm[static_cast<std::size_t>(ref_i)]) /
      std::abs(dc);
  if (!(mm_per_col > 0.0)) return true;
  const double c_root = col(end) + dc / ds * face.dir.dot(e_root - pr.yz(end));
  std::vector<double> v(static_cast<std::size_t>(img->rows));
  const auto first = pr.column.begin(), last = pr.column.begin() + pr.count;
  const auto dark = [&](int c) {
    if (c < 0 || c >= img->cols) return false;
    const auto it = std::lower_bound(first, last, static_cast<float>(c) - 0.5f);
    if (it != last && *it < static_cast<float>(c) + 0.5f) return false;  // a point: a line
    for (int r = 0; r < img->rows; ++r)
      v[static_cast<std::size_t>(r)] = img->type() == CV_8UC1
                                           ? static_cast<double>(img->at<std::uint8_t>(r, c))
                                           : static_cast<double>(img->at<std::uint16_t>(r, c));
    const double top = *std::max_element(v.begin(), v.end());
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return top - v[v.size() / 2] < pr.detect_peak;
  };
  // The columns v_groove_course_light reads.
  const int need = static_cast<int>(std::ceil(kDropoutEvidenceMm / mm_per_col));
  int columns = 0, run = 0, longest = 0;
  for (double c = col(end) + side; side * (c_root - c) >= 0.5; c += side) {
    ++columns;
    run = dark(static_cast<int>(std::lround(c))) ? run + 1 : 0;
    longest = std::max(longest, run);
  }
  return longest >= std::min(need, columns);
}

// Whether profile point j, between points a and b of a top plate's line
// (in column order), holds that plate's light moved off the line: its row
// within half the stripe's width (FWHM, the larger of a's and b's) of the
// row the plate has there (a's and b's rows, linear in the column).
// Speckle moves a peak inside the stripe's own light (on the noisy set up
// to 0.6 of that bound); a ghost or a reflection in a dropout's columns
// lies beyond it (mostly over four times as far). Where the width is unknown
// (0) no point counts.
bool v_groove_plate_light(const Profile& pr, int a, int b, int j) {
  const auto at = [](const std::vector<float>& v, int i) { return v[static_cast<std::size_t>(i)]; };
  const double half_width = 0.5 * std::max(at(pr.width_px, a), at(pr.width_px, b));
  const double span = at(pr.column, b) - at(pr.column, a);
  if (half_width <= 0.0 || span <= 0.0) return false;
  const double t = (at(pr.column, j) - at(pr.column, a)) / span;
  const double row = at(pr.row_px, a) + t * (at(pr.row_px, b) - at(pr.row_px, a));
  return std::abs(at(pr.row_px, j) - row) <= half_width;
}

// The widest stretch along a V-groove's top plate (its line through all
// its collinear pieces, ranges, on its own side of the groove: indices
// lo..hi; the other top plate is collinear too) that holds none of the
// plate's light: between two points on the line (within tol), the columns
// between them either empty or lit off the plate (v_groove_plate_light
// false: a ghost, a reflection). A top plate is lit near normal incidence,
// bright, and loses no column to its own faintness as a steep face does:
// such a stretch is a dropout (or a spatter's shadow). A column whose peak
// speckle moved beyond tol (up to three in a row on the noisy set) still
// holds the plate's light and ends the stretch. The stretch is searched
// from the groove's side (groove_side -1: the groove lies before lo, +1:
// after hi), not only from the line's first piece: a dropout beside the
// groove's top edge leaves the plate's first columns a piece too short to
// be a line (hard tilted grooves: 7 columns, then 8 dark), which is still
// the plate's light on its line.
double v_groove_plate_hole_mm(const Profile& pr, const Segment& line, const PieceRanges& ranges,
                              int lo, int hi, double tol, int groove_side) {
  int first = hi + 1, last = lo - 1;
  for (int k = 0; k < ranges.count; ++k) {
    if (ranges.last[k] < lo || ranges.first[k] > hi) continue;  // the other side's plate
    first = std::min(first, std::max(lo, ranges.first[k]));
    last = std::max(last, std::min(hi, ranges.last[k]));
  }
  if (last < first) return 0.0;  // no piece of the line on this side
  if (groove_side < 0)
    first = lo;
  else
    last = hi;
  // Segment::distance's and the dot product's arithmetic on the arrays
  // (the same bits).
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  const double cy = line.centroid.x(), cz = line.centroid.y(), dx = line.dir.x(), dy = line.dir.y();
  const auto off_line = [&](int i) { return std::abs(dx * (z[i] - cz) - dy * (y[i] - cy)) > tol; };
  const auto along = [&](int j, int from) {
    return std::abs(dx * (y[j] - y[from]) + dy * (z[j] - z[from]));
  };
  double widest = 0.0;
  int prev = -1;  // the last point on the line
  for (int i = first; i <= last; ++i) {
    if (off_line(i)) continue;
    if (prev >= 0) {
      int from = prev;  // the stretch's start: the last point holding the plate's light
      for (int j = prev + 1; j < i; ++j) {
        if (!v_groove_plate_light(pr, prev, i, j)) continue;
        widest = std::max(widest, along(j, from));
        from = j;
      }
      widest = std::max(widest, along(i, from));
    }
    prev = i;
  }
  return widest;
}

// The columns at a V-groove's top edge that lost the face's light to a
// dropout: the widest stretch (in columns, times the plate's column pitch:
// the face's depth between its points is no width) between two points on
// either line (within tol), walking from the face's top point (index
// face_top) away from the groove (step) to the first point on the plate's
// line, that holds kTopEdgeAirPoints or more points in the groove's open
// space over the face (in front of the face's line, behind the plate's, by
// more than tol). No surface lies there: that light is a reflection's (or
// spatter's), seen where the face's is not. A dropout darkens the stripe
// but not a reflection of it (the assumption of mark_reflections); a face
// too faint for the extractor leaves its columns empty (a ghost across
// such a face reads as a dropout too). Such a stretch is, as a hole inside
// a top plate is (v_groove_plate_hole_mm), evidence that the frame loses
// columns, and so that the root's may be lost too (hard seed 27 frame 67: a
// dropout over the -y face's top, 18 columns holding a ghost's flat run
// over the face, and another over the root read as a 0.60 mm root gap for
// a 0.07 mm one, the root 0.30 mm off at q 0.86). One such point is no run
// (spatter). 0 where no stretch holds them or no point of the plate's line
// is met.
constexpr int kTopEdgeAirPoints = 2;
double v_groove_top_edge_dark_mm(const Profile& pr, const Segment& plate, const Segment& face,
                                 int face_top, int step, double tol) {
  const auto col = [&](int i) {
    return static_cast<double>(pr.column[static_cast<std::size_t>(i)]);
  };
  const double pitch = column_pitch_mm(pr, plate);
  const Eigen::Vector2d n_face = normal_to_sensor(face.dir), n_plate = normal_to_sensor(plate.dir);
  double widest = 0.0;
  int lit = face_top;  // the last point on either line
  int air = 0;         // points since it in the groove's open space over the face
  for (int i = face_top + step; i >= 0 && i < pr.count; i += step) {
    const Eigen::Vector2d q = pr.yz(i);
    const bool on_plate = std::abs(plate.distance(q)) <= tol;
    if (!on_plate && std::abs(face.distance(q)) > tol) {
      air += n_face.dot(q - face.centroid) > tol && n_plate.dot(q - plate.centroid) < -tol;
      continue;
    }
    if (air >= kTopEdgeAirPoints) widest = std::max(widest, std::abs(col(i) - col(lit)) * pitch);
    if (on_plate) return widest;
    lit = i;
    air = 0;
  }
  return 0.0;
}

// A V face runs from the root up to its top plate: the face's line meets
// the plate's line at the groove's top edge, and the plate's light begins
// there (or farther out, where a dropout or the edge's shadow took the
// plate's first columns). A "face" whose line meets the plate's line well
// inside the plate's seen light, where that light says the plate is, is
// another light's line (a ghost of the other face on a hard tilted frame,
// its top 1.8 mm below the plate two columns beyond it: the root 0.25 mm
// off, reported ok). The plate's light begins at the nearest piece of the
// plate's own line: the first segment from index `from` stepping by `step`
// (away from the groove) of at least kTopPiecePoints points, within
// collinear_tol_deg of the plate's direction, its centroid within tol_on of
// the plate's line (a flat ghost or spatter piece lying across the plate's
// line over the groove is no plate: hard frames, 13-20 deg off it). Returns
// how far the meeting point W lies beyond that piece's groove-side end,
// into the plate, along it, beyond its tolerance (*tol_out): two columns
// (each end's column sampling) and kTopMeetSigmas of W's position along the
// plate from both lines' uncertainties at W (line_sigma_at, over the sine
// of their angle). <= 0 where the face meets its plate.
constexpr double kTopMeetSigmas = 3.0;
constexpr int kTopPiecePoints = 4;
double v_groove_top_overrun_mm(const Profile& pr, const SegmentList& sl, const Segment& face,
                               const Segment& plate, int from, int step, double tol_on,
                               const SeamParams& p, double* tol_out) {
  Eigen::Vector2d w;
  if (!intersect(face.centroid, face.dir, plate.centroid, plate.dir, &w)) return 0.0;
  int near = -1;
  for (int k = from; k >= 0 && k < sl.count && near < 0; k += step) {
    const Segment& g = sl.seg[static_cast<std::size_t>(k)];
    if (g.points() >= kTopPiecePoints &&
        angle_between(g.dir, plate.dir) <= p.collinear_tol_deg * kDegToRad &&
        std::abs(plate.distance(g.centroid)) <= tol_on)
      near = step > 0 ? g.first : g.last;
  }
  if (near < 0) return 0.0;
  // Along the plate, away from the groove (step: the plate's side).
  const Eigen::Vector2d away = step > 0 ? plus_y(plate.dir) : Eigen::Vector2d(-plus_y(plate.dir));
  const double sin_t = std::max(std::sin(angle_between(face.dir, plate.dir)), 0.1);
  const double sigma = std::hypot(line_sigma_at(face, w, p), line_sigma_at(plate, w, p)) / sin_t;
  const double tol = 2.0 * column_pitch_mm(pr, plate) + kTopMeetSigmas * sigma;
  if (tol_out) *tol_out = tol;
  return away.dot(w - pr.yz(near)) - tol;
}

// Butt: a step inside a plate's line that its points either side show
// together: the offset delta of the model r = c0 + c1 s + delta [past the
// split] fitted to the line's residuals r (clipped at 4 noise_ref) against
// s along it, at each split with at least kInnerStepWindow points either
// side (the line's kInnerStepEndPoints end points left out), counted where
// |delta| reaches min_step_mm and kStepSigmas times its standard error
// (the residuals' spread, speckle moving kJunctionCorrelatedColumns
// together). inner_step_mm compares 24-point means: a 0.04 mm step 48
// points from one end of a 280-point line is 2.9 of its sigmas there and 7
// of this fit's (a tilted hard frame out of sample, its seam's one lost
// column inside a plate's line, a 0.56 mm dropout hole taken as the gap,
// 6.4 mm off at q 0.63).
double inner_step_long_mm(const Profile& pr, const Segment& line, const PieceRanges& r,
                          const SeamParams& p) {
  const InnerPoints ip(r);
  const int lo = ip.lo, hi = ip.hi;
  if (hi - lo < 2 * kInnerStepWindow) return 0.0;
  const double clip = 4.0 * p.noise_ref_mm;
  // Totals over the used points: 1, s, s^2, r, r s, r^2.
  double t1 = 0.0, ts = 0.0, tss = 0.0, tr = 0.0, trs = 0.0, trr = 0.0;
  const auto for_each = [&](auto&& visit) {
    ip.for_each(r, [&](int i) {
      const Eigen::Vector2d x = pr.yz(i);
      visit(line.dir.dot(x - line.centroid), std::clamp(line.distance(x), -clip, clip));
    });
  };
  for_each([&](double sv, double rv) {
    t1 += 1.0;
    ts += sv;
    tss += sv * sv;
    tr += rv;
    trs += rv * sv;
    trr += rv * rv;
  });
  const double m = hi - lo;
  const double sd = std::sqrt(std::max(0.0, trr / m - (tr / m) * (tr / m)));
  // Running sums past the split (the right part): count, s, r.
  double rn = m, rs = ts, rr = tr, best = 0.0;
  int count = 0;
  for_each([&](double sv, double rv) {
    // The split before this point: the right part starts here.
    if (count >= kInnerStepWindow && m - count >= kInnerStepWindow) {
      // The indicator of the right part with 1 and s partialled out (h):
      // delta = sum(h r) / sum(h^2), its variance sd^2 / sum(h^2).
      const double det = t1 * tss - ts * ts;
      if (det > 0.0) {
        const auto proj = [&](double u1, double us, double v1, double vs) {
          return (u1 * (tss * v1 - ts * vs) + us * (t1 * vs - ts * v1)) / det;
        };
        const double hh = rn - proj(rn, rs, rn, rs);
        const double hr = rr - proj(rn, rs, tr, trs);
        if (hh > 0.0) {
          const double delta = hr / hh;
          const double se = sd * std::sqrt(kJunctionCorrelatedColumns / hh);
          if (std::abs(delta) >= std::max(p.min_step_mm, kStepSigmas * se))
            best = std::max(best, std::abs(delta));
        }
      }
    }
    rn -= 1.0;
    rs -= sv;
    rr -= rv;
    ++count;
  });
  return best;
}

// Butt: the widest stretch along a plate's line between consecutive points
// of one of its pieces that lie on it (within 3 noise_ref): columns the
// plate lost inside a piece the segmentation did not cut there (a gap of
// one column with a 0.03 mm mismatch, 3.5 mm from a junction chosen in
// its place).
// Only holes whose middle lies in the search window count (in_window(y)).
template <typename InWindow>
double inner_hole_mm(const Profile& pr, const Segment& line, const PieceRanges& r,
                     const SeamParams& p, const InWindow& in_window) {
  const double tol = 3.0 * p.noise_ref_mm;
  double widest = 0.0;
  for (int k = 0; k < r.count; ++k) {
    bool have = false;
    Eigen::Vector2d prev = Eigen::Vector2d::Zero();
    for (int i = r.first[k]; i <= r.last[k]; ++i) {
      const Eigen::Vector2d q = pr.yz(i);
      if (std::abs(line.distance(q)) > tol) continue;
      if (have && in_window(0.5 * (q.x() + prev.x())))
        widest = std::max(widest, std::abs(line.dir.dot(q - prev)));
      prev = q;
      have = true;
    }
  }
  return widest;
}

// Butt: the widest stretch along the plates (t) between consecutive
// surface points from plate a's last point to plate b's first: points on
// either plate's level or between the two levels (a pure step's lit face
// runs across the plates, so its points fill no lateral distance but leave
// none lacking either), within tol_h. Points deeper than both plates (a
// gap's wall below the lower plate, its bottom) are the gap's inside and
// do not count: a gap's stretch stays open however much of it is seen.
double widest_surface_spacing_mm(const Profile& pr, const Segment& a, const Segment& b,
                                 const Eigen::Vector2d& t, const Eigen::Vector2d& n, double tol_h) {
  double widest = 0.0, prev = t.dot(pr.yz(a.last));
  const double lo = std::min(n.dot(a.centroid), n.dot(b.centroid)) - tol_h;
  const double hi = std::max(n.dot(a.centroid), n.dot(b.centroid)) + tol_h;
  for (int i = a.last + 1; i <= b.first; ++i) {
    const Eigen::Vector2d q = pr.yz(i);
    const double h = n.dot(q);  // n points to the sensor: deeper is smaller
    if (i < b.first && (h < lo || h > hi)) continue;
    const double si = t.dot(q);
    widest = std::max(widest, std::abs(si - prev));
    prev = si;
  }
  return widest;
}

// Butt: the gap a frame can report. The profile samples the plates once
// per column, so the lateral distance it lacks points over is a whole
// number of columns; below one column the sub-column estimate comes only
// from the two end columns' light fractions (line_end), which speckle
// scatters by about half a column each. A butt gap narrower than one column
// pitch along the plates, or one over which the profile lacks less than a
// column (its surface points less than kNoLackColumns apart along the
// plates: a pure step's lit face between them, or its face's own columns
// lost), is below the frame's resolution: it is reported as
// 0, and the measured value, the widest gap the frame cannot tell from 0,
// raises *bound (SeamFeatures::hidden_gap_mm). A lit wall between the
// plates does not change it: a pure step's lit face is one.
constexpr double kNoLackColumns = 2.0;
double butt_gap_at_resolution(double gap_mm, double pitch_mm, double widest_spacing_mm,
                              double* bound) {
  if (!(pitch_mm > 0.0)) return gap_mm;
  if (!(gap_mm < pitch_mm) && !(widest_spacing_mm < kNoLackColumns * pitch_mm)) return gap_mm;
  *bound = std::max(*bound, gap_mm);
  return 0.0;
}

// Butt: a junction read with gap 0 whose step lies within the scatter of
// the plates' own points about their lines shows no joint: a butt joint is
// seen by its gap or by its step, and one under the lines' RMS is their
// roughness (speckle, a ghost's light pulling a stretch of centres), not
// an edge. Its split is where the segmentation parted one plate's light
// (hard butt-tilt seed 49 frame 2 of SEAMTRACK_VISION_FRAMES=144: a ghost
// widening 10 columns of one plate, split at a lost column, read as a step
// of 3 um at RMS 24 um, 0.88 mm off at q 0.66). Over the butt-tilt and
// pure-step frames reported ok and right with gap 0 (seeds 20-45, frames
// 0-143) the step is at least 3.8 times the larger RMS.
constexpr double kNoJointStepRms = 1.0;
bool no_joint_seen(double gap_mm, double mismatch_mm, const Segment& a, const Segment& b) {
  return gap_mm <= 0.0 && std::isfinite(mismatch_mm) &&
         std::abs(mismatch_mm) < kNoJointStepRms * std::max(a.rms_mm, b.rms_mm);
}

// Butt: where along the plates their junction lies, as far as the profile
// can tell. The segmentation splits a stripe where one line stops fitting,
// not where the plates meet: a 0.06 mm pure step under speckle of 0.017 mm
// RMS (its lit face's column kept: one stripe running on) was split 15
// columns past the step, 0.38 mm off at q 0.79. Moving the split by j points
// (j > 0: b's first j points to a's line, j < 0: a's last |j| to b's)
// changes the squared residuals by G(j) = sum(d_from^2 - d_to^2), the
// moved points' distances to the line they leave and the one they join:
// -sum(delta_i^2) + 2 sum(delta_i e_i) for points that belong where they
// were (delta_i the lines' offset there, e_i the noise), +sum(delta_i^2) +
// ... for points that belong to the other line. A location is in doubt
// unless its G lies more than kSplitSigmas times the noise of the
// difference, 2 sigma sqrt(c sum(delta_i^2)) over the points between it and
// the best location (sigma the lines' RMS, c kJunctionCorrelatedColumns:
// speckle moves about 3 columns together), below the best. Returns the
// farthest such location's distance along the plates from the split (at
// most kSplitDoubtMaxPoints and half of either line's points looked at; a
// longer misplaced stretch bends the line's fit: inner_step_mm).
constexpr int kSplitDoubtMaxPoints = 48;
constexpr double kSplitSigmas = 2.0;
double split_doubt_mm(const Profile& pr, const Segment& a, const Segment& b, const SeamParams& p) {
  const double sigma = std::max({a.rms_mm, b.rms_mm, p.noise_ref_mm / 3.0});
  const int na = std::min(kSplitDoubtMaxPoints, a.points() / 2);
  const int nb = std::min(kSplitDoubtMaxPoints, b.points() / 2);
  // Location j in [-na, nb] at index j + na: the cumulative G and
  // sum(delta^2) from the split (signed: negative on a's side).
  std::array<double, 2 * kSplitDoubtMaxPoints + 1> g{}, d2{};
  const Eigen::Vector2d split = 0.5 * (pr.yz(a.last) + pr.yz(b.first));
  const auto walk = [&](const Segment& from, const Segment& to, int first, int step, int n,
                        int sign) {
    const Eigen::Vector2d nrm(-from.dir.y(), from.dir.x());  // from's distance sign
    double gs = 0.0, ds = 0.0;
    for (int j = 1; j <= n; ++j) {
      const Eigen::Vector2d q = pr.yz(first + step * (j - 1));
      const double d_from = from.distance(q), d_to = nrm.dot(q - to.project(q));
      gs += d_from * d_from - d_to * d_to;
      ds += (d_from - d_to) * (d_from - d_to);
      g[static_cast<std::size_t>(na + sign * j)] = gs;
      d2[static_cast<std::size_t>(na + sign * j)] = sign * ds;
    }
  };
  walk(a, b, a.last, -1, na, -1);
  walk(b, a, b.first, +1, nb, +1);
  int best = na;
  for (int k = 0; k <= na + nb; ++k)
    if (g[static_cast<std::size_t>(k)] > g[static_cast<std::size_t>(best)]) best = k;
  double doubt = 0.0;
  for (int k = 0; k <= na + nb; ++k) {
    const auto uk = static_cast<std::size_t>(k), ub = static_cast<std::size_t>(best);
    const double noise =
        2.0 * sigma * std::sqrt(kJunctionCorrelatedColumns * std::abs(d2[uk] - d2[ub]));
    if (g[ub] - g[uk] > kSplitSigmas * noise) continue;
    const int j = k - na;
    if (j == 0) continue;
    const Eigen::Vector2d q = j < 0 ? pr.yz(a.last + j + 1) : pr.yz(b.first + j - 1);
    doubt = std::max(doubt, std::abs(a.dir.dot(q - split)));
  }
  return doubt;
}

}  // namespace

SeamMeasurement measure_seam(const Profile& pr, const SegmentList& sl, const LaserPlane& plane,
                             const SeamParams& p, SeamFeatures* features,
                             const SeamWindow* window) {
  SeamMeasurement m;
  m.joint = p.joint;
  m.status = SeamStatus::kNoSeam;
  SeamFeatures f;
  if (window && !window->valid()) {
    m.status = SeamStatus::kError;
    if (features) *features = f;
    return m;
  }
  // The search window: a candidate whose seam point lies outside is neither
  // the seam nor a competitor (no window: every candidate counts).
  const auto in_window = [&](double y_mm) { return !window || window->contains(y_mm); };
  const auto S = [&](int i) -> const Segment& { return sl.seg[static_cast<std::size_t>(i)]; };
  const double parallel_tol = p.parallel_tol_deg * kDegToRad;
  const double min_face = p.min_face_angle_deg * kDegToRad;
  const double collinear_tol = p.collinear_tol_deg * kDegToRad;

  Choice ch, ch_stepped;      // ch_stepped: butt junctions that show a step or a lit wall
  double hole_mm = 0.0;       // butt: the widest junction without a step (a dropout's hole?)
  bool only_stepped = false;  // butt: the seam chosen among the stepped junctions
  bool best_is_hole = false;  // butt: ch's junction is a hole (no step, scored by its width)
  Eigen::Vector2d point = Eigen::Vector2d::Zero(), edge_a = point, edge_b = point, n_yz(0.0, -1.0);
  // A figure the joint does not define stays NaN (unknown, never 0): butt
  // gives gap and mismatch, lap the mismatch (step height), v_groove the root
  // gap and the width, fillet neither.
  constexpr double kUndefined = std::numeric_limits<double>::quiet_NaN();
  double gap = kUndefined, mismatch = kUndefined, width = kUndefined, q_geom = 1.0,
         end_asymmetry = 0.0;
  double edge_missing_columns = 0.0;
  double gap_clutter = 0.0;  // butt, v_groove: points in the gap that no gap can show
  double q_clutter = 1.0;
  double sigma_a = 0.0, sigma_b = 0.0;  // direction uncertainty of the two feature lines, rad
  Segment line_a, line_b;          // the two main feature lines, through their collinear pieces
  PieceRanges ranges_a, ranges_b;  // ...and those pieces' index ranges
  Segment plate_a, plate_b;        // v_groove: the top plates, through their collinear pieces
  PieceRanges ranges_pa, ranges_pb;
  double plates_alpha = 0.0, plates_sigma = -1.0;  // v_groove: from the top plates (rad; < 0: none)
  bool exclude_gap = false;
  // butt: the stretch the support leaves out, the gap's edges, or beyond
  // an edge a wall gives, that plate's first seen point (wall_reaches_plate)
  Eigen::Vector2d support_ex_a = point, support_ex_b = point;

  switch (p.joint) {
    case JointType::kButt:
    case JointType::kLap: {
      // Butt: the pieces of a lit gap wall between two plates are neither
      // plates nor a junction (two pieces of one wall are parallel: they
      // would compete with the joint).
      std::array<bool, kMaxSegments> wall_piece{};
      if (p.joint == JointType::kButt) {
        for_each_plate_pair(pr, sl, p, [&](int i, int j) {
          for (int k = i + 1; k < j; ++k)
            if (usable(S(k), p)) wall_piece[static_cast<std::size_t>(k)] = true;
        });
      }
      const auto consider_pair = [&](int i, int j) {
        if (wall_piece[static_cast<std::size_t>(i)] || wall_piece[static_cast<std::size_t>(j)])
          return;
        const Segment &a = S(i), &b = S(j);
        if (angle_between(a.dir, b.dir) > parallel_tol) return;
        const Eigen::Vector2d t = plus_y(plus_y(a.dir) + plus_y(b.dir)).normalized();
        const Eigen::Vector2d nrm = normal_to_sensor(t);
        const Eigen::Vector2d g = start_edge(pr, b) - end_edge(pr, a);
        const double along = g.dot(t);
        if (along < -0.1) return;  // overlapping pieces are not two plates
        // Lap: the upper plate ends in an edge, where the profile jumps
        // (farther than a chain's max_jump_mm: the edge's shadow) or runs
        // down the lit edge face (a line of its own, for_each_plate_pair
        // pairs across it). Two lines that meet point to point in one
        // chain are one surface the segmenter split: a lap plate bent by
        // its roughness was read as a step 5.3 mm from the upper plate's
        // edge (CrossRender.ALapPlateSplitByItsRoughnessIsNoStep).
        if (p.joint == JointType::kLap && contiguous(pr, a, b)) return;
        // Butt: a contiguous split's step is its offset where the lines
        // meet (their centroids' offset grows with the angle between two
        // long lines: a kink 1.4 mm from the seam read as a 0.11 mm step).
        const double step = p.joint == JointType::kButt && contiguous(pr, a, b)
                                ? junction_offset_mm(pr, a, b)
                                : std::abs(nrm.dot(b.centroid - a.centroid));
        double score = p.joint == JointType::kButt ? std::max(along, step) : step;
        if (score < p.min_step_mm) return;
        // Butt: whether the pair shows a step; a hole without one is
        // evidence of dropouts in this frame, inside the window or not.
        const bool stepped =
            p.joint == JointType::kButt && (butt_junction_stepped(pr, a, b, wall_piece, i, j, p) ||
                                            wall_across_clutter(pr, sl, a, b, i, j, p));
        // Butt: a junction without a step is only as wide as the stretch
        // without plate surface between the two lines (points at either
        // plate's level are plate, not gap): a speckle kink cut out of one
        // plate (9 points at its level) scored its length as a 0.23 mm gap.
        bool hole = false;  // butt: a junction scored by its width alone
        if (p.joint == JointType::kButt && !stepped) {
          const double open =
              std::min(along, widest_surface_spacing_mm(pr, a, b, t, nrm, 3.0 * p.noise_ref_mm));
          hole = open >= step;
          score = std::max(open, step);
          if (score < p.min_step_mm) return;
        }
        if (p.joint == JointType::kButt && !stepped) {
          // A dropout loses columns: the hole is the widest run of columns
          // without a profile point between the two lines' ends (plus the
          // half columns to the edges), not their distance, which a short
          // speckled piece of plate between them (6 points at plate level)
          // made a 0.14 mm "hole" and the seam refused as beside a dropout.
          float widest = 0.0f;
          for (int k = a.last; k < b.first; ++k)
            widest = std::max(widest, std::abs(pr.column[static_cast<std::size_t>(k + 1)] -
                                               pr.column[static_cast<std::size_t>(k)]) -
                                          1.0f);
          hole_mm = std::max(hole_mm, std::min(along, (widest + 1.0f) * column_pitch_mm(pr, a)));
        }
        if (window) {
          // Butt: the edges' midpoint; lap: the upper plate's edge (the
          // inner corner lies below it along the plates' normal).
          const Eigen::Vector2d ea = end_edge(pr, a), eb = start_edge(pr, b);
          const double y = p.joint == JointType::kButt              ? 0.5 * (ea.x() + eb.x())
                           : nrm.dot(a.centroid - b.centroid) > 0.0 ? ea.x()
                                                                    : eb.x();
          if (!in_window(y)) return;
          // Lap: inside a window a candidate stands alone (no competitor
          // lowers q_unique), so it must be a junction between two
          // surfaces: lines that share profile points beyond the one
          // breakpoint a split leaves in both are one bent surface the
          // segmenter split. Butt scores such a split by the lines' offset
          // where they meet (contiguous), with or without a window (a kink
          // 1.0 mm from the seam on hard butt 001 has none; a 0.24 mm step
          // whose lines share points is a step).
          if (p.joint == JointType::kLap && a.last > b.first) return;
        }
        keep_best(ch, score, i, j);
        if (ch.a == i && ch.b == j) best_is_hole = hole;
        if (stepped) keep_best(ch_stepped, score, i, j);
      };
      for_each_plate_pair(pr, sl, p, consider_pair);
      if (p.joint == JointType::kButt) for_each_pair_across_clutter(pr, sl, p, consider_pair);
      if (p.joint == JointType::kButt) {
        // A butt joint has one junction, and only the seam can offset the
        // plates: when a junction shows a step (or a lit wall), holes
        // without one (dropouts on a plate) are not the seam and do not
        // compete with it. Otherwise every junction competes.
        only_stepped = ch_stepped.found;
        if (only_stepped) ch = ch_stepped;
        if (ch.found) add_hidden_competitors(pr, sl, p, in_window, only_stepped, ch);
      }
      if (!ch.found) break;
      Segment a = extend_collinear(pr, sl, ch.a, -1, p, &sigma_a, &ranges_a),
              b = extend_collinear(pr, sl, ch.b, +1, p, &sigma_b, &ranges_b);
      // Butt: a plate's seam-side end points off its line are not its
      // (a saturated stripe at a step reads the two plates' light as one
      // point between their levels; its projection moved the edge by a
      // tenth of a millimetre on a noisy pure step).
      if (p.joint == JointType::kButt) {
        resolve_overlap(pr, a, b);
        hand_over_split(pr, a, b);
        const int a_outer = a.last, b_outer = b.first;
        a = trim_outliers(pr, a, +1);
        b = trim_outliers(pr, b, -1);
        // A lit wall's points at a plate's end (end_past_wall_run) leave it;
        // neither plate grows back into them below.
        const int a_own = end_past_wall_run(pr, a, +1, a_outer, b, b.first);
        const int b_own = end_past_wall_run(pr, b, -1, b_outer, a, a.last);
        const bool a_wall_run = a_own != a.last, b_wall_run = b_own != b.first;
        if (a_wall_run) set_end_point(pr, a, +1, a_own);
        if (b_wall_run) set_end_point(pr, b, -1, b_own);
        // The segmentation's split may leave a plate's last columns at the
        // start of the other plate's range (trimmed above: they lie off its
        // line): points on a plate's line beyond its end rejoin it
        // (grow_to_seam). A plate's edge is read from its seam-side point in
        // the range (on its line: trim_outliers), not from its first inlier
        // of the segmentation's refit, which an outlier near the end moved
        // 0.19 mm into the plate on a noisy pure step.
        if (!a_wall_run) a = grow_to_seam(pr, a, +1, b_wall_run ? b_outer : b.first);
        if (!b_wall_run) b = grow_to_seam(pr, b, -1, a_wall_run ? a_outer : a.last);
        if (!a_wall_run) a = reclaim_end(pr, a, +1, b_wall_run ? b_outer : b.first);
        if (!b_wall_run) b = reclaim_end(pr, b, -1, a_wall_run ? a_outer : a.last);
        // A lit wall hanging from a plate's own edge moves its last columns'
        // centres deeper (grow_under_own_wall): they rejoin it.
        if (!a_wall_run)
          a = grow_under_own_wall(pr, a, +1, b_wall_run ? b_outer : b.first, b.first);
        if (!b_wall_run) b = grow_under_own_wall(pr, b, -1, a_wall_run ? a_outer : a.last, a.last);
        // Grown back to abut, the ranges are handed over again: trim_outliers
        // takes at most three points off a range's end, and a range whose
        // fourth still lies on the other plate's line keeps it (a smeared
        // point between the segmentation's two ranges kept hand_over_split
        // off them: hard pure step seed 31 frame 80, the step's column read
        // as the lower plate's, 0.106 mm off at q 0.59).
        if (!a_wall_run && !b_wall_run) hand_over_split(pr, a, b);
        a.end = a.project(pr.yz(a.last));
        b.start = b.project(pr.yz(b.first));
      }
      line_a = a;
      line_b = b;
      if (p.joint == JointType::kButt) {
        f.inner_step_mm =
            std::max(inner_step_mm(pr, a, ranges_a, p), inner_step_mm(pr, b, ranges_b, p));
        ch.runner_up = std::max(ch.runner_up, f.inner_step_mm);
        // A chosen hole shows no step: it may be a dropout on one plate. A
        // step inside a plate's line, however small (inner_step_long_mm), is
        // the seam's signature that the hole lacks: the two are equal
        // candidates (q_unique 0), the frame cannot tell which is the seam.
        if (!only_stepped && best_is_hole) {
          const double step_in = std::max({f.inner_step_mm, inner_step_long_mm(pr, a, ranges_a, p),
                                           inner_step_long_mm(pr, b, ranges_b, p)});
          f.inner_step_mm = step_in;
          if (step_in > 0.0) ch.runner_up = std::max(ch.runner_up, ch.score);
        }
        // A chosen hole (no step, scored by its width) is a stretch without
        // plate surface; one inside either plate's line as wide (within a
        // column) is the same evidence, and the seam may be either.
        if (!only_stepped && best_is_hole) {
          const double hole_in = std::max(inner_hole_mm(pr, a, ranges_a, p, in_window),
                                          inner_hole_mm(pr, b, ranges_b, p, in_window));
          const double pitch = std::max(column_pitch_mm(pr, a), column_pitch_mm(pr, b));
          if (hole_in >= p.min_step_mm && hole_in >= ch.score - pitch)
            ch.runner_up = std::max(ch.runner_up, std::min(hole_in, ch.score));
        }
      }
      const Eigen::Vector2d t = plus_y(plus_y(a.dir) + plus_y(b.dir)).normalized();
      n_yz = normal_to_sensor(t);
      q_geom = std::max(0.0, 1.0 - angle_between(a.dir, b.dir) / parallel_tol);
      if (p.joint == JointType::kButt) {
        f.butt_geometry.parallel = q_geom;
        // A plate end that uncertain moves the seam by up to half of it:
        // the hidden edge's ramp (kHiddenSeamMaxMm).
        // Likewise where the stripe runs on from one plate into the other
        // (contiguous: no lost column locates the junction) and the plates
        // may meet elsewhere than at the split (split_doubt_mm; moving the
        // split moves both edges).
        const double moved = contiguous(pr, a, b) ? split_doubt_mm(pr, a, b, p) : 0.0;
        // A plate end that a spot of light on its line covers (faded_end_run_mm)
        // lies at either end of the spot.
        const double u =
            std::max({off_line_end_mm(pr, a, +1), off_line_end_mm(pr, b, -1), 2.0 * moved,
                      faded_end_run_mm(pr, a, +1), faded_end_run_mm(pr, b, -1)});
        f.butt_geometry.end_doubt =
            std::clamp((kHiddenSeamMaxMm - 0.5 * u) / (0.5 * kHiddenSeamMaxMm), 0.0, 1.0);
        q_geom *= f.butt_geometry.end_doubt;
      }
      // a is the -y plate when the profile runs along +y.
      const bool a_is_minus = a.centroid.x() < b.centroid.x();
      const Segment& minus = a_is_minus ? a : b;
      const Segment& plus = a_is_minus ? b : a;
      const LineEnd end_a = line_end(pr, a, +1), start_b = line_end(pr, b, -1);
      edge_a = end_a.point;
      edge_b = start_b.point;
      f.end_cut_by_roi = ends_at_roi_edge(pr, a.last, +1) || ends_at_roi_edge(pr, b.first, -1);
      if (p.joint == JointType::kButt) {
        // A lit gap wall between the plates (is_gap_wall) starts at its
        // plate's top edge: that edge is where the wall's line meets the
        // plate's, not the plate's last column, whose light the wall's
        // stripe in the next column smears.
        bool wall_edge_a = false, wall_edge_b = false;  // an edge where a wall meets its plate
        std::optional<Eigen::Vector2d> wall_deepest;    // the walls' deepest seen point
        int deepest_piece = -1, deepest_i = -1;         // ...its wall piece and profile point
        // The wall pieces' profile range (their first and last points).
        int wall_first = std::numeric_limits<int>::max(), wall_last = -1;
        for (int w = ch.a + 1; w < ch.b; ++w) {
          const Segment& wall = S(w);
          if (!usable(wall, p) || !wall_piece_in_gap(pr, a, wall, b, p)) continue;
          wall_first = std::min(wall_first, wall.first);
          wall_last = std::max(wall_last, wall.last);
          for (int i = wall.first; i <= wall.last; ++i) {
            const Eigen::Vector2d q = pr.yz(i);
            if (!wall_deepest || n_yz.dot(q) < n_yz.dot(*wall_deepest)) {
              wall_deepest = q;
              deepest_piece = w;
              deepest_i = i;
            }
          }
          Eigen::Vector2d x;
          if (wall_meets(pr, a, wall, a.end, &x)) {
            edge_a = x;
            f.gap_wall = true;
            wall_edge_a = true;
          }
          if (wall_meets(pr, b, wall, b.start, &x)) {
            edge_b = x;
            f.gap_wall = true;
            wall_edge_b = true;
          }
        }
        if (wall_edge_a != wall_edge_b && wall_deepest) {
          // The wall followed in the image beyond its profile points
          // (wall_traced_deepest), short of the other plate's end column.
          const Segment& other = wall_edge_a ? b : a;
          const int other_end = wall_edge_a ? other.first : other.last;
          const double fwhm = std::max(median_width_px(pr, a, +1), median_width_px(pr, b, -1));
          const std::optional<Eigen::Vector2d> traced = wall_traced_deepest(
              pr, S(deepest_piece), deepest_i,
              static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(other_end)])), fwhm);
          if (traced && n_yz.dot(*traced) < n_yz.dot(*wall_deepest)) wall_deepest = traced;
        }
        if (wall_edge_a != wall_edge_b && wall_deepest)
          f.wall_ray_edge_mm = wall_ray_edge_mm(p, t, wall_edge_a ? a : b, wall_edge_a ? b : a,
                                                wall_edge_a ? edge_a : edge_b,
                                                wall_edge_a ? edge_b : edge_a, *wall_deepest);
        // Where the trace leaves room for a dropout, the wall piece's course
        // is read again with the line's span at its slope
        // (wall_reread_deepest): only where the dropout-room gate acts (it
        // bounds nothing else), from the edges as they are here.
        const Eigen::Vector2d reread_edge_a = edge_a, reread_edge_b = edge_b;
        const auto reread_wall = [&, wall_deepest]() {
          if (wall_edge_a == wall_edge_b || !wall_deepest || deepest_piece < 0) return;
          const auto col = [&](int i) {
            return static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(i)]));
          };
          const double fwhm = std::max(median_width_px(pr, a, +1), median_width_px(pr, b, -1));
          const std::optional<Eigen::Vector2d> again = wall_reread_deepest(
              pr, S(deepest_piece), deepest_i, col(wall_edge_a ? a.last : b.first),
              col(wall_edge_a ? b.first : a.last), fwhm, column_pitch_mm(pr, wall_edge_a ? a : b));
          if (!again || !(n_yz.dot(*again) < n_yz.dot(*wall_deepest))) return;
          f.wall_ray_edge_mm =
              wall_ray_edge_mm(p, t, wall_edge_a ? a : b, wall_edge_a ? b : a,
                               wall_edge_a ? reread_edge_a : reread_edge_b,
                               wall_edge_a ? reread_edge_b : reread_edge_a, *again);
          f.gap_wall_reread = true;
        };
        // No wall piece between the plates: a lit wall the extractor
        // dropped is followed in the image from its plate's end
        // (image_wall_deepest); one plate's only (both: light that is no
        // one wall). Its rays bound only the dropout room (below), so it is
        // followed only where that gate acts, from the edges as they are
        // here (the hidden-edge rule below may move the lower one).
        const bool image_wall_wanted = !f.gap_wall && wall_last < 0;
        const Eigen::Vector2d image_wall_edge_a = edge_a, image_wall_edge_b = edge_b;
        const auto follow_image_wall = [&]() {
          const double fwhm = std::max(median_width_px(pr, a, +1), median_width_px(pr, b, -1));
          const auto col = [&](int i) {
            return static_cast<int>(std::lround(pr.column[static_cast<std::size_t>(i)]));
          };
          const std::optional<Eigen::Vector2d> from_a =
              image_wall_deepest(pr, a, +1, b, col(b.first), fwhm, n_yz, p);
          const std::optional<Eigen::Vector2d> from_b =
              image_wall_deepest(pr, b, -1, a, col(a.last), fwhm, n_yz, p);
          if (from_a.has_value() != from_b.has_value()) {
            f.wall_ray_edge_mm = wall_ray_edge_mm(p, t, from_a ? a : b, from_a ? b : a,
                                                  from_a ? image_wall_edge_a : image_wall_edge_b,
                                                  from_a ? image_wall_edge_b : image_wall_edge_a,
                                                  from_a ? *from_a : *from_b);
            f.gap_wall_image = true;
          }
        };
        // The lower plate's edge may be hidden: the nearer plate's edge
        // shadows it from the laser or hides it from the camera (a ray past
        // that edge meets the lower plate short of the lower edge). Then the
        // lower plate's last lit and seen column ends where that ray meets
        // it, and the frame cannot tell the gap: anything from 0 to the
        // hidden stretch. The edge is taken at gap 0 (a pure step: the
        // nearer edge's foot on the lower plate, docs/conventions.md, "The seam point and its
        // angle"'s midpoint then lies at the step), so the seam point is off by at most half the
        // hidden stretch (SeamFeatures::hidden_gap_mm).
        {
          const bool a_upper = n_yz.dot(a.centroid - b.centroid) > 0.0;
          const Segment& lower = a_upper ? b : a;
          const Eigen::Vector2d upper_edge = a_upper ? edge_a : edge_b;
          Eigen::Vector2d& lower_edge = a_upper ? edge_b : edge_a;
          // Along t, from the foot towards the lower plate's side.
          const double towards_lower = a_upper ? 1.0 : -1.0;
          const Eigen::Vector2d foot = lower.project(upper_edge);
          double hidden = 0.0;  // the stretch of the lower plate the rays past the edge miss
          for (const Eigen::Vector2d& origin : {p.laser_origin_yz_mm, p.camera_yz_mm}) {
            Eigen::Vector2d x;
            if (intersect(origin, upper_edge - origin, lower.centroid, lower.dir, &x))
              hidden = std::max(hidden, towards_lower * t.dot(x - foot));
          }
          const double seen = towards_lower * t.dot(lower_edge - foot);
          const LineEnd& le = a_upper ? start_b : end_a;
          const double pitch = column_pitch_mm(pr, lower);
          // A step's column holds both plates' light at two rows (the upper
          // plate's part up to its edge, the lower plate's beyond the rays'
          // stop), and the extractor drops it: each end then lies anywhere
          // in the missing column, not where line_end puts it (which reads
          // an empty next column). Gap 0 (a pure step) fits where the upper
          // edge u and the lower plate's visible start l = u + hidden can
          // both lie in their intervals; u is then taken in the middle of
          // where both hold, the lower edge at its foot (the seam midway up
          // the step). A gap of up to the missing columns looks the same:
          // at most one column is taken for a step's (kMaxStepMissingColumns).
          // Where the two plates' end columns are neighbours, each end column
          // holds the other plate's light at another row too, which
          // line_end's light fraction does not know: each end is taken as
          // known to half a column (kStepEndSpreadColumns).
          constexpr int kMaxStepMissingColumns = 1;
          constexpr double kSpeckleDarkColumns = 1.0;
          constexpr double kStepEndSpreadColumns = 0.5;
          const Segment& upper = a_upper ? a : b;
          const LineEnd& ue = a_upper ? end_a : start_b;
          const int u_last = a_upper ? upper.last : upper.first;
          const int l_first = a_upper ? lower.first : lower.last;
          const int missing =
              static_cast<int>(std::lround(std::abs(pr.column[static_cast<std::size_t>(l_first)] -
                                                    pr.column[static_cast<std::size_t>(u_last)]))) -
              1;
          const double pitch_u = column_pitch_mm(pr, upper);
          // Along t, positive from the upper plate towards the lower one.
          const auto s_of = [&](const Eigen::Vector2d& x) { return towards_lower * t.dot(x); };
          const double s_ue = s_of(ue.point), s_le = s_of(lower_edge);
          const double s_ul = s_of(pr.yz(u_last)), s_lf = s_of(pr.yz(l_first));
          const double sp_u = missing == 0 ? std::max(ue.spread_mm, kStepEndSpreadColumns * pitch_u)
                                           : ue.spread_mm,
                       sp_l = missing == 0 ? std::max(le.spread_mm, kStepEndSpreadColumns * pitch)
                                           : le.spread_mm;
          double u_lo = s_ue - sp_u, u_hi = s_ue + sp_u;
          double l_lo = s_le - sp_l, l_hi = s_le + sp_l;
          // An end column that line_end reads as full (its end beyond the
          // column) may end anywhere in the missing column; one it reads as
          // partly covered ends in itself.
          const double full_tol = 0.25 * pitch_u;
          // One missing column between the plates: a step's holds light (at
          // least kStepColumnMinFraction of a full column's: a gap's is dark),
          // where the image is known.
          constexpr double kStepColumnMinFraction = 0.5;
          // A lit wall below the plates in the missing column
          // (wall_below_step_fraction): from this fraction of a full column.
          // Over the pure-step sets (seeds 20-45, 1529 lit step columns,
          // speckle and a steep step face included) the excess stays at most
          // 0.12; a wall seen in the column gives 0.18-0.38.
          constexpr double kWallBelowMinFraction = 0.15;
          bool lit_between = true, lit_read = false;
          if (missing >= 1 && missing <= kMaxStepMissingColumns) {
            const int side_u = a_upper ? +1 : -1;  // from the upper plate towards the lower
            const int u_prev = u_last - side_u, l_next = l_first + side_u;
            if (u_prev >= 0 && u_prev < pr.count && l_next >= 0 && l_next < pr.count) {
              for (int k = 1; k <= missing && lit_between; ++k) {
                const double fr =
                    step_column_fraction(pr, u_last, u_prev, l_first, l_next, k, missing);
                if (fr >= 0.0) {
                  lit_between = fr >= kStepColumnMinFraction;
                  lit_read = lit_between;
                }
                // A lit wall below the plates there: a gap's column, however
                // much light it holds at the plates' rows.
                if (wall_below_step_fraction(pr, u_last, u_prev, l_first, l_next, k, missing) >=
                    kWallBelowMinFraction)
                  lit_between = lit_read = false;
              }
            }
          }
          // A profile point in the missing column, left out of both lines
          // (the two plates' light merged there: smeared, off both lines), or
          // the column's light read at the two plates' rows (lit_read), says
          // the column is lit, a step's: each end may then lie anywhere in
          // it, whatever line_end reads from its own end column (speckle
          // varies a column's light by more than its four neighbours show; a
          // dim end column read as partly covered left a lit step column's
          // intervals disjoint by 2-15 um and a pure step reported with a
          // gap of 0.08-0.12 mm).
          const bool seen_between = std::abs(l_first - u_last) > 1 || lit_read;
          if (missing >= 1 && missing <= kMaxStepMissingColumns) {
            if (seen_between || s_ue - s_ul >= 0.5 * pitch_u - full_tol) {
              u_lo = std::min(u_lo, s_ul + 0.5 * pitch_u);
              u_hi = std::max(u_hi, s_ul + (0.5 + missing) * pitch_u);
            }
            if (seen_between || s_lf - s_le >= 0.5 * pitch - full_tol) {
              l_lo = std::min(l_lo, s_lf - (0.5 + missing) * pitch);
              l_hi = std::max(l_hi, s_lf - 0.5 * pitch);
            }
          }
          const double h = std::max(0.0, hidden);
          const double lo = std::max(u_lo, l_lo - h), hi = std::min(u_hi, l_hi - h);
          // Gap 0 is tested whatever the shadow's length: without one (little
          // tilt, a small mismatch) a lit step column between the plates
          // still holds both plates' light, and reading its two ends from
          // line_end alone reported a step with a gap of one column.
          const bool step_fits = !f.gap_wall && missing >= 0 && missing <= kMaxStepMissingColumns &&
                                 lit_between && lo <= hi;
          if (step_fits) {
            const double s_u = 0.5 * (lo + hi);
            Eigen::Vector2d& u_edge = a_upper ? edge_a : edge_b;
            u_edge = upper.project(ue.point) +
                     upper.dir * ((s_u - s_ue) * towards_lower / (t.dot(upper.dir)));
            lower_edge = lower.project(u_edge);
            // The frame cannot tell gap 0 from any gap up to the farthest
            // the lower plate's visible start may lie beyond the nearest
            // the upper edge may lie (the rays' shadow and both intervals).
            f.hidden_gap_mm = std::max(0.0, l_hi - u_lo);
          } else if (hidden > 0.5 * pitch && seen <= hidden + le.spread_mm) {
            // The lower plate's end is where the rays stop it (within its
            // end's spread, line_end) and that lies short of the foot by
            // more than half a column: hidden. An edge seen beyond it is
            // the edge.
            f.hidden_gap_mm = std::max(0.0, seen);
            lower_edge = foot;
          } else if (hidden > 0.5 * pitch && !f.gap_wall &&
                     s_lf - (u_hi + h) <= (0.5 + kSpeckleDarkColumns) * pitch) {
            // Speckle's grain spans about two columns: it can darken the
            // column where the shadow ends and dim the next (read as partly
            // covered). A lower plate whose first point lies within half a
            // column plus kSpeckleDarkColumns of the farthest the shadow may
            // end (u_hi + hidden) may start where the rays stop it, or a gap
            // that narrow may lie beyond the shadow: the edge seen stays the
            // edge (a gap of 0.064 mm beyond a 0.051 mm shadow read as a step
            // was 39 um off), but the frame cannot tell gap 0 from it, and
            // q_geometry falls with hidden_gap_mm (a pure step read as a
            // 0.22 mm gap was 69 um off at q 1.0).
            f.hidden_gap_mm = std::max(0.0, seen);
          }
        }
        point = 0.5 * (edge_a + edge_b);
        gap = std::max(0.0, (edge_b - edge_a).dot(t));
        // Light in every column between the edges, no wall read from it:
        // gap 0 is not excluded (lit_stretch_gap_mm).
        if (!f.gap_wall && wall_last < 0)
          f.hidden_gap_mm =
              std::max(f.hidden_gap_mm, lit_stretch_gap_mm(pr, a, b, edge_a, edge_b, t, n_yz));
        // A plate's columns lost beyond an edge a wall gives are that
        // plate's, not missing support at the seam: the edge is known.
        support_ex_a = wall_edge_a && t.dot(a.end) < t.dot(edge_a) ? a.end : edge_a;
        support_ex_b = wall_edge_b && t.dot(b.start) > t.dot(edge_b) ? b.start : edge_b;
        // Along the seam normal, positive when the +y plate lies farther from the sensor.
        mismatch = n_yz.dot(minus.centroid - plus.centroid);
        exclude_gap = true;
        // A tracker's prior: a dark stretch wider than the track's gap is
        // the gap beside a dropout, if the prediction tells which end is
        // the gap's edge (SeamWindow). The other edge is where the other
        // plate's line lies the track's gap beyond it (a mismatch keeps its
        // depth). edge_a / edge_b stay the stretch's ends (the dropout's
        // columns are not missing support); what the gap may show is judged
        // between the gap's own edges.
        Eigen::Vector2d gap_a = edge_a, gap_b = edge_b;
        int dropout_side = 0;  // +1: beyond gap_b (on b), -1: before gap_a (on a)
        if (window && window->has_prior()) {
          const double g = window->expected_gap_mm;
          // Where along the plates (s = t . p) a plate's line reaches s.
          const auto on_line = [&](const Segment& l, double s_at) {
            const double td = t.dot(l.dir);
            return std::abs(td) > 1e-9
                       ? Eigen::Vector2d(l.centroid + l.dir * ((s_at - t.dot(l.centroid)) / td))
                       : Eigen::Vector2d(l.centroid);
          };
          if (gap > g + SeamWindow::kPriorGapTolMm + 0.1 * g) {
            const Eigen::Vector2d b_from_a = on_line(b, t.dot(edge_a) + g);
            const Eigen::Vector2d a_from_b = on_line(a, t.dot(edge_b) - g);
            const Eigen::Vector2d at_a = 0.5 * (edge_a + b_from_a),
                                  at_b = 0.5 * (a_from_b + edge_b);
            // Three readings: the gap at a's edge, at b's, or the whole
            // stretch (both edges moved: the gap itself widened, or
            // dropouts on both sides). One edge's reading is taken if it
            // alone puts the seam within kPriorSigmas of the prediction.
            const double k = SeamWindow::kPriorSigmas * window->center_sigma_mm;
            const auto off = [&](const Eigen::Vector2d& q) {
              return std::abs(q.x() - window->center_y_mm);
            };
            const double d_a = off(at_a), d_b = off(at_b), d_mid = off(point);
            const bool a_fits = d_a <= k && d_b > k && d_mid > k;
            const bool b_fits = d_b <= k && d_a > k && d_mid > k;
            if (a_fits || b_fits) {
              point = a_fits ? at_a : at_b;
              gap_a = a_fits ? edge_a : a_from_b;
              gap_b = a_fits ? b_from_a : edge_b;
              gap = g;
              dropout_side = a_fits ? +1 : -1;
              q_geom *= SeamWindow::kPriorQuality;
              f.butt_geometry.track = SeamWindow::kPriorQuality;
              f.gap_from_track = true;
            } else {
              // The gap jumped wider than the track's and the prediction
              // cannot tell which edge is the gap's: a dropout beside it
              // that could be on either side (a real change of the gap
              // comes back once the track ages out).
              q_geom = 0.0;
              f.butt_geometry.track = 0.0;
            }
          } else if (gap < g - (SeamWindow::kPriorGapTolMm + 0.1 * g)) {
            // A stretch narrower than the track's gap beyond the same
            // tolerance: a gap does not close within the frames behind a
            // prior, and a dropout beside it widens the stretch, never
            // narrows it. What reads narrower is not the gap: a ghost or a
            // plate's split-off columns taken for the other plate, which
            // read a pure step (or a narrow stretch) where the gap is (a
            // 0.40 mm gap read as a step under its prior, 0.21 mm off at
            // q 0.54: TrackingHard seed 43). The frame does not place the
            // seam: q_geometry 0 (a real narrowing is measured again once
            // the track ages out; the daemon's SeamTrack refuses the same
            // class by its accepted answers' prior).
            q_geom = 0.0;
            f.butt_geometry.track = 0.0;
          }
        }
        // The joint's specification: a gap wider than the widest the joint
        // may have is a dropout (or spatter shadow) beside the gap, not the
        // gap; its midpoint would be off by half the excess.
        if (gap > p.max_gap_mm) q_geom = f.butt_geometry.spec = 0.0;
        // A hidden lower edge (above): the seam point may be off by half
        // the hidden stretch. A result farther off than 0.1 mm is a wrong
        // one (the accuracy suites' definition): q_geometry falls from 1
        // at half that bound to 0 at it, so that an ok frame (q >= 0.5)
        // is at most 0.075 mm off from this cause.
        // Holes without a step elsewhere on the plates (dropouts: this frame
        // loses columns) mean the dark stretch between these edges may hold
        // one too: a dropout beside the gap reads as a wider gap, the seam
        // point off by up to half the stretch (out of sample, 0.10-0.2 mm
        // off at q 0.57-0.99 on hard frames). q_geometry falls as for a
        // hidden edge, from half the stretch's bound on.
        f.dropout_evidence_mm = only_stepped && hole_mm >= kDropoutEvidenceMm ? hole_mm : 0.0;
        // A reflection's twin removed where the stripe is dark (the
        // pipeline's drop_twin_runs) shows lost columns as a hole does:
        // without it the stretch it lay in reads as the gap (a 0.48 mm gap
        // read 0.72 mm beside a dropout that held a ghost, ok 0.12 mm off:
        // TrackingHard seed 22).
        if (pr.twin_dark_mm >= kDropoutEvidenceMm)
          f.dropout_evidence_mm = std::max(f.dropout_evidence_mm, pr.twin_dark_mm);
        // A hole without a step or a wall, under a tilt that would light and
        // show its wall, dark in its columns: a dropout's (kUnlitHoleMinDeg).
        if (!only_stepped && best_is_hole && !f.gap_wall && wall_last < 0) {
          const bool a_lo = t.dot(edge_a) <= t.dot(edge_b);
          if (lit_face_angle(p, t, n_yz, a_lo ? edge_a : edge_b, a_lo ? edge_b : edge_a) >=
              kUnlitHoleMinDeg * kDegToRad) {
            const LitColumns lc = lit_columns_between(pr, a.last, b.first);
            f.unlit_hole = lc.columns > kUnlitHoleLitColumns && lc.lit <= kUnlitHoleLitColumns;
          }
        }
        // A tracker's gap that the stretch matches leaves no room for a
        // dropout in it; one that it exceeds was read above (gap_from_track).
        const bool prior_confirms = window && window->has_prior() &&
                                    std::abs(gap - window->expected_gap_mm) <=
                                        SeamWindow::kPriorGapTolMm + 0.1 * window->expected_gap_mm;
        if ((f.dropout_evidence_mm > 0.0 || f.unlit_hole) && !f.gap_from_track && !prior_confirms) {
          // (q_geometry 0 already: the room changes nothing.)
          if (image_wall_wanted && q_geom > 0.0) follow_image_wall();
          if (f.gap_wall && q_geom > 0.0 && wall_bounds_room(f, column_pitch_mm(pr, a)) &&
              f.wall_ray_edge_mm > 0.0)
            reread_wall();
          // The dark stretch: from the last lit column of one plate to the
          // first of the other (a step's shadow included).
          const double dark = std::abs(t.dot(pr.yz(b.first) - pr.yz(a.last)));
          const double pitch_a = column_pitch_mm(pr, a);
          const double bound =
              wall_bounds_room(f, pitch_a) ? kWallRoomSeamMaxMm : kDropoutSeamMaxMm;
          f.butt_geometry.dropout_room = std::clamp(
              (bound - 0.5 * dropout_room_mm(f, dark, pitch_a)) / (0.5 * bound), 0.0, 1.0);
          q_geom *= f.butt_geometry.dropout_room;
        }
        if (f.hidden_gap_mm > 0.0) {
          f.butt_geometry.hidden = std::clamp(
              (kHiddenSeamMaxMm - 0.5 * f.hidden_gap_mm) / (0.5 * kHiddenSeamMaxMm), 0.0, 1.0);
          q_geom *= f.butt_geometry.hidden;
        }
        // What the gap shows must be physically possible: a point between
        // the two plates' last columns lies in the gap's slot (between the
        // edges along the plates, below their surface: a side face, a
        // backing) or at a plate's level next to an edge. A point in front
        // of the plates, behind a plate's surface where that plate's
        // material is, or at the plates' level well inside the gap cannot
        // be there: the "gap" is a dropout (with a reflection in it) or a
        // stretch of plate that lost columns and points (speckle).
        {
          const double s_a = t.dot(gap_a), s_b = t.dot(gap_b);
          const double tol_s = 2.0 * std::max(column_pitch_mm(pr, a), column_pitch_mm(pr, b));
          const double tol_h = 3.0 * p.noise_ref_mm;
          // The track's prior confirms the stretch as the gap: as wide as
          // the track's gap (no room for a dropout beside it), its midpoint
          // within kPriorSigmas of the prediction; light far off both plates
          // there is then no clutter (reflection_off_plates). Not where the
          // track placed an edge (gap_from_track): that edge is not seen,
          // and the stretch's own light is what tells of it (a flagged
          // frame, a dropout over the seam, came within 0.07 of ok).
          const bool seam_here = !f.gap_from_track && prior_confirms &&
                                 std::abs(point.x() - window->center_y_mm) <=
                                     SeamWindow::kPriorSigmas * window->center_sigma_mm;
          f.prior_confirms = seam_here;
          // Each point's score: how far (in tolerances) it lies inside a
          // region no gap can show (impossible_weight). Pass 0 gathers the
          // extent of the light each edge's wall band holds below the
          // plates (WallRun), pass 1 scores.
          WallRun run_a, run_b;
          const bool front_is_no_clutter = wall_fixes_edges(f, column_pitch_mm(pr, a));
          // The plates' stripe FWHM by their seam-side ends, the narrower
          // (a speckle-dark stretch widens a plate's).
          const double fwhm_plates =
              std::min(median_width_px(pr, a, +1), median_width_px(pr, b, -1));
          for (int pass = 0; pass < 2; ++pass) {
            const double excess_a = pass ? run_a.excess(2.0 * p.noise_ref_mm) : 0.0;
            const double excess_b = pass ? run_b.excess(2.0 * p.noise_ref_mm) : 0.0;
            for (int i = a.last + 1; i < b.first; ++i) {
              const Eigen::Vector2d q = pr.yz(i);
              const double si = t.dot(q);
              if (seam_here && reflection_off_plates(q, a, b, n_yz)) continue;
              // In the dropout beside the gap (the track's prior) the plate
              // gave no light: a ghost or spatter there says nothing about
              // the gap.
              if ((dropout_side > 0 && si > s_b) || (dropout_side < 0 && si < s_a)) continue;
              // Beyond an edge a wall gives, on that plate's side, lie its lost
              // columns (wall_reaches_plate): what a dropout or a reflection
              // leaves there is not in the gap either.
              // In profile order those columns lie past the wall's pieces (a
              // lit wall's deep end lies towards the other plate in the
              // image), its own points with them: light before the wall (on
              // the other plate's side) lies in the gap, however far along
              // the plates its depth puts it (a ghost 3.3 mm under the plates
              // there, beside a dropout that took the other plate's edge,
              // projects past this edge: the gap read 0.26 mm wide, 0.13 mm
              // off at q 0.72, out of sample).
              if ((wall_edge_b && si > s_b + tol_s && i >= wall_first) ||
                  (wall_edge_a && si < s_a - tol_s && i <= wall_last))
                continue;
              // Depth below the plates' surface (n points to the sensor).
              const bool a_half = si < 0.5 * (s_a + s_b);
              const double h = -n_yz.dot(q - (a_half ? a.centroid : b.centroid));
              // At the other plate's level too: across the gap a wall stands at
              // an edge, so light at either plate's level well inside the gap
              // is that plate's surface (a lower plate's first columns that the
              // segmentation split off, 12 deg off its line: a pure step read
              // as a 0.9 mm gap across them on a hard frame).
              const double h_other = -n_yz.dot(q - (a_half ? b.centroid : a.centroid));
              // (In front of both plates with the edges a wall's:
              // wall_fixes_edges.)
              const double in_front = front_is_no_clutter && h_other < 0.0 ? 0.0 : -h / tol_h;
              const double level_inside = std::min({(si - s_a) / tol_s, (s_b - si) / tol_s,
                                                    2.0 - std::min(h, std::abs(h_other)) / tol_h});
              const double behind_material =
                  std::min(h / tol_h, std::max((s_a - si) / tol_s, (si - s_b) / tol_s));
              // Below the plates inside the gap, above where a backing strip
              // can lie (kBackingMinDepthMm): a gap shows its walls, which
              // stand at its edges (a sheared edge leans up to kWallLeanDeg),
              // or nothing. Light there away from both walls is spatter or a
              // reflection, or a wall at an edge that lies elsewhere (a streak
              // over the lower plate's first 0.3 mm moved its seen start: 0.13
              // mm off at q 0.55, out of sample).
              const double lean = std::max(0.0, h) * std::tan(kWallLeanDeg * M_PI / 180.0);
              const double from_a = (si - s_a - lean) / tol_s - 1.0,
                           from_b = (s_b - si - lean) / tol_s - 1.0;
              const double below = std::min(h / tol_h, (kBackingMinDepthMm - h) / tol_h);
              const double off_walls = std::min({from_a, from_b, below});
              if (pass == 0) {
                // Light below the plates in an edge's wall band.
                if (below > 1.0 && from_a <= 0.0) run_a.add(si, h);
                if (below > 1.0 && from_b <= 0.0) run_b.add(si, h);
                continue;
              }
              // A wall runs down along the plates' normal: light in an edge's
              // band that spreads across more than down is no wall (WallRun),
              // unless the track's prior confirms the gap as seen (as wide as
              // the track's: the light took none of a plate's columns).
              const double flat = seam_here
                                      ? 0.0
                                      : std::min(below, std::max(from_a <= 0.0 ? excess_a : 0.0,
                                                                 from_b <= 0.0 ? excess_b : 0.0));
              // Light whose column shows its plate's own stripe running on
              // at the plate's row (plate_light_contrast) lies where that
              // plate's material is, however the profile reads its depth:
              // across a gap the laser meets no surface at the plates' row
              // short of the walls, which stand at the edges (their top
              // columns and the plates' end columns, kPlateLightEndColumns,
              // hold the corner's light). A ghost band under a speckle-dark
              // stretch of plate read as a gap with its wall (1.09 mm off
              // at q 0.65, out of sample). Scored by how many FWHM off that
              // row the point lies (its own light then outside the plate's
              // window) and by the plate light's contrast over the
              // extractor's weakest, the lesser. Within as many columns of
              // the plate's end as its course is fitted on; not where the
              // track's prior confirms the gap or placed an edge (light over
              // a plate beside it then says nothing of the gap).
              double plate_lit = 0.0;
              if (pr.image && !seam_here && !f.gap_from_track) {
                const double col = pr.column[static_cast<std::size_t>(i)];
                const double cols_a = col - pr.column[static_cast<std::size_t>(a.last)],
                             cols_b = pr.column[static_cast<std::size_t>(b.first)] - col;
                if (std::min(cols_a, cols_b) >= kPlateLightEndColumns &&
                    (a_half ? cols_a : cols_b) <= kPlateCoursePoints && fwhm_plates > 0.0) {
                  double row = 0.0;
                  const double contrast = plate_light_contrast(
                      pr, a_half ? a : b, a_half ? +1 : -1, static_cast<int>(std::lround(col)),
                      pr.row_px[static_cast<std::size_t>(i)], fwhm_plates, &row);
                  if (contrast > 0.0)
                    plate_lit = std::min(
                        std::abs(pr.row_px[static_cast<std::size_t>(i)] - row) / fwhm_plates - 1.0,
                        contrast - 0.5);
                }
              }
              gap_clutter += impossible_weight(
                  std::max({in_front, level_inside, behind_material, off_walls, flat, plate_lit}));
            }
          }
          q_clutter = clutter_factor(gap_clutter, p);
          q_geom *= q_clutter;
          f.butt_geometry.clutter = q_clutter;
        }
        if (!f.gap_from_track)
          gap = butt_gap_at_resolution(
              gap, std::max(column_pitch_mm(pr, a), column_pitch_mm(pr, b)),
              widest_surface_spacing_mm(pr, a, b, t, n_yz, 3.0 * p.noise_ref_mm), &f.hidden_gap_mm);
        // No gap and no step beyond the plates' own scatter
        // (kNoJointStepRms): nothing in the frame marks where the plates
        // meet. The split lies where the lines happen to part (a ghost
        // widening a plate's stripe, a lost column) and moving it moves the
        // seam freely (no_joint_seen).
        if (!f.gap_from_track && no_joint_seen(gap, mismatch, a, b)) {
          f.butt_geometry.end_doubt = 0.0;
          q_geom = 0.0;
        }
      } else {
        // The upper plate lies nearer the sensor: smaller signed distance along n (n points to the
        // sensor).
        const bool a_upper = n_yz.dot(a.centroid - b.centroid) > 0.0;
        const Segment& upper = a_upper ? a : b;
        const Segment& lower = a_upper ? b : a;
        // Where along the plates (coordinate s = t . p) the edge lies. The
        // upper plate's edge is always lit and seen: it lies between the
        // plate's last column and the next one. The inner corner lies
        // between the lower plate's first column and the one before, if the
        // step face is lit (no laser shadow hides the corner: the face turns
        // towards the laser origin); then both intervals hold the seam and
        // their intersection is the sharper one.
        // Each interval from the line's end column (line_end: its covered
        // fraction where the end column is dim, else the whole next column).
        const double pa = column_pitch_mm(pr, a), pb = column_pitch_mm(pr, b);
        const double a_end = t.dot(a.end), b_start = t.dot(b.start);
        const double sa = t.dot(end_a.point), ra = end_a.spread_mm * std::abs(t.dot(a.dir));
        const double sb = t.dot(start_b.point), rb = start_b.spread_mm * std::abs(t.dot(b.dir));
        double e_lo = a_upper ? sa - ra : sb - rb, e_hi = a_upper ? sa + ra : sb + rb;
        const double c_lo = a_upper ? sb - rb : sa - ra, c_hi = a_upper ? sb + rb : sa + ra;
        const Eigen::Vector2d e_mid = a_upper ? end_a.point : start_b.point;
        const Eigen::Vector2d out_of_face =
            a_upper ? t : Eigen::Vector2d(-t);  // towards the lower plate
        const bool face_lit = out_of_face.dot(p.laser_origin_yz_mm - e_mid) > 0.0;
        // Where the lower plate's light should begin: at the inner corner
        // (below the edge) when the face is lit, else where the laser ray
        // past the edge meets the lower plate (the shadow's end). Columns
        // missing beyond that are a dropout or an occlusion at the edge:
        // the upper plate may have lost its last columns with them, and
        // nothing in the profile tells how many (q_geometry falls).
        {
          const double s_lower = a_upper ? b_start : a_end;
          const double p_lower = a_upper ? pb : pa;
          double s_expect = t.dot(e_mid);
          Eigen::Vector2d shadow_end;
          if (!face_lit && intersect(p.laser_origin_yz_mm, e_mid - p.laser_origin_yz_mm,
                                     lower.centroid, lower.dir, &shadow_end))
            s_expect = t.dot(shadow_end);
          const double missing_mm = std::abs(s_lower - s_expect) - 0.5 * p_lower;
          edge_missing_columns = p_lower > 0.0 ? std::max(0.0, missing_mm / p_lower) : 0.0;
          // 1 up to half the limit (a column or so lost to speckle), 0 at the limit.
          const double lim = p.max_edge_missing_columns;
          q_geom *= std::clamp((lim - edge_missing_columns) / (0.5 * lim), 0.0, 1.0);
        }
        if (face_lit) {
          // Overlapping: their intersection. Disjoint: a column between the
          // two went missing (noise, speckle) and either side may have lost
          // it; the middle of the gap between them.
          const double lo = std::max(e_lo, c_lo), hi = std::min(e_hi, c_hi);
          e_lo = std::min(lo, hi);
          e_hi = std::max(lo, hi);
        }
        const double s_edge = 0.5 * (e_lo + e_hi);
        const double td = t.dot(upper.dir);
        const Eigen::Vector2d edge =
            std::abs(td) > 1e-9
                ? Eigen::Vector2d(upper.centroid +
                                  upper.dir * ((s_edge - t.dot(upper.centroid)) / td))
                : Eigen::Vector2d(a_upper ? edge_a : edge_b);
        if (a_upper) {
          edge_a = edge;
        } else {
          edge_b = edge;
        }
        if (!intersect(edge, n_yz, lower.centroid, lower.dir, &point)) {
          ch.found = false;
          break;
        }
        mismatch = std::abs(n_yz.dot(edge - point));
        exclude_gap = true;
      }
      f.seg[0] = ch.a;
      f.seg[1] = ch.b;
      f.seg_count = 2;
      break;
    }
    case JointType::kFillet: {
      for_each_neighbour_pair(sl, p, [&](int i, int j) {
        const Segment &a = S(i), &b = S(j);
        const double ang = angle_between(a.dir, b.dir);
        if (ang < min_face) return;
        Eigen::Vector2d x;
        if (!intersect(a.centroid, a.dir, b.centroid, b.dir, &x)) return;
        if ((x - a.end).norm() > p.max_corner_reach_mm ||
            (x - b.start).norm() > p.max_corner_reach_mm)
          return;
        // Concave corner: it lies farther from the sensor than both faces' centres.
        const Eigen::Vector2d na = normal_to_sensor(a.dir), nb = normal_to_sensor(b.dir);
        if (na.dot(x - a.centroid) > 0.02 || nb.dot(x - b.centroid) > 0.02) return;
        // Each face seen in front of the other's line (within the points'
        // noise, 3 noise_ref as for collinear pieces).
        if (fillet_faces_cross(pr, a, b, 3.0 * p.noise_ref_mm)) return;
        if (!in_window(x.x())) return;
        keep_best(ch, ang * std::min(a.length_mm(), b.length_mm()), i, j);
      });
      if (!ch.found) break;
      const Segment a = extend_collinear(pr, sl, ch.a, -1, p, &sigma_a, &ranges_a),
                    b = extend_collinear(pr, sl, ch.b, +1, p, &sigma_b, &ranges_b);
      line_a = a;
      line_b = b;
      intersect(a.centroid, a.dir, b.centroid, b.dir, &point);
      n_yz = (normal_to_sensor(a.dir) + normal_to_sensor(b.dir)).normalized();
      edge_a = a.end;
      edge_b = b.start;
      // The corner itself must be seen: a stretch of columns lost around
      // it (a dropout at the seam) leaves the point an extrapolation of the
      // faces, which the stripe does not confirm. q_geometry falls from 1
      // at half kMaxCornerLostColumns lost columns to 0 at it (a dropout at
      // the seam gave q 0.46-0.47 out of sample).
      {
        const double lost = std::abs(pr.column[static_cast<std::size_t>(b.first)] -
                                     pr.column[static_cast<std::size_t>(a.last)]) -
                            1.0;
        q_geom *=
            std::clamp((kMaxCornerLostColumns - lost) / (0.5 * kMaxCornerLostColumns), 0.0, 1.0);
      }
      f.seg[0] = ch.a;
      f.seg[1] = ch.b;
      f.seg_count = 2;
      break;
    }
    case JointType::kVGroove: {
      // Faces: a descending line (z grows with y) before an ascending one,
      // each steeper than min_face; the pair with the longest shorter face
      // whose intersection lies near both face ends.
      struct VCandidate {
        int a, b;
        double score;
      };
      std::array<VCandidate, 64> cands{};
      std::size_t n_cand = 0;
      bool cand_overflow = false;  // more candidates than kept: every one competes
      for (int i = 0; i < sl.count; ++i) {
        const Segment& a = S(i);
        if (!usable(a, p)) continue;
        const Eigen::Vector2d da = plus_y(a.dir);
        if (std::atan2(da.y(), da.x()) < min_face) continue;
        for (int j = i + 1; j < sl.count; ++j) {
          const Segment& b = S(j);
          if (!usable(b, p)) continue;
          const Eigen::Vector2d db = plus_y(b.dir);
          if (std::atan2(db.y(), db.x()) > -min_face) continue;
          Eigen::Vector2d x;
          if (!intersect(a.centroid, a.dir, b.centroid, b.dir, &x)) continue;
          if ((x - a.end).norm() > p.max_corner_reach_mm ||
              (x - b.start).norm() > p.max_corner_reach_mm)
            continue;
          // The root lies farther from the sensor than both faces.
          if (x.y() < a.centroid.y() || x.y() < b.centroid.y()) continue;
          if (!in_window(x.x())) continue;
          // A face cut into collinear pieces (speckle, a dim column) pairs
          // with the other face once, by its seam-side piece: a pair whose
          // face has another piece of its own line between it and the other
          // face is that junction again, no competitor (a face in two
          // pieces refused a noisy frame at q_unique 0.4).
          bool farther_piece = false;
          for (int k = i + 1; k < j && !farther_piece; ++k) {
            if (!usable(S(k), p)) continue;
            for (const int side : {-1, +1}) {
              const int o = side < 0 ? i : j;  // k's piece on that side
              if (angle_between(S(k).dir, S(o).dir) > collinear_tol) continue;
              PieceRanges r;
              extend_collinear(pr, sl, k, side, p, nullptr, &r);
              for (int q = 1; q < r.count; ++q)
                if (r.first[q] == S(o).first) farther_piece = true;
            }
          }
          if (farther_piece) continue;
          // A symmetric groove's faces make one angle with the top plates:
          // the faces' bisector is the plates' normal. A land's side wall
          // below a root edge runs along that normal; paired with the other
          // face it makes a "groove" whose bisector lies a quarter of the
          // opening angle off it (12-22 deg for openings of 50-90 deg; such
          // pairs competed with the groove at 0.8-0.9 of its score on noisy
          // frames). A pair whose bisector lies more than kMaxAxisOffPlates
          // off the normal of its top plates (the longest usable line
          // before the first face, and the longest after the second
          // parallel to it; the second face itself may be the longest
          // there) is no groove.
          if (p.v_groove_symmetric) {
            constexpr double kMaxAxisOffPlates = 10.0 * kDegToRad;
            int pa = -1, pb = -1;
            for (int k = 0; k < i; ++k)
              if (usable(S(k), p) && angle_between(S(k).dir, a.dir) >= min_face &&
                  (pa < 0 || S(k).length_mm() > S(pa).length_mm()))
                pa = k;
            for (int k = j + 1; pa >= 0 && k < sl.count; ++k)
              if (usable(S(k), p) && angle_between(S(k).dir, S(pa).dir) <= parallel_tol &&
                  (pb < 0 || S(k).length_mm() > S(pb).length_mm()))
                pb = k;
            if (pa >= 0 && pb >= 0) {
              const Eigen::Vector2d plates =
                  (plus_y(S(pa).dir) * S(pa).length_mm() + plus_y(S(pb).dir) * S(pb).length_mm())
                      .normalized();
              const Eigen::Vector2d axis =
                  (normal_to_sensor(a.dir) + normal_to_sensor(b.dir)).normalized();
              if (angle_between(axis, normal_to_sensor(plates)) > kMaxAxisOffPlates) continue;
            }
          }
          keep_best(ch, std::min(a.length_mm(), b.length_mm()), i, j);
          if (n_cand < cands.size())
            cands[n_cand++] = VCandidate{i, j, std::min(a.length_mm(), b.length_mm())};
          else
            cand_overflow = true;
        }
      }
      if (!ch.found) break;
      // One face side seen as two pieces of one chain, the next one towards
      // the root bending away from the chosen face (the land's side wall
      // below its edge): a pair through that piece is the chosen junction
      // read at the wall's end, no competitor (noisy tilted grooves refused
      // at q_unique 0-0.45 with the point 10-25 um off). Only where the
      // chosen face is the outer piece: a chosen wall keeps its competitor.
      if (!cand_overflow) {
        double runner_up = 0.0;
        for (std::size_t k = 0; k < n_cand; ++k) {
          const VCandidate& c = cands[k];
          if (c.a == ch.a && c.b == ch.b) continue;
          const bool wall_a =
              c.b == ch.b && c.a == ch.a + 1 && root_side_piece(sl, ch.a, c.a, collinear_tol);
          const bool wall_b =
              c.a == ch.a && c.b == ch.b - 1 && root_side_piece(sl, ch.b, c.b, collinear_tol);
          if (wall_a || wall_b) continue;
          runner_up = std::max(runner_up, c.score);
        }
        ch.runner_up = runner_up;
      }
      const Segment a0 = extend_collinear(pr, sl, ch.a, -1, p, &sigma_a, &ranges_a),
                    b0 = extend_collinear(pr, sl, ch.b, +1, p, &sigma_b, &ranges_b);
      const Segment a1 = trim_outliers(pr, a0, +1), b1 = trim_outliers(pr, b0, -1);
      // The groove's normal from the faces (towards the sensor): which way is deeper.
      const Eigen::Vector2d n_faces =
          (normal_to_sensor(a1.dir) + normal_to_sensor(b1.dir)).normalized();
      const auto grow = [&](const Segment& s, int side, int limit) {
        const Segment g =
            v_groove_grow_past_speckle(pr, grow_to_seam(pr, s, side, limit), side, limit);
        return v_groove_leave_wall(pr, v_groove_grow_across_lost(pr, g, side, limit),
                                   side > 0 ? s.last : s.first, side, limit, n_faces, p);
      };
      const Segment a =
          v_groove_leave_gap_wall(pr, grow(a1, +1, b1.first), +1, n_faces, p, b1.first);
      const Segment b = v_groove_leave_gap_wall(pr, grow(b1, -1, a.last), -1, n_faces, p, a.last);
      line_a = a;
      line_b = b;
      Eigen::Vector2d x;
      // The faces differ by at least min_face_angle_deg, so they do cross;
      // a pair that does not is no groove.
      if (!intersect(a.centroid, a.dir, b.centroid, b.dir, &x)) break;
      n_yz = (normal_to_sensor(a.dir) + normal_to_sensor(b.dir)).normalized();
      const LineEnd la = line_end(pr, a, +1), lb = line_end(pr, b, -1);
      f.end_cut_by_roi = ends_at_roi_edge(pr, a.last, +1) || ends_at_roi_edge(pr, b.first, -1);
      edge_a = la.point;
      edge_b = lb.point;
      const Eigen::Vector2d t(-n_yz.y(), n_yz.x());  // across the groove
      // The root gap's edges lie at one depth (the faces are cut by one
      // bottom plane). A face end much higher than the other is a face that
      // lost its last points (a dim, steep face; a dropout), not a gap edge:
      // both ends are taken at the depth of the deeper one, along their
      // faces, and the asymmetry lowers q_geometry below.
      const double ha = n_yz.dot(edge_a - x), hb = n_yz.dot(edge_b - x);  // height above x
      // Ends at about one depth: their mean depth. Each face's end lies
      // within line_end's spread of its estimate: a height interval per face
      // (of its own width: the faces differ in slope). Where the two
      // overlap, the root's height lies in both: the middle of their
      // intersection.
      const double pa = column_pitch_mm(pr, a), pb = column_pitch_mm(pr, b);
      const double ha0 = n_yz.dot(la.point - la.spread_mm * a.dir - x),
                   ha1 = n_yz.dot(la.point + la.spread_mm * a.dir - x);
      const double hb0 = n_yz.dot(lb.point + lb.spread_mm * b.dir - x),
                   hb1 = n_yz.dot(lb.point - lb.spread_mm * b.dir - x);
      const double lo = std::max(std::min(ha0, ha1), std::min(hb0, hb1));
      const double hi = std::min(std::max(ha0, ha1), std::max(hb0, hb1));
      double h_root =
          std::max(0.0, lo <= hi ? 0.5 * (lo + hi)
                                 : (std::abs(ha - hb) <= p.end_depth_tol_mm ? 0.5 * (ha + hb)
                                                                            : std::min(ha, hb)));
      f.root_height_mm = h_root;
      if (window && window->has_root_prior()) {
        const double hp = window->expected_root_height_mm, sp = window->root_height_sigma_mm,
                     sf = window->frame_root_sigma_mm;
        if (std::abs(h_root - hp) <= SeamWindow::kPriorSigmas * std::hypot(sf, sp)) {
          const double wf = 1.0 / (sf * sf), wp = 1.0 / (sp * sp);
          h_root = std::max(0.0, (h_root * wf + hp * wp) / (wf + wp));
          f.root_from_track = true;
        } else {
          // The frame's root contradicts the track's: a face end read into
          // the gap or short of it (out of sample, roots 40-75 um off at
          // q 0.74-0.98), or the gap changed. Which, one frame cannot tell.
          f.root_against_track = true;
        }
      }
      // Each edge on its face's line at the root's height (an end below the
      // intersection too: its offset from x points down the line, and the
      // ratio's sign turns it back).
      const Eigen::Vector2d ea =
          std::abs(ha) > 1e-9 ? Eigen::Vector2d(x + (edge_a - x) * (h_root / ha)) : x;
      const Eigen::Vector2d eb =
          std::abs(hb) > 1e-9 ? Eigen::Vector2d(x + (edge_b - x) * (h_root / hb)) : x;
      gap = std::abs((eb - ea).dot(t));
      // The root lies h_root above the intersection, also below
      // root_gap_min_mm (the intersection would put a 0.036 mm gap's root
      // 37 um too deep; a gap of 0 gives ea = eb = x). Only from root_gap_min_mm on is the gap
      // reported and left out of the support count.
      point = 0.5 * (ea + eb);
      end_asymmetry = std::max(0.0, std::abs(ha - hb) - p.end_depth_tol_mm);
      if (gap > p.root_gap_min_mm) {
        exclude_gap = true;
      } else {
        gap = 0.0;
      }
      const bool gap_beyond_spec = gap > p.max_gap_mm;  // a dropout at the root, not its gap
      double wall_beyond = 0.0;        // a land wall beyond an edge (v_groove_wall_beyond_edge_mm)
      bool wall_under_closed = false;  // v_groove_wall_under_closed_root
      bool wall_seen = false;          // a land wall at an edge: kEdgeWallMinPoints at it
      int wall_pts[2] = {0, 0};        // points at the s_lo, s_hi edge (v_groove_wall_at_edge)
      double edge_d[2][2] = {{0.0, 0.0}, {0.0, 0.0}};  // their depth below the root: min, max
      double edge_s[2][2] = {{0.0, 0.0}, {0.0, 0.0}};  // their position across: min, max
      // What lies between the faces' ends must be possible: a root gap shows
      // its lands' side walls (at the gap's edges, below the root) or nothing.
      // A point in the groove's open space (in front of both faces), behind a
      // face beyond the gap where that face's material is, or deep inside the
      // gap away from its walls cannot be there: the "root" is a dropout (a
      // ghost reflection or spatter in it) and the faces' ends are where the
      // light stopped, not the root (a 0.35 mm wrong root on the hard set).
      // A land's side wall runs along the groove's normal, down from its
      // edge: the points below the root beside one edge, taken together,
      // must reach farther down the groove than across it. A run that
      // spreads across more than down (light lying flat beside an edge, deep
      // in the gap: a ghost's, or spatter) is no wall, and its points are as
      // impossible as any other in the gap (a root 0.27 mm off, both faces'
      // ends cut by a dropout, was trusted at q 0.91 out of sample).
      {
        const double s_a = t.dot(ea), s_b = t.dot(eb);
        const double s_lo = std::min(s_a, s_b), s_hi = std::max(s_a, s_b);
        const double tol_s = 2.0 * std::max(pa, pb), tol_h = 3.0 * p.noise_ref_mm;
        const Eigen::Vector2d na = normal_to_sensor(a.dir), nb = normal_to_sensor(b.dir);
        // Wall candidates per edge (0: s_lo, 1: s_hi): below the root by
        // more than the noise, within tol_s of that edge (the nearer one).
        const auto wall_side = [&](double si, double below) {
          if (below <= tol_h) return -1;
          const double d_lo = std::abs(si - s_lo), d_hi = std::abs(si - s_hi);
          if (std::min(d_lo, d_hi) > tol_s) return -1;
          return d_lo <= d_hi ? 0 : 1;
        };
        std::array<double, 2> s_min{}, s_max{}, d_min{}, d_max{};
        std::array<int, 2> n_wall{};
        for (int i = a.last + 1; i < b.first; ++i) {
          const Eigen::Vector2d q = pr.yz(i);
          const double si = t.dot(q), below = h_root - n_yz.dot(q - x);
          if (v_groove_wall_at_edge(si, below, s_lo, s_hi, tol_h, p)) {
            const int e = std::abs(si - s_lo) <= std::abs(si - s_hi) ? 0 : 1;
            if (wall_pts[e]++ == 0) {
              edge_d[e][0] = edge_d[e][1] = below;
              edge_s[e][0] = edge_s[e][1] = si;
            } else {
              edge_d[e][0] = std::min(edge_d[e][0], below);
              edge_d[e][1] = std::max(edge_d[e][1], below);
              edge_s[e][0] = std::min(edge_s[e][0], si);
              edge_s[e][1] = std::max(edge_s[e][1], si);
            }
          }
          const int w = wall_side(si, below);
          if (w < 0) continue;
          const auto k = static_cast<std::size_t>(w);
          if (n_wall[k]++ == 0) {
            s_min[k] = s_max[k] = si;
            d_min[k] = d_max[k] = below;
          } else {
            s_min[k] = std::min(s_min[k], si);
            s_max[k] = std::max(s_max[k], si);
            d_min[k] = std::min(d_min[k], below);
            d_max[k] = std::max(d_max[k], below);
          }
        }
        // Light at an edge on its face's own course is no wall there
        // (v_groove_edge_light_on_face_course).
        for (int e = 0; e < 2; ++e) {
          const bool own_a = (e == 0) == (s_a <= s_b);
          if (wall_pts[e] > 0 && v_groove_edge_light_on_face_course(
                                     pr, own_a ? a : b, own_a ? +1 : -1, a.last + 1, b.first - 1, t,
                                     n_yz, x, h_root, s_lo, s_hi, e, tol_h, p))
            wall_pts[e] = 0;
        }
        // Light at an edge narrower than the laser line is no wall there
        // (v_groove_edge_light_streak).
        for (int e = 0; e < 2; ++e) {
          const bool own_a = (e == 0) == (s_a <= s_b);
          if (wall_pts[e] > 0 &&
              v_groove_edge_light_streak(pr, own_a ? a : b, own_a ? +1 : -1, a.last + 1,
                                         b.first - 1, t, n_yz, x, h_root, s_lo, s_hi, e, tol_h, p))
            wall_pts[e] = 0;
        }
        // A land wall at an edge: kEdgeWallMinPoints at it that run down
        // the wall (v_groove_wall_runs_down).
        for (int e = 0; e < 2; ++e)
          wall_seen = wall_seen || (wall_pts[e] >= kEdgeWallMinPoints &&
                                    v_groove_wall_runs_down(edge_d[e][0], edge_d[e][1],
                                                            edge_s[e][0], edge_s[e][1]));
        // How far a side's run is from a wall: its extent across the groove
        // beyond its extent down it, in units of that difference's noise
        // (each extent the difference of two points: sqrt(2) noise_ref; the
        // difference of the two: 2 noise_ref). One point has no direction.
        // (A wall's top need not be seen: on the noisy set the walls' first
        // points lie 0.5-0.7 mm below the root, the face hides the rest.
        // A wall nearly along the columns, its light blurred over two or
        // three of them, gives each its middle: a flat run, refused with
        // the frame; out of sample one noisy steger frame of 80.)
        std::array<double, 2> not_wall{};
        for (std::size_t k = 0; k < 2; ++k) {
          if (n_wall[k] < 2) continue;
          not_wall[k] = ((s_max[k] - s_min[k]) - (d_max[k] - d_min[k])) / (2.0 * p.noise_ref_mm);
        }
        const double h_air = v_groove_top_height_mm(a, b, x, n_yz) + tol_h;
        // Light behind each edge's land (beyond the edge, behind its face:
        // inside the material its wall bounds), by edge (0: s_lo, 1: s_hi).
        std::array<double, 2> behind_land{};
        double spot_clutter = 0.0;  // the weight of points in spatter spots
        const bool a_at_lo = s_a <= s_b;
        const ImageLine img_a = image_line(pr, a, +1), img_b = image_line(pr, b, -1);
        for (int i = a.last + 1; i < b.first; ++i) {
          const Eigen::Vector2d q = pr.yz(i);
          // Light nearer the sensor than the groove's top is off the
          // workpiece (spatter in flight): it says nothing of the root.
          if (n_yz.dot(q - x) > h_air) continue;
          const double si = t.dot(q);
          const double da = na.dot(q - a.centroid), db = nb.dot(q - b.centroid);  // > 0: in front
          const bool band_a = in_face_band(pr, img_a, i, da),
                     band_b = in_face_band(pr, img_b, i, db);
          if (own_face_light(a, da, s_a, s_b, si, h_root - n_yz.dot(q - x), tol_h, tol_s, band_a) ||
              own_face_light(b, db, s_b, s_a, si, h_root - n_yz.dot(q - x), tol_h, tol_s, band_b))
            continue;
          const double below_root = h_root - n_yz.dot(q - x);
          const double in_front = std::min(da, db) / tol_h;
          const double behind_lo = std::min(-(a_at_lo ? da : db) / tol_h, (s_lo - si) / tol_s),
                       behind_hi = std::min(-(a_at_lo ? db : da) / tol_h, (si - s_hi) / tol_s);
          const double behind = std::max(std::min(-da / tol_h, (s_lo - si) / tol_s),
                                         std::min(-db / tol_h, (si - s_hi) / tol_s));
          behind_land[0] += impossible_weight(behind_lo);
          behind_land[1] += impossible_weight(behind_hi);
          const double inside =
              std::min({(si - s_lo) / tol_s, (s_hi - si) / tol_s, below_root / tol_h});
          const int w = wall_side(si, below_root);
          const double no_wall = w < 0 ? 0.0 : not_wall[static_cast<std::size_t>(w)];
          const double w_i = impossible_weight(std::max({in_front, behind, inside, no_wall}));
          (in_spatter_spot(pr, a.last + 1, b.first - 1, i) ? spot_clutter : gap_clutter) += w_i;
        }
        // A spatter spot (in_spatter_spot) says nothing of the root: it is
        // no reflection of faces a dropout hides. It is set aside where it
        // is the only light between the ends that no gap shows and a land
        // wall is seen at an edge. Not without the wall (hard seed 52 frame
        // 116, flagged: a dropout inside a wide gap, no wall lit, nothing
        // else refusing it), nor beside other such light however faint: a
        // dropout's reflection running down at an edge reads as a wall and
        // the wall's band takes most of it in (JointsAndMethods hard
        // rendered-6, flagged: 0.36 mm off, its spot set aside raised it
        // from q 0 to 0.37).
        if (!(wall_seen && gap_clutter == 0.0)) gap_clutter += spot_clutter;
        // Both root edges seen. A land wall hangs from its root edge, lit
        // in the columns beside its face's end: no dropout cut that face
        // there, its end is the edge (kEdgeSeenWallPoints at it, the run
        // reaching farther down the groove than across: a wall, not a
        // ghost's last points). Where the other face's end lies at the same
        // depth (within end_depth_tol_mm of the root's height, as this one:
        // one bottom plane cuts both faces, while a face a dropout or a
        // ghost cut ends higher up it), both edges lie where the root is,
        // and the root, their middle on the faces' lines, does not depend
        // on what else lies between them: light there (a ghost of a face or
        // of the other land's wall, spatter) is no sign of a dropout over
        // the root, and is no clutter. Not where light lies behind the
        // walled land (inside its material, which the wall bounds): the
        // wall's run may then be that light's (hard seed 45 frame 34,
        // flagged: a ghost's streak from the other edge across the gap into
        // the land took 3 of the wall's points).
        for (int k = 0; k < 2; ++k) {
          const bool own_a = (k == 0) == a_at_lo;
          const double h_own = own_a ? ha : hb, h_other = own_a ? hb : ha;
          const auto ks = static_cast<std::size_t>(k);
          // The wall's own light (v_groove_edge_reflection_points).
          const int seen_pts =
              wall_pts[ks] - v_groove_edge_reflection_points(pr, a.last + 1, b.first - 1, t, n_yz,
                                                             x, h_root, s_lo, s_hi, k, tol_h, p);
          if (seen_pts >= kEdgeSeenWallPoints && not_wall[ks] < 0.0 && behind_land[ks] == 0.0 &&
              std::abs(h_own - h_root) <= p.end_depth_tol_mm &&
              std::abs(h_other - h_root) <= p.end_depth_tol_mm)
            f.v_groove_edges_seen = true;
        }
        q_clutter = f.v_groove_edges_seen ? 1.0 : clutter_factor(gap_clutter, p);
        // A land wall beyond an edge (v_groove_wall_beyond_edge_mm), each
        // edge's tolerance kWallBeyondEdgeColumns of its face's columns
        // across the groove.
        const double col_a = pa * std::abs(t.dot(a.dir)), col_b = pb * std::abs(t.dot(b.dir));
        wall_beyond = v_groove_wall_beyond_edge_mm(pr, a.last + 1, b.first - 1, t, n_yz, x, h_root,
                                                   s_lo, s_hi, a_at_lo ? col_a : col_b,
                                                   a_at_lo ? col_b : col_a, tol_h, p);
        if (!exclude_gap)
          wall_under_closed = v_groove_wall_under_closed_root(pr, a.last + 1, b.first - 1, t, n_yz,
                                                              x, h_root, tol_h);
      }
      // Top plates: the longest usable segment outside each face that is not
      // parallel to it. (The nearest one was a ghost's piece beside the face
      // on some frames, and which piece was nearest, or usable, changed with
      // the last bits of the pixels: x86-64 and aarch64 differed.)
      int ta = -1, tb = -1;
      const auto plate_candidate = [&](int i, const Segment& face, int best) {
        return usable(S(i), p) && angle_between(S(i).dir, face.dir) >= min_face &&
               (best < 0 || S(i).length_mm() > S(best).length_mm());
      };
      for (int i = ch.a - 1; i >= 0; --i)
        if (plate_candidate(i, a, ta)) ta = i;
      for (int j = ch.b + 1; j < sl.count; ++j)
        if (plate_candidate(j, b, tb)) tb = j;
      // Each top plate's line runs through all its collinear pieces, on both
      // sides of the longest (a dropout or a ghost cuts a plate too).
      double sig_ta = 0.0, sig_tb = 0.0;
      if (ta >= 0) plate_a = extend_collinear(pr, sl, ta, -1, p, &sig_ta, &ranges_pa, true);
      if (tb >= 0) plate_b = extend_collinear(pr, sl, tb, +1, p, &sig_tb, &ranges_pb, true);
      // The width needs both top plates: where one lies outside the view
      // (a face runs to the profile's end) the frame cannot give it, and
      // it is unknown (NaN: null in JSON, NaN on the wire), never 0.
      width = std::numeric_limits<double>::quiet_NaN();
      Eigen::Vector2d wa, wb;
      if (ta >= 0 && tb >= 0 && intersect(plate_a.centroid, plate_a.dir, a.centroid, a.dir, &wa) &&
          intersect(plate_b.centroid, plate_b.dir, b.centroid, b.dir, &wb)) {
        width = (wb - wa).norm();
      }
      // A symmetric groove's bisector is its top plates' normal: long, bright
      // lines whose direction is far better known than a steep, dim face's.
      // The plates are one plane: their directions are combined by their
      // uncertainties (a plate cut short by the field of view's end counts
      // less).
      if (p.v_groove_symmetric && ta >= 0 && tb >= 0 &&
          angle_between(plate_a.dir, plate_b.dir) <= parallel_tol) {
        const Eigen::Vector2d da = plus_y(plate_a.dir), db = plus_y(plate_b.dir);
        const double th_a = std::atan2(da.y(), da.x()), th_b = std::atan2(db.y(), db.x());
        const double wa2 = 1.0 / std::max(sig_ta * sig_ta, 1e-12),
                     wb2 = 1.0 / std::max(sig_tb * sig_tb, 1e-12);
        const double th = (th_a * wa2 + th_b * wb2) / (wa2 + wb2);
        plates_alpha = alpha_of(normal_to_sensor(Eigen::Vector2d(std::cos(th), std::sin(th))));
        plates_sigma = 1.0 / std::sqrt(wa2 + wb2);
      }
      // Lost columns inside the top plates: a dropout this frame has, which
      // may hide the root too (v_groove_hidden_root_factor).
      const double tol_hole = 3.0 * p.noise_ref_mm;
      // So do columns at the groove's top edges lit on neither the plate's
      // nor the face's line (v_groove_top_edge_dark_mm).
      const double v_hole = std::max(
          {ta >= 0 ? v_groove_plate_hole_mm(pr, plate_a, ranges_pa, 0, a.first - 1, tol_hole, +1)
                   : 0.0,
           tb >= 0 ? v_groove_plate_hole_mm(pr, plate_b, ranges_pb, b.last + 1, pr.count - 1,
                                            tol_hole, -1)
                   : 0.0,
           ta >= 0 ? v_groove_top_edge_dark_mm(pr, plate_a, a0, a0.first, -1, tol_hole) : 0.0,
           tb >= 0 ? v_groove_top_edge_dark_mm(pr, plate_b, b0, b0.last, +1, tol_hole) : 0.0});
      double q_hidden_root =
          v_groove_hidden_root_factor(wall_seen, v_hole, h_root, f.root_from_track);
      // A root read without a gap whose faces' last columns hold a lit gap
      // wall's smear: a gap the frame does not resolve, the root up to the
      // smeared run's top (v_groove_smeared_root_mm; hard seed 26 frame 44:
      // a 0.17 mm gap bridged by its walls' light, read at the intersection,
      // 0.12 mm off at q 0.90). A root height the track confirms stands.
      if (!exclude_gap && !f.root_from_track)
        q_hidden_root = std::min(
            q_hidden_root, hidden_root_depth_factor(v_groove_smeared_root_mm(pr, a, b, x, n_yz)));
      // A root read without a gap below which a land wall's run lies: the
      // root up to that wall's edge (v_groove_wall_edge_height_mm).
      if (!exclude_gap && !f.root_from_track)
        q_hidden_root = std::min(
            q_hidden_root, hidden_root_depth_factor(v_groove_wall_edge_height_mm(
                               pr, a.first, b.last, a, b, Eigen::Vector2d(-n_yz.y(), n_yz.x()),
                               n_yz, x, 3.0 * p.noise_ref_mm)));
      // The root set below the higher face's end: whether that face's light
      // runs on to the root, read from the image (v_groove_course_light).
      // Where the frame shows a dropout elsewhere (v_hole), a dark course may
      // be one's: no evidence then, unless the course's own columns show no
      // dropout (v_groove_course_dropout).
      if (!f.root_from_track) {
        const bool a_higher = ha > hb;
        const double h_hi = a_higher ? ha : hb;
        if (h_hi - h_root > 0.5 * kHiddenRootMaxMm) {
          const double lit = a_higher ? v_groove_course_light(pr, a, +1, ea)
                                      : v_groove_course_light(pr, b, -1, eb);
          if (lit >= 0.0 && lit < kCourseDarkFraction &&
              (v_hole < kDropoutEvidenceMm || !(a_higher ? v_groove_course_dropout(pr, a, +1, ea)
                                                         : v_groove_course_dropout(pr, b, -1, eb))))
            q_hidden_root = std::min(q_hidden_root, hidden_root_depth_factor(h_hi - h_root));
        }
      }
      // Each face meets its top plate where the plate's light begins
      // (v_groove_top_overrun_mm): 1 within the tolerance, 0 at twice it.
      double q_top = 1.0;
      for (const int side : {-1, +1}) {
        if ((side < 0 ? ta : tb) < 0) continue;
        double tol = 1.0;
        const double over =
            side < 0
                ? v_groove_top_overrun_mm(pr, sl, a0, plate_a, ch.a - 1, -1, tol_hole, p, &tol)
                : v_groove_top_overrun_mm(pr, sl, b0, plate_b, ch.b + 1, +1, tol_hole, p, &tol);
        q_top = std::min(q_top, std::clamp(1.0 - over / tol, 0.0, 1.0));
      }
      f.seg[0] = ch.a;
      f.seg[1] = ch.b;
      f.seg_count = 2;
      if (ta >= 0) f.seg[f.seg_count++] = ta;
      if (tb >= 0) f.seg[f.seg_count++] = tb;
      // Template: the faces should be about symmetric about the bisector.
      const double tilt_a = angle_between(a.dir, Eigen::Vector2d(-n_yz.y(), n_yz.x()));
      const double tilt_b = angle_between(b.dir, Eigen::Vector2d(-n_yz.y(), n_yz.x()));
      SeamFeatures::VGrooveGeometry& vg = f.v_groove_geometry;
      vg.symmetry = std::clamp(1.0 - std::abs(tilt_a - tilt_b) / (30.0 * kDegToRad), 0.0, 1.0);
      vg.end_depth = std::clamp(1.0 - end_asymmetry / p.max_end_asymmetry_mm, 0.0, 1.0);
      vg.spec = gap_beyond_spec || f.root_against_track ? 0.0 : 1.0;
      vg.clutter = q_clutter;
      vg.hidden_root = q_hidden_root;
      vg.top = q_top;
      vg.edge_wall = wall_beyond > 0.0 || wall_under_closed ? 0.0 : 1.0;
      q_geom = vg.symmetry * vg.end_depth * vg.spec * vg.clutter * vg.hidden_root * vg.top *
               vg.edge_wall;
      break;
    }
  }

  if (!ch.found) {
    if (features) *features = f;
    return m;
  }
  if (f.end_cut_by_roi) q_geom = 0.0;

  // Quality. q_fit: the part of a feature line's RMS residual that the
  // point-to-point scatter along the line does not explain (misfit: a bent
  // or two-piece "line" leaves long runs of residuals of one sign, which
  // the scatter of neighbouring points does not show; speckle moves each
  // few columns independently and is explained).
  double misfit = 0.0;
  for (int k = 0; k < std::min(f.seg_count, 2); ++k) {
    const Segment& s = S(f.seg[k]);
    const double local = local_scatter_mm(pr, s, 3.0 * p.noise_ref_mm);
    const double explained = p.fit_scatter_factor * local;
    misfit =
        std::max(misfit, std::sqrt(std::max(0.0, s.rms_mm * s.rms_mm - explained * explained)));
    f.rms_mm = std::max(f.rms_mm, s.rms_mm);
    f.scatter_mm = std::max(f.scatter_mm, local);
  }
  f.misfit_mm = misfit;
  f.q_fit = 1.0 / (1.0 + (misfit / p.noise_ref_mm) * (misfit / p.noise_ref_mm));
  const bool y_rises = y_non_decreasing(pr);
  // Where y_S falls somewhere (a hard frame's ghosts, spatter, walls): the
  // columns from one pass's blocks instead of a scan each.
  YBlocks y_blocks;
  const auto column_of = [&](double y) {
    return y_rises ? column_at_y_rising(pr, y, true) : column_at_y_blocks(pr, y_blocks, y);
  };
  const double col = column_of(point.x());
  double ex_lo = col, ex_hi = col;
  if (exclude_gap) {
    const bool butt = p.joint == JointType::kButt;
    const double ca = column_of((butt ? support_ex_a : edge_a).x()),
                 cb = column_of((butt ? support_ex_b : edge_b).x());
    ex_lo = std::min(ca, cb);
    ex_hi = std::max(ca, cb);
  }
  const double lo = ex_lo - p.support_columns, hi = ex_hi + p.support_columns;
  const double first_col = pr.count > 0 ? pr.column[0] : 0.0;
  const double last_col = pr.count > 0 ? pr.column[static_cast<std::size_t>(pr.count - 1)] : 0.0;
  const double span_lo = std::max(lo, first_col), span_hi = std::min(hi, last_col);
  double expected = std::max(0.0, std::min(ex_lo, span_hi) - span_lo) +
                    std::max(0.0, span_hi - std::max(ex_hi, span_lo));
  // The main feature lines count with all their pieces (a dropout or a
  // reflection between the pieces still lowers the count by its columns).
  const auto line_of = [&](int k) -> const Segment& {
    return k == 0 ? line_a : k == 1 ? line_b : k == 2 ? plate_a : plate_b;
  };
  // f.seg[2] and f.seg[3] are a V-groove's top plates a and b; with only
  // one of them found, it sits in f.seg[2].
  if (f.seg_count == 3 && f.seg[2] > ch.b) {
    plate_a = plate_b;
    ranges_pa = ranges_pb;
  }
  int present = 0;
  for (int k = 0; k < f.seg_count; ++k) {
    const Segment& s = line_of(k);
    const PieceRanges& r = k == 0 ? ranges_a : k == 1 ? ranges_b : k == 2 ? ranges_pa : ranges_pb;
    for (int piece = 0; piece < r.count; ++piece) {
      // The profile runs in column order: the points within [lo, hi] are
      // one run of indices, found by bisection (all of them, tested as
      // below, should lo or hi be NaN).
      const float* cols = pr.column.data();
      const float* run_lo = cols + r.first[piece];
      const float* run_hi = cols + r.last[piece] + 1;
      if (!std::isnan(lo) && !std::isnan(hi)) {
        run_lo = std::partition_point(run_lo, run_hi,
                                      [&](float c) { return static_cast<double>(c) < lo; });
        run_hi = std::partition_point(run_lo, run_hi,
                                      [&](float c) { return static_cast<double>(c) <= hi; });
      }
      for (auto i = static_cast<int>(run_lo - cols); i < run_hi - cols; ++i) {
        const double c = pr.column[static_cast<std::size_t>(i)];
        if (c < lo || c > hi || (c > ex_lo && c < ex_hi)) continue;
        if (std::abs(s.distance(pr.yz(i))) <= 3.0 * p.noise_ref_mm) ++present;
      }
    }
  }
  const double frac = expected > 0.0 ? std::min(1.0, present / expected) : 0.0;
  // The track's prior confirms the seam (butt): the columns lost beside it
  // (a dropout) no longer leave its edges in doubt (SeamWindow::kPriorSupportPower).
  f.q_support = f.prior_confirms ? std::pow(frac, SeamWindow::kPriorSupportPower) : frac * frac;
  // alpha comes from the two lines' directions (their mean or bisector):
  // its uncertainty is half their combined one. A short face (the rest of
  // it lost in a dropout) gives a poor alpha even where the point is right.
  f.alpha_sigma_deg = 0.5 * std::hypot(sigma_a, sigma_b) * 180.0 / M_PI;
  double alpha = alpha_of(n_yz);
  // v_groove: combine the faces' bisector with the top plates' normal by
  // their uncertainties when the two agree (within 3 sigma); when they do
  // not, the groove is not symmetric and the faces' bisector (the
  // definition) stands.
  if (plates_sigma > 0.0) {
    const double face_sigma = f.alpha_sigma_deg * M_PI / 180.0;
    const double sf2 = face_sigma * face_sigma, sp2 = plates_sigma * plates_sigma;
    if (std::abs(plates_alpha - alpha) <= 3.0 * std::sqrt(sf2 + sp2)) {
      alpha = (alpha * sp2 + plates_alpha * sf2) / (sf2 + sp2);
      f.alpha_sigma_deg = std::sqrt(sf2 * sp2 / (sf2 + sp2)) * 180.0 / M_PI;
    }
  }
  {
    const double r = f.alpha_sigma_deg / p.alpha_noise_ref_deg;
    f.q_direction = 1.0 / (1.0 + r * r * r * r);
  }
  f.q_geometry = q_geom;
  // Coverage: the joint's template lines must explain the profile (a butt
  // or lap section is two plates, a fillet two faces, a V-groove two faces
  // and two top plates): points farther than 3 noise_ref from every feature
  // line are clutter or another joint the template did not take (a dropout's
  // gap chosen over the real, broken-up seam).
  {
    const double tol = 3.0 * p.noise_ref_mm;
    const Segment* lines[4] = {&line_of(0), &line_of(1), &line_of(2), &line_of(3)};
    const int covered = count_near_lines(pr, lines, std::min(f.seg_count, 4), tol);
    f.coverage = pr.count > 0 ? static_cast<double>(covered) / pr.count : 0.0;
    f.q_coverage =
        std::clamp((f.coverage - p.min_coverage) / (p.full_coverage - p.min_coverage), 0.0, 1.0);
  }
  f.runner_up_ratio = ch.score > 0.0 ? ch.runner_up / ch.score : 0.0;
  // A butt joint has one gap; every other junction between parallel plates
  // could be it (a dropout's hole on a plate is a gap with no mismatch: a
  // hole twice the seam's width was taken for it, 1.6-6 mm off at q
  // 0.7-0.96 out of sample): q_unique falls from the first competitor on,
  // to 0 at half the best. Other joints: a runner-up up to half the best
  // costs nothing.
  const double r_unique =
      p.joint == JointType::kButt ? f.runner_up_ratio / 0.5 : 2.0 * f.runner_up_ratio - 1.0;
  f.q_unique = ch.runner_up > 0.0 ? std::clamp(1.0 - r_unique, 0.0, 1.0) : 1.0;
  // Butt: squared, so that two holes of which one is a dropout (a coin
  // flip) stay well below the threshold (q 0.45 on a hard frame whose
  // dropout's hole was taken 2.8 mm from the seam, its gap the runner-up
  // at 0.3 of the hole).
  // Not where the track's prior confirms a junction that shows a step or a
  // lit wall: holes do not compete with it (SeamWindow::kPriorUniquePower).
  if (p.joint == JointType::kButt)
    f.q_unique = f.prior_confirms && only_stepped
                     ? std::pow(f.q_unique, SeamWindow::kPriorUniquePower)
                     : f.q_unique * f.q_unique;
  f.edge_missing_columns = edge_missing_columns;
  f.gap_clutter_points = gap_clutter;
  f.point_yz = point;
  f.edge_a = edge_a;
  f.edge_b = edge_b;

  // v_groove: light between the faces' root ends that continues a
  // reflection's second line (mark_reflection_runs) is a reflection where
  // the stripe is dark (a dropout over the root): the root is not seen, and
  // the root's walls or floor, the only surfaces there, would be read from
  // light that is not theirs (a ghost's run on a wall's line through a
  // face's edge reads a root gap: 0.23 mm off, VGrooveSteep hard seed 42).
  // Not butt: a wide gap shows a reflection between the plates' edges, seen
  // directly, and the gap's clutter checks weigh it.
  if (p.joint == JointType::kVGroove && f.seg_count >= 2 &&
      static_cast<int>(pr.reflection.size()) >= pr.count) {
    const Segment& la = line_of(0);
    const Segment& lb = line_of(1);
    const int in_lo = std::min(la.last, lb.last), in_hi = std::max(la.first, lb.first);
    const int i0 = std::max(in_lo + 1, 0), i1 = std::min(in_hi, pr.count);
    for (int i = i0; i < i1; ++i) {
      if (!pr.reflection[static_cast<std::size_t>(i)]) continue;
      // The root's own light beside it (a point not marked, as bright,
      // within the widest root gap of it: a wall or the floor seen): the
      // rules read the root from that and weigh the reflection as clutter
      // (without this, VGrooveSteep hard seeds 20-45 lose 7 more right
      // frames, refused 7-19 um off).
      bool root_seen = false;
      for (int k = i0; k < i1 && !root_seen; ++k)
        root_seen = !pr.reflection[static_cast<std::size_t>(k)] &&
                    pr.peak[static_cast<std::size_t>(k)] >= pr.peak[static_cast<std::size_t>(i)] &&
                    (pr.yz(k) - pr.yz(i)).norm() <= p.max_gap_mm;
      if (!root_seen) ++f.reflection_points;
    }
  }
  m.quality = f.q_fit * f.q_support * f.q_geometry * f.q_unique * f.q_coverage * f.q_direction;
  if (f.reflection_points > 0) m.quality = 0.0;
  // x_S from the laser plane n . p = d (0 for the nominal plane x_S = 0).
  const double x =
      std::abs(plane.n_S.x()) > 1e-6
          ? (plane.d_mm - plane.n_S.y() * point.x() - plane.n_S.z() * point.y()) / plane.n_S.x()
          : 0.0;
  m.p_S = Eigen::Vector3d(x, point.x(), point.y());
  m.alpha_rad = alpha;

  m.gap_mm = gap;
  m.mismatch_mm = mismatch;
  m.width_mm = width;
  m.column = col;
  m.status = m.quality >= p.quality_threshold ? SeamStatus::kOk : SeamStatus::kLowQuality;
  if (features) *features = f;
  return m;
}

}  // namespace seamtrack::vision
