// Laser-stripe extraction: for every column of an ROI image, the sub-pixel row
// of the laser line, its peak value, its width and a validity flag.
//
// Input: a CV_8UC1 or CV_16UC1 image holding exactly the ROI (roi.width x
// roi.height pixels, any row stride). Output rows are FULL-FRAME sensor rows
// (roi.y added) and output index i is full-frame column roi.x + i, so what
// leaves this module never depends on the ROI (docs/conventions.md, "Files").
//
// Method (vision/README.md gives the details and the choices made):
//  1. one vectorised pass over the image takes the maximum of every column in
//     bands of `band_rows` rows (reads each pixel once);
//  2. per column, the bands that are local maxima above the thresholds are
//     candidate peaks (several per column: reflections, spatter); each gets its
//     peak row, contrast above the local background and half-maximum width;
//  3. one candidate (or none) per column is chosen by dynamic programming over
//     the columns: intensity scores each candidate (a width outside the
//     accepted range rejects it: spatter blobs, hot pixels), row jumps between
//     neighbouring columns cost (continuity);
//  4. the chosen peak is refined with the selected method: centre of gravity
//     in a window adapted to the measured width, Gaussian (weighted
//     log-parabola least squares on the unsaturated pixels, so saturated flat
//     tops are handled; optionally a censored fit of clipped columns), or Steger
//     (derivative-of-Gaussian zero crossing, width from the first-derivative extremes with the
//     smoothing bias removed);
//  5. columns whose line the ROI's first or last row cuts (biased centre) and
//     short isolated runs of columns (spatter specks) are invalidated.
//
// Memory: StripeExtractor allocates all its scratch space in its constructor
// for the largest ROI it is built for; extract() never allocates, never
// throws and uses no threads or clocks. StripeColumns is caller-owned and
// preallocated. One extractor must not be used by two threads at once;
// separate extractors are independent.
#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::vision {

enum class StripeMethod : std::uint8_t { kCentroid = 0, kGaussian = 1, kSteger = 2 };
inline constexpr int kStripeMethodCount = 3;
// Names on the command line and in files: centroid, gaussian, steger.
std::string_view to_string(StripeMethod method);
std::optional<StripeMethod> stripe_method_from_string(std::string_view name);

// Why a frame could not be processed at all (bad input, not a bad image).
enum class FrameError : std::uint8_t {
  kNone = 0,
  kBadType,       // not CV_8UC1 / CV_16UC1
  kSizeMismatch,  // image size differs from the ROI's size
  kRoiTooLarge,   // ROI larger than the extractor / pipeline was built for
  kRoiOutside,    // ROI not inside the sensor image or the configured region
  kBadWindow,     // seam search window not finite or its half width not positive
};
std::string_view to_string(FrameError error);

struct StripeParams {
  StripeMethod method = StripeMethod::kGaussian;
  // Intensities are fractions of full scale: 255 for 8-bit images, and
  // `full_scale_16` for 16-bit images (65535, or 4095 for 12-bit data).
  double full_scale_16 = 65535.0;
  double min_peak = 0.10;      // a candidate's peak must reach this
  double min_contrast = 0.06;  // peak minus local background must reach this
  // A face steep in the image spreads a column's light over several rows:
  // its peak falls as its FWHM grows while the column's integrated light
  // stays. With spread_lines, a candidate whose FWHM is at least
  // spread_min_ratio times the flat line's (spread_ref_fwhm_px) is scored
  // in the continuity DP by its integrated light (contrast times FWHM /
  // spread_ref_fwhm_px) instead of its contrast, where a neighbouring
  // column holds a candidate one face slope away (at least 1.5 rows, at most
  // its FWHM: a steep face moves from column to column, a wide spatter blob
  // or a glow does not). spread_floor < 1 also lets such a line pass below
  // the peak thresholds (peak and contrast times FWHM / spread_ref_fwhm_px
  // must reach min_peak and min_contrast, the raw values at least
  // spread_floor of them); at 1 (the default) the thresholds stay, and no
  // more candidates are examined than without the option.
  // Off by default: on the V-groove sets it finds the steep faces (more
  // noisy frames ok) but the root's depth from the faces' dim end columns
  // misses the seam RMS targets (vision/doc/stripe.md, "Steep faces").
  bool spread_lines = false;
  double spread_ref_fwhm_px = 3.0;  // the flat plate's line: sigma 1 px plus blur
  double spread_min_ratio = 2.0;
  double spread_floor = 1.0;
  double saturation = 0.995;  // pixels at or above this count as saturated
  // Gaussian method: a column with saturated pixels is fitted as censored
  // data (a saturated pixel says only "at least this bright";
  // vision/doc/stripe.md, "Saturated stripes"); false: the log-parabola on the unsaturated flanks
  // alone, else the plateau's centroid. Off by default: on clipped Gaussian
  // lines it halves the flank fit's error, but on the committed hard sets
  // (spatter, shiny walls) it moves rows by enough that one tilted butt
  // frame the quality gate otherwise refuses passes with a wrong seam point.
  bool censored_fit = false;
  double min_width_px = 0.8;  // accepted half-maximum width (FWHM), rows
  double max_width_px = 12.0;
  int window_half_px = 8;        // rows each side of the peak used for the fit (2..30)
  int band_rows = 8;             // rows per band of the candidate pass (2..64)
  int max_candidates = 3;        // candidates kept per column (1..8)
  double steger_sigma_px = 1.2;  // scale of the derivative-of-Gaussian kernels (0.5..6)
  // Continuity (dynamic programming): cost of a row jump between neighbouring
  // columns, per row of jump, up to a cap (a real step in the profile costs the
  // cap once); cost of leaving a column without a stripe.
  // The first jump_free_px rows of a jump are free: a steep face (a V-groove
  // wall, slope up to a few rows per column) is continuous too.
  double jump_free_px = 1.5;
  double jump_cost_per_px = 0.08;
  double jump_cost_max = 1.5;
  double none_cost = 0.9;
  int min_run_columns = 3;  // shorter runs of valid columns are dropped
  // A line whose centre lies closer than this many of its FWHM to the ROI's
  // first or last row is cut by the ROI's edge: its centre is biased (1.3 px
  // at 1.6 rows from the last row, FWHM 3.1) and the column is invalid.
  // 0 keeps such columns.
  double edge_margin_fwhm = 1.0;
  // A one-column hole at a row step (the DP leaves the step column empty as
  // the cheaper path) gets back a candidate that continues one side, as
  // strong and narrow as that side's line: the plate edge's last column.
  bool fill_step_holes = true;
  // false: the portable scalar candidate pass, continuity DP and Gaussian
  // fit, one column (one DP state) at a time (the same result to the last
  // bit, tested)
  bool use_simd = true;
  // With use_simd, on x86-64: the AVX2 passes (band pass with the rows
  // holding each band's maximum, band selection 32 columns a vector,
  // candidate tests 8 columns at once) where the processor has AVX2; false:
  // the SSE2 path a processor without AVX2 takes (the same result, tested).
  bool use_avx2 = true;

  // Empty string when valid, else the reason (names the field).
  std::string validate() const;
};

// Per-column result, caller-owned. Construct with the largest ROI width; the
// extractor fills `count` = roi.width entries.
struct StripeColumns {
  explicit StripeColumns(int capacity = 0) { reserve(capacity); }
  void reserve(int capacity);
  int capacity() const { return static_cast<int>(row_px.size()); }

  Roi roi;        // the ROI this result belongs to (full-frame)
  int count = 0;  // number of columns filled (= roi.width)
  int valid_count = 0;
  std::vector<float> row_px;        // full-frame sub-pixel row of the line centre
  std::vector<float> peak;          // peak value above the local background, image units
  std::vector<float> width_px;      // FWHM of the line across the column, rows
  std::vector<std::uint8_t> valid;  // 1 = a line was found in this column
  // 1 = a line was found but the ROI's first or last rows cut it
  // (StripeParams::edge_margin_fwhm; valid is 0, row, peak and width are kept)
  std::vector<std::uint8_t> cut;
  int cut_count = 0;  // columns with cut set
  int full_column(int i) const { return roi.x + i; }
};

class StripeExtractor {
 public:
  // Allocates scratch space for ROIs up to max_width x max_height. Throws
  // std::invalid_argument (naming the field) for invalid parameters.
  StripeExtractor(const StripeParams& params, int max_width, int max_height);

  // Fills `out` for this frame. Returns kNone on success (even if no column
  // holds a line: see out.valid_count); on bad input returns the error and
  // leaves out.count = 0. No allocation, no exceptions.
  FrameError extract(const cv::Mat& roi_image, const Roi& roi, StripeColumns& out);

  const StripeParams& params() const { return params_; }
  int max_width() const { return max_width_; }
  int max_height() const { return max_height_; }

 private:
  struct Candidate {
    float peak_value;  // raw peak value
    float contrast;    // peak - background
    float width_px;    // FWHM
    float background;
    float strength;    // the DP's score: contrast, or a spread line's integrated light
    std::int16_t row;  // ROI row of the peak
  };
  template <typename T>
  void run(const cv::Mat& img, StripeColumns& out);
  // The candidate tests' thresholds in image units (find_candidates).
  struct CandidateLimits {
    float thr_peak, thr_contrast, thr_peak_low, thr_contrast_low;
    float inv_ref_fwhm, spread_min, min_width, max_width;
    int hw;
  };
  CandidateLimits candidate_limits(double scale) const;
  // Every column; gathered: the band pass was band_pass_eq8 (band_eq_
  // holds this frame's words) and find_candidates_gather may run.
  template <typename T>
  void find_candidates(const cv::Mat& img, double scale, bool gathered);
  // Columns col_begin .. width - 1, one at a time (the reference); appends to
  // strongest_ from index *strongest_count on and advances it.
  template <typename T>
  void find_candidates_columns(const cv::Mat& img, const CandidateLimits& lim, int col_begin,
                               int* strongest_count);
  // x86-64 with AVX2 (checked at run time, gather_), 8-bit images, 8-row
  // bands: the same tests on 8 columns at once with gathered pixels, the
  // same arithmetic per column, so the same candidates; returns the number
  // of leading columns done (groups of 8 whose gathers stay inside the
  // image's allocation, then one group of 8 reading the 4 bytes that end at
  // each pixel), the rest is find_candidates_columns'. Defined on x86-64
  // only.
  int find_candidates_gather(const cv::Mat& img, const CandidateLimits& lim, int* strongest_count);
  // Its groups of 8 columns from begin to end (a multiple of 8 apart);
  // kEnding: each pixel read as the 4 bytes that end at it (the last
  // columns). Returns end.
  template <bool kEnding>
  int gather_columns(const cv::Mat& img, const CandidateLimits& lim, int* strongest_count,
                     int begin, int end);
  bool gather_ = false;
  template <typename T>
  bool refine(const cv::Mat& img, int col, const Candidate& cand, double scale, float* row,
              float* width);
  // Steger's row of a wide line at the line's own scale (refine): offset
  // from `row0` into *x; false (keep the fixed scale's) where a pixel near
  // it is saturated or no crossing lies within reach of `x0`.
  template <typename T>
  bool wide_line_row(const cv::Mat& img, int col, int row0, float x0, float fwhm, double scale,
                     float* x) const;
  // The Gaussian fit of up to 4 chosen columns at once, vectorised across
  // the columns; the same arithmetic in the same order per column as
  // refine(), so the same result. In two passes over all groups (gather
  // and moments; solve and results); LaneFit carries a group between them.
  struct LaneFit {
    alignas(16) float moments[8][4];        // s0, s1, s2, s3, s4, t0, t1, t2 per lane
    alignas(16) std::int32_t used[4];       // pixels in the fit
    alignas(16) std::int32_t saturated[4];  // nonzero: a saturated pixel in the window
    alignas(16) std::int64_t centre_ok[4];  // the solve's tests (nonzero: passed)
    alignas(16) double xc[4];               // centre, rows from the peak row
    alignas(16) double sig2[4];             // sigma^2, rows^2
    alignas(16) float cand_row[4];          // the candidates' rows (ROI rows)
    alignas(16) float contrast[4];          // the candidates' contrasts
    const int* cols = nullptr;              // the group's columns (lane_order_)
    int lanes = 0;
    int half_fit = 0;
  };
  int gaussian_half_fit(const Candidate& cand) const;  // rows each side of the peak
  // The Gaussian method on a column with saturated pixels: the censored fit
  // (vision/doc/stripe.md, "Saturated stripes"); the row offset from cand.row
  // into *x, the FWHM into *width; false where it does not converge (the
  // caller keeps its flank fit or plateau centroid).
  template <typename T>
  bool censored_gaussian(const cv::Mat& img, int col, const Candidate& cand, double scale, float* x,
                         float* width) const;
  float ln_diff16(float d) const;  // ln(d) for a 16-bit difference d >= 1
  template <typename T>
  void gather_gaussian_lanes(const cv::Mat& img, const int* cols, int lanes, int half_fit,
                             double scale, LaneFit& fit) const;
  // x86-64 with AVX2 (gather_), 8-bit: two groups at once, lanes 0-3 into
  // fit_a and 4 .. lanes - 1 into fit_b (5 <= lanes <= 8), the same moments
  // as two gather_gaussian_lanes calls. Defined on x86-64 only.
  void gather_gaussian_lanes8(const cv::Mat& img, const int* cols, int lanes, int half_fit,
                              double scale, LaneFit& fit_a, LaneFit& fit_b) const;
  // run()'s groups of lanes for 8-bit images with AVX2 (gather_): every half
  // window's columns (lane_order_ from group_start[g] to group_start[g + 1],
  // g < groups) two groups of lanes a call of gather_gaussian_lanes8
  // (inlined) where more than one is left, else one of
  // gather_gaussian_lanes; returns the groups filled in lane_fit_.
  int gather_groups8(const cv::Mat& img, const int* group_start, int groups, double scale);
  static void solve_gaussian_lanes(LaneFit& fit);
  // x86-64 with AVX2 (gather_), 8-bit: solve_gaussian_lanes and
  // finish_gaussian_lanes in one, the same results. Defined on x86-64 only.
  void solve_finish_lanes8(const cv::Mat& img, LaneFit& fit, StripeColumns& out) const;
  // solve_finish_lanes8 of lane_fit_[0 .. groups) in one call (its body
  // inlined in the loop: no call and return a group)
  void solve_finish_groups8(const cv::Mat& img, int groups, StripeColumns& out);
  // x86-64 with AVX2 (gather_), 8-bit, censored_fit off: the results of a
  // solved group (centre_ok, xc, sig2 filled) with a saturated lane whose
  // fit failed: such a lane takes its plateau's centroid, the same results
  // as finish_gaussian_lanes. Defined on x86-64 only.
  void plateau_finish_lanes8(const cv::Mat& img, const LaneFit& fit, StripeColumns& out) const;
  template <typename T>
  void finish_gaussian_lanes(const cv::Mat& img, const LaneFit& fit, StripeColumns& out) const;
  // spread_lines: a spread candidate keeps its integrated-light score only
  // where a neighbouring column holds a candidate one face slope away
  // (vision/doc/stripe.md, "Steep faces"); elsewhere (a wide spatter blob, a glow) it is
  // scored by its contrast.
  void credit_steep_faces(int width);
  // integer_contrast: every candidate's contrast is a whole number 0..255
  // (8-bit images).
  void select_by_continuity(int width, bool integer_contrast);

  StripeParams params_;
  int max_width_ = 0;
  int max_height_ = 0;
  int max_bands_ = 0;
  int kmax_ = 0;
  std::vector<std::uint16_t> band_max_;  // bands x width
  std::vector<std::uint8_t> band_max8_;  // the same for 8-bit images
  // bands x width: the rows holding each band's maximum (band_pass_eq8;
  // allocated where the gathered pass runs)
  std::vector<std::uint16_t> band_eq_;
  std::vector<std::uint8_t> band_mask_;  // per column: the band before's bits (band_pass_eq8)
  std::vector<Candidate> cand_;          // width x kmax
  std::vector<std::uint8_t> cand_count_;
  std::vector<std::uint16_t> floor_;    // per column: darkest band's maximum
  std::vector<std::int16_t> top_band_;  // kmax x width: strongest bands
  std::vector<std::uint16_t> top_val_;
  std::vector<float> strongest_;       // per column with a candidate: its strongest contrast
  int strongest_count_ = 0;            // entries of strongest_ filled this frame
  std::vector<std::int8_t> dp_back_;   // width x (kmax + 1)
  std::vector<float> dp_run_;          // 2 x width: a one-candidate run's jump and unary costs
  std::vector<std::int8_t> choice_;    // per column: candidate index or -1
  std::vector<std::int8_t> half_fit_;  // per column: the Gaussian fit's half window
  std::vector<int> chosen_row_;        // per column (AVX2): the chosen candidate's row,
  std::vector<float> chosen_bg_;       // background and contrast ahead of the counting sort
  std::vector<float> chosen_contrast_;
  std::vector<int> lane_order_;       // chosen columns grouped by half window (padded by 8)
  std::vector<int> lane_row_;         // lane_order_'s columns' chosen candidates' rows,
  std::vector<float> lane_bg_;        // backgrounds and contrasts in the same order
  std::vector<float> lane_contrast_;  // (padded by 8: the 8-lane fit loads 8 at a time)
  std::vector<LaneFit> lane_fit_;     // the lanes' fits between their passes
  std::vector<float> ln_lut_;         // ln(k) for 8-bit differences k = -255..255 (0 at k <= 0)
  std::vector<float> fit_lut8_;       // {k, k^2, k^2 ln k, 0} for the same k (the lanes' fit)
  std::vector<float> fit_lut8w_;      // {k |k|, k^2 ln k} for the same k (the 8-lane fit)
  std::vector<float> ln_half_lut_;    // ln(k / 2) for 16-bit differences (empty above 14 bit)
  std::vector<float> steger_k1_;      // derivative-of-Gaussian kernels
  std::vector<float> steger_k2_;
  int steger_radius_ = 0;
  // First-derivative kernels of the wide-line scales (see refine): kernel i
  // has sigma kWideSigma0 + i * kWideSigmaStep and radius ceil(3 sigma),
  // stored at wide_k1_[i * kWideKernelStride + radius + k].
  std::vector<float> wide_k1_;
};

// The vectorised candidate pass on its own (exposed for tests and
// benchmarks): out[b * roi_width + c] = max of column c over rows
// [b * band_rows, min((b + 1) * band_rows, height)). `simd` false runs the
// portable scalar loop; both give identical results.
void column_band_max(const cv::Mat& img, int band_rows, std::uint16_t* out, bool simd);

}  // namespace seamtrack::vision
