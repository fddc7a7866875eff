// Seam Location Buffer: reliability checks, position-domain filter and
// prediction (see the header).
//
// Local fit: p(s) ~ a + b (s - s0) + c (s - s0)^2, per coordinate, weighted
// least squares over the accepted points in a window of arc length. Its
// derivatives give the tangent b/|b| and the curvature vector
// (2c - (2c . t) t) / |b|^2. The prediction follows the circle with that
// tangent and curvature from the end of the measured seam.
#include "seamtrack/robot/seam_buffer.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace seamtrack::robot {
namespace {

constexpr double kSpreadEps = 1e-6;        // mm: window narrower than this -> constant
constexpr double kMinEndSpanMm = 1.5;      // measured length needed for a prediction
constexpr double kMinAdvanceMm = 0.02;     // a new point must lie this far beyond the end
constexpr double kRayleighMean = 1.2533;   // mean of |2D Gaussian| / sigma
constexpr std::size_t kNoiseMemory = 200;  // points in the running noise mean
constexpr int kMinSideSupport = 2;         // neighbours needed on each side for the test

bool finite(const Eigen::Vector3d& v) {
  return v.allFinite();
}

}  // namespace

SeamLocation make_seam_location(std::uint64_t seq, const Transform& T_B_C,
                                const SeamMeasurement& m) {
  SeamLocation loc;
  loc.seq = seq;
  loc.p_B = T_B_C.translation();
  loc.n_B = -T_B_C.linear().col(2);  // z_C = -n
  loc.status = m.status;
  loc.quality = m.quality;
  return loc;
}

std::string SeamBufferOptions::validate() const {
  if (capacity < 8) return "capacity must be at least 8";
  if (!(min_quality >= 0.0 && min_quality <= 1.0)) return "min_quality must be in [0, 1]";
  if (!(filter_half_width_mm > 0.0)) return "filter_half_width_mm must be > 0";
  if (!(gate_mm > 0.0)) return "gate_mm must be > 0";
  if (!(gate_growth >= 0.0)) return "gate_growth must be >= 0";
  if (restart_after_rejects < 1) return "restart_after_rejects must be >= 1";
  if (!(robust_k > 0.0)) return "robust_k must be > 0";
  if (!(robust_floor_mm > 0.0)) return "robust_floor_mm must be > 0";
  if (!(prediction_window_mm > 0.0)) return "prediction_window_mm must be > 0";
  if (!(min_radius_mm > 0.0)) return "min_radius_mm must be > 0";
  if (!(max_prediction_mm >= 0.0)) return "max_prediction_mm must be >= 0";
  return {};
}

const char* to_string(SeamAddResult result) {
  switch (result) {
    case SeamAddResult::kAccepted:
      return "accepted";
    case SeamAddResult::kBadStatus:
      return "status not ok";
    case SeamAddResult::kLowQuality:
      return "quality below threshold";
    case SeamAddResult::kOutOfOrder:
      return "out of order";
    case SeamAddResult::kOutlier:
      return "outlier";
    case SeamAddResult::kInvalid:
      return "non-finite values";
  }
  return "unknown";
}

SeamBuffer::SeamBuffer(const SeamBufferOptions& options)
    : options_(options),
      raw_(std::max<std::size_t>(options.capacity, 8)),
      filtered_(std::max<std::size_t>(options.capacity, 8)) {
  const std::string problem = options.validate();
  if (!problem.empty()) throw std::invalid_argument("SeamBufferOptions: " + problem);
}

void SeamBuffer::clear() {
  raw_.clear();
  filtered_.clear();
  stats_ = {};
  have_seq_ = false;
  last_seq_ = 0;
  consecutive_rejects_ = 0;
  next_to_test_ = 0;
  next_to_filter_ = 0;
  noise_mean_mm_ = 0.0;
  noise_count_ = 0;
}

double SeamBuffer::measured_end_s() const {
  for (std::size_t i = raw_.size(); i-- > 0;) {
    if (!raw_[i].outlier) return raw_[i].s;
  }
  return 0.0;
}

std::optional<SeamEstimate> SeamBuffer::last_measured() const {
  for (std::size_t i = raw_.size(); i-- > 0;) {
    if (raw_[i].outlier) continue;
    SeamEstimate e;
    if (auto f = end_fit()) e = from_fit(*f, raw_[i].s);
    e.s_mm = raw_[i].s;
    e.p_B = raw_[i].p_B;
    e.n_B = raw_[i].n_B;
    return e;
  }
  return std::nullopt;
}

std::optional<SeamBuffer::LocalFit> SeamBuffer::fit(double s0, double s_lo, double s_hi,
                                                    long skip_index) const {
  // Tricube weights about s0 over the larger half-width; a one-sided window
  // (s_hi == s0, the end) uses uniform weights for the curvature.
  const double half = std::max(s0 - s_lo, s_hi - s0) * 1.0001 + 1e-9;
  const bool one_sided = (s_hi - s0) < 1e-9 || (s0 - s_lo) < 1e-9;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d rhs = Eigen::Matrix3d::Zero();  // columns x, y, z
  Eigen::Vector3d n_sum = Eigen::Vector3d::Zero();
  double s_min = 1e300, s_max = -1e300;
  int count = 0;
  for (std::size_t i = 0; i < raw_.size(); ++i) {
    const Raw& r = raw_[i];
    if (r.outlier || static_cast<long>(i) == skip_index) continue;
    if (r.s < s_lo || r.s > s_hi) continue;
    const double x = r.s - s0;
    double w = 1.0;
    if (!one_sided) {
      const double u = std::min(1.0, std::abs(x) / half);
      const double t = 1.0 - u * u * u;
      w = t * t * t + 1e-3;
    }
    const Eigen::Vector3d phi(1.0, x, x * x);
    A += w * phi * phi.transpose();
    rhs += w * phi * r.p_B.transpose();
    n_sum += w * r.n_B;
    s_min = std::min(s_min, r.s);
    s_max = std::max(s_max, r.s);
    ++count;
  }
  if (count == 0) return std::nullopt;
  LocalFit f;
  f.s0 = s0;
  f.count = count;
  f.n = n_sum.norm() > 0.0 ? Eigen::Vector3d(n_sum.normalized())
                           : Eigen::Vector3d(-Eigen::Vector3d::UnitZ());
  const double spread = s_max - s_min;
  if (count >= 3 && spread > 2.0 * kSpreadEps) {
    Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
    if (ldlt.info() == Eigen::Success && ldlt.isPositive()) {
      const Eigen::Matrix3d coef = ldlt.solve(rhs);  // rows a, b, c
      if (coef.allFinite()) {
        f.p = coef.row(0).transpose();
        f.d1 = coef.row(1).transpose();
        f.d2 = 2.0 * coef.row(2).transpose();
        // A quadratic from a narrow one-sided window is mostly noise in c.
        return f;
      }
    }
  }
  if (count >= 2 && spread > kSpreadEps) {
    const Eigen::Matrix2d A2 = A.topLeftCorner<2, 2>();
    const Eigen::Matrix<double, 2, 3> r2 = rhs.topRows<2>();
    const Eigen::Matrix<double, 2, 3> coef = A2.ldlt().solve(r2);
    f.p = coef.row(0).transpose();
    f.d1 = coef.row(1).transpose();
    f.d2.setZero();
    return f;
  }
  f.p = rhs.row(0).transpose() / A(0, 0);
  f.d1 = Eigen::Vector3d::UnitX();  // no direction information
  f.d2.setZero();
  f.count = 1;
  return f;
}

SeamEstimate SeamBuffer::from_fit(const LocalFit& f, double s) const {
  const double x = s - f.s0;
  SeamEstimate e;
  e.s_mm = s;
  e.p_B = f.p + f.d1 * x + 0.5 * f.d2 * x * x;
  const Eigen::Vector3d d1 = f.d1 + f.d2 * x;
  const double speed = d1.norm();
  e.tangent_B = speed > 0.0 ? Eigen::Vector3d(d1 / speed) : Eigen::Vector3d::UnitX();
  if (speed > 0.0) {
    const Eigen::Vector3d k = (f.d2 - f.d2.dot(e.tangent_B) * e.tangent_B) / (speed * speed);
    e.curvature_per_mm = k.norm();
  }
  e.n_B = f.n;
  return e;
}

std::optional<SeamBuffer::LocalFit> SeamBuffer::end_fit() const {
  if (raw_.empty()) return std::nullopt;
  const double s_end = measured_end_s();
  // A direction from points closer together than this is mostly noise.
  if (s_end - measured_start_s() < kMinEndSpanMm) return std::nullopt;
  return fit(s_end, s_end - options_.prediction_window_mm, s_end, -1);
}

SeamEstimate SeamBuffer::extrapolate(const LocalFit& f, double s) const {
  const SeamEstimate at_end = from_fit(f, f.s0);
  const Eigen::Vector3d t = at_end.tangent_B;
  const double speed = (f.d1).norm();
  Eigen::Vector3d k = Eigen::Vector3d::Zero();
  if (speed > 0.0) k = (f.d2 - f.d2.dot(t) * t) / (speed * speed);
  double kappa = k.norm();
  const double kappa_max = 1.0 / options_.min_radius_mm;
  const double u = s - f.s0;
  SeamEstimate e = at_end;
  e.s_mm = s;
  e.predicted = u > 0.0;
  if (kappa < 1e-9) {
    e.p_B = at_end.p_B + t * u;
    e.tangent_B = t;
    e.curvature_per_mm = 0.0;
    return e;
  }
  const Eigen::Vector3d n = k / kappa;
  kappa = std::min(kappa, kappa_max);
  const double R = 1.0 / kappa;
  const double phi = u / R;
  e.p_B = at_end.p_B + R * std::sin(phi) * t + R * (1.0 - std::cos(phi)) * n;
  e.tangent_B = std::cos(phi) * t + std::sin(phi) * n;
  e.curvature_per_mm = kappa;
  return e;
}

std::optional<SeamEstimate> SeamBuffer::predict(double ahead_mm) const {
  if (ahead_mm > options_.max_prediction_mm) return std::nullopt;
  auto f = end_fit();
  if (!f || f->count < 2) return std::nullopt;
  return extrapolate(*f, f->s0 + std::max(0.0, ahead_mm));
}

std::optional<SeamEstimate> SeamBuffer::estimate(double s_mm) const {
  if (raw_.empty() || !std::isfinite(s_mm)) return std::nullopt;
  const double s_end = measured_end_s();
  if (s_mm < raw_.front().s - 1e-9) return std::nullopt;
  if (s_mm > s_end) return predict(s_mm - s_end);
  const double h = options_.filter_half_width_mm;
  auto f = fit(s_mm, s_mm - h, s_mm + h, -1);
  if (!f || f->count < 2) {
    // Too few points around s: the prediction from the end is the best guess.
    auto g = end_fit();
    if (!g || g->count < 2) return std::nullopt;
    return extrapolate(*g, s_mm);
  }
  return from_fit(*f, s_mm);
}

std::optional<double> SeamBuffer::project(const Eigen::Vector3d& p_B, double s_hint_mm) const {
  if (raw_.empty()) return std::nullopt;
  const double s_lo = raw_.front().s;
  const double s_hi = measured_end_s() + options_.max_prediction_mm;
  double s = std::clamp(s_hint_mm, s_lo, s_hi);
  constexpr int kIterations = 6;
  for (int it = 0; it < kIterations; ++it) {
    auto e = estimate(s);
    if (!e) return std::nullopt;
    const double step = (p_B - e->p_B).dot(e->tangent_B);
    s = std::clamp(s + step, s_lo, s_hi);
    if (std::abs(step) < 1e-6) break;
  }
  return s;
}

SeamAddResult SeamBuffer::add(const SeamLocation& loc) {
  ++stats_.added;
  if (!finite(loc.p_B) || !finite(loc.n_B) || !std::isfinite(loc.quality)) {
    ++stats_.invalid;
    return SeamAddResult::kInvalid;
  }
  if (have_seq_ && loc.seq <= last_seq_) {
    ++stats_.out_of_order;
    return SeamAddResult::kOutOfOrder;
  }
  have_seq_ = true;
  last_seq_ = loc.seq;
  if (loc.status != SeamStatus::kOk) {
    ++stats_.bad_status;
    return SeamAddResult::kBadStatus;
  }
  if (loc.quality < options_.min_quality) {
    ++stats_.low_quality;
    return SeamAddResult::kLowQuality;
  }

  double s_new = 0.0;
  const Raw* last = nullptr;
  for (std::size_t i = raw_.size(); i-- > 0;) {
    if (!raw_[i].outlier) {
      last = &raw_[i];
      break;
    }
  }
  if (last != nullptr) {
    const double gap = (loc.p_B - last->p_B).norm();
    auto f = end_fit();
    if (f && f->count >= 2) {
      // Distance from the predicted seam, at the new point's own place.
      double u = (loc.p_B - f->p).dot(from_fit(*f, f->s0).tangent_B);
      SeamEstimate e = extrapolate(*f, f->s0 + u);
      for (int it = 0; it < 2; ++it) {
        u += (loc.p_B - e.p_B).dot(e.tangent_B);
        e = extrapolate(*f, f->s0 + u);
      }
      Eigen::Vector3d r = loc.p_B - e.p_B;
      r -= r.dot(e.tangent_B) * e.tangent_B;
      if (u < kMinAdvanceMm) {
        // Behind or at the seam's end: no new information along the seam.
        ++stats_.out_of_order;
        return SeamAddResult::kOutOfOrder;
      }
      u_last_ = u;
      // The gate widens with the square of the distance from the end: a
      // change of curvature dk moves the seam dk u^2 / 2 off the prediction.
      const double gate = options_.gate_mm + options_.gate_growth * u * u;
      if (r.norm() > gate) {
        ++stats_.outlier_gate;
        if (++consecutive_rejects_ < options_.restart_after_rejects) {
          return SeamAddResult::kOutlier;
        }
        // The seam really is elsewhere (a step, a lost track): start afresh
        // from this point, keeping what was filtered so far.
        ++stats_.restarts;
        filter_ready(true);
        const double s_end = measured_end_s();
        raw_.clear();
        next_to_test_ = 0;
        next_to_filter_ = 0;
        consecutive_rejects_ = 0;
        s_new = s_end + gap;
        Raw fresh;
        fresh.seq = loc.seq;
        fresh.s = s_new;
        fresh.p_B = loc.p_B;
        fresh.n_B = loc.n_B;
        raw_.push_back(fresh);
        ++stats_.accepted;
        return SeamAddResult::kAccepted;
      }
    }
    // Arc length: along the predicted seam (the chord overestimates it when
    // the points scatter across the seam).
    s_new = (f && f->count >= 2) ? f->s0 + std::max(u_last_, kMinAdvanceMm) : last->s + gap;
  }
  consecutive_rejects_ = 0;
  if (raw_.full()) {
    if (next_to_filter_ == 0) filter_ready(true);
    raw_.pop_front();
    if (next_to_test_ > 0) --next_to_test_;
    if (next_to_filter_ > 0) --next_to_filter_;
  }
  Raw r;
  r.seq = loc.seq;
  r.s = s_new;
  r.p_B = loc.p_B;
  r.n_B = loc.n_B;
  raw_.push_back(r);
  ++stats_.accepted;
  filter_ready(false);
  return SeamAddResult::kAccepted;
}

void SeamBuffer::flush() {
  filter_ready(true);
}

void SeamBuffer::filter_ready(bool all) {
  const double h = options_.filter_half_width_mm;
  const double s_end = measured_end_s();
  // 1. Leave-one-out test of each point whose window is complete: its
  //    distance from the fit of its neighbours against the running noise.
  while (next_to_test_ < raw_.size()) {
    Raw& c = raw_[next_to_test_];
    if (!all && s_end < c.s + h) break;
    const long ci = static_cast<long>(next_to_test_);
    ++next_to_test_;
    if (c.outlier) continue;
    // Only with support on both sides: an extrapolation is no reference
    // (and flagging on one would cascade through the following points).
    int before = 0, after = 0;
    for (std::size_t i = 0; i < raw_.size(); ++i) {
      const Raw& r = raw_[i];
      if (r.outlier || static_cast<long>(i) == ci || r.s < c.s - h || r.s > c.s + h) continue;
      if (r.s < c.s) ++before;
      if (r.s > c.s) ++after;
    }
    if (before < kMinSideSupport || after < kMinSideSupport) continue;
    auto f = fit(c.s, c.s - h, c.s + h, ci);
    if (!f || f->count < 3) continue;
    const SeamEstimate e = from_fit(*f, c.s);
    Eigen::Vector3d d = c.p_B - e.p_B;
    d -= d.dot(e.tangent_B) * e.tangent_B;
    const double res = d.norm();
    // A 2D residual norm of Gaussian noise sigma has mean 1.25 sigma.
    const double sigma = noise_count_ > 0 ? noise_mean_mm_ / kRayleighMean : 0.0;
    const double thr = std::max(options_.robust_floor_mm, options_.robust_k * sigma);
    if (res > thr) {
      c.outlier = true;
      ++stats_.outlier_fit;
      continue;
    }
    ++noise_count_;
    const double w = 1.0 / static_cast<double>(std::min<std::size_t>(noise_count_, kNoiseMemory));
    // Winsorised, so that neighbours of an outlier do not inflate the noise.
    const double cap =
        2.0 * std::max(sigma * kRayleighMean, options_.robust_floor_mm / options_.robust_k);
    noise_mean_mm_ += w * (std::min(res, cap) - noise_mean_mm_);
  }
  // 2. Filter each point whose neighbours within h are all tested.
  while (next_to_filter_ < next_to_test_) {
    Raw& c = raw_[next_to_filter_];
    const bool window_tested = next_to_test_ >= raw_.size() ? (all || s_end >= c.s + 2.0 * h)
                                                            : raw_[next_to_test_].s > c.s + h;
    if (!window_tested && !all) break;
    ++next_to_filter_;
    if (c.outlier) continue;
    auto f = fit(c.s, c.s - h, c.s + h, -1);
    if (!f) continue;
    c.filtered = true;
    if (!filtered_.push_back(from_fit(*f, c.s))) ++stats_.filtered_dropped;
  }
}

}  // namespace seamtrack::robot
