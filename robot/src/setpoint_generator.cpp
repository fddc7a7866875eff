// Setpoint Generator: path of lines and corner arcs through the Motion
// Location Buffer, speed planned one cycle at a time (see the header).
//
// The speed rule. Let s be the arc length of the current setpoint, v the
// speed over the last cycle (so s(k+1) = s(k) + v(k+1) T). From a state
// (s, v) that can stop before a point s_a (v^2 / 2D <= s_a - s), decelerating
// at D in every later cycle covers at most v^2 / 2D. So the next speed v'
// keeps the tool able to reach s_a at a speed of at most v_c when
//     s + v' T + (v'^2 - v_c^2) / 2D <= s_a,
// i.e. v' <= -D T + sqrt(D^2 T^2 + v_c^2 + 2 D (s_a - s)).
// That bound is never below v - D T when the state was feasible, so the
// deceleration limit and the stop are both kept. The candidate is also
// limited by v + A T, the velocity, and the caps of the arc or orientation
// segment the tool is in. s_a runs over the arcs' and orientation segments'
// starts (their caps) and the end of the buffered path (v_c = 0).
#include "seamtrack/robot/setpoint_generator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace seamtrack::robot {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kEpsS = 1e-9;             // mm: arc-length comparisons
constexpr double kMinCornerRad = 1e-7;     // below: collinear, no arc
constexpr double kMaxBlendAngleRad = 3.0;  // above (~172 deg): stop at the corner
constexpr double kMinBlendMm = 1e-6;
// At most this much turn of an arc per cycle, so that the setpoints' finite
// differences (what the robot sees) match the continuous path's speed and
// acceleration to about phi^2 / 24 = 0.3 %.
constexpr double kMaxArcStepRad = 0.25;

bool finite_positive(double x) {
  return std::isfinite(x) && x > 0.0;
}

}  // namespace

std::string MotionDescriptor::validate() const {
  if (!finite_positive(velocity_mm_s)) return "velocity_mm_s must be a finite number > 0";
  if (!finite_positive(accel_mm_s2)) return "accel_mm_s2 must be a finite number > 0";
  if (!finite_positive(decel_mm_s2)) return "decel_mm_s2 must be a finite number > 0";
  if (!finite_positive(lateral_accel_mm_s2)) {
    return "lateral_accel_mm_s2 must be a finite number > 0";
  }
  if (!finite_positive(angular_velocity_rad_s)) {
    return "angular_velocity_rad_s must be a finite number > 0";
  }
  if (!std::isfinite(max_blend_mm) || max_blend_mm < 0.0) {
    return "max_blend_mm must be a finite number >= 0";
  }
  if (cycle_ns <= 0) return "cycle_ns must be > 0";
  return {};
}

const char* to_string(AppendResult result) {
  switch (result) {
    case AppendResult::kOk:
      return "ok";
    case AppendResult::kFull:
      return "motion location buffer full";
    case AppendResult::kInvalid:
      return "location is not a finite rigid transform";
    case AppendResult::kCoincident:
      return "location coincides with the previous one";
    case AppendResult::kStopping:
      return "a controlled stop is in progress";
  }
  return "unknown";
}

SetpointGenerator::SetpointGenerator(const MotionDescriptor& motion, std::size_t capacity)
    : motion_(motion), entries_(capacity) {
  const std::string problem = motion.validate();
  if (!problem.empty()) {
    throw std::invalid_argument("MotionDescriptor: " + problem);
  }
  T_s_ = static_cast<double>(motion.cycle_ns) * 1e-9;
  reset(Transform::Identity());
}

void SetpointGenerator::reset(const Transform& T_B_T_now) {
  entries_.clear();
  last_location_ = T_B_T_now;
  rest_p_ = T_B_T_now.translation();
  rest_q_ = Eigen::Quaterniond(T_B_T_now.rotation()).normalized();
  s_mm_ = 0.0;
  v_mm_s_ = 0.0;
  path_end_s_ = 0.0;
  stopping_ = false;
  current_ = Setpoint{};
  current_.T_B_T = T_B_T_now;
}

std::size_t SetpointGenerator::locations_ahead() const {
  std::size_t n = 0;
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    if (entries_[i].ori_s1 > s_mm_ + kEpsS) ++n;
  }
  return n;
}

double SetpointGenerator::stopping_distance_mm() const {
  return v_mm_s_ * v_mm_s_ / (2.0 * motion_.decel_mm_s2);
}

double SetpointGenerator::orientation_cap(const Entry& e) const {
  const double angle = e.q0.angularDistance(e.q1);
  if (angle < 1e-12) return kInf;
  const double len = e.ori_s1 - e.ori_s0;
  return motion_.angular_velocity_rad_s * std::max(len, 0.0) / angle;
}

void SetpointGenerator::request_stop() {
  stopping_ = true;
}

AppendResult SetpointGenerator::append(const Transform& T_B_T_location) {
  if (stopping_) return AppendResult::kStopping;
  if (!is_valid_rigid(T_B_T_location, 1e-6)) return AppendResult::kInvalid;
  if (entries_.full()) return AppendResult::kFull;

  const Eigen::Vector3d p_new = T_B_T_location.translation();
  const Eigen::Quaterniond q_new = Eigen::Quaterniond(T_B_T_location.rotation()).normalized();
  const Eigen::Vector3d p_last =
      entries_.empty() ? rest_p_ : Eigen::Vector3d(last_location_.translation());
  const double len_out = (p_new - p_last).norm();
  if (len_out < kMinSegmentMm) return AppendResult::kCoincident;
  const Eigen::Vector3d u_out = (p_new - p_last) / len_out;

  Entry e;
  double d = 0.0;
  if (entries_.empty()) {
    e.line_a = rest_p_;
    e.line_s0 = s_mm_;
    e.ori_s0 = s_mm_;
    e.q0 = rest_q_;
  } else {
    Entry& last = entries_.back();
    const double s_corner = last.line_s0 + last.line_len;  // == path_end_s_
    const double cos_th = std::clamp(last.line_u.dot(u_out), -1.0, 1.0);
    const double th = std::acos(cos_th);
    if (th > kMinCornerRad) {
      const double available_in = s_corner - std::max(last.line_s0, s_mm_);
      d = std::min({motion_.max_blend_mm, std::max(available_in, 0.0), 0.5 * len_out});
      if (th > kMaxBlendAngleRad) d = 0.0;
      const double tan_half = std::tan(0.5 * th);
      const double D = motion_.decel_mm_s2;
      const double k = motion_.lateral_accel_mm_s2 / (2.0 * D * tan_half) - 1.0;
      if (k < 0.0 && d > 0.0) {
        // Keep the new arc's speed limit reachable from the current state.
        const double vn = std::max(0.0, v_mm_s_ - D * T_s_);
        const double s_stop = s_mm_ + vn * T_s_ + vn * vn / (2.0 * D);
        d = std::min(d, std::max(0.0, (s_corner - s_stop) / (-k)));
      }
      if (d < kMinBlendMm) d = 0.0;
      if (d > 0.0) {
        const double r = d / tan_half;
        last.line_len -= d;
        last.has_arc = true;
        last.arc_p0 = last.line_a + last.line_u * last.line_len;
        last.arc_u = last.line_u;
        last.arc_n = (u_out - cos_th * last.line_u).normalized();
        last.arc_r = r;
        last.arc_angle = th;
        last.arc_s0 = last.line_s0 + last.line_len;
        last.arc_cap_mm_s =
            std::min(std::sqrt(motion_.lateral_accel_mm_s2 * r), kMaxArcStepRad * r / T_s_);
      } else {
        last.stop_cap_s = s_corner;  // sharp corner: through it at rest
      }
    }
    // The orientation knot stays where the location was (s_corner): it is
    // ahead of the current setpoint, so nothing already output changes,
    // and the running orientation segment keeps its length.
    last.ori_s1 = std::max(s_corner, last.ori_s0);
    last.ori_cap_mm_s = orientation_cap(last);
    e.line_a = last.has_arc ? Eigen::Vector3d(p_last + u_out * d) : p_last;
    e.line_s0 = last.end_s();
    e.ori_s0 = last.ori_s1;
    e.q0 = last.q1;
  }
  e.T_B_T = T_B_T_location;
  e.line_u = u_out;
  e.line_len = len_out - d;
  e.q1 = q_new;
  e.ori_s1 = e.line_s0 + e.line_len;
  e.ori_cap_mm_s = orientation_cap(e);
  entries_.push_back(e);
  path_end_s_ = e.end_s();
  last_location_ = T_B_T_location;
  return AppendResult::kOk;
}

Eigen::Vector3d SetpointGenerator::position_at(double s) const {
  if (entries_.empty()) return rest_p_;
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    const Entry& e = entries_[i];
    if (s <= e.line_s0 + e.line_len) {
      return e.line_a + e.line_u * std::max(0.0, s - e.line_s0);
    }
    if (e.has_arc && s <= e.end_s()) {
      const double phi = (s - e.arc_s0) / e.arc_r;
      return e.arc_p0 + e.arc_r * std::sin(phi) * e.arc_u +
             e.arc_r * (1.0 - std::cos(phi)) * e.arc_n;
    }
  }
  const Entry& b = entries_.back();
  return b.line_a + b.line_u * b.line_len;
}

Eigen::Quaterniond SetpointGenerator::orientation_at(double s) const {
  if (entries_.empty()) return rest_q_;
  if (s <= entries_.front().ori_s0) return entries_.front().q0;
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    const Entry& e = entries_[i];
    if (s <= e.ori_s1) {
      const double len = e.ori_s1 - e.ori_s0;
      if (len < kEpsS) return e.q1;
      return e.q0.slerp(std::clamp((s - e.ori_s0) / len, 0.0, 1.0), e.q1);
    }
  }
  return entries_.back().q1;
}

double SetpointGenerator::max_next_speed() const {
  const double D = motion_.decel_mm_s2;
  const double T = T_s_;
  const double s = s_mm_;
  auto reach = [&](double s_a, double v_c) {
    const double rhs = D * D * T * T + v_c * v_c + 2.0 * D * (s_a - s);
    return rhs <= 0.0 ? 0.0 : -D * T + std::sqrt(rhs);
  };
  auto interval = [&](double a0, double a1, double cap, double& v_lim) {
    if (!(cap < kInf) || s >= a1) return;
    if (s >= a0 - kEpsS) {
      v_lim = std::min(v_lim, cap);
    } else {
      v_lim = std::min(v_lim, reach(a0, cap));
    }
  };
  double v_lim = std::min(motion_.velocity_mm_s, v_mm_s_ + motion_.accel_mm_s2 * T);
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    const Entry& e = entries_[i];
    if (e.line_s0 > s && reach(e.line_s0, 0.0) >= motion_.velocity_mm_s) break;
    if (e.has_arc) interval(e.arc_s0, e.end_s(), e.arc_cap_mm_s, v_lim);
    if (e.stop_cap_s >= 0.0 && e.stop_cap_s > s + kEpsS) {
      v_lim = std::min(v_lim, reach(e.stop_cap_s, 0.0));
    }
    interval(e.ori_s0, e.ori_s1, e.ori_cap_mm_s, v_lim);
  }
  v_lim = std::min(v_lim, reach(path_end_s_, 0.0));
  const double v_floor = std::max(0.0, v_mm_s_ - D * T);
  if (stopping_) v_lim = v_floor;
  return std::max(v_lim, v_floor);
}

void SetpointGenerator::drop_passed() {
  while (entries_.size() > 1 && entries_.front().end_s() < s_mm_ - kEpsS &&
         entries_.front().ori_s1 < s_mm_ - kEpsS) {
    entries_.pop_front();
  }
}

Setpoint SetpointGenerator::next() {
  drop_passed();
  const Eigen::Vector3d p_prev = current_.T_B_T.translation();
  if (!entries_.empty()) {
    double v_new = max_next_speed();
    double s_new = s_mm_ + v_new * T_s_;
    if (s_new >= path_end_s_ - kEpsS) {
      s_new = std::max(s_mm_, path_end_s_);
      v_new = 0.0;  // landed at the end: the bound made v_new ~ 0 already
    }
    s_mm_ = s_new;
    v_mm_s_ = v_new;
    if (stopping_ && v_mm_s_ <= 0.0) {
      // At rest: forget what was left of the path.
      rest_p_ = position_at(s_mm_);
      rest_q_ = orientation_at(s_mm_);
      entries_.clear();
      last_location_ = Transform::Identity();
      last_location_.linear() = rest_q_.toRotationMatrix();
      last_location_.translation() = rest_p_;
      path_end_s_ = s_mm_;
    }
  }
  Transform T = Transform::Identity();
  T.linear() = orientation_at(s_mm_).toRotationMatrix();
  T.translation() = position_at(s_mm_);
  current_.T_B_T = T;
  current_.v_B = (T.translation() - p_prev) / T_s_;
  current_.speed_mm_s = current_.v_B.norm();
  current_.s_mm = s_mm_;
  current_.locations_ahead = locations_ahead();
  current_.moving = moving();
  return current_;
}

}  // namespace seamtrack::robot
