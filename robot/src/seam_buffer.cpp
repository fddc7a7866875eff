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
constexpr double kMinEndSpanMm = 1.0;      // measured length needed for a prediction
constexpr double kMinReplaceSpanMm = 0.5;  // ... and for the fit that tests an end point
// End fit: a curvature only when larger than this many standard errors,
// with the noise never taken below kMinNoiseSigmaMm.
constexpr double kCurvatureSignificance = 3.0;
constexpr double kMinNoiseSigmaMm = 0.005;
constexpr int kMinEndPoints = 3;  // the end fit reaches back to this many points
constexpr double kReplaceRatio = 2.0;
constexpr int kMaxNeighbourFlags = 2;   // local-fit test: neighbours flagged before the point // an
                                        // end point replaced lies this much farther off
constexpr double kMinAdvanceMm = 0.02;  // a new point must lie this far beyond the end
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
  if (restart_consistent < 2 || restart_consistent > static_cast<int>(kMaxRestartConsistent)) {
    return "restart_consistent must be in [2, " + std::to_string(kMaxRestartConsistent) + "]";
  }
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
  candidate_count_ = 0;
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
                                                    long skip_index, bool linear_only) const {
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
  if (!linear_only && count >= 3 && spread > 2.0 * kSpreadEps) {
    Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
    if (ldlt.info() == Eigen::Success && ldlt.isPositive()) {
      const Eigen::Matrix3d coef = ldlt.solve(rhs);  // rows a, b, c
      // One-sided (the end, uniform weights): the curvature only where it
      // is significant against the noise. From a few points, or from the
      // first ones that lie hundredths of a millimetre apart while the
      // robot accelerates, c is mostly noise, and the prediction ahead
      // amplifies it; a straight line is then the better estimate.
      bool significant = true;
      if (one_sided) {
        const double sigma = std::max(noise_sigma_mm(), kMinNoiseSigmaMm);
        const double se_c =
            sigma * std::sqrt(std::max(0.0, ldlt.solve(Eigen::Vector3d::UnitZ())(2)));
        significant = coef.row(2).norm() > kCurvatureSignificance * se_c;
      }
      if (coef.allFinite() && significant) {
        f.p = coef.row(0).transpose();
        f.d1 = coef.row(1).transpose();
        f.d2 = 2.0 * coef.row(2).transpose();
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
  return end_fit_at(measured_end_s(), -1, kMinEndSpanMm);
}

std::optional<SeamBuffer::LocalFit> SeamBuffer::end_fit_at(double s_end, long skip_index,
                                                           double min_span_mm) const {
  // A direction from points closer together than min_span_mm is mostly
  // noise.
  const double span = s_end - measured_start_s();
  if (span < min_span_mm) return std::nullopt;
  // The window reaches back to at least kMinEndPoints points: after a gap
  // (lost packets, rejections) a lone point at the end would leave no
  // prediction, and the next point, whatever it is, would pass unjudged.
  double s_lo = s_end - options_.prediction_window_mm;
  int kept = 0;
  for (std::size_t i = raw_.size(); i-- > 0;) {
    const Raw& r = raw_[i];
    if (r.outlier || static_cast<long>(i) == skip_index || r.s > s_end) continue;
    if (++kept == kMinEndPoints) {
      s_lo = std::min(s_lo, r.s);
      break;
    }
  }
  return fit(s_end, s_lo, s_end, skip_index);
}

SeamEstimate SeamBuffer::extrapolate(const LocalFit& f, double s, double curvature_share) const {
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
  kappa = std::min(kappa, kappa_max) * std::clamp(curvature_share, 0.0, 1.0);
  if (kappa < 1e-9) {
    e.p_B = at_end.p_B + t * u;
    e.tangent_B = t;
    e.curvature_per_mm = 0.0;
    return e;
  }
  const double R = 1.0 / kappa;
  const double phi = u / R;
  e.p_B = at_end.p_B + R * std::sin(phi) * t + R * (1.0 - std::cos(phi)) * n;
  e.tangent_B = std::cos(phi) * t + std::sin(phi) * n;
  e.curvature_per_mm = kappa;
  return e;
}

std::optional<SeamEstimate> SeamBuffer::predict(double ahead_mm, double curvature_share) const {
  if (ahead_mm > options_.max_prediction_mm) return std::nullopt;
  auto f = end_fit();
  if (!f || f->count < 2) return std::nullopt;
  return extrapolate(*f, f->s0 + std::max(0.0, ahead_mm), curvature_share);
}

std::optional<SeamEstimate> SeamBuffer::estimate(double s_mm, double curvature_share) const {
  if (raw_.empty() || !std::isfinite(s_mm)) return std::nullopt;
  const double s_end = measured_end_s();
  if (s_mm < raw_.front().s - 1e-9) return std::nullopt;
  if (s_mm > s_end) return predict(s_mm - s_end, curvature_share);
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
  const Raw* last = last_kept();
  if (last != nullptr) {
    const double gap = (loc.p_B - last->p_B).norm();
    auto f = end_fit();
    if (f && f->count >= 2) {
      GateTest g = gate_test(*f, loc.p_B);
      if ((!g.pass || g.u < kMinAdvanceMm) && replace_end_outlier(loc.p_B)) {
        // An untested point near the end was the outlier (it tilted the
        // prediction); it is removed and the new point judged again.
        f = end_fit();
        if (f && f->count >= 2) {
          g = gate_test(*f, loc.p_B);
        } else {
          g.pass = true;
          g.u = kMinAdvanceMm;
        }
      }
      if (g.u < kMinAdvanceMm || !g.pass) {
        const bool behind = g.u < kMinAdvanceMm;
        if (behind && g.pass) {
          // On the seam but not ahead of its end: no new information.
          ++stats_.out_of_order;
          return SeamAddResult::kOutOfOrder;
        }
        // Consecutive rejected points that agree with one another: the
        // buffer's end is what is wrong (an outlier among the first points,
        // a step in the seam). Start afresh from them.
        const bool consistent = push_candidate(loc);
        if (consistent || consecutive_rejects_ + 1 >= options_.restart_after_rejects) {
          if (!consistent) {
            candidates_[0] = candidates_[candidate_count_ - 1];  // only the newest point
            candidate_count_ = 1;
          }
          restart_from_candidates();
          ++stats_.accepted;
          return SeamAddResult::kAccepted;
        }
        ++consecutive_rejects_;
        if (behind) {
          ++stats_.out_of_order;
        } else {
          ++stats_.outlier_gate;
        }
        return behind ? SeamAddResult::kOutOfOrder : SeamAddResult::kOutlier;
      }
      u_last_ = g.u;
      // Arc length: along the predicted seam (the chord overestimates it
      // when the points scatter across the seam).
      if (f && f->count >= 2) {
        s_new = f->s0 + std::max(u_last_, kMinAdvanceMm);
      } else {
        const Raw* kept = last_kept();
        s_new = kept != nullptr ? kept->s + (loc.p_B - kept->p_B).norm() : 0.0;
      }
    } else {
      s_new = last->s + gap;
    }
  }
  consecutive_rejects_ = 0;
  candidate_count_ = 0;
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

double SeamBuffer::loo_residual(std::size_t i) const {
  const Raw& c = raw_[i];
  const double h = options_.filter_half_width_mm;
  auto f = fit(c.s, c.s - h, c.s + h, static_cast<long>(i));
  if (!f || f->count < 3) return -1.0;
  const SeamEstimate e = from_fit(*f, c.s);
  Eigen::Vector3d d = c.p_B - e.p_B;
  d -= d.dot(e.tangent_B) * e.tangent_B;
  return d.norm();
}

double SeamBuffer::noise_sigma_mm() const {
  // A 2D residual norm of Gaussian noise sigma has mean 1.25 sigma.
  return noise_count_ > 0 ? noise_mean_mm_ / kRayleighMean : 0.0;
}

double SeamBuffer::robust_threshold_mm() const {
  return std::max(options_.robust_floor_mm, options_.robust_k * noise_sigma_mm());
}

bool SeamBuffer::push_candidate(const SeamLocation& loc) {
  Raw c;
  c.seq = loc.seq;
  c.p_B = loc.p_B;
  c.n_B = loc.n_B;
  if (candidate_count_ == kMaxCandidates) {
    std::copy(candidates_.begin() + 1, candidates_.end(), candidates_.begin());
    --candidate_count_;
  }
  candidates_[candidate_count_++] = c;
  const std::size_t need = static_cast<std::size_t>(options_.restart_consistent);
  if (candidate_count_ < need) return false;
  // The last `need` candidates: advancing, and each within gate_mm of the
  // line through the first and the last of them.
  const std::size_t first = candidate_count_ - need;
  const Eigen::Vector3d a = candidates_[first].p_B;
  const Eigen::Vector3d b = candidates_[candidate_count_ - 1].p_B;
  const Eigen::Vector3d ab = b - a;
  const double len = ab.norm();
  if (len < kMinAdvanceMm * static_cast<double>(need)) return false;
  const Eigen::Vector3d t = ab / len;
  double along_prev = -1e300;
  for (std::size_t i = first; i < candidate_count_; ++i) {
    const Eigen::Vector3d d = candidates_[i].p_B - a;
    const double along = d.dot(t);
    if (along < along_prev + kMinAdvanceMm * 0.5) return false;
    along_prev = along;
    if ((d - along * t).norm() > options_.gate_mm) return false;
  }
  // Keep only the consistent ones for the restart.
  std::copy(candidates_.begin() + static_cast<long>(first),
            candidates_.begin() + static_cast<long>(candidate_count_), candidates_.begin());
  candidate_count_ = need;
  return true;
}

void SeamBuffer::restart_from_candidates() {
  ++stats_.restarts;
  // The points not yet tested lie where the fit went wrong (the outlier
  // that tilted it, the approach to the step): dropped, not filtered.
  for (std::size_t i = next_to_test_; i < raw_.size(); ++i) {
    if (!raw_[i].outlier) ++stats_.outlier_fit;
    raw_[i].outlier = true;
  }
  filter_ready(true);
  const double s_end = measured_end_s();
  const Raw* kept = last_kept();
  const Eigen::Vector3d p_end = kept != nullptr ? kept->p_B : candidates_[0].p_B;
  raw_.clear();
  next_to_test_ = 0;
  next_to_filter_ = 0;
  consecutive_rejects_ = 0;
  double s = s_end + (candidates_[0].p_B - p_end).norm();
  for (std::size_t i = 0; i < candidate_count_; ++i) {
    if (i > 0) s += (candidates_[i].p_B - candidates_[i - 1].p_B).norm();
    Raw r = candidates_[i];
    r.s = s;
    r.outlier = r.filtered = false;
    raw_.push_back(r);
  }
  candidate_count_ = 0;
}

const SeamBuffer::Raw* SeamBuffer::last_kept() const {
  for (std::size_t i = raw_.size(); i-- > 0;) {
    if (!raw_[i].outlier) return &raw_[i];
  }
  return nullptr;
}

SeamBuffer::GateTest SeamBuffer::gate_test(const LocalFit& f, const Eigen::Vector3d& p_B) const {
  // Distance from the predicted seam, at the new point's own place.
  GateTest g;
  double u = (p_B - f.p).dot(from_fit(f, f.s0).tangent_B);
  SeamEstimate e = extrapolate(f, f.s0 + u);
  for (int it = 0; it < 2; ++it) {
    u += (p_B - e.p_B).dot(e.tangent_B);
    e = extrapolate(f, f.s0 + u);
  }
  Eigen::Vector3d r = p_B - e.p_B;
  r -= r.dot(e.tangent_B) * e.tangent_B;
  g.u = u;
  g.residual_mm = r.norm();
  // The gate widens with the square of the distance from the end: a change
  // of curvature dk moves the seam dk u^2 / 2 off the prediction.
  g.pass = g.residual_mm <= options_.gate_mm + options_.gate_growth * u * u;
  return g;
}

bool SeamBuffer::replace_end_outlier(const Eigen::Vector3d& p_B) {
  // Leave each untested point of the end window out in turn; if without one
  // of them the new point lies within gate_mm of the fit of the others and
  // that point itself lies off it by more than the local-fit test's
  // threshold (the noise) and twice as far as the new point, it was the
  // outlier. Without
  // this, one silent outlier at the end tilts the prediction and the gate
  // then refuses every true point after it.
  const double s_end = measured_end_s();
  const double window = options_.prediction_window_mm;
  long best = -1;
  double best_residual = 1e300;
  for (std::size_t j = raw_.size(); j-- > next_to_test_;) {
    const Raw& c = raw_[j];
    if (c.outlier) continue;
    if (c.s < s_end - window) break;
    // The end without point j.
    double s_end_j = s_end;
    if (c.s >= s_end) {
      s_end_j = -1e300;
      for (std::size_t i = j; i-- > 0;) {
        if (!raw_[i].outlier) {
          s_end_j = raw_[i].s;
          break;
        }
      }
      if (s_end_j < measured_start_s()) continue;
    }
    auto f = end_fit_at(s_end_j, static_cast<long>(j), kMinReplaceSpanMm);
    if (!f || f->count < 2) continue;
    // The new point must fit the others within the gate without its growth
    // (the widened gate would let a far outlier replace a good point).
    const GateTest g = gate_test(*f, p_B);
    if (g.residual_mm > options_.gate_mm || g.u < kMinAdvanceMm || g.residual_mm >= best_residual) {
      continue;
    }
    // Point j against the same fit (it lies within or just beyond its end):
    // clearly farther off than the new point and than the noise.
    const GateTest gj = gate_test(*f, c.p_B);
    if (gj.residual_mm <= std::max(robust_threshold_mm(), kReplaceRatio * g.residual_mm)) {
      continue;
    }
    best = static_cast<long>(j);
    best_residual = g.residual_mm;
  }
  if (best < 0) return false;
  raw_[static_cast<std::size_t>(best)].outlier = true;
  ++stats_.outlier_replaced;
  return true;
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
    const double sigma = noise_sigma_mm();
    const double thr = robust_threshold_mm();
    double res = loo_residual(next_to_test_ - 1);
    if (res < 0.0) continue;
    // A good point next to an outlier fails too (the outlier pulls the fit
    // of its neighbours): the worst of the window goes first, then c again.
    for (int k = 0; res > thr && k < kMaxNeighbourFlags; ++k) {
      long worst = -1;
      double worst_res = res;
      for (std::size_t i = 0; i < raw_.size(); ++i) {
        const Raw& r = raw_[i];
        if (r.outlier || static_cast<long>(i) == ci || r.s < c.s - h || r.s > c.s + h) continue;
        const double ri = loo_residual(i);
        if (ri > worst_res) {
          worst_res = ri;
          worst = static_cast<long>(i);
        }
      }
      if (worst < 0) break;
      raw_[static_cast<std::size_t>(worst)].outlier = true;
      ++stats_.outlier_fit;
      res = loo_residual(next_to_test_ - 1);
      if (res < 0.0) break;
    }
    if (res < 0.0) continue;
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
