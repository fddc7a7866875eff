// The 3D profile of one frame and its piecewise-linear segmentation.
//
// A Profile holds the valid stripe columns triangulated into S: p_S (mm) and
// the full-frame column they came from, in column order. Segmentation works in
// the laser plane's (y_S, z_S) coordinates (the plane is nominally x_S = 0):
//  1. the points are cut into chains where columns are missing or where
//     consecutive points jump farther than `max_jump_mm`;
//  2. each chain is split recursively (split-and-merge: split at the point
//     farthest from the chord while that distance exceeds `split_tol_mm`);
//  3. pieces with fewer than `min_points` points are outliers (spatter, edge
//     glints) and dropped; neighbours in one chain are merged while a single
//     line fits both within tolerance and about as well as each alone; a
//     line is split at a step below the split tolerance where two lines fit
//     it far better and stand apart where they meet (a narrow butt gap);
//  4. least-squares refinement: the boundary between two neighbouring
//     segments moves to where the two total-least-squares lines explain the
//     points best, and the lines are refitted.
//
// Memory: Profile, SegmentList and Segmenter allocate only when constructed;
// build_profile() and Segmenter::segment() do not allocate or throw. Not
// thread safe per object; no threads or clocks inside.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "seamtrack/vision/stripe.hpp"
#include "seamtrack/vision/triangulation.hpp"

namespace seamtrack::vision {

struct Profile {
  explicit Profile(int capacity = 0) { reserve(capacity); }
  void reserve(int capacity);
  int capacity() const { return static_cast<int>(y_mm.size()); }

  int count = 0;             // valid points, in column order
  std::vector<double> x_mm;  // p_S components
  std::vector<double> y_mm;
  std::vector<double> z_mm;
  std::vector<float> column;    // full-frame column of each point
  std::vector<float> row_px;    // full-frame sub-pixel row of each point
  std::vector<float> peak;      // the stripe's contrast there (image units; 0: unknown)
  std::vector<float> width_px;  // the stripe's FWHM there, rows (0: unknown)
  // Where the ROI's edge hides what follows a point: bit 0 (kCutBefore) set
  // when one of the kCutReach columns before it, bit 1 (kCutAfter) one of
  // those after it, showed a line the ROI's first or last rows cut
  // (StripeColumns::cut) within kCutRowsPerColumn rows per column of this
  // point's row (steep V faces run 1-2 rows a column). A line ending there
  // ends at the ROI, not at an edge of the workpiece.
  static constexpr std::uint8_t kCutBefore = 1, kCutAfter = 2;
  static constexpr int kCutReach = 2;
  static constexpr float kCutRowsPerColumn = 3.0f;
  std::vector<std::uint8_t> roi_cut;
  // 1 where the point's run continues a reflection's line
  // (mark_reflection_runs); build_profile clears it.
  std::vector<std::uint8_t> reflection;
  // The weakest stripe contrast the extractor accepts (image units; 0:
  // unknown): a column without a point held at most this much line. The
  // pipeline sets it per frame (it depends on the image's bit depth).
  double detect_peak = 0.0;
  // The longest run (mm, end to end) of light the pipeline removed as a
  // reflection's geometric twin (mark_twin_runs): the stripe is dark there
  // while its copy is lit, so the frame loses columns (a dropout's evidence
  // for the butt rules). 0: none; the pipeline sets it per frame.
  double twin_dark_mm = 0.0;
  // Whether width_px is each point's own light's FWHM, its band (the
  // pipeline: true unless StripeParams::spread_lines, whose candidates' widths
  // span all the light they integrate). A V face's own light is recognised
  // by it (seam_features.cpp, in_face_band).
  bool own_fwhm = false;
  // The frame the profile was measured in (full frame, 8- or 16-bit; null:
  // not known). Set by the pipeline for the duration of one measurement
  // only: seam features read a column the extractor left empty from it
  // (a butt step's column, which holds both plates' light at two rows).
  const cv::Mat* image = nullptr;
  // The table the profile was triangulated through (null: not known), set
  // with `image`: seam features place light they read from the image (a butt
  // gap's lit wall that left no line, seam_features.cpp) in the laser plane.
  const TriangulationTable* table = nullptr;
  Eigen::Vector2d yz(int i) const {
    return {y_mm[static_cast<std::size_t>(i)], z_mm[static_cast<std::size_t>(i)]};
  }
};

// Triangulates every valid column of `stripe` (through `table`) into
// `profile`. Columns outside the table are skipped. Returns profile.count.
int build_profile(const StripeColumns& stripe, const TriangulationTable& table, Profile& profile);

// Marks (Profile::reflection) the profile's runs of light that continue a
// secondary reflection's line (see profile.cpp). Returns the points marked.
int mark_reflection_runs(Profile& profile, const cv::Mat& roi_image, const Roi& roi);

// Sets marks[i] = 1 (marks: profile.count entries; the rest 0) on the
// profile's runs of light in a dark stretch that continue a reflection's
// geometric twin: a second line beside the stripe, a straight copy of it
// (mirrored or translated), whatever its brightness (see profile.cpp).
// Returns the points marked.
int mark_twin_runs(const Profile& profile, const cv::Mat& roi_image, const Roi& roi,
                   std::uint8_t* marks);

// Reads again (through `table`) the marked points whose column also holds
// another line as bright: the section's, beside its copy (see profile.cpp);
// their marks are cleared. Returns the points read again.
int reread_twin_columns(Profile& profile, const cv::Mat& roi_image, const Roi& roi,
                        const TriangulationTable& table, std::uint8_t* marks);

// Removes the points marks[i] != 0 flags, keeping the others' order.
// Returns the points removed.
int drop_marked_points(Profile& profile, const std::uint8_t* marks);

// Total-least-squares line through the profile points that
// `for_each_point` visits: it is called twice with a callback that takes a
// profile index, and must visit the same indices in the same order both
// times. Direction's sign arbitrary; n = 0 leaves the defaults.
struct TlsFit {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  Eigen::Vector2d dir{1.0, 0.0};
  double rms_mm = 0.0;  // RMS perpendicular distance
  int n = 0;            // points visited
};
template <typename ForEachPoint>
TlsFit tls_fit(const Profile& pr, ForEachPoint&& for_each_point) {
  TlsFit f;
  // The arrays and the count in locals: the passes then keep them in
  // registers (through the profile they were read again at every point).
  const double* y = pr.y_mm.data();
  const double* z = pr.z_mm.data();
  double sy = 0.0, sz = 0.0;
  int n = 0;
  for_each_point([&](int i) {
    sy += y[i];
    sz += z[i];
    ++n;
  });
  f.n = n;
  if (n == 0) return f;
  const double my = sy / n, mz = sz / n;
  double syy = 0.0, szz = 0.0, syz = 0.0;
  for_each_point([&](int i) {
    const double dy = y[i] - my, dz = z[i] - mz;
    syy += dy * dy;
    szz += dz * dz;
    syz += dy * dz;
  });
  const double theta = 0.5 * std::atan2(2.0 * syz, syy - szz);
  f.centroid = {my, mz};
  f.dir = {std::cos(theta), std::sin(theta)};
  const double half_tr = 0.5 * (syy + szz);
  const double disc = std::sqrt(0.25 * (syy - szz) * (syy - szz) + syz * syz);
  f.rms_mm = std::sqrt(std::max(0.0, half_tr - disc) / f.n);
  return f;
}

// A fitted line piece, in (y_S, z_S), mm.
struct Segment {
  int first = 0;  // profile indices, inclusive
  int last = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  Eigen::Vector2d dir = Eigen::Vector2d::UnitX();  // unit, from the first towards the last point
  double rms_mm = 0.0;                             // RMS perpendicular residual
  double max_dev_mm = 0.0;
  Eigen::Vector2d start = Eigen::Vector2d::Zero();  // first / last point projected onto the line
  Eigen::Vector2d end = Eigen::Vector2d::Zero();
  int chain = 0;  // segments of one chain are contiguous in the profile

  int points() const { return last - first + 1; }
  double length_mm() const { return (end - start).norm(); }
  // Signed perpendicular distance of q from the line (positive to the left of dir).
  double distance(const Eigen::Vector2d& q) const {
    const Eigen::Vector2d r = q - centroid;
    return dir.x() * r.y() - dir.y() * r.x();
  }
  Eigen::Vector2d project(const Eigen::Vector2d& q) const {
    return centroid + dir * dir.dot(q - centroid);
  }
};

inline constexpr int kMaxSegments = 48;

struct SegmentList {
  std::array<Segment, kMaxSegments> seg;
  int count = 0;
};

struct SegmentParams {
  double split_tol_mm = 0.06;   // split where a point lies farther than this from the chord
  double merge_rms_mm = 0.025;  // neighbours merge when one line fits both this well...
  double merge_max_mm = 0.08;   // ...and no point lies farther than this...
  // ...and the merged line's RMS is at most merge_rms_ratio times the two
  // pieces' pooled RMS, or at most merge_rms_floor_mm: a step or kink
  // smaller than merge_max_mm (a butt joint's 0.04 mm mismatch across a gap
  // of a few columns) stays two lines where the pieces themselves are
  // straight far beyond it, while pieces of one noisy line still merge.
  double merge_rms_ratio = 2.0;
  double merge_rms_floor_mm = 0.004;
  int min_points = 6;         // shorter pieces are outliers
  double max_jump_mm = 0.25;  // a larger step between consecutive points starts a new chain
  // ... except a step up to steep_jump_mm (0: none) where the chain's last
  // points (up to 4) run at least steep_course_px rows per column in the
  // image (or it holds one point): a steep face steps that far per column
  // (and twice as far across a lost column), along its own course; a chain
  // running flatter (a plate, a shallow face) steps that far only into
  // another surface, such as a root gap's lit wall across a lost column.
  // The pipeline sets both for V-groove (PipelineConfig::steep_face_jumps).
  double steep_jump_mm = 0.0;
  double steep_course_px = 1.5;
  // ... and only where the step, per column it crosses, is at most this
  // many times the chain's last points' own step per column (a face steps
  // along its own course; a step several times that leaves the face for
  // another surface, such as the root gap's floor between the faces). 0:
  // no such limit.
  double steep_step_ratio = 2.0;
  int max_gap_columns = 2;  // more missing columns than this start a new chain
  int refine_iterations = 2;
  // The running sums' loop in AVX2 where the CPU has it (checked once, at
  // construction): the same results to the last bit (tested); false forces
  // the SSE2 / NEON loop.
  bool use_avx2 = true;

  std::string validate() const;  // empty when valid, else the reason
};

// Total-least-squares line through profile points [first, last].
Segment fit_segment(const Profile& profile, int first, int last);

class Segmenter {
 public:
  Segmenter(const SegmentParams& params,
            int capacity);  // throws std::invalid_argument on bad params
  // Returns the number of segments (also out.count).
  int segment(const Profile& profile, SegmentList& out);
  const SegmentParams& params() const { return params_; }
  // After segment(): 1 for the profile points kept, 0 for those dropped as
  // outliers (short pieces and chains).
  const std::uint8_t* inlier_mask() const { return mask_.data(); }

 private:
  // Inlier sums over the profile's points before index i (i = 0 .. n), so
  // that a line over any range costs O(1) while the mask holds still (steps
  // 3 to 4 of the header comment): (y, z) taken about ref_ (a profile point),
  // and of each of y, z, y^2, z^2, y z (pairs (y, z), (y^2, z^2), (y z, 0))
  // its rounded running sum (from a bias, profile.cpp) and the sum of the rounding errors (a
  // double-double sum: a range's moment then comes out about as exact as
  // summing the range itself).
  // Two lanes (GCC / Clang vector extension: one SSE2 or NEON register).
  using Pair = double __attribute__((vector_size(16)));
  struct FitSums {
    Pair sum[3] = {};
    Pair err[3] = {};
  };
  void build_fit_sums(const Profile& pr, int n);
  Segment fit_from_sums(const Profile& pr, int first, int last) const;
  int inliers(int first, int last) const { return count_[last + 1] - count_[first]; }
  // A segment's inlier count and its points' stripe contrast and width
  // summed (exact: sums of floats in double, so in any order).
  struct StripeSums {
    double peak = 0.0, width = 0.0;
    int n = 0;
  };
  // With max_dev: also s's largest perpendicular distance of an inlier.
  // all_in: every point of s is an inlier (the mask is not read).
  StripeSums stripe_sums(const Profile& pr, const Segment& s, double* max_dev = nullptr,
                         bool all_in = false) const;

  SegmentParams params_;
  std::vector<std::array<int, 2>> stack_;  // split-and-merge work ranges
  std::vector<std::uint8_t> mask_;
  Eigen::Vector2d ref_ = Eigen::Vector2d::Zero();
  std::vector<FitSums> fit_sums_;
  std::vector<int> count_;
  std::vector<double> resid_;  // step 3b's residuals
  bool avx2_ = false;          // build_fit_sums' AVX2 loop (params_.use_avx2 and the CPU)
};

}  // namespace seamtrack::vision
