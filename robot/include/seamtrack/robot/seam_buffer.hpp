// The Seam Location Buffer of trajectory-based control: synchronised seam
// locations in B, in the order they were measured, with
//  - removal of unreliable measurements: status not ok, quality below a
//    threshold, points out of order, and outliers (a gate against the
//    prediction from the points before, then a robust test against the
//    local fit of the points around); an untested point at the end that
//    makes the next one fail the gate is removed instead of it, and a few
//    consecutive rejected points that agree with one another restart the
//    fit (robot/TRAJECTORY.md);
//  - filtering in the position domain: a weighted local quadratic fit in arc
//    length s over +-filter_half_width_mm, so the filter is the same at any
//    speed and at any measurement rate (the paper's argument: curvature is a
//    property of the seam's geometry, not of time);
//  - a prediction of the seam ahead of the last measurement, along the
//    osculating circle of the fit at the end (radius clamped).
// A measurement is tested against the fit of its neighbours once the
// measured seam reaches filter_half_width_mm (h) beyond it, and filtered
// once every neighbour within h is tested (a delay of 2 h in position, not
// in time).
//
// Units: mm. Frames: everything in B. Arc length s in mm from the first
// accepted measurement (along the accepted raw points).
// Memory: capacity raw and capacity filtered points, allocated at
// construction; add() never allocates. When full, the oldest raw points are
// forgotten (the filtered list keeps growing up to capacity, then refuses
// and counts). Not thread safe.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "seamtrack/core/seam.hpp"
#include "seamtrack/core/transform.hpp"
#include "seamtrack/robot/motion_buffer.hpp"

namespace seamtrack::robot {

// One synchronised seam location (T_B_C = T_B_S(t_s) * T_S_C, docs/conventions.md, "Time".7).
struct SeamLocation {
  std::uint64_t seq = 0;                            // trigger seq (order)
  Eigen::Vector3d p_B = Eigen::Vector3d::Zero();    // seam point, mm
  Eigen::Vector3d n_B = -Eigen::Vector3d::UnitZ();  // seam normal (out of the material)
  SeamStatus status = SeamStatus::kError;
  double quality = 0.0;  // 0..1
};

// From the synchronised seam frame and the sensor's measurement.
SeamLocation make_seam_location(std::uint64_t seq, const Transform& T_B_C,
                                const SeamMeasurement& m);

inline constexpr std::size_t kMaxRestartConsistent = 8;

struct SeamBufferOptions {
  std::size_t capacity = 8192;
  double min_quality = 0.3;           // below: rejected as unreliable
  double filter_half_width_mm = 4.0;  // local fit window +-h in arc length
  double gate_mm = 0.25;              // causal gate: distance from the prediction
  double gate_growth = 0.1;           // gate widening: + gate_growth * u^2 (u: mm beyond the end)
  int restart_after_rejects = 10;     // consecutive gate rejections: start afresh
  // ... or as soon as this many consecutive rejected points agree with one
  // another (advancing, within gate_mm of their chord): then the buffer's
  // end is what is wrong (an unflagged outlier, a step in the seam).
  int restart_consistent = 3;
  double robust_k = 5.0;              // local-fit test: k * running noise sigma ...
  double robust_floor_mm = 0.04;      // ... but never tighter than this
  double prediction_window_mm = 4.0;  // fit window at the end, for the prediction
  double min_radius_mm = 4.0;         // curvature clamp of the prediction
  double max_prediction_mm = 40.0;    // estimate() refuses beyond end + this

  std::string validate() const;  // empty when usable
};

enum class SeamAddResult : std::uint8_t {
  kAccepted = 0,
  kBadStatus = 1,
  kLowQuality = 2,
  kOutOfOrder = 3,  // seq not increasing, or the point lies behind the seam's end
  kOutlier = 4,     // outside the gate around the prediction
  kInvalid = 5,     // non-finite numbers
};
const char* to_string(SeamAddResult result);

struct SeamBufferStats {
  std::size_t added = 0;
  std::size_t invalid = 0;
  std::size_t accepted = 0;
  std::size_t bad_status = 0;
  std::size_t low_quality = 0;
  std::size_t out_of_order = 0;
  std::size_t outlier_gate = 0;      // rejected by the causal gate
  std::size_t outlier_fit = 0;       // accepted first, then removed by the local-fit test
  std::size_t outlier_replaced = 0;  // accepted first, removed when the next point showed it off
  std::size_t restarts = 0;
  std::size_t filtered_dropped = 0;  // filtered list full
};

// A point of the seam estimate.
struct SeamEstimate {
  double s_mm = 0.0;
  Eigen::Vector3d p_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d tangent_B = Eigen::Vector3d::UnitX();  // unit, along increasing s
  Eigen::Vector3d n_B = -Eigen::Vector3d::UnitZ();       // seam normal (from the measurements)
  double curvature_per_mm = 0.0;
  bool predicted = false;  // beyond the measured end
};

class SeamBuffer {
 public:
  explicit SeamBuffer(const SeamBufferOptions& options = {});  // throws std::invalid_argument

  SeamAddResult add(const SeamLocation& location);
  // Filters the remaining raw points (end of the seam: no more to come).
  void flush();
  void clear();

  const SeamBufferOptions& options() const { return options_; }
  const SeamBufferStats& stats() const { return stats_; }
  bool empty() const { return raw_.empty(); }
  // Arc length of the last accepted measurement (0 when empty).
  double measured_end_s() const;
  // Arc length of the oldest point still held (0 when empty).
  double measured_start_s() const { return raw_.empty() ? 0.0 : raw_.front().s; }
  // Last accepted raw point.
  std::optional<SeamEstimate> last_measured() const;

  // Filtered seam points in order of s.
  std::size_t filtered_count() const { return filtered_.size(); }
  const SeamEstimate& filtered(std::size_t i) const { return filtered_[i]; }

  // The seam at arc length s: from the local fit within the measured range,
  // the prediction beyond its end (up to max_prediction_mm). nullopt when
  // empty, before the oldest remembered point, or too far ahead.
  // curvature_share in [0, 1] scales the curvature the prediction follows
  // beyond the end (1: the osculating circle, 0: the straight tangent).
  std::optional<SeamEstimate> estimate(double s_mm, double curvature_share = 1.0) const;
  // The prediction from the end: s_end + ahead_mm.
  std::optional<SeamEstimate> predict(double ahead_mm, double curvature_share = 1.0) const;
  // Arc length of the point of the estimate nearest to p_B, searched from
  // s_hint_mm (within the measured range and the prediction).
  std::optional<double> project(const Eigen::Vector3d& p_B, double s_hint_mm) const;

 private:
  struct Raw {
    std::uint64_t seq = 0;
    double s = 0.0;
    Eigen::Vector3d p_B = Eigen::Vector3d::Zero();
    Eigen::Vector3d n_B = -Eigen::Vector3d::UnitZ();
    bool outlier = false;
    bool filtered = false;
  };
  struct LocalFit {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();  // at s0
    Eigen::Vector3d d1 = Eigen::Vector3d::UnitX();
    Eigen::Vector3d d2 = Eigen::Vector3d::Zero();  // second derivative
    Eigen::Vector3d n = -Eigen::Vector3d::UnitZ();
    double s0 = 0.0;
    int count = 0;
  };
  // Weighted quadratic fit over raw points with s in [s_lo, s_hi], centred
  // at s0; skip_index excludes one point (-1 none).
  // linear_only: a straight line (no curvature).
  std::optional<LocalFit> fit(double s0, double s_lo, double s_hi, long skip_index,
                              bool linear_only = false) const;
  SeamEstimate from_fit(const LocalFit& f, double s) const;
  SeamEstimate extrapolate(const LocalFit& end_fit, double s, double curvature_share = 1.0) const;
  std::optional<LocalFit> end_fit() const;
  std::optional<LocalFit> end_fit_at(double s_end, long skip_index, double min_span_mm) const;
  struct GateTest {
    double u = 0.0;            // advance beyond the fit's end, mm
    double residual_mm = 0.0;  // distance across the predicted seam
    bool pass = false;
  };
  GateTest gate_test(const LocalFit& f, const Eigen::Vector3d& p_B) const;
  bool replace_end_outlier(const Eigen::Vector3d& p_B);
  const Raw* last_kept() const;  // last point not flagged an outlier
  // Rejected points since the last acceptance; true when they call for a restart.
  bool push_candidate(const SeamLocation& loc);
  void restart_from_candidates();
  double noise_sigma_mm() const;  // running noise estimate
  // Distance of raw point i from the local fit of its neighbours within h
  // (< 0 when too few).
  double loo_residual(std::size_t i) const;
  double robust_threshold_mm() const;  // max(robust_floor_mm, robust_k * sigma)
  void filter_ready(bool all);

  SeamBufferOptions options_;
  BoundedBuffer<Raw> raw_;
  BoundedBuffer<SeamEstimate> filtered_;
  SeamBufferStats stats_;
  bool have_seq_ = false;
  std::uint64_t last_seq_ = 0;
  int consecutive_rejects_ = 0;
  static constexpr std::size_t kMaxCandidates = kMaxRestartConsistent;
  std::array<Raw, kMaxCandidates> candidates_{};
  std::size_t candidate_count_ = 0;
  std::size_t next_to_test_ = 0;    // index into raw_ of the next local-fit test
  std::size_t next_to_filter_ = 0;  // index into raw_ (both adjusted when raw_ drops)
  double u_last_ = 0.0;             // advance of the last point along the prediction
  double noise_mean_mm_ = 0.0;      // running mean of the leave-one-out residuals
  std::size_t noise_count_ = 0;
};

}  // namespace seamtrack::robot
